"""The octagon's vectorisable trigonometry (ptrmgeo.geomorphon.trig): within the error
bounds its margins assume, and the outputs built on it equal to libm's, cell for cell,
also where the certification has to fall back to libm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptrmgeo.geomorphon import constants as C
from ptrmgeo.geomorphon import octagon as K
from ptrmgeo.geomorphon import trig


def _samples(rng: np.random.Generator, n: int) -> np.ndarray:
    """Slopes over every range the reductions split: log-uniform over 1e-20 ... 1e20 of
    both signs, dense around tan(π/8) and 1, and the special values."""
    mag = 10.0 ** rng.uniform(-20, 20, n)
    near = np.concatenate([rng.uniform(0.41, 0.42, n // 4), rng.uniform(0.99, 1.01, n // 4),
                           rng.uniform(-3, 3, n // 2)])
    t8 = math.sqrt(2.0) - 1.0
    special = np.array([0.0, -0.0, 1.0, -1.0, t8, np.nextafter(t8, 1), np.nextafter(t8, 0),
                        np.nextafter(1.0, 2), np.nextafter(1.0, 0), 1e-308, 5e-324, 1e308,
                        np.inf, -np.inf])
    return np.concatenate([mag * rng.choice([-1.0, 1.0], n), near, special])


def test_atan_vec_within_the_azimuth_margin_of_libm():
    import numba

    @numba.njit(error_model="numpy")
    def both(x):
        out = np.empty((2, x.size))
        for i in range(x.size):
            out[0, i] = trig.atan_vec(x[i])
            out[1, i] = math.atan(x[i])
        return out

    x = _samples(np.random.default_rng(3), 400_000)
    got, ref = both(x)
    err = np.abs(got - ref)
    # the module's bound, 1e-15 rad, is what AZIMUTH_MARGIN allows 35x over
    assert err.max() <= 1e-15
    assert trig.AZIMUTH_MARGIN / C.DEG_PER_RAD >= 30 * 1e-15
    assert np.isnan(trig.atan_vec(np.nan))
    assert trig.atan_vec(np.inf) == math.atan(np.inf)
    assert math.copysign(1.0, trig.atan_vec(-0.0)) == -1.0


def test_sin_cos_of_atan_within_1e15_of_libm():
    import numba

    @numba.njit(error_model="numpy")
    def both(x):
        out = np.empty((4, x.size))
        for i in range(x.size):
            sn, cs = trig.sin_cos_of_atan(x[i])
            b = math.atan(x[i])
            out[0, i] = sn
            out[1, i] = cs
            out[2, i] = math.sin(b)
            out[3, i] = math.cos(b)
        return out

    x = _samples(np.random.default_rng(4), 400_000)
    x = x[np.abs(x) < trig.B_MAX]
    got = both(x)
    assert np.abs(got[0] - got[2]).max() <= 1e-15
    assert np.abs(got[1] - got[3]).max() <= 1e-15


def _octagons(rng: np.random.Generator, w: int, cell: float, s: float):
    """Ray distances (8, w) and markers of w cells: multiples of a cell size (ties of
    extents), s for rays that reached the search distance, 0 for absent rays, and runs of
    degenerate octagons (all rays at the search distance: a circle; two opposite rays: a
    line, of width 0)."""
    steps = rng.integers(0, 12, (8, w))
    dbuf = steps * cell * rng.choice([1.0, math.sqrt(2.0)], (8, w))
    jsel = steps.astype(np.float32)
    search = rng.random((8, w)) < 0.2
    dbuf[search] = s
    jsel[search] = C.J_SEARCH
    absent = rng.random((8, w)) < 0.05
    dbuf[absent] = 0.0
    jsel[absent] = C.J_ABSENT
    q = w // 8
    dbuf[:, :q] = s  # a circle
    jsel[:, :q] = C.J_SEARCH
    dbuf[:, q:2 * q] = 0.0  # a line: two opposite rays
    dbuf[[1, 5], q:2 * q] = rng.integers(1, 12, (2, q)) * cell
    jsel[:, q:2 * q] = C.J_ABSENT
    jsel[[1, 5], q:2 * q] = 1.0
    return dbuf, jsel


@pytest.mark.parametrize("trig_flags", [C.TRIG_ATAN, C.TRIG_ROTATE, C.TRIG_ATAN | C.TRIG_ROTATE])
@pytest.mark.parametrize("cell", [30.0, 92.6, 1.0 / 1200])
def test_octagon_outputs_equal_the_libm_cell_by_cell(trig_flags, cell):
    rng = np.random.default_rng(int(cell * 1000) + trig_flags)
    w, s = 4000, 11 * cell
    dbuf, jsel = _octagons(rng, w, cell, s)
    ext_den = K.extend_divisor(s)
    fout = np.full((8, 1, w), -7.0, np.float32)
    bbuf, bad = np.empty(w), np.empty(w)
    K._octagon_of_distances(jsel, dbuf, 0, w, trig_flags, ext_den, bbuf, bad, fout, 0,
                            np.empty(8), np.empty(8))

    ref = np.zeros((8, 1, w), np.float32)
    x, y = np.empty(8), np.empty(8)
    for c in range(w):
        n = int((jsel[:, c] != C.J_ABSENT).sum())
        K._octagon_outputs(dbuf[:, c].copy(), n, s, ref, 0, c, x, y)
    slots = [C.F_EXTEND]
    if trig_flags & C.TRIG_ATAN:
        slots.append(C.F_AZIMUTH)
    if trig_flags & C.TRIG_ROTATE:
        slots += [C.F_ELONGATION, C.F_WIDTH]
    for k in slots:
        np.testing.assert_array_equal(fout[k], ref[k], err_msg=f"slot {k}")
    # slots not asked for are left as they were
    for k in {C.F_AZIMUTH, C.F_ELONGATION, C.F_WIDTH} - set(slots):
        assert (fout[k] == -7.0).all()
    # both paths ran: the lines (a zero width) by libm, the other cells certified
    fell_back = bad != 0.0
    q = w // 8
    assert fell_back[q:2 * q].all()
    assert not fell_back[2 * q:].any()
