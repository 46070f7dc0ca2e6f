"""The fast path's step walk: where each ray's zenith (nadir) lies, for the float outputs
and the flat distance (:func:`_walk_steps`, :func:`_classify_steps`), the flat
distance's list path (:func:`_classify_fd`, :func:`_walk_list`) and the exact choice of
the steps the walk left open (:func:`_resolve_steps`).
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.geomorphon.classify import K_NONE, K_UNIFORM, _cols, _digit_of
from ptrmgeo.geomorphon.constants import (
    _U,
    A_NEG,
    A_POS,
    DC,
    DR,
    J_ABSENT,
    J_SEARCH,
    J_STEP_N,
    J_STEP_Z,
    TILE,
    TOL,
    Digits,
)
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.jit import jit_inline as _jit_inline
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref
from ptrmgeo.geomorphon.rays import _memo_atan2, _ray_end

# --- fast path with steps: float outputs and the flat distance --------------------------------
#
# The float outputs need the height and distance of the sample that holds each ray's zenith
# (nadir), and with a flat distance the threshold itself depends on that distance.  The
# step walk therefore also keeps, per column, the second largest (smallest) slope, the step
# holding the extreme and its float32 height: where the extreme is ahead of the runner-up
# by more than the rounding error, the exact path (which compares float64 slopes and,
# within 1e-12, libm atan2) picks the same step, and float32(z - zc) equals GRASS's
# float32 of the float64 difference (double rounding is innocuous for p >= 2p' + 2).

#: rows of the step walk's state (per column, float32)
S_M1, S_M2, S_JZ, S_HZ, S_N1, S_N2, S_JN, S_HN = 0, 1, 2, 3, 4, 5, 6, 7
#: the state is one flat float32 array, row k at k * SW (a constant: the rows' distances
#: are then known to LLVM, which otherwise checks each pair of them for overlap on entry
#: to every vectorised loop); columns are relative to the tile's first (a tile <= SW)
SW = TILE
O_M1, O_M2, O_JZ, O_HZ, O_N1, O_N2, O_JN, O_HN = (np.uint64(k * SW) for k in range(8))


@_jit
def _step_upd(t, h, jf, a, a2, ja, ha, b, b2, jb, hb):
    """Fold slope ``t`` (height ``h``, step ``jf``) into the largest slope ``a`` (first step
    ``ja``, height ``ha``) and the runner-up ``a2``, and likewise the smallest ``b``."""
    up = t > a
    lo = a if up else t
    a2 = lo if lo > a2 else a2
    a = t if up else a
    ja = jf if up else ja
    ha = h if up else ha
    dn = t < b
    hi = b if dn else t
    b2 = hi if hi < b2 else b2
    b = t if dn else b
    jb = jf if dn else jb
    hb = h if dn else hb
    return a, a2, ja, ha, b, b2, jb, hb


@_jit_inline
def _put_state(st, v, a, a2, ja, ha, b, b2, jb, hb):
    """Store the step-walk state of tile column (or list position) ``v`` (uint64)."""
    st[O_M1 + v] = a
    st[O_M2 + v] = a2
    st[O_JZ + v] = ja
    st[O_HZ + v] = ha
    st[O_N1 + v] = b
    st[O_N2 + v] = b2
    st[O_JN + v] = jb
    st[O_HN + v] = hb


@_jit_noref
def _walk1_steps(zr, off, inv, jf, ca, cb, zc, st, sb):
    """One uniform step of the step walk over columns [ca, cb) (``+ 0``: see :func:`_walk1`);
    ``sb``: the tile's first column, column 0 of the flat state ``st`` (see SW)."""
    z0 = np.float32(0.0)
    for c in range(ca, cb):
        u = _U(c)
        v = _U(c - sb)
        h = zr[_U(c + off)] - zc[u]
        a, a2, ja, ha, b, b2, jb, hb = _step_upd(
            h * inv, h, jf, st[O_M1 + v], st[O_M2 + v], st[O_JZ + v], st[O_HZ + v], st[O_N1 + v],
            st[O_N2 + v], st[O_JN + v], st[O_HN + v])
        st[O_M1 + v] = a + z0
        st[O_M2 + v] = a2
        st[O_JZ + v] = ja
        st[O_HZ + v] = ha
        st[O_N1 + v] = b + z0
        st[O_N2 + v] = b2
        st[O_JN + v] = jb
        st[O_HN + v] = hb


