"""Cost of one plant evaluation: compiled (numba) against the same code as plain Python.

Run by hand: ``python benchmarks/bench_plant.py``. Prints the time per call of the state
derivative and of the analytic Jacobian, called from Python, for both, and their ratio.
"""

from __future__ import annotations

import timeit
from typing import Any

import numpy as np

from smismo import plant
from smismo.params import SystemParameters
from smismo.trim import find_operating_point


def main() -> None:
    system = SystemParameters()
    op = find_operating_point(system, velocity=0.03, external_force=100e3, rod_pressure=20e5)
    c = plant.plant_constants(system)
    x, u = op.state(), op.command()
    out = np.empty(4)
    a, b, e = np.empty((4, 4)), np.empty((4, 2)), np.empty(4)
    cases: dict[str, tuple[Any, tuple[Any, ...]]] = {
        "derivatives": (plant.derivatives, (x, u, 1e5, c, out)),
        "jacobian": (plant.jacobian, (x, u, 1e5, c, a, b, e)),
    }
    print(f"{'function':<12} {'compiled [us]':>14} {'python [us]':>12} {'ratio':>7}")
    for name, (function, args) in cases.items():
        function(*args)  # compile
        compiled_us = _per_call_us(function, args, 20_000)
        python_us = _per_call_us(function.py_func, args, 2_000)
        print(f"{name:<12} {compiled_us:>14.2f} {python_us:>12.2f} {python_us / compiled_us:>7.1f}")


def _per_call_us(function: Any, args: tuple[Any, ...], number: int) -> float:
    def call() -> None:
        function(*args)

    return min(timeit.repeat(call, number=number, repeat=5)) / number * 1e6


if __name__ == "__main__":
    main()
