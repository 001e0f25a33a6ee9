"""The Jacobian of one axis on a supply line of its own (docs: *Supplies*, linear model).

The axis' rows are :func:`~smismo.plant.equations.jacobian` at the line's pressure ``p_s``,
with one more column: ``p_s`` moves the flow of each valve open to the line. The line's
rows linearise :func:`~smismo.plant.supply.supply_rates` with the axis' draw:

    dp_s/dt = (eta_v Q_max eps - Q_relief(p_s) - Q_axis(p_s, p_p, p_r, x_v)) / C(p_s)
    deps/dt = (clip(1 - (p_s - p_set) / dp_band, 0, 1) - eps) / tau_eps
    dp_ls/dt = (p_load - p_ls) / tau_ls

At a steady state the numerator of ``dp_s/dt`` is zero, so the slope of ``C`` drops out,
as the bulk modulus' slope does in the axis' rows. Which line states there are depends on
the kind (:func:`line_state_names`): the pressure for every dynamic kind, the displacement
for the variable pumps, the signal pressure for load sensing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo.plant.components import chamber_volumes, supplied_valve_flow_slopes, valve_openings
from smismo.plant.constants import PlantConstants, constants_with
from smismo.plant.equations import opening_slope, state_jacobian
from smismo.plant.fluid import bulk_modulus
from smismo.plant.supply import (
    CONSTANT,
    LOAD_SENSING,
    PRESSURE_COMPENSATED,
    SupplyConstants,
    line_capacitance,
    set_point,
)

__all__ = ["line_state_names", "supplied_jacobian"]


def line_state_names(s: SupplyConstants) -> tuple[str, ...]:
    """The line's states a linear model keeps for the supply ``s`` (SI units: Pa, -, Pa)."""
    if s.kind == CONSTANT:
        return ()
    if s.kind == LOAD_SENSING:
        return ("p_s", "displacement", "p_ls")
    if s.kind == PRESSURE_COMPENSATED:
        return ("p_s", "displacement")
    return ("p_s",)


def supplied_jacobian(
    state: NDArray[np.float64],
    command: NDArray[np.float64],
    f_ext: float,
    line: NDArray[np.float64],
    c: PlantConstants,
    s: SupplyConstants,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The Jacobians ``(A, B, E)`` of one axis and its line, the axis' states first.

    Parameters
    ----------
    state : ndarray, shape (n,)
        The axis' plant state (SI units).
    command : ndarray, shape (2,)
        Valve commands [-].
    f_ext : float
        External force [N].
    line : ndarray, shape (3,)
        ``[p_s, eps, p_ls]`` [Pa, -, Pa].
    c : PlantConstants
        The axis' constants (its own supply pressure is not used: the line's is).
    s : SupplyConstants

    Returns
    -------
    A : ndarray, shape (n + m, n + m)
        With the ``m`` line states of :func:`line_state_names` after the axis' ``n``.
    B : ndarray, shape (n + m, 2)
    E : ndarray, shape (n + m,)
    """
    state = np.ascontiguousarray(state, dtype=np.float64)
    command = np.ascontiguousarray(command, dtype=np.float64)
    p_s = float(line[0]) if s.kind != CONSTANT else s.supply_pressure
    at_line = constants_with(c, supply_pressure=p_s)
    n, m = state.shape[0], len(line_state_names(s))
    a, b, e = np.zeros((n + m, n + m)), np.zeros((n + m, 2)), np.zeros(n + m)
    a[:n, :n], b[:n, :], e[:n] = state_jacobian(state, command, f_ext, at_line)
    if m == 0:
        return a, b, e
    x_p, p_p, p_r = state[0], state[2], state[3]
    x_vp, x_vr = valve_openings(state, command, at_line)
    dq_p_dx, dq_p_dp, dq_r_dx, dq_r_dp = supplied_valve_flow_slopes(
        x_vp, x_vr, p_p, p_r, p_s, at_line
    )
    # A valve open to the line: its pressure drop is p_s - p_chamber, so dQ/dp_s = -dQ/dp.
    piston_fed, rod_fed = x_vp >= 0.0, x_vr < 0.0
    dq_p_ds = -dq_p_dp if piston_fed else 0.0
    dq_r_ds = -dq_r_dp if rod_fed else 0.0
    v_p, v_r = chamber_volumes(x_p, at_line)
    line_p = n
    a[2, line_p] = bulk_modulus(p_p, at_line) / v_p * dq_p_ds
    a[3, line_p] = -bulk_modulus(p_r, at_line) / v_r * dq_r_ds

    # The draw D = Q_p (piston fed) - Q_r (rod fed): dp_s/dt = (... - D) / C.
    capacitance = line_capacitance(p_s, s)
    relief_slope = s.relief_gain if p_s > s.relief_pressure else 0.0
    a[line_p, line_p] = -(relief_slope + (dq_p_ds if piston_fed else 0.0) - dq_r_ds) / capacitance
    a[line_p, 2] = -(dq_p_dp if piston_fed else 0.0) / capacitance
    a[line_p, 3] = (dq_r_dp if rod_fed else 0.0) / capacitance
    draw_x_vp = -(dq_p_dx if piston_fed else 0.0) / capacitance
    draw_x_vr = (dq_r_dx if rod_fed else 0.0) / capacitance
    if c.spool_dynamics:
        a[line_p, 4] = draw_x_vp * opening_slope(state[4], at_line)
        a[line_p, 6] = draw_x_vr * opening_slope(state[6], at_line)
    else:
        b[line_p, 0] = draw_x_vp * opening_slope(command[0], at_line)
        b[line_p, 1] = draw_x_vr * opening_slope(command[1], at_line)
    if m == 1:
        return a, b, e

    eps, p_ls = float(line[1]), float(line[2])
    line_eps = n + 1
    tau = s.displacement_time_constant
    if 0.0 < eps < 1.0:  # the geometric flow is clipped to [0, Q_max]
        a[line_p, line_eps] = s.volumetric_efficiency * s.pump_flow / capacitance
    wanted = 1.0 - (p_s - set_point(p_ls, np.nan, s)) / s.regulation_band
    regulating = 0.0 < wanted < 1.0
    a[line_eps, line_eps] = -1.0 / tau
    if regulating:
        a[line_eps, line_p] = -1.0 / (s.regulation_band * tau)
    if m == 2:
        return a, b, e

    line_ls = n + 2
    if regulating and p_ls + s.margin < s.supply_pressure:
        a[line_eps, line_ls] = 1.0 / (s.regulation_band * tau)
    a[line_ls, line_ls] = -1.0 / s.signal_time_constant
    # The load pressure is the highest chamber open to the line (the tank where none is).
    loads = [(s.tank_pressure, -1)]
    if x_vp > 0.0:
        loads.append((p_p, 2))
    if x_vr < 0.0:
        loads.append((p_r, 3))
    highest = max(loads)[1]
    if highest >= 0:
        a[line_ls, highest] = 1.0 / s.signal_time_constant
    return a, b, e
