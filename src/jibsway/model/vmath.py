"""Branch-free sin, cos, tanh and exp that LLVM can vectorize, for the lane engine.

numba compiles ``math.sin`` and friends to calls into the C library, one value per call,
which stops LLVM's loop vectorizer (this numba has no SVML: ``icc_rt`` is not installed,
and it does not ask LLVM for glibc's libmvec).  These functions are straight-line float
arithmetic with selects instead of branches, so a loop over lanes that calls them
(inlined) becomes SIMD code.  They follow fdlibm's algorithms (Sun's freely distributable
libm, the source of most C libraries' sin and tanh), without its branches:

``vsincos(x)``
    ``x = n pi/2 + (y0 + y1)`` by fdlibm's three-step Cody-Waite reduction (``pi/2`` split
    in 33-bit parts, so ``n * part`` is exact for ``|n| < 2^20``), then fdlibm's
    ``__kernel_sin``/``__kernel_cos`` polynomials on ``[-pi/4, pi/4]`` and the quadrant
    ``n mod 4`` chosen by selects.  Valid range ``|x| <= 8e5`` (``|n| < 2^19``); outside it
    the reduction loses bits.
``vexpm1(x)``, ``vexp(x)``
    ``x = k ln2 + r``, ``|r| <= ln2/2``, a degree-13 Taylor polynomial for ``expm1(r)``
    (truncation below 2e-17 relative), then ``2^k`` with ``k`` put in the exponent
    field.  Valid range ``-700 <= x <= 700``; ``vexp`` returns 0 below
    -708 (where exp underflows to subnormals).
``vtanh(x)``
    fdlibm's formulas, picked by a select: ``-t / (t + 2)`` with ``t = expm1(-2|x|)`` for
    ``|x| < 1``, ``1 - 2 / (expm1(2|x|) + 2)`` above, 1 for ``|x| >= 22``; every real x.

Measured against the C library (``tests/test_lanes.py`` asserts at most 2 ulp on dense
samples, edge values and hypothesis draws): at most 1 ulp for all four on the ranges
above, with 80-95 % of the values equal to the bit (glibc rounds almost correctly, these
are faithfully rounded).  NaN gives NaN, +-inf gives NaN for sin and cos and +-1 for tanh.
"""

from __future__ import annotations

import math
from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .._jit import kernel

# fdlibm e_rem_pio2.c: 2/pi and pi/2 in 33-bit parts with their tails
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_2T = 2.02226624879595063154e-21
_PIO2_3 = 2.02226624871116645580e-21
_PIO2_3T = 8.47842766036889956997e-32
_ROUND = 6755399441055744.0  # 1.5 * 2^52: x + _ROUND - _ROUND rounds x to an integer
# fdlibm k_sin.c
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# FreeBSD k_cos.c
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
# fdlibm s_expm1.c: ln2 split so that k * _LN2_HI is exact for |k| < 2^20
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e00
_VSIN_MAX = 8.0e5
_VEXP_MAX = 700.0
VSIN_RANGE = (-_VSIN_MAX, _VSIN_MAX)
VEXP_RANGE = (-_VEXP_MAX, _VEXP_MAX)


@kernel(force_inline=True)
def _rem_pio2(x: float) -> tuple[float, float, int]:
    """``(y0, y1, n)`` with ``x = n pi/2 + y0 + y1`` (fdlibm's medium case, three steps)."""
    fn = (x * _INVPIO2 + _ROUND) - _ROUND
    t = x - fn * _PIO2_1
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r  # the third step replaces the second's tail (pio2_2t = pio2_3 + pio2_3t)
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    return y0, y1, int(fn)


@kernel(force_inline=True)
def _ksin(x: float, y: float) -> float:
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@kernel(force_inline=True)
def _kcos(x: float, y: float) -> float:
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@kernel(force_inline=True)
def vsincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``, branch-free, for ``|x| <= 8e5`` (see the module docstring)."""
    y0, y1, n = _rem_pio2(x)
    s = _ksin(y0, y1)
    c = _kcos(y0, y1)
    # quadrant q = n mod 4: sin is (s, c, -s, -c)[q], cos is (c, -s, -c, s)[q]; two-way
    # selects only, which LLVM turns into vector blends
    swap = (n & 1) != 0
    sin = c if swap else s
    cos = s if swap else c
    nsin = -sin
    ncos = -cos
    sin = nsin if (n & 2) != 0 else sin
    cos = ncos if ((n + 1) & 2) != 0 else cos
    return sin, cos


@kernel(force_inline=True)
def vsin(x: float) -> float:
    """``sin x``, branch-free, for ``|x| <= 8e5``."""
    return vsincos(x)[0]


@kernel(force_inline=True)
def vcos(x: float) -> float:
    """``cos x``, branch-free, for ``|x| <= 8e5``."""
    return vsincos(x)[1]


@intrinsic
def _int_bits_as_float(typingctx: Any, bits: Any) -> Any:
    """The float64 whose IEEE 754 bits are the int64 ``bits`` (an LLVM bitcast: one
    register move, which the vectorizer keeps in vector registers)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@kernel(force_inline=True)
