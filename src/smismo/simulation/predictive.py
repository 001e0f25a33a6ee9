"""The predictive controller's closed loop, compiled, with its programme solved within.

A :class:`~smismo.control.mpc.PredictiveSession`'s samples run here instead of on the
step-by-step loop of :mod:`smismo.simulation.stepwise`: the sample (the compiled law of
:mod:`smismo.control.predictive_sample`, the clipping, the state update) and the plant's
advance (the compiled kernel's own functions, with a scenario's axis effects) run in a
compiled loop.
At a sample whose free plan leaves the limits, the exact active-set solver
(:mod:`smismo.control.box_qp`) solves the programme within the loop; with OSQP as the
controller's solver, the loop returns to Python there instead, the session's OSQP solve
(:meth:`~smismo.control.mpc.PredictiveSession.solve`) gives the first move, and the loop
goes on from the same sample.

Each sample's controller time is measured in the loop by the processor's time-stamp counter
(:func:`smismo._jit.cycle_count`, calibrated against :func:`time.perf_counter` over the
run), the active-set solver's solve included, plus the wall time of its OSQP solve, if it
had one. Where there is no such counter (:data:`smismo._jit.CYCLE_COUNTER` false), each
compiled stretch's wall time is shared evenly by the samples it ran, the plant's steps
included (an upper bound of the controller's time).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import CYCLE_COUNTER, bound_entry, cycle_count, jit, jit_entry
from smismo._signals import interrupt_pending, interrupts_held
from smismo.control.box_qp import BoxWork, clear_box, solve_box
from smismo.control.mpc import PredictiveSession
from smismo.control.predictive_sample import (
    PlanArrays,
    PlanWork,
    plan_sample,
    planned_command,
    snap_move,
)
from smismo.errors import ParameterError
from smismo.plant import PlantConstants
from smismo.simulation.axis import sense
from smismo.simulation.kernel import AxisRun, LinearPlant, RunLog, axis_step, plant_step
from smismo.simulation.stepwise import PROGRESS_PERIOD, LoopInputs

__all__ = ["run_predictive"]

_REACHED, _SOLVE, _ENDED = 0, 1, 2
"""What the compiled loop stopped at: the sample asked for, a sample that needs OSQP, or a
sample whose state or commands stopped being finite."""
_PIECE = 1000
"""Samples per compiled call at most (between them the run reports its progress, and a
Ctrl-C is seen: it is held back within a piece and its solves)."""
_PROMPT = 0.05
"""How often a piece's solves look whether a Ctrl-C waits [s], ending the piece if so."""


class _Loop(NamedTuple):
    """The state of the compiled loop between its calls (one run)."""

    plan: PlanArrays
    work: PlanWork
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    e: NDArray[np.float64]
    measurement_offset: NDArray[np.float64]
    reference_offset: NDArray[np.float64]
    x: NDArray[np.float64]
    z: NDArray[np.float64]
    w: NDArray[np.float64]
    u: NDArray[np.float64]
    z_next: NDArray[np.float64]
    cycles: NDArray[np.int64]
    scratch: NDArray[np.float64]
    exact: bool
    """Whether the loop solves the programme itself (else it returns for OSQP)."""
    box: BoxWork
    cap: int
    steps: NDArray[np.int64]
    """The solver's steps (OSQP's iterations) at each sample; -1 without a solve."""
    tally: NDArray[np.float64]
    """``[fallbacks, excess]`` of the loop's own solves."""


