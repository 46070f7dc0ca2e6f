"""Properties of the engine: symmetry, analytic landforms, threads, chunking, libm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import BY_NAME
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import dem_from_array


def _terrain(rng: np.random.Generator, n: int = 41) -> np.ndarray:
    """Smooth random float terrain (no exact ties)."""
    z = rng.normal(size=(n, n)).cumsum(0).cumsum(1)
    return (z - z.mean()).astype(np.float32) * 3


def _forms(values: np.ndarray, **kw) -> np.ndarray:
    dem = dem_from_array(values, transform=(500000.0, 4000000.0, 30.0), crs="EPSG:32633")
    return geomorphons(dem, **kw).values


# --- analytic landforms ------------------------------------------------------------------


def test_analytic_landforms():
    yy, xx = np.mgrid[-20:21, -20:21].astype(np.float64)
    r = np.hypot(xx, yy)
    # curved shapes: on a perfect cone or plane every sample of a ray has the same
    # angle, zenith and nadir tie, and GRASS's anglev1 calls the ray level.
    cases = {
        "peak": 500 - 0.5 * r**2,
        "pit": 0.5 * r**2,
        "flat": np.zeros_like(r),
        "ridge": 500 - 0.8 * xx**2,
        "valley": 0.8 * xx**2,
        "shoulder": np.where(xx < 0, 0.0, -0.6 * xx**2),
        "footslope": np.where(xx > 0, 0.0, 0.6 * xx**2),
    }
    for name, z in cases.items():
        forms = _forms(z.astype(np.float32), search=5)
        assert forms[20, 20] == BY_NAME[name].code, (name, forms[20, 20])


# --- symmetry: rotating / mirroring a square-cell DEM permutes directions ------------------


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 3), search=st.sampled_from([3, 6]))
def test_rotation_and_mirror_leave_forms_unchanged(seed, k, search):
    """Forms depend on the counts of + and -, so a 90° rotation or a mirror of a projected
    square-cell DEM rotates/mirrors the forms (away from the edge bands, where GRASS's row
    window breaks the symmetry)."""
    z = _terrain(np.random.default_rng(seed))
    base = _forms(z, search=search)
    m = 2 * search + 2  # beyond the row-window band and the NULL frame
    inner = (slice(m, -m), slice(m, -m))
    rot = np.rot90(_forms(np.ascontiguousarray(np.rot90(z, k)), search=search), -k)
    np.testing.assert_array_equal(rot[inner], base[inner])
    mir = _forms(np.ascontiguousarray(z[:, ::-1]), search=search)[:, ::-1]
    np.testing.assert_array_equal(mir[inner], base[inner])


def test_ternary_invariant_under_rotation(rng):
    z = _terrain(rng)
    dem = dem_from_array(z, transform=(0.0, 1230.0, 30.0), crs="EPSG:32633")
    dem_r = dem_from_array(np.ascontiguousarray(np.rot90(z)), transform=(0.0, 1230.0, 30.0),
                           crs="EPSG:32633")
    a = geomorphons(dem, search=4, outputs="ternary").values
    b = np.rot90(geomorphons(dem_r, search=4, outputs="ternary").values, -1)
    np.testing.assert_array_equal(a[12:-12, 12:-12], b[12:-12, 12:-12])


# --- threads and chunks ----------------------------------------------------------------------


def test_one_and_many_threads_identical(dems):
    from ptrmgeo.io.dem import open_dem

    dem = open_dem(dems / "srtm3_jacksboro_fault_tennessee.tif")
    outs = ("forms", "ternary", "positive", "negative", "intensity", "exposition", "range",
            "variance", "elongation", "azimuth", "extend", "width")
    one = geomorphons(dem, search=6, outputs=outs, threads=1)
    for threads in (2, 4):  # (bands write their rows into place)
        many = geomorphons(dem, search=6, outputs=outs, threads=threads)
        for o in outs:
            assert many[o].dtype == one[o].dtype
            np.testing.assert_array_equal(one[o].values, many[o].values)


def test_lazy_results_computed_together_stay_apart(dems):
    """Two lazy results in one graph (other parameters, same DEM) keep their own keys."""
    import dask

    from ptrmgeo.io.dem import open_dem

    dem = open_dem(dems / "srtm3_jacksboro_fault_tennessee.tif")
    lazy = dem.chunk({"y": 100, "x": 128})
    both = geomorphons(lazy, search=10, outputs=("forms", "ternary"))
    a, b, c = dask.compute(geomorphons(lazy, search=3).data, geomorphons(lazy, search=10).data,
                           both["ternary"].data)
    np.testing.assert_array_equal(a, geomorphons(dem, search=3).values)
    np.testing.assert_array_equal(b, geomorphons(dem, search=10).values)
    np.testing.assert_array_equal(c, geomorphons(dem, search=10, outputs="ternary").values)


@st.composite
def chunkings(draw, n_rows: int, n_cols: int):
    """Random chunk sizes along both axes (cf. flox's strategies)."""
    def axis(n):
        sizes, left = [], n
        while left > 0:
            s = draw(st.integers(1, max(1, left)))
            sizes.append(s)
            left -= s
        return tuple(sizes)
    return axis(n_rows), axis(n_cols)


_LL = None


def _ll_dem():
    global _LL
    if _LL is None:
        rng = np.random.default_rng(3)
        z = (rng.normal(size=(70, 64)).cumsum(0).cumsum(1) * 2).round().astype(np.float32)
        z[30:33, 20:24] = np.nan
        _LL = dem_from_array(z, transform=(10.0, 62.0, 1 / 1200), crs="EPSG:4326")
    return _LL


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(),
       params=st.sampled_from([
           dict(search=3),
           dict(search=7, skip=1, dist=3, comparison="anglev2_distance"),
           dict(search=12, extended=True, comparison="anglev2"),
           dict(search=600, skip=120, units="meters"),
       ]),
       latlon=st.booleans())
