"""ptrmgeo.geo.cell_size_m: metres per cell on lat-lon, projected, distorted and bare grids."""

from __future__ import annotations

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from pyproj import Geod, Transformer

from ptrmgeo.geo import CellSize, cell_size_m, metres_per_degree


def grid(crs: str | None, x0: float, y0: float, res_x: float, res_y: float,
         n: int = 11) -> xr.DataArray:
    x = x0 + res_x * (np.arange(n) + 0.5)
    y = y0 - res_y * (np.arange(n) + 0.5)
    da = xr.DataArray(np.zeros((n, n), np.float32), dims=("y", "x"), coords={"y": y, "x": x})
    return da.rio.write_crs(crs) if crs else da


@pytest.mark.parametrize("lat", [0.0, 27.5, 49.5, 70.0])
def test_latlon_cells_match_the_geodesic_length(lat):
    res = 3 / 3600
    dem = grid("EPSG:4326", 10.0, lat + 5.5 * res, res, res)
    got = cell_size_m(dem)
    g = Geod(ellps="WGS84")
    centre = float(dem.y[5])
    ew = g.inv(10.0, centre, 10.0 + res, centre)[2]
    ns = g.inv(10.0, centre - res / 2, 10.0, centre + res / 2)[2]
    assert isinstance(got, CellSize)
    assert got.x == pytest.approx(ew, abs=1e-3) and got.y == pytest.approx(ns, abs=1e-3)


def test_projected_cells_are_map_units_times_the_unit():
    assert cell_size_m(grid("EPSG:32611", 4e5, 3.8e6, 30.0, 30.0)) == CellSize(30.0, 30.0)
    # California zone 3 in US survey feet: 100 ft = 30.48006 m
    feet = cell_size_m(grid("EPSG:2227", 6e6, 2e6, 100.0, 100.0))
    assert feet.x == pytest.approx(100 * 1200 / 3937) and feet.y == pytest.approx(feet.x)


def test_web_mercator_cells_are_true_ground_size():
    # ~49 N: a 3710 m Mercator cell is ~2434 m on the ground (scale 1/cos(lat))
    y0 = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True).transform(-124, 49)[1]
    dem = grid("EPSG:3857", -1.38e7, y0, 3710.0, 3710.0)
    lat = Transformer.from_crs("EPSG:3857", "EPSG:4326", always_xy=True).transform(
        float(dem.x[5]), float(dem.y[5]))[1]
    got = cell_size_m(dem)
    # Mercator's scale is k = 1/cos(lat) on the sphere; the ellipsoid changes it by < 0.5 %
    assert got.x == pytest.approx(3710.0 * np.cos(np.radians(lat)), rel=5e-3)
    assert got.y == pytest.approx(got.x, rel=1e-3)


def test_grids_without_crs_or_coordinates():
    assert cell_size_m(grid(None, 0.0, 0.0, 10.0, 5.0)) == CellSize(10.0, 5.0)
    assert cell_size_m(xr.DataArray(np.zeros((3, 3)), dims=("a", "b"))) == CellSize(1.0, 1.0)


def test_metres_per_degree_sphere_and_ellipsoid():
    sphere = metres_per_degree(60.0, a=6_371_008.8, inverse_flattening=0.0)
    assert sphere.y == pytest.approx(6_371_008.8 * np.pi / 180)
    assert sphere.x == pytest.approx(sphere.y / 2)
    wgs = metres_per_degree(0.0)
    assert wgs.x == pytest.approx(111_319.49, abs=0.01)  # equatorial radius * pi / 180


def test_prepare_and_erosion_read_their_cell_sizes_from_geo():
    """One definition: prepare_dem's guard/note and the erosion check use geo.cell_size_m."""
    from pathlib import Path

    import ptrmgeo
    from ptrmgeo.ptrm import prepare
    from ptrmgeo.synth._dem import cell_size

    path = Path(__file__).parents[1] / "catalogs/dems/srtm3_N27E088_kangchenjunga.tif"
    dem = ptrmgeo.open_dem(str(path))
    size = cell_size_m(dem)
    note = prepare.prepare_dem(dem).attrs["ptrm_prepare"]
    assert f"resampled {size.x:.4g} x {size.y:.4g} m -> 200 m" in note
    # erosion: UTM metres as they are, a feet CRS in metres, lat-lon refused
    assert cell_size(grid("EPSG:32611", 4e5, 3.8e6, 30.0, 30.0)) == 30.0
    assert cell_size(grid("EPSG:2227", 6e6, 2e6, 100.0, 100.0)) == pytest.approx(
        100 * 1200 / 3937)
    with pytest.raises(ptrmgeo.errors.InputError, match="projected"):
        cell_size(dem)
