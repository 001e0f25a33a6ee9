"""A SMISMO axis simulated by another model than smismo's, for identification tests.

Written apart from :mod:`smismo.plant` on purpose, as another tool would model the same
machine: Coulomb friction smoothed by ``tanh(v / 2 mm/s)``, the orifice root regularised
as ``dp / (dp^2 + p_0^2)^(1/4)`` with ``p_0`` = 0.5 bar, a constant bulk modulus (no
entrained air), no end stops, and scipy's ``LSODA`` with its own step control. Its
records come out in bar, kN and milliseconds, as a test bench's might.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

GAIN = 40e-3 / 60 / math.sqrt(35e5)
"""The thesis valves' flow gain Q_n / sqrt(dp_n), 40 l/min at 35 bar [m^3/s/Pa^0.5]."""
DEAD_PISTON, DEAD_ROD = 0.25335e-3, 0.85059e-3
"""The thesis cylinder's dead volumes [m^3]."""


@dataclass(frozen=True)
class Axis:
    """The machine, SI units (the thesis cylinder and valves, another model of them)."""

    piston_area: float = math.pi / 4 * 0.140**2
    rod_area: float = math.pi / 4 * (0.140**2 - 0.090**2)
    stroke: float = 1.856
    dead_piston: float = DEAD_PISTON
    dead_rod: float = DEAD_ROD
    mass: float = 12_000.0
    viscous: float = 55_000.0
    coulomb: float = 300.0
    bulk: float = 1.1e9
    gain_piston: float = 1.15 * GAIN
    gain_rod: float = 0.9 * GAIN
    supply: float = 210e5
    tank: float = 3e5  # the thesis return line

    def derivatives(self, state: np.ndarray, u: np.ndarray, force: float) -> np.ndarray:
        x, v, pa, pb = state
        q_a = self.gain_piston * u[0] * _root(self.supply - pa if u[0] >= 0 else pa - self.tank)
        q_b = self.gain_rod * u[1] * _root(pb - self.tank if u[1] >= 0 else self.supply - pb)
        volume_a = self.dead_piston + self.piston_area * x
        volume_b = self.dead_rod + self.rod_area * (self.stroke - x)
        friction = self.viscous * v + self.coulomb * math.tanh(v / 2e-3)
        return np.array([
            v,
            (pa * self.piston_area - pb * self.rod_area - force - friction) / self.mass,
            self.bulk / volume_a * (q_a - self.piston_area * v),
            self.bulk / volume_b * (self.rod_area * v - q_b),
        ])  # fmt: skip


def _root(dp: float) -> float:
    return float(dp / (dp * dp + 0.5e5**2) ** 0.25)


def run(axis: Axis, time: np.ndarray, commands: np.ndarray, force: float,
        start: np.ndarray) -> np.ndarray:  # fmt: skip
    """The state at every sample, the commands held between samples (one solver call per
    constant command, its output at the samples)."""
    changes = [0, *(np.flatnonzero(np.any(np.diff(commands, axis=0) != 0, axis=1)) + 1),
               time.size - 1]  # fmt: skip
    states = np.empty((time.size, 4))
    state = np.asarray(start, dtype=float)
    for a, b in itertools.pairwise(changes):
        if b <= a:
            continue
        u = commands[a]
        done = solve_ivp(lambda _t, y, u=u: axis.derivatives(y, u, force), (time[a], time[b]),
                         state, method="LSODA", t_eval=time[a : b + 1], rtol=1e-8,
                         atol=[1e-9, 1e-8, 1.0, 1.0])  # fmt: skip
        states[a : b + 1] = done.y.T
        state = done.y[:, -1]
    return states


def write(path: Path, time: np.ndarray, commands: np.ndarray, states: np.ndarray,
          force: float, seed: int) -> Path:  # fmt: skip
    """A record in ms, bar, mm and kN, with sensor noise and no velocity column."""
    noisy = states + np.random.default_rng(seed).normal(size=states.shape) * [20e-6, 0, 0.3e5,
                                                                              0.3e5]  # fmt: skip
    columns = np.column_stack([time * 1e3, commands * 100, noisy[:, 0] * 1e3, noisy[:, 2] * 1e-5,
                               noisy[:, 3] * 1e-5, np.full(time.size, force * 1e-3)])  # fmt: skip
    header = "time [ms],x_vp [%],x_vr [%],x_p [mm],p_p [bar],p_r [bar],F_ext [kN]"
    np.savetxt(path, columns, delimiter=",", header=header, comments="", fmt="%.12g")
    return path
