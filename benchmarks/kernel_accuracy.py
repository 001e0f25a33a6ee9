"""The rebuilt plant forms against an older smismo, with the same noise arrays.

Run by hand: ``python benchmarks/kernel_accuracy.py OLD_SOURCE`` where ``OLD_SOURCE`` is the
``src`` folder of an older checkout (for example one made with ``git worktree add``).
For each thesis controller on each thesis scenario (nonlinear plant, the scenario's noise
seed) it runs ``simulate`` here, then the older smismo in a subprocess on the very same
noise arrays (its ``Scenario.noise`` replaced by them), and reports the relative gap of
the velocity RMSE, the rod-pressure RMSE and the pump energy. It also reports the power
function's largest error in units in the last place against the C library's ``pow`` over
the range the plant uses (``p_abs / p_atm`` from 1e-3 to 1e3, exponents 1/n for n from 1
to 1.4).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

from smismo._vecmath import power
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.simulation.result import SimulationResult
from smismo.simulation.setup import run_start
from smismo.study.comparison import build_controller, summarise
from smismo.thesis.outline import THESIS_CONTROLLERS

SCENARIOS = ("thesis-horizontal", "thesis-vertical")

OLD_RUN = r"""
import json, sys
import numpy as np
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.scenario import model
from smismo.simulation import simulate
from smismo.study.comparison import build_controller, summarise
folder, name, controller = sys.argv[1], sys.argv[2], sys.argv[3]
noise = np.load(f"{folder}/{name}-{controller}.npy")
model.Scenario.noise = lambda self, scale, seed=None, out=None: noise.copy()
scenario = preset(name)
system = SystemParameters()
law = build_controller(controller, system, OperatingCondition(), scenario)
result = simulate(system, law, scenario)
summary = summarise(result)
error = result.state[:, [1, 3]] - result.reference
print(json.dumps({
    "velocity_rmse": float(np.sqrt(np.mean(error[:, 0] ** 2))),
    "rod_pressure_rmse": float(np.sqrt(np.mean(error[:, 1] ** 2))),
    "pump": float(summary.energy.pump),
}))
"""


@numba.njit(error_model="numpy")
def _powers(x: np.ndarray, y: float, own: np.ndarray, library: np.ndarray) -> None:
    for i in range(x.size):
        own[i] = power(x[i], y)
        library[i] = x[i] ** y


def power_error() -> float:
    """Largest error of :func:`smismo._vecmath.power` against ``pow`` [ulp]."""
    rng = np.random.default_rng(2026)
    x = np.exp(rng.uniform(np.log(1e-3), np.log(1e3), 1_000_000))
    worst = 0.0
    for index in np.linspace(1.0, 1.4, 9):
        own, library = np.empty_like(x), np.empty_like(x)
        _powers(x, 1.0 / index, own, library)
        worst = max(worst, float(np.max(np.abs(own - library) / np.spacing(library))))
    return worst


def _figures(result: SimulationResult) -> dict[str, float]:
    state, reference = result.state, result.reference
    return {
        "velocity_rmse": float(np.sqrt(np.mean((state[:, 1] - reference[:, 0]) ** 2))),
        "rod_pressure_rmse": float(np.sqrt(np.mean((state[:, 3] - reference[:, 1]) ** 2))),
        "pump": float(summarise(result).energy.pump),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the src folder of the older smismo")
    old = parser.parse_args().old.resolve()
    print(f"power against pow over the plant's range: at most {power_error():.2f} ulp")
    system = SystemParameters()
    worst = 0.0
    print(
        f"{'scenario':<18} {'controller':<10} {'RMSE v gap':>11} {'RMSE p_r gap':>13} "
        f"{'pump gap':>10}"
    )
    with tempfile.TemporaryDirectory() as folder:
        for name in SCENARIOS:
            scenario = preset(name)
            for controller in THESIS_CONTROLLERS:
                law = build_controller(controller, system, OperatingCondition(), scenario)
                begin = run_start(system, law, scenario)
                np.save(f"{folder}/{name}-{controller}.npy", scenario.noise(begin.noise_scale))
                new = _figures(simulate(system, law, scenario))
                environment = dict(os.environ, PYTHONPATH=str(old))
                answer = subprocess.run(
                    [sys.executable, "-c", OLD_RUN, folder, name, controller],
                    check=True, capture_output=True, text=True, env=environment,
                )  # fmt: skip
                before = json.loads(answer.stdout.strip().splitlines()[-1])
                gaps = {k: abs(new[k] - before[k]) / abs(before[k]) for k in new}
                worst = max(worst, *(g for g in gaps.values() if np.isfinite(g)))
                print(
                    f"{name:<18} {controller:<10} {gaps['velocity_rmse']:>11.1e} "
                    f"{gaps['rod_pressure_rmse']:>13.1e} {gaps['pump']:>10.1e}"
                )
    print(f"largest relative gap: {worst:.1e} (target 1e-12)")


if __name__ == "__main__":
    main()