@jit_entry
def _finish(loop: _Loop, k: int, limit: float, log: RunLog) -> None:
    """Clip the sample's planned command, advance the controller state, log the sample."""
    raw, base = loop.work.raw, loop.work.unconstrained
    u, z, w, z_next = loop.u, loop.z, loop.w, loop.z_next
    for j in range(2):
        value = raw[j]
        if value > limit:
            value = limit
        elif value < -limit:
            value = -limit
        u[j] = value
    order = z.shape[0]
    for i in range(order):
        state = 0.0
        for m in range(order):
            state += loop.a[i, m] * z[m]
        inputs = 0.0
        for m in range(5):
            inputs += loop.b[i, m] * w[m]
        clipping = 0.0
        for j in range(2):
            clipping += loop.e[i, j] * (u[j] - base[j])
        z_next[i] = state + inputs + clipping
    for i in range(order):
        z[i] = z_next[i]
    for i in range(5):
        log.inputs[k, i] = w[i]
    for j in range(2):
        log.commands[k, j] = u[j]
        log.raw[k, j] = raw[j]


@jit
def _solve(loop: _Loop, k: int) -> None:
    """Sample ``k``'s programme by the active-set solver, and its planned command."""
    work, box = loop.work, loop.box
    solved, steps = solve_box(
        loop.plan.inverse_hessian, work.plan, work.low, work.high, box, loop.cap
    )
    loop.steps[k] = steps
    if solved:
        loop.tally[1] = max(loop.tally[1], snap_move(work, box.solution, 0.0))
    else:
        loop.tally[0] += 1.0
    planned_command(loop.plan, work, solved)


@jit_entry
def _advance(
    loop: _Loop,
    k: int,
    c: PlantConstants,
    linear: bool,
    model: LinearPlant,
    forces: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    axis: AxisRun,
) -> None:
    """The plant over sample ``k`` with its commands (as the step-by-step loop advances it)."""
    x, u, s = loop.x, loop.u, loop.scratch
    n = x.shape[0]
    if linear:
        for i in range(n):
            value = 0.0
            for m in range(n):
                value += model.transition[i, m] * x[m]
            deviation = 0.0
            for j in range(2):
                deviation += model.inputs[i, j] * (u[j] - model.operating_inputs[j])
            value += deviation + model.inputs[i, 2] * (forces[k] - model.operating_inputs[2])
            s[0, i] = value
        for i in range(n):
            x[i] = s[0, i]
    elif axis.on:
        now = axis.first + k + axis.offsets[k]
        axis_step(
            x, u, forces[k], c, sample_time, step_limit, max_substeps, axis.state,
            axis.command_delay, axis.held, k, now, axis.first + k + 1 + axis.offsets[k + 1],
            s[5, :2], s[0], s[1], s[2], s[3], s[4],
        )  # fmt: skip
    else:
        plant_step(
            x, u, forces[k], c, sample_time, step_limit, max_substeps, s[0], s[1], s[2], s[3],
            s[4],
        )  # fmt: skip


@jit
def _close(
    loop: _Loop,
    k: int,
    began: int,
    limit: float,
    c: PlantConstants,
    linear: bool,
    model: LinearPlant,
    forces: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    log: RunLog,
    axis: AxisRun,
) -> bool:
    """Finish sample ``k`` (its controller time counted from ``began``), advance the plant.

    False where the sample's commands are not finite (the plant is then not advanced).
    """
    _finish(loop, k, limit, log)
    loop.cycles[k] += cycle_count() - began
    if not linear and not (math.isfinite(loop.u[0]) and math.isfinite(loop.u[1])):
        return False
    _advance(loop, k, c, linear, model, forces, sample_time, step_limit, max_substeps, axis)
    return True


