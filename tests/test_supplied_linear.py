"""Operating points and linear models of an axis on a supply of its own."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest

from smismo import plant
from smismo.cli import main
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.linear import linearise, modes
from smismo.params import SystemParameters
from smismo.plant.line_jacobian import line_state_names, supplied_jacobian
from smismo.plant.machine import machine_derivatives
from smismo.plant.supply import supply_constants
from smismo.supplied import SuppliedPoint, find_supplied_point, linearise_supplied
from smismo.units import BAR

KINDS = ("pressure-compensated", "load-sensing", "fixed-relief", "accumulator")
MOTIONS = ((0.03, 100e3), (-0.03, 100e3), (0.03, 10e3))


def _system(kind: str, spool_dynamics: bool = False) -> SystemParameters:
    system = SystemParameters()
    return dataclasses.replace(
        system,
        supply=dataclasses.replace(system.supply, kind=kind),
        model=dataclasses.replace(system.model, spool_dynamics=spool_dynamics),
    )


def _point(kind: str, velocity: float, force: float, spool: bool = False) -> SuppliedPoint:
    return find_supplied_point(
        _system(kind, spool), velocity=velocity, external_force=force, rod_pressure=20e5
    )


def _rates(
    point: SuppliedPoint, axis: np.ndarray, line: np.ndarray, command: np.ndarray
) -> np.ndarray:
    """The machine's derivatives of one axis and its line (the simulation's physics)."""
    system = point.system
    s = supply_constants(system.supply, system.fluid.atmospheric_pressure)
    c = plant.plant_constants(point.axis.system)
    n = axis.size
    d_axes, d_line = np.zeros((1, 1, n)), np.zeros((1, 3))
    power, machine = np.zeros((1, 1, 12)), np.zeros((1, 3))
    machine_derivatives(
        axis[None, :].copy(), line[:3].copy(), point.line()[3], command[None, :].copy(),
        np.array([[point.axis.external_force]]), 0, (c,), s, np.nan, 0, d_axes, d_line,
        power, machine,
    )  # fmt: skip
    return np.concatenate([d_axes[0, 0], d_line[0, : len(line_state_names(s))]])


@pytest.mark.parametrize("spool", [False, True])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("velocity", "force"), MOTIONS)
def test_the_point_is_a_steady_state_of_the_machine(
    kind: str, velocity: float, force: float, spool: bool
) -> None:
    point = _point(kind, velocity, force, spool)
    rates = _rates(point, point.axis.state(), point.line(), point.axis.command())
    assert rates[0] == pytest.approx(velocity, rel=1e-12)  # x_p moves at v
    scale = np.array([1.0, 1e7, 1e7] + [1.0] * (rates.size - 3))  # m/s^2, Pa/s, ...
    assert np.all(np.abs(rates[1:]) <= 1e-6 * scale[: rates.size - 1])


@pytest.mark.parametrize("spool", [False, True])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("velocity", "force"), MOTIONS)
def test_the_jacobian_is_the_machine_s_by_central_differences(
    kind: str, velocity: float, force: float, spool: bool
) -> None:
    point = _point(kind, velocity, force, spool)
    system = point.system
    s = supply_constants(system.supply, system.fluid.atmospheric_pressure)
    axis, line, command = point.axis.state(), point.line(), point.axis.command()
    a, b, _ = supplied_jacobian(
        axis, command, point.axis.external_force, line, plant.plant_constants(point.axis.system), s
    )
    n, m = axis.size, len(line_state_names(s))
    x0 = np.concatenate([axis, line[:m]])

    def rates(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        moved = line.copy()
        moved[:m] = x[n:]
        return _rates(point, x[:n], moved, u)

    numeric_a = np.empty_like(a)
    for j in range(n + m):
        h = max(abs(x0[j]) * 1e-6, 1e-9)
        up, down = x0.copy(), x0.copy()
        up[j] += h
        down[j] -= h
        numeric_a[:, j] = (rates(up, command) - rates(down, command)) / (2.0 * h)
    numeric_b = np.empty_like(b)
    for j in range(2):
        up, down = command.copy(), command.copy()
        up[j] += 1e-7
        down[j] -= 1e-7
        numeric_b[:, j] = (rates(x0, up) - rates(x0, down)) / 2e-7
    row_scale = np.abs(a).max(axis=1, keepdims=True)
    assert np.all(np.abs(a - numeric_a) <= 1e-6 * row_scale)
    assert np.abs(b - numeric_b).max() <= 1e-6 * np.abs(b).max()


def test_on_the_constant_source_it_is_the_axis_model() -> None:
    point = _point("constant", 0.03, 100e3)
    model, axis = (
        linearise_supplied(point, include_load=True),
        linearise(point.axis, include_load=True),
    )
    assert model.state_labels == axis.state_labels
    assert np.array_equal(model.A, axis.A) and np.array_equal(model.B, axis.B)
    assert point.line_pressure == SystemParameters().supply.supply_pressure


def test_load_sensing_holds_its_margin_over_the_load_and_adds_its_modes() -> None:
    point = _point("load-sensing", 0.03, 100e3)
    supply = point.system.supply
    margin = point.line_pressure - point.axis.piston_pressure
    assert supply.margin <= margin <= supply.margin + supply.regulation_band
    assert point.signal_pressure == point.axis.piston_pressure
    assert point.draw == pytest.approx(point.axis.piston_flow, rel=1e-12)
    model = linearise_supplied(point)
    assert model.state_labels == ["v", "p_p", "p_r", "p_s", "displacement", "p_ls"]
    poles = modes(model)
    assert np.all(poles.poles.real < 0.0)
    # the line's modes are faster than the axis' and move the axis' own
    axis = modes(linearise(point.axis)).natural_frequency
    assert poles.natural_frequency[-1] > 2.0 * axis[-1]
    assert not np.allclose(poles.natural_frequency[:3], axis, rtol=1e-3)


def test_the_fixed_pump_spills_over_its_relief() -> None:
    point = _point("fixed-relief", 0.03, 100e3)
    supply = point.system.supply
    delivered = supply.volumetric_efficiency * supply.pump_flow
    assert point.draw + point.relief_flow == pytest.approx(delivered, rel=1e-12)
    assert point.line_pressure > supply.supply_pressure  # the relief cracks at p_s


def test_the_accumulator_is_taken_at_a_given_line_pressure() -> None:
    system = _system("accumulator")
    point = find_supplied_point(system, velocity=0.03, external_force=100e3,
                                rod_pressure=20e5, line_pressure=205.0 * BAR)  # fmt: skip
    assert point.line_pressure == 205.0 * BAR
    assert 0.0 < point.line()[3] == point.displacement < 1.0
    with pytest.raises(ParameterError, match=r"line_pressure = 150 bar is out of range: allowed"):
        find_supplied_point(system, velocity=0.03, external_force=100e3,
                            rod_pressure=20e5, line_pressure=150.0 * BAR)  # fmt: skip
    with pytest.raises(ParameterError, match="for the accumulator only"):
        find_supplied_point(_system("load-sensing"), velocity=0.03, external_force=100e3,
                            rod_pressure=20e5, line_pressure=150.0 * BAR)  # fmt: skip


def test_a_pump_too_small_for_the_draw_is_an_unreachable_point() -> None:
    system = _system("load-sensing")
    small = dataclasses.replace(system, supply=dataclasses.replace(system.supply,
                                                                   pump_flow=1e-4))  # fmt: skip
    with pytest.raises(UnreachableOperatingPoint, match="more than the pump delivers"):
        find_supplied_point(small, velocity=0.03, external_force=100e3, rod_pressure=20e5)


def test_smismo_analyse_supply_prints_and_writes_every_kind(tmp_path: Path) -> None:
    out = tmp_path / "supply"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["analyse", "supply", "--out", str(out), "--json"]) == 0
    numbers = json.loads(printed.getvalue())
    assert set(numbers["points"]) == {"constant", *KINDS}
    sensing = numbers["points"]["load-sensing"]
    assert sensing["p_s"] == pytest.approx(_point("load-sensing", 0.03, 100e3).line_pressure)
    assert len(numbers["poles"]["load-sensing"]) == 6
    with (out / "supply_point.csv").open(newline="") as stream:
        rows = list(csv.reader(stream))
    assert rows[0][:2] == ["supply", "p_s [Pa]"] and len(rows) == 6
    assert (out / "supply_poles.png").stat().st_size > 0


@pytest.mark.parametrize("kind", ["pressure-compensated", "load-sensing", "accumulator"])
def test_at_rest_the_variable_pump_stands_by_at_zero_displacement(kind: str) -> None:
    point = find_supplied_point(_system(kind), velocity=0.0, external_force=100e3,
                                rod_pressure=20e5)  # fmt: skip
    assert point.draw == 0.0
    assert point.displacement == 0.0
    supply = point.system.supply
    if kind == "load-sensing":  # no valve open to the line: its standby over the tank
        assert point.signal_pressure == supply.tank_pressure
        assert point.line_pressure == pytest.approx(
            supply.tank_pressure + supply.margin + supply.regulation_band, rel=1e-12
        )
    rates = _rates(point, point.axis.state(), point.line(), point.axis.command())
    assert np.all(np.abs(rates[1:]) <= 1e-6 * 1e7)
    assert np.all(np.isfinite(linearise_supplied(point).A))
