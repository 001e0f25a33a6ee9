"""The real axis in the loop, compiled once for every path (numba).

A run with axis effects (:class:`smismo.scenario.AxisEffects`) keeps, per lane, the
history its sensors and its command path need. Time inside these functions is counted in
samples: sample ``k`` is read at ``k + e_k`` (``e_k`` its jitter as a fraction of the
sample time, 0 without jitter), so that a delay of a whole number of samples lands exactly
on a sample instant. Per sample, a kernel calls

- :func:`sense`: the four readings ``[x_p, v, p_p, p_r]`` from the plant state: the
  physical signal through the transducer lag (exact for a signal linear between two
  instants), delayed (linear interpolation between the instants around the delayed
  time; before the run, the starting value), plus the zero offset and the scenario's
  noise, rounded to the quantisation step and saturated at the sensor's range;
- :func:`send`: queue the controller's commands, due ``command delay`` after the sample;
- :func:`segment_end`: from a time within the sample interval, apply every queued command
  now due and return when the next one falls due (or the interval's end): the plant is
  advanced over each such segment with the command held.

Each lane's operations depend on its own arrays alone.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit
from smismo.scenario.effects import SIGNALS, AxisEffects

__all__ = [
    "ANCHOR",
    "DELAY",
    "HIGH",
    "LAG",
    "LOW",
    "OFFSET",
    "STEP",
    "AxisState",
    "axis_state",
    "axis_state_lanes",
    "command_delay",
    "ring_size",
    "segment_end",
    "send",
    "sense",
    "sensor_table",
]

DELAY, LAG, STEP, OFFSET, LOW, HIGH, ANCHOR = range(7)
"""Columns of a sensor's row in :func:`sensor_table`: delay and lag in samples; the step,
the offset, the range and the level the grid passes through in the signal's unit."""
_SNAP = 1e-9
"""A delay within this many samples of a whole number of samples is that number."""


class AxisState(NamedTuple):
    """What a lane remembers between samples (arrays with a last axis of L lanes).

    Attributes
    ----------
    lagged, previous : ndarray, shape (4, L)
        The transducers' outputs and the physical signals at the last instant.
    times : ndarray, shape (R, L)
        The last R sample instants [samples] (a ring).
    history : ndarray, shape (R, 4, L)
        The transducers' outputs at those instants.
    recorded : ndarray, shape (L,)
        Instants recorded so far.
    due : ndarray, shape (R, L)
        When each queued command falls due [samples] (a ring).
    queued : ndarray, shape (R, 2, L)
        The queued commands.
    sent, applied : ndarray, shape (L,)
        Commands queued and applied so far.
    command : ndarray, shape (2, L)
        The command the valves hold.
    """

    lagged: NDArray[np.float64]
    previous: NDArray[np.float64]
    times: NDArray[np.float64]
    history: NDArray[np.float64]
    recorded: NDArray[np.int64]
    due: NDArray[np.float64]
    queued: NDArray[np.float64]
    sent: NDArray[np.int64]
    applied: NDArray[np.int64]
    command: NDArray[np.float64]


def _in_samples(delay: float, sample_time: float) -> float:
    samples = delay / sample_time
    whole = round(samples)
    return float(whole) if abs(samples - whole) < _SNAP else samples


def sensor_table(effects: AxisEffects, sample_time: float) -> NDArray[np.float64]:
    """The sensors of ``effects`` as a (4, 7) table (rows: :data:`SIGNALS`; see :data:`DELAY`).

    A converter of ``bits`` over ``[low, high]`` has the codes ``low + k step``,
    ``k = 0 ... 2^bits - 1``: its grid passes through ``low`` and its reading saturates at
    the highest code; a plain ``step`` has its grid through zero.
    """
    table = np.zeros((len(SIGNALS), 7))
    for i, (_, sensor) in enumerate(effects.sensors.items()):
        table[i, DELAY] = _in_samples(sensor.delay, sample_time)
        table[i, LAG] = sensor.lag / sample_time
        table[i, STEP] = sensor.quantisation
        table[i, OFFSET] = getattr(sensor, "offset")  # noqa: B009 - per-signal subclasses
        low, high = getattr(sensor, "low"), getattr(sensor, "high")  # noqa: B009
        table[i, LOW] = -math.inf if low is None else low
        table[i, HIGH] = math.inf if high is None else high
        if sensor.bits:
            table[i, ANCHOR] = low
            table[i, HIGH] = low + (2.0**sensor.bits - 1.0) * sensor.quantisation
    return table


def command_delay(effects: AxisEffects, sample_time: float) -> float:
    """The total delay of the commands in samples (valve and computation)."""
    return _in_samples(effects.command_delay, sample_time)


def ring_size(delays: NDArray[np.float64]) -> int:
    """Instants (or commands) a ring must hold for delays up to ``max(delays)`` [samples].

    Instants lie within half a sample of their grid points, so a window of D samples
    holds at most D + 2 of them; two more for the interpolation's bracket.
    """
    longest = float(np.max(delays)) if delays.size else 0.0
    return math.ceil(longest) + 4


def axis_state(
    ring: int, lanes: int, signals: NDArray[np.float64], command: NDArray[np.float64]
) -> AxisState:
    """A fresh :class:`AxisState`: the axis at rest before the run.

    Parameters
    ----------
    ring : int
        Ring length (:func:`ring_size`).
    lanes : int
    signals : ndarray, shape (4, L)
        The physical signals at the start (the transducers settled on them).
    command : ndarray, shape (2, L)
        The command the valves hold at the start.
    """
    return AxisState(
        lagged=np.array(signals, dtype=np.float64),
        previous=np.array(signals, dtype=np.float64),
        times=np.zeros((ring, lanes)),
        history=np.zeros((ring, len(SIGNALS), lanes)),
        recorded=np.zeros(lanes, np.int64),
        due=np.zeros((ring, lanes)),
        queued=np.zeros((ring, 2, lanes)),
        sent=np.zeros(lanes, np.int64),
        applied=np.zeros(lanes, np.int64),
        command=np.array(command, dtype=np.float64),
    )


