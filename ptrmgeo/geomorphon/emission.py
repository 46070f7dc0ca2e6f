"""One row of outputs written from the fast path's state: forms and the integer outputs
from the accumulators, the height outputs per row, the octagon ones by :mod:`.octagon`,
NULL cells.
"""

from __future__ import annotations

import math

import numpy as np

from ptrmgeo.geomorphon.constants import (
    _FLOAT_GROUP_E,
    _U,
    A_CODE,
    A_FLAG,
    A_FLAG2,
    A_MINUS,
    A_MINUS2,
    A_NEG,
    A_PLUS2,
    A_POS,
    F_EXPOSITION,
    F_INTENSITY,
    F_RANGE,
    F_VARIANCE,
    FL,
    FS,
    I_NEGATIVE,
    I_POSITIVE,
    I_TERNARY,
    J_ABSENT,
    PK,
    RI,
    SH,
)
from ptrmgeo.geomorphon.jit import jit as _jit
from ptrmgeo.geomorphon.octagon import _octagon_row, extend_divisor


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
def _emit_floats(lc_lo, lc_hi, gc0, k0, prm, rows, sc, fb, out, orow):
    """The float outputs of one row from the fast path's rays (in ``fb``, a
    :class:`.FastRow`): the height outputs where ``want_e``, the octagon outputs where
    ``want_d`` (with the trigonometry ``trig``; of ``prm``, a ``kernels.RunParams``); NULL
    cells get NaN (cells of the exact path are overwritten by :func:`_exact_cells`
    afterwards)."""
    ncols, s, want_e, want_d, trig = prm.ncols, prm.s, prm.want_e, prm.want_d, prm.trig
    codes, dist = rows.codes, rows.dist
    xs, ys = sc.x8, sc.y8
    fout = out.fout
    zc, esel, jsel, dbuf, bbuf, bad = fb.zc, fb.esel, fb.jsel, fb.dbuf, fb.bbuf, fb.bad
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
def _emit_row(lc_lo, lc_hi, gc0, k0, prm, lut, fb, out, orow):
    """Forms (and integer outputs) of one row from the fast path's accumulators (of ``fb``,
    a :class:`.FastRow`); cells marked -1 were written by :func:`_exact_cells`."""
    ncols, extended, want_ints = prm.ncols, prm.extended, prm.want_ints
    ternary_table, rotate_table, form_lut = lut
    forms, iout, _ = out
    acc, acci, zc = fb.acc, fb.acci, fb.zc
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
