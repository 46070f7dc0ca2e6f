"""One ray at a time, every comparison exact: GRASS's ternary digit of a ray, the per-cell
walk of the exact path (:func:`_exact_cells`), the float64 re-walk of the rays the fast
path left undecided (:func:`_resolve_row`) and the steps of one ray for
:mod:`ptrmgeo.geomorphon.explain`.  Slopes decide where they differ by more than a
relative 1e-12; libm ``atan2`` (memoised per block) decides the rest.
"""

from __future__ import annotations

import math

import numpy as np

from ptrmgeo.geomorphon.constants import (
    _U,
    A_CODE,
    A_FLAG,
    A_FLAG2,
    A_MINUS,
    A_MINUS2,
    A_NEG,
    A_PLUS,
    A_PLUS2,
    A_POS,
    DC,
    DR,
    FL,
    FS,
    I_NEGATIVE,
    I_POSITIVE,
    I_TERNARY,
    J_SEARCH,
    J_TIE,
    PI2,
    PK,
    RI,
    SH,
    STALE_ND,
    STALE_NH,
    STALE_ZD,
    STALE_ZH,
    TOL,
)
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.jit import jit_inline as _jit_inline
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref
from ptrmgeo.geomorphon.octagon import _float_outputs

# --- the walk --------------------------------------------------------------------------------


@_jit
def _ray_end(je, dc, ncols, gc, wz, c):
    """Last step ``je`` of a ray with column step ``dc`` clipped to the region's columns
    (``gc``: the block column's global index) and to the block's ``wz`` columns."""
    if dc > 0:
        return min(je, ncols - 1 - gc, wz - 1 - c)
    if dc < 0:
        return min(je, gc, c)
    return je


@_jit
def _track(t, j, m1, m2, jz, n1, n2, jn):
    """Fold slope ``t`` of step j (NaN: no sample) into the two largest slopes m1 >= m2
    (jz: the first step holding m1) and the two smallest n1 <= n2 (jn likewise).
    Without a branch: a NaN folds in as -inf and +inf, which change nothing."""
    ok = t == t
    tz = t if ok else -np.inf
    tn = t if ok else np.inf
    upz = tz > m1
    lo = tz if tz < m1 else m1
    m2 = lo if lo > m2 else m2
    jz = j if upz else jz
    m1 = tz if upz else m1
    upn = tn < n1
    hi = tn if tn > n1 else n1
    n2 = hi if hi < n2 else n2
    jn = j if upn else jn
    n1 = tn if upn else n1
    return m1, m2, jz, n1, n2, jn


@_jit
def _cmp_slopes(t1, h1, d1, t2, h2, d2):
    """Sign of atan2(h1, d1) - atan2(h2, d2) given approximate slopes t1, t2."""
    diff = t1 - t2
    tol = TOL * (1.0 + t1 * t1 + t2 * t2)
    if diff > tol:
        return 1
    if diff < -tol:
        return -1
    a1 = math.atan2(h1, d1)
    a2 = math.atan2(h2, d2)
    if a1 > a2:
        return 1
    if a1 < a2:
        return -1
    return 0


@_jit
def _above(t, h, d, fd, fh, thr, tan_thr):
    """atan2(h, d) > threshold (thr, or atan2(fh, d) beyond the flat distance)."""
    if fd > 0 and fd < d:
        return _cmp_slopes(t, h, d, fh / d, fh, d) > 0
    diff = t - tan_thr
    tol = TOL * (1.0 + t * t + tan_thr * tan_thr)
    if diff > tol:
        return True
    if diff < -tol:
        return False
    return math.atan2(h, d) > thr


@_jit
def _degenerate_above(d, fd, fh, thr):
    """pi/2 > threshold for a ray without samples (stale distance ``d``)."""
    t = math.atan2(fh, d) if (fd > 0 and fd < d) else thr
    return PI2 > t


@_jit
def _digit_rule(comparison, zo, no, cmp, dz, dn):
    """GRASS's ternary digit of a counted ray from its comparisons: ``zo``/``no`` |Z|/|A|
    above the flatness threshold, ``cmp`` the sign of |Z| - |A|; ``dz``/``dn`` their
    distances (anglev2_distance breaks ties with them)."""
    if comparison == 0:
        if zo or no:
            return 1 if cmp > 0 else (-1 if cmp < 0 else 0)
        return 0
    if zo and no:
        if cmp > 0:
            return 1
        if cmp < 0:
            return -1
        if comparison == 1:
            return 1
        return -1 if dn > dz else 1
    if zo:
        return 1
    if no:
        return -1
    return 0


