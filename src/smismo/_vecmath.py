"""Elementary functions in plain arithmetic, which the compiler vectorises (numba).

numba compiles ``x ** y``, ``math.exp`` and ``math.log`` to scalar calls of the C library:
a loop over scenarios that contains one stays scalar. The functions here are written with
multiplications, additions, one division, comparisons and bit operations only, so a loop
over lanes evaluates four or eight of them in one vector instruction:

- :func:`log_parts`: ``log(x)`` as an unevaluated sum ``hi + lo`` (about 2^-100 relative);
- :func:`exp_sum`: ``exp(hi + lo)`` within about one unit in the last place;
- :func:`power`: ``x ** y`` for ``x > 0`` from those two (the library's ``pow`` to about
  one unit in the last place over the range the plant uses: tests/test_vecmath.py).

The methods are the textbook ones (Muller et al., Handbook of Floating-Point Arithmetic):
``x = m 2^e`` with ``m`` in [sqrt(1/2), sqrt(2)), ``log(m) = 2 atanh(s)`` with
``s = (m - 1) / (m + 1)`` by its series, and ``exp(r) 2^k`` with ``|r| <= log(2) / 2`` by
its Taylor polynomial. The error-free products use a fused multiply-add (:func:`fma`),
which no compiler option turns into anything else. ``NUMBA_DISABLE_JIT=1`` runs the same
code as Python (:func:`fma` then exact with fractions).
"""

from __future__ import annotations

import struct
from fractions import Fraction
from typing import Any, Final

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from smismo._jit import jit

__all__ = [
    "bits_of",
    "exp_sum",
    "float_of",
    "fma",
    "larger",
    "log_parts",
    "log_short",
    "power",
    "smaller",
]

LN2_HI: Final = 6.93147180369123816490e-01
"""log(2) to 32 significant bits (exact times any exponent) [-]."""
LN2_LO: Final = 1.90821492927058770002e-10
"""log(2) - LN2_HI [-]."""
INVERSE_LN2: Final = 1.44269504088896338700e00
"""1 / log(2) [-]."""
SQRT2: Final = 1.4142135623730951
_ROUNDER: Final = 6755399441055744.0
"""1.5 * 2^52: added and subtracted, rounds a double to an integer (and holds it in the low
bits of its representation)."""
_EXPONENT_BASE: Final = 4503599627370496.0 + 1023.0
"""2^52 + the exponent bias: a biased exponent e put in the low bits of 2^52, minus this,
is e - 1023 as a double (a conversion without the int-to-double instruction)."""
_MANTISSA: Final = 0x000FFFFFFFFFFFFF
_ONE_BITS: Final = 0x3FF0000000000000
_TWO52_BITS: Final = 0x4330000000000000
_SMALLEST_NORMAL: Final = 2.2250738585072014e-308
_TWO54: Final = 18014398509481984.0

_LOG_SERIES: Final = tuple(2.0 / (2 * k + 1) for k in range(1, 12))
"""2 / (2k + 1), k = 1..11: ``log(m) = 2 s + s * sum_k c_k s^(2k)`` (|s| <= 0.1716, so
the first term left out is below 2^-60 of the sum)."""
_EXP_SERIES: Final = (
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
)
"""1 / j!, j = 0..13: the Taylor polynomial of exp on |r| <= log(2) / 2 (remainder below
2^-57)."""


if getattr(numba.config, "DISABLE_JIT", 0):  # pragma: no cover - the debugging mode

    def fma(a: float, b: float, c: float) -> float:
        """``a * b + c`` rounded once (exact with fractions when not compiled)."""
        return float(Fraction(a) * Fraction(b) + Fraction(c))

    def bits_of(x: float) -> int:
        """The IEEE 754 representation of ``x`` as a signed 64-bit integer."""
        bits: int = struct.unpack("<q", struct.pack("<d", x))[0]
        return bits

    def float_of(bits: int) -> float:
        """The double whose IEEE 754 representation is ``bits``."""
        value: float = struct.unpack("<d", struct.pack("<q", bits))[0]
        return value

else:

    @intrinsic
    def _fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:  # pragma: no cover - compiled
        def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
            return builder.fma(*arguments)

        return types.float64(types.float64, types.float64, types.float64), codegen

    @intrinsic
    def _bits_of(typingctx: Any, x: Any) -> Any:  # pragma: no cover - compiled
        def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
            return builder.bitcast(arguments[0], context.get_value_type(types.int64))

        return types.int64(types.float64), codegen

    @intrinsic
    def _float_of(typingctx: Any, bits: Any) -> Any:  # pragma: no cover - compiled
        def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
            return builder.bitcast(arguments[0], context.get_value_type(types.float64))

        return types.float64(types.int64), codegen

    _fused: Any = _fma  # the intrinsics, untyped for mypy (it sees their typing hooks)
    _representation: Any = _bits_of
    _reinterpreted: Any = _float_of

    @jit
    def fma(a: float, b: float, c: float) -> float:
        """``a * b + c`` rounded once (LLVM's fma: one instruction where the CPU has it)."""
        value: float = _fused(float(a), float(b), float(c))
        return value

    @jit
    def bits_of(x: float) -> int:
        """The IEEE 754 representation of ``x`` as a signed 64-bit integer."""
        bits: int = _representation(float(x))
        return bits

    @jit
    def float_of(bits: int) -> float:
        """The double whose IEEE 754 representation is ``bits``."""
        value: float = _reinterpreted(numba.int64(bits))
        return value


@jit
def larger(a: float, b: float) -> float:
    """``max(a, b)`` as a selection (numba's ``max`` is a call a vectorised loop cannot hold)."""
    return b if b > a else a