def test_chunked_equals_unchunked(data, params, latlon):
    """Bit-identical results for any chunking, on projected and lat-lon grids."""
    if latlon:
        dem = _ll_dem()
    else:
        rng = np.random.default_rng(5)
        z = _terrain(rng, 60)[:, :55].copy()
        z[10:12, 30:33] = np.nan
        dem = dem_from_array(z, transform=(500000.0, 4000000.0, 30.0), crs="EPSG:32633")
    if params.get("units") == "meters" and latlon:
        params = dict(params, search=2000, skip=200)
    outs = ("forms", "ternary", "positive", "variance", "elongation")
    ref = geomorphons(dem, outputs=outs, **params)
    ch = data.draw(chunkings(*dem.shape))
    chunked = dem.chunk({"y": ch[0], "x": ch[1]})
    from ptrmgeo.geomorphon.api import region_of
    from ptrmgeo.geomorphon.blocks import make_plan
    from ptrmgeo.geomorphon.grid import derive_constants

    units = params.get("units", "cells")
    kw = {k: v for k, v in params.items() if k != "units"}
    depth = make_plan(region_of(dem), derive_constants(region_of(dem), units=units, **kw),
                      outs).depth
    def refused(sizes, d):
        sizes = list(sizes)
        if len(sizes) > 1 and sizes[-1] < d:  # a short last chunk is folded in
            last = sizes.pop()
            sizes[-1] += last
        return len(sizes) > 1 and min(sizes) < d

    # interior chunks smaller than the halo are refused with a clear message
    if any(refused(c, d) for c, d in zip(ch, depth, strict=True)):
        with pytest.raises(ParameterError, match="smaller than the halo"):
            geomorphons(chunked, outputs=outs, **params)
        return
    got = geomorphons(chunked, outputs=outs, **params).compute(scheduler="threads")
    for o in outs:
        np.testing.assert_array_equal(got[o].values, ref[o].values, err_msg=f"{o} {ch}")


# --- libm ------------------------------------------------------------------------------------


def test_numba_atan2_and_hypot_are_libm():
    """The spec's ties need libm atan2/hypot; numba must call the C library for them."""
    import numba

    @numba.njit
    def both(y, x):
        out = np.empty((2, y.shape[0]))
        for i in range(y.shape[0]):
            out[0, i] = math.atan2(y[i], x[i])
            out[1, i] = math.hypot(y[i], x[i])
        return out

    rng = np.random.default_rng(0)
    y = rng.normal(scale=100, size=200_000) * rng.choice([1e-3, 1, 1e3], 200_000)
    x = np.abs(rng.normal(scale=100, size=200_000)) + 1e-3
    got = both(y, x)
    ref_atan2 = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    np.testing.assert_array_equal(got[0], ref_atan2)
    np.testing.assert_array_equal(got[1], np.hypot(y, x))  # numpy's hypot is libm's


# --- the fast path (forms, integer outputs) and the exact per-cell path agree ---------------


