"""Speed of the compiled closed-loop kernel against its peers, in one process.

Run by hand: ``python benchmarks/bench_closed_loop.py``. Workload: 20 s of the thesis'
horizontal scenario (its references and load profile, noise off so that a continuous-time
peer can run it too), LQI at 1 kHz, the nonlinear plant, RK4 steps sized by the plant's
local rate (one per sample on this scenario).

- smismo: ``smismo.simulation.simulate`` (set-up included) and the bare kernel call.
- C: ``closed_loop_peer.c``, the same loop written in plain C, compiled here with the
  system's C compiler (``cc -O2``) and called through ctypes on the same arrays. Its
  trajectory is checked against smismo's before it is timed.
- python-control: ``input_output_response`` on an ``nlsys`` of the same plant closed by the
  same LQI gains (continuous integrators, saturation), outputs at 1 kHz, its solver
  (``solve_ivp`` RK45) held to steps of at most the 1 ms control period.

The LQI gains are the continuous design (the thesis'), which smismo runs sampled at 1 kHz
and python-control continuously; the gap between their velocities is printed.

Each is timed as the best of several runs after a warm-up (compilation excluded); the
ratios are what to compare across machines.
"""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from smismo import plant
from smismo.control import design, design_model, realise
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import STEP_LIMIT, simulate, substep_bound
from smismo.simulation.kernel import LinearPlant, RunLog, run_closed_loop
from smismo.simulation.run import _setup
from smismo.study import design_point

SYSTEM = SystemParameters()
SCENARIO = dataclasses.replace(preset("thesis-horizontal"), noise_level=0.0)
MAX_SUBSTEPS = substep_bound(SYSTEM, SCENARIO.sample_time)
HERE = Path(__file__).resolve().parent


