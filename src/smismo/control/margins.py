"""Robustness margins of a realised controller on the sampled linear model.

The loop is broken at the plant input (the valve commands) with every other signal as in
operation: ``L_i(z) = -K_y(z) P(z)``, with ``P(z)`` the zero-order-hold model from the
commands to the measured ``[v, p_p, p_r]`` and ``K_y(z)`` the realisation from the
measurements to the commands. The peak of the input sensitivity
``S_i = (I + L_i)^-1`` bounds what the loop tolerates at once in both valves: every
simultaneous gain change in ``[1 / (1 + 1 / M_s), 1 / (1 - 1 / M_s)]`` and every phase
change up to ``2 arcsin(1 / (2 M_s))`` (the disk margin of ``M_s``).

What a real axis adds is checked on the sampled closed loop itself (its eigenvalues): the
largest delay of every measurement (:func:`delay_margin`), the factor on the valves'
gain at which it goes unstable (:func:`gain_limit`) and the dead band that factor allows
(:func:`dead_band_margin`).

Examples
--------
>>> from smismo.control import design, design_model, realise
>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> margins = loop_margins(realise(design("lqi", design_model(op))))
>>> 1.0 <= margins.input_peak < 3.0
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo.control.controller import Controller

__all__ = [
    "LoopMargins",
    "dead_band_margin",
    "delay_margin",
    "gain_limit",
    "guaranteed_margins",
    "loop_margins",
]


@dataclass(frozen=True, slots=True)
class LoopMargins:
    """Sensitivity peaks and the margins they guarantee.

    Attributes
    ----------
    input_peak : float
        max over frequency of the largest singular value of S_i [-].
    output_peak : float
        The same of the output sensitivity ``(I + P K)^-1`` over the measurements, with
        v, p_p and p_r scaled by |v| (at least 1 mm/s) and p_s [-].
    gain_margin : tuple of float
        Guaranteed simultaneous gain factors (low, high) at the plant input [-].
    phase_margin : float
        Guaranteed simultaneous phase change [deg].
    peak_frequency : float
        Where the input sensitivity peaks [rad/s].
    delay_margin : float
        The largest delay of every measurement the sampled loop tolerates [s]
        (:func:`delay_margin`).
    gain_limit : float
        The factor on both valves' commands at which the sampled loop goes unstable [-]
        (:func:`gain_limit`).
    dead_band_margin : float
        The largest valve dead band the gain margin allows at the operating point [-]
        (:func:`dead_band_margin`: the gain beyond the band only).
    """

    input_peak: float
    output_peak: float
    gain_margin: tuple[float, float]
    phase_margin: float
    peak_frequency: float
    delay_margin: float = math.nan
    gain_limit: float = math.nan
    dead_band_margin: float = math.nan


def loop_margins(
    controller: Controller, frequencies: NDArray[np.float64] | None = None
) -> LoopMargins:
    """Margins of ``controller`` on its design model (at mid-stroke for a scheduled one).

    Parameters
    ----------
    controller : Controller
    frequencies : ndarray, optional
        [rad/s], up to the Nyquist frequency; 600 log-spaced ones by default.
    """
    model = controller.design.model
    t = controller.sample_time
    a_d, b_d = model.discrete(t)
    omega = np.logspace(-1.0, math.log10(math.pi / t), 600) if frequencies is None else frequencies
    a, b, c, d, _ = controller.at(model.operating_point.position)
    scale = model.state_scale()
    b_y, d_y = b[:, :3], d[:, :3]
    input_peak, output_peak, peak_at = 0.0, 0.0, omega[0]
    for w in omega:
        z = complex(math.cos(w * t), math.sin(w * t))
        plant = np.linalg.solve(z * np.eye(3) - a_d, b_d)  # (3, 2): commands -> measurements
        gain = d_y + (c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b_y) if a.size else 0.0)
        loop_input = -gain @ plant  # (2, 2)
        loop_output = -plant @ gain  # (3, 3)
        s_i = np.linalg.svd(np.linalg.inv(np.eye(2) + loop_input), compute_uv=False)[0]
        output = np.linalg.inv(np.eye(3) + loop_output) * scale[None, :] / scale[:, None]
        s_o = np.linalg.svd(output, compute_uv=False)[0]
        if s_i > input_peak:
            input_peak, peak_at = float(s_i), float(w)
        output_peak = max(output_peak, float(s_o))
    guaranteed, phase = guaranteed_margins(input_peak)
    limit = gain_limit(controller)
    return LoopMargins(
        input_peak, output_peak, guaranteed, phase, peak_at, delay_margin(controller), limit,
        _tolerated_dead_band(limit),
    )  # fmt: skip


def guaranteed_margins(peak: float) -> tuple[tuple[float, float], float]:
    """What a sensitivity peak ``M_s`` [-] guarantees: gain factors (low, high), phase [deg].

    Every simultaneous gain change in ``[1 / (1 + 1 / M_s), 1 / (1 - 1 / M_s)]`` and every
    phase change up to ``2 arcsin(1 / (2 M_s))`` (the disk margin).

    >>> guaranteed_margins(1.0)
    ((0.5, inf), 60.00000000000001)
    """
    inverse = 1.0 / peak
    low = 1.0 / (1.0 + inverse)
    high = 1.0 / (1.0 - inverse) if inverse < 1.0 else math.inf
    return (low, high), math.degrees(2.0 * math.asin(min(1.0, 0.5 * inverse)))


_Parts = tuple[NDArray[np.float64], ...]
"""The sampled plant ``(A_d, B_d)`` and the law ``(A, B_y, C, D_y)`` of a loop."""


def _parts(controller: Controller) -> _Parts:
    """The sampled design model and the law at its operating point (computed once)."""
    model = controller.design.model
    a_d, b_d = model.discrete(controller.sample_time)
    a_c, b_c, c_c, d_c, _ = controller.at(model.operating_point.position)
    return a_d, b_d, a_c, b_c[:, :3], c_c, d_c[:, :3]


def _sampled_loop(parts: _Parts, delay: float, gain: float = 1.0) -> NDArray[np.float64]:
    """The sampled closed loop's transition with every measurement ``delay`` samples late.

    State ``[x_k, y_(k-1), ..., y_(k-d-1), z_k]`` of the design model ``x`` (``y = x``),
    the delay line and the controller (:func:`_parts`). A delay ``d + f`` reads
    ``(1 - f) y_(k-d) + f y_(k-d-1)``: the linear interpolation between instants of
    :func:`smismo.simulation.axis.sense`. ``gain`` multiplies both valves' commands.
    """
    a_d, b_d, a_c, b_y, c_c, d_y = parts
    whole = math.floor(delay)
    fraction = delay - whole
    taps = whole + 1
    n_z = a_c.shape[0]
    size = 3 + 3 * taps + n_z
    read = np.zeros((3, size))  # y_read = read @ state
    newer = slice(0, 3) if whole == 0 else slice(3 * whole, 3 * whole + 3)
    read[:, newer] += (1.0 - fraction) * np.eye(3)
    read[:, 3 * taps : 3 * taps + 3] += fraction * np.eye(3)
    command = gain * (d_y @ read)
    command[:, 3 + 3 * taps :] += gain * c_c
    loop = np.zeros((size, size))
    loop[:3, :3] = a_d
    loop[:3] += b_d @ command
    loop[3:6, :3] = np.eye(3)
    for tap in range(1, taps):
        loop[3 + 3 * tap : 6 + 3 * tap, 3 * tap : 3 * tap + 3] = np.eye(3)
    loop[3 + 3 * taps :] += b_y @ read
    loop[3 + 3 * taps :, 3 + 3 * taps :] += a_c
    return loop


def _stable(loop: NDArray[np.float64]) -> bool:
    return bool(np.max(np.abs(np.linalg.eigvals(loop))) < 1.0)


def delay_margin(controller: Controller, longest: float = 0.2) -> float:
    """The largest measurement delay [s] before the sampled closed loop goes unstable.

    The same delay on every measurement (``[v, p_p, p_r]``), on the design model at its
    operating point (at mid-stroke for a scheduled controller): the first delay at which
    the loop of :func:`_sampled_loop` has an eigenvalue on or outside the unit circle,
    found on whole samples, then quarter samples, then by bisection to 1e-4 samples (an
    unstable pocket between two stable whole-sample delays would be missed).
    ``0`` if the loop is unstable without delay; ``inf`` if it stays stable up to
    ``longest`` [s].

    Examples
    --------
    >>> from smismo.control.catalogue import build
    >>> from smismo.params import OperatingCondition, SystemParameters
    >>> margin = delay_margin(build("lqi", SystemParameters(), OperatingCondition()))
    >>> 0.001 < margin < 0.1
    True
    """
    t = controller.sample_time
    parts = _parts(controller)
    if not _stable(_sampled_loop(parts, 0.0)):
        return 0.0
    stable = 0.0
    for whole in range(1, math.ceil(longest / t) + 1):
        if not _stable(_sampled_loop(parts, float(whole))):
            unstable = float(whole)
            break
        stable = float(whole)
    else:
        return math.inf
    low = stable
    for quarter in (0.25, 0.5, 0.75):
        if not _stable(_sampled_loop(parts, stable + quarter)):
            unstable = stable + quarter
            break
        low = stable + quarter
    high = unstable
    while high - low > 1e-4:
        middle = 0.5 * (low + high)
        if _stable(_sampled_loop(parts, middle)):
            low = middle
        else:
            high = middle
    return low * t


def gain_limit(controller: Controller, highest: float = 100.0) -> float:
    """The smallest factor > 1 on both valves' commands at which the sampled loop goes unstable.

    On the design model at its operating point, without delay; ``inf`` if it stays
    stable up to ``highest`` [-]. Found on a geometric grid, then by bisection to 1e-4.
    """
    parts = _parts(controller)
    if not _stable(_sampled_loop(parts, 0.0)):
        return 1.0
    low = 1.0
    for high in np.geomspace(1.01, highest, 120):
        if not _stable(_sampled_loop(parts, 0.0, float(high))):
            break
        low = float(high)
    else:
        return math.inf
    high = float(high)
    while high / low - 1.0 > 1e-4:
        middle = math.sqrt(low * high)
        if _stable(_sampled_loop(parts, 0.0, middle)):
            low = middle
        else:
            high = middle
    return low


def dead_band_margin(controller: Controller) -> float:
    """The largest valve dead band [-] the loop's gain margin allows at its operating point.

    An overlapped spool's characteristic (:func:`smismo.plant.laws.overlap`) raises the
    valves' incremental gain beyond the band by ``1 / (1 - d)``: the loop stays stable
    while that stays below :func:`gain_limit` ``g``, so up to ``d = 1 - 1 / g`` (``1``:
    any). That is all the linear loop says, for operating points whose openings lie
    beyond the band. Within the band the valve passes no flow and the loop is open: where
    the openings cross it (a reversal, a hold at standstill) integral action winds up
    across it and the axis hunts, which only a simulation shows.
    """
    return _tolerated_dead_band(gain_limit(controller))


def _tolerated_dead_band(limit: float) -> float:
    return 1.0 if math.isinf(limit) else 1.0 - 1.0 / limit