def _pow2(k: int) -> float:
    """``2^k`` for ``-1022 <= k <= 1023``, exact: the biased exponent ``k + 1023`` in the
    exponent field (a multiplication by ``2^52``, which LLVM emits as a shift)."""
    bits = (k + 1023) * 4503599627370496
    return _int_bits_as_float(bits)  # type: ignore[call-arg]  # numba supplies typingctx


@kernel(force_inline=True)
def _expm1_parts(x: float) -> tuple[float, float, float]:
    """``(em_hi, em_lo, 2^k)``: ``expm1(r)`` as a double-double; ``x = k ln2 + r``."""
    fk = (x * _INVLN2 + _ROUND) - _ROUND
    hi = x - fk * _LN2_HI
    lo = fk * _LN2_LO
    r = hi - lo
    # Taylor series of expm1 to r^13 (r^14/14! < 2e-17 relative at |r| = ln2/2)
    p = 1.0 / 6227020800.0
    p = 1.0 / 479001600.0 + r * p
    p = 1.0 / 39916800.0 + r * p
    p = 1.0 / 3628800.0 + r * p
    p = 1.0 / 362880.0 + r * p
    p = 1.0 / 40320.0 + r * p
    p = 1.0 / 5040.0 + r * p
    p = 1.0 / 720.0 + r * p
    p = 1.0 / 120.0 + r * p
    p = 1.0 / 24.0 + r * p
    p = 1.0 / 6.0 + r * p
    p = 0.5 + r * p
    # r = hi - lo rounded; its error c re-enters as exp(r + c) ~ exp(r) (1 + c)
    c = (hi - r) - lo
    tail = r * r * p + c * (1.0 + r)
    em = r + tail
    return em, (r - em) + tail, _pow2(int(fk))


@kernel(force_inline=True)
def _expm1_dd(x: float) -> tuple[float, float]:
    """``expm1(x)`` as a double-double ``(hi, lo)``, for ``-700 <= x <= 40``."""
    em, em_lo, s = _expm1_parts(x)
    a = s * em  # exact: s is a power of two
    b = s - 1.0  # exact for |k| < 53
    v = a + b
    bb = v - a
    err = (a - (v - bb)) + (b - bb)
    return v, err + s * em_lo


@kernel(force_inline=True)
def vexpm1(x: float) -> float:
    """``exp(x) - 1``, branch-free, for ``-700 <= x <= 700``."""
    em, _, s = _expm1_parts(x)
    return s * em + (s - 1.0)


@kernel(force_inline=True)
def vexp(x: float) -> float:
    """``exp(x)``, branch-free, for ``-700 <= x <= 700``; 0 below -708."""
    inside = x > -708.0
    xc = x if inside else -708.0
    em, _, s = _expm1_parts(xc)
    v = s * (1.0 + em)
    low = x if x != x else 0.0
    return v if inside else low


@intrinsic
def _fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma``: one instruction with FMA)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.fma(args[0], args[1], args[2])

    return types.float64(types.float64, types.float64, types.float64), codegen


@kernel(force_inline=True)
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """The exact product ``a b = p + e``: ``e = fma(a, b, -p)`` is exact, the same value as
    Dekker's splitting gives in seventeen operations."""
    p = a * b
    return p, _fma(a, b, -p)  # type: ignore[call-arg]  # numba supplies typingctx


@kernel(force_inline=True)
def vtanh(x: float) -> float:
    """``tanh x``, branch-free, every real ``x``.

    fdlibm's s_tanh.c formulas chosen by a select: ``1 - 2 / (expm1(2|x|) + 2)`` for
    ``|x| >= 1``, 1 from 22 on; below 1, ``-t / (t + 2)`` with ``t = expm1(-2|x|)`` as
    a double-double and one correction step of the quotient (plain doubles there gave
    3 ulp).
    """
    a = abs(x)
    small = a < 1.0
    ac = a if a < 22.0 else 22.0
    neg = -2.0 * ac
    pos = 2.0 * ac
    th, tl = _expm1_dd(neg if small else pos)
    d = th + 2.0
    # both formulas divide by d: one division, its numerator selected (the same bits)
    q = (-th if small else 2.0) / d
    big = 1.0 - q
    dl = ((2.0 - d) + th) + tl
    z0 = q
    pr, pe = _two_prod(z0, d)
    num = ((-th - pr) - pe) - tl - z0 * dl
    fine = z0 + num / d
    z = fine if small else big
    z = z if a < 22.0 else 1.0
    z = math.copysign(z, x)
    return z if x == x else x
