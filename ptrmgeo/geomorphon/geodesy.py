"""GRASS's distances (``G_distance``) per block row, the rays' inverse distances, and the
row window GRASS's row buffer allows (spec sections 4.2, 5).
"""

from __future__ import annotations

import math

import numpy as np

from ptrmgeo.geomorphon.constants import DC, DR
from ptrmgeo.geomorphon.jit import jit as _jit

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


@_jit
def reduced_latitudes(lat, boa):
    """atan(boa * tan(rad(lat))) per latitude, with libm (GRASS's t1r/t2r)."""
    out = np.empty(lat.shape[0])
    for i in range(lat.shape[0]):
        out[i] = math.atan(boa * math.tan(lat[i] * math.pi / 180.0))
    return out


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
