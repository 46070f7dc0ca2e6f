"""The geomorphons and explain commands, end to end."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio

from ptrmgeo.cli import main
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem

DEM = "srtm3_jacksboro_fault_tennessee.tif"


def test_forms_geotiff_matches_the_oracle_encoding(dems, tmp_path, capsys):
    out = tmp_path / "forms.tif"
    assert main(["geomorphons", str(dems / DEM), str(out), "--search", "5"]) == 0
    assert "Mcells/s" in capsys.readouterr().out
    ref = geomorphons(open_dem(dems / DEM), search=5).values
    with rasterio.open(out) as f, rasterio.open(dems / DEM) as src:
        assert f.dtypes[0] == "uint8" and f.nodata == 0
        assert f.crs == src.crs and f.transform == src.transform
        np.testing.assert_array_equal(f.read(1), ref)


@pytest.mark.grass
def test_cli_file_equals_grass_file(dems, tmp_path, grass_oracle):
    out = tmp_path / "ours.tif"
    assert main(["geomorphons", str(dems / DEM), str(out), "--search", "8",
                 "--comparison", "anglev2"]) == 0
    ref = grass_oracle(dems / DEM, tmp_path / "g", "search=8", "comparison=anglev2")["forms"]
    with rasterio.open(out) as f:
        np.testing.assert_array_equal(f.read(1), ref)


def test_several_outputs_and_zarr(dems, tmp_path):
    tif = tmp_path / "o.tif"
    assert main(["geomorphons", str(dems / DEM), str(tif), "--outputs",
                 "forms,ternary,intensity", "--search", "4"]) == 0
    assert (tmp_path / "o.forms.tif").exists() and (tmp_path / "o.intensity.tif").exists()
    store = tmp_path / "o.zarr"
    assert main(["geomorphons", str(dems / DEM), str(store), "--outputs", "forms,ternary",
                 "--search", "4", "--chunks", "128,160", "--cluster", "none",
                 "--no-progress"]) == 0
    from ptrmgeo.io.zarr_store import open_result

    ds = open_result(store)
    with rasterio.open(tmp_path / "o.forms.tif") as f:
        np.testing.assert_array_equal(ds["forms"].values, f.read(1))
    # default chunks: wide dask blocks, Zarr chunks of at most 1024 x 1024 (one, here)
    default = tmp_path / "d.zarr"
    assert main(["geomorphons", str(dems / DEM), str(default), "--search", "4",
                 "--cluster", "none", "--no-progress"]) == 0
    got = open_result(default)["forms"]
    assert got.encoding["chunks"] == tuple(min(1024, n) for n in got.shape)
    np.testing.assert_array_equal(got.values, ds["forms"].values)
    # a rerun with other parameters is refused without --overwrite
    assert main(["geomorphons", str(dems / DEM), str(store), "--outputs", "forms,ternary",
                 "--search", "6", "--cluster", "none", "--no-progress"]) == 2


def test_existing_geotiff_needs_overwrite(dems, tmp_path):
    out = tmp_path / "f.tif"
    assert main(["geomorphons", str(dems / DEM), str(out)]) == 0
    assert main(["geomorphons", str(dems / DEM), str(out)]) == 2
    assert main(["geomorphons", str(dems / DEM), str(out), "--overwrite"]) == 0


def test_explain_agrees_with_the_forms_raster(dems, capsys):
    forms = geomorphons(open_dem(dems / DEM), search=6).values
    row, col = 120, 200
    assert main(["explain", str(dems / DEM), str(row), str(col), "--search", "6"]) == 0
    text = capsys.readouterr().out
    from ptrmgeo.forms import BY_CODE

    assert f"form {forms[row, col]} ({BY_CODE[int(forms[row, col])].name})" in text
    for d in ("NE", "N", "NW", "W", "SW", "S", "SE", "E"):
        assert f"\n{d:<4}" in text


def test_explain_digits_give_the_form(dems):
    from ptrmgeo.forms import FORM_TABLE
    from ptrmgeo.geomorphon.explain import explain

    dem = open_dem(dems / DEM)
    for row, col in [(50, 60), (200, 300), (300, 100)]:
        rep = explain(dem, row, col, search=7, flat=0.5)
        plus = sum(r.digit == 1 for r in rep.rays)
        minus = sum(r.digit == -1 for r in rep.rays)
        assert FORM_TABLE[minus, plus] == rep.form