@_jit
def _ternary_digit(comparison, has, hz, dz, tz, hn, dn, tn, fd, fh, thr, tan_thr):
    """GRASS's ternary value of one counted ray, with the (e, d) stored for it.

    ``tz``/``tn``: approximate slopes of the zenith/nadir sample (h/d)."""
    if has:
        zo = _above(abs(tz), abs(hz), dz, fd, fh, thr, tan_thr)
        no = _above(abs(tn), abs(hn), dn, fd, fh, thr, tan_thr)
        cmp = _cmp_slopes(abs(tz), abs(hz), dz, abs(tn), abs(hn), dn)  # sign of |Z| - |A|
    else:
        zo = _degenerate_above(dz, fd, fh, thr)
        no = _degenerate_above(dn, fd, fh, thr)
        cmp = 0  # |Z| == |A| == pi/2
    p = _digit_rule(comparison, zo, no, cmp, dz, dn)
    if p == 1:
        return 1, hz, dz
    if p == -1:
        return -1, hn, dn
    if comparison == 0 and (zo or no):
        return 0, 0.0, 0.0  # anglev1 tie
    return 0, 0.0, -1.0  # -1.0: "the search distance"


@_jit
def _exact_cells(flagged, nflag, lc_lo, z, lr, gc0, j0, npass, prm, rows, lut, sc, out, orow):
    """The cells ``flagged[:nflag]`` of block row ``lr``, every comparison exact: slopes
    decide only beyond the tolerance, libm ``atan2`` decides the rest (near ties,
    thresholds, degenerate rays and their stale slots).  One call per row: a call per
    cell with these many arrays costs more than a cell.  ``prm``: ``kernels.RunParams``;
    ``rows``, ``lut``, ``sc``, ``out``: :class:`.RowTables`, :class:`.Lookup`,
    :class:`.Scratch`, :class:`.Outputs`."""
    ncols, s, thr, tan_thr, fd, fh = prm.ncols, prm.s, prm.thr, prm.tan_thr, prm.fd, prm.fh
    comparison, extended, want_ints = prm.comparison, prm.extended, prm.want_ints
    want_e, want_d = prm.want_e, prm.want_d
    row_ok, jrow, jany, invs, dist, codes = (rows.row_ok, rows.jrow, rows.jany, rows.invs,
                                             rows.dist, rows.codes)
    ternary_table, rotate_table, form_lut = lut
    e8, d8, x8, y8 = sc.e8, sc.d8, sc.x8, sc.y8
    forms, iout, fout = out
    wz = z.shape[1]
    for q in range(nflag):
        c = flagged[q]
        gc = gc0 + c
        zc = np.float64(z[lr, c])
        oc = c - lc_lo
        lzh = STALE_ZH
        lzd = STALE_ZD
        lnh = STALE_NH
        lnd = STALE_ND
        lzh2 = STALE_ZH
        lzd2 = STALE_ZD
        lnh2 = STALE_NH
        lnd2 = STALE_ND
        plus = 0
        minus = 0
        plus2 = 0
        minus2 = 0
        code = 0
        power = 1
        n = 0
        posb = 0
        negb = 0
        for i in range(8):
            dr = DR[i]
            dc = DC[i]
            e8[i] = 0.0
            d8[i] = 0.0
            ok = row_ok[i]
            if ok:
                tc = gc + j0 * dc
                ok = tc >= 0 and tc <= ncols - 1
            if ok:
                ok = not math.isnan(z[lr + dr, c + dc])
            if not ok:
                code += power  # digit 1 = ternary 0
                power *= 3
                continue
            n += 1
            sg = (dc + 1) // 2 if dc != 0 else 0
            jend = _ray_end(jrow[i], dc, ncols, gc, wz, c)
            for ps in range(npass):
                je = min(jend, jany[ps, i])
                # --- walk by slopes, tracking the two largest / smallest (inline: hot)
                m1 = -np.inf
                m2 = -np.inf
                n1 = np.inf
                n2 = np.inf
                jz = -1
                jn = -1
                for j in range(j0, je + 1):
                    k = 0 if dc == 0 else codes[sg, j, c]
                    t = (np.float64(z[lr + j * dr, c + j * dc]) - zc) * invs[ps, i, j, k]
                    m1, m2, jz, n1, n2, jn = _track(t, j, m1, m2, jz, n1, n2, jn)
                has = jz >= 0
                if has:
                    tolz = TOL * (1.0 + m1 * m1)
                    toln = TOL * (1.0 + n1 * n1)
                    if (m1 - m2 <= tolz) and not (m1 == 0.0 and m2 == 0.0):
                        # near tie: the first step with the largest libm atan2 wins
                        za = -np.inf
                        for j in range(j0, je + 1):
                            k = 0 if dc == 0 else codes[sg, j, c]
                            h = np.float64(z[lr + j * dr, c + j * dc]) - zc
                            t = h * invs[ps, i, j, k]
                            if t == t and t >= m1 - tolz:
                                aa = math.atan2(h, dist[i, j, k])
                                if aa > za:
                                    za = aa
                                    jz = j
                    if (n2 - n1 <= toln) and not (n1 == 0.0 and n2 == 0.0):
                        na = np.inf
                        for j in range(j0, je + 1):
                            k = 0 if dc == 0 else codes[sg, j, c]
                            h = np.float64(z[lr + j * dr, c + j * dc]) - zc
                            t = h * invs[ps, i, j, k]
                            if t == t and t <= n1 + toln:
                                aa = math.atan2(h, dist[i, j, k])
                                if aa < na:
                                    na = aa
                                    jn = j
                    kz = 0 if dc == 0 else codes[sg, jz, c]
                    kn = 0 if dc == 0 else codes[sg, jn, c]
                    hz = np.float64(z[lr + jz * dr, c + jz * dc]) - zc
                    hn = np.float64(z[lr + jn * dr, c + jn * dc]) - zc
                    dz = dist[i, jz, kz]
                    dn = dist[i, jn, kn]
                    tz = hz * invs[ps, i, jz, kz]
                    tn = hn * invs[ps, i, jn, kn]
                    if ps == 0:
                        lzh = hz
                        lzd = dz
                        lnh = hn
                        lnd = dn
                    else:
                        lzh2 = hz
                        lzd2 = dz
                        lnh2 = hn
                        lnd2 = dn
                else:
                    tz = 0.0
                    tn = 0.0
                    if ps == 0:
                        hz = lzh
                        dz = lzd
                        hn = lnh
                        dn = lnd
                    else:
                        hz = lzh2
                        dz = lzd2
                        hn = lnh2
                        dn = lnd2
                fdp = fd if ps == 0 else 0.0
                p, ev, dv = _ternary_digit(comparison, has, hz, dz, tz, hn, dn, tn, fdp, fh,
                                           thr, tan_thr)
                if ps == 1:
                    if p == 1:
                        plus2 += 1
                    elif p == -1:
                        minus2 += 1
                    continue
                e8[i] = np.float32(ev)
                d8[i] = s if dv < 0 else dv
                if p == 1:
                    plus += 1
                elif p == -1:
                    minus += 1
                code += (p + 1) * power
                power *= 3
                if want_ints and has:
                    # GRASS 8.2.1 sums direction *indices* here (spec section 9)
                    if _above(tz, hz, dz, fd, fh, thr, tan_thr):
                        posb += i
                    if _above(-tn, -hn, dn, fd, fh, thr, tan_thr):
                        negb += i
        form = form_lut[minus, plus]
        if extended and (form == SH or form == FS or form == PK or form == RI):
            f2 = form_lut[minus2, plus2]
            if form == SH or form == FS:
                if f2 == FL:
                    form = FL
            else:
                form = f2
        forms[orow, oc] = form
        if want_ints:
            iout[I_TERNARY, orow, oc] = ternary_table[code]
            iout[I_POSITIVE, orow, oc] = rotate_table[posb & 0xFF]
            iout[I_NEGATIVE, orow, oc] = rotate_table[negb & 0xFF]
        if want_e or want_d:
            _float_outputs(e8, d8, n, s, fout, orow, oc, x8, y8, want_e, want_d)


