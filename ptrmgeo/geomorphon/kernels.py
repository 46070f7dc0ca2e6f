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
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ptrmgeo import outputs as _outputs
from ptrmgeo.forms import FORM_TABLE
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.jit import jit_inline as _jit_inline
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref
from ptrmgeo.geomorphon.trig import AZIMUTH_MARGIN, B_MAX, ROTATE_MARGIN, atan_vec, sin_cos_of_atan

PI2 = 2.0 * math.atan(1.0)
DEG_PER_RAD = 180.0 / (4.0 * math.atan(1.0))

#: direction i -> (dr, dc); i = 0 is NE, counter-clockwise (spec section 4.2)
DR = np.array([-1, -1, -1, 0, 1, 1, 1, 0], dtype=np.int64)
DC = np.array([1, 0, -1, -1, -1, 0, 1, 1], dtype=np.int64)
SINS = np.array(
    [0.7071067812, 0, -0.7071067812, -1, -0.7071067812, 0, 0.7071067812, 1], dtype=np.float64
)
COSS = np.array(
    [0.7071067812, 1, 0.7071067812, 0, -0.7071067812, -1, -0.7071067812, 0], dtype=np.float64
)

# Stale stack slots GRASS 8.2.1 reads for rays without a sample (spec section 5.4).
_STALE = np.array(
    [0x0000000600000005, 0x0000000B00000007, 0x0000000B00000006, 0x0000000400000004],
    dtype=np.uint64,
).view(np.float64)
STALE_ZH, STALE_ZD, STALE_NH, STALE_ND = (float(v) for v in _STALE)

FL, PK, RI, SH, FS = 1, 2, 3, 4, 8

#: output slots of the float stack (from the registry)
F_INTENSITY, F_EXPOSITION, F_RANGE, F_VARIANCE, F_ELONGATION, F_AZIMUTH, F_EXTEND, F_WIDTH = (
    _outputs.by_name(n).slot for n in ("intensity", "exposition", "range", "variance",
                                      "elongation", "azimuth", "extend", "width"))
#: per float slot, whether it holds a height output (else an octagon one)
_FLOAT_GROUP_E = np.zeros(8, dtype=np.bool_)
for _o in _outputs.OUTPUTS:
    if _o.group == "height":
        _FLOAT_GROUP_E[_o.slot] = True
#: the octagon trigonometry a run needs (RunParams.trig, bit flags): none (extend), atan
#: (azimuth), a rotation by it (elongation, width)
TRIG_NONE, TRIG_ATAN, TRIG_ROTATE = 0, 1, 2
#: output slots of the integer stack
I_TERNARY, I_POSITIVE, I_NEGATIVE = (_outputs.by_name(n).slot
                                     for n in ("ternary", "positive", "negative"))

TOL = 1e-12
#: relative error bound of a float32 slope (z - zc) * inv of the fast path: three roundings
TOL32 = 3.0 * 2.0**-24
#: columns per tile of the fast path (the plain walk's state stays in L1; the step walk's
#: eight rows, 64 KB, do not, but on a 1201-column SRTM row one tile beats two of 1024 by
#: 3-8 %, and two of 2048 beat four of 1024 on 3591 columns: AVX-512 EPYC, 1 thread)
TILE = 2048
#: entries of the atan2 memo of the exact ray resolution (a power of 2)
MEMO_SIZE = 1 << 14