def _random_dem(seed: int, kind: str, voids: float, latlon: bool):
    """A 40 x 37 random-walk DEM (float, integer or stepped: flats and exact ties) with a
    share ``voids`` of NaN, on a lat-lon 3" grid or projected 30 x 20 m cells."""
    from ptrmgeo.geomorphon.grid import region_from_grid

    rng = np.random.default_rng(seed)
    h, w = 40, 37
    z = rng.normal(size=(h, w)).cumsum(0).cumsum(1)
    if kind == "int":
        z = np.round(z)
    elif kind == "steps":
        z = np.round(z / 5) * 5  # flats and exact ties
    z[rng.random((h, w)) < voids] = np.nan
    z = (z + 800).astype(np.float32)
    if latlon:
        reg = region_from_grid((7.3, 1 / 1200, 0.0, 61.5, 0.0, -1 / 1200), z.shape, latlon=True)
    else:
        reg = region_from_grid((500000.0, 30.0, 0.0, 4000000.0, 0.0, -20.0), z.shape,
                               latlon=False)
    return z, reg


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(["float", "int", "steps"]),
       latlon=st.booleans(), comparison=st.sampled_from(["anglev1", "anglev2",
                                                          "anglev2_distance"]),
       search=st.integers(2, 9), skip=st.integers(0, 2), extended=st.booleans(),
       voids=st.sampled_from([0.0, 0.05, 0.3]), dist=st.sampled_from([0.0, 1.5, 4.0]))
def test_fast_path_equals_exact_path(seed, kind, latlon, comparison, search, skip, extended,
                                     voids, dist):
    """The fast path's forms and integer outputs equal the exact per-cell walk's (voids,
    exact ties, both CRS kinds, with and without a flat distance)."""
    from ptrmgeo.geomorphon.blocks import make_plan, run_whole
    from ptrmgeo.geomorphon.grid import derive_constants

    z, reg = _random_dem(seed, kind, voids, latlon)
    skip = min(skip, search - 1)
    k = derive_constants(reg, search=search, skip=skip, comparison=comparison,
                         extended=extended, dist=dist)
    ints = ("forms", "ternary", "positive", "negative")
    fast = run_whole(z, make_plan(reg, k, ints), 1)
    exact = run_whole(z, make_plan(reg, k, ints, exact=True), 1)
    for o in ints:
        np.testing.assert_array_equal(fast[o], exact[o], err_msg=o)
    # forms alone take fewer rays to the step walk under a flat distance (_fd_digit)
    alone = run_whole(z, make_plan(reg, k, ("forms",)), 1)
    np.testing.assert_array_equal(alone["forms"], exact["forms"], err_msg="forms alone")


@pytest.mark.parametrize("latlon", [False, True])
def test_flat_distance_paths_agree_with_exact_path(latlon):
    """With a flat distance and no float outputs, a tile row takes the plain walk plus the
    step walk of the few rays whose digit depends on their zenith's (nadir's) step, or,
    where the previous row had many such rays, the step walk over every column.  A DEM
    whose rows go from gentle (slopes near the 1 degree threshold: most rays depend on the
    step) to steep and back takes both, in both orders; every cell equals the exact
    per-cell walk's."""
    from ptrmgeo.geomorphon.blocks import make_plan, run_whole
    from ptrmgeo.geomorphon.grid import derive_constants, region_from_grid

    rng = np.random.default_rng(11)
    h, w = 90, 70
    rows = np.arange(h, dtype=np.float64)[:, None]
    steep = np.abs(rows - h / 2) < h / 6  # the middle third
    gentle = 0.012 * 30 * np.arange(w)[None, :] + 0.3 * rng.normal(size=(h, w))
    rough = rng.normal(size=(h, w)).cumsum(0).cumsum(1) * 2
    z = (np.where(steep, rough, gentle) + 500).astype(np.float32)
    if latlon:
        reg = region_from_grid((7.3, 1 / 1200, 0.0, 61.5, 0.0, -1 / 1200), z.shape, latlon=True)
    else:
        reg = region_from_grid((500000.0, 30.0, 0.0, 4000000.0, 0.0, -30.0), z.shape,
                               latlon=False)
    ints = ("forms", "ternary", "positive", "negative")
    # (each comparison: the plain walk's classification takes anglev1 or not as a constant)
    for kw in (dict(search=8, dist=3), dict(search=10, skip=1, dist=5, comparison="anglev2"),
               dict(search=8, dist=3, comparison="anglev2_distance")):
        k = derive_constants(reg, **kw)
        exact = run_whole(z, make_plan(reg, k, ints, exact=True), 1)
        for outs in (ints, ("forms",)):  # (forms alone list fewer rays: _fd_digit)
            fast = run_whole(z, make_plan(reg, k, outs), 1)
            for o in outs:
                np.testing.assert_array_equal(fast[o], exact[o], err_msg=f"{o} {outs} {kw}")


