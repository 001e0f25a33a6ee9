"""A record replayed through the compiled plant: the solve_ivp reference's trajectory."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smismo.identify import Record, record_from_columns
from smismo.identify.replay import Replay, replay, shooting_segments
from smismo.openloop import integrate_interval
from smismo.params import SystemParameters
from smismo.plant import plant_constants
from smismo.trim import steady_state

SYSTEM = SystemParameters()


def _record(system: SystemParameters, time: np.ndarray, commands: np.ndarray,
            force: float = 100e3) -> Record:  # fmt: skip
    """The reference solver's run of ``commands`` held between the samples, as a record."""
    start = steady_state(system, openings=(0.5, 0.25), external_force=force)
    constants = plant_constants(system)
    measured = np.empty((time.size, 4))
    x = start.state()
    for k in range(time.size):
        measured[k] = x[:4]
        if k + 1 < time.size:
            x = integrate_interval(constants, x, commands[k], force, time[k : k + 2],
                                   rtol=1e-11)[-1]  # fmt: skip
    return record_from_columns(
        {"time": time, "x_vp": commands[:, 0], "x_vr": commands[:, 1], "x_p": measured[:, 0],
         "v": measured[:, 1], "p_p": measured[:, 2], "p_r": measured[:, 3],
         "F_ext": np.full(time.size, force)},
    )  # fmt: skip


def _commands(time: np.ndarray, seed: int) -> np.ndarray:
    levels = np.random.default_rng(seed).uniform(0.2, 0.6, size=(16, 2))
    levels[0] = [0.5, 0.25]  # the start's openings: spools at rest at the first command
    chosen: np.ndarray = levels[np.minimum((time // 0.25).astype(int), 15)]
    return chosen


@pytest.mark.parametrize("spools", [False, True])
def test_the_replay_is_the_reference_solver_s_run(spools: bool) -> None:
    system = dataclasses.replace(
        SYSTEM, model=dataclasses.replace(SYSTEM.model, spool_dynamics=spools)
    )
    time = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    record = _record(system, time, _commands(time, 1))  # the reference with the same model
    replayed = replay(system, record, segment=10.0)
    assert replayed.shape == (time.size, 8 if spools else 4)
    scale = np.array([1e-3, 1e-3, 1e5, 1e5])  # mm, mm/s, bar
    error = np.abs(replayed[:, :4] - record.measured()) / scale
    assert np.nanmax(error) < 0.05, np.nanmax(error, axis=0)  # within 0.05 mm, mm/s, bar


def test_uneven_sampling_is_replayed_at_its_own_time_stamps() -> None:
    rng = np.random.default_rng(3)
    time = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, size=1500))
    time -= time[0]
    record = _record(SYSTEM, time, _commands(time, 2))
    replayed = replay(SYSTEM, record, segment=10.0)
    error = np.abs(replayed[:, :4] - record.measured()) / [1e-3, 1e-3, 1e5, 1e5]
    assert np.nanmax(error) < 0.05


def test_pieces_restart_from_the_measured_state_and_a_gap_splits_them() -> None:
    time = np.concatenate([np.arange(0.0, 1.2, 1e-3), 1.5 + np.arange(0.0, 0.6, 1e-3)])
    record = _record(SYSTEM, np.arange(0.0, 2.1, 1e-3), _commands(np.arange(0.0, 2.1, 1e-3), 4))
    keep = np.isin(np.round(record.time, 9), np.round(time, 9))
    gapped = record_from_columns(
        {"time": record.time[keep], "x_vp": record.commands[keep, 0],
         "x_vr": record.commands[keep, 1], "x_p": record.position[keep],
         "p_p": record.piston_pressure[keep], "p_r": record.rod_pressure[keep]},
    )  # fmt: skip
    pieces = shooting_segments(gapped, 0.5)
    assert [(p.start, p.stop) for p in pieces] == [(0, 500), (500, 1200), (1200, 1800)]
    prepared = Replay(gapped, 0.5, force=100e3)
    states = prepared.run(SYSTEM)
    for piece in pieces:  # each starts where it was measured (velocity from the position)
        assert states[piece.start, 0] == gapped.position[piece.start]
        assert states[piece.start, 2] == gapped.piston_pressure[piece.start]
    np.testing.assert_allclose(states[:, 0], gapped.position, atol=5e-5)  # start v estimated


def test_a_diverging_piece_leaves_nan_to_its_end_only() -> None:
    time = np.arange(0.0, 1.0 + 5e-4, 1e-3)
    record = _record(SYSTEM, time, _commands(time, 5))
    broken = dataclasses.replace(record, piston_pressure=record.piston_pressure.copy())
    broken.piston_pressure[500] = np.nan  # the second piece starts from a state that is none
    states = replay(SYSTEM, broken, segment=0.5)
    assert np.isfinite(states[:500]).all()
    assert np.isnan(states[501:]).all()