@_jit_noref
def _walk_steps(ray, oa, ob, st, sb):
    """:func:`_walk` of ``ray`` (a :class:`.Ray`) keeping the step walk's state ``st``
    (flat, rows O_*, columns from the tile's first ``sb``), steps in increasing order for
    every column (the first of equal slopes holds the extreme); runs of four (else two)
    uniform steps share one pass over the columns (:func:`_walk_run_steps`)."""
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
        if kd == K_UNIFORM and j + 1 <= jl and kinds[j + 1] == K_UNIFORM:
            nq = 4 if (j + 3 <= jl and kinds[j + 2] == K_UNIFORM
                       and kinds[j + 3] == K_UNIFORM) else 2
            if nq == 4:
                _walk_run_steps(ray, oa, ob, j, True, st, sb)
            else:
                _walk_run_steps(ray, oa, ob, j, False, st, sb)
            j += nq
            continue
        off = j * dc
        ca, cb = _cols(oa, ob, wz, ncols, gc0, off)
        zr = z[lr + j * dr]
        jf = np.float32(j)
        if kd == K_UNIFORM:
            _walk1_steps(zr, off, invu[j], jf, ca, cb, zc, st, sb)
        else:
            for c in range(ca, cb):
                u = _U(c)
                v = _U(c - sb)
                h = zr[_U(c + off)] - zc[u]
                inv = invs32[j, _U(codes[j, u])]
                (st[O_M1 + v], st[O_M2 + v], st[O_JZ + v], st[O_HZ + v], st[O_N1 + v], st[O_N2 + v],
                 st[O_JN + v], st[O_HN + v]) = _step_upd(
                    h * inv, h, jf, st[O_M1 + v], st[O_M2 + v], st[O_JZ + v], st[O_HZ + v],
                    st[O_N1 + v], st[O_N2 + v], st[O_JN + v], st[O_HN + v])
        j += 1


@_jit_inline
def _walk_run_steps(ray, oa, ob, j, four, st, sb):
    """Uniform steps j .. j + nq - 1 (``nq`` 4 where ``four``, else 2) of the step walk of
    ``ray`` (a :class:`.Ray`) in one pass over the columns they share (the state stays in
    registers), then each step's other columns, in step order per column.  Inlined with
    ``four`` a constant: LLVM does not unswitch the column loop on it (a test per column,
    and masked loads of the rows of steps 3 and 4)."""
    z, lr, dr, dc, gc0, ncols = ray.z, ray.lr, ray.dr, ray.dc, ray.gc0, ray.ncols
    invu, zc = ray.invu, ray.zc
    wz = z.shape[1]
    nq = 4 if four else 2
    o0 = j * dc
    ol = o0 + (nq - 1) * dc
    ca0, cb0 = _cols(oa, ob, wz, ncols, gc0, o0)
    cal, cbl = _cols(oa, ob, wz, ncols, gc0, ol)
    ia = max(ca0, cal)  # the ranges shift monotonically with the step
    ib = min(cb0, cbl)
    j2 = j + 2 if four else j  # (steps 2, 3 are not read with nq = 2)
    z0 = z[lr + j * dr]
    z1 = z[lr + (j + 1) * dr]
    z2 = z[lr + j2 * dr]
    z3 = z[lr + (j2 + 1) * dr]
    v0 = invu[j]
    v1 = invu[j + 1]
    v2 = invu[j2]
    v3 = invu[j2 + 1]
    f0 = np.float32(j)
    f1 = np.float32(j + 1)
    f2 = np.float32(j + 2)
    f3 = np.float32(j + 3)
    if ia < ib:
        for c in range(ia, ib):
            u = _U(c)
            v = _U(c - sb)
            zz = zc[u]
            a, a2, ja, ha, b, b2, jb, hb = (st[O_M1 + v], st[O_M2 + v], st[O_JZ + v],
                                            st[O_HZ + v], st[O_N1 + v], st[O_N2 + v],
                                            st[O_JN + v], st[O_HN + v])
            h = z0[_U(c + o0)] - zz
            a, a2, ja, ha, b, b2, jb, hb = _step_upd(h * v0, h, f0, a, a2, ja, ha, b, b2, jb,
                                                     hb)
            h = z1[_U(c + o0 + dc)] - zz
            a, a2, ja, ha, b, b2, jb, hb = _step_upd(h * v1, h, f1, a, a2, ja, ha, b, b2, jb,
                                                     hb)
            if four:
                h = z2[_U(c + o0 + 2 * dc)] - zz
                a, a2, ja, ha, b, b2, jb, hb = _step_upd(h * v2, h, f2, a, a2, ja, ha, b, b2,
                                                         jb, hb)
                h = z3[_U(c + o0 + 3 * dc)] - zz
                a, a2, ja, ha, b, b2, jb, hb = _step_upd(h * v3, h, f3, a, a2, ja, ha, b, b2,
                                                         jb, hb)
            _put_state(st, v, a, a2, ja, ha, b, b2, jb, hb)
    else:
        ib = ia
    for part in range(2):
        for q in range(nq):
            oq = o0 + q * dc
            caq, cbq = _cols(oa, ob, wz, ncols, gc0, oq)
            if part == 0:
                cbq = min(cbq, ia)
            else:
                caq = max(caq, ib)
            _walk1_steps(z[lr + (j + q) * dr], oq, invu[j + q], np.float32(j + q), caq, cbq,
                         zc, st, sb)