@jit_entry
def _run(
    loop: _Loop,
    start: int,
    resume: bool,
    solved: bool,
    stop: int,
    limit: float,
    c: PlantConstants,
    linear: bool,
    model: LinearPlant,
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    log: RunLog,
    axis: AxisRun,
) -> tuple[int, int]:
    """Samples ``start`` to ``stop``: ``(sample, what it stopped at)``.

    With ``resume`` the sample ``start`` is finished with the solver's move
    (``loop.work.move``, or the unconstrained command where not ``solved``).
    """
    x, z, w = loop.x, loop.z, loop.w
    n = x.shape[0]
    k = start
    if resume:
        began = cycle_count()
        planned_command(loop.plan, loop.work, solved)
        if not _close(loop, k, began, limit, c, linear, model, forces, sample_time, step_limit,
                      max_substeps, log, axis):  # fmt: skip
            return k, _ENDED
        k += 1
    reading = np.empty((4, 1))
    while k < stop:
        for i in range(n):
            if not math.isfinite(x[i]):
                return k, _ENDED
        for i in range(n):
            log.states[k, i] = x[i] + (model.offset[i] if linear else 0.0)
        if axis.on:
            now = axis.first + k + axis.offsets[k]
            state = axis.state
            sense(
                axis.sensors, 0, state.lagged, state.previous, state.times, state.history,
                state.recorded, 0, now, log.states[k, 0], log.states[k, 1], log.states[k, 2],
                log.states[k, 3], noise[k, 0], noise[k, 1], noise[k, 2], reading,
            )  # fmt: skip
            for i in range(4):
                axis.measured[k, i] = reading[i, 0]
                if i > 0:
                    w[i - 1] = reading[i, 0] - loop.measurement_offset[i - 1]
        else:
            for i in range(3):
                w[i] = (log.states[k, i + 1] + noise[k, i]) - loop.measurement_offset[i]
        for j in range(2):
            w[3 + j] = references[k, j] - loop.reference_offset[j]
        for i in range(z.shape[0]):
            log.controller[k, i] = z[i]
        began = cycle_count()
        if plan_sample(loop.plan, z, w, limit, loop.work):
            if loop.exact:
                clear_box(loop.box)  # the free plan is the solution: no bound held
        elif loop.exact:
            _solve(loop, k)
        else:
            loop.cycles[k] = cycle_count() - began
            return k, _SOLVE
        if not _close(loop, k, began, limit, c, linear, model, forces, sample_time, step_limit,
                      max_substeps, log, axis):  # fmt: skip
            return k, _ENDED
        k += 1
    return k, _REACHED


def _check_shapes(
    session: PredictiveSession,
    initial_state: NDArray[np.float64],
    initial_controller: NDArray[np.float64],
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    log: RunLog,
    step_times_out: NDArray[np.float64],
    axis: AxisRun,
) -> None:
    """Raise :class:`ParameterError` unless the arrays fit one run (the loop does not check)."""
    samples, width, order = references.shape[0], initial_state.shape[0], session.controller.order
    wanted = {
        "initial_state": (initial_state, (width,)),
        "initial_controller": (initial_controller, (order,)),
        "references": (references, (samples, 2)),
        "forces": (forces, (samples,)),
        "noise": (noise, (samples, 3)),
        "log.states": (log.states, (samples, width)),
        "log.commands": (log.commands, (samples, 2)),
        "log.raw": (log.raw, (samples, 2)),
        "log.controller": (log.controller, (samples, order)),
        "log.inputs": (log.inputs, (samples, 5)),
        "log.end_state": (log.end_state, (width,)),
        "log.end_controller": (log.end_controller, (order,)),
        "step_times_out": (step_times_out, (samples,)),
    }
    if axis.on:
        wanted |= {
            "axis.offsets": (axis.offsets, (samples + 1,)),
            "axis.measured": (axis.measured, (samples, 4)),
            "axis.held": (axis.held, (samples, 2)),
        }
    for name, (array, shape) in wanted.items():
        if np.shape(array) != shape:
            raise ParameterError(f"{name} has shape {np.shape(array)}: allowed {shape}")


