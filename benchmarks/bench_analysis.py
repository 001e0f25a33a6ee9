"""Speed of the stroke analyses (thesis chapter 6), against a plain python-control loop.

Run by hand: ``python benchmarks/bench_analysis.py``. Workloads: the modes over 200
positions, and the RGA (with RGA number and singular values) over 200 positions x 500
frequencies. The peer does the same with python-control one position at a time
(``linearise`` -> ``StateSpace.poles`` / ``frequency_response``). Best of 5 runs each.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from smismo.analysis import (
    coupling_along_stroke,
    default_frequencies,
    default_positions,
    modes_along_stroke,
    relative_gain_array,
    rga_number,
)
from smismo.analysis.stroke import operating_points_along_stroke
from smismo.linear import linearise
from smismo.params import OperatingCondition, SystemParameters

SYSTEM = SystemParameters()
CONDITION = OperatingCondition()
POSITIONS = default_positions(SYSTEM, 200)
OMEGA = default_frequencies(500)


def _best(function: Callable[[], object], repeat: int = 5) -> float:
    function()  # warm up (compilation, caches)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def peer_modes() -> None:
    for op in operating_points_along_stroke(SYSTEM, CONDITION, POSITIONS):
        linearise(op).damp()


def peer_coupling() -> None:
    for op in operating_points_along_stroke(SYSTEM, CONDITION, POSITIONS):
        model = linearise(op)[[0, 2], :]  # outputs v, p_r
        response = model.frequency_response(OMEGA)
        g = np.moveaxis(np.asarray(response.complex), -1, 0)  # (M, 2, 2)
        rga_number(relative_gain_array(g))
        np.linalg.svd(g, compute_uv=False)


def main() -> None:
    rows = [
        (
            "modes, 200 positions",
            _best(lambda: modes_along_stroke(SYSTEM, CONDITION, POSITIONS)),
            _best(peer_modes),
        ),
        (
            "RGA + SVD, 200 x 500",
            _best(lambda: coupling_along_stroke(SYSTEM, CONDITION, POSITIONS, OMEGA)),
            _best(peer_coupling),
        ),
    ]
    print(f"{'workload':<24} {'smismo [s]':>11} {'python-control loop [s]':>24} {'ratio':>7}")
    for name, ours, peer in rows:
        print(f"{name:<24} {ours:>11.3f} {peer:>24.3f} {peer / ours:>7.1f}")


if __name__ == "__main__":
    main()