def _best(function: Callable[[], object], repeat: int) -> float:
    function()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def _c_library(
    folder: Path, source: str = "closed_loop_peer.c", flags: tuple[str, ...] = ("-O2",)
) -> ctypes.CDLL:
    """Compile ``source`` of this folder with the system's C compiler into ``folder``."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise SystemExit("no C compiler (cc or gcc) on this machine")
    library = folder / Path(source).with_suffix(".so").name
    subprocess.run(
        [compiler, *flags, "-shared", "-fPIC", "-o", str(library), str(HERE / source), "-lm"],
        check=True,
    )
    return ctypes.CDLL(str(library))


def _pointer(array: np.ndarray) -> Any:
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def main() -> None:
    op = design_point(SYSTEM, OperatingCondition(), SCENARIO)
    lqi = design("lqi", design_model(op), domain="continuous")  # the peer's gains too
    controller = realise(lqi)
    setup = _setup(SYSTEM, controller, SCENARIO, None)
    begin = setup.begin
    n = SCENARIO.samples
    c = np.array([float(value) for value in begin.constants[:22]])
    no_model = LinearPlant(np.zeros((4, 4)), np.zeros((4, 3)), np.zeros(4), np.zeros(3))
    controller_arrays = controller.arrays()
    initial_state = begin.start.state()
    log = RunLog.empty(n, 4, controller.order)

    def kernel() -> None:
        run_closed_loop(
            initial_state, begin.constants, False, no_model, controller_arrays,
            begin.controller_state, 1.0, setup.references, setup.forces, setup.noise,
            SCENARIO.sample_time, STEP_LIMIT, MAX_SUBSTEPS, log, setup.axis,
        )  # fmt: skip

    with tempfile.TemporaryDirectory() as folder:
        library = _c_library(Path(folder))
        c_states, c_commands = np.empty((n, 4)), np.empty((n, 2))
        arrays = [
            np.ascontiguousarray(x, dtype=np.float64)
            for x in (
                initial_state,
                c,
                controller.a,
                controller.b,
                controller.c,
                controller.d,
                controller.e,
                begin.controller_state,
                controller.measurement_offset,
                controller.reference_offset,
                controller.command_offset,
                setup.references,
                setup.forces,
                setup.noise,
            )
        ]

        def c_loop() -> None:
            library.run_closed_loop(
                _pointer(arrays[0]),
                _pointer(arrays[1]),
                ctypes.c_int(controller.order),
                *(_pointer(x) for x in arrays[2:11]),
                ctypes.c_double(1.0),
                ctypes.c_int(n),
                _pointer(arrays[11]),
                _pointer(arrays[12]),
                _pointer(arrays[13]),
                ctypes.c_double(SCENARIO.sample_time),
                ctypes.c_double(STEP_LIMIT),
                ctypes.c_int(MAX_SUBSTEPS),
                _pointer(c_states),
                _pointer(c_commands),
            )

        ours = simulate(SYSTEM, controller, SCENARIO)
        c_loop()
        agreement = np.max(np.abs(ours.velocity - c_states[:, 1]))
        t_simulate = _best(lambda: simulate(SYSTEM, controller, SCENARIO), 10)
        t_kernel = _best(kernel, 10)
        t_c = _best(c_loop, 10)

    t_nlsys, nlsys_gap = _python_control_peer(lqi, setup, ours)
    print(
        f"workload: {SCENARIO.duration:g} s, {1 / SCENARIO.sample_time:g} Hz LQI, nonlinear plant, "
        f"RK4 steps sized by the local rate (|lambda h| <= {STEP_LIMIT:g}, at most {MAX_SUBSTEPS})"
    )
    print(
        f"C and smismo trajectories agree to {agreement:.2e} m/s; python-control's continuous "
        f"loop to {nlsys_gap:.2e} m/s"
    )
    print(f"{'path':<42} {'time [ms]':>10} {'vs smismo kernel':>17}")
    for name, seconds in (
        ("smismo kernel (numba)", t_kernel),
        ("smismo simulate() incl. set-up", t_simulate),
        ("plain C loop (cc -O2)", t_c),
        ("python-control input_output_response", t_nlsys),
    ):
        print(f"{name:<42} {1e3 * seconds:>10.2f} {seconds / t_kernel:>16.2f}x")
    print(f"kernel / C = {t_kernel / t_c:.2f}  (target <= 1.5)")
    print(f"python-control / kernel = {t_nlsys / t_kernel:.0f}  (target >= 300)")


def _python_control_peer(lqi: Any, setup: Any, ours: Any) -> tuple[float, float]:
    constants = setup.begin.constants
    k, k_i = lqi.state_gain, lqi.integral_gain
    y0, _, u0 = lqi.model.offsets()
    scratch = np.empty(4)

    def update(_t: float, x: np.ndarray, u: np.ndarray, _params: dict[str, Any]) -> np.ndarray:
        plant_state, integral = x[:4], x[4:]
        error = plant_state[1:4] - y0
        command = np.clip(u0 - k @ error - k_i @ integral, -1.0, 1.0)
        plant.derivatives(plant_state, command, u[2], constants, scratch)
        return np.concatenate([scratch, u[:2] - plant_state[[1, 3]]])

    closed = ct.nlsys(update, None, inputs=["v_ref", "p_ref", "F_ext"], states=6, outputs=6)
    times = SCENARIO.time()
    inputs = np.vstack([setup.references.T, setup.forces])
    begin = setup.begin
    initial = np.concatenate([begin.start.state(), begin.controller_state])  # bumpless, as smismo
    # The controller acts every 1 ms in smismo: the solver may not step over that either.
    options = {"solve_ivp_kwargs": {"max_step": SCENARIO.sample_time, "rtol": 1e-6}}
    response = ct.input_output_response(closed, times, inputs, initial, **options)
    gap = float(np.max(np.abs(np.asarray(response.states)[1] - ours.velocity)))
    return _best(
        lambda: ct.input_output_response(closed, times, inputs, initial, **options), 1
    ), gap


if __name__ == "__main__":
    main()