def run_predictive(session: PredictiveSession, inputs: LoopInputs) -> int:
    """Run a predictive session's closed loop in the compiled loop (see :class:`LoopInputs`).

    ``inputs.step_times`` (N,) receives each sample's controller time [s] (module notes).
    Returns the number of samples completed (fewer than N if the state or the commands
    stopped being finite).

    Raises
    ------
    ParameterError
        If an array does not fit the run (N samples of the references).
    """
    initial_state, c, linear, model, initial_controller = inputs[:5]
    references, forces, noise, sample_time, step_limit, max_substeps = inputs[5:11]
    log, step_times_out, axis, progress = inputs[11:]
    _check_shapes(session, initial_state, initial_controller, references, forces, noise, log,
                  step_times_out, axis)  # fmt: skip
    controller = session.predictive
    a, b, _, _, e = controller.at(0.0)
    order = controller.order
    samples = references.shape[0]
    loop = _Loop(
        plan=session.plan,
        work=session.work,
        a=np.ascontiguousarray(a, dtype=np.float64),
        b=np.ascontiguousarray(b, dtype=np.float64),
        e=np.ascontiguousarray(e, dtype=np.float64),
        measurement_offset=np.ascontiguousarray(controller.measurement_offset, dtype=np.float64),
        reference_offset=np.ascontiguousarray(controller.reference_offset, dtype=np.float64),
        x=np.array(initial_state, dtype=np.float64),
        z=np.array(initial_controller, dtype=np.float64),
        w=np.empty(5),
        u=np.empty(2),
        z_next=np.empty(order),
        cycles=np.zeros(samples, np.int64),
        scratch=np.empty((6, initial_state.shape[0])),
        exact=controller.qp_solver == "active-set",
        box=session.box,
        cap=controller.step_cap,
        steps=np.full(samples, -1, np.int64),
        tally=np.array([0.0, session.excess]),
    )
    solve_times, spent = np.zeros(samples), np.zeros(samples)
    arguments = (
        session.limit, c, linear, model, references, forces, noise, sample_time, step_limit,
        max_substeps, log, axis,
    )  # fmt: skip
    run = bound_entry(_run, loop, 0, False, False, 0, *arguments)
    cycle_count()  # compiled (or loaded) before the clocks start
    solved, resume, k = False, False, 0
    wall, counted = time.perf_counter(), cycle_count()
    shown = wall
    stop = min(samples, _PIECE)  # in pieces: a Ctrl-C is seen between them
    while True:
        # a Ctrl-C is held back over the piece and its solves (not lost to OSQP's handler)
        # and raised at its end, or once it has waited _PROMPT
        with interrupts_held():
            piece = time.perf_counter()
            while True:
                first, began = k, time.perf_counter()
                k, status = run(loop, k, resume, solved, stop, *arguments)
                last = k + (status != _REACHED)  # the sample a solve or a stop is at, begun
                if not CYCLE_COUNTER and last > first:  # the stretch's time, shared
                    spent[first:last] += (time.perf_counter() - began) / (last - first)
                resume = status == _SOLVE
                if not resume:
                    break
                began = time.perf_counter()
                solved = session.solve(held=True)
                solve_times[k] = time.perf_counter() - began
                loop.steps[k] = session.iterations[-1]
                if began - piece > _PROMPT:  # the piece has taken a while: a Ctrl-C waits?
                    if interrupt_pending():
                        break  # raised as the hold ends (the run resumes no more)
                    piece = began
        if status == _ENDED or k >= samples:
            break
        if progress is not None and time.perf_counter() - shown > PROGRESS_PERIOD:
            progress(k)
            shown = time.perf_counter()
        stop = min(samples, k + _PIECE)
    counted, wall = cycle_count() - counted, time.perf_counter() - wall
    # a sample whose commands stopped being finite ran its controller: it has a time
    timed = min(samples, k + 1) if status == _ENDED and loop.cycles[k] > 0 else k
    if CYCLE_COUNTER and counted > 0:
        step_times_out[:timed] = loop.cycles[:timed] * (wall / counted) + solve_times[:timed]
    else:
        step_times_out[:timed] = spent[:timed] + solve_times[:timed]
    if loop.exact:
        session.iterations.extend(int(steps) for steps in loop.steps[loop.steps >= 0])
        session.fallbacks += int(loop.tally[0])
        session.excess = float(loop.tally[1])
    if status != _ENDED:
        log.end_state[:] = loop.x
        log.end_controller[:] = loop.z
    return k
