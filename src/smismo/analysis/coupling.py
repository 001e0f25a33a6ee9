"""Coupling of the 2x2 plant over frequency: RGA, RGA number, singular values (thesis 6.2).

The plant from the valve commands ``[x_vp, x_vr]`` to two outputs: the *primary* pairing
``[v, p_r]`` the thesis controls, or the *secondary* ``[v, p_p]``. For each position on the
stroke and each frequency, ``G(jw) = C (jw I - A)^-1 B`` and

- the relative gain array ``RGA(G) = G o (G^-1)^T`` (o: element-wise product), whose rows
  and columns sum to one; close to the identity means little interaction for the
  diagonal pairing;
- the RGA number ``||RGA - I||_sum`` (sum of the magnitudes of all elements);
- the singular values and the condition number ``sigma_max / sigma_min``. Unlike the RGA
  these depend on the units; ``output_scale`` divides each output by a characteristic
  magnitude before they are computed.

Everything is vectorised over positions and frequencies.

Examples
--------
>>> import numpy as np
>>> g = np.array([[2.0, 1.0], [1.0, 3.0]])
>>> relative_gain_array(g).round(3)
array([[ 1.2, -0.2],
       [-0.2,  1.2]])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo.analysis.stroke import checked_positions, operating_points_along_stroke
from smismo.errors import ParameterError
from smismo.linear import output_matrix, state_matrices, state_names
from smismo.params import OperatingCondition, SystemParameters
from smismo.plant import INPUT_NAMES

__all__ = [
    "DEFAULT_FREQUENCY_COUNT",
    "FREQUENCY_DECADES",
    "MAX_FREQUENCIES",
    "MAX_RESPONSES",
    "PAIRINGS",
    "CouplingMap",
    "checked_frequencies",
    "coupling_along_stroke",
    "default_frequencies",
    "frequency_response",
    "relative_gain_array",
    "rga_number",
    "singular_values",
]

PAIRINGS: dict[str, tuple[str, str]] = {"primary": ("v", "p_r"), "secondary": ("v", "p_p")}
"""Output pairs of the square plant: the thesis' control strategy and its alternative."""


DEFAULT_FREQUENCY_COUNT = 500
"""Frequencies of a coupling analysis when none are given."""
FREQUENCY_DECADES = (-1.0, 3.0)
"""The thesis' figure range, 0.1 to 1000 rad/s, as powers of ten."""
MAX_FREQUENCIES = 100_000
"""The most frequencies of a coupling analysis."""
MAX_RESPONSES = 5_000_000
"""The most frequency responses (positions x frequencies) of one coupling analysis: each
keeps its 2 x 2 gains, RGA and singular values (about 130 bytes)."""


def default_frequencies(count: int = DEFAULT_FREQUENCY_COUNT) -> NDArray[np.float64]:
    """``count`` log-spaced frequencies from 0.1 to 1000 rad/s (the thesis' figure range)."""
    return np.logspace(*FREQUENCY_DECADES, count)


def checked_frequencies(omega: ArrayLike) -> NDArray[np.float64]:
    """Frequencies as a 1-D array [rad/s], checked to be non-empty, finite and >= 0."""
    values = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    if values.ndim != 1 or values.size == 0:
        raise ParameterError("empty frequency range: need at least one frequency [rad/s]")
    if values.size > MAX_FREQUENCIES:
        raise ParameterError(
            f"{values.size:,} frequencies are too many: allowed at most {MAX_FREQUENCIES:,}"
        )
    if not np.all(np.isfinite(values)) or np.any(values < 0.0):
        raise ParameterError("frequencies must be finite and >= 0 rad/s")
    return values


def frequency_response(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], omega: ArrayLike
) -> NDArray[np.complex128]:
    """Frequency response ``C (jw I - A)^-1 B`` of one or many state-space models.

    Parameters
    ----------
    a : ndarray, shape (..., n, n)
    b : ndarray, shape (..., n, m)
    c : ndarray, shape (p, n)
    omega : array_like, shape (M,)
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex, shape (..., M, p, m)
    """
    w = checked_frequencies(omega)
    n = a.shape[-1]
    resolvent = 1j * w[:, None, None] * np.eye(n) - a[..., None, :, :]
    states = np.linalg.solve(
        resolvent, np.broadcast_to(b[..., None, :, :], resolvent.shape[:-1] + b.shape[-1:])
    )
    return np.asarray(np.einsum("pn,...nm->...pm", c, states))


def relative_gain_array(g: ArrayLike) -> NDArray[np.complex128]:
    """The relative gain array ``G o (G^-1)^T`` of square matrices.

    Parameters
    ----------
    g : array_like, shape (..., k, k)

    Returns
    -------
    ndarray, shape (..., k, k)
    """
    matrix = np.asarray(g)
    return np.asarray(matrix * np.swapaxes(np.linalg.inv(matrix), -1, -2))


def rga_number(rga: ArrayLike) -> NDArray[np.float64]:
    """The RGA number ``sum |RGA - I|`` for the diagonal pairing, shape (...)."""
    values = np.asarray(rga)
    k = values.shape[-1]
    return np.asarray(np.abs(values - np.eye(k)).sum(axis=(-1, -2)))


def singular_values(g: ArrayLike) -> NDArray[np.float64]:
    """Singular values of matrices, largest first, shape (..., min(p, m))."""
    return np.asarray(np.linalg.svd(np.asarray(g), compute_uv=False))