@_jit_noref
def _side(dist, de_n, i, j, fd):
    """1: step j of direction i is beyond ``fd`` for every column, -1: within for every
    column, 0: mixed."""
    dc = DC[i]
    nk = 1 if dc == 0 else de_n[(dc + 1) // 2, j]
    beyond = 0
    for k in range(nk):
        if dist[i, j, k] > fd:
            beyond += 1
    return 1 if beyond == nk else (-1 if beyond == 0 else 0)


@_jit_noref
def _flat_steps(dist, de_n, fd, j0, jlast, jflat):
    """For the flat distance: ``jflat[i] = (lo, hi)``: steps <= lo of direction i are within
    ``fd`` for every column, steps > hi beyond it for every column (those between: some
    columns each side, left to the exact path)."""
    for i in range(8):
        jl = jlast[0, i]
        lo = j0 - 1
        for j in range(j0, jl + 1):
            if _side(dist, de_n, i, j, fd) < 0:
                lo = j
            else:
                break
        hi = jl
        for j in range(jl, j0 - 1, -1):
            if _side(dist, de_n, i, j, fd) > 0:
                hi = j - 1
            else:
                break
        jflat[i, 0] = np.float32(lo)
        jflat[i, 1] = np.float32(max(hi, lo))


@_jit
def _fd_consts(tt, w, q, rt, fh, wf, jflo, jfhi, s):
    """The float32 constants of the digits, a :class:`.Digits` (tt, w, q, rt, fh, wf, jflo,
    jfhi, tlo); ``tlo``: a slope below it is below both thresholds wherever its step lies
    (fh / s with a relative margin of 1e-3, far above the slopes' rounding error)."""
    return Digits(np.float32(tt), np.float32(w), np.float32(q), np.float32(rt), np.float32(fh),
                  np.float32(wf), np.float32(jflo), np.float32(jfhi),
                  np.float32(0.999 * np.float32(fh) / s))


@_jit
def _fd_known(az, tt, w, tlo):
    """Whether the side of |slope| ``az`` against the flat distance's two thresholds is
    known whatever step holds it: above tan(thr) + w it is above both (beyond fd the
    threshold atan2(fh, d) < thr), below ``tlo`` below both (|h| = slope * d < slope * s <
    fh)."""
    return (az > tt + w) | (az < tlo)


@_jit_inline
def _fd_digit(az, an, tt, w, tlo, q, comparison, either):
    """(+1 digit, -1 digit, undecided, needs the step) of a ray under a flat distance from
    its |largest| / |smallest| slope alone.  It needs its zenith's (nadir's) step unless
    the side of both against their thresholds is known (:func:`_fd_known`), or, with
    ``either``, that of one is and the digit is the same whichever side the other is on
    (anglev1: a zenith surely above makes the nadir's side irrelevant; on mountains that
    leaves some 0.1-0.3 % of the rays instead of 5-10 %).  The integer outputs also need
    each side itself: no ``either`` for them."""
    kz = _fd_known(az, tt, w, tlo)
    kn = _fd_known(an, tt, w, tlo)
    zo = az > tt
    no = an > tt
    pp, pm, unc = _digit_of(az, an, zo | (kz ^ True), no | (kn ^ True), False, False, q,
                            comparison)
    need = (kz & kn) ^ True
    if either:
        p2, m2, u2 = _digit_of(az, an, zo & kz, no & kn, False, False, q, comparison)
        same = (pp == p2) & (pm == m2) & (unc == u2)
        need = need & ((same & (kz | kn)) ^ True)
    return pp, pm, unc, need


@_jit
def _count_add(pp, pm, sure, undecided, fw):
    """A ray's float32 term of the accumulator (see :func:`_classify`): 1 for a certain
    +1 digit, 16 for a -1, ``fw`` where undecided."""
    zero = np.float32(0.0)
    return ((np.float32(1.0) if pp & sure else zero) + (np.float32(16.0) if pm & sure else zero)
            + (fw if undecided else zero))


@_jit
def _int_add(pp, pm, sure, zo, no, a, b, pw, i):
    """A certain ray's term of the integer fields A_CODE (digit x ``pw``), A_POS and A_NEG
    (direction ``i`` where the zenith / nadir is above its threshold)."""
    zero = np.float32(0.0)
    return ((np.int32(pp & sure) - np.int32(pm & sure)) * pw
            + ((np.int32(sure & zo & (a > zero)) * i) << A_POS)
            + ((np.int32(sure & no & (b < zero)) * i) << A_NEG))


@_jit_inline
def _step_ray(a, a2, jz, hz, b, b2, jn, hn, dg, comparison, use_fd):
    """(+1 digit, -1 digit, undecided, zenith above, nadir above, zenith step certain,
    nadir step certain) of a ray from the step walk's state (``dg``: the :class:`.Digits`
    of :func:`_fd_consts`); see :func:`_classify_steps_cols`."""
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = dg
    ninf = np.float32(-np.inf)
    pinf = np.float32(np.inf)
    zero = np.float32(0.0)
    az = abs(a)
    an = abs(b)
    zo = az > tt
    no = an > tt
    uz = abs(az - tt) <= w
    un = abs(an - tt) <= w
    # the extreme's step is certain
    sz = (a2 == ninf) | (a - a2 > rt * (az + abs(a2))) | ((a == zero) & (a2 == zero))
    sn = (b2 == pinf) | (b2 - b > rt * (an + abs(b2))) | ((b == zero) & (b2 == zero))
    if use_fd:
        bz = jz > jfhi
        bn = jn > jfhi
        zo = (abs(hz) > fh) if bz else zo
        no = (abs(hn) > fh) if bn else no
        uz = (abs(abs(hz) - fh) <= wf) if bz else uz
        un = (abs(abs(hn) - fh) <= wf) if bn else un
        uz = uz | ((jz > jflo) & (bz ^ True)) | (sz ^ True)
        un = un | ((jn > jflo) & (bn ^ True)) | (sn ^ True)
        kz = _fd_known(az, tt, w, tlo)
        kn = _fd_known(an, tt, w, tlo)
        zo = (az > tt) if kz else zo
        no = (an > tt) if kn else no
        uz = uz & (kz ^ True)
        un = un & (kn ^ True)
    pp, pm, unc = _digit_of(az, an, zo, no, uz, un, q, comparison)
    return pp, pm, unc, zo, no, sz, sn


@_jit_inline
def _classify_steps_cols(ray, dg, st, accf, acci, esel, jsel, ca, cb, comparison, use_fd,
                         want_ints, want_sel, sb):
    """:func:`_classify` (with its integer outputs) of ``ray`` (a :class:`.Ray`; the digits'
    constants ``dg``, a :class:`.Digits`) for the step walk's state ``st``, with
    the flat distance's thresholds where ``use_fd`` (beyond it a ray's zenith is above the
    threshold when its height exceeds ``fh``; ``jflo``/``jfhi`` from :func:`_flat_steps`);
    also writes the ray's float32 height ``esel`` and step ``jsel`` (or J_*).  The step its
    values come from is not certain where its extreme is within ``rt`` (relative) of the
    runner-up, unless both are exactly 0 (equal atan2: the first step wins either way);
    the digit is then still certain but for the flat distance's threshold of a slope
    between ``fh / s`` and tan(threshold) (search distance ``s``), and the step is left to
    :func:`_resolve_steps` (J_STEP_Z / J_STEP_N).  ``sb``: the tile's first column (the
    state's column 0)."""
    zn = ray.z[ray.lr + ray.dr]
    dc, i, pw = ray.dc, ray.i, ray.pw
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = dg
    zero = np.float32(0.0)
    fw = np.float32(256 * 2**i)
    nband = 0
    for c in range(ca, cb):
        u = _U(c)
        v = _U(c - sb)
        okv = zn[_U(c + dc)] == zn[_U(c + dc)]
        a = st[O_M1 + v]
        b = st[O_N1 + v]
        jz = st[O_JZ + v]
        jn = st[O_JN + v]
        hz = st[O_HZ + v]
        hn = st[O_HN + v]
        pp, pm, unc, zo, no, sz, sn = _step_ray(a, st[O_M2 + v], jz, hz, b, st[O_N2 + v], jn, hn,
                                                dg, comparison, use_fd)
        if use_fd and not want_sel:  # the rays :func:`_classify_fd` would list
            nband += np.int64(okv & _fd_digit(abs(a), abs(b), tt, w, tlo, q, comparison,
                                              not want_ints)[3])
        sure = okv & (unc ^ True)
        accf[u] += _count_add(pp, pm, sure, unc & okv, fw)
        if want_sel:
            ev = hz if pp else (hn if pm else zero)
            esel[u] = ev if okv else zero
            js = jz if pp else (jn if pm else np.float32(J_SEARCH))
            # without the flat distance a certain digit keeps; only its step is looked for
            js = np.float32(J_STEP_Z) if pp & (sz ^ True) else js
            js = np.float32(J_STEP_N) if pm & (sn ^ True) else js
            jsel[u] = js if okv else np.float32(J_ABSENT)
        if want_ints:
            acci[u] += _int_add(pp, pm, sure, zo, no, a, b, pw, i)
    return nband



# --- the flat distance without the float outputs: the step walk only where it matters ----
#
# A ray's digit under a flat distance depends on its zenith's (nadir's) step only where
# the slope is neither above tan(thr) + w nor below 0.999 fh / s (:func:`_fd_known`): on
# mountains some 5-10 % of the rays, on plains most.  So the plain walk (:func:`_walk`)
# classifies every ray but those, which it lists; the step walk then runs over the listed
# rays only, one at a time with its state in registers (:func:`_walk_list`), in the same
# float32 operations and step order.  A listed ray costs some 40 ns there against ~5 ns
# per ray for the plain walk and ~9 ns for the step walk over every column (Big Tujunga,
# 1 thread, AVX2 EPYC): where the previous row listed more than BAND_MAX of a tile's
# rays, the tile takes the step walk over all its columns instead.  Either way the
# digits are the same, so the choice (which depends on the block) changes no output.

#: largest share of listed rays (previous row, same direction and tile) for the list path
BAND_MAX = 0.08


@_jit_inline
def _classify_fd_cols(ray, dg, m1, n1, accf, acci, bf, ca, cb, comparison, want_ints):
    """:func:`_classify_steps_cols` (flat distance, no float outputs) of ``ray`` from the
    plain walk's largest / smallest slopes ``m1``/``n1``, for the rays whose digit does not
    depend on the step (:func:`_fd_digit`): the same digits, the same terms.  ``bf`` gets 1
    for the other counted rays (they add nothing here)."""
    zn = ray.z[ray.lr + ray.dr]
    dc, i, pw = ray.dc, ray.i, ray.pw
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = dg
    zero = np.float32(0.0)
    fw = np.float32(256 * 2**i)
    for c in range(ca, cb):
        u = _U(c)
        okv = zn[_U(c + dc)] == zn[_U(c + dc)]
        a = m1[u]
        b = n1[u]
        az = abs(a)
        an = abs(b)
        pp, pm, unc, listed = _fd_digit(az, an, tt, w, tlo, q, comparison, not want_ints)
        band = okv & listed
        ok1 = okv & (band ^ True)
        zo = az > tt
        no = an > tt
        sure = ok1 & (unc ^ True)
        accf[u] += _count_add(pp, pm, sure, unc & ok1, fw)
        bf[u] = np.float32(1.0) if band else zero
        if want_ints:
            acci[u] += _int_add(pp, pm, sure, zo, no, a, b, pw, i)


@_jit
def _list_band(bf, ca, cb, bq):
    """The columns c of [ca, cb) with ``bf[c]`` set, in order, into ``bq``; their count."""
    nb = 0
    for c in range(ca, cb):
        bq[nb] = c
        nb += np.int64(bf[_U(c)] != np.float32(0.0))
    return nb


@_jit_noref
def _walk_list(ray, dg, bq, nb, accf, acci, st, lf, li, comparison, want_ints):
    """The step walk and :func:`_classify_steps_cols` (flat distance, no float outputs) for
    the rays of ``ray`` (a :class:`.Ray`; ``dg`` the :class:`.Digits`) listed by
    :func:`_classify_fd` (counted) at columns
    ``bq[:nb]``, one ray at a time with its state in registers: per ray the steps of
    :func:`_walk_steps` in the same order and the same float32 operations (the steps
    whose target is inside the block and the raster), then its terms added to
    ``accf``/``acci``.  Steps all uniform (the common case) take a loop without the
    per-step kind."""
    kinds = ray.kinds
    uniform = True
    for j in range(ray.j0, ray.jl + 1):
        uniform = uniform and kinds[j] == K_UNIFORM
    if uniform:
        _walk_list_rays(ray, dg, bq, nb, accf, acci, st, lf, li, comparison, want_ints, True)
    else:
        _walk_list_rays(ray, dg, bq, nb, accf, acci, st, lf, li, comparison, want_ints, False)


@_jit_inline
def _walk_list_rays(ray, dg, bq, nb, accf, acci, st, lf, li, comparison, want_ints, uniform):
    """The loop of :func:`_walk_list`, ``uniform`` a constant."""
    z, lr, dr, dc, gc0, ncols = ray.z, ray.lr, ray.dr, ray.dc, ray.gc0, ray.ncols
    j0, jl, kinds, invu, invs32, codes, zc = (ray.j0, ray.jl, ray.kinds, ray.invu, ray.invs32,
                                              ray.codes, ray.zc)
    i, pw = ray.i, ray.pw
    fw = np.float32(256 * 2**i)
    wz = z.shape[1]
    t_lo = max(0, -gc0)  # the targets' columns: [t_lo, t_hi)
    t_hi = min(wz, ncols - gc0)
    for k in range(nb):
        c = bq[_U(k)]
        zz = zc[_U(c)]
        jb = j0
        je = jl
        if dc > 0:  # (|dc| = 1)
            je = min(je, t_hi - 1 - c)
            jb = max(jb, t_lo - c)
        elif dc < 0:
            je = min(je, c - t_lo)
            jb = max(jb, c - t_hi + 1)
        a = np.float32(-np.inf)
        a2 = np.float32(-np.inf)
        b = np.float32(np.inf)
        b2 = np.float32(np.inf)
        ja = np.float32(-1.0)
        jn = np.float32(-1.0)
        h0 = np.float32(0.0)
        for j in range(jb, je + 1):
            if uniform:
                inv = invu[_U(j)]
            else:
                kd = kinds[_U(j)]
                if kd == K_NONE:
                    continue
                inv = invu[_U(j)] if kd == K_UNIFORM else invs32[_U(j), _U(codes[_U(j), _U(c)])]
            h = z[_U(lr + j * dr), _U(c + j * dc)] - zz
            # (the heights are read back below: a select of a loaded value becomes a branch)
            a, a2, ja, _, b, b2, jn, _ = _step_upd(h * inv, h0, np.float32(j), a, a2, ja, h0, b,
                                                   b2, jn, h0)
        ha = h0
        hn = h0
        if ja >= 0:
            ka = np.int64(ja)
            ha = z[_U(lr + ka * dr), _U(c + ka * dc)] - zz
        if jn >= 0:
            kn = np.int64(jn)
            hn = z[_U(lr + kn * dr), _U(c + kn * dc)] - zz
        _put_state(st, _U(k), a, a2, ja, ha, b, b2, jn, hn)
    # the digits: one vectorised loop into ``lf``/``li``, then added at the columns
    for k in range(nb):
        v = _U(k)
        a = st[O_M1 + v]
        b = st[O_N1 + v]
        pp, pm, unc, zo, no, sz, sn = _step_ray(a, st[O_M2 + v], st[O_JZ + v], st[O_HZ + v], b,
                                                st[O_N2 + v], st[O_JN + v], st[O_HN + v], dg,
                                                comparison, True)
        sure = unc ^ True
        lf[v] = _count_add(pp, pm, sure, unc, fw)
        if want_ints:
            li[v] = _int_add(pp, pm, sure, zo, no, a, b, pw, i)
    for k in range(nb):
        u = _U(k)
        c = _U(bq[u])
        accf[c] += lf[u]
        if want_ints:
            acci[c] += li[u]



@_jit_noref
def _resolve_steps(z, lr, lc_lo, lc_hi, gc0, ncols, j0, rows, sc, fb):
    """The zenith (J_STEP_Z) or nadir (J_STEP_N) step of rays whose digit the fast path
    decided but whose extreme slope has a close runner-up, picked as :func:`_ray_extremes`
    picks it (the first step with the extreme float64 slope, or, where another slope is
    within 1e-12 of it, the first with the largest / smallest libm ``atan2``); its float32
    height goes to ``esel``.  Cells of the exact path (``acc`` < 0) are left.

    The marked rays of one direction are walked together, step by step (no branch per
    sample: a walk per ray mispredicts its extreme's updates).  A nadir is walked as the
    zenith of the negated slopes (negation is exact, so every comparison and tolerance
    is the same).  ``rq`` (int64, 2 x w), ``tq`` (float64, 5 x w): per marked ray its
    column and last step; its centre, sign, extreme, runner-up and first extreme step;
    ``gbuf`` (float64, steps x w): its signed slopes; ``mk``, ``ml``, ``mc``: the scratch
    of :func:`_mark_lists` (all of ``fb``, a :class:`.FastRow`; the memo of ``sc``, a
    :class:`.Scratch`; the tables of ``rows``, a :class:`.RowTables`)."""
    jlast, invs, dist, codes = rows.jlast, rows.invs, rows.dist, rows.codes
    memo_h, memo_d, memo_v = sc.memo_h, sc.memo_d, sc.memo_v
    jsel, esel, acc = fb.jsel, fb.esel, fb.acc
    rq, tq, gbuf, mk, ml, mc = fb.rq, fb.tq, fb.gbuf, fb.mk, fb.ml, fb.mc
    wz = z.shape[1]
    mask = memo_h.shape[0] - 1
    ninf = -np.inf
    _mark_lists(jsel, acc, lc_lo, lc_hi, mk, ml, mc)
    for i in range(8):
        nq = mc[i]
        if nq == 0:
            continue
        for q in range(nq):
            u = _U(q)
            c = ml[_U(i), u]
            rq[0, u] = c
            tq[1, u] = 1.0 if jsel[_U(i), _U(c)] == J_STEP_Z else -1.0
        dr = DR[i]
        dc = DC[i]
        sg = _U((dc + 1) // 2 if dc != 0 else 0)
        jl = jlast[0, i]
        for q in range(nq):
            u = _U(q)
            c = rq[0, u]
            rq[1, u] = _ray_end(jl, dc, ncols, gc0 + c, wz, c)
            tq[4, u] = -1.0
            tq[0, u] = np.float64(z[lr, c])
            tq[2, u] = ninf
            tq[3, u] = ninf
        for j in range(j0, jl + 1):
            zr = z[lr + j * dr]
            ju = _U(j)
            jf = np.float64(j)
            for q in range(nq):
                u = _U(q)
                c = rq[0, u]
                ok = j <= rq[1, u]
                k = _U(0 if dc == 0 else codes[sg, ju, _U(c)])
                cc = c + j * dc if ok else c
                t = (np.float64(zr[_U(cc)]) - tq[0, u]) * invs[0, _U(i), ju, k] * tq[1, u]
                t = t if ok and t == t else ninf
                gbuf[ju, u] = t
                m1 = tq[2, u]
                m2 = tq[3, u]
                jb = tq[4, u]
                up = t > m1
                lo = t if t < m1 else m1
                tq[3, u] = lo if lo > m2 else m2
                # (+ 0 as in _walk1: a select that may store back what it loaded becomes
                # a branch, mispredicted on every new extreme)
                tq[2, u] = (t if up else m1) + 0.0
                tq[4, u] = (jf if up else jb) + 0.0
        for q in range(nq):
            u = _U(q)
            c = rq[0, u]
            m1 = tq[2, u]
            m2 = tq[3, u]
            js = np.int64(tq[4, u])
            tol = TOL * (1.0 + m1 * m1)
            if m1 - m2 <= tol and not (m1 == 0.0 and m2 == 0.0):
                sgn = tq[1, u]
                best = ninf
                for j in range(j0, rq[1, u] + 1):
                    if gbuf[_U(j), u] >= m1 - tol:
                        k = _U(0 if dc == 0 else codes[sg, _U(j), _U(c)])
                        h = np.float64(z[_U(lr + j * dr), _U(c + j * dc)]) - tq[0, u]
                        aa = _memo_atan2(h, dist[_U(i), _U(j), k], memo_h, memo_d, memo_v,
                                         mask) * sgn
                        if aa > best:
                            best = aa
                            js = j
            esel[i, c] = np.float32(np.float64(z[_U(lr + js * dr), _U(c + js * dc)]) - tq[0, u])
            jsel[i, c] = np.float32(js)


@_jit
def _mark_lists(jsel, acc, lc_lo, lc_hi, mk, ml, mc):
    """The columns of each direction's marked rays (J_STEP_Z, J_STEP_N; not in cells of
    the exact path): ml[i, :mc[i]], in column order.  ``mk``: uint8 scratch of at least
    lc_hi bytes.

    Marks are rare (1-7 % of the rays on real tiles), and which columns hold one is
    unpredictable: one vector pass puts each column's 8 marks in a byte, a branch-free
    pass lists the columns whose byte is not 0 (in ``ml[7]``, which stays ahead of the
    lists written from it: a column goes to a list at most once), and each of those is
    appended to all 8 lists without a branch (the count grows by its bit)."""
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        bits = np.uint8(0)
        for i in range(8):
            bits |= np.uint8(jsel[_U(i), u] <= J_STEP_Z) << np.uint8(i)
        mk[u] = bits if acc[u] >= 0 else np.uint8(0)
    nz = 0
    for c in range(lc_lo, lc_hi):
        ml[7, _U(nz)] = c
        nz += np.int64(mk[_U(c)] != np.uint8(0))
    for i in range(8):
        mc[i] = 0
    for q in range(nz):
        c = ml[7, _U(q)]
        bits = mk[_U(c)]
        for i in range(8):
            ml[_U(i), _U(mc[i])] = c
            mc[i] += np.int64((bits >> np.uint8(i)) & np.uint8(1))
