"""Coverage of the identification's standard errors, and its speed on a long record.

Run by hand: ``python benchmarks/identify_coverage.py [--seeds 20] [--duration 20]``.

For each seed a "true" system is drawn: each default fitted parameter 10-40 % off the
thesis value (sign at random). An experiment (``smismo experiment``'s design for the
thesis system, 50 kN load) is played through the true system by the compiled plant, from
the rest state the design starts at; sensor noise is added (x_p 20 um, v 0.5 mm/s, p_p and
p_r 0.3 bar). The fit starts from the thesis values. Reported per parameter: the share of
seeds whose estimate lies within 2 standard errors of the truth (about 95 % expected if
the errors are right), and per seed the fit of a separate validation record (another
experiment) predicted by the fitted model (run free from the record's first state).

Then the speed: one fit of a 60 s, 1 kHz record with the default keys, the wall time and
the share of it spent replaying the record through the plant (the kernel's calls timed
around themselves).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from smismo.identify import Record, record_from_columns
from smismo.identify import replay as replay_module
from smismo.identify.experiment import design_experiment
from smismo.identify.fit import DEFAULT_KEYS, fit_parameters, fit_percent, fit_record, with_values
from smismo.identify.replay import Replay
from smismo.params import SystemParameters

SYSTEM = SystemParameters()
NOISE = np.array([20e-6, 0.5e-3, 0.3e5, 0.3e5])
FORCE = 50e3


def _played(truth: SystemParameters, duration: float, seed: int) -> Record:
    """An experiment's commands played through ``truth``, with sensor noise."""
    designed = design_experiment(SYSTEM, duration, force=FORCE, seed=seed)
    n = designed.time.size
    start = designed.predicted[0]
    base = record_from_columns(
        {"time": designed.time, "x_vp": designed.commands[:, 0],
         "x_vr": designed.commands[:, 1], "x_p": np.full(n, start[0]), "v": np.full(n, start[1]),
         "p_p": np.full(n, start[2]), "p_r": np.full(n, start[3]), "F_ext": np.full(n, FORCE)},
    )  # fmt: skip
    states = Replay(base, segment=1e9).run(truth)[:, :4]
    noisy = states + np.random.default_rng([seed, 1]).normal(size=states.shape) * NOISE
    names = ("x_p", "v", "p_p", "p_r")
    columns = {"time": designed.time, "x_vp": designed.commands[:, 0],
               "x_vr": designed.commands[:, 1], "F_ext": np.full(n, FORCE)}  # fmt: skip
    return record_from_columns({**columns, **dict(zip(names, noisy.T, strict=True))})


def coverage(seeds: int, duration: float) -> None:
    parameters = fit_parameters(SYSTEM, DEFAULT_KEYS)
    within = np.zeros(len(parameters))
    determined = np.zeros(len(parameters))
    print(f"{'seed':>4}  " + "  ".join(f"{p.key.split('.')[-1][:14]:>14}" for p in parameters)
          + "   z = (estimate - truth) / std;  validation fit v, p_p, p_r [%]")  # fmt: skip
    for seed in range(seeds):
        rng = np.random.default_rng([2026, seed])
        factors = 1.0 + rng.uniform(0.1, 0.4, size=len(parameters)) * rng.choice(
            [-1, 1], size=len(parameters)
        )
        truth_values = np.array([p.initial for p in parameters]) * factors
        truth = with_values(SYSTEM, parameters, truth_values)
        result = fit_record(SYSTEM, _played(truth, duration, 100 + seed))
        z = (result.values - truth_values) / result.std
        known = np.array([not reason for reason in result.determined])
        within += (np.abs(z) <= 2.0) & known
        determined += known
        validation = _played(truth, 10.0, 500 + seed)
        predicted = Replay(validation, math.inf).run(result.system)  # a free run
        measured = validation.measured()
        scores = [fit_percent(measured[:, i], predicted[:, i]) for i in (1, 2, 3)]
        print(f"{seed:>4}  " + "  ".join(f"{v:>+14.2f}" for v in z)
              + "   " + ", ".join(f"{s:.1f}" for s in scores))  # fmt: skip
    print("\ncoverage (|z| <= 2) among the seeds where the data determine the parameter:")
    for item, hits, count in zip(parameters, within, determined, strict=True):
        share = 100.0 * hits / count if count else float("nan")
        print(f"  {item.key:28s} {int(hits):2d} of {int(count):2d} ({share:.0f} %)")


def speed() -> None:
    truth = with_values(SYSTEM, fit_parameters(SYSTEM, DEFAULT_KEYS),
                        [60e3, 150.0, 1.2e9, 8.0e-4, 5.67e-4])  # fmt: skip
    record = _played(truth, 60.0, 7)
    spent = [0.0]
    original = replay_module._replay

    def timed(*arguments: object) -> None:
        began = time.perf_counter()
        original(*arguments)  # type: ignore[arg-type]
        spent[0] += time.perf_counter() - began

    replay_module._replay = timed  # type: ignore[assignment]
    try:
        began = time.perf_counter()
        result = fit_record(SYSTEM, record)
        total = time.perf_counter() - began
    finally:
        replay_module._replay = original
    print(
        f"\n60 s at 1 kHz ({record.samples} samples), default keys: {total:.1f} s, "
        f"{result.evaluations} replays, {spent[0]:.1f} s ({100 * spent[0] / total:.0f} %) "
        f"in the plant, {1e3 * spent[0] / result.evaluations:.0f} ms per replay"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args()
    coverage(args.seeds, args.duration)
    speed()


if __name__ == "__main__":
    main()
