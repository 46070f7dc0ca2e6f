"""write_geotiff: oracle encodings, colours/categories, COG, parallel writes, atomicity."""

from __future__ import annotations

import json
import shutil
import subprocess

import dask.array as dsa
import numpy as np
import pytest
import rasterio
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import GRASS_NAMES, colormap
from ptrmgeo.io.dem import dem_from_array, open_dem
from ptrmgeo.io.write import output_paths, write_geotiff

LUX = "srtm30s_luxembourg.tif"  # 95 x 90, EPSG:4326


def _like(dem: xr.DataArray, values, name: str) -> xr.DataArray:
    return xr.DataArray(values, coords=dem.coords, dims=dem.dims, name=name)


def _fake_outputs(dem: xr.DataArray) -> xr.Dataset:
    """Plausible forms / ternary / intensity rasters on ``dem``'s grid (NULL where dem is)."""
    z = dem.data
    valid = ~np.isnan(z) if isinstance(z, np.ndarray) else ~dsa.isnan(z)
    zi = (np.nan_to_num(z) if isinstance(z, np.ndarray) else dsa.nan_to_num(z)).astype(np.int64)
    forms = ((zi % 10) + 1).astype(np.uint8) * valid
    tern = (zi % 6561).astype(np.float64)
    tern = np.where(valid, tern, np.nan) if isinstance(z, np.ndarray) else dsa.where(valid, tern,
                                                                                    np.nan)
    return xr.Dataset({"forms": _like(dem, forms, "forms"),
                       "ternary": _like(dem, tern, "ternary"),
                       "intensity": _like(dem, z / 1000.0, "intensity")})


def _read(path):
    with rasterio.open(path) as src:
        return src.read(1), src.profile, src.tags(1), src


def test_forms_dataarray_encoding_and_colours(dems, tmp_path):
    dem = open_dem(dems / LUX)
    forms = _fake_outputs(dem)["forms"]
    out = tmp_path / "forms.tif"
    assert write_geotiff(forms, out) == [out]
    values, prof, tags, src = _read(out)
    assert prof["dtype"] == "uint8" and prof["nodata"] == 0
    assert prof["compress"] == "deflate" and prof["tiled"] and prof["blockxsize"] == 256
    assert src.crs == dem.rio.crs and src.transform == dem.rio.transform()
    np.testing.assert_array_equal(values, forms.values)
    with rasterio.open(out) as s:
        cmap = s.colormap(1)
    for code, rgba in colormap().items():
        assert cmap[code] == rgba
    assert tags["output"] == "forms" and tags["CATEGORY_9"] == "valley"


@pytest.mark.skipif(shutil.which("gdalinfo") is None, reason="gdalinfo not installed")
def test_forms_category_names_seen_by_gdal(dems, tmp_path):
    forms = _fake_outputs(open_dem(dems / LUX))["forms"]
    write_geotiff(forms, tmp_path / "f.tif", cog=True)
    info = json.loads(subprocess.run(["gdalinfo", "-json", str(tmp_path / "f.tif")],
                                     capture_output=True, text=True, check=True).stdout)
    band = info["bands"][0]
    assert band["categories"] == ["", *GRASS_NAMES]
    assert band["colorInterpretation"] == "Palette" and band["noDataValue"] == 0


def test_naming_rule(tmp_path, dems):
    ds = _fake_outputs(open_dem(dems / LUX))
    assert output_paths(ds, tmp_path / "r.tif") == {
        "forms": tmp_path / "r.forms.tif", "ternary": tmp_path / "r.ternary.tif",
        "intensity": tmp_path / "r.intensity.tif"}
    assert output_paths(ds[["forms"]], tmp_path / "r.tif") == {"forms": tmp_path / "r.tif"}
    assert output_paths(ds[["ternary"]], tmp_path / "r.TIFF") == {
        "ternary": tmp_path / "r.ternary.tif"}
    assert output_paths(ds["ternary"], tmp_path / "t.tif") == {"ternary": tmp_path / "t.tif"}
    written = write_geotiff(ds, tmp_path / "r.tif")
    assert [p.name for p in written] == ["r.forms.tif", "r.ternary.tif", "r.intensity.tif"]
    assert not (tmp_path / "r.tif").exists()


def test_dataset_encodings(tmp_path, dems):
    dem = open_dem(dems / LUX)
    ds = _fake_outputs(dem)
    paths = write_geotiff(ds, tmp_path / "r.tif")
    got = {p.name.split(".")[1]: _read(p) for p in paths}
    t_vals, t_prof, _, _ = got["ternary"]
    assert t_prof["dtype"] == "uint16" and t_prof["nodata"] == 65535
    nan = np.isnan(ds["ternary"].values)
    assert nan.any()  # the Luxembourg DEM has nodata cells
    np.testing.assert_array_equal(t_vals == 65535, nan)
    np.testing.assert_array_equal(t_vals[~nan], ds["ternary"].values[~nan])
    i_vals, i_prof, _, _ = got["intensity"]
    assert i_prof["dtype"] == "float32" and np.isnan(i_prof["nodata"])
    np.testing.assert_array_equal(i_vals, ds["intensity"].values.astype(np.float32))
    assert (tmp_path / "r.forms.tif.aux.xml").exists()
    assert not (tmp_path / "r.ternary.tif.aux.xml").exists()


