"""Output-error fit: a perturbed system's parameters recovered from its noisy record."""

from __future__ import annotations

import numpy as np
import pytest

from smismo.errors import ParameterError
from smismo.identify import Record, record_from_columns
from smismo.identify.fit import DEFAULT_KEYS, fit_parameters, fit_record, with_values
from smismo.identify.replay import Replay
from smismo.params import SystemParameters
from smismo.trim import steady_state

SYSTEM = SystemParameters()
PARAMETERS = fit_parameters(SYSTEM, DEFAULT_KEYS)
TRUTH = [60_000.0, 150.0, 1.2e9, SYSTEM.piston_valve.nominal_flow * 1.2,
         SYSTEM.rod_valve.nominal_flow * 0.85]  # fmt: skip
"""Each default parameter 15-33 % off the thesis value."""
NOISE = np.array([20e-6, 0.5e-3, 0.3e5, 0.3e5])
"""Sensor noise: x_p 20 um, v 0.5 mm/s, p_p and p_r 0.3 bar."""


def _record(system: SystemParameters, seed: int, duration: float, force: float = 50e3,
            moving: bool = True) -> Record:  # fmt: skip
    """Valve steps every 0.5 s, in and out in turn, through ``system``, with sensor noise."""
    rng = np.random.default_rng(seed)
    time = np.arange(0.0, duration, 1e-3)
    step = (time // 0.5).astype(int)
    sign = np.where(np.arange(step.max() + 1) % 2 == 0, 1.0, -1.0)
    levels = rng.uniform(0.15, 0.7, size=(step.max() + 1, 2)) * sign[:, None]
    commands = levels[step] if moving else np.zeros((time.size, 2))
    columns = {"time": time, "x_vp": commands[:, 0], "x_vr": commands[:, 1],
               "F_ext": np.full(time.size, force)}  # fmt: skip
    if moving:
        start = steady_state(system, openings=(0.3, 0.3), external_force=force)
        at_rest = {"x_p": start.position, "v": start.velocity, "p_p": start.piston_pressure,
                   "p_r": start.rod_pressure}  # fmt: skip
    else:  # both valves closed, the load held by the pressures: nothing moves
        cylinder = system.cylinder
        rod = 20e5
        piston = (force + rod * cylinder.rod_area) / cylinder.piston_area
        at_rest = {"x_p": cylinder.mid_stroke, "v": 0.0, "p_p": piston, "p_r": rod}
    base = record_from_columns(
        {**columns, **{k: np.full(time.size, v) for k, v in at_rest.items()}}
    )
    states = Replay(base, segment=1e9).run(system)[:, :4]
    measured = states + rng.normal(size=states.shape) * NOISE
    names = ("x_p", "v", "p_p", "p_r")
    return record_from_columns({**columns, **dict(zip(names, measured.T, strict=True))})


@pytest.mark.slow
def test_the_parameters_of_a_perturbed_system_are_recovered_within_their_errors() -> None:
    truth = with_values(SYSTEM, PARAMETERS, TRUTH)
    result = fit_record(SYSTEM, _record(truth, seed=1, duration=10.0))
    z = (result.values - np.array(TRUTH)) / result.std
    assert np.all(np.abs(z) < 3.0), dict(zip(DEFAULT_KEYS, z.round(2), strict=True))
    assert result.determined == [""] * len(DEFAULT_KEYS)
    assert min(result.fit_percent.values()) > 95.0
    for name, level in zip(("x_p", "v", "p_p", "p_r"), NOISE, strict=True):
        assert result.noise[name] == pytest.approx(level, rel=0.1)  # the noise, recovered
    assert np.allclose(np.diag(result.correlation), 1.0)
    assert result.system.load.viscous_friction == result.values[0]
    validation = _record(truth, seed=2, duration=6.0)
    predicted = Replay(validation).run(result.system)
    assert np.nanmax(np.abs(predicted[:, 2] - validation.piston_pressure)) < 3e5  # 3 bar


def test_a_record_without_motion_determines_nothing_it_is_not_shown() -> None:
    truth = with_values(SYSTEM, PARAMETERS, TRUTH)
    keys = ("load.viscous_friction", "load.coulomb_friction", "piston_valve.nominal_flow")
    result = fit_record(SYSTEM, _record(truth, seed=3, duration=4.0, moving=False), keys=keys)
    assert all(result.determined), result.determined  # reported, not returned as known
    assert "flat direction" in result.determined[2]  # closed valves: their flow has no effect
    assert not np.isfinite(result.std[2])
    finite = result.correlation[np.isfinite(result.correlation)]
    assert np.all(np.abs(finite) <= 1.0)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        (("load.viscosity",), "not a numeric parameter"),
        (("pump.pressure",), "not a parameter key"),
        (("load.mass", "load.mass"), "named twice"),
        ((), "nothing to fit"),
    ],
)
def test_keys_that_are_no_parameter_are_refused(keys: tuple[str, ...], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        fit_parameters(SYSTEM, keys)
