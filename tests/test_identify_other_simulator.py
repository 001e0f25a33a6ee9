"""Identification of records another simulator made: smismo's model predicts them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import other_simulator
from smismo.identify import read_record
from smismo.identify.experiment import design_experiment
from smismo.identify.fit import fit_percent, fit_record
from smismo.identify.replay import Replay
from smismo.params import SystemParameters

SYSTEM = SystemParameters()


@pytest.mark.slow
def test_the_fitted_model_predicts_the_other_simulator_s_validation_record(
    tmp_path: Path,
) -> None:
    """Its own friction smoothing, orifice regularisation, constant bulk modulus and solver;
    records in ms, %, mm, bar and kN without a velocity; the fit starts from the thesis."""
    axis = other_simulator.Axis()
    records = []
    for name, seed, duration in (("fit", 21, 12.0), ("validation", 22, 6.0)):
        designed = design_experiment(SYSTEM, duration, force=50e3, seed=seed)
        states = other_simulator.run(axis, designed.time, designed.commands, 50e3,
                                     designed.predicted[0])  # fmt: skip
        path = other_simulator.write(tmp_path / f"{name}.csv", designed.time,
                                     designed.commands, states, 50e3, seed)  # fmt: skip
        records.append(read_record(path))
    fitted, validation = records
    result = fit_record(SYSTEM, fitted)
    assert result.determined == [""] * 5
    estimates = dict(zip((p.key for p in result.parameters), result.values, strict=True))
    assert abs(estimates["load.viscous_friction"] / axis.viscous - 1) < 0.05
    assert abs(estimates["piston_valve.nominal_flow"] / (1.15 * 40e-3 / 60) - 1) < 0.02
    assert abs(estimates["rod_valve.nominal_flow"] / (0.9 * 40e-3 / 60) - 1) < 0.02
    predicted = Replay(validation, math.inf).run(result.system)  # a free run
    measured = validation.measured()
    scores = {name: fit_percent(measured[:, i], predicted[:, i])
              for i, name in ((0, "x_p"), (2, "p_p"), (3, "p_r"))}  # fmt: skip
    assert min(scores.values()) > 95.0, scores
    assert np.isnan(measured[:, 1]).all()  # no velocity was logged