@jit
def axis_state_lanes(
    ring: int, lanes: int, signals: NDArray[np.float64], command: NDArray[np.float64]
) -> AxisState:
    """:func:`axis_state` in compiled code (the batch kernel's groups)."""
    return AxisState(
        signals.copy(),
        signals.copy(),
        np.zeros((ring, lanes)),
        np.zeros((ring, 4, lanes)),
        np.zeros(lanes, np.int64),
        np.zeros((ring, lanes)),
        np.zeros((ring, 2, lanes)),
        np.zeros(lanes, np.int64),
        np.zeros(lanes, np.int64),
        command.copy(),
    )


@jit
def _delayed(
    times: NDArray[np.float64],
    history: NDArray[np.float64],
    recorded: NDArray[np.int64],
    lane: int,
    signal: int,
    time: float,
) -> float:
    """The transducer output of ``signal`` at ``time`` [samples], between recorded instants."""
    ring = times.shape[0]
    count = recorded[lane]
    oldest = max(count - ring, 0)
    newer = count - 1
    while newer > oldest:
        older = newer - 1
        t_older = times[older % ring, lane]
        if t_older <= time:
            t_newer = times[newer % ring, lane]
            y_older = history[older % ring, signal, lane]
            y_newer = history[newer % ring, signal, lane]
            if time >= t_newer:
                return float(y_newer)
            weight = (time - t_older) / (t_newer - t_older)
            return float(y_older + weight * (y_newer - y_older))
        newer = older
    return float(history[oldest % ring, signal, lane])


@jit
def sense(
    tables: NDArray[np.float64],
    row: int,
    lagged: NDArray[np.float64],
    previous: NDArray[np.float64],
    times: NDArray[np.float64],
    history: NDArray[np.float64],
    recorded: NDArray[np.int64],
    lane: int,
    time: float,
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    noise_v: float,
    noise_p_p: float,
    noise_p_r: float,
    out: NDArray[np.float64],
) -> None:
    """The readings ``out[:, lane]`` of ``[x_p, v, p_p, p_r]`` at ``time`` [samples].

    ``tables[row]`` is the lane's (4, 7) :func:`sensor_table` (``tables`` holds a batch's,
    one per scenario); ``lagged`` to ``recorded`` are the arrays of the lanes'
    :class:`AxisState` (passed one by one: taking arrays out of a tuple in the loop costs
    reference counting, ten times the work of the function); the noise is the scenario's
    white noise of this sample (none on the position).
    """
    ring = times.shape[0]
    count = recorded[lane]
    span = time - times[(count - 1) % ring, lane] if count else 0.0
    slot = count % ring
    times[slot, lane] = time
    recorded[lane] = count + 1
    signals = (x_p, v, p_p, p_r)
    noises = (0.0, noise_v, noise_p_p, noise_p_r)
    for i in range(4):
        physical = signals[i]
        lag = tables[row, i, LAG]
        if lag == 0.0 or count == 0:
            output = physical
        elif span > 0.0:  # exact for a signal linear in time between the two instants
            decay = math.exp(-span / lag)
            before = previous[i, lane]
            output = (
                decay * lagged[i, lane]
                + (1.0 - decay) * before
                + (physical - before) * (1.0 - lag / span * (1.0 - decay))
            )
        else:
            output = lagged[i, lane]
        lagged[i, lane] = output
        previous[i, lane] = physical
        history[slot, i, lane] = output
        delay = tables[row, i, DELAY]
        value = (
            output if delay == 0.0 else _delayed(times, history, recorded, lane, i, time - delay)
        )
        value = value + tables[row, i, OFFSET] + noises[i]
        step = tables[row, i, STEP]
        if step > 0.0:
            anchor = tables[row, i, ANCHOR]
            value = anchor + step * math.floor((value - anchor) / step + 0.5)
        out[i, lane] = min(max(value, tables[row, i, LOW]), tables[row, i, HIGH])


@jit
def send(
    due: NDArray[np.float64],
    queued: NDArray[np.float64],
    sent: NDArray[np.int64],
    lane: int,
    time: float,
    piston: float,
    rod: float,
) -> None:
    """Queue the commands ``piston, rod`` [-] to fall due at ``time`` [samples].

    ``due``, ``queued`` and ``sent`` are the lanes' :class:`AxisState` arrays.
    """
    ring = due.shape[0]
    slot = sent[lane] % ring
    due[slot, lane] = time
    queued[slot, 0, lane] = piston
    queued[slot, 1, lane] = rod
    sent[lane] += 1


@jit
def segment_end(
    due: NDArray[np.float64],
    queued: NDArray[np.float64],
    sent: NDArray[np.int64],
    applied: NDArray[np.int64],
    command: NDArray[np.float64],
    lane: int,
    time: float,
    end: float,
) -> float:
    """Apply the commands due by ``time`` [samples]; the end of the segment from ``time``.

    ``command[:, lane]`` is then the command held until the returned time: the next
    command's due time, or ``end`` (the sample interval's end) if none falls due before it.
    The arrays are the lanes' :class:`AxisState` ones.
    """
    ring = due.shape[0]
    while applied[lane] < sent[lane]:
        slot = applied[lane] % ring
        if due[slot, lane] > time:
            return float(min(due[slot, lane], end))
        command[0, lane] = queued[slot, 0, lane]
        command[1, lane] = queued[slot, 1, lane]
        applied[lane] += 1
    return end