@_jit
def _memo_index(h, d, mask):
    """Slot of (h, d) in the atan2 memo, -1 if it is not to be memoised."""
    if abs(h) < 1e9 and d < 1e12:
        return (np.int64(h * 64.0) * 40503 + np.int64(d * 16.0)) & mask
    return -1


@_jit_inline
def _memo_atan2(h, d, memo_h, memo_d, memo_v, mask):
    """libm atan2(h, d), memoised (see :func:`_memo_index`)."""
    slot = _memo_index(h, d, mask)
    u = _U(slot)
    if slot >= 0 and memo_h[u] == h and memo_d[u] == d:
        return memo_v[u]
    aa = math.atan2(h, d)
    if slot >= 0:
        memo_h[u] = h
        memo_d[u] = d
        memo_v[u] = aa
    return aa


@_jit_inline
def _ray_extremes(z, lr, c, gc, ncols, ps, i, j0, rows, sc):
    """Walk ray i of block column ``c`` in float64 as :func:`_exact_cells` walks it and
    return (both extremes finite, zenith step, nadir step): the step with the extreme
    slope, or, where other samples come within the tolerance, the first with the largest
    (smallest) libm ``atan2``, as GRASS compares them (memoised).  The tables are those of
    ``rows`` (a :class:`.RowTables`); ``hb``/``tb``/``db`` (of ``sc``, a :class:`.Scratch`)
    get the ray's heights, slopes and distances."""
    jlast, invs, dist, codes = rows.jlast, rows.invs, rows.dist, rows.codes
    memo_h, memo_d, memo_v, hb, tb, db = sc.memo_h, sc.memo_d, sc.memo_v, sc.hb, sc.tb, sc.db
    wz = z.shape[1]
    mask = memo_h.shape[0] - 1
    zc = np.float64(z[lr, c])
    dr = DR[i]
    dc = DC[i]
    sg = (dc + 1) // 2 if dc != 0 else 0
    je = _ray_end(jlast[ps, i], dc, ncols, gc, wz, c)
    m1 = -np.inf
    m2 = -np.inf
    n1 = np.inf
    n2 = np.inf
    jz = -1
    jn = -1
    # unsigned indices (all are >= 0): no negative-index wraparound per step; a loop for
    # rays without distance codes (dc == 0), as LLVM does not take the test out of it
    if dc == 0:
        for j in range(j0, je + 1):
            u = _U(j)
            h = np.float64(z[_U(lr + j * dr), _U(c)]) - zc
            t = h * invs[_U(ps), _U(i), u, 0]
            hb[u] = h
            tb[u] = t
            db[u] = dist[_U(i), u, 0]
            m1, m2, jz, n1, n2, jn = _track(t, j, m1, m2, jz, n1, n2, jn)
    else:
        for j in range(j0, je + 1):
            u = _U(j)
            k = _U(codes[_U(sg), u, _U(c)])
            h = np.float64(z[_U(lr + j * dr), _U(c + j * dc)]) - zc
            t = h * invs[_U(ps), _U(i), u, k]
            hb[u] = h
            tb[u] = t
            db[u] = dist[_U(i), u, k]
            m1, m2, jz, n1, n2, jn = _track(t, j, m1, m2, jz, n1, n2, jn)
    if not (math.isfinite(m1) and math.isfinite(n1)):
        return False, jz, jn
    tolz = TOL * (1.0 + m1 * m1)
    toln = TOL * (1.0 + n1 * n1)
    near_z = (m1 - m2 <= tolz) and not (m1 == 0.0 and m2 == 0.0)
    near_n = (n2 - n1 <= toln) and not (n1 == 0.0 and n2 == 0.0)
    if near_z or near_n:
        za = -np.inf
        na = np.inf
        for j in range(j0, je + 1):
            t = tb[_U(j)]
            cz = near_z and t >= m1 - tolz
            cn = near_n and t <= n1 + toln
            if cz or cn:
                aa = _memo_atan2(hb[_U(j)], db[_U(j)], memo_h, memo_d, memo_v, mask)
                if cz and aa > za:
                    za = aa
                    jz = j
                if cn and aa < na:
                    na = aa
                    jn = j
    return True, jz, jn


