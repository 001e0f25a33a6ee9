"""Output-error fit of a system's parameters to a record, with their uncertainty.

The parameters are dotted keys of the configuration (``load.viscous_friction``,
``fluid.bulk_modulus``, ...; any numeric field of :class:`~smismo.params.SystemParameters`).
The record is replayed (:mod:`smismo.identify.replay`) in shooting segments; besides the
parameters, each segment's start state is estimated too (multiple shooting: it starts at
the measured state, and the fit corrects it for the sensors' noise, which otherwise would
offset the whole segment), each affecting only its own segment's residuals, which the
solver's sparse finite differences exploit.

The residuals are the measured signals ``x_p``, ``v`` (if measured), ``p_p``, ``p_r``
minus the replay's, each divided by its noise level. The fit runs twice: first with each
signal scaled by its spread, then with each scaled by the root-mean-square residual the
first fit left on it (the noise as the data show it), so that the covariance
``(J^T J)^-1`` of the second is in the parameters' own units. :func:`scipy.optimize.
least_squares` (trust-region reflective) works on the parameters divided by their initial
values, within the configuration's own bounds.

A parameter is *determined* when its standard error is below its value and its
correlation with every other parameter is below :data:`CORRELATION_LIMIT` in magnitude;
otherwise it is reported, with the reason, as not determined by the data.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from smismo.errors import ParameterError
from smismo.identify.records import Record
from smismo.identify.replay import DEFAULT_SEGMENT, Replay
from smismo.params import Bound, SystemParameters

__all__ = [
    "CORRELATION_LIMIT",
    "DEFAULT_KEYS",
    "FitParameter",
    "FitResult",
    "fit_parameters",
    "fit_record",
    "parameter",
    "with_values",
]

DEFAULT_KEYS = (
    "load.viscous_friction",
    "load.coulomb_friction",
    "fluid.bulk_modulus",
    "piston_valve.nominal_flow",
    "rod_valve.nominal_flow",
)
"""What is fitted unless told otherwise."""
FLAT = 1e-12
"""An eigenvalue of the scaled information below this share of the largest is flat."""
SHARE = 1e-6
"""A parameter with more than this share of its direction in a flat one is not known."""
CORRELATION_LIMIT = 0.98
"""A parameter correlated beyond this with another is not determined by the data."""
SIGNALS = ("x_p", "v", "p_p", "p_r")
"""The measured signals the residuals compare, in the state's order."""
_DIVERGED = 10.0
"""A sample whose segment diverged costs this many times the largest finite residual (at
least this many noise levels), so that diverging never lowers the cost."""


@dataclass(frozen=True, slots=True)
class FitParameter:
    """One fitted parameter: its key, unit, bounds and the value it starts from."""

    key: str
    unit: str
    bound: Bound
    initial: float

    @property
    def scale(self) -> float:
        """What the solver divides the value by (the initial value, or 1 if it is 0)."""
        return abs(self.initial) if self.initial != 0.0 else 1.0


def parameter(system: SystemParameters, key: str) -> FitParameter:
    """The parameter ``key`` (``section.field``) of ``system``.

    Raises
    ------
    ParameterError
        If ``key`` names no numeric field of the configuration.
    """
    section, _, name = key.partition(".")
    sections = [f.name for f in dataclasses.fields(system)]
    if section not in sections or not name:
        raise ParameterError(
            f"{key!r} is not a parameter key: expected section.field, the sections being "
            f"{', '.join(sections)}"
        )
    part = getattr(system, section)
    fields = {f.name: f for f in dataclasses.fields(part)}
    if name not in fields or "bound" not in fields[name].metadata:
        numeric = [n for n, f in fields.items() if "bound" in f.metadata]
        raise ParameterError(
            f"{key!r} is not a numeric parameter: {section} has {', '.join(numeric)}"
        )
    value = getattr(part, name)
    if value is None:
        raise ParameterError(f"{key} is not set in the configuration: give it a start value")
    metadata = fields[name].metadata
    return FitParameter(key, metadata["unit"], metadata["bound"], float(value))


def fit_parameters(system: SystemParameters, keys: Sequence[str]) -> list[FitParameter]:
    """The parameters ``keys`` of ``system`` (each once)."""
    if not keys:
        raise ParameterError("nothing to fit: name at least one parameter key")
    repeated = sorted({key for key in keys if list(keys).count(key) > 1})
    if repeated:
        raise ParameterError(f"{repeated[0]} is named twice")
    return [parameter(system, key) for key in keys]


def with_values(
    system: SystemParameters,
    parameters: Sequence[FitParameter],
    values: Sequence[float] | NDArray[np.float64],
) -> SystemParameters:
    """``system`` with each parameter set to its value (validated as the config is)."""
    for item, value in zip(parameters, values, strict=True):
        section, _, name = item.key.partition(".")
        part = dataclasses.replace(getattr(system, section), **{name: float(value)})
        system = dataclasses.replace(system, **{section: part})
    return system


