"""Wide extents mapped in zones of longitude (ptrmgeo.pipeline.zones, map --zones)."""

from __future__ import annotations

import logging
import warnings

import numpy as np
import xarray as xr
from pyproj import Transformer

from ptrmgeo.cli import main
from ptrmgeo.io.dem import dem_from_array
from ptrmgeo.pipeline.zones import zone_bounds, zone_count

ARGS = ["--window", "100km", "--step", "50km", "--target-res", "5000", "--keep-sea",
        "--model", "paper-eq1", "--cluster", "none", "--no-progress"]


def _wide_dem(tmp_path):
    """60 x 10 degrees (30 W - 30 E, 40 - 50 N) of 0.05-degree cells with relief."""
    y, x = np.mgrid[0:200, 0:1200]
    z = 800 + 400 * np.sin(x / 7.0) * np.cos(y / 5.0) + 100 * np.sin(x / 2.3 + y / 3.1)
    dem = dem_from_array(z.astype(np.float32), transform=(-30.0, 50.0, 0.05), crs="EPSG:4326")
    path = tmp_path / "wide.tif"
    dem.rio.to_raster(path)
    return dem, path


def test_wide_mosaic_is_mapped_in_zones_within_the_scale_bound(tmp_path, caplog):
    dem, path = _wide_dem(tmp_path)
    assert [b - a for a, b in zone_bounds(dem, 2)] == [600, 600]
    assert zone_count(dem) == 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 5 km cells: far from the model's 200 m
        with caplog.at_level(logging.WARNING):
            assert main(["-q", "map", str(path), str(tmp_path / "one.zarr"), *ARGS]) == 0
        assert "--zones auto" in caplog.text  # one projection: 2.6 % at the edges
        out = tmp_path / "z.zarr"
        assert main(["-q", "map", str(path), str(out), *ARGS, "--zones", "auto"]) == 0
    one = xr.open_zarr(tmp_path / "one.zarr")["ptrm"]
    assert one.attrs["scale_error_max"] > 0.02
    merged = xr.open_zarr(out)["ptrm"].load()
    assert merged.rio.crs.to_epsg() == 4326 and "2 zones" in merged.attrs["projection"]
    assert merged.attrs["scale_error_max"] <= 0.02
    assert np.isfinite(merged.values).mean() > 0.7
    # each merged cell is its zone's nearest window: check at each zone's centre
    for k, lon in enumerate((-15.0, 15.0)):
        zone = xr.open_zarr(tmp_path / "z.zarr.zones" / f"zone{k}.zarr")["ptrm"].load()
        assert zone.attrs["scale_error_max"] <= 0.02
        got = float(merged.sel(x=lon, y=45.0, method="nearest"))
        cell_lon = float(merged.x.sel(x=lon, method="nearest"))
        cell_lat = float(merged.y.sel(y=45.0, method="nearest"))
        x, y = Transformer.from_crs("EPSG:4326", zone.rio.crs, always_xy=True).transform(
            cell_lon, cell_lat)
        row, col = (int(np.floor(v)) for v in (~zone.rio.transform() * (x, y))[::-1])
        assert np.isfinite(got) and got == float(zone.values[row, col])
    # a rerun resumes every zone store and gives the same map
    assert main(["-q", "map", str(path), str(out), *ARGS, "--zones", "auto"]) == 0
    np.testing.assert_array_equal(xr.open_zarr(out)["ptrm"].values, merged.values)


def test_zones_refuse_a_crs(tmp_path):
    _, path = _wide_dem(tmp_path)
    assert main(["-q", "map", str(path), str(tmp_path / "z.zarr"), *ARGS, "--zones", "2",
                 "--crs", "EPSG:3035"]) != 0
    assert not (tmp_path / "z.zarr.zones").exists()
