"""The fast path's plain walk and classification: per row, direction and step, the largest
and smallest float32 slope of each column (:func:`_walk`), then each ray's digit where
it is certain (:func:`_classify`); the rest is flagged for the exact paths.
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.geomorphon.constants import _U, A_NEG, A_POS, CODE_ZERO, DC
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.jit import jit_inline as _jit_inline
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref

# --- fast path: slopes only -------------------------------------------------------------------
#
# Without float outputs and without a flat distance, a ray's ternary digit (and its bits
# for ``positive``/``negative``) depends only on the *values* of the zenith and nadir
# angles, not on which step holds them.  The fast path therefore keeps just the largest
# and smallest slope per (direction, column), walking direction -> step -> contiguous
# column run, then classifies a whole run at once.  Whatever it cannot decide with
# certainty (a comparison closer than the tolerance, a degenerate ray) flags the cell,
# which is then recomputed by :func:`_exact_cells`.

#: slopes beyond this (or infinite: no sample) are always left to the exact path
BIG_SLOPE = 1e6
#: step kinds: not sampled by any column / one inverse distance for all columns / per column
K_NONE, K_UNIFORM, K_CODED = 0, 1, 2
#: largest relative spread of inverse distances that a uniform step may have
MAX_SPREAD = 1e-9


@_jit_noref
def _step_table(invs, de_n, jlast, j0, npass, kinds, invu, invs32):
    """Classify each (pass, direction, step) of a row as K_NONE, K_UNIFORM (``invu`` holds
    the largest of its inverse distances, float32) or K_CODED (``invs32``: float32 copies
    of its inverse distances).  Returns the largest relative spread of the inverse
    distances of the uniform steps."""
    spread = 0.0
    for ps in range(npass):
        for i in range(8):
            dc = DC[i]
            sg = (dc + 1) // 2 if dc != 0 else 0
            for j in range(kinds.shape[2]):
                kinds[ps, i, j] = K_NONE
                if j < j0 or j > jlast[ps, i]:
                    continue
                nk = 1 if dc == 0 else de_n[sg, j]
                nin = 0
                lo = np.inf
                hi = -np.inf
                for k in range(nk):
                    v = invs[ps, i, j, k]
                    if v == v:
                        nin += 1
                        lo = min(lo, v)
                        hi = max(hi, v)
                if nin == 0:
                    continue
                if nk == 1:
                    kinds[ps, i, j] = K_UNIFORM
                    invu[ps, i, j] = np.float32(hi)
                    continue
                sp = (hi - lo) / lo if nin == nk else np.inf
                if sp <= MAX_SPREAD:
                    kinds[ps, i, j] = K_UNIFORM
                    invu[ps, i, j] = np.float32(hi)
                    spread = max(spread, sp)
                else:
                    kinds[ps, i, j] = K_CODED
                    for k in range(nk):
                        invs32[ps, i, j, k] = np.float32(invs[ps, i, j, k])
    return spread


@_jit
def _digit(a, b, okv, tt, w, q, comparison):
    """(+1 digit, -1 digit, undecided) of one ray from its largest / smallest float32
    slope ``a``/``b`` (``okv``: the ray is counted).  A slope is surely on one side of
    tan(threshold) ``tt`` when it is more than ``w`` away; two slopes surely differ when
    one exceeds the other times ``q``; slopes beyond BIG_SLOPE (or infinite: no sample)
    are left to the exact path."""
    az = abs(a)
    an = abs(b)
    pp, pm, unc = _digit_of(az, an, az > tt, an > tt, abs(az - tt) <= w, abs(an - tt) <= w,
                            q, comparison)
    sure = okv & (unc ^ True)
    return pp & sure, pm & sure, unc & okv


@_jit
def _digit_of(az, an, zo, no, uz, un, q, comparison):
    """(+1 digit, -1 digit, undecided) of a ray from |largest| / |smallest| slope ``az`` /
    ``an``, whether each is above its threshold (``zo``/``no``) and whether that is
    uncertain (``uz``/``un``); see :func:`_digit`."""
    gt = az > an * q
    lt = an > az * q
    tie = gt == lt  # (q > 1: never both)
    unc = uz | un | (max(az, an) > np.float32(BIG_SLOPE))
    if comparison == 0:
        act = zo | no
        pp = act & gt
        pm = act & lt
        unc = unc | (act & tie)
    else:
        both = zo & no
        pp = (both & gt) | (zo & (no ^ True))
        pm = (both & lt) | (no & (zo ^ True))
        unc = unc | (both & tie)
    return pp, pm, unc


@_jit_inline
def _classify_cols(ray, dg, m1, n1, accf, accc, accp, ca, cb, comparison, want_ints):
    """The loop of :func:`_classify` (``ray`` a :class:`.Ray`, ``dg`` a :class:`.Digits`)."""
    zn = ray.z[ray.lr + ray.dr]
    dc, i, pw = ray.dc, ray.i, ray.pw
    tt, w, q = dg.tt, dg.w, dg.q
    one = np.float32(1.0)
    sixteen = np.float32(16.0)
    zero = np.float32(0.0)
    fw = np.float32(256 * 2**i)
    fpw = np.float32(pw)
    fpos = np.float32(i)
    fneg = np.float32(32 * i)
    for c in range(ca, cb):
        u = _U(c)
        v = zn[_U(c + dc)]
        a = m1[u]
        b = n1[u]
        pp, pm, unc = _digit(a, b, v == v, tt, w, q, comparison)
        accf[u] += (one if pp else zero) + (sixteen if pm else zero) + (fw if unc else zero)
        if want_ints:
            sure = (unc | (v != v)) ^ True
            accc[u] += (fpw if pp else zero) - (fpw if pm else zero)
            accp[u] += ((fpos if sure & (a > tt) else zero)
                        + (fneg if sure & (-b > tt) else zero))


@_jit
def _pattern_fields(accc, accp, acci, lc_lo, lc_hi):
    """``acci`` (fields A_CODE, A_POS, A_NEG) from :func:`_classify`'s float32 sums."""
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        p = np.int32(accp[u])
        acci[u] = (np.int32(CODE_ZERO + np.int32(accc[u])) + ((p & 31) << A_POS)
                   + ((p >> 5) << A_NEG))


