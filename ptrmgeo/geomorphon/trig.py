"""Vectorisable stand-ins for the octagon's libm trigonometry, with the margins that
certify a float32 output computed from them equal to the one computed with libm.

GRASS's azimuth, elongation and width (spec 9.2) go through libm ``atan``, ``sin`` and
``cos`` per cell.  libm calls keep a loop scalar; the functions here are branch-free, so a
loop over a row of cells compiles to vector code.  They are not libm: they differ from it
by a few units in the last place (ulp) of float64.  Each output is float32, though, and a
float32 rounding hides such a difference unless the float64 value lies within it of a
rounding boundary.  The fast path therefore computes each output with these functions,
checks that every value within a margin rounds to the same float32 (rounding is
monotonic: the two ends of an interval agreeing settles every value inside it), and
recomputes with libm the rare cells where they do not.

Error bounds (float64, against glibc's ``atan``, ``sin``, ``cos``; the tests measure them):

* :func:`atan_vec`: at most a few ulp of π/2 (≤ 1e-15 rad).  :data:`AZIMUTH_MARGIN`, in
  degrees, allows 2e-12, i.e. 3.5e-14 rad: 35× that, plus the roundings of
  ``(π/2 − β)·180/π``.
* :func:`sin_cos_of_atan`: ``sin(atan(b))``, ``cos(atan(b))`` as ``b/√(1+b²)``,
  ``1/√(1+b²)``: within 1e-15 (absolute) of libm's ``sin`` and ``cos`` of libm's
  ``atan(b)``.  A rotated extent ``x cos β − y sin β`` of points at most D from the
  centre then moves by ≤ 3.3e-15·D, a width (difference of two extents) by ≤ 7.5e-15·D;
  :data:`ROTATE_MARGIN` allows 1e-13·D.
"""

from __future__ import annotations

import math

from ptrmgeo.geomorphon.jit import jit_inline as _jit_inline

#: margin (degrees) of a fast azimuth (π/2 − β)·180/π: see the module's text
AZIMUTH_MARGIN = 2e-12
#: margin of a fast rotated width, relative to the octagon's largest ray distance
ROTATE_MARGIN = 1e-13
#: |b| up to which b·b stays finite in :func:`sin_cos_of_atan` (beyond: libm)
B_MAX = 1e150

_HALF_PI = math.pi / 2.0
_QUARTER_PI = math.pi / 4.0
_TAN_PI_8 = math.sqrt(2.0) - 1.0
_TAN_3PI_8 = math.sqrt(2.0) + 1.0
#: terms of the alternating Taylor series of atan(t) for |t| <= tan(π/8): the first one
#: left out, 0.4143**47 / 47, is below 1e-19
_N_TERMS = 23
#: their coefficients from the highest: (-1)^k / (2k + 1), k = 22 ... 1
_C = tuple((-1.0) ** k / (2 * k + 1) for k in range(_N_TERMS - 1, 0, -1))


@_jit_inline
def atan_vec(x: float) -> float:
    """atan(x) (radians) without a branch and with one division: for |x| in (tan(π/8),
    tan(3π/8)] π/4 + atan((|x| − 1)/(|x| + 1)), above π/2 + atan(−1/|x|), then a Taylor
    series of 23 terms in |t| ≤ tan(π/8).  NaN gives NaN, ±inf ±π/2.

    Examples
    --------
    >>> import math
    >>> abs(atan_vec(3.0) - math.atan(3.0)) < 1e-15
    True
    """
    ax = abs(x)
    mid = ax > _TAN_PI_8
    big = ax > _TAN_3PI_8
    num = -1.0 if big else (ax - 1.0 if mid else ax)
    den = ax if big else (ax + 1.0 if mid else 1.0)
    off = _HALF_PI if big else (_QUARTER_PI if mid else 0.0)
    t = num / den
    t2 = t * t
    # (Horner, written out: a loop over a coefficient array is not unrolled)
    q = _C[0]
    q = q * t2 + _C[1]
    q = q * t2 + _C[2]
    q = q * t2 + _C[3]
    q = q * t2 + _C[4]
    q = q * t2 + _C[5]
    q = q * t2 + _C[6]
    q = q * t2 + _C[7]
    q = q * t2 + _C[8]
    q = q * t2 + _C[9]
    q = q * t2 + _C[10]
    q = q * t2 + _C[11]
    q = q * t2 + _C[12]
    q = q * t2 + _C[13]
    q = q * t2 + _C[14]
    q = q * t2 + _C[15]
    q = q * t2 + _C[16]
    q = q * t2 + _C[17]
    q = q * t2 + _C[18]
    q = q * t2 + _C[19]
    q = q * t2 + _C[20]
    q = q * t2 + _C[21]
    return math.copysign(off + (t + t * (t2 * q)), x)


@_jit_inline
def sin_cos_of_atan(b: float) -> tuple[float, float]:
    """(sin(atan(b)), cos(atan(b))) as (b/√(1+b²), 1/√(1+b²)), without libm's sin and
    cos; for |b| < :data:`B_MAX`.

    Examples
    --------
    >>> sn, cs = sin_cos_of_atan(1.0)
    >>> abs(sn - math.sin(math.pi / 4)) < 1e-15 and abs(cs - math.cos(math.pi / 4)) < 1e-15
    True
    """
    cs = 1.0 / math.sqrt(1.0 + b * b)
    return b * cs, cs
