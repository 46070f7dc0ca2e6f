"""Form histograms and DEM preparation for scoring."""

from __future__ import annotations

import warnings

import dask.array as da
import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.histogram import form_counts, form_histogram
from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem


def _dem(values, res=100.0, crs="EPSG:32633", x0=500000.0, y0=5000000.0) -> xr.DataArray:
    values = np.asarray(values, dtype=np.float32)
    ny, nx = values.shape
    xs = x0 + res * (np.arange(nx) + 0.5)
    ys = y0 - res * (np.arange(ny) + 0.5)
    d = xr.DataArray(values, dims=("y", "x"), coords={"y": ys, "x": xs}, name="elevation",
                     attrs={"source": "test-dem"})
    d = d.rio.write_crs(crs).rio.write_transform(Affine(res, 0, x0, 0, -res, y0))
    return d


def test_histogram_counts_fractions_in_paper_order():
    forms = np.array([[0, 1, 1, 6], [6, 6, 9, 3], [10, 0, 2, 6]], dtype=np.uint8)
    hist = form_histogram(xr.DataArray(forms, dims=("y", "x")))
    assert list(hist.index) == list(PAPER_ORDER)
    assert hist.loc["slope", "count"] == 4 and hist.loc["slope", "grass_name"] == "slope"
    assert hist.loc["depression", "grass_name"] == "pit"
    assert hist.loc["summit", "code"] == 2
    assert hist.attrs["n_valid"] == 10  # two NULL cells left out
    assert hist.loc["flat", "fraction"] == pytest.approx(0.2)
    assert hist["fraction"].sum() == pytest.approx(1.0)


def test_valid_mask_and_bad_values():
    forms = np.full((4, 4), 6, dtype=np.uint8)
    mask = np.zeros((4, 4), bool)
    mask[:2] = True
    assert form_histogram(forms, valid=mask).attrs["n_valid"] == 8
    with pytest.raises(InputError, match="outside 0..10"):
        form_histogram(np.array([[1, 11]], dtype=np.uint8))
    with pytest.raises(InputError, match="integer"):
        form_histogram(np.zeros((2, 2), dtype=np.float32))


def test_dask_counts_are_lazy_and_chunk_invariant(rng):
    forms = rng.integers(0, 11, size=(97, 131)).astype(np.uint8)
    expected = form_counts(forms)
    for chunks in ((10, 17), (97, 131), (33, 50)):
        lazy = form_counts(xr.DataArray(da.from_array(forms, chunks=chunks), dims=("y", "x")))
        assert hasattr(lazy, "dask")
        np.testing.assert_array_equal(lazy.compute(), expected)
    assert expected.sum() == np.count_nonzero(forms)


def test_prepare_downsamples_by_average_and_keeps_crs():
    values = np.arange(600 * 600, dtype=np.float32).reshape(600, 600) % 7
    dem = _dem(values, res=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScaleWarning)  # 300 x 300: within 2x of 512
        out = prepare_dem(dem, target_res=200.0)
    assert out.shape == (300, 300)
    assert out.rio.crs.to_epsg() == 32633
    assert out.rio.resolution() == pytest.approx((200.0, -200.0))
    block = values[:2, :2].mean()
    assert float(out.values[0, 0]) == pytest.approx(block)
    assert "average" in out.attrs["ptrm_prepare"]


def test_prepare_geographic_goes_to_local_aeqd_and_upsamples_bilinear():
    res = 1 / 450  # 8 arc-seconds, ~247 m N-S: coarser than 200 m, within the 1.5x limit
    dem = _dem(np.random.default_rng(0).random((60, 60)) * 500, res=res, crs="EPSG:4326",
               x0=10.0, y0=46.0)
    with pytest.warns(ScaleWarning, match="far from the calibrated 512 x 512"):
        out = prepare_dem(dem)
    crs = out.rio.crs
    assert not crs.is_geographic and "aeqd" in crs.to_proj4()
    assert "bilinear" in out.attrs["ptrm_prepare"]
    # 60/450 deg N-S ~ 14.8 km -> ~74 cells of 200 m
    assert abs(out.shape[0] - 74) <= 2
    # 30 arc-seconds (~0.93 km) would be upsampled 4.6x: out of scale, not scored
    coarse = _dem(np.ones((60, 60)), res=1 / 120, crs="EPSG:4326", x0=10.0, y0=46.0)
    with pytest.raises(OutOfScaleError, match="4.6x coarser"):
        prepare_dem(coarse)


def test_sea_level_masks_before_resampling_and_is_reported():
    values = np.full((400, 400), 50.0, dtype=np.float32)
    values[:, :200] = 0.0  # west half is sea
    out = prepare_dem(_dem(values), sea_level=0.0)
    assert out.attrs["sea_level"] == 0.0
    assert out.attrs["nodata_fraction"] == pytest.approx(0.5)
    assert np.nanmin(out.values) == 50.0  # no sea averaged into the coast
    auto = prepare_dem(_dem(values))  # by default: the flat edge region at 0 m is sea
    assert auto.attrs["sea_level"] == "auto" and auto.attrs["sea_fraction"] == 0.5
    plain = prepare_dem(_dem(values), keep_sea=True)
    assert plain.attrs["sea_level"] == "keep" and plain.attrs["nodata_fraction"] == 0.0


def test_prepare_errors():
    with pytest.raises(InputError, match="only 5 x 5 cells"):
        prepare_dem(_dem(np.ones((10, 10)), res=100.0))
    with pytest.raises(ParameterError, match="target_res"):
        prepare_dem(_dem(np.ones((10, 10))), target_res=-1)
    with pytest.raises(InputError, match="no valid cells"):
        prepare_dem(_dem(np.zeros((64, 64)), res=200.0), sea_level=0.0)