@_jit
def _cols(oa, ob, wz, ncols, gc0, off):
    """Columns [ca, cb) of [oa, ob) whose target ``off`` columns away is inside the block
    and the raster."""
    return max(oa, -off, -gc0 - off), min(ob, wz - off, ncols - gc0 - off)


@_jit_noref
def _walk1(zr, off, inv, ca, cb, zc, m1, n1):
    """One uniform step over columns [ca, cb): running max / min of (zr[c + off] - zc) * inv.

    The ``+ 0`` (it only turns -0 into +0, which no comparison tells apart) keeps LLVM from
    making the stores conditional: masked vector stores are several times slower than a
    max and a plain store."""
    z0 = np.float32(0.0)
    for c in range(ca, cb):
        u = _U(c)
        t = (zr[_U(c + off)] - zc[u]) * inv
        a = m1[u]
        b = n1[u]
        m1[u] = (t if t > a else a) + z0
        n1[u] = (t if t < b else b) + z0


@_jit_noref
def _walk(ray, oa, ob, m1, n1):
    """Running largest / smallest float32 slope over the steps j0..jl of ``ray`` (a
    :class:`.Ray`) for the counted columns [oa, ob): ``m1``/``n1`` start at -inf / +inf.

    Runs of four uniform steps share one pass over the columns (the running extremes stay
    in registers); the order of the samples does not change the extremes."""
    z, lr, dr, dc, gc0, ncols = ray.z, ray.lr, ray.dr, ray.dc, ray.gc0, ray.ncols
    j0, jl, kinds, invu, invs32, codes, zc = (ray.j0, ray.jl, ray.kinds, ray.invu, ray.invs32,
                                              ray.codes, ray.zc)
    wz = z.shape[1]
    j = j0
    while j <= jl:
        kd = kinds[j]
        if kd == K_NONE:
            j += 1
            continue
        if (kd == K_UNIFORM and j + 3 <= jl and kinds[j + 1] == K_UNIFORM
                and kinds[j + 2] == K_UNIFORM and kinds[j + 3] == K_UNIFORM):
            o0 = j * dc
            o1 = o0 + dc
            o2 = o1 + dc
            o3 = o2 + dc
            ca0, cb0 = _cols(oa, ob, wz, ncols, gc0, o0)
            ca3, cb3 = _cols(oa, ob, wz, ncols, gc0, o3)
            ia = max(ca0, ca3)  # the ranges shift monotonically with the step
            ib = min(cb0, cb3)
            z0 = z[lr + j * dr]
            z1 = z[lr + (j + 1) * dr]
            z2 = z[lr + (j + 2) * dr]
            z3 = z[lr + (j + 3) * dr]
            v0 = invu[j]
            v1 = invu[j + 1]
            v2 = invu[j + 2]
            v3 = invu[j + 3]
            if ia < ib:
                for c in range(ia, ib):
                    u = _U(c)
                    zz = zc[u]
                    a = m1[u]
                    b = n1[u]
                    t = (z0[_U(c + o0)] - zz) * v0
                    a = t if t > a else a
                    b = t if t < b else b
                    t = (z1[_U(c + o1)] - zz) * v1
                    a = t if t > a else a
                    b = t if t < b else b
                    t = (z2[_U(c + o2)] - zz) * v2
                    a = t if t > a else a
                    b = t if t < b else b
                    t = (z3[_U(c + o3)] - zz) * v3
                    a = t if t > a else a
                    b = t if t < b else b
                    m1[u] = a
                    n1[u] = b
            else:
                ib = ia
            # the columns of each step outside the shared range
            for q in range(4):
                oq = o0 + q * dc
                caq, cbq = _cols(oa, ob, wz, ncols, gc0, oq)
                zq = z[lr + (j + q) * dr]
                vq = invu[j + q]
                _walk1(zq, oq, vq, caq, min(cbq, ia), zc, m1, n1)
                _walk1(zq, oq, vq, max(caq, ib), cbq, zc, m1, n1)
            j += 4
            continue
        off = j * dc
        ca, cb = _cols(oa, ob, wz, ncols, gc0, off)
        zr = z[lr + j * dr]
        if kd == K_UNIFORM:
            _walk1(zr, off, invu[j], ca, cb, zc, m1, n1)
        else:
            z0 = np.float32(0.0)
            for c in range(ca, cb):
                u = _U(c)
                inv = invs32[j, _U(codes[j, u])]
                t = (zr[_U(c + off)] - zc[u]) * inv
                a = m1[u]
                b = n1[u]
                m1[u] = (t if t > a else a) + z0  # (+ 0: see _walk1)
                n1[u] = (t if t < b else b) + z0
        j += 1