@dataclass(frozen=True, slots=True)
class FitResult:
    """What a fit found.

    Attributes
    ----------
    parameters : list of FitParameter
    values, std : ndarray, shape (p,)
        The estimates and their standard errors (each in its parameter's unit).
    correlation : ndarray, shape (p, p)
    determined : list of str
        For each parameter ``""`` if the data determine it, else why not.
    system : SystemParameters
        The base system with the estimates put in.
    noise : dict of str to float
        The residual's root mean square per signal at the optimum (SI units).
    fit_percent : dict of str to float
        ``100 (1 - ||y - y_model|| / ||y - mean(y)||)`` per signal.
    evaluations : int
        Replays of the record the solver made.
    model : ndarray, shape (N, 4)
        ``[x_p, v, p_p, p_r]`` of the fitted model's replay of the record, each segment
        from its estimated start (SI units).
    """

    parameters: list[FitParameter]
    values: NDArray[np.float64]
    std: NDArray[np.float64]
    correlation: NDArray[np.float64]
    determined: list[str]
    system: SystemParameters
    noise: dict[str, float]
    fit_percent: dict[str, float]
    evaluations: int
    model: NDArray[np.float64]


def _bounds(parameters: Sequence[FitParameter]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    low, high = [], []
    for item in parameters:
        a, b = item.bound.low, item.bound.high
        nudge = 1e-9 * item.scale
        low.append((a + (0.0 if item.bound.low_closed else nudge)) / item.scale)
        high.append((b - (0.0 if item.bound.high_closed else nudge)) / item.scale)
    return np.array(low), np.array(high)


def fit_percent(measured: NDArray[np.float64], model: NDArray[np.float64]) -> float:
    """``100 (1 - ||y - y_model|| / ||y - mean(y)||)`` over the measured samples [%].

    NaN if the model is not finite on a measured sample (it diverged there).
    """
    keep = np.isfinite(measured)
    if not keep.any() or not np.isfinite(model[keep]).all():
        return math.nan  # a model that diverged on a measured sample has no fit
    y, m = measured[keep], model[keep]
    spread = float(np.linalg.norm(y - y.mean()))
    return math.nan if spread == 0.0 else 100.0 * (1.0 - float(np.linalg.norm(y - m)) / spread)


def fit_record(
    system: SystemParameters,
    record: Record,
    keys: Sequence[str] = DEFAULT_KEYS,
    *,
    segment: float = DEFAULT_SEGMENT,
    force: float = 0.0,
    progress: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Fit the parameters ``keys`` of ``system`` to ``record`` (see the module notes).

    Parameters
    ----------
    system : SystemParameters
        The base system; its values of ``keys`` are where the fit starts.
    record : Record
    keys : sequence of str
    segment : float
        Shooting segment length [s].
    force : float
        External force [N] where the record logs none.
    progress : callable, optional
        Called as ``progress(evaluations, cost)`` after each replay.
    """
    parameters = fit_parameters(system, keys)
    prepared = Replay(record, segment, force)
    measured = record.measured()
    used = [i for i in range(4) if np.isfinite(measured[:, i]).all()]
    pieces, p = prepared.pieces, len(parameters)
    state_scale = np.array([1e-3, 1e-3, 1e5, 1e5])  # each start state in mm, mm/s, bar
    base_starts = prepared.starts(system)
    unknowns = p + 4 * len(pieces)
    counter = [0]

    def states(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        values = theta[:p] * np.array([item.scale for item in parameters])
        starts = base_starts.copy()
        starts[:, :4] += theta[p:].reshape(len(pieces), 4) * state_scale
        counter[0] += 1
        try:
            trial = with_values(system, parameters, values)
        except ParameterError:  # a trial breaks a rule between fields: no such system
            return np.full((record.samples, 4), np.nan)
        return prepared.run_from(trial, starts)[:, :4]

    def simulate(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        return states(theta)[:, used]

    def residuals(theta: NDArray[np.float64], weights: NDArray[np.float64]) -> NDArray[np.float64]:
        error = (simulate(theta) - measured[:, used]) / weights
        diverged = ~np.isfinite(error)
        if diverged.any():  # worse than any finite residual: diverging never pays
            finite = np.abs(error[~diverged])
            error[diverged] = _DIVERGED * max(1.0, float(finite.max()) if finite.size else 1.0)
        if progress is not None:
            progress(counter[0], float(np.sum(error**2)))
        return error.ravel()

    sparsity = _sparsity(record.samples, pieces, p, len(used))
    low, high = _bounds(parameters)
    start = np.concatenate([[item.initial / item.scale for item in parameters],
                            np.zeros(unknowns - p)])  # fmt: skip
    lower = np.concatenate([low, np.full(unknowns - p, -np.inf)])
    upper = np.concatenate([high, np.full(unknowns - p, np.inf)])
    spread = np.array([max(float(np.std(measured[:, i])), float(state_scale[i])) for i in used])
    first = least_squares(residuals, start, bounds=(lower, upper), jac_sparsity=sparsity,
                          x_scale="jac", args=(spread,), method="trf")  # fmt: skip
    error = simulate(first.x) - measured[:, used]
    noise = _rms(error)
    weights = np.maximum(noise, 1e-9 * state_scale[used])
    second = least_squares(residuals, first.x, bounds=(lower, upper), jac_sparsity=sparsity,
                           x_scale="jac", args=(weights,), method="trf")  # fmt: skip
    values, std, correlation = _uncertainty(second, parameters)
    replayed = states(second.x)
    final = replayed[:, used]
    names = [SIGNALS[i] for i in used]
    return FitResult(
        parameters=parameters,
        values=values,
        std=std,
        correlation=correlation,
        determined=_determined(parameters, values, std, correlation),
        system=with_values(system, parameters, values),
        noise=dict(zip(names, map(float, _rms(final - measured[:, used])), strict=True)),
        fit_percent={
            name: fit_percent(measured[:, i], final[:, k])
            for k, (name, i) in enumerate(zip(names, used, strict=True))
        },
        evaluations=counter[0],
        model=replayed,
    )


def _rms(error: NDArray[np.float64]) -> NDArray[np.float64]:
    """Root mean square of each column over its finite entries."""
    rms: NDArray[np.float64] = np.sqrt(np.nanmean(error**2, axis=0))
    return rms


def _sparsity(samples: int, pieces: Sequence[slice], p: int, signals: int) -> lil_matrix:
    """Which residuals each unknown moves: the parameters all, a start state its segment."""
    pattern = lil_matrix((samples * signals, p + 4 * len(pieces)), dtype=np.int8)
    pattern[:, :p] = 1
    for s, piece in enumerate(pieces):
        rows = np.arange(piece.start * signals, piece.stop * signals)
        for j in range(4):
            pattern[rows, p + 4 * s + j] = 1
    return pattern


def _uncertainty(
    solution: object, parameters: Sequence[FitParameter]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Estimates, standard errors and correlation of the parameters from the Jacobian.

    The covariance is ``(J^T J)^-1`` of the weighted residuals, computed on the Jacobian
    with its columns scaled to unit norm: a direction whose eigenvalue lies below
    :data:`FLAT` of the largest is one the data do not determine, and every parameter
    with a share in it gets an infinite variance (not the zero a pseudo-inverse gives).
    """
    p = len(parameters)
    scale = np.array([item.scale for item in parameters])
    theta = np.asarray(solution.x)  # type: ignore[attr-defined]
    jacobian = solution.jac  # type: ignore[attr-defined]
    information = np.asarray((jacobian.T @ jacobian).todense() if hasattr(jacobian, "todense")
                             else jacobian.T @ jacobian, dtype=float)  # fmt: skip
    norms = np.sqrt(np.clip(np.diag(information), 0.0, None))
    moved = norms > 0.0
    unit = np.where(moved, norms, 1.0)
    scaled = information / np.outer(unit, unit)
    eigenvalues, vectors = np.linalg.eigh(scaled)
    flat = eigenvalues <= FLAT * max(float(eigenvalues.max()), 0.0)
    kept = ~flat
    covariance = (vectors[:, kept] / eigenvalues[kept]) @ vectors[:, kept].T
    covariance /= np.outer(unit, unit)
    variance = np.diag(covariance).copy()
    in_flat = (vectors[:, flat] ** 2).sum(axis=1) > SHARE
    variance[in_flat | ~moved] = np.inf
    variance = variance[:p]
    std = np.sqrt(np.clip(variance, 0.0, None)) * scale
    with np.errstate(invalid="ignore", divide="ignore"):
        deviation = np.sqrt(variance)
        correlation = covariance[:p, :p] / np.outer(deviation, deviation)
    correlation[~np.isfinite(correlation)] = np.nan
    np.fill_diagonal(correlation, np.where(np.isfinite(variance), 1.0, np.nan))
    return theta[:p] * scale, std, np.clip(correlation, -1.0, 1.0)


def _determined(
    parameters: Sequence[FitParameter],
    values: NDArray[np.float64],
    std: NDArray[np.float64],
    correlation: NDArray[np.float64],
) -> list[str]:
    reasons = []
    for i, item in enumerate(parameters):
        others = [
            (abs(float(correlation[i, j])), parameters[j].key)
            for j in range(len(parameters))
            if j != i and np.isfinite(correlation[i, j])
        ]
        worst = max(others, default=(0.0, ""))
        if not np.isfinite(std[i]):
            reasons.append("the data do not move it (a flat direction)")
        elif std[i] >= abs(values[i]):
            reasons.append(f"its standard error {std[i]:.3g} {item.unit} exceeds its value")
        elif worst[0] > CORRELATION_LIMIT:
            reasons.append(f"correlated {worst[0]:.3f} with {worst[1]}")
        else:
            reasons.append("")
    return reasons
