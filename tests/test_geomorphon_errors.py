"""Bad input and bad parameters end in one clear message, never a numba/GDAL traceback."""

from __future__ import annotations

import numpy as np
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError, PtrmgeoError
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import dem_from_array, open_dem


@pytest.fixture
def small():
    rng = np.random.default_rng(1)
    z = rng.normal(size=(30, 30)).cumsum(0).cumsum(1).astype(np.float32)
    dem = dem_from_array(z, transform=(0.0, 900.0, 30.0), crs="EPSG:32633", source="small.tif")
    return dem


@pytest.mark.parametrize("kw,needle", [
    (dict(search=3, skip=3), "skip"),
    (dict(search=0), "search"),
    (dict(flat=0.0), "flat"),
    (dict(flat=-1.0), "flat"),
    (dict(dist=-2.0), "dist"),
    (dict(comparison="anglev3"), "comparison"),
    (dict(search=2.5), "integer"),
    (dict(outputs=("forms", "curvature")), "curvature"),
    (dict(units="feet"), "units"),
    (dict(search=10, units="meters"), "smaller than one cell"),
])
def test_bad_parameters(small, kw, needle):
    with pytest.raises(ParameterError, match=needle):
        geomorphons(small, **kw)


def test_raster_smaller_than_search_window(small):
    with pytest.raises(InputError, match=r"small\.tif: 30 rows is too small.*32 rows"):
        geomorphons(small, search=15)


def test_all_nodata():
    dem = dem_from_array(np.full((20, 20), np.nan, np.float32), transform=(0.0, 20.0, 1.0),
                         crs="EPSG:32633", source="void.tif")
    with pytest.raises(InputError, match="void.tif: every cell is nodata"):
        geomorphons(dem)


def test_meters_mode_needs_a_crs():
    z = np.arange(400, dtype=np.float32).reshape(20, 20)
    dem = dem_from_array(z, transform=(0.0, 20.0, 1.0), crs=None, source="nocrs.tif")
    with pytest.raises(InputError, match="nocrs.tif: has no CRS"):
        geomorphons(dem, search=5, units="meters")
    # in cells mode a grid without CRS is taken as metres, like a GRASS XY location
    assert geomorphons(dem, search=3).shape == (20, 20)


def test_corrupt_file_via_cli(tmp_path, capsys):
    bad = tmp_path / "broken.tif"
    bad.write_bytes(b"II*\x00" + bytes(range(200)))
    assert main(["geomorphons", str(bad), str(tmp_path / "out.tif")]) == 2
    err = capsys.readouterr().err
    assert "broken.tif" in err and "Traceback" not in err
    assert err.startswith("ptrmgeo: error:")


def test_missing_file_via_cli(tmp_path, capsys):
    assert main(["explain", str(tmp_path / "nope.tif"), "1", "1"]) == 2
    assert "nope.tif" in capsys.readouterr().err


def test_skip_not_below_search_via_cli(dems, tmp_path, capsys):
    rc = main(["geomorphons", str(dems / "r_volcano_maungawhau.tif"), str(tmp_path / "o.tif"),
               "--search", "3", "--skip", "5"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "r_volcano_maungawhau.tif" in err and "skip" in err


def test_errors_share_one_type():
    assert issubclass(InputError, PtrmgeoError) and issubclass(ParameterError, PtrmgeoError)


def test_south_up_raster_is_refused(small):
    flipped = small.isel(y=slice(None, None, -1))
    with pytest.raises(InputError, match="south-up"):
        geomorphons(flipped)


def test_open_dem_then_geomorphons_on_hgt_with_voids(dems):
    dem = open_dem(dems / "N42E001.hgt", chunks=(400, 601))
    forms = geomorphons(dem.isel(y=slice(0, 200), x=slice(0, 300)), search=3).values
    voids = np.isnan(dem.isel(y=slice(0, 200), x=slice(0, 300)).values)
    assert voids.any()
    assert (forms[voids] == 0).all()  # voids are NULL
    assert ((forms >= 1) & (forms <= 10)).sum() > 0.9 * forms.size
