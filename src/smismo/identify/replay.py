"""A record's commands and load replayed through the compiled plant, segment by segment.

Output-error identification simulates what the record commanded: between two samples the
commands and the external force are held (zero-order hold at the record's own, possibly
uneven, time stamps) and the nonlinear plant advances by the simulation kernel's own
:func:`~smismo.simulation.kernel.plant_step` (the one source of the physics). The record is
cut into shooting segments; each starts from the measured state at its first sample, so
that a model error cannot drift over the whole record, and a segment that diverges (the
state stops being finite) leaves NaN to its end without touching the others.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit_entry
from smismo.identify.records import Record
from smismo.params import SystemParameters
from smismo.plant import PlantConstants, plant_constants, state_size
from smismo.simulation.kernel import plant_step
from smismo.simulation.setup import STEP_LIMIT, substep_bound

__all__ = ["DEFAULT_SEGMENT", "Replay", "replay", "shooting_segments", "start_states"]

DEFAULT_SEGMENT = 1.0
"""Length of a shooting segment [s]."""


@jit_entry
def _replay(
    starts: NDArray[np.float64],
    first: NDArray[np.int64],
    last: NDArray[np.int64],
    time: NDArray[np.float64],
    commands: NDArray[np.float64],
    forces: NDArray[np.float64],
    c: PlantConstants,
    step_limit: float,
    max_substeps: int,
    out: NDArray[np.float64],
) -> None:
    n = starts.shape[1]
    x = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    trial = np.empty(n)
    u = np.empty(2)
    for s in range(starts.shape[0]):
        for i in range(n):
            x[i] = starts[s, i]
        finite = True
        for k in range(first[s], last[s]):
            for i in range(n):
                out[k, i] = x[i] if finite else np.nan
            if finite:
                u[0] = commands[k, 0]
                u[1] = commands[k, 1]
                plant_step(x, u, forces[k], c, time[k + 1] - time[k], step_limit,
                           max_substeps, k1, k2, k3, k4, trial)  # fmt: skip
                for i in range(n):
                    if not np.isfinite(x[i]):
                        finite = False
        for i in range(n):
            out[last[s], i] = x[i] if finite else np.nan


def shooting_segments(record: Record, length: float = DEFAULT_SEGMENT) -> list[slice]:
    """The record's shooting segments: its gap-free runs cut into pieces of about ``length``.

    Pieces do not overlap (the step from one piece's last sample to the next's first is
    not simulated); each has at least two samples, and a remainder shorter than half of
    ``length`` joins the piece before it.
    """
    pieces: list[slice] = []
    for run in record.segments():
        times = record.time[run]
        edges = [0]
        while times[-1] - times[edges[-1]] > 1.5 * length:
            edges.append(int(np.searchsorted(times, times[edges[-1]] + length)))
        edges.append(times.size)
        pieces += [
            slice(run.start + a, run.start + b) for a, b in itertools.pairwise(edges) if b - a >= 2
        ]
    return pieces


def start_states(
    record: Record, pieces: list[slice], system: SystemParameters
) -> NDArray[np.float64]:
    """The measured state at each piece's first sample (spools at their command, at rest).

    Without a measured velocity, the start velocity is the slope of the position over the
    first samples of the piece (a least-squares line through up to 20 of them).
    """
    n = state_size(system)
    starts = np.zeros((len(pieces), n))
    for s, piece in enumerate(pieces):
        k = piece.start
        if record.velocity is not None:
            velocity = float(record.velocity[k])
        else:
            window = slice(k, min(k + 20, piece.stop))
            velocity = float(np.polyfit(record.time[window], record.position[window], 1)[0])
        starts[s, :4] = [
            record.position[k],
            velocity,
            record.piston_pressure[k],
            record.rod_pressure[k],
        ]
        if n > 4:
            starts[s, 4:] = [record.commands[k, 0], 0.0, record.commands[k, 1], 0.0]
    return starts


class Replay:
    """A record prepared for replay: its pieces, and the arrays the kernel reads.

    Parameters
    ----------
    record : Record
    segment : float
        Shooting segment length [s].
    force : float
        External force [N] where the record has none.
    """

    def __init__(self, record: Record, segment: float = DEFAULT_SEGMENT, force: float = 0.0):
        self.record = record
        self.pieces = shooting_segments(record, segment)
        if not self.pieces:
            raise ValueError(f"{record.source}: no segment of two samples or more")
        self.first = np.array([p.start for p in self.pieces], dtype=np.int64)
        self.last = np.array([p.stop - 1 for p in self.pieces], dtype=np.int64)
        self.forces = (
            np.ascontiguousarray(record.force, dtype=float)
            if record.force is not None
            else np.full(record.samples, float(force))
        )
        self.commands = np.ascontiguousarray(record.commands, dtype=float)
        self.time = np.ascontiguousarray(record.time, dtype=float)
        self.largest_step = float(np.max(np.diff(record.time)))

    def starts(self, system: SystemParameters) -> NDArray[np.float64]:
        """The measured start state of each piece (:func:`start_states`), shape (S, n)."""
        return start_states(self.record, self.pieces, system)

    def run(self, system: SystemParameters, step_limit: float = STEP_LIMIT) -> NDArray[np.float64]:
        """The plant's state at every sample, shape (N, n); NaN where a piece diverged."""
        return self.run_from(system, self.starts(system), step_limit)

    def run_from(
        self,
        system: SystemParameters,
        starts: NDArray[np.float64],
        step_limit: float = STEP_LIMIT,
    ) -> NDArray[np.float64]:
        """:meth:`run` with the pieces starting from ``starts``, shape (S, n)."""
        out = np.full((self.record.samples, state_size(system)), np.nan)
        _replay(
            np.ascontiguousarray(starts, dtype=float), self.first, self.last, self.time,
            self.commands, self.forces, plant_constants(system), float(step_limit),
            substep_bound(system, self.largest_step, step_limit), out,
        )  # fmt: skip
        return out


def replay(
    system: SystemParameters,
    record: Record,
    *,
    segment: float = DEFAULT_SEGMENT,
    force: float = 0.0,
) -> NDArray[np.float64]:
    """Replay ``record`` on ``system``: the state at every sample, shape (N, n) (SI units).

    See the module notes; ``force`` [N] is the load where the record logs none.
    """
    return Replay(record, segment, force).run(system)
