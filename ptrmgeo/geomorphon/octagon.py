"""The float outputs of a cell (spec section 9): the height outputs and the octagon ones
(azimuth, elongation, width, extend) per cell with libm (the exact path), and the
octagon outputs per row with the vectorisable trigonometry of :mod:`.trig`, each
cell's float32 results certified to round as libm's would or recomputed with libm.
"""

from __future__ import annotations

import math

import numpy as np

from ptrmgeo.geomorphon.constants import (
    _U,
    COSS,
    DC,
    DEG_PER_RAD,
    F_AZIMUTH,
    F_ELONGATION,
    F_EXPOSITION,
    F_EXTEND,
    F_INTENSITY,
    F_RANGE,
    F_VARIANCE,
    F_WIDTH,
    J_ABSENT,
    J_SEARCH,
    PI2,
    SINS,
    TRIG_ATAN,
    TRIG_NONE,
    TRIG_ROTATE,
)
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.trig import AZIMUTH_MARGIN, B_MAX, ROTATE_MARGIN, atan_vec, sin_cos_of_atan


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