@jit
def smaller(a: float, b: float) -> float:
    """``min(a, b)`` as a selection (see :func:`larger`)."""
    return b if b < a else a


@jit
def _top_bits(bits: int) -> int:
    """``bits >> 52`` of a non-negative representation, as a logical shift.

    AVX2 has no 64-bit arithmetic shift of vectors.
    """
    shifted: int = np.int64(np.uint64(bits) >> np.uint64(52))  # type: ignore[assignment]
    return shifted


@jit
def _log_series(s2: float) -> float:
    """``sum_k c_k s2^k`` of :data:`_LOG_SERIES` (Estrin's scheme: a short chain)."""
    c = _LOG_SERIES
    s4 = s2 * s2
    s8 = s4 * s4
    a0, a1 = fma(c[1], s2, c[0]), fma(c[3], s2, c[2])
    a2, a3 = fma(c[5], s2, c[4]), fma(c[7], s2, c[6])
    a4, a5 = fma(c[9], s2, c[8]), c[10]
    b0, b1, b2 = fma(a1, s4, a0), fma(a3, s4, a2), fma(a5, s4, a4)
    return fma(fma(b2, s8, b1), s8, b0)


@jit
def _exp_quotient(r: float) -> float:
    """``(exp(r) - 1) / r`` [-] by its Taylor polynomial (Estrin's scheme: a short chain)."""
    e = _EXP_SERIES  # q(r) = sum_j e[j + 1] r^j, j = 0..12
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    a0, a1, a2 = fma(e[2], r, e[1]), fma(e[4], r, e[3]), fma(e[6], r, e[5])
    a3, a4, a5 = fma(e[8], r, e[7]), fma(e[10], r, e[9]), fma(e[12], r, e[11])
    b0, b1, b2 = fma(a1, r2, a0), fma(a3, r2, a2), fma(a5, r2, a4)
    c0, c1 = fma(b1, r4, b0), fma(e[13], r4, b2)
    return fma(c1, r8, c0)


@jit
def _two_sum(a: float, b: float) -> tuple[float, float]:
    """``a + b`` as ``(s, err)`` with ``s + err`` exact (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@jit
def _reduced(bits: int) -> tuple[float, float]:
    """``(e, m)`` with ``x = m 2^e`` and ``m`` in [sqrt(1/2), sqrt(2)).

    ``bits`` is the representation of a normal ``x > 0``.
    """
    exponent = float_of(_top_bits(bits) | _TWO52_BITS) - _EXPONENT_BASE
    m = float_of((bits & _MANTISSA) | _ONE_BITS)  # [1, 2)
    big = m > SQRT2
    return (exponent + 1.0 if big else exponent), (0.5 * m if big else m)


@jit
def log_parts(x: float) -> tuple[float, float]:
    """``log(x)`` [-] of a finite ``x > 0`` as ``(hi, lo)``: hi + lo to about 2^-100.

    ``|lo|`` is below about 2% of ``|hi|`` (the sum is not renormalised: its users add
    ``lo`` to a correction term anyway).
    """
    tiny = x < _SMALLEST_NORMAL  # subnormals: scaled into the normal range first
    scaled = x * _TWO54 if tiny else x
    exponent, m = _reduced(bits_of(scaled))
    exponent = exponent - 54.0 if tiny else exponent
    f = m - 1.0  # exact (m within a factor 2 of 1)
    d_hi, d_lo = _two_sum(m, 1.0)
    q = 1.0 / d_hi
    s = f * q
    # the residual f - s d exactly (fma), then the correction of s to about 2^-105
    residual = -fma(s, d_hi, -f) - s * d_lo
    s_lo = residual * q
    s2 = s * s
    tail = s * s2 * _log_series(s2)  # 2 s^3 / 3 + 2 s^5 / 5 + ...
    hi, err = _two_sum(exponent * LN2_HI, 2.0 * s)
    return hi, err + 2.0 * s_lo + tail + exponent * LN2_LO


@jit
def log_short(x: float) -> float:
    """``log(x)`` [-] of a finite normal ``x > 0`` within a few units in the last place.

    :func:`log_parts` without its corrections (for noise, where that is plenty).
    """
    exponent, m = _reduced(bits_of(x))
    s = (m - 1.0) / (m + 1.0)
    s2 = s * s
    return exponent * LN2_HI + (2.0 * s + (s * s2 * _log_series(s2) + exponent * LN2_LO))


@jit
def exp_sum(hi: float, lo: float) -> float:
    """``exp(hi + lo)`` [-] for ``|hi + lo| < 708`` (``lo`` a small correction of ``hi``)."""
    shifted = hi * INVERSE_LN2 + _ROUNDER
    k = shifted - _ROUNDER  # the nearest integer to hi / log(2)
    r = (hi - k * LN2_HI) + (lo - k * LN2_LO)
    poly = fma(r, _exp_quotient(r), 1.0)  # 1 + r q(r): one rounding at the end
    scale = float_of((bits_of(shifted) - bits_of(_ROUNDER) + 1023) << 52)
    return poly * scale


@jit
def power(x: float, y: float) -> float:
    """``x ** y`` [-] for ``x > 0`` finite and ``|y log(x)| < 708``.

    Within about one unit in the last place of the library's ``pow`` (measured over the
    plant's range in tests/test_vecmath.py).
    """
    hi, lo = log_parts(x)
    product = y * hi
    correction = fma(y, hi, -product) + y * lo
    t_hi = product + correction  # renormalised (Fast2Sum): exp_sum's lo must be small
    t_lo = correction - (t_hi - product)
    return exp_sum(t_hi, t_lo)
