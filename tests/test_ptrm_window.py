"""Sliding-window PTRM maps: brute force equality, chunk invariance, lengths, nodata rule."""

from __future__ import annotations

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import PAPER_ORDER, PAPER_ORDER_CODES
from ptrmgeo.ptrm.model import Normalization, PTRMModel
from ptrmgeo.ptrm.window import parse_length, ptrm_map, window_class_counts


def _forms(values, res=200.0) -> xr.DataArray:
    ny, nx = values.shape
    x0, y0 = 300000.0, 4000000.0
    f = xr.DataArray(values.astype(np.uint8), dims=("y", "x"),
                     coords={"y": y0 - res * (np.arange(ny) + 0.5),
                             "x": x0 + res * (np.arange(nx) + 0.5)}, name="forms")
    return f.rio.write_crs("EPSG:32611").rio.write_transform(Affine(res, 0, x0, 0, -res, y0))


def _brute(forms: np.ndarray, w: int, s: int) -> np.ndarray:
    """Window of output (i, j): w cells centred on the step block's centre, floor-aligned."""
    ny, nx = forms.shape
    out = np.zeros((10, -(-ny // s), -(-nx // s)), dtype=np.int64)
    for i in range(out.shape[1]):
        for j in range(out.shape[2]):
            r0 = int(np.floor(i * s + s / 2 - w / 2))
            c0 = int(np.floor(j * s + s / 2 - w / 2))
            for r in range(max(r0, 0), min(r0 + w, ny)):
                for c in range(max(c0, 0), min(c0 + w, nx)):
                    if forms[r, c]:
                        out[forms[r, c] - 1, i, j] += 1
    return out


MODEL = PTRMModel(
    "test", Normalization(kind="minmax", lo={n: 0.0 for n in PAPER_ORDER},
                          hi={n: 0.6 for n in PAPER_ORDER}),
    -1.0, {n: 0.3 * (i + 1) for i, n in enumerate(PAPER_ORDER)}, scale=2.0,
)


@pytest.mark.parametrize("w,s", [(7, 3), (8, 3), (4, 6), (1, 1), (25, 4)])
def test_counts_equal_brute_force(rng, w, s):
    values = rng.integers(0, 11, size=(37, 29))
    got = window_class_counts(_forms(values), window=w, step=s)
    np.testing.assert_array_equal(got.values, _brute(values, w, s))


def test_map_equals_per_window_score_and_keeps_crs(rng):
    values = rng.integers(0, 11, size=(40, 50))
    values[:15, :15] = 0  # a nodata corner
    result = ptrm_map(_forms(values), window=9, step=5, model=MODEL, min_valid=0.6)
    counts = _brute(values, 9, 5)
    assert result.shape == counts.shape[1:]
    for i in range(counts.shape[1]):
        for j in range(counts.shape[2]):
            c = counts[:, i, j]
            valid = c.sum()
            if valid < 0.6 * 81:
                assert np.isnan(result.values[i, j])
                continue
            frac = {n: c[code - 1] / valid for n, code in zip(PAPER_ORDER, PAPER_ORDER_CODES,
                                                              strict=True)}
            assert result.values[i, j] == pytest.approx(MODEL.score(frac), abs=1e-6)
    assert np.isnan(result.values[0, 0]) and np.isfinite(result.values[4, 5])
    assert result.rio.crs.to_epsg() == 32611
    assert result.rio.resolution() == pytest.approx((1000.0, -1000.0))
    assert float(result.x[0]) == pytest.approx(300000.0 + 500.0)


def test_dask_map_is_lazy_and_identical_for_any_chunking(rng):
    values = rng.integers(0, 11, size=(90, 70))
    forms = _forms(values)
    eager = ptrm_map(forms, window=21, step=4, model=MODEL)
    for chunks in ((16, 16), (45, 70), (7, 33)):
        lazy = ptrm_map(forms.chunk({"y": chunks[0], "x": chunks[1]}), window=21, step=4,
                        model=MODEL)
        assert hasattr(lazy.data, "dask")
        np.testing.assert_array_equal(lazy.values, eager.values)


def test_lengths_in_metres_and_cells():
    assert parse_length("100km") == (100000.0, "m")
    assert parse_length("5000m") == (5000.0, "m")
    assert parse_length(25) == (25.0, "cells")
    assert parse_length("25") == (25.0, "cells")
    with pytest.raises(ParameterError):
        parse_length("ten km")
    forms = _forms(np.full((60, 60), 6))
    counts = window_class_counts(forms, window="2km", step="1000m")
    assert counts.attrs["window_cells"] == "10 x 10" and counts.attrs["step_cells"] == "5 x 5"
    with pytest.raises(ParameterError, match="min_valid"):
        ptrm_map(forms, window=5, step=5, model=MODEL, min_valid=1.5)


def test_map_cli_zarr_chunked_equals_tif(tmp_path, rng):
    import rasterio
    from rasterio.transform import from_origin

    from ptrmgeo.cli import main

    tif = tmp_path / "forms.tif"
    values = rng.integers(0, 11, size=(130, 110)).astype(np.uint8)
    with rasterio.open(tif, "w", driver="GTiff", width=110, height=130, count=1, dtype="uint8",
                       crs="EPSG:32633", nodata=0, transform=from_origin(0, 26000, 200, 200)) as d:
        d.write(values, 1)
    assert main(["-q", "map", str(tif), str(tmp_path / "m.tif"), "--window", "5km",
                 "--step", "2km", "--model", "paper-eq1"]) == 0
    assert main(["-q", "map", str(tif), str(tmp_path / "m.zarr"), "--window", "5km",
                 "--step", "2km", "--chunks", "40", "--model", "paper-eq1"]) == 0
    with rasterio.open(tmp_path / "m.tif") as src:
        a = src.read(1)
        assert src.crs.to_epsg() == 32633 and src.res == (2000.0, 2000.0)
    z = xr.open_zarr(tmp_path / "m.zarr", consolidated=False, decode_coords="all")["ptrm"]
    assert z.rio.crs.to_epsg() == 32633  # CF grid_mapping -> spatial_ref
    b = z.values
    np.testing.assert_array_equal(a, b)
    direct = ptrm_map(_forms(values), window="5km", step="2km", model="paper-eq1")
    np.testing.assert_allclose(a, direct.values, rtol=0, atol=0)


def test_map_warns_off_the_calibrated_scale(rng):
    from ptrmgeo.ptrm.prepare import ScaleWarning

    with pytest.warns(ScaleWarning, match="calibrated at 200 m"):
        ptrm_map(_forms(rng.integers(0, 11, size=(30, 30)), res=30.0), window=9, step=3,
                 model=MODEL)


def test_counts_property_any_shape_window_step():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=40, deadline=None)
    @given(ny=st.integers(1, 23), nx=st.integers(1, 23), w=st.integers(1, 30),
           s=st.integers(1, 9), seed=st.integers(0, 2**16), chunk=st.integers(1, 12))
    def check(ny, nx, w, s, seed, chunk):
        values = np.random.default_rng(seed).integers(0, 11, size=(ny, nx))
        forms = _forms(values)
        eager = window_class_counts(forms, window=w, step=s).values
        np.testing.assert_array_equal(eager, _brute(values, w, s))
        lazy = window_class_counts(forms.chunk({"y": chunk, "x": chunk}), window=w, step=s)
        np.testing.assert_array_equal(lazy.values, eager)

    check()


def _window_slices(shape, w: int, s: int):
    """(i, j, rows, cols) of every window, clipped to the raster (as _brute places them)."""
    ny, nx = shape
    for i in range(-(-ny // s)):
        for j in range(-(-nx // s)):
            r0 = int(np.floor(i * s + s / 2 - w / 2))
            c0 = int(np.floor(j * s + s / 2 - w / 2))
            yield i, j, slice(max(r0, 0), max(min(r0 + w, ny), 0)), \
                slice(max(c0, 0), max(min(c0 + w, nx), 0))


def _brute_pairs(values: np.ndarray, w: int, s: int) -> np.ndarray:
    from ptrmgeo.ptrm.adjacency import pair_counts

    ny, nx = values.shape
    out = np.zeros((11, -(-ny // s), -(-nx // s)), dtype=np.int64)
    for i, j, rows, cols in _window_slices(values.shape, w, s):
        block = values[rows, cols].astype(np.uint8)
        if block.size:
            out[:, i, j] = pair_counts(block)
    return out


def test_pair_counts_property_any_shape_window_step_and_chunking():
    """Per-window same-class pair counts (integral images on the lattice, three sums) equal
    counting the pairs of every window's cells, eager and for any dask chunking."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from ptrmgeo.ptrm.window import window_pair_counts

    @settings(max_examples=40, deadline=None)
    @given(ny=st.integers(1, 23), nx=st.integers(1, 23), w=st.integers(1, 30),
           s=st.integers(1, 9), seed=st.integers(0, 2**16), chunk=st.integers(1, 12),
           k=st.integers(1, 10))
    def check(ny, nx, w, s, seed, chunk, k):
        values = np.random.default_rng(seed).integers(0, k + 1, size=(ny, nx))  # k classes
        forms = _forms(values)
        eager = window_pair_counts(forms, window=w, step=s)
        assert list(eager["pair"].values) == [*range(1, 11), 0]
        np.testing.assert_array_equal(eager.values, _brute_pairs(values, w, s))
        lazy = window_pair_counts(forms.chunk({"y": chunk, "x": chunk}), window=w, step=s)
        np.testing.assert_array_equal(lazy.values, eager.values)

    check()


def _arrangement_model() -> PTRMModel:
    from ptrmgeo.realism.fit import normalization

    norm = normalization()
    names = [*norm.feature_names, *(f"clump_{n}" for n in PAPER_ORDER)]
    coef = {n: 0.1 * ((i % 5) - 2) for i, n in enumerate(names)}
    return PTRMModel("arr-test", norm, 0.3, coef, link="logistic", arrangement=[0])


def test_arrangement_model_map_equals_ptrm_of_each_window(rng):
    """A model scoring how clumped the forms are: each map value is ptrm() of the window's
    cells (the same fractions and pair counts), and dask chunkings give the same bits."""
    from ptrmgeo.ptrm.api import ptrm

    m = _arrangement_model()
    assert m.n_inputs == 20 and m.feature_names[-1] == "clump_footslope"
    values = rng.integers(1, 5, size=(72, 64))
    values[30:45, 5:40] = 9  # one compact valley patch (GRASS code 9)
    values[:10, :] = 0
    forms = _forms(values)
    result = ptrm_map(forms, window=24, step=8, model=m, min_valid=0.5)
    n_checked = 0
    for i, j, rows, cols in _window_slices(values.shape, 24, 8):
        block = values[rows, cols]
        if (block > 0).sum() < 0.5 * 576:
            assert np.isnan(result.values[i, j])
            continue
        want = ptrm(forms.isel(y=rows, x=cols), model=m).score
        assert result.values[i, j] == pytest.approx(want, rel=1e-6)
        n_checked += 1
    assert n_checked > 30
    lazy = ptrm_map(forms.chunk({"y": 13, "x": 17}), window=24, step=8, model=m)
    np.testing.assert_array_equal(lazy.values, result.values)


def test_clumping_separates_compact_patches_from_speckle():
    """The same class shares, once in compact patches and once scattered cell by cell:
    the clumping feature tells them apart, the fractions cannot."""
    from ptrmgeo.ptrm.adjacency import adjacency_shares, clumping, pair_counts

    patches = np.ones((64, 64), dtype=np.uint8)
    patches[:32, :32] = 6
    speckle = np.ones((64, 64), dtype=np.uint8)
    idx = np.random.default_rng(3).permutation(64 * 64)[:32 * 32]
    speckle.flat[idx] = 6
    shares = []
    for f in (patches, speckle):
        frac = np.bincount(f.ravel(), minlength=11)[[c for c in PAPER_ORDER_CODES]] / f.size
        shares.append(clumping(adjacency_shares(pair_counts(f)), frac, 0.002))
    slope = PAPER_ORDER.index("slope")  # GRASS code 6
    assert shares[0][slope] > -0.05  # compact: a pair is slope-slope about as often as a cell
    assert shares[1][slope] == pytest.approx(np.log(0.25), abs=0.1)  # random: f**2 / f


def test_map_warns_of_windows_under_the_models_valid_size(rng, tmp_path, caplog):
    """A window under PTRMModel.min_side cells is mapped, with a warning naming the sizes."""
    import warnings

    from ptrmgeo.cli import main
    from ptrmgeo.ptrm.model import PTRMModel
    from ptrmgeo.ptrm.prepare import ScaleWarning

    forms = _forms(rng.integers(1, 11, size=(60, 60)))
    side = PTRMModel.load("paper-eq1").min_side  # 16 cells of 200 m
    with pytest.warns(ScaleWarning, match=rf"the window \(2km: 10 x 10 cells, rows x cols\) is "
                      rf"smaller than model 'paper-eq1' is valid for \({side} x {side} cells, "
                      r"3.2 km .* use --window 3.2km or more"):
        ptrm_map(forms, window="2km", step="1km", model="paper-eq1")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScaleWarning)
        ptrm_map(forms, window=side, step=4, model="paper-eq1")  # at the valid size: silent
    # the realism models: 64 cells (12.8 km), through the CLI on a DEM
    dem = tmp_path / "dem.tif"
    z = rng.normal(0, 1, (100, 100)).cumsum(0).cumsum(1).astype("float32")
    xr.DataArray(z, dims=("y", "x"),
                 coords={"y": 4000000.0 - 200.0 * (np.arange(100) + 0.5),
                         "x": 300000.0 + 200.0 * (np.arange(100) + 0.5)},
                 ).rio.write_crs("EPSG:32611").rio.to_raster(dem)
    with pytest.warns(ScaleWarning):
        assert main(["map", str(dem), str(tmp_path / "m.tif"), "--window", "5km", "--step",
                     "5km", "--keep-sea"]) == 0
    err = caplog.text
    assert "(5km: 25 x 25 cells, rows x cols) is smaller than model 'realism-v2' is valid " \
           "for (64 x 64 cells, 12.8 km" in err
