"""Numba kernels for r.geomorphon: arrays in, arrays out; no xarray, no I/O.

GRASS compares ``atan2`` angles; the kernel compares slopes h/d wherever their order
is certain and falls back to libm ``atan2`` (and GRASS's strict comparisons) where it
is not.  Three paths, all exact:

* **fast path** (every output, any flat distance): per output row, for each direction
  and step, a branch-free loop over a contiguous run of columns keeps the running
  largest / smallest float32 slope (vectorised, 8 columns per AVX2 vector); one more
  loop per direction turns them into ternary digits.  A digit is taken only when every
  comparison it needs (|Z| vs tan(threshold), |Z| vs |A|) holds with a margin far above
  the slopes' rounding error (float32: a few 1e-7 relative).  For the float outputs and
  the flat distance the *step walk* also keeps the runner-up slope, the step holding the
  extreme and its float32 height, so that the zenith / nadir sample is known where it is
  certain; the height outputs are then computed per row branch-free, the octagon outputs
  per row with the vectorisable ``atan`` and sin/cos of ``atan`` of :mod:`.trig` (only
  what the wanted outputs need), each cell's float32 results checked to round as libm's
  would and recomputed with libm where they might not.  With a flat distance the
  threshold depends on the zenith's (nadir's) step, but a slope above tan(threshold) +
  margin is above both thresholds and one below 0.999 fh / S below both, so the digit
  stays certain where the step is not; without the float outputs only the rays between
  those bounds need the step at all, so the plain walk classifies the others and the
  step walk runs ray by ray over these (where the previous row had few of them: see
  BAND_MAX);
* **ray resolution**: a ray whose digit (or zenith / nadir step) is not certain is walked
  again in float64 and decided from libm ``atan2`` of the samples whose slopes are within
  1e-12 of the extreme ones (``atan2`` results memoised per block);
* **exact cells** (rays without any sample that read GRASS's stale slots, or every cell
  with ``RunParams.exact``): the per-cell walk, where slopes decide only when they differ
  by more than a relative 1e-12 and near ties are re-walked with ``atan2``.

Distances are GRASS's own (``G_distance`` on cell-centre coordinates computed as
GRASS computes them), looked up from small per-row tables: the easting difference
between a centre and its j-th target takes only a few distinct values over a row, so
each (direction, step) needs only a few distance evaluations per row.  A step whose
inverse distances agree to 1e-9 over the row uses one of them in the fast path (the
spread widens the tolerance); otherwise each column uses its own.

Code-generation rules the hot loops follow (each measured on an AVX2 AMD EPYC; see
``benchmarks/bench_kernel_ab.py``): a running extreme written back as ``select(t > a,
t, a)`` becomes a masked vector store (microcoded, 5-9x slower than a max and a plain
store), so the walks add ``+ 0`` to it (it only turns -0 into +0); flags that decide a
loop's body (flat distance, integer outputs) are passed as constants to an inlined loop,
since LLVM does not unswitch on them; functions that take row views or inline helpers
with arrays compile without NRT reference counts (``_nrt=False``: an atomic increment
and decrement per view or call otherwise); per-cell flags are float sums, not
comparisons, and output rows are 1-d views (either kept a loop scalar, AVX-512 EPYC).

All geometry arrives precomputed from :mod:`ptrmgeo.geomorphon.grid` and the glue in
:mod:`ptrmgeo.geomorphon.blocks`; a block is a pure function of its pixels and global
constants, so chunked results equal unchunked ones bit for bit, whatever the threads.

The kernel's modules, by concern, each importing only those before it:
:mod:`.constants` (directions, tolerances, output slots, lookup tables, the accumulator
fields and ray markers, the named tuples of a block's state), :mod:`.geodesy` (GRASS's
distances per row, the row window), :mod:`.octagon` (the float outputs per cell and the
octagon ones per row), :mod:`.rays` (the exact paths, one ray at a time),
:mod:`.classify` (the fast path's plain walk and digits), :mod:`.steps` (the step walk,
the flat distance's list path, the steps left open), :mod:`.dispatch` (the
flag-specialised calls of their loops, from one table), :mod:`.emission` (a row of
outputs from the fast path), and this module: the block (:func:`geomorphon_block`) and
its fast row (:func:`_fast_row`).  Numba settings: :mod:`.jit`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ptrmgeo.geomorphon.classify import _pattern_fields, _step_table, _walk
from ptrmgeo.geomorphon.constants import (
    _U,
    CODE_ZERO,
    DC,
    DR,
    FORM_LUT,
    J_ABSENT,
    MEMO_SIZE,
    ROTATE8_TABLE,
    TERNARY_TABLE,
    TILE,
    TOL32,
    FastRow,
    Lookup,
    Outputs,
    Ray,
    RowTables,
    Scratch,
)
from ptrmgeo.geomorphon.dispatch import _classify, _classify_fd, _classify_steps
from ptrmgeo.geomorphon.emission import _emit_floats, _emit_row, _flagged_columns, _null_cell
from ptrmgeo.geomorphon.geodesy import (
    _inverse_table,
    _same_northings,
    row_distances,
    row_distances_ll,
    row_window,
    sdl_table,
)
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref
from ptrmgeo.geomorphon.rays import _exact_cells, _resolve_row
from ptrmgeo.geomorphon.steps import (
    BAND_MAX,
    O_HN,
    O_HZ,
    O_JN,
    O_JZ,
    O_M1,
    O_M2,
    O_N1,
    O_N2,
    SW,
    _fd_consts,
    _flat_steps,
    _list_band,
    _resolve_steps,
    _walk_list,
    _walk_steps,
)


@_jit_noref
def _fast_row(z, lr, lc_lo, lc_hi, gc0, j0, npass, rt, tile, prm, rows, fb):
    """Fill the float32 accumulators ``accf`` (one row per pass, see :func:`_classify`)
    and ``acci`` (fields A_CODE, A_POS, A_NEG) over [lc_lo, lc_hi) for block row ``lr``,
    with relative slope tolerance ``rt``; ``zc`` gets the centres.  With ``step`` the first
    pass is the step walk (:func:`_walk_steps`, state ``st``), which applies the flat
    distance where ``use_fd`` (``fh``, ``jflat``, search distance ``s``) and, where
    ``want_sel`` (the float outputs), fills each ray's ``esel``/``jsel``.  With the flat
    distance and without ``want_sel``, a tile whose share of listed rays in ``bands``
    (direction, tile; from the previous row) is at most BAND_MAX takes the plain walk and
    the step walk over the rays it lists only (:func:`_walk_list`; ``bf`` their flags,
    ``bq`` their columns, ``st``, ``m1`` and ``li`` its buffers).  The arrays are those of
    ``rows`` (a :class:`.RowTables`) and ``fb`` (a :class:`.FastRow`), the constants those
    of ``prm`` (a :class:`RunParams`)."""
    ncols, tt, comparison, want_ints = prm.ncols, prm.tan_thr, prm.comparison, prm.want_ints
    fh, s = prm.fh, prm.s
    want_sel = prm.want_e or prm.want_d
    use_fd = prm.fd > 0
    step = want_sel or use_fd
    row_ok, jlast, kinds, invu, invs32, codes = (rows.row_ok, rows.jlast, rows.kinds, rows.invu,
                                                 rows.invs32, rows.codes)
    zc, m1, n1, accf, acci, st, esel, jsel = (fb.zc, fb.m1, fb.n1, fb.accf, fb.acci, fb.st,
                                              fb.esel, fb.jsel)
    jflat, bands, bq, bf, li = fb.jflat, fb.bands, fb.bq, fb.bf, fb.li
    zrow = z[lr]
    for c in range(lc_lo, lc_hi):
        zc[_U(c)] = zrow[_U(c)]
        accf[0, _U(c)] = 0.0
        accf[1, _U(c)] = 0.0
        acci[_U(c)] = CODE_ZERO
    if want_ints and not step:  # the integer outputs' float32 sums (see _classify)
        for c in range(lc_lo, lc_hi):
            accf[2, _U(c)] = 0.0
            accf[3, _U(c)] = 0.0
    if want_sel:
        for i in range(8):
            for c in range(lc_lo, lc_hi):
                esel[i, _U(c)] = 0.0
                jsel[i, _U(c)] = J_ABSENT
    w = 2.5 * rt * tt
    q = 1.0 + 2.0 * rt
    wf = 2.5 * rt * fh
    pw = 1
    for i in range(8):
        dr = DR[i]
        dc = DC[i]
        sg = (dc + 1) // 2 if dc != 0 else 0
        if row_ok[i]:
            # the direction's walk in each pass and its digits' constants
            ray0 = Ray(i, pw, dr, dc, z, lr, gc0, ncols, j0, jlast[0, i], kinds[0, i], invu[0, i],
                       invs32[0, i], codes[sg], zc)
            ray1 = Ray(i, pw, dr, dc, z, lr, gc0, ncols, j0, jlast[1, i], kinds[1, i], invu[1, i],
                       invs32[1, i], codes[sg], zc)
            dg = _fd_consts(tt, w, q, rt, fh, wf, jflat[i, 0], jflat[i, 1], s)
            for a0 in range(lc_lo, lc_hi, tile):
                b0 = min(a0 + tile, lc_hi)
                # counted columns: the step-j0 target is inside the raster
                oa = max(a0, -gc0 - j0 * dc)
                ob = min(b0, ncols - gc0 - j0 * dc)
                if oa >= ob:
                    continue
                ti = (a0 - lc_lo) // tile
                for ps in range(npass):
                    if ps == 0 and use_fd and not want_sel and bands[i, ti] <= BAND_MAX:
                        for c in range(oa, ob):
                            m1[_U(c)] = np.float32(-np.inf)
                            n1[_U(c)] = np.float32(np.inf)
                        _walk(ray0, oa, ob, m1, n1)
                        _classify_fd(ray0, dg, m1, n1, accf[0], acci, bf, oa, ob, comparison,
                                     want_ints)
                        nb = _list_band(bf, oa, ob, bq)
                        _walk_list(ray0, dg, bq, nb, accf[0], acci, st, m1, li, comparison,
                                   want_ints)
                        bands[i, ti] = nb / (ob - oa)
                        continue
                    if step and ps == 0:
                        for c in range(oa, ob):
                            v = _U(c - a0)
                            st[O_M1 + v] = np.float32(-np.inf)
                            st[O_M2 + v] = np.float32(-np.inf)
                            st[O_N1 + v] = np.float32(np.inf)
                            st[O_N2 + v] = np.float32(np.inf)
                            st[O_JZ + v] = np.float32(-1.0)
                            st[O_JN + v] = np.float32(-1.0)
                            st[O_HZ + v] = np.float32(0.0)
                            st[O_HN + v] = np.float32(0.0)
                        _walk_steps(ray0, oa, ob, st, a0)
                        nb = _classify_steps(ray0, dg, st, accf[0], acci, esel[i], jsel[i], oa,
                                             ob, comparison, use_fd, want_ints, want_sel, a0)
                        bands[i, ti] = nb / (ob - oa)
                        continue
                    for c in range(oa, ob):
                        m1[_U(c)] = np.float32(-np.inf)
                        n1[_U(c)] = np.float32(np.inf)
                    ray = ray0 if ps == 0 else ray1
                    _walk(ray, oa, ob, m1, n1)
                    _classify(ray, dg, m1, n1, accf[ps], accf[2], accf[3], oa, ob, comparison,
                              want_ints and ps == 0)
        pw *= 3
    if want_ints and not step:
        _pattern_fields(accf[2], accf[3], acci, lc_lo, lc_hi)


class BlockGeometry(NamedTuple):
    """Where a block lies and its per-row / per-column geometry (``blocks._geometry``)."""

    gr0: int  #: global row of the block's row 0 (its halo included)
    gc0: int  #: global column of its column 0
    north: np.ndarray  #: northing (latitude) of each block row, float64
    beta: np.ndarray  #: reduced latitude of each block row (lat-lon), radians
    #: ``codes[sign, j, lc]``: index of the distinct easting difference between block column
    #: lc and its j-th target (sign 0: dc = -1, 1: dc = +1), int8
    codes: np.ndarray
    de_vals: np.ndarray  #: ``de_vals[sign, j, k]``: the distinct easting differences
    de_n: np.ndarray  #: how many of them per (sign, j)


class RunParams(NamedTuple):
    """The region's and the parameters' constants of a run, and what to compute."""

    nrows: int
    ncols: int
    latlon: bool
    mpu: float  #: metres per map unit (projected)
    a: float  #: ellipsoid semi-major axis, m
    f: float  #: 1 - sqrt(1 - e2)
    ff64: float  #: f * f / 64
    jlims: np.ndarray  #: most steps direction i can take (int64, 8)
    skip_cells: int
    row_radius: int  #: R of GRASS's row buffer
    s: float  #: search distance
    thr: float  #: flatness threshold, radians
    tan_thr: float
    fd: float  #: flat distance (0: off)
    fh: float  #: flat height
    comparison: int  #: index into grid.COMPARISONS
    extended: bool  #: -e active
    s2: float  #: search distance of -e's second pass
    want_ints: bool  #: ternary / positive / negative
    want_e: bool  #: intensity, exposition, range, variance
    want_d: bool  #: elongation, azimuth, extend, width
    #: the octagon's trigonometry the wanted outputs need, bit flags: TRIG_ATAN (azimuth),
    #: TRIG_ROTATE (elongation, width); TRIG_NONE (0) for extend alone
    trig: int
    exact: bool  #: every cell by the exact per-cell walk (tests of the fast path)


@_jit
def geomorphon_block(z, core, geo, prm, forms, iout, fout):
    """Geomorphons of the core rows [r0, r1) x cols [c0, c1) (global indices; ``core`` is
    (r0, r1, c0, c1)).

    ``z`` is the float32 block including its halo, ``geo`` its :class:`BlockGeometry`,
    ``prm`` the :class:`RunParams`.  Outputs are core-sized: ``forms`` uint8, ``iout``
    (3, h, w) uint16, ``fout`` (8, h, w) float32 (slots of :mod:`ptrmgeo.outputs`).
    Returns (cells with rays resolved exactly, cells computed by the exact per-cell
    walk), for diagnostics.
    """
    cr0, cr1, cc0, cc1 = core
    gr0, gc0, north, beta, codes, de_vals, de_n = geo
    (nrows, ncols, latlon, mpu, a, f, ff64, jlims, skip_cells, row_radius, s, thr, tan_thr, fd,
     fh, comparison, extended, s2, want_ints, want_e, want_d, trig, exact) = prm
    want_floats = want_e or want_d
    ternary_table = TERNARY_TABLE
    rotate_table = ROTATE8_TABLE
    form_lut = FORM_LUT
    hz_, wz = z.shape
    j0 = skip_cells + 1
    k0 = skip_cells + 1
    jmax = 0
    for i in range(8):
        jmax = max(jmax, jlims[i])
    nk = max(1, de_vals.shape[2])
    dist = np.empty((8, jmax + 1, nk))
    invs = np.empty((2, 8, jmax + 1, nk))
    jany = np.zeros((2, 8), dtype=np.int64)
    jrow = np.zeros(8, dtype=np.int64)
    jlast = np.zeros((2, 8), dtype=np.int64)
    jlast_prev = np.full((2, 8), -1, dtype=np.int64)
    spread = 0.0
    nkey = np.full(2 * jmax + 2, np.nan)  # nkey[-1] = 1: no row seen yet
    nkey[-1] = 1.0
    row_ok = np.zeros(8, dtype=np.bool_)
    kinds = np.zeros((2, 8, jmax + 1), dtype=np.int8)
    invu = np.zeros((2, 8, jmax + 1), dtype=np.float32)
    invs32 = np.zeros((2, 8, jmax + 1, nk), dtype=np.float32)
    e8 = np.empty(8, dtype=np.float32)
    d8 = np.empty(8)
    x8 = np.empty(8)
    y8 = np.empty(8)
    zc = np.empty(wz, dtype=np.float32)
    m1 = np.empty(wz, dtype=np.float32)
    n1 = np.empty(wz, dtype=np.float32)
    acc = np.zeros(wz, dtype=np.int32)
    accf = np.zeros((4, wz), dtype=np.float32)  # 2 passes, ternary code, pos / neg
    acci = np.zeros(wz, dtype=np.int32)
    flagged = np.empty(wz, dtype=np.int64)
    usdl, un, umap = sdl_table(de_vals, de_n)
    pairs = np.empty((3, jmax + 1, 4))
    vals = np.empty((3, jmax + 1, usdl.shape[1]))
    done = np.zeros((3, jmax + 1, usdl.shape[1] + 1), dtype=np.bool_)
    ring_row = np.full(jmax + 1, -1, dtype=np.int64)
    ring_vals = np.empty((jmax + 1, jmax + 1, usdl.shape[1]))
    ring_done = np.zeros((jmax + 1, jmax + 1, usdl.shape[1]), dtype=np.bool_)
    memo_h = np.zeros(MEMO_SIZE)
    memo_d = np.full(MEMO_SIZE, -1.0)
    memo_v = np.zeros(MEMO_SIZE)
    hb = np.empty(jmax + 1)
    tb = np.empty(jmax + 1)
    db = np.empty(jmax + 1)
    lc_lo = cc0 - gc0
    lc_hi = cc1 - gc0
    npass = 2 if extended else 1
    fast = not exact and tan_thr >= 1e-6
    # the float outputs and the flat distance need each ray's zenith / nadir step
    step = want_floats or fd > 0
    use_fd = fd > 0
    st = np.empty(8 * SW if step else 8, dtype=np.float32)
    esel = np.zeros((8, wz if step else 1), dtype=np.float32)
    jsel = np.zeros((8, wz if step else 1), dtype=np.float32)
    jflat = np.zeros((8, 2), dtype=np.float32)
    wr = wz if want_floats else 1
    rq = np.empty((2, wr), dtype=np.int64)
    tq = np.empty((5, wr))
    gbuf = np.empty((jmax + 1, wr))
    mk = np.zeros(wr, dtype=np.uint8)
    ml = np.empty((8, wr), dtype=np.int64)
    mc = np.zeros(8, dtype=np.int64)
    tile = TILE  # (also the step walk's, SW)
    wb = wz if use_fd and not want_floats else 1  # the list path's buffers (see _fast_row)
    bands = np.zeros((8, wz // tile + 1))
    bq = np.empty(wb + 1, dtype=np.int64)
    bf = np.empty(wb, dtype=np.float32)
    li = np.empty(wb, dtype=np.int32)
    wd = wz if want_d else 1
    dbuf = np.empty((8, wd))
    bbuf = np.empty(wd)
    bad = np.empty(wd)
    rows = RowTables(row_ok, jrow, jany, jlast, dist, invs, kinds, invu, invs32, codes)
    lut = Lookup(ternary_table, rotate_table, form_lut)
    sc = Scratch(memo_h, memo_d, memo_v, hb, tb, db, e8, d8, x8, y8)
    fb = FastRow(zc, m1, n1, accf, acc, acci, flagged, st, esel, jsel, jflat, bands, bq, bf, li,
                 rq, tq, gbuf, mk, ml, mc, dbuf, bbuf, bad)
    out = Outputs(forms, iout, fout)
    n_exact = 0
    n_res = 0
    for gr in range(cr0, cr1):
        orow = gr - cr0
        lr = gr - gr0
        win_lo, win_hi = row_window(gr, nrows, row_radius)
        if gr < k0 or gr > nrows - k0 - 1:
            for c in range(lc_lo, lc_hi):
                _null_cell(forms, iout, fout, orow, c - lc_lo, want_ints, want_e, want_d)
            continue
        same = False
        if latlon:
            row_distances_ll(lr, beta, de_n, usdl, umap, a, f, ff64, jlims, s, dist, pairs, vals,
                             done, ring_row, ring_vals, ring_done)
        else:
            same = _same_northings(north, lr, jmax, nkey)
            if not same:
                row_distances(lr, north, beta, de_vals, de_n, latlon, mpu, a, f, ff64, jlims, s,
                              dist)
        if not same:
            _inverse_table(dist, s, invs, jany, 0)
            if extended:
                _inverse_table(dist, s2, invs, jany, 1)
        for i in range(8):
            dr = DR[i]
            tr0 = gr + j0 * dr
            row_ok[i] = tr0 >= win_lo and tr0 <= win_hi
            jr = jlims[i]
            if dr != 0:
                while jr > 0 and not (win_lo <= gr + jr * dr <= win_hi
                                      and 0 <= lr + jr * dr < hz_):
                    jr -= 1
            jrow[i] = jr
            for ps in range(2):
                jlast[ps, i] = min(jr, jany[ps, i])
        nflag = 0
        if fast:
            if not same or (jlast != jlast_prev).any():
                spread = _step_table(invs, de_n, jlast, j0, npass, kinds, invu, invs32)
                jlast_prev[:] = jlast
            rt = 4.0 * (TOL32 + 2.0**-24 + spread)
            if use_fd:
                _flat_steps(dist, de_n, fd, j0, jlast, jflat)
            _fast_row(z, lr, lc_lo, lc_hi, gc0, j0, npass, rt, tile, prm, rows, fb)
            nres = _flagged_columns(accf, acc, zc, lc_lo, lc_hi, gc0, ncols, k0, flagged)
            n_res += nres
            nflag = _resolve_row(flagged, nres, z, lr, gc0, j0, npass, prm, rows, sc, fb)
            _emit_row(lc_lo, lc_hi, gc0, k0, prm, lut, fb, out, orow)
            if want_floats:
                _resolve_steps(z, lr, lc_lo, lc_hi, gc0, ncols, j0, rows, sc, fb)
                _emit_floats(lc_lo, lc_hi, gc0, k0, prm, rows, sc, fb, out, orow)
        else:
            for c in range(lc_lo, lc_hi):
                gc = gc0 + c
                if math.isnan(z[lr, c]) or gc < k0 or gc > ncols - k0 - 1:
                    _null_cell(forms, iout, fout, orow, c - lc_lo, want_ints, want_e, want_d)
                    continue
                flagged[nflag] = c
                nflag += 1
        n_exact += nflag
        _exact_cells(flagged, nflag, lc_lo, z, lr, gc0, j0, npass, prm, rows, lut, sc, out, orow)
    return n_res, n_exact


@_jit
def any_finite(z):
    """Whether any cell of ``z`` (2-D) holds a number; stops at the first."""
    for r in range(z.shape[0]):
        for c in range(z.shape[1]):
            if math.isfinite(z[r, c]):
                return True
    return False