@_jit_noref
def _resolve_row(flagged, nres, z, lr, gc0, j0, npass, prm, rows, sc, fb):
    """Resolve the undecided rays of the columns ``flagged[:nres]`` exactly, updating
    ``acc``/``acci`` (of ``fb``, a :class:`.FastRow`) and clearing their flags.  Columns
    with a ray that needs the stale slots of :func:`_exact_cells` get ``acc = -1`` and are
    listed first in ``flagged``; returns how many.  ``hb``/``tb``/``db`` (of ``sc``, a
    :class:`.Scratch`): scratch of one ray's heights, slopes and distances.

    Each ray is walked again in float64 by :func:`_ray_extremes` (``atan2`` results
    memoised: heights and distances repeat a lot on integer DEMs; the key is compared
    exactly); the digit follows from :func:`_ternary_digit` (flat distance ``fd`` in the
    first pass).  With ``want_sel`` (the float outputs) the ray's float32 height and step
    go to ``esel``/``jsel`` (as :func:`_classify_steps` writes them)."""
    ncols, thr, tan_thr, fd, fh = prm.ncols, prm.thr, prm.tan_thr, prm.fd, prm.fh
    comparison = prm.comparison
    want_sel = prm.want_e or prm.want_d
    hb, tb, db = sc.hb, sc.tb, sc.db
    acc, acci, esel, jsel = fb.acc, fb.acci, fb.esel, fb.jsel
    nflag = 0
    for q in range(nres):
        c = flagged[q]
        gc = gc0 + c
        x = np.int64(acc[c])
        xi = np.int64(acci[c])
        exact = False
        for ps in range(npass):
            rays = (x >> (A_FLAG if ps == 0 else A_FLAG2)) & 0xFF
            pw = 1
            for i in range(8):
                if exact or not rays & (1 << i):
                    pw *= 3
                    continue
                ok, jz, jn = _ray_extremes(z, lr, c, gc, ncols, ps, i, j0, rows, sc)
                if not ok:
                    exact = True  # no finite sample: stale slots
                    continue
                hz = hb[jz]
                dz = db[jz]
                hn = hb[jn]
                dn = db[jn]
                tz = tb[jz]
                tn = tb[jn]
                # the digit as the exact path decides it (slopes beyond the tolerance,
                # libm atan2 otherwise); |Z| and |A| of one (|h|, d) are an exact tie
                # (common on integer DEMs: +h and -h at one distance)
                fdp = fd if ps == 0 else 0.0
                if abs(hz) == abs(hn) and dz == dn:
                    up = _above(abs(tz), abs(hz), dz, fdp, fh, thr, tan_thr)
                    p = _digit_rule(comparison, up, up, 0, dz, dn)
                    tie = p == 0 and comparison == 0 and up
                else:
                    p, _, dv = _ternary_digit(comparison, True, hz, dz, tz, hn, dn, tn, fdp,
                                              fh, thr, tan_thr)
                    tie = p == 0 and dv == 0.0
                if want_sel and ps == 0:
                    if p == 1:
                        esel[i, c] = np.float32(hz)
                        jsel[i, c] = np.float32(jz)
                    elif p == -1:
                        esel[i, c] = np.float32(hn)
                        jsel[i, c] = np.float32(jn)
                    else:
                        esel[i, c] = 0.0
                        jsel[i, c] = J_TIE if tie else J_SEARCH
                if ps == 0:
                    if p == 1:
                        x += 1 << A_PLUS
                    elif p == -1:
                        x += 1 << A_MINUS
                    xi += (p * pw) << A_CODE
                    if _above(tz, hz, dz, fd, fh, thr, tan_thr):
                        xi += i << A_POS
                    if _above(-tn, -hn, dn, fd, fh, thr, tan_thr):
                        xi += i << A_NEG
                elif p == 1:
                    x += 1 << A_PLUS2
                elif p == -1:
                    x += 1 << A_MINUS2
                pw *= 3
        if exact:
            acc[c] = -1
            flagged[nflag] = c
            nflag += 1
        else:
            acc[c] = x & ~((0xFF << A_FLAG) | (0xFF << A_FLAG2))
            acci[c] = xi
    return nflag


@_jit
def explain_ray(z, lr, lc, dr, dc, j0, jlim, win_lo, win_hi, gr, gc, ncols, s, dist_i, codes_dc,
                out):
    """Every step of one ray for :mod:`ptrmgeo.geomorphon.explain`.

    ``out[j] = (distance, height, angle)``; returns the number of steps taken (from j0)."""
    zc = np.float64(z[lr, lc])
    m = 0
    for j in range(j0, jlim + 1):
        k = 0 if dc == 0 else codes_dc[j, lc]
        d = dist_i[j, k]
        if not d < s:
            break
        tr = gr + j * dr
        tcol = gc + j * dc
        if tr < win_lo or tr > win_hi or tcol < 0 or tcol > ncols - 1:
            break
        h = np.float64(z[lr + j * dr, lc + j * dc]) - zc
        out[m, 0] = d
        out[m, 1] = h
        out[m, 2] = math.atan2(h, d)
        m += 1
    return m
