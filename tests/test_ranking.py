"""Ranking controllers on a Monte Carlo table: paired, finished draws first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smismo.errors import ParameterError
from smismo.study.ranking import rank_controllers, ranking_table
from smismo.study.summary import StudyTable


def _table(
    values: dict[str, list[float]], status: dict[str, list[str]] | None = None
) -> StudyTable:
    controllers, samples, rmse, states = [], [], [], []
    for name, column in values.items():
        for draw, value in enumerate(column):
            controllers.append(name)
            samples.append(draw)
            rmse.append(value)
            states.append((status or {}).get(name, ["ok"] * len(column))[draw])
    count = len(controllers)
    return StudyTable(
        header=["run", "controller", "sample", "varied", "status", "velocity_rmse [m/s]"],
        text={
            "controller": np.array(controllers),
            "status": np.array(states),
            "varied": np.array([""] * count),
        },
        numbers={
            "run": np.arange(float(count)),
            "sample": np.array(samples, dtype=float),
            "velocity_rmse": np.array(rmse),
        },
    )


def test_paired_difference_and_interval() -> None:
    rng = np.random.default_rng(5)
    base = rng.uniform(0.005, 0.015, size=200)  # draws differ far more than controllers
    table = _table({"a": list(base + 0.001), "b": list(base)})
    first, second = rank_controllers(table)
    assert (first.controller, second.controller) == ("b", "a")
    assert second.difference == pytest.approx(0.001, rel=1e-9)
    assert second.interval[0] == pytest.approx(0.001) and second.interval[1] == pytest.approx(0.001)
    assert first.best_share == 1.0 and second.best_share == 0.0


def test_controllers_that_fail_draws_rank_after_those_that_finish_all() -> None:
    table = _table(
        {"fast but fragile": [0.001, 0.001, math.nan], "steady": [0.01, 0.01, 0.01]},
        status={"fast but fragile": ["ok", "ok", "diverged"]},
    )
    ranked = rank_controllers(table)
    assert [entry.controller for entry in ranked] == ["steady", "fast but fragile"]
    assert ranked[1].finished == 2 and ranked[1].runs == 3
    header, rows = ranking_table(ranked)
    assert rows[1][header.index("draws finished")] == "2 of 3, 1 diverged"
    assert ranked[1].others == (("diverged", 1),) and ranked[0].others == ()


def test_a_table_without_velocity_rmse_is_rejected() -> None:
    table = StudyTable(header=[], text={"controller": np.array([])}, numbers={})
    with pytest.raises(ParameterError, match="velocity_rmse"):
        rank_controllers(table)
