"""An identification experiment: valve steps that excite what is fitted, safely.

Both valves step together every ``step`` seconds to a new level, in and out in turn, the
magnitudes drawn anew each time (so that friction is seen at many speeds, the valves' flow
gains at many openings and pressure drops, and the bulk modulus in every transient). Each
level is tried on the configured system before it is kept (a replay from where the last
one ended): one that would take the piston within ``margin`` of an end of the stroke, or a
chamber pressure outside [tank, supply], is drawn again smaller or the other way, and
after :data:`TRIES` refusals the valves close for that step. The result holds the
commands to play and the response the configured system predicts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo.errors import ParameterError
from smismo.identify.records import Record, record_from_columns
from smismo.identify.replay import Replay
from smismo.params import SystemParameters
from smismo.trim import find_operating_point

__all__ = ["TRIES", "Experiment", "design_experiment"]

TRIES = 12
"""Levels drawn for one step before the valves are closed for it."""


@dataclass(frozen=True, slots=True)
class Experiment:
    """An excitation and its predicted response.

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s], uniform.
    commands : ndarray, shape (N, 2)
        ``[x_vp, x_vr]`` to play [-].
    predicted : ndarray, shape (N, 4)
        ``[x_p, v, p_p, p_r]`` the configured system answers with (SI units).
    force : float
        The external force it was designed for [N].
    """

    time: NDArray[np.float64]
    commands: NDArray[np.float64]
    predicted: NDArray[np.float64]
    force: float

    def record(self) -> Record:
        """The predicted response as a record (what the rig should log)."""
        x = self.predicted
        return record_from_columns(
            {"time": self.time, "x_vp": self.commands[:, 0], "x_vr": self.commands[:, 1],
             "x_p": x[:, 0], "v": x[:, 1], "p_p": x[:, 2], "p_r": x[:, 3],
             "F_ext": np.full(self.time.size, self.force)},
            "<experiment>",
        )  # fmt: skip


def design_experiment(
    system: SystemParameters,
    duration: float,
    *,
    force: float = 0.0,
    step: float = 0.5,
    sample_time: float = 1e-3,
    low: float = 0.15,
    high: float = 0.7,
    margin: float = 0.1,
    seed: int = 0,
) -> Experiment:
    """Design an experiment of ``duration`` [s] for ``system`` (see the module notes).

    Parameters
    ----------
    system : SystemParameters
    duration : float
        [s], at least two steps.
    force : float
        External force during the experiment [N].
    step : float
        Time between level changes [s].
    sample_time : float
        Spacing of the commands [s].
    low, high : float
        Range of the valve openings' magnitude [-].
    margin : float
        Share of the stroke kept free at each end [-].
    seed : int
        Seed of the levels.
    """
    if not 2 * step <= duration <= 3600.0:
        raise ParameterError(
            f"duration = {duration:g} s is out of range: allowed [{2 * step:g}, 3600] s "
            f"(at least two steps of {step:g} s)"
        )
    if not 0.0 < low < high <= 1.0:
        raise ParameterError(f"openings [{low:g}, {high:g}]: need 0 < low < high <= 1")
    rng = np.random.default_rng(seed)
    middle = system.cylinder.mid_stroke
    start = find_operating_point(
        system, velocity=0.0, external_force=force, position=middle, rod_pressure=20e5
    )
    per_step = max(2, round(step / sample_time))
    steps = int(np.ceil(duration / step))
    state = start.state()
    time_step = np.arange(per_step + 1, dtype=np.float64) * sample_time
    commands: list[NDArray[np.float64]] = []
    predicted: list[NDArray[np.float64]] = []
    sign = 1.0
    for _ in range(steps):
        chosen = None
        for attempt in range(TRIES):
            magnitude = rng.uniform(low, high) * (0.5 ** (attempt // 4))
            level = np.array([sign, sign]) * magnitude * rng.uniform(0.8, 1.0, size=2)
            trial = _try(system, state, level, time_step, force)
            if _allowed(trial, system, margin):
                chosen = (level, trial)
                break
            sign = -sign
        if chosen is None:  # valves closed for this step, if that keeps to the limits
            level = np.zeros(2)
            trial = _try(system, state, level, time_step, force)
            if not _allowed(trial, system, margin):
                raise ParameterError(
                    f"no valve level keeps the piston {100 * margin:g} % off the stroke's "
                    f"ends and the pressures within [tank, supply] at t = "
                    f"{len(commands) * per_step * sample_time:g} s: try a smaller load or "
                    "shorter steps"
                )
            chosen = (level, trial)
        level, trial = chosen
        commands.append(np.tile(level, (per_step, 1)))
        predicted.append(trial[:-1, :4])
        state = trial[-1].copy()
        sign = -sign
    time = np.arange(steps * per_step, dtype=np.float64) * sample_time
    return Experiment(time, np.vstack(commands), np.vstack(predicted), float(force))


def _allowed(trial: NDArray[np.float64], system: SystemParameters, margin: float) -> bool:
    """Whether a step keeps off the stroke's ends and within [tank, supply]."""
    if not np.isfinite(trial).all():
        return False
    stroke = system.cylinder.stroke
    position, pressures = trial[:, 0], trial[:, 2:4]
    inside = margin * stroke <= position.min() <= position.max() <= (1 - margin) * stroke
    supply = system.supply
    return bool(inside and supply.tank_pressure <= pressures.min() <= pressures.max()
                <= supply.supply_pressure)  # fmt: skip


def _try(system: SystemParameters, state: NDArray[np.float64], level: NDArray[np.float64],
         time: NDArray[np.float64], force: float) -> NDArray[np.float64]:  # fmt: skip
    """The state over one step of ``level`` from ``state`` (the replay of a tiny record)."""
    n = time.size
    record = record_from_columns(
        {"time": time, "x_vp": np.full(n, level[0]), "x_vr": np.full(n, level[1]),
         "x_p": np.full(n, state[0]), "v": np.full(n, state[1]), "p_p": np.full(n, state[2]),
         "p_r": np.full(n, state[3]), "F_ext": np.full(n, force)},
    )  # fmt: skip
    return Replay(record, segment=1e9).run(system)
