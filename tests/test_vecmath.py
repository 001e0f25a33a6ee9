"""The vectorisable elementary functions and the counter-based noise."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy import stats

from smismo._jit import CYCLE_COUNTER, bound_entry, cycle_count
from smismo._noise import CHANNELS, fill_noise, noise_key, sample_noise
from smismo._vecmath import larger, log_parts, log_short, power, smaller
from smismo.simulation.kernel import all_finite


@numba.njit(error_model="numpy")
def _powers(x: np.ndarray, y: float, out: np.ndarray) -> None:
    for i in range(x.size):
        out[i] = power(x[i], y)


@numba.njit(error_model="numpy")
def _library_powers(x: np.ndarray, y: float, out: np.ndarray) -> None:
    for i in range(x.size):
        out[i] = x[i] ** y


@pytest.mark.parametrize("index", [1.0, 1.1, 1.2, 1.3, 1.4])
def test_power_is_within_one_ulp_of_the_library_pow_over_the_plants_range(index: float) -> None:
    """x = p_abs / p_atm from cavitation (1e-3) to far beyond the supply (1e3)."""
    rng = np.random.default_rng(int(index * 10))
    x = np.concatenate([np.exp(rng.uniform(np.log(1e-3), np.log(1e3), 200_000)), [1.0, 2.0]])
    own, library = np.empty_like(x), np.empty_like(x)
    _powers(x, 1.0 / index, own)
    _library_powers(x, 1.0 / index, library)
    ulp = np.abs(own - library) / np.spacing(library)
    assert ulp.max() <= 1.0
    assert np.mean(ulp) < 0.2  # mostly the correctly rounded value
    assert power(1.0, 1.0 / index) == 1.0


def test_power_of_subnormal_and_large_arguments() -> None:
    for x, y in ((1e-310, 0.5), (5e-324, 0.25), (1e300, 0.5), (3.0, 600.0)):
        assert power(x, y) == pytest.approx(x**y, rel=4e-16)


def test_log_parts_carry_the_logarithm_beyond_double_precision() -> None:
    rng = np.random.default_rng(3)
    for x in np.exp(rng.uniform(-700.0, 700.0, 2000)):
        hi, lo = log_parts(float(x))
        exact = np.log(np.longdouble(x))  # 64-bit mantissa where numpy has it
        assert abs(np.longdouble(hi) + np.longdouble(lo) - exact) <= 2e-18 * max(1.0, abs(hi))
        assert log_short(float(x)) == pytest.approx(math.log(x), rel=5e-16, abs=5e-16)


def test_larger_and_smaller_are_pythons_max_and_min() -> None:
    for a, b in ((1.0, 2.0), (2.0, 1.0), (-0.0, 0.0), (0.0, -0.0), (3.0, 3.0)):
        assert math.copysign(1.0, larger(a, b)) == math.copysign(1.0, max(a, b))
        assert larger(a, b) == max(a, b)
        assert math.copysign(1.0, smaller(a, b)) == math.copysign(1.0, min(a, b))
        assert smaller(a, b) == min(a, b)


def test_noise_is_a_pure_function_of_key_and_number() -> None:
    key = np.uint64(noise_key([7, 1, 2]))
    out = np.empty((1000, CHANNELS))
    fill_noise(key, np.array([1.0, 2.0, 3.0]), out)
    for k in (0, 1, 517, 999):
        draws = sample_noise(key, k)
        for j in range(CHANNELS):
            assert out[k, j] == (j + 1.0) * draws[j]
    again = np.empty_like(out)
    fill_noise(key, np.array([1.0, 2.0, 3.0]), again)
    np.testing.assert_array_equal(out, again)
    other = np.empty_like(out)
    fill_noise(np.uint64(noise_key([7, 1, 3])), np.array([1.0, 2.0, 3.0]), other)
    assert not np.any(out == other)
    assert noise_key(5) == noise_key([5]) != noise_key(6)


def test_noise_is_standard_normal_and_white() -> None:
    out = np.empty((100_000, CHANNELS))
    fill_noise(np.uint64(noise_key(2016)), np.ones(CHANNELS), out)
    z = out.ravel()
    assert abs(z.mean()) < 0.01
    assert z.std() == pytest.approx(1.0, abs=0.01)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert stats.normaltest(z).pvalue > 1e-3
    correlation = np.atleast_2d(np.corrcoef(out.T))
    assert np.all(np.abs(correlation[np.triu_indices(CHANNELS, 1)]) < 0.02)
    lagged = float(np.atleast_2d(np.corrcoef(out[:-1, 0], out[1:, 0]))[0, 1])
    assert abs(lagged) < 0.02
    assert np.abs(z).max() < 6.67  # 32-bit uniforms: the largest draw Box-Muller can give


def test_a_bound_entry_is_the_compiled_function_without_dispatch() -> None:
    values = np.array([1.0, -2.0, 3.5])
    bound = bound_entry(all_finite, values)
    assert bound is not all_finite  # the entry point, not the dispatcher
    assert bound(values) is True
    values[1] = np.nan
    assert bound(values) is False  # the same array object, read afresh


def test_the_cycle_counter_runs_at_a_rate_of_its_own() -> None:
    first = cycle_count()
    total = sum(math.sqrt(i) for i in range(100_000))  # some work between the readings
    assert total > 0.0
    assert (cycle_count() > first) == CYCLE_COUNTER


@numba.njit(cache=True)
def _twice(x: float) -> float:
    return 2.0 * x


def test_compile_shared_waits_for_the_process_that_holds_the_compile_lock() -> None:
    pytest.importorskip("fcntl")
    import threading
    import time

    from smismo._jit import _compile_lock, compile_shared

    assert not _twice.overloads
    done = threading.Event()
    with _compile_lock(_twice.py_func):  # another process compiling it, as far as it knows
        # flock locks are per open file: a second open of the lock file in this process
        # conflicts with this one as another process's would

        def compile_then_say() -> None:
            compile_shared(_twice, 1.5)
            done.set()

        worker = threading.Thread(target=compile_then_say)
        worker.start()
        time.sleep(0.3)
        assert not done.is_set()  # waiting for the lock
    worker.join(timeout=60)
    assert done.is_set()
    assert compile_shared(_twice, 1.5) == (numba.float64,)
    assert _twice(1.5) == 3.0


@numba.njit(cache=True)
def _thrice(x: float) -> float:
    return 3.0 * x


@numba.njit(cache=True)
def _four_times(x: float) -> float:
    return 4.0 * x


def test_compile_shared_goes_on_unlocked_where_the_file_system_has_no_flock(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    fcntl = pytest.importorskip("fcntl")
    import errno
    import time

    from smismo import _jit

    def no_locks(descriptor: int, operation: int) -> None:
        raise OSError(errno.ENOLCK, "no locks available")

    def waited(seconds: float) -> None:
        raise AssertionError("a file system without flock is not a lock to wait for")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    monkeypatch.setattr(time, "sleep", waited)  # the lock's wait is its only sleep
    assert _jit.compile_shared(_thrice, 2.0) == (numba.float64,)
    assert _thrice(2.0) == 6.0


def test_compile_shared_compiles_itself_once_the_wait_is_too_long(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pytest.importorskip("fcntl")
    from smismo import _jit

    monkeypatch.setattr(_jit, "_LOCK_WAIT", 0.2)
    with _jit._compile_lock(_four_times.py_func):  # held by another process, never let go
        assert _jit.compile_shared(_four_times, 1.0) == (numba.float64,)
    assert _four_times(1.0) == 4.0