def test_grid_and_crs_of_results_follow_the_dem(dems):
    """The region comes from the DEM's coordinates exactly as rioxarray recalculates its
    transform; every output keeps the DEM's CRS and grid (also after slicing)."""
    from ptrmgeo.geomorphon.api import _grid_transform
    from ptrmgeo.io.dem import open_dem

    cases = [open_dem(p) for p in sorted(dems.glob("*.tif"))[:6]]
    cases.append(open_dem(dems / "N42E001.hgt").isel(y=slice(7, 300), x=slice(13, 411)))
    cases.append(dem_from_array(np.ones((9, 7), np.float32), transform=(0.3, 7.77, 0.3)))
    for dem in cases:
        assert _grid_transform(dem) == dem.rio.transform(recalc=True)
    dem = cases[-2]
    ds = geomorphons(dem, search=3, outputs=("forms", "ternary"))
    one = geomorphons(dem, search=3)
    for out in (ds["forms"], ds["ternary"], one):
        assert out.rio.crs == dem.rio.crs
        assert out.rio.transform() == dem.rio.transform()
        assert out.rio.transform(recalc=True) == dem.rio.transform(recalc=True)
    # a DEM whose CRS sits in another grid-mapping coordinate: the results get their own
    # (one output and a Dataset of several, every variable)
    other = dem.drop_vars("spatial_ref").rio.write_crs(dem.rio.crs, grid_mapping_name="gm")
    ds = geomorphons(other, search=3, outputs=("forms", "intensity", "azimuth"))
    for out in (geomorphons(other, search=3), *ds.data_vars.values()):
        assert out.rio.crs == dem.rio.crs
        assert out.rio.transform() == other.rio.transform()


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(["float", "int", "steps"]),
       latlon=st.booleans(), comparison=st.sampled_from(["anglev1", "anglev2",
                                                          "anglev2_distance"]),
       search=st.integers(2, 9), skip=st.integers(0, 2), dist=st.sampled_from([0.0, 1.5, 4.0]),
       extended=st.booleans(), voids=st.sampled_from([0.0, 0.05, 0.3]))
def test_fast_float_outputs_equal_exact_path(seed, kind, latlon, comparison, search, skip, dist,
                                             extended, voids):
    """Every output of the fast path (float outputs and the flat distance included) equals
    the exact per-cell walk's bit for bit (voids, exact ties and both CRS kinds)."""
    from ptrmgeo.geomorphon.blocks import ALL_OUTPUTS, make_plan, run_whole
    from ptrmgeo.geomorphon.grid import derive_constants

    z, reg = _random_dem(seed, kind, voids, latlon)
    skip = min(skip, search - 1)
    k = derive_constants(reg, search=search, skip=skip, comparison=comparison, dist=dist,
                         extended=extended)
    fast = run_whole(z, make_plan(reg, k, ALL_OUTPUTS), 1)
    exact = run_whole(z, make_plan(reg, k, ALL_OUTPUTS, exact=True), 1)
    for o in ALL_OUTPUTS:
        np.testing.assert_array_equal(fast[o], exact[o], err_msg=o)  # (NaN equals NaN here)


@pytest.mark.parametrize("share", [0.0, 0.02, 0.5, 1.0])
def test_marked_ray_lists(share):
    """The step resolution's lists of marked rays (J_STEP_Z / J_STEP_N) per direction hold
    exactly the marked columns of [lc_lo, lc_hi), in column order, without the cells of
    the exact path (acc < 0), however dense the marks."""
    from ptrmgeo.geomorphon import constants as C
    from ptrmgeo.geomorphon import steps as K

    rng = np.random.default_rng(int(share * 100))
    w, lo, hi = 203, 3, 197
    jsel = rng.choice(np.array([2.0, C.J_SEARCH, C.J_ABSENT], dtype=np.float32), size=(8, w))
    marked = rng.random((8, w)) < share
    jsel[marked] = rng.choice(np.array([C.J_STEP_Z, C.J_STEP_N], dtype=np.float32),
                              size=int(marked.sum()))
    acc = np.where(rng.random(w) < 0.05, -1, 7).astype(np.int32)
    mk = np.zeros(w, dtype=np.uint8)
    ml = np.full((8, w), -9, dtype=np.int64)
    mc = np.zeros(8, dtype=np.int64)
    K._mark_lists(jsel, acc, lo, hi, mk, ml, mc)
    cols = np.arange(w)
    for i in range(8):
        want = cols[(cols >= lo) & (cols < hi) & marked[i] & (acc >= 0)]
        assert mc[i] == want.size
        np.testing.assert_array_equal(ml[i, :mc[i]], want)