@pytest.mark.grass
def test_same_encoding_as_grass_oracle(dems, tmp_path, grass_oracle):
    """Oracle results written by write_geotiff read back identical, with the same profile."""
    names = ("forms", "ternary", "intensity")
    ref = grass_oracle(dems / LUX, tmp_path / "oracle", "search=3", outputs=names)
    dem = open_dem(dems / LUX)
    ds = xr.Dataset({n: _like(dem, ref[n], n) for n in names})
    paths = write_geotiff(ds, tmp_path / "ours.tif")
    for name, path in zip(names, paths, strict=True):
        ours, prof, _, _ = _read(path)
        theirs, oprof, _, _ = _read(tmp_path / "oracle" / f"{name}.tif")
        np.testing.assert_array_equal(ours, theirs)
        for key in ("dtype", "width", "height", "crs", "compress"):
            assert prof[key] == oprof[key], key
        # GRASS's region arithmetic changes the last digits of the cell size
        assert prof["transform"].almost_equals(oprof["transform"], precision=1e-12)
        assert (prof["nodata"] == oprof["nodata"]) or (np.isnan(prof["nodata"])
                                                        and np.isnan(oprof["nodata"]))


def test_float_forms_with_nan_become_zero(tmp_path):
    vals = np.array([[1.0, np.nan], [10.0, 3.0]])
    da = dem_from_array(vals, transform=(0, 2, 1), crs="EPSG:32633").rename("forms")
    write_geotiff(da, tmp_path / "f.tif")
    got, prof, _, _ = _read(tmp_path / "f.tif")
    assert got.tolist() == [[1, 0], [10, 3]] and prof["dtype"] == "uint8"


def test_no_crs_grid_kept(dems, tmp_path):
    dem = open_dem(dems / "r_volcano_maungawhau.tif")
    write_geotiff(dem, tmp_path / "v.tif")  # a DEM (float32) is written as Float32
    got, prof, _, src = _read(tmp_path / "v.tif")
    assert prof["dtype"] == "float32" and src.crs is None
    assert src.transform == dem.rio.transform()
    np.testing.assert_array_equal(got, dem.values)


def test_dask_write_equals_numpy_write_and_cog(dems, tmp_path):
    dem = open_dem(dems / "srtm30m_bigtujunga_utm11.tif")  # 643 x 1197: 512 tiles
    ref = _fake_outputs(dem)
    lazy = _fake_outputs(dem.chunk({"y": 200, "x": 333}))
    assert lazy["forms"].chunks is not None
    write_geotiff(ref, tmp_path / "np.tif")
    write_geotiff(lazy, tmp_path / "dk.tif", cog=True)
    for name in ("forms", "ternary", "intensity"):
        a, pa, _, _ = _read(tmp_path / f"np.{name}.tif")
        b, pb, _, _ = _read(tmp_path / f"dk.{name}.tif")
        np.testing.assert_array_equal(a, b)
        assert pa["blockxsize"] == pb["blockxsize"] == 512
        with rasterio.open(tmp_path / f"dk.{name}.tif") as s:
            assert s.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
            assert s.overviews(1)[0] == 2
            assert s.nodata == pa["nodata"] or (np.isnan(s.nodata) and np.isnan(pa["nodata"]))
    with rasterio.open(tmp_path / "dk.forms.tif") as s:
        assert s.colormap(1)[3] == colormap()[3]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cy=st.integers(20, 95), cx=st.integers(20, 90))
def test_any_chunking_same_file_values(tmp_path_factory, cy, cx):
    rng = np.random.default_rng(cy * 1000 + cx)
    vals = rng.integers(0, 11, size=(95, 90)).astype(np.uint8)
    da = dem_from_array(vals, transform=(0, 95, 1), crs="EPSG:32633").astype(np.uint8)
    da = da.rename("forms").chunk({"y": cy, "x": cx})
    out = tmp_path_factory.mktemp("chunks") / "f.tif"
    write_geotiff(da, out)
    np.testing.assert_array_equal(_read(out)[0], vals)


def test_failed_write_leaves_old_file_and_no_temp(tmp_path, dems):
    dem = open_dem(dems / LUX)
    out = tmp_path / "f.tif"
    good = _fake_outputs(dem)["forms"]
    write_geotiff(good, out)
    before = out.read_bytes()

    def boom(block, block_info=None):
        if block_info and block_info[None]["chunk-location"] == (1, 1):
            raise RuntimeError("worker died")
        return block

    bad = good.chunk(48).copy(data=good.chunk(48).data.map_blocks(boom, dtype=np.uint8))
    with pytest.raises(RuntimeError, match="worker died"):
        write_geotiff(bad, out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.tif", "f.tif.aux.xml"]


def test_stale_sidecar_removed_and_bad_targets(tmp_path, dems):
    dem = open_dem(dems / LUX)
    out = tmp_path / "x.tif"
    write_geotiff(_fake_outputs(dem)["forms"], out)
    assert (tmp_path / "x.tif.aux.xml").exists()
    write_geotiff(dem, out)  # now a float raster under the same name: no category names
    assert not (tmp_path / "x.tif.aux.xml").exists()
    with pytest.raises(InputError, match="does not exist"):
        write_geotiff(dem, tmp_path / "missing" / "x.tif")
    with pytest.raises(InputError, match="is a directory"):
        write_geotiff(dem, tmp_path)
    with pytest.raises(ParameterError, match="no variables"):
        write_geotiff(xr.Dataset(), out)


def test_write_under_distributed_client(tmp_path):
    distributed = pytest.importorskip("distributed")
    vals = np.random.default_rng(1).integers(1, 11, size=(700, 600)).astype(np.uint8)
    da = dem_from_array(vals, transform=(0, 700, 1), crs="EPSG:32633").astype(np.uint8)
    da = da.rename("forms").chunk(250)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=":0"):
        write_geotiff(da, tmp_path / "d.tif", cog=True)
    got, prof, _, _ = _read(tmp_path / "d.tif")
    np.testing.assert_array_equal(got, vals)
    assert prof["blockxsize"] == 512 and prof["nodata"] == 0
