"""Counter-based Gaussian noise: each draw a pure function of a key and its number (numba).

A run's measurement noise at sample ``k`` is ``sample_noise(key, k)`` on its three channels
``[v, p_p, p_r]``: no generator state, so a kernel computes it where it needs it (one
vector instruction for several runs side by side), and any engine, batch or piece of a
run gets the same numbers for the same key.

- The random bits are SplitMix64 (Steele, Lea and Flood 2014) at counters ``2 k`` and
  ``2 k + 1`` of the key's stream: ``mix(key + (i + 1) gamma)`` with its finaliser, a
  generator that passes BigCrush.
- Each 64-bit output gives two uniforms of 32 bits and, by Box-Muller, two normals
  ``sqrt(-2 log u1) (cos, sin)(2 pi u2)`` with the logarithm of :mod:`smismo._vecmath`
  and a cosine polynomial (absolute error below 1e-16). With 32-bit uniforms the largest
  draw is ``sqrt(64 log 2) = 6.66``; a standard normal exceeds that once in 4e10 draws.
- A seed (an integer or a sequence of them, as numpy takes it) becomes a key through
  ``numpy.random.SeedSequence`` (:func:`noise_key`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._vecmath import float_of, log_short

__all__ = ["CHANNELS", "fill_noise", "noise_key", "sample_noise"]

CHANNELS: Final = 3
"""Noise channels per sample: ``[v, p_p, p_r]``."""
_GAMMA: Final = np.uint64(0x9E3779B97F4A7C15)
_MIX1: Final = np.uint64(0xBF58476D1CE4E5B9)
_MIX2: Final = np.uint64(0x94D049BB133111EB)
_ONE: Final = np.uint64(1)
_S30: Final = np.uint64(30)
_S27: Final = np.uint64(27)
_S31: Final = np.uint64(31)
_S32: Final = np.uint64(32)
_LOW32: Final = np.uint64(0xFFFFFFFF)
_TWO52_BITS: Final = np.uint64(0x4330000000000000)
_TWO52: Final = 4503599627370496.0
_TWO_M32: Final = 2.0**-32
_TWO_PI: Final = 6.283185307179586
_COS_SERIES: Final = tuple(
    (-1.0) ** j / float(np.prod(np.arange(1, 2 * j + 1, dtype=np.float64))) for j in range(12)
)
"""(-1)^j / (2j)!, j = 0..11: cos(t) on |t| <= pi / 2 (remainder below 1e-17)."""


def noise_key(seed: int | Sequence[int]) -> int:
    """The 64-bit key [-] of a noise seed: ``SeedSequence(seed)``'s first word."""
    entropy = seed if isinstance(seed, int) else [int(value) for value in seed]
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint64)[0])


@jit
def _mix(key: np.uint64, counter: np.uint64) -> np.uint64:
    """SplitMix64's output at ``counter`` of the stream ``key``."""
    z = key + (counter + _ONE) * _GAMMA
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@jit
def _halves(bits: np.uint64) -> tuple[float, float]:
    """The top and bottom 32 bits of ``bits`` as uniform draws in (0, 1] and [0, 1)."""
    top = float_of(np.int64((bits >> _S32) | _TWO52_BITS)) - _TWO52  # type: ignore[arg-type]
    bottom = float_of(np.int64((bits & _LOW32) | _TWO52_BITS)) - _TWO52  # type: ignore[arg-type]
    return 1.0 - top * _TWO_M32, bottom * _TWO_M32


@jit
def _cos_turns(u: float) -> float:
    """``cos(2 pi u)`` [-] for ``u`` in [0, 1) (straight-line code)."""
    b = abs(u - 0.5)  # cos(2 pi u) = -cos(2 pi b)
    near = b <= 0.25
    t = _TWO_PI * (b if near else 0.5 - b)
    t2 = t * t
    c = _COS_SERIES
    poly = ((c[11] * t2 + c[10]) * t2 + c[9]) * t2 + c[8]
    poly = (((poly * t2 + c[7]) * t2 + c[6]) * t2 + c[5]) * t2 + c[4]
    poly = (((poly * t2 + c[3]) * t2 + c[2]) * t2 + c[1]) * t2 + c[0]
    return -poly if near else poly


@jit
def _box_muller(bits: np.uint64) -> tuple[float, float]:
    """Two independent standard normal draws [-] from the 64 random bits ``bits``."""
    u1, u2 = _halves(bits)
    radius = np.sqrt(-2.0 * log_short(u1))
    quarter = u2 - 0.25  # sin(2 pi u) = cos(2 pi (u - 1/4)), exact
    quarter = quarter + 1.0 if quarter < 0.0 else quarter
    return radius * _cos_turns(u2), radius * _cos_turns(quarter)


@jit
def sample_noise(key: np.uint64, k: int) -> tuple[float, float, float]:
    """The standard normal draws [-] of sample ``k`` on the three channels, stream ``key``.

    Box-Muller pairs from SplitMix64 outputs ``2 k`` (channels 0 and 1) and ``2 k + 1``
    (channel 2).
    """
    counter = np.uint64(2 * k)
    first, second = _box_muller(_mix(key, counter))
    third, _ = _box_muller(_mix(key, counter + _ONE))
    return first, second, third


@jit_entry
def fill_noise(key: np.uint64, factor: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out[k, j] = factor[j] sample_noise(key, k)[j]``: a run's noise, shape (N, 3).

    ``factor`` (3,) holds each channel's standard deviation (SI units).
    """
    for k in range(out.shape[0]):  # one loop over the samples: vectorised
        first, second, third = sample_noise(key, k)
        out[k, 0] = factor[0] * first
        out[k, 1] = factor[1] * second
        out[k, 2] = factor[2] * third
