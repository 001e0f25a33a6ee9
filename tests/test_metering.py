"""Independent-metering modes: their steady ranges against hand calculations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smismo.analysis.mode_ranges import (
    MODES,
    admissible,
    float_velocity,
    force_range,
    mode_map,
    pressure_ranges,
    pump_flow,
)
from smismo.errors import ParameterError
from smismo.params import SystemParameters

SYSTEM = SystemParameters()
BAR = 1e5
# The thesis' cylinder and valves by hand (docs: *The model*): D = 140 mm, d = 90 mm, Q_n = 40 l/min
# at 35 bar; p_s = 210 bar, p_t = 3 bar; B_v = 45 kN s/m, F_c = 200 N; cavitation at 0.1 bar
# absolute, 1 bar atmosphere; the margin 1 bar.
A_P = math.pi * 0.07**2
A_R = math.pi * (0.07**2 - 0.045**2)
K_V = 40e-3 / 60 / math.sqrt(35 * BAR)
P_S, P_T = 210 * BAR, 3 * BAR
P_MIN = 0.1 * BAR + 1 * BAR - 1 * BAR
P_MAX = 1.1 * P_S


def _drops(v: float) -> tuple[float, float]:
    return (A_P * v / K_V) ** 2, (A_R * v / K_V) ** 2


def test_high_side_regeneration_by_hand() -> None:
    """Extending at 30 mm/s with both chambers on supply: the largest load it lifts."""
    v = 0.03
    drop_p, drop_r = _drops(v)  # 16.8 and 5.78 bar
    highest = A_P * (P_S - drop_p) - A_R * (P_S + drop_r) - 45e3 * v - 200.0
    assert highest == pytest.approx(100.97e3, abs=10.0)  # N, written out: 101 kN
    assert force_range("high-side regeneration", SYSTEM, v)[1] == pytest.approx(highest, rel=1e-9)
    assert pump_flow("high-side regeneration", SYSTEM, v) == pytest.approx((A_P - A_R) * v)
    share = (A_P - A_R) / A_P
    assert 0.412 < share < 0.414  # 41 % of the flow
    assert admissible("high-side regeneration", SYSTEM, 100e3, v)
    assert not admissible("high-side regeneration", SYSTEM, 102e3, v)
    assert admissible("extension", SYSTEM, 102e3, v)


def test_powered_extension_by_hand() -> None:
    v = 0.05
    drop_p, drop_r = _drops(v)
    highest = A_P * (P_S - drop_p) - A_R * (P_T + drop_r) - 45e3 * v - 200.0
    lowest = A_P * P_MIN - A_R * P_MAX - 45e3 * v - 200.0
    low, high = force_range("extension", SYSTEM, v)
    assert (low, high) == pytest.approx((lowest, highest), rel=1e-9)
    (_, p_high), (r_low, _) = pressure_ranges("extension", SYSTEM, v)
    assert p_high == pytest.approx(P_S - drop_p) and r_low == pytest.approx(P_T + drop_r)


def test_lowering_a_vertical_load_from_tank_by_hand() -> None:
    """Retracting at 20 mm/s, both chambers on tank (low-side regeneration): no pump flow."""
    system = SYSTEM.with_mounting(vertical=True)
    v = -0.02
    drop_p, drop_r = _drops(v)  # 7.3 and 2.6 bar
    weight = 12e3 * 9.81
    lowest = A_P * (P_T + drop_p) - A_R * (P_T - drop_r) - 45e3 * v + 200.0 - weight
    low, _ = force_range("low-side regeneration, retracting", system, v)
    assert low == pytest.approx(lowest, rel=1e-3)  # g as the params give it
    assert low == pytest.approx(-101e3, abs=1e3)  # N: the weight overruns up to 101 kN upwards
    assert pump_flow("low-side regeneration, retracting", system, v) == 0.0
    # faster, the rod chamber would have to fill below the cavitation margin
    assert math.isnan(force_range("low-side regeneration, retracting", system, -0.03)[0])


def test_float_drifts_with_the_area_difference_at_tank_pressure() -> None:
    """No load: 3 bar on both sides push (A_p - A_r) 3 bar = 1.9 kN out."""
    v = float_velocity(SYSTEM, 0.0)
    assert v > 0
    drop_p, drop_r = _drops(v)
    net = A_P * (P_T - drop_p) - A_R * (P_T + drop_r) - 45e3 * v - 200.0
    assert net == pytest.approx(0.0, abs=1.0)  # N: the force balance holds
    assert float_velocity(SYSTEM, 50e3) < 0 < float_velocity(SYSTEM, -50e3)


def test_the_map_agrees_with_the_ranges_and_knows_directions() -> None:
    velocities = np.linspace(-0.1, 0.1, 21)
    forces = np.linspace(-200e3, 300e3, 26)
    chart = mode_map(SYSTEM, velocities, forces)
    assert set(chart.holds) == set(MODES)
    assert not chart.holds["extension"][:, velocities < 0].any()
    assert not chart.holds["retraction"][:, velocities > 0].any()
    j = int(np.argmin(np.abs(velocities - 0.03)))
    low, high = force_range("high-side regeneration", SYSTEM, float(velocities[j]))
    assert np.array_equal(
        chart.holds["high-side regeneration"][:, j], (forces >= low) & (forces <= high)
    )
    with pytest.raises(ParameterError, match="extending"):
        force_range("extension", SYSTEM, -0.01)
    with pytest.raises(ParameterError, match="allowed"):
        force_range("boost", SYSTEM, 0.01)


def test_the_command_writes_the_map_and_the_ranges(
    capsys: pytest.CaptureFixture[str], tmp_path: object
) -> None:
    import csv
    import json
    from pathlib import Path

    from smismo.cli import main

    out = Path(str(tmp_path)) / "metering"
    assert main(["analyse", "metering", "--out", str(out), "--json"]) == 0
    numbers = json.loads(capsys.readouterr().out)
    high_side = numbers["modes"]["high-side regeneration"]
    j = min(
        range(len(high_side["velocity_m_s"])),
        key=lambda i: abs(high_side["velocity_m_s"][i] - 0.03),
    )
    v = high_side["velocity_m_s"][j]
    assert high_side["force_max_N"][j] == pytest.approx(
        force_range("high-side regeneration", SYSTEM, v)[1]
    )
    assert high_side["force_min_N"][0] is None  # retracting: not this mode
    rows = list(csv.DictReader((out / "metering.csv").open()))
    assert len(rows) == len(high_side["velocity_m_s"])
    assert (out / "metering_map.png").stat().st_size > 0 and (out / "metering_map.svg").exists()
    assert main(["analyse", "metering", "--max-velocity", "-1", "--out", str(out) + "2"]) == 2
