"""One DEM-preparation path (ptrmgeo.ptrm.prepare): the grid, the resampler and the sea
rule that scores (``prepare_dem``) and maps (``pipeline.grid`` / ``warp`` / ``sea``) share."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import ParameterError
from ptrmgeo.io.dem import open_dem
from ptrmgeo.pipeline.grid import target_grid
from ptrmgeo.pipeline.sea import sea_overview
from ptrmgeo.pipeline.warp import warp_to_grid
from ptrmgeo.ptrm.prepare import choose_grid, prepare_dem, sea_rule

#: a lat-lon tile (reprojected), a UTM DEM (kept, resampled), a Mercator one at 49 N
#: (scale error 52 %: reprojected) and one without a CRS (metres)
KINDS = {"srtm3_jacksboro_fault_tennessee.tif": "geographic CRS",
         "srtm30m_bigtujunga_utm11.tif": "kept",
         "merc_topobathy_salish_sea.tif": "scale error",
         "r_volcano_maungawhau.tif": "no CRS"}


@pytest.mark.parametrize("name", sorted(KINDS))
def test_scores_and_maps_prepare_on_one_grid(dems, name):
    dem = open_dem(str(dems / name))
    res = 5.0 if name.startswith("r_volcano") else 200.0  # its cells are 10 m
    grid = choose_grid(dem, target_res=res)
    assert grid.projection.reason.startswith(KINDS[name])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prepared = prepare_dem(dem, target_res=res, keep_sea=True, max_upsample=None)
    lazy = target_grid(open_dem(str(dems / name), chunks=(256, 256)), target_res=res)
    for crs, transform, shape in ((prepared.rio.crs, prepared.rio.transform(),
                                   prepared.shape),
                                  (lazy.crs, lazy.transform, lazy.shape)):
        assert crs == grid.crs and transform == grid.transform and shape == grid.shape
    # kept within 1 % of the target: the DEM's own grid, nothing resampled
    same = choose_grid(dem, target_res=grid.cell.x)
    assert same.resample is not grid.projection.kept


def test_box_resampler_of_scores_is_the_maps(dems):
    """``prepare_dem(warp="box")`` averages as a map's default warp does (one block: the
    same cells bit for bit) and differs from GDAL's warper only by its transformer."""
    dem = open_dem(str(dems / "srtm3_N27E088_kangchenjunga.tif"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        box = prepare_dem(dem, keep_sea=True, warp="box")
        gdal = prepare_dem(dem, keep_sea=True)
    grid = target_grid(dem, target_res=200.0)
    mapped = warp_to_grid(dem, grid, target_res=200.0, chunk=max(grid.shape), warp="box")
    np.testing.assert_array_equal(box.values, mapped.values)
    assert "(box average)" in box.attrs["ptrm_prepare"]
    assert "(average)" in gdal.attrs["ptrm_prepare"]
    d = (box.values - gdal.values)[np.isfinite(gdal.values)]
    assert 0 < np.sqrt(np.mean(d ** 2)) < 10.0  # metres, on Himalayan relief
    with pytest.raises(ParameterError, match="warp must be one of"):
        prepare_dem(dem, warp="nearest")


def test_sea_rules_of_scores_and_maps():
    """A large edge region at -5 m: sea for the map's overview rule and for a level
    given to scores, not for scores' default (no flat water surface at exactly 0 m)."""
    z = np.full((60, 60), 40.0, dtype=np.float32)
    z[:, :20] = -5.0
    assert not sea_rule("source").mask(z).any()
    assert sea_rule("source", 0.0).mask(z)[:, :20].all()
    assert sea_overview(z, shape=(600, 600), sea_level=0.0).mask[:, :20].all()
    # 4- against 8-neighbour: a region joined to the edge by a corner only
    z = np.full((60, 60), 40.0, dtype=np.float32)
    z[0, 0] = 0.0
    z[1:30, 1:30] = 0.0
    assert sea_rule("source").mask(z)[10, 10]
    assert not sea_rule("overview").mask(z)[10, 10]
    with pytest.raises(ParameterError, match="source' or 'overview"):
        sea_rule("target")


def test_a_dem_without_crs_is_resampled_in_its_units():
    z = np.random.default_rng(3).random((90, 120)).astype(np.float32) * 100
    dem = xr.DataArray(z, dims=("y", "x"), coords={"y": 9000 - 100.0 * (np.arange(90) + 0.5),
                                                   "x": 100.0 * (np.arange(120) + 0.5)})
    dem = dem.rio.write_transform(Affine(100.0, 0, 0, 0, -100.0, 9000.0))
    grid = choose_grid(dem, target_res=200.0)
    assert grid.crs is None and grid.shape == (45, 60) and grid.resample
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 45 x 60 cells: far from 512 x 512
        out = prepare_dem(dem, keep_sea=True, min_cells=16)
    assert out.rio.crs is None and out.rio.transform() == grid.transform
    np.testing.assert_allclose(out.values[0, 0], z[:2, :2].mean(), rtol=1e-6)
