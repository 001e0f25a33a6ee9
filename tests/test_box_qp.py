"""The exact active-set solver of the box programme, against an independent solver."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from smismo.control.box_qp import TOLERANCE, BoxWork, box_work, clear_box, solve_box


def _problem(
    rng: np.random.Generator, size: int, condition: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A random SPD ``H`` of the given condition number, ``g`` and bounds that bind."""
    basis, _ = np.linalg.qr(rng.normal(size=(size, size)))
    hessian = basis @ np.diag(np.geomspace(1.0, 1.0 / condition, size)) @ basis.T
    hessian = 0.5 * (hessian + hessian.T)
    gradient = rng.normal(size=size) * 3.0
    low = -rng.uniform(0.05, 1.0, size)
    high = rng.uniform(0.05, 1.0, size)
    return hessian, gradient, low, high


def _solve(
    hessian: NDArray[np.float64],
    gradient: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    work: BoxWork,
    cap: int = 400,
) -> tuple[bool, int]:
    inverse = np.linalg.inv(hessian)
    inverse = 0.5 * (inverse + inverse.T)
    return solve_box(inverse, -inverse @ gradient, low, high, work, cap)


def _reference(
    hessian: NDArray[np.float64],
    gradient: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
) -> NDArray[np.float64]:
    """scipy's bounded-variable least squares on ``H = L L'`` (an active-set method)."""
    cholesky = np.linalg.cholesky(hessian)
    found = lsq_linear(
        cholesky.T, -np.linalg.solve(cholesky, gradient), bounds=(low, high), method="bvls",
        tol=1e-15, lsmr_tol=None,
    )  # fmt: skip
    return np.asarray(found.x)


def _kkt(
    hessian: NDArray[np.float64],
    gradient: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    x: NDArray[np.float64],
) -> tuple[float, float]:
    """The scaled stationarity residual of the free variables and the worst wrong sign."""
    residual = hessian @ x + gradient
    at_low, at_high = x == low, x == high
    free = ~(at_low | at_high)
    scale = max(1.0, float(np.abs(gradient).max()), float(np.abs(hessian @ x).max()))
    stationarity = float(np.abs(residual[free]).max(initial=0.0)) / scale
    wrong_sign = max(-residual[at_low].min(initial=0.0), residual[at_high].max(initial=0.0))
    return stationarity, float(wrong_sign) / scale


@pytest.mark.parametrize("condition", [1.0, 4.0, 1e3, 1e6])
def test_solutions_meet_the_kkt_conditions_and_the_reference(condition: float) -> None:
    rng = np.random.default_rng(11)
    held = 0
    for _ in range(40):
        size = int(rng.integers(1, 41))
        hessian, gradient, low, high = _problem(rng, size, condition)
        work = box_work(size)
        solved, steps = _solve(hessian, gradient, low, high, work)
        assert solved and 0 <= steps <= 400
        x = work.solution
        assert np.all(x >= low) and np.all(x <= high)  # exactly within the box
        stationarity, wrong_sign = _kkt(hessian, gradient, low, high, x)
        assert stationarity <= 1e-9 * max(1.0, condition * 1e-6)
        assert wrong_sign <= 0.0
        bounds = work.active[: work.size[0]]
        np.testing.assert_array_equal(np.sort(bounds), np.flatnonzero(work.side))
        held += bounds.size
        expected = _reference(hessian, gradient, low, high)
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-9 * max(1.0, condition * 1e-3))
    assert held > 40  # the bounds bind


def test_warm_starts_give_the_cold_solutions() -> None:
    """A sequence solved from each last working set equals each solved from none.

    Gradient and bounds drift from one solve to the next, as the programme's do.
    """
    rng = np.random.default_rng(5)
    hessian, gradient, low, high = _problem(rng, 40, 4.0)
    warm, steps, held = box_work(40), [], []
    for k in range(200):
        drifted = gradient + 0.3 * np.sin(0.05 * k + np.arange(40)) + 0.05 * rng.normal(size=40)
        shift = 0.2 * np.sin(0.03 * k)  # the steady command moves both bounds
        solved, taken = _solve(hessian, drifted, low + shift, high + shift, warm)
        cold = box_work(40)
        assert solved and _solve(hessian, drifted, low + shift, high + shift, cold)[0]
        np.testing.assert_allclose(warm.solution, cold.solution, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(np.sort(warm.active[: warm.size[0]]),
                                      np.sort(cold.active[: cold.size[0]]))  # fmt: skip
        steps.append(taken)
        held.append(int(cold.size[0]))
    assert min(held) > 0 and np.median(held) > 5  # the bounds bind
    assert np.median(steps) < np.median(held) / 2  # the warm start saves most steps


def test_the_step_cap_ends_a_solve_and_empties_the_set() -> None:
    rng = np.random.default_rng(2)
    hessian, gradient, low, high = _problem(rng, 30, 10.0)
    work = box_work(30)
    solved, steps = _solve(hessian, 20.0 * gradient, low, high, work, cap=3)
    assert not solved and steps == 3
    assert work.size[0] == 0 and not work.side.any()
    solved, steps = _solve(hessian, 20.0 * gradient, low, high, work)
    assert solved and steps > 3


def test_a_free_optimum_that_is_not_finite_is_no_solution_and_empties_the_set() -> None:
    work = box_work(4)
    solved, _ = solve_box(np.eye(4), np.full(4, 2.0), -np.ones(4), np.ones(4), work, 10)
    assert solved and work.size[0] == 4  # every bound held
    free = np.array([0.0, np.nan, 0.0, 0.0])
    solved, steps = solve_box(np.eye(4), free, -np.ones(4), np.ones(4), work, 10)
    assert not solved and steps == 0
    assert work.size[0] == 0 and not work.side.any()


def test_within_the_box_the_free_optimum_is_returned_with_no_step() -> None:
    work = box_work(3)
    free = np.array([0.2, -0.5, 0.9])
    solved, steps = solve_box(np.eye(3), free, -np.ones(3), np.ones(3), work, 10)
    assert solved and steps == 0
    np.testing.assert_array_equal(work.solution, free)


def test_clearing_lets_go_of_every_bound_held() -> None:
    work = box_work(3)
    solved, steps = solve_box(np.eye(3), np.array([2.0, 0.0, -3.0]), -np.ones(3), np.ones(3),
                              work, 10)  # fmt: skip
    assert solved and steps == 2 and work.size[0] == 2
    np.testing.assert_array_equal(work.side, [-1, 0, 1])  # upper, free, lower
    clear_box(work)
    assert work.size[0] == 0 and not work.side.any()
    solved, steps = solve_box(np.eye(3), np.zeros(3), -np.ones(3), np.ones(3), work, 10)
    assert solved and steps == 0 and work.size[0] == 0


def test_a_violation_within_the_tolerance_binds_nothing() -> None:
    work = box_work(2)
    free = np.array([1.0 + 0.5 * TOLERANCE, 0.0])
    solved, steps = solve_box(np.eye(2), free, -np.ones(2), np.ones(2), work, 10)
    assert solved and steps == 0 and work.size[0] == 0
    assert work.solution[0] == 1.0  # clipped onto the box