def _ternary_table() -> np.ndarray:
    """Canonical (rotation/mirror-minimal) ternary code for each of the 3^8 raw codes."""
    table = np.empty(6561, dtype=np.uint16)
    for value in range(6561):
        digits = [(value // 3**i) % 3 for i in range(8)]
        rev = digits[::-1]
        best = 10**6
        for seq in (digits, rev):
            for j in range(8):
                rot = seq[-j:] + seq[:-j] if j else seq
                best = min(best, sum(d * 3**i for i, d in enumerate(rot)))
        table[value] = best
    return table


def _rotate8_table() -> np.ndarray:
    """Minimum over the 8 cyclic 8-bit left rotations (GRASS ``rotate``)."""
    table = np.empty(256, dtype=np.uint16)
    for b in range(256):
        table[b] = min(((b << i) | (b >> (8 - i))) & 0xFF if i else b for i in range(8))
    return table


TERNARY_TABLE = _ternary_table()
ROTATE8_TABLE = _rotate8_table()
#: FORM_TABLE[minus, plus], padded to any two 4-bit counts (the fast path reads the counts
#: straight from its bit fields, also for cells the exact path overwrites afterwards)
FORM_LUT = np.zeros((16, 16), dtype=np.uint8)
FORM_LUT[: FORM_TABLE.shape[0], : FORM_TABLE.shape[1]] = FORM_TABLE

_U = np.uint64


# --- distances ------------------------------------------------------------------------------


@_jit
def geo_pair(beta1: float, beta2: float) -> tuple[float, float, float, float]:
    """The latitude terms (t1, t2, t3, t4) of GRASS's geodesic distance (radians in)."""
    tm = (beta1 + beta2) / 2
    dtm = (beta2 - beta1) / 2
    stm = math.sin(tm)
    ctm = math.cos(tm)
    sdtm = math.sin(dtm)
    cdtm = math.cos(dtm)
    t1 = stm * cdtm
    t1 = t1 * t1 * 2
    t2 = sdtm * ctm
    t2 = t2 * t2 * 2
    t3 = sdtm * sdtm
    t4 = cdtm * cdtm - stm * stm
    return t1, t2, t3, t4


@_jit
def geo_sdl(dlon: float) -> float:
    """The longitude term sin(rad(dlon) / 2) of GRASS's geodesic distance (degrees in)."""
    return math.sin(dlon * math.pi / 180.0 / 2)


@_jit
def geo_finish(t1, t2, t3, t4, same, sdlmr, a, f, ff64):
    """GRASS's geodesic distance from :func:`geo_pair` terms, ``same`` (beta1 == beta2) and
    :func:`geo_sdl`; it depends on ``sdlmr`` only through ``sdlmr * sdlmr`` and
    ``sdlmr == 0``.  Metres."""
    if sdlmr == 0.0 and same:
        return 0.0
    q = t3 + sdlmr * sdlmr * t4
    if q == 1.0:
        return math.pi * a
    cd = 1 - 2 * q
    sd = 2 * math.sqrt(q - q * q)
    if q != 0.0 and cd == 1.0:
        t = 1.0
    elif sd == 0.0:
        t = 1.0
    else:
        t = math.acos(cd) / sd
    u = t1 / (1 - q)
    v = t2 / q
    d = 4 * t * t
    x = u + v
    e = -2 * cd
    y = u - v
    aa = -d * e
    return a * sd * (t - f / 4 * (t * x - y)
                     + ff64 * (x * (aa + (t - (aa + e) / 2) * x) + y * (-2 * d + e * y)
                               + d * x * y))


@_jit
def geodesic(beta1: float, beta2: float, dlon: float, a: float, f: float, ff64: float) -> float:
    """GRASS 8.2.1 native geodesic distance for reduced latitudes beta1, beta2 (radians) and a
    longitude difference ``dlon`` (degrees, target minus centre); metres."""
    t1, t2, t3, t4 = geo_pair(beta1, beta2)
    return geo_finish(t1, t2, t3, t4, beta1 == beta2, geo_sdl(dlon), a, f, ff64)


@_jit
def hypot(x: float, y: float) -> float:
    """libm hypot (numba's math.hypot calls the C library)."""
    return math.hypot(x, y)


@_jit
def row_distances(lr, north, beta, de_vals, de_n, latlon, mpu, a, f, ff64, jlims, s, out):
    """Fill ``out[i, j, k]`` with G_distance for row ``lr`` of the block, direction i, step j
    and the k-th distinct easting difference of (sign of dc, j); +inf where unused or where
    an earlier step already reached ``s``."""
    out[:] = np.inf
    for i in range(8):
        dr = DR[i]
        dc = DC[i]
        for j in range(1, jlims[i] + 1):
            tr = lr + j * dr
            if tr < 0 or tr >= north.shape[0]:
                break
            nk = 1 if dc == 0 else de_n[(dc + 1) // 2, j]
            reached = True
            for k in range(nk):
                de = 0.0 if dc == 0 else de_vals[(dc + 1) // 2, j, k]
                if latlon:
                    d = geodesic(beta[lr], beta[tr], de, a, f, ff64)
                else:
                    d = mpu * math.hypot(-de, north[lr] - north[tr])
                out[i, j, k] = d
                if d < s:
                    reached = False
            if reached:
                break


@_jit
def sdl_table(de_vals, de_n):
    """Distinct longitude terms per step for :func:`row_distances_ll`: ``usdl[j, u]``
    (u = 0: no longitude difference) and ``umap[sign, j, k]`` (the u of de_vals[sign, j, k])."""
    jn = de_vals.shape[1]
    usdl = np.zeros((jn, 2 * de_vals.shape[2] + 1))
    un = np.ones(jn, dtype=np.int64)
    umap = np.zeros((2, jn, de_vals.shape[2]), dtype=np.int64)
    for j in range(jn):
        for sg in range(2):
            for k in range(de_n[sg, j]):
                v = geo_sdl(de_vals[sg, j, k])
                found = -1
                for u in range(un[j]):
                    w = usdl[j, u]
                    if w * w == v * v and (w == 0.0) == (v == 0.0):
                        found = u
                        break
                if found < 0:
                    found = un[j]
                    usdl[j, found] = v
                    un[j] += 1
                umap[sg, j, k] = found
    return usdl, un, umap


@_jit
def row_distances_ll(lr, beta, de_n, usdl, umap, a, f, ff64, jlims, s, out, pairs, vals, done,
                     ring_row, ring_vals, ring_done):
    """:func:`row_distances` for lat-lon grids, bit for bit, evaluating the latitude terms
    once per target row and the rest once per distinct longitude term.

    The distance of a row pair is symmetric bit for bit (GRASS's formula sees the
    latitudes through their sum and the square of their half difference, and libm's sin
    is odd, cos even), so the northward distances of row ``lr`` are the southward ones of
    the rows above it, kept in a ring of the last rows (``ring_*``, at least jmax + 1 rows;
    ``ring_row[slot]``: the row a slot holds, -1 when none)."""
    out[:] = np.inf
    done[:] = False
    nring = ring_row.shape[0]
    me = lr % nring
    ring_row[me] = lr
    ring_done[me] = False
    for i in range(8):
        dr = DR[i]
        dc = DC[i]
        g = dr + 1
        for j in range(1, jlims[i] + 1):
            tr = lr + j * dr
            if tr < 0 or tr >= beta.shape[0]:
                break
            nk = 1 if dc == 0 else de_n[(dc + 1) // 2, j]
            reached = True
            for k in range(nk):
                u = 0 if dc == 0 else umap[(dc + 1) // 2, j, k]
                if not done[g, j, u + 1]:
                    slot = tr % nring
                    if g == 0 and ring_row[slot] == tr and ring_done[slot, j, u]:
                        vals[g, j, u] = ring_vals[slot, j, u]
                    else:
                        jp = 1 if g == 1 else j  # east-west: one row pair for every step
                        if not done[g, jp, 0]:
                            t1, t2, t3, t4 = geo_pair(beta[lr], beta[tr])
                            pairs[g, jp, 0] = t1
                            pairs[g, jp, 1] = t2
                            pairs[g, jp, 2] = t3
                            pairs[g, jp, 3] = t4
                            done[g, jp, 0] = True
                        vals[g, j, u] = geo_finish(pairs[g, jp, 0], pairs[g, jp, 1],
                                                   pairs[g, jp, 2], pairs[g, jp, 3],
                                                   beta[lr] == beta[tr], usdl[j, u], a, f, ff64)
                    if g == 2:
                        ring_vals[me, j, u] = vals[g, j, u]
                        ring_done[me, j, u] = True
                    done[g, j, u + 1] = True
                d = vals[g, j, u]
                out[i, j, k] = d
                if d < s:
                    reached = False
            if reached:
                break


# --- the walk ---------------------------------------------------------------------------------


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
def _float_outputs(e, d, n, s, fout, r, c, x, y, want_e, want_d):
    """intensity ... width of one cell (spec section 9), written to fout[:, r, c]: the
    height outputs where ``want_e``, the octagon outputs where ``want_d``; ``x``, ``y``:
    scratch of 8.  The exact path's; the fast path's are :func:`_heights_row` and
    :func:`_octagon_outputs`."""
    if want_d:
        _octagon_outputs(d, n, s, fout, r, c, x, y)
    if not want_e:
        return
    f32 = np.float32
    nf = f32(n)
    acc = f32(0.0)
    for i in range(8):
        acc = f32(acc - e[i])
    fout[F_INTENSITY, r, c] = f32(acc / nf)
    mx = e[0]
    for i in range(1, 8):
        if abs(e[i]) > abs(mx):
            mx = e[i]
    fout[F_EXPOSITION, r, c] = -mx
    hi = e[0]
    lo = e[0]
    for i in range(1, 8):
        hi = e[i] if e[i] > hi else hi
        lo = e[i] if e[i] < lo else lo
    fout[F_RANGE, r, c] = f32(hi - lo)
    sm = f32(0.0)
    for i in range(8):
        sm = f32(sm + e[i])
    sm = f32(sm / nf)
    var = f32(0.0)
    for i in range(8):
        dv = f32(sm - e[i])
        var = f32(var + f32(dv * dv))
    fout[F_VARIANCE, r, c] = f32(var / nf)


@_jit
def extend_divisor(s: float) -> float:
    """extend's divisor for search distance ``s``: GRASS's 4 s² sin 45° (spec 9.2), as
    GRASS computes it (the per-cell and the per-row paths share it)."""
    return 4.0 * (s * s) * math.sin(45.0 / DEG_PER_RAD)


@_jit
def _octagon_outputs(d, n, s, fout, r, c, x, y):
    """azimuth, elongation, width and extend of one cell from the rays' distances ``d``
    (spec 9.2), written to fout[:, r, c]; ``x``, ``y``: scratch of 8."""
    f32 = np.float32
    for i in range(8):
        x[i] = d[i] * SINS[i]
        y[i] = d[i] * COSS[i]
    ay = 0.0
    ax = 0.0
    axx = 0.0
    axy = 0.0
    for i in range(8):
        ay += y[i]
        ax += x[i]
        axx += x[i] * x[i]
        axy += x[i] * y[i]
    fn = float(n)
    ay /= fn
    ax /= fn
    axy /= fn
    axx /= fn
    b = (axy - ax * ay) / (axx - ax * ax)
    _octagon_trig(x, y, b, TRIG_ATAN | TRIG_ROTATE, fout, r, c)
    area = f32(0.0)
    for i in range(8):
        jn = (i + 1) % 8
        area = f32(np.float64(area) + (x[i] * y[jn] - x[jn] * y[i]))
    half = f32(abs(np.float64(area)) / 2.0)
    fout[F_EXTEND, r, c] = f32(np.float64(half) / extend_divisor(s))


@_jit
def _octagon_trig(x, y, b, trig, fout, r, c):
    """azimuth (where ``trig`` has TRIG_ATAN), elongation and width (TRIG_ROTATE) of the
    octagon of vertices (``x``, ``y``) with libm's atan, sin and cos of its fitted slope
    ``b`` (spec 9.2), written to fout[:, r, c]."""
    f32 = np.float32
    beta = math.atan(b)
    if trig & TRIG_ATAN:
        fout[F_AZIMUTH, r, c] = f32((PI2 - beta) * DEG_PER_RAD)
    if not trig & TRIG_ROTATE:
        return
    sn = math.sin(beta)
    cs = math.cos(beta)
    rxmin = rxmax = x[0] * cs - y[0] * sn
    rymin = rymax = x[0] * sn + y[0] * cs
    for i in range(1, 8):
        rx = x[i] * cs - y[i] * sn
        ry = x[i] * sn + y[i] * cs
        rxmin = rx if rx < rxmin else rxmin
        rxmax = rx if rx > rxmax else rxmax
        rymin = ry if ry < rymin else rymin
        rymax = ry if ry > rymax else rymax
    w1 = rxmax - rxmin
    w2 = rymax - rymin
    if w1 > w2:
        el = np.float64(f32(w1)) / w2
    else:
        el = np.float64(f32(w2)) / w1
    fout[F_ELONGATION, r, c] = f32(el)
    fout[F_WIDTH, r, c] = f32(w1 if w1 < w2 else w2)


@_jit
def _inverse_table(dist, s, invs, jany, ps):
    """invs[ps] = 1/dist where dist < s, NaN elsewhere; jany[ps, i] = last step with any
    dist < s."""
    for i in range(dist.shape[0]):
        jany[ps, i] = 0
        for j in range(dist.shape[1]):
            for k in range(dist.shape[2]):
                d = dist[i, j, k]
                if d < s:
                    invs[ps, i, j, k] = 1.0 / d
                    jany[ps, i] = j
                else:
                    invs[ps, i, j, k] = np.nan


@_jit
def _same_northings(north, lr, jmax, key):
    """Whether the northing differences between block row ``lr`` and rows lr +- 1..jmax
    (absent rows: NaN) equal those stored in ``key`` (then the row's distances are those
    of the previous row, bit for bit); stores them either way."""
    same = key[key.shape[0] - 1] == 0.0
    key[key.shape[0] - 1] = 0.0
    for j in range(-jmax, jmax + 1):
        tr = lr + j
        v = north[lr] - north[tr] if 0 <= tr < north.shape[0] else np.nan
        o = key[j + jmax]
        if not (v == o or (v != v and o != o)):
            same = False
        key[j + jmax] = v
    return same


@_jit
def row_window(gr, nrows, row_radius):
    """Global rows (lo, hi) that rays of row ``gr`` may read: GRASS's row buffer (spec 4.2).

    Rows 0 .. 2R from the top rows, +-R in the middle, and never the last raster row."""
    if gr < row_radius:
        b = gr
    elif gr >= nrows - row_radius - 1:
        b = 2 * row_radius + 1 - (nrows - gr - 1)
    else:
        b = row_radius
    return gr - b, gr - b + 2 * row_radius


@_jit
def _null_cell(forms, iout, fout, orow, oc, want_ints, want_e, want_d):
    forms[orow, oc] = 0
    if want_ints:
        for q in range(3):
            iout[q, orow, oc] = 65535
    _null_floats(fout, orow, oc, want_e, want_d)


@_jit
def _null_floats(fout, orow, oc, want_e, want_d):
    """NaN in the float outputs of a NULL cell: only the groups computed (the planes of
    the others are never written, so their pages are never touched)."""
    for q in range(8):
        if want_e if _FLOAT_GROUP_E[q] else want_d:
            fout[q, orow, oc] = np.nan


@_jit
def _exact_cells(
    flagged, nflag, lc_lo, z, lr, gc0, ncols, j0, npass, row_ok, jrow, jany, invs, dist, codes,
    s, thr, tan_thr, fd, fh, comparison, extended, want_ints, want_e, want_d,
    ternary_table, rotate_table, form_lut, e8, d8, x8, y8, forms, iout, fout, orow,
):
    """The cells ``flagged[:nflag]`` of block row ``lr``, every comparison exact: slopes
    decide only beyond the tolerance, libm ``atan2`` decides the rest (near ties,
    thresholds, degenerate rays and their stale slots).  One call per row: a call per
    cell with these many arrays costs more than a cell."""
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


# --- fast path: slopes only -------------------------------------------------------------------
#
# Without float outputs and without a flat distance, a ray's ternary digit (and its bits
# for ``positive``/``negative``) depends only on the *values* of the zenith and nadir
# angles, not on which step holds them.  The fast path therefore keeps just the largest
# and smallest slope per (direction, column), walking direction -> step -> contiguous
# column run, then classifies a whole run at once.  Whatever it cannot decide with
# certainty (a comparison closer than the tolerance, a degenerate ray) flags the cell,
# which is then recomputed by :func:`_exact_cells`.

#: bit offsets of the fields of the fast path's per-cell accumulators (int32).  ``acc``:
#: counts of +1 / -1 digits and 8-bit masks of the rays left undecided (bit i: direction
#: i), for the first pass and ("2") the second pass of -e; ``acci``: the ternary code and
#: the sums of direction indices for positive / negative.
A_PLUS, A_MINUS, A_FLAG, A_PLUS2, A_MINUS2, A_FLAG2 = 0, 4, 8, 16, 20, 24
A_CODE, A_POS, A_NEG = 0, 16, 24
#: slopes beyond this (or infinite: no sample) are always left to the exact path
BIG_SLOPE = 1e6
#: the ternary code of eight "absent" (ternary 0) directions, sum of 3**i
CODE_ZERO = 3280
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


@_jit
def _classify(zn, m1, n1, accf, accc, accp, ca, cb, dc, tt, w, q, comparison, i, pw,
              want_ints):
    """Add the digits of direction i for columns [ca, cb) to the float32 accumulator
    ``accf``: +1 digits count 1, -1 digits 16, an undecided ray adds 256 * 2**i (exact
    integers in float32, so the loop runs 8 columns to a vector; numba widens integer
    arithmetic to 64 bits).  ``zn``: the row of the immediate neighbours (NaN: the ray is
    not counted); ``m1``/``n1``: largest / smallest slopes.

    With ``want_ints``, from the same digits and in float32 too, the rays decided add
    digit x ``pw`` to ``accc`` (the ternary code less CODE_ZERO) and the direction index
    i to ``accp`` for ``positive`` and 32 i for ``negative`` (sums of at most 28 each);
    :func:`_pattern_fields` packs them.  One loop of two, ``want_ints`` a constant in
    each (LLVM does not unswitch on it)."""
    if want_ints:
        _classify_cols(zn, m1, n1, accf, accc, accp, ca, cb, dc, tt, w, q, comparison, i, pw,
                       True)
    else:
        _classify_cols(zn, m1, n1, accf, accc, accp, ca, cb, dc, tt, w, q, comparison, i, pw,
                       False)


@_jit_inline
def _classify_cols(zn, m1, n1, accf, accc, accp, ca, cb, dc, tt, w, q, comparison, i, pw,
                   want_ints):
    """The loop of :func:`_classify`."""
    tt = np.float32(tt)
    w = np.float32(w)
    q = np.float32(q)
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
def _memo_index(h, d, mask):
    """Slot of (h, d) in the atan2 memo, -1 if it is not to be memoised."""
    if abs(h) < 1e9 and d < 1e12:
        return (np.int64(h * 64.0) * 40503 + np.int64(d * 16.0)) & mask
    return -1


@_jit_inline
def _ray_extremes(z, lr, c, gc, ncols, ps, i, j0, jlast, invs, dist, codes, memo_h, memo_d,
                  memo_v, hb, tb, db):
    """Walk ray i of block column ``c`` in float64 as :func:`_exact_cells` walks it and
    return (both extremes finite, zenith step, nadir step): the step with the extreme
    slope, or, where other samples come within the tolerance, the first with the largest
    (smallest) libm ``atan2``, as GRASS compares them (memoised).  ``hb``/``tb``/``db``
    get the ray's heights, slopes and distances."""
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
def _resolve_row(flagged, nres, acc, acci, z, lr, gc0, ncols, j0, jlast, npass, invs, dist, codes,
                 thr, tan_thr, fd, fh, comparison, memo_h, memo_d, memo_v, hb, tb, db, want_sel,
                 esel, jsel):
    """Resolve the undecided rays of the columns ``flagged[:nres]`` exactly, updating
    ``acc``/``acci`` and clearing their flags.  Columns with a ray that needs the stale
    slots of :func:`_exact_cells` get ``acc = -1`` and are listed first in ``flagged``;
    returns how many.  ``hb``/``tb``/``db``: scratch of one ray's heights, slopes and
    distances.

    Each ray is walked again in float64 by :func:`_ray_extremes` (``atan2`` results
    memoised: heights and distances repeat a lot on integer DEMs; the key is compared
    exactly); the digit follows from :func:`_ternary_digit` (flat distance ``fd`` in the
    first pass).  With ``want_sel`` (the float outputs) the ray's float32 height and step
    go to ``esel``/``jsel`` (as :func:`_classify_steps` writes them)."""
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
                ok, jz, jn = _ray_extremes(z, lr, c, gc, ncols, ps, i, j0, jlast, invs, dist,
                                           codes, memo_h, memo_d, memo_v, hb, tb, db)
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


@_jit_noref
def _resolve_steps(jsel, esel, acc, z, lr, lc_lo, lc_hi, gc0, ncols, j0, jlast, invs, dist,
                   codes, memo_h, memo_d, memo_v, rq, tq, gbuf, mk, ml, mc):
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
    of :func:`_mark_lists`."""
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
def _walk(z, lr, dr, dc, oa, ob, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, m1, n1):
    """Running largest / smallest float32 slope over the steps j0..jl of direction (dr, dc)
    for the counted columns [oa, ob): ``m1``/``n1`` start at -inf / +inf.

    Runs of four uniform steps share one pass over the columns (the running extremes stay
    in registers); the order of the samples does not change the extremes."""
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
#: ``jsel`` values: the ray's (e, d) is (0, S) / an anglev1 tie (0, 0) / absent (0, 0)
J_SEARCH, J_TIE, J_ABSENT = -1.0, -2.0, -3.0
#: ``jsel`` of a ray whose digit is certain but not its zenith (nadir) step:
#: :func:`_resolve_steps` finds it
J_STEP_Z, J_STEP_N = -4.0, -5.0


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
def _walk_steps(z, lr, dr, dc, oa, ob, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, st,
                sb):
    """:func:`_walk` keeping the step walk's state ``st`` (flat, rows O_*, columns from the
    tile's first ``sb``), steps in increasing order for every column (the first of equal
    slopes holds the extreme); runs of four (else two) uniform steps share one pass over
    the columns (:func:`_walk_run_steps`)."""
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
                _walk_run_steps(z, lr, dr, dc, oa, ob, gc0, ncols, j, True, invu, zc, st, sb)
            else:
                _walk_run_steps(z, lr, dr, dc, oa, ob, gc0, ncols, j, False, invu, zc, st, sb)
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
def _walk_run_steps(z, lr, dr, dc, oa, ob, gc0, ncols, j, four, invu, zc, st, sb):
    """Uniform steps j .. j + nq - 1 (``nq`` 4 where ``four``, else 2) of the step walk in one
    pass over the columns they share (the state stays in registers), then each step's other
    columns, in step order per column.  Inlined with ``four`` a constant: LLVM does not
    unswitch the column loop on it (a test per column, and masked loads of the rows of
    steps 3 and 4)."""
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
def _classify_steps(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q, rt, comparison, i,
                    pw, use_fd, fh, wf, jflo, jfhi, s, want_ints, want_sel, sb):
    """:func:`_classify_steps_cols` with ``use_fd``, ``want_ints`` and ``want_sel`` (the
    float outputs need ``esel``/``jsel``; without them only the flat distance needs the
    step walk) as constants: LLVM does not unswitch the loop on them, and the paths not
    taken cost more than half its time.  Returns the count of rays :func:`_classify_fd`
    would have listed (flat distance without ``want_sel``; else 0)."""
    if not want_sel:
        if want_ints:
            return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                        rt, comparison, i, pw, True, fh, wf, jflo, jfhi, s, True,
                                        False, sb)
        else:
            return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                        rt, comparison, i, pw, True, fh, wf, jflo, jfhi, s, False,
                                        False, sb)
    elif use_fd:
        if want_ints:
            return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                        rt, comparison, i, pw, True, fh, wf, jflo, jfhi, s, True,
                                        True, sb)
        else:
            return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                        rt, comparison, i, pw, True, fh, wf, jflo, jfhi, s, False,
                                        True, sb)
    elif want_ints:
        return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                    rt, comparison, i, pw, False, fh, wf, jflo, jfhi, s, True,
                                    True, sb)
    else:
        return _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q,
                                    rt, comparison, i, pw, False, fh, wf, jflo, jfhi, s, False,
                                    True, sb)


@_jit
def _fd_consts(tt, w, q, rt, fh, wf, jflo, jfhi, s):
    """The float32 constants of the step walk's digits: (tt, w, q, rt, fh, wf, jflo, jfhi,
    tlo); ``tlo``: a slope below it is below both thresholds wherever its step lies (fh / s
    with a relative margin of 1e-3, far above the slopes' rounding error)."""
    return (np.float32(tt), np.float32(w), np.float32(q), np.float32(rt), np.float32(fh),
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
def _step_ray(a, a2, jz, hz, b, b2, jn, hn, tt, w, q, rt, fh, wf, jflo, jfhi, tlo, comparison,
              use_fd):
    """(+1 digit, -1 digit, undecided, zenith above, nadir above, zenith step certain,
    nadir step certain) of a ray from the step walk's state (float32 constants from
    :func:`_fd_consts`); see :func:`_classify_steps_cols`."""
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
def _classify_steps_cols(zn, st, accf, acci, esel, jsel, ca, cb, dc, tt, w, q, rt, comparison,
                         i, pw, use_fd, fh, wf, jflo, jfhi, s, want_ints, want_sel, sb):
    """:func:`_classify` (with its integer outputs) for the step walk's state ``st``, with
    the flat distance's thresholds where ``use_fd`` (beyond it a ray's zenith is above the
    threshold when its height exceeds ``fh``; ``jflo``/``jfhi`` from :func:`_flat_steps`);
    also writes the ray's float32 height ``esel`` and step ``jsel`` (or J_*).  The step its
    values come from is not certain where its extreme is within ``rt`` (relative) of the
    runner-up, unless both are exactly 0 (equal atan2: the first step wins either way);
    the digit is then still certain but for the flat distance's threshold of a slope
    between ``fh / s`` and tan(threshold) (search distance ``s``), and the step is left to
    :func:`_resolve_steps` (J_STEP_Z / J_STEP_N).  ``sb``: the tile's first column (the
    state's column 0)."""
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = _fd_consts(tt, w, q, rt, fh, wf, jflo, jfhi, s)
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
                                                tt, w, q, rt, fh, wf, jflo, jfhi, tlo,
                                                comparison, use_fd)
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


@_jit
def _classify_fd(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, comparison, i, pw, fh,
                 wf, jflo, jfhi, s, want_ints):
    """:func:`_classify_fd_cols` with ``want_ints`` and whether ``comparison`` is anglev1 (the
    only test of it the digits make) constants."""
    if comparison == 0:
        if want_ints:
            _classify_fd_cols(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, 0, i, pw,
                              fh, wf, jflo, jfhi, s, True)
        else:
            _classify_fd_cols(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, 0, i, pw,
                              fh, wf, jflo, jfhi, s, False)
    elif want_ints:
        _classify_fd_cols(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, 1, i, pw, fh,
                          wf, jflo, jfhi, s, True)
    else:
        _classify_fd_cols(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, 1, i, pw, fh,
                          wf, jflo, jfhi, s, False)


@_jit_inline
def _classify_fd_cols(zn, m1, n1, accf, acci, bf, ca, cb, dc, tt, w, q, rt, comparison, i, pw,
                      fh, wf, jflo, jfhi, s, want_ints):
    """:func:`_classify_steps_cols` (flat distance, no float outputs) from the plain walk's
    largest / smallest slopes ``m1``/``n1``, for the rays whose digit does not depend on
    the step (:func:`_fd_digit`): the same digits, the same terms.  ``bf`` gets 1 for the
    other counted rays (they add nothing here)."""
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = _fd_consts(tt, w, q, rt, fh, wf, jflo, jfhi, s)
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
def _walk_list(z, lr, dr, dc, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, bq, nb, accf,
               acci, st, lf, li, tt, w, q, rt, comparison, i, pw, fh, wf, jflo, jfhi, s,
               want_ints):
    """The step walk and :func:`_classify_steps_cols` (flat distance, no float outputs) for
    the rays of direction (dr, dc) listed by :func:`_classify_fd` (counted) at columns
    ``bq[:nb]``, one ray at a time with its state in registers: per ray the steps of
    :func:`_walk_steps` in the same order and the same float32 operations (the steps
    whose target is inside the block and the raster), then its terms added to
    ``accf``/``acci``.  Steps all uniform (the common case) take a loop without the
    per-step kind."""
    k9 = _fd_consts(tt, w, q, rt, fh, wf, jflo, jfhi, s)
    uniform = True
    for j in range(j0, jl + 1):
        uniform = uniform and kinds[j] == K_UNIFORM
    if uniform:
        _walk_list_rays(z, lr, dr, dc, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, bq,
                        nb, accf, acci, st, lf, li, k9, comparison, i, pw, want_ints, True)
    else:
        _walk_list_rays(z, lr, dr, dc, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, bq,
                        nb, accf, acci, st, lf, li, k9, comparison, i, pw, want_ints, False)


@_jit_inline
def _walk_list_rays(z, lr, dr, dc, gc0, ncols, j0, jl, kinds, invu, invs32, codes, zc, bq, nb,
                    accf, acci, st, lf, li, k9, comparison, i, pw, want_ints, uniform):
    """The loop of :func:`_walk_list` (``k9`` from :func:`_fd_consts`), ``uniform`` a
    constant."""
    tt, w, q, rt, fh, wf, jflo, jfhi, tlo = k9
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
                                                st[O_N2 + v], st[O_JN + v], st[O_HN + v], tt, w,
                                                q, rt, fh, wf, jflo, jfhi, tlo, comparison, True)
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


@_jit
def _heights_row(zc, esel, jsel, lc_lo, lc_hi, fout, orow):
    """intensity, exposition, range and variance of one row from the rays' float32 heights
    (spec 9.1), branch-free over the columns (NULL and exact-path cells are overwritten
    afterwards)."""
    f32 = np.float32
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        oc = _U(c - lc_lo)
        nf = f32(0.0)
        acc = f32(0.0)
        sm = f32(0.0)
        mx = esel[0, u]
        hi = mx
        lo = mx
        for i in range(8):
            e = esel[i, u]
            nf += f32(1.0) if jsel[i, u] != J_ABSENT else f32(0.0)
            acc = acc - e
            sm = sm + e
            mx = e if abs(e) > abs(mx) else mx
            hi = e if e > hi else hi
            lo = e if e < lo else lo
        sm = sm / nf
        var = f32(0.0)
        for i in range(8):
            dv = sm - esel[i, u]
            var = var + dv * dv
        fout[F_INTENSITY, orow, oc] = acc / nf
        fout[F_EXPOSITION, orow, oc] = -mx
        fout[F_RANGE, orow, oc] = hi - lo
        fout[F_VARIANCE, orow, oc] = var / nf


@_jit
def _octagon_row(jsel, lc_lo, lc_hi, codes, dist, s, trig, ext_den, dbuf, bbuf, bad, fout, orow,
                 xs, ys):
    """azimuth, elongation, width and extend of one row (spec 9.2; the operations of
    :func:`_octagon_outputs` in the same order), branch-free over the columns: the
    trigonometry that ``trig`` asks for (extend needs none, azimuth atan; the others of the
    four are then not written) by the vectorisable functions of :mod:`.trig`, and by libm
    where their float32 results are not certified equal to libm's.
    ``ext_den``: extend's divisor; ``dbuf``, ``bbuf``, ``bad``, ``xs``, ``ys``: scratch
    (8, w), (w,), (w,), (8,), (8,)."""
    # (unsigned indices and selects: no negative-index wraparound or branch per ray)
    for i in range(8):
        dc = DC[i]
        di = dist[i]
        if dc == 0:
            for c in range(lc_lo, lc_hi):
                u = _U(c)
                js = jsel[i, u]
                dd = di[_U(np.int64(max(js, np.float32(0.0)))), 0]
                dbuf[i, u] = dd if js >= 0 else (s if js == J_SEARCH else 0.0)
        else:
            cs = codes[_U((dc + 1) // 2)]
            for c in range(lc_lo, lc_hi):
                u = _U(c)
                js = jsel[i, u]
                j = _U(np.int64(max(js, np.float32(0.0))))
                dd = di[j, _U(cs[j, u])]
                dbuf[i, u] = dd if js >= 0 else (s if js == J_SEARCH else 0.0)
    _octagon_of_distances(jsel, dbuf, lc_lo, lc_hi, trig, ext_den, bbuf, bad, fout, orow, xs,
                          ys)


@_jit
def _octagon_of_distances(jsel, dbuf, lc_lo, lc_hi, trig, ext_den, bbuf, bad, fout, orow, xs,
                          ys):
    """:func:`_octagon_row` once the rays' distances are in ``dbuf`` (8, w): the outputs
    with the vectorisable trigonometry of :mod:`.trig`, each cell certified equal to libm's
    or recomputed with libm (:func:`_octagon_trig`); ``jsel`` says which rays are absent;
    ``xs``, ``ys``: scratch of 8."""
    if trig == TRIG_NONE:
        _extend_row(dbuf, lc_lo, lc_hi, ext_den, fout, orow)
        return
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        n = 0.0
        ay = 0.0
        ax = 0.0
        axx = 0.0
        axy = 0.0
        for i in range(8):
            n += 1.0 if jsel[i, u] != J_ABSENT else 0.0
            x = dbuf[i, u] * SINS[i]
            y = dbuf[i, u] * COSS[i]
            ay += y
            ax += x
            axx += x * x
            axy += x * y
        ay /= n
        ax /= n
        axy /= n
        axx /= n
        bbuf[u] = (axy - ax * ay) / (axx - ax * ax)
    # per cell whether its outputs are certified (``bad`` 0), then the others with libm
    for c in range(lc_lo, lc_hi):
        bad[c] = 0.0
    if trig & TRIG_ATAN:
        _azimuth_row(bbuf, lc_lo, lc_hi, bad, fout, orow)
    if trig & TRIG_ROTATE:
        _rotated_widths(dbuf, bbuf, lc_lo, lc_hi, bad, fout, orow)
    for c0 in range(lc_lo, lc_hi, 16):
        c1 = min(c0 + 16, lc_hi)
        nbad = 0.0
        for c in range(c0, c1):
            nbad += bad[_U(c)]
        if nbad == 0.0:
            continue
        for c in range(c0, c1):
            if bad[c] != 0.0:
                for i in range(8):
                    xs[i] = dbuf[i, c] * SINS[i]
                    ys[i] = dbuf[i, c] * COSS[i]
                _octagon_trig(xs, ys, bbuf[c], trig, fout, orow, c - lc_lo)
    _extend_row(dbuf, lc_lo, lc_hi, ext_den, fout, orow)


@_jit
def _azimuth_row(bbuf, lc_lo, lc_hi, bad, fout, orow):
    """azimuth of one row from the octagon's slopes ``bbuf``, by :func:`.trig.atan_vec`;
    ``bad`` (float64) grows where the float32 value is not certified libm's."""
    f32 = np.float32
    f64 = np.float64
    m = AZIMUTH_MARGIN
    # (the flags as float sums, the output row as a view: either a comparison per cell
    # or indexing the 3-d stack keeps this loop scalar)
    out = fout[F_AZIMUTH, orow]
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        v = (PI2 - atan_vec(bbuf[u])) * DEG_PER_RAD
        out[_U(c - lc_lo)] = f32(v)
        bad[u] = bad[u] + abs(f64(f32(v + m)) - f64(f32(v - m)))


@_jit
def _rotated_widths(dbuf, bbuf, lc_lo, lc_hi, bad, fout, orow):
    """elongation and width of one row: the octagon's extents rotated by atan of the
    slopes ``bbuf``, with :func:`.trig.sin_cos_of_atan`; ``bad`` (float64) grows where
    either float32 value is not certified libm's (see :mod:`.trig`)."""
    f32 = np.float32
    f64 = np.float64
    el_out = fout[F_ELONGATION, orow]
    w_out = fout[F_WIDTH, orow]
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        oc = _U(c - lc_lo)
        b = bbuf[u]
        sn, cs = sin_cos_of_atan(b)
        x0 = dbuf[0, u] * SINS[0]
        y0 = dbuf[0, u] * COSS[0]
        rxmin = rxmax = x0 * cs - y0 * sn
        rymin = rymax = x0 * sn + y0 * cs
        dmax = dbuf[0, u]
        for i in range(1, 8):
            x = dbuf[i, u] * SINS[i]
            y = dbuf[i, u] * COSS[i]
            rx = x * cs - y * sn
            ry = x * sn + y * cs
            rxmin = rx if rx < rxmin else rxmin
            rxmax = rx if rx > rxmax else rxmax
            rymin = ry if ry < rymin else rymin
            rymax = ry if ry > rymax else rymax
            dmax = dbuf[i, u] if dbuf[i, u] > dmax else dmax
        w1 = rxmax - rxmin
        w2 = rymax - rymin
        wide = w1 > w2
        num = w1 if wide else w2
        den = w2 if wide else w1
        n32 = f64(f32(num))
        el_out[oc] = f32(n32 / den)
        w_out[oc] = f32(den)
        # certified where every width within the margin rounds alike, and so does every
        # ratio (each term is 0 then; a NaN anywhere makes the sum NaN)
        m = ROTATE_MARGIN * dmax
        lo = den - m
        hi = den + m
        bad[u] = (bad[u] + (0.0 if abs(b) < B_MAX else 1.0) + (0.0 if lo > 0.0 else 1.0)
                  + abs(f64(f32(hi)) - f64(f32(lo)))
                  + abs(f64(f32(num + m)) - f64(f32(num - m)))
                  + abs(f64(f32(n32 / lo)) - f64(f32(n32 / hi))))


@_jit
def _extend_row(dbuf, lc_lo, lc_hi, ext_den, fout, orow):
    """extend of one row from the rays' distances ``dbuf`` (the area sum of
    :func:`_octagon_outputs`, in the same order)."""
    f32 = np.float32
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        xp = dbuf[0, u] * SINS[0]
        yp = dbuf[0, u] * COSS[0]
        area = f32(0.0)
        for i in range(1, 9):
            x = dbuf[i % 8, u] * SINS[i % 8]
            y = dbuf[i % 8, u] * COSS[i % 8]
            area = f32(np.float64(area) + (xp * y - x * yp))
            xp = x
            yp = y
        half = f32(abs(np.float64(area)) / 2.0)
        fout[F_EXTEND, orow, _U(c - lc_lo)] = f32(np.float64(half) / ext_den)


@_jit
def _emit_floats(zc, esel, jsel, lc_lo, lc_hi, gc0, ncols, k0, codes, dist, s, want_e, want_d,
                 trig, dbuf, bbuf, bad, fout, orow, xs, ys):
    """The float outputs of one row from the fast path's rays: the height outputs where
    ``want_e``, the octagon outputs where ``want_d`` (with the trigonometry ``trig``); NULL
    cells get NaN (cells of the
    exact path are overwritten by :func:`_exact_cells` afterwards)."""
    if want_e:
        _heights_row(zc, esel, jsel, lc_lo, lc_hi, fout, orow)
    if want_d:
        _octagon_row(jsel, lc_lo, lc_hi, codes, dist, s, trig, extend_divisor(s), dbuf, bbuf,
                     bad, fout, orow, xs, ys)
    # NULL cells: the edge columns, and NaN centres looked for 16 columns at a time (a
    # conditional write per column becomes masked vector stores, slow on every column)
    ia = max(lc_lo, min(lc_hi, k0 - gc0))
    ib = min(lc_hi, max(ia, ncols - k0 - gc0))
    for c in range(lc_lo, ia):
        _null_floats(fout, orow, c - lc_lo, want_e, want_d)
    for c in range(ib, lc_hi):
        _null_floats(fout, orow, c - lc_lo, want_e, want_d)
    for c0 in range(ia, ib, 16):
        c1 = min(c0 + 16, ib)
        void = False
        for c in range(c0, c1):
            void = void | (zc[_U(c)] != zc[_U(c)])
        if void:
            for c in range(c0, c1):
                if zc[c] != zc[c]:
                    _null_floats(fout, orow, c - lc_lo, want_e, want_d)


@_jit_noref
def _fast_row(z, lr, lc_lo, lc_hi, gc0, ncols, j0, row_ok, jlast, kinds, invu, invs32, codes,
              npass, tt, rt, comparison, want_ints, zc, m1, n1, accf, acci, tile,
              step, use_fd, fh, s, jflat, st, esel, jsel, want_sel, bands, bq, bf, li):
    """Fill the float32 accumulators ``accf`` (one row per pass, see :func:`_classify`)
    and ``acci`` (fields A_CODE, A_POS, A_NEG) over [lc_lo, lc_hi) for block row ``lr``,
    with relative slope tolerance ``rt``; ``zc`` gets the centres.  With ``step`` the first
    pass is the step walk (:func:`_walk_steps`, state ``st``), which applies the flat
    distance where ``use_fd`` (``fh``, ``jflat``, search distance ``s``) and, where
    ``want_sel`` (the float outputs), fills each ray's ``esel``/``jsel``.  With the flat
    distance and without ``want_sel``, a tile whose share of listed rays in ``bands``
    (direction, tile; from the previous row) is at most BAND_MAX takes the plain walk and
    the step walk over the rays it lists only (:func:`_walk_list`; ``bf`` their flags,
    ``bq`` their columns, ``st``, ``m1`` and ``li`` its buffers)."""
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
                        _walk(z, lr, dr, dc, oa, ob, gc0, ncols, j0, jlast[0, i], kinds[0, i],
                              invu[0, i], invs32[0, i], codes[sg], zc, m1, n1)
                        _classify_fd(z[lr + dr], m1, n1, accf[0], acci, bf, oa, ob, dc, tt, w, q,
                                     rt, comparison, i, pw, fh, wf, jflat[i, 0], jflat[i, 1], s,
                                     want_ints)
                        nb = _list_band(bf, oa, ob, bq)
                        _walk_list(z, lr, dr, dc, gc0, ncols, j0, jlast[0, i], kinds[0, i],
                                   invu[0, i], invs32[0, i], codes[sg], zc, bq, nb, accf[0], acci,
                                   st, m1, li, tt, w, q, rt, comparison, i, pw, fh, wf,
                                   jflat[i, 0], jflat[i, 1], s, want_ints)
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
                        _walk_steps(z, lr, dr, dc, oa, ob, gc0, ncols, j0, jlast[0, i],
                                    kinds[0, i], invu[0, i], invs32[0, i], codes[sg], zc, st,
                                    a0)
                        nb = _classify_steps(z[lr + dr], st, accf[0], acci, esel[i], jsel[i],
                                             oa, ob, dc, tt, w, q, rt, comparison, i, pw, use_fd,
                                             fh, wf, jflat[i, 0], jflat[i, 1], s, want_ints,
                                             want_sel, a0)
                        bands[i, ti] = nb / (ob - oa)
                        continue
                    for c in range(oa, ob):
                        m1[_U(c)] = np.float32(-np.inf)
                        n1[_U(c)] = np.float32(np.inf)
                    _walk(z, lr, dr, dc, oa, ob, gc0, ncols, j0, jlast[ps, i], kinds[ps, i],
                          invu[ps, i], invs32[ps, i], codes[sg], zc, m1, n1)
                    _classify(z[lr + dr], m1, n1, accf[ps], accf[2], accf[3], oa, ob, dc, tt,
                              w, q, comparison, i, pw, want_ints and ps == 0)
        pw *= 3
    if want_ints and not step:
        _pattern_fields(accf[2], accf[3], acci, lc_lo, lc_hi)


@_jit
def _flagged_columns(accf, acc, zc, lc_lo, lc_hi, gc0, ncols, k0, flagged):
    """Turn the float32 accumulators into ``acc`` (fields A_*) and list in ``flagged`` the
    columns with an undecided ray (not NULL); returns how many.  Undecided rays are rare
    on most DEMs, so 16 columns at a time are tested with one OR first."""
    for c in range(lc_lo, lc_hi):
        u = _U(c)
        acc[u] = np.int32(accf[0, u]) | (np.int32(accf[1, u]) << A_PLUS2)
    fmask = (0xFF << A_FLAG) | (0xFF << A_FLAG2)
    nres = 0
    for c0 in range(lc_lo, lc_hi, 16):
        c1 = min(c0 + 16, lc_hi)
        seen = np.int32(0)
        for c in range(c0, c1):
            seen |= acc[_U(c)]
        if not seen & fmask:
            continue
        for c in range(c0, c1):
            if acc[c] & fmask:
                gc = gc0 + c
                if not (math.isnan(zc[c]) or gc < k0 or gc > ncols - k0 - 1):
                    flagged[nres] = c
                    nres += 1
    return nres


@_jit
def _emit_row(acc, acci, zc, lc_lo, lc_hi, gc0, ncols, k0, extended, want_ints, form_lut,
              ternary_table, rotate_table, forms, iout, orow):
    """Forms (and integer outputs) of one row from the fast path's accumulators; cells
    marked -1 were written by :func:`_exact_cells`."""
    if not extended and not want_ints:
        # the common case, branch-free: the edge columns are NULL, cells marked -1 are
        # overwritten by the exact path afterwards
        ia = max(lc_lo, k0 - gc0)
        ib = min(lc_hi, ncols - k0 - gc0)
        for c in range(lc_lo, lc_hi):
            if c < ia or c >= ib:
                forms[orow, c - lc_lo] = 0
        for c in range(ia, ib):
            u = _U(c)
            f = form_lut[(acc[u] >> A_MINUS) & 15, acc[u] & 15]
            forms[orow, _U(c - lc_lo)] = 0 if zc[u] != zc[u] else f
        return
    for c in range(lc_lo, lc_hi):
        oc = c - lc_lo
        gc = gc0 + c
        if zc[c] != zc[c] or gc < k0 or gc > ncols - k0 - 1:
            forms[orow, oc] = 0
            if want_ints:
                for qq in range(3):
                    iout[qq, orow, oc] = 65535
            continue
        x = acc[c]
        if x < 0:
            continue
        form = form_lut[(x >> A_MINUS) & 15, x & 15]
        if extended and (form == SH or form == FS or form == PK or form == RI):
            f2 = form_lut[(x >> A_MINUS2) & 15, (x >> A_PLUS2) & 15]
            if form == SH or form == FS:
                if f2 == FL:
                    form = FL
            else:
                form = f2
        forms[orow, oc] = form
        if want_ints:
            xi = acci[c]
            iout[I_TERNARY, orow, oc] = ternary_table[(xi >> A_CODE) & 0xFFFF]
            iout[I_POSITIVE, orow, oc] = rotate_table[(xi >> A_POS) & 0xFF]
            iout[I_NEGATIVE, orow, oc] = rotate_table[(xi >> A_NEG) & 0xFF]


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
            _fast_row(z, lr, lc_lo, lc_hi, gc0, ncols, j0, row_ok, jlast, kinds, invu, invs32,
                      codes, npass, tan_thr, rt, comparison, want_ints, zc, m1, n1, accf, acci,
                      tile, step, use_fd, fh, s, jflat, st, esel, jsel, want_floats, bands, bq,
                      bf, li)
            nres = _flagged_columns(accf, acc, zc, lc_lo, lc_hi, gc0, ncols, k0, flagged)
            n_res += nres
            nflag = _resolve_row(flagged, nres, acc, acci, z, lr, gc0, ncols, j0, jlast, npass,
                                 invs, dist, codes, thr, tan_thr, fd, fh, comparison, memo_h,
                                 memo_d, memo_v, hb, tb, db, want_floats, esel, jsel)
            _emit_row(acc, acci, zc, lc_lo, lc_hi, gc0, ncols, k0, extended, want_ints, form_lut,
                      ternary_table, rotate_table, forms, iout, orow)
            if want_floats:
                _resolve_steps(jsel, esel, acc, z, lr, lc_lo, lc_hi, gc0, ncols, j0, jlast, invs,
                               dist, codes, memo_h, memo_d, memo_v, rq, tq, gbuf, mk, ml, mc)
                _emit_floats(zc, esel, jsel, lc_lo, lc_hi, gc0, ncols, k0, codes, dist, s,
                             want_e, want_d, trig, dbuf, bbuf, bad, fout, orow, x8, y8)
        else:
            for c in range(lc_lo, lc_hi):
                gc = gc0 + c
                if math.isnan(z[lr, c]) or gc < k0 or gc > ncols - k0 - 1:
                    _null_cell(forms, iout, fout, orow, c - lc_lo, want_ints, want_e, want_d)
                    continue
                flagged[nflag] = c
                nflag += 1
        n_exact += nflag
        _exact_cells(
            flagged, nflag, lc_lo, z, lr, gc0, ncols, j0, npass, row_ok, jrow, jany, invs, dist,
            codes, s, thr, tan_thr, fd, fh, comparison, extended, want_ints, want_e, want_d,
            ternary_table, rotate_table, form_lut, e8, d8, x8, y8, forms, iout, fout, orow,
        )
    return n_res, n_exact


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


@_jit
def any_finite(z):
    """Whether any cell of ``z`` (2-D) holds a number; stops at the first."""
    for r in range(z.shape[0]):
        for c in range(z.shape[1]):
            if math.isfinite(z[r, c]):
                return True
    return False


@_jit
def reduced_latitudes(lat, boa):
    """atan(boa * tan(rad(lat))) per latitude, with libm (GRASS's t1r/t2r)."""
    out = np.empty(lat.shape[0])
    for i in range(lat.shape[0]):
        out[i] = math.atan(boa * math.tan(lat[i] * math.pi / 180.0))
    return out
