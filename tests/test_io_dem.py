"""open_dem / dem_from_array: the DEM contract on real files, tiles and broken inputs."""

from __future__ import annotations

import logging
import os
import shutil
import zipfile

import dask.array as dsa
import numpy as np
import pytest
import rasterio
from affine import Affine
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rasterio.transform import from_origin

import ptrmgeo
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.io import dem as demmod
from ptrmgeo.io.dem import dem_from_array, open_dem

JACKSBORO = "srtm3_jacksboro_fault_tennessee.tif"  # int16, 344 x 403, no nodata, EPSG:4326


@pytest.fixture(autouse=True)
def _vrt_cache(tmp_path_factory, monkeypatch):
    """Mosaic VRTs go to a temp cache, not the user's ~/.cache."""
    monkeypatch.setenv("PTRMGEO_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _raw(path, band=1):
    with rasterio.open(path) as src:
        return src.read(band), src.nodata, src.transform, src.crs


def _write(path, arr, transform, crs="EPSG:4326", nodata=None, **kw):
    profile = dict(driver="GTiff", width=arr.shape[-1], height=arr.shape[-2],
                   count=1 if arr.ndim == 2 else arr.shape[0], dtype=arr.dtype, crs=crs,
                   transform=transform, nodata=nodata, **kw)
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(arr, 1) if arr.ndim == 2 else dst.write(arr)
    return path


def _check_contract(da):
    assert da.name == "elevation"
    assert da.dims == ("y", "x")
    assert da.dtype == np.float32
    assert np.all(np.diff(da.y.values) < 0)
    assert "_FillValue" not in da.attrs and "_FillValue" not in da.encoding
    assert da.rio.nodata is None and da.rio.encoded_nodata is None


# --------------------------------------------------------------------------- single files


def test_geotiff_numpy_contract(dems):
    path = dems / "hydrosheds3_dfw_texas.tif"
    raw, nodata, transform, crs = _raw(path)
    da = open_dem(path)
    _check_contract(da)
    assert isinstance(da.data, np.ndarray)
    assert da.rio.crs == crs and da.rio.transform() == transform
    assert da.attrs["source"] == str(path)
    assert da.attrs["source_dtype"] == "int16" and da.attrs["source_nodata"] == nodata
    assert da.attrs["crs_missing"] is False
    np.testing.assert_array_equal(np.isnan(da.values), raw == nodata)
    np.testing.assert_array_equal(da.values[raw != nodata], raw[raw != nodata].astype(np.float32))
    # cell centres
    assert da.x.values[0] == pytest.approx(transform.c + transform.a / 2)
    assert da.y.values[0] == pytest.approx(transform.f + transform.e / 2)


def test_float_nodata_and_public_name(dems):
    path = dems / "merit30s_rhine_basin.tif"  # float32, nodata -9999
    raw, nodata, _, _ = _raw(path)
    da = ptrmgeo.open_dem(str(path))
    assert int(np.isnan(da.values).sum()) == int((raw == nodata).sum()) > 0
    assert np.nanmin(da.values) > -9999


def test_auto_chunks_lazy_and_block_aligned(dems, monkeypatch):
    path = dems / "srtm30m_bigtujunga_utm11.tif"  # 643 x 1197, 256 x 256 blocks
    monkeypatch.setattr(demmod, "AUTO_CHUNK_CELLS", 4 * 256 * 256)
    da = open_dem(path, chunks="auto")
    _check_contract(da)
    assert isinstance(da.data, dsa.Array)
    for sizes in da.chunks:
        assert all(c % 256 == 0 for c in sizes[:-1]) and sizes[0] == 512
    eager = open_dem(path)
    np.testing.assert_array_equal(da.values, eager.values)
    assert da.attrs == eager.attrs


@pytest.mark.parametrize("chunks,expect", [(100, ((100,) * 3 + (44,), (100,) * 4 + (3,))),
                                           ((200, -1), ((200, 144), (403,))),
                                           ({"x": 250}, ((344,), (250, 153)))])
def test_explicit_chunks(dems, chunks, expect):
    da = open_dem(dems / JACKSBORO, chunks=chunks)
    assert da.chunks == expect


@pytest.mark.parametrize("bad", [0, "big", (1, 2, 3), {"band": 1}, True])
def test_bad_chunks(dems, bad):
    with pytest.raises(ParameterError, match="chunks"):
        open_dem(dems / JACKSBORO, chunks=bad)


def test_hgt_and_hgt_zip(dems):
    hgt = open_dem(dems / "N42E001.hgt")
    _check_contract(hgt)
    assert hgt.shape == (1201, 1201)
    assert hgt.rio.crs.to_epsg() == 4326
    t = hgt.rio.transform()
    assert t.c == pytest.approx(1 - 0.5 / 1200) and t.f == pytest.approx(43 + 0.5 / 1200)
    assert int(np.isnan(hgt.values).sum()) == 7652  # the tile's SRTM voids (-32768)
    assert hgt.attrs["source_nodata"] == -32768
    z = open_dem(dems / "N49E011.hgt.zip", chunks="auto")
    assert isinstance(z.data, dsa.Array) and z.shape == (1201, 1201)
    assert z.rio.transform().c == pytest.approx(11 - 0.5 / 1200)
    assert float(z.max()) > 300


def test_hgt_1_arcsec_told_apart_by_size(tmp_path, rng):
    arr = rng.integers(0, 3000, size=(3601, 3601)).astype(">i2")
    path = tmp_path / "S10W020.hgt"
    path.write_bytes(arr.tobytes())
    da = open_dem(path, chunks="auto")
    assert da.shape == (3601, 3601)
    assert da.rio.resolution()[0] == pytest.approx(1 / 3600)
    assert da.rio.transform().c == pytest.approx(-20 - 0.5 / 3600)
    assert da[0, :5].values.tolist() == arr[0, :5].astype(float).tolist()


def test_hgt_wrong_size(tmp_path, dems):
    bad = tmp_path / "N00E000.hgt"
    bad.write_bytes(b"\0" * 1000)
    with pytest.raises(InputError, match=r"N00E000.hgt.*neither"):
        open_dem(bad)
    zipped = tmp_path / "N00E000.hgt.zip"
    with zipfile.ZipFile(zipped, "w") as zf:
        zf.writestr("N00E000.hgt", b"\0" * 1000)
    with pytest.raises(InputError, match="neither"):
        open_dem(zipped)
    notzip = tmp_path / "N01E000.hgt.zip"
    notzip.write_bytes(b"garbage")
    with pytest.raises(InputError, match="zip"):
        open_dem(notzip)


def test_vrt_file(dems, tmp_path):
    src = dems / JACKSBORO
    vrt = tmp_path / "one.vrt"
    with rasterio.open(src) as s:
        gt = ", ".join(map(repr, s.transform.to_gdal()))
        xml = (f'<VRTDataset rasterXSize="{s.width}" rasterYSize="{s.height}">'
               f"<SRS>{s.crs.to_wkt()}</SRS><GeoTransform>{gt}"
               '</GeoTransform><VRTRasterBand dataType="Int16" band="1"><SimpleSource>'
               f'<SourceFilename relativeToVRT="0">{src}</SourceFilename><SourceBand>1</SourceBand>'
               "</SimpleSource></VRTRasterBand></VRTDataset>")
    vrt.write_text(xml)
    np.testing.assert_array_equal(open_dem(vrt).values, open_dem(src).values)


def test_no_crs_allowed_and_recorded(dems):
    da = open_dem(dems / "r_volcano_maungawhau.tif")
    assert da.attrs["crs_missing"] is True and da.rio.crs is None
    assert da.rio.transform() == Affine(10, 0, 0, 0, -10, 870)
    assert da.shape == (87, 61)


def test_multiband_uses_band_1_and_warns(tmp_path, rng):
    arr = rng.normal(100, 10, size=(3, 20, 30)).astype(np.float32)
    path = _write(tmp_path / "rgb.tif", arr, from_origin(0, 20, 1, 1), crs="EPSG:32633")
    with pytest.warns(UserWarning, match="3 bands; using band 1"):
        da = open_dem(path)
    np.testing.assert_array_equal(da.values, arr[0])


# --------------------------------------------------------------------------- bad input


def _good_tif(path, rng, shape=(600, 700)):
    arr = rng.normal(500, 50, size=shape).astype(np.float32)
    return _write(path, arr, from_origin(0, shape[0], 1, 1), crs="EPSG:32611",
                  tiled=True, blockxsize=256, blockysize=256, compress="deflate")


@pytest.mark.parametrize("chunks", [None, "auto"])
def test_missing_random_truncated(tmp_path, rng, chunks):
    with pytest.raises(InputError, match=r"nope\.tif: file not found"):
        open_dem(tmp_path / "nope.tif", chunks=chunks)
    rnd = tmp_path / "random.tif"
    rnd.write_bytes(rng.bytes(5000))
    with pytest.raises(InputError, match=r"random\.tif: unreadable or corrupt"):
        open_dem(rnd, chunks=chunks)
    data = _good_tif(tmp_path / "good.tif", rng).read_bytes()
    for name, size in (("half.tif", len(data) // 2), ("head.tif", 300)):
        (tmp_path / name).write_bytes(data[:size])
        with pytest.raises(InputError, match=rf"{name}: corrupt raster"):
            open_dem(tmp_path / name, chunks=chunks)


@pytest.mark.parametrize("chunks", [None, "auto"])
def test_all_nodata(tmp_path, chunks):
    arr = np.full((40, 50), -9999, np.int16)
    path = _write(tmp_path / "void.tif", arr, from_origin(0, 40, 1, 1), nodata=-9999)
    with pytest.raises(InputError, match="void.tif: raster holds nodata only"):
        open_dem(path, chunks=chunks)
    arr[39, 49] = 12  # one valid cell in the last block is enough
    _write(path, arr, from_origin(0, 40, 1, 1), nodata=-9999)
    assert int(np.isfinite(open_dem(path, chunks=chunks).values).sum()) == 1


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_not_georeferenced_and_rotated(tmp_path):
    arr = np.ones((10, 10), np.float32)
    with pytest.raises(InputError, match="no georeferencing"):
        open_dem(_write(tmp_path / "plain.tif", arr, Affine.identity(), crs=None))
    with pytest.raises(InputError, match="north-up"):
        open_dem(_write(tmp_path / "rot.tif", arr, Affine(1, 0.2, 0, 0.1, -1, 10)))


# --------------------------------------------------------------------------- mosaics


@pytest.fixture(scope="module")
def tiled(tmp_path_factory, dems):
    """JACKSBORO split into 2 x 2 GeoTIFF tiles that overlap by one row/col, like SRTM."""
    raw, _, t, crs = _raw(dems / JACKSBORO)
    out = tmp_path_factory.mktemp("tiles")
    rows, cols = raw.shape
    r_cut, c_cut = 150, 260
    paths = []
    for i, (r0, r1) in enumerate(((0, r_cut + 1), (r_cut, rows))):
        for j, (c0, c1) in enumerate(((0, c_cut + 1), (c_cut, cols))):
            tt = t @ Affine.translation(c0, r0)
            paths.append(_write(out / f"tile_{i}{j}.tif", raw[r0:r1, c0:c1].copy(), tt, crs=crs,
                                nodata=-32768))
    return out, paths, raw, t


def test_mosaic_equals_original(tiled):
    folder, paths, raw, t = tiled
    for source in (folder, str(folder / "tile_*.tif"), [str(p) for p in reversed(paths)]):
        da = open_dem(source)
        _check_contract(da)
        assert isinstance(da.data, dsa.Array)
        assert da.rio.transform().almost_equals(t, precision=1e-12)
        np.testing.assert_array_equal(da.values, raw.astype(np.float32))
        assert da.attrs["skipped_tiles"] == [] and len(da.attrs["tiles"]) == 4
        assert da.attrs["source_dtype"] == "int16" and da.attrs["source_nodata"] == -32768
        assert da.attrs["source"].endswith(".vrt")


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cy=st.integers(48, 344), cx=st.integers(48, 403))
def test_mosaic_any_chunking_equals_original(tiled, cy, cx):
    folder, _, raw, _ = tiled
    da = open_dem(folder, chunks=(cy, cx))
    assert da.chunks[0][0] == cy and da.chunks[1][0] == cx
    np.testing.assert_array_equal(da.values, raw.astype(np.float32))


def test_mosaic_gap_is_nan(tiled):
    _, paths, raw, _ = tiled
    da = open_dem(paths[:3])  # the lower-right tile is missing
    assert da.shape == raw.shape
    assert np.isnan(da.values[151:, 261:]).all()
    np.testing.assert_array_equal(da.values[:151], raw[:151].astype(np.float32))


def test_mosaic_voids_do_not_overwrite_shared_edge(tmp_path):
    t = from_origin(100, 50, 1, 1)
    a = np.arange(16, dtype=np.int16).reshape(4, 4)
    b = a[:, 3:].copy()  # shares column 3 with a, but void there in b
    b[:] = -32768
    b = np.concatenate([b, np.full((4, 2), 7, np.int16)], axis=1)
    pa = _write(tmp_path / "a.tif", a, t, nodata=-32768)
    pb = _write(tmp_path / "b.tif", b, t @ Affine.translation(3, 0), nodata=-32768)
    da = open_dem([pa, pb])
    np.testing.assert_array_equal(da.values[:, :4], a)
    assert (da.values[:, 4:] == 7).all()


def test_mosaic_rejects_mixed_crs_resolution_grid(tiled, tmp_path, dems):
    _, paths, _, t = tiled
    arr = np.ones((10, 10), np.int16)
    other = _write(tmp_path / "utm.tif", arr, t, crs="EPSG:32616")
    with pytest.raises(InputError, match=r"utm\.tif: CRS .* differs"):
        open_dem([*paths, other])
    coarse = _write(tmp_path / "coarse.tif", arr, Affine(t.a * 2, 0, t.c, 0, t.e * 2, t.f))
    with pytest.raises(InputError, match=r"coarse\.tif: resolution"):
        open_dem([paths[0], coarse])
    shifted = _write(tmp_path / "shifted.tif", arr, t @ Affine.translation(0.5, 0))
    with pytest.raises(InputError, match=r"shifted\.tif: grid is offset"):
        open_dem([paths[0], shifted])
    with pytest.raises(InputError, match="aster30m_mongon_peru.tif: CRS"):
        open_dem(dems)  # the bundled folder mixes CRSs


def test_mosaic_skips_unreadable_tile(tiled, tmp_path, caplog):
    _, paths, raw, _ = tiled
    broken = tmp_path / "broken.tif"
    broken.write_bytes(b"II*\0" + os.urandom(200))
    caplog.set_level(logging.WARNING, logger="ptrmgeo.io.dem")
    da = open_dem([*paths, broken])
    assert da.attrs["skipped_tiles"] == [str(broken)]
    assert "broken.tif" in caplog.text
    np.testing.assert_array_equal(da.values, raw.astype(np.float32))
    one_left = open_dem([paths[0], broken])
    assert isinstance(one_left.data, dsa.Array) and one_left.attrs["skipped_tiles"] == [str(broken)]
    assert isinstance(open_dem([paths[0]]).data, np.ndarray)  # a list of one file = that file
    missing = tmp_path / "gone.tif"
    with pytest.raises(InputError, match="none of the 2 tiles"):
        open_dem([broken, missing])


def test_mosaic_of_two_srtm_tiles_shares_edge(tmp_path, dems):
    """Two real adjacent-style .hgt tiles (renamed copies) overlap on one column."""
    west = tmp_path / "N42E001.hgt"
    east = tmp_path / "N42E002.hgt"
    shutil.copy(dems / "N42E001.hgt", west)
    data = np.fromfile(dems / "N42E001.hgt", dtype=">i2").reshape(1201, 1201)
    shifted = np.concatenate([data[:, 1200:], data[:, :1200]], axis=1)  # col 0 = west's col 1200
    shifted.astype(">i2").tofile(east)
    with zipfile.ZipFile(tmp_path / "N42E002.hgt.zip", "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(east, "N42E002.hgt")  # the east tile zipped, as SRTM is distributed
    east.unlink()
    da = open_dem(tmp_path, chunks=(1201, 1201))
    assert [os.path.basename(t) for t in da.attrs["tiles"]] == ["N42E001.hgt", "N42E002.hgt.zip"]
    assert da.shape == (1201, 2401)
    assert da.chunks == ((1201,), (1201, 1200))
    ref = np.where(data == -32768, np.nan, data).astype(np.float32)
    np.testing.assert_array_equal(da[:, 1195:1206].values[:, :6], ref[:, 1195:])


def test_empty_sources(tmp_path):
    with pytest.raises(InputError, match="no DEM files"):
        open_dem(tmp_path)
    with pytest.raises(InputError, match="matches no files"):
        open_dem(str(tmp_path / "*.tif"))
    with pytest.raises(InputError, match="empty list"):
        open_dem([])
    with pytest.raises(ParameterError):
        open_dem(42)


# --------------------------------------------------------------------------- dem_from_array


def test_dem_from_array_tuple_transform(tmp_path):
    vals = np.arange(12, dtype=np.int32).reshape(3, 4)
    da = dem_from_array(vals, transform=(500000.0, 4000000.0, 30.0), crs="EPSG:32611", nodata=5)
    _check_contract(da)
    assert da.rio.crs.to_epsg() == 32611 and da.attrs["crs_missing"] is False
    assert da.rio.transform() == Affine(30, 0, 500000, 0, -30, 4000000)
    assert da.x.values.tolist() == [500015, 500045, 500075, 500105]
    assert da.y.values.tolist() == [3999985, 3999955, 3999925]
    assert np.isnan(da.values[1, 1]) and int(np.isnan(da.values).sum()) == 1
    assert da.attrs["source_dtype"] == "int32" and da.attrs["source_nodata"] == 5
    # round trip through a GeoTIFF gives the same DEM
    path = tmp_path / "a.tif"
    da.rio.to_raster(path)
    back = open_dem(path)
    np.testing.assert_array_equal(back.values, da.values)
    assert back.rio.transform() == da.rio.transform() and back.rio.crs == da.rio.crs


def test_dem_from_array_affine_dask_and_errors():
    vals = dsa.from_array(np.ones((6, 5), np.float64), chunks=3)
    da = dem_from_array(vals, transform=Affine(0.5, 0, 10, 0, -0.5, 50), crs=4326)
    assert isinstance(da.data, dsa.Array) and da.dtype == np.float32
    assert da.rio.resolution() == (0.5, -0.5)
    bare = dem_from_array(np.zeros((2, 2)))
    assert bare.attrs["crs_missing"] is True and bare.rio.transform() == Affine(1, 0, 0, 0, -1, 2)
    with pytest.raises(ParameterError, match="2-D"):
        dem_from_array(np.zeros(4))
    with pytest.raises(ParameterError, match="north-up"):
        dem_from_array(np.zeros((2, 2)), transform=Affine(1, 0, 0, 0, 1, 0))
    with pytest.raises(ParameterError, match="cell size"):
        dem_from_array(np.zeros((2, 2)), transform=(0, 0, -1))


def test_mosaic_with_void_tiles(tmp_path):
    t = from_origin(100, 50, 1, 1)
    void = np.full((4, 4), -32768, np.int16)
    pa = _write(tmp_path / "a.tif", np.ones((4, 4), np.int16), t, nodata=-32768)
    pb = _write(tmp_path / "b.tif", void, t @ Affine.translation(4, 0), nodata=-32768)
    da = open_dem([pa, pb])
    assert da.shape == (4, 8) and np.isnan(da.values[:, 4:]).all()
    pc = _write(tmp_path / "c.tif", void, t @ Affine.translation(0, 4), nodata=-32768)
    with pytest.raises(InputError, match="all tiles hold nodata only"):
        open_dem([pb, pc])