@dataclass(frozen=True, slots=True)
class CouplingMap:
    """Coupling of the square plant over piston position and frequency.

    Attributes
    ----------
    system : SystemParameters
    condition : OperatingCondition
    positions : ndarray, shape (N,)
        Piston positions [m].
    omega : ndarray, shape (M,)
        Frequencies [rad/s].
    outputs : tuple of str
        The two outputs, e.g. ``("v", "p_r")``; the inputs are ``("x_vp", "x_vr")``.
    output_scale : ndarray, shape (2,)
        Each output was divided by this before the singular values (SI units).
    response : ndarray of complex, shape (N, M, 2, 2)
        Unscaled ``G(jw)`` (SI units per unit opening).
    rga : ndarray of complex, shape (N, M, 2, 2)
    rga_number : ndarray, shape (N, M)
    singular_values : ndarray, shape (N, M, 2)
        Of the scaled plant, largest first.
    """

    system: SystemParameters
    condition: OperatingCondition
    positions: NDArray[np.float64]
    omega: NDArray[np.float64]
    outputs: tuple[str, ...]
    output_scale: NDArray[np.float64]
    response: NDArray[np.complex128]
    rga: NDArray[np.complex128]
    rga_number: NDArray[np.float64]
    singular_values: NDArray[np.float64]

    @property
    def inputs(self) -> tuple[str, ...]:
        """The plant inputs, ``("x_vp", "x_vr")``."""
        return INPUT_NAMES

    @property
    def condition_number(self) -> NDArray[np.float64]:
        """sigma_max / sigma_min of the scaled plant, shape (N, M)."""
        return np.asarray(self.singular_values[..., 0] / self.singular_values[..., -1])

    @property
    def diagonal_gain(self) -> NDArray[np.float64]:
        """|lambda_11|, the relative gain of the diagonal pairing, shape (N, M)."""
        return np.abs(self.rga[..., 0, 0])

    @property
    def off_diagonal_gain(self) -> NDArray[np.float64]:
        """|lambda_12|, the relative gain of the crossed pairing, shape (N, M)."""
        return np.abs(self.rga[..., 0, 1])

    def crossing_frequency(self, index: int) -> float:
        """Lowest frequency at which |lambda_11| and |lambda_12| cross at position ``index``.

        The thesis' "intersection of diagonal and off-diagonal" [rad/s]; NaN if they do not
        cross in the frequency range.
        """
        difference = self.diagonal_gain[index] - self.off_diagonal_gain[index]
        change = np.flatnonzero(np.diff(np.sign(difference)) != 0)
        return float(self.omega[change[0]]) if change.size else float("nan")


def coupling_along_stroke(
    system: SystemParameters,
    condition: OperatingCondition,
    positions: ArrayLike,
    omega: ArrayLike | None = None,
    *,
    outputs: Sequence[str] | str = "primary",
    output_scale: ArrayLike | None = None,
) -> CouplingMap:
    """RGA, RGA number and singular values of the square plant over position and frequency.

    Parameters
    ----------
    system : SystemParameters
    condition : OperatingCondition
        Velocity, load and given pressure; the position is swept.
    positions : array_like, shape (N,)
        Piston positions [m] within [0, L].
    omega : array_like, shape (M,), optional
        Frequencies [rad/s]; :func:`default_frequencies` by default.
    outputs : {"primary", "secondary"} or sequence of two state names
        The controlled outputs (a key of :data:`PAIRINGS`, or e.g. ``("v", "p_r")``).
    output_scale : array_like, shape (2,), optional
        Characteristic magnitude of each output (SI units) for the singular values;
        1 (unscaled SI) by default, as in the thesis.

    Returns
    -------
    CouplingMap
    """
    pair = PAIRINGS[outputs] if isinstance(outputs, str) and outputs in PAIRINGS else tuple(outputs)
    if isinstance(outputs, str) and outputs not in PAIRINGS:
        raise ParameterError(f"unknown pairing {outputs!r}: allowed {', '.join(PAIRINGS)}")
    w = default_frequencies() if omega is None else checked_frequencies(omega)
    chosen = checked_positions(system, positions)
    if chosen.size * w.size > MAX_RESPONSES:
        raise ParameterError(
            f"{chosen.size:,} positions x {w.size:,} frequencies are "
            f"{chosen.size * w.size:,} frequency responses: allowed at most {MAX_RESPONSES:,}"
        )
    points = operating_points_along_stroke(system, condition, chosen)
    matrices = [state_matrices(op) for op in points]
    a = np.stack([m[0] for m in matrices])
    b = np.stack([m[1] for m in matrices])
    c = output_matrix(state_names(points[0]), pair)
    if c.shape[0] != b.shape[-1]:
        raise ParameterError(
            f"the coupling analysis needs 2 outputs (one per valve); got {len(pair)}"
        )
    scale = (
        np.ones(len(pair)) if output_scale is None else np.asarray(output_scale, dtype=np.float64)
    )
    if scale.shape != (len(pair),) or np.any(scale <= 0.0) or not np.all(np.isfinite(scale)):
        raise ParameterError("output_scale must hold one positive, finite magnitude per output")
    response = frequency_response(a, b, c, w)
    rga = relative_gain_array(response)
    return CouplingMap(
        system=system,
        condition=condition,
        positions=np.array([op.position for op in points]),
        omega=w,
        outputs=pair,
        output_scale=scale,
        response=response,
        rga=rga,
        rga_number=rga_number(rga),
        singular_values=singular_values(response / scale[:, None]),
    )
