"""Coupled metering: both valves on one command, the 4/3 valve's baseline."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smismo.control.coupled import coupled_lqi, coupled_operating_point
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate

SYSTEM = SystemParameters()


def test_the_coupled_steady_state_opens_both_valves_alike() -> None:
    op = coupled_operating_point(SYSTEM, OperatingCondition())
    assert op.piston_opening == op.rod_opening > 0.0
    assert op.velocity == pytest.approx(OperatingCondition().velocity, rel=1e-9)
    retracting = coupled_operating_point(SYSTEM, OperatingCondition(velocity=-0.03))
    assert retracting.piston_opening == retracting.rod_opening < 0.0


@pytest.mark.parametrize("anti_windup", [False, True])
def test_the_coupled_lqi_commands_both_valves_alike_and_tracks(anti_windup: bool) -> None:
    scenario = preset("thesis-horizontal")
    controller = coupled_lqi(
        SYSTEM, OperatingCondition(), sample_time=scenario.sample_time, anti_windup=anti_windup
    )
    assert controller.name == "lqi-coupled" and controller.order == 1
    result = simulate(SYSTEM, controller, scenario)
    assert result.completed == scenario.samples
    np.testing.assert_array_equal(result.command[:, 0], result.command[:, 1])
    error = result.velocity - result.velocity_reference
    assert np.sqrt(np.mean(error**2)) < 0.012  # the SMISMO LQI's is 0.0088 m/s here
    assert abs(error[-2000:].mean()) < 1e-3  # the integrator removes the offset


def test_a_motion_the_coupled_valve_cannot_hold_is_refused() -> None:
    with pytest.raises(UnreachableOperatingPoint, match="full opening is too little"):
        coupled_operating_point(SYSTEM, OperatingCondition(velocity=0.5))
    with pytest.raises(ParameterError, match="velocity = 0"):
        coupled_operating_point(SYSTEM, dataclasses.replace(OperatingCondition(), velocity=0.0))
