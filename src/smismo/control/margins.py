"""Robustness margins of a realised controller on the sampled linear model.

The loop is broken at the plant input (the valve commands) with every other signal as in
operation: ``L_i(z) = -K_y(z) P(z)``, with ``P(z)`` the zero-order-hold model from the
commands to the measured ``[v, p_p, p_r]`` and ``K_y(z)`` the realisation from the
measurements to the commands. The peak of the input sensitivity
``S_i = (I + L_i)^-1`` bounds what the loop tolerates at once in both valves: every
simultaneous gain change in ``[1 / (1 + 1 / M_s), 1 / (1 - 1 / M_s)]`` and every phase
change up to ``2 arcsin(1 / (2 M_s))`` (the disk margin of ``M_s``).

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

__all__ = ["LoopMargins", "guaranteed_margins", "loop_margins"]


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
    """

    input_peak: float
    output_peak: float
    gain_margin: tuple[float, float]
    phase_margin: float
    peak_frequency: float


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
    return LoopMargins(input_peak, output_peak, guaranteed, phase, peak_at)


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
