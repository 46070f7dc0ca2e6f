"""The lazy map path (ptrmgeo.pipeline.maps): equal to the in-memory path, resumable Zarr
that opens plainly, sea on a coarse overview, clear messages for bad extents and CRSs."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest
import xarray as xr
from pyproj import CRS

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.io.dem import dem_from_array, open_dem
from ptrmgeo.pipeline.maps import map_dem
from ptrmgeo.ptrm.prepare import prepare_dem
from ptrmgeo.ptrm.window import ptrm_map

KANG = "srtm3_N27E088_kangchenjunga.tif"  # lat-lon SRTM 3", 1201 x 1201


def _in_memory(path, model, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ptrm_map(prepare_dem(open_dem(path)), model=model, **kw)


#: largest |lazy - in-memory| of a map with the default resampler (warp="box"), by model
#: kind: box averages with exact corners, prepare_dem's GDAL warp with its approximate
#: transformer (0.125 px, 4 m rms on this relief); measured 1.2e-3 (PTRM eq. 1, range
#: about 0.05) and 0.022-0.038 (realism probabilities), rms 3e-4 and 0.005-0.011
BOX_TOLERANCE = {"paper-eq1": (2e-3, 5e-4), "realism-v1": (0.04, 0.008)}


@pytest.mark.parametrize("model", ["paper-eq1", "realism-v1"])
def test_lazy_map_equals_the_in_memory_path(dems, model):
    kw = {"window": "40km", "step": "10km"}
    lazy = map_dem(str(dems / KANG), model=model, keep_sea=True, warp="gdal", **kw)
    assert hasattr(lazy.data, "dask")
    eager = _in_memory(str(dems / KANG), model, **kw)
    # same projection, grid and windows: one GDAL warp per block equals the whole warp
    assert lazy.rio.crs == eager.rio.crs and lazy.rio.transform() == eager.rio.transform()
    np.testing.assert_array_equal(lazy.values, eager.values)
    assert np.isfinite(eager.values).sum() > 50
    assert "azimuthal equidistant" in lazy.attrs["projection"]
    assert 0 <= lazy.attrs["scale_error_max"] < 1e-3
    # the default resampler: the same windows, values within the stated tolerance
    box = map_dem(str(dems / KANG), model=model, keep_sea=True, **kw)
    assert box.attrs["warp"] == "box" and box.rio.transform() == eager.rio.transform()
    valid = np.isfinite(eager.values)
    np.testing.assert_array_equal(np.isfinite(box.values), valid)
    d = np.abs(box.values - eager.values)[valid]
    worst, rms = BOX_TOLERANCE[model]
    assert d.max() <= worst and np.sqrt(np.mean(d ** 2)) <= rms


def test_mosaic_with_missing_tiles_is_gaps_and_matches_in_memory(dems):
    tiles = [str(dems / "N42E001.hgt"), str(dems / "N49E011.hgt.zip")]  # 7 degrees apart
    lazy = map_dem(tiles, window="40km", step="20km", keep_sea=True, model="paper-eq1").compute()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dem = open_dem(tiles).compute()
        eager = ptrm_map(prepare_dem(dem, keep_sea=True), window="40km", step="20km",
                         model="paper-eq1")
    valid = np.isfinite(eager.values)
    assert valid.sum() > 20 and (~valid).sum() > 0.8 * valid.size  # tiles, and a wide gap
    np.testing.assert_array_equal(np.isfinite(lazy.values), valid)
    # box averages with exact corners against GDAL's approximate transformer (0.125 px;
    # GDAL's own per-block warps differ from its whole-array warp by 6e-4 here)
    np.testing.assert_allclose(lazy.values[valid], eager.values[valid], rtol=0, atol=2e-3)


def test_map_cli_zarr_opens_plainly_and_resumes(dems, tmp_path):
    out = tmp_path / "m.zarr"
    args = ["-q", "map", str(dems / KANG), str(out), "--cluster", "none", "--no-progress",
            "--window", "40km", "--step", "10km", "--model", "paper-eq1", "--warp", "gdal"]
    assert main(args) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(out)
    ptrm = ds["ptrm"]
    eager = _in_memory(str(dems / KANG), "paper-eq1", window="40km", step="10km")
    assert ptrm.rio.crs == eager.rio.crs and ptrm.rio.transform() == eager.rio.transform()
    np.testing.assert_array_equal(ptrm.values, eager.values)  # default sea: none here
    # GeoZarr: the azimuthal equidistant CRS has no EPSG code, so WKT2 / PROJJSON only
    assert "proj:code" not in ptrm.attrs
    assert CRS(ptrm.attrs["proj:projjson"]) == CRS(ptrm.attrs["proj:wkt2"])
    assert CRS(ptrm.attrs["proj:wkt2"]).equals(CRS(eager.rio.crs.to_wkt()))
    assert ptrm.attrs["spatial:transform"] == list(eager.rio.transform())[:6]
    params = ds.attrs["ptrmgeo:params"]
    assert params["inputs"] == [str(dems / KANG)] and params["model"] == "paper-eq1"
    assert ds.attrs["ptrmgeo:version"]
    # a run killed before its last region: drop that region's marker and chunk, rerun
    marker = out / "_ptrmgeo" / "regions_done" / "c"
    last = max(marker.iterdir(), key=lambda p: int(p.name))
    last.unlink()
    shutil.rmtree(out / "ptrm" / "c" / last.name, ignore_errors=True)
    meta = json.loads((out / "zarr.json").read_text())
    assert main(args) == 0
    again = xr.open_zarr(out)["ptrm"].values
    np.testing.assert_array_equal(again, eager.values)
    assert json.loads((out / "zarr.json").read_text())["attributes"] == meta["attributes"]
    # other parameters on the same store are refused, naming them
    assert main([*args, "--step", "20km"]) != 0


def _sea_dem():
    """60 x 60 km at 200 m: sea (-5 m) on the west, a -3 m pit inland, hills elsewhere."""
    n = 300
    y, x = np.mgrid[0:n, 0:n]
    z = 200 + 80 * np.sin(x / 9.0) * np.cos(y / 7.0) + 0.5 * x
    z[:, :60] = -5.0
    z[140:160, 200:220] = -3.0
    return dem_from_array(z.astype(np.float32), transform=(500000.0, 4200000.0, 200.0),
                          crs="EPSG:32633")


def test_sea_connected_to_the_edge_is_masked_inland_pit_is_not():
    dem = _sea_dem()
    masked = map_dem(dem, window=20, step=10).compute()
    kept = map_dem(dem, window=20, step=10, keep_sea=True).compute()
    assert np.isnan(masked.values[:, :5]).all()  # open sea: no valid windows
    assert np.isfinite(kept.values[1:-1, 1:5]).all()  # kept: sea is 'flat' terrain
    assert np.isfinite(masked.values[14:16, 20:22]).all()  # the pit stays land
    assert "connected to the edge" in masked.attrs["sea"]


def test_window_larger_than_the_extent_says_so(dems):
    with pytest.raises(ParameterError, match="larger than the extent"):
        map_dem(str(dems / KANG), window="500km", step="10km")


def test_crs_that_cannot_represent_the_extent_says_so(dems):
    with pytest.raises(ParameterError, match="cannot represent the extent"):
        map_dem(str(dems / KANG), crs="EPSG:32601")  # UTM zone 1, 95 degrees away
    with pytest.raises(ParameterError, match="geographic"):
        map_dem(str(dems / KANG), crs="EPSG:4326")
    m = map_dem(str(dems / KANG), crs="EPSG:32645", window="40km", step="20km", keep_sea=True)
    assert m.rio.crs.to_epsg() == 32645 and "--crs EPSG:32645" in m.attrs["projection"]


def test_mosaic_across_the_antimeridian_is_one_clear_message():
    z = np.ones((10, 3600), np.float32)  # 0.1 degree cells from -180 to 180
    dem = dem_from_array(z, transform=(-180.0, 60.0, 0.1), crs="EPSG:4326")
    with pytest.raises(InputError, match="antimeridian"):
        map_dem(dem)


def test_real_topobathy_sea_is_masked_from_the_file_overview(dems):
    path = str(dems / "merc_topobathy_salish_sea.tif")  # Web Mercator, sea below 0 m
    masked = map_dem(path, window="40km", step="10km")
    kept = map_dem(path, window="40km", step="10km", keep_sea=True)
    n_masked, n_kept = (int(np.isfinite(m.values).sum()) for m in (masked, kept))
    assert 0.3 * n_kept < n_masked < 0.8 * n_kept
    assert "connected to the edge" in masked.attrs["sea"]


def test_extent_beyond_85_degrees_is_mapped_and_a_polar_crs_accepted():
    """84-90 N: the centred azimuthal equidistant is true to 0.1 %; a polar stereographic
    --crs passes the round-trip check although longitudes are undefined at the pole."""
    y, x = np.mgrid[0:120, 0:600]
    z = (500 + 300 * np.sin(x / 17.0) * np.cos(y / 13.0)).astype(np.float32)
    dem = dem_from_array(z, transform=(0.0, 90.0, 0.05), crs="EPSG:4326")  # 0-30 E
    kw = {"window": 10, "step": 5, "target_res": 5000.0, "keep_sea": True,
          "model": "paper-eq1"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cells far coarser than the model's 200 m
        m = map_dem(dem, **kw)
        polar = map_dem(dem, crs="EPSG:3413", **kw)
    assert "azimuthal equidistant at 86.97" in m.attrs["projection"]
    assert m.attrs["scale_error_max"] < 1e-3 and np.isfinite(m.values).sum() > 10
    assert polar.rio.crs.to_epsg() == 3413 and polar.attrs["scale_error_max"] < 0.05
    with pytest.raises(ParameterError, match="cannot represent the extent"):
        map_dem(dem, crs="EPSG:3857", **kw)  # Web Mercator: infinite at the pole
