"""write_zarr / open_result: round trip, chunk alignment, params guard, real resume."""

from __future__ import annotations

import json
import os
import runpy
import subprocess
import sys
import textwrap
from pathlib import Path

import dask.array as dsa
import numpy as np
import pyproj
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.io import zarr_store
from ptrmgeo.io.dem import dem_from_array, open_dem
from ptrmgeo.io.zarr_store import open_result, write_zarr
from tests.proc_helpers import kill_when

REPO = Path(__file__).resolve().parents[1]
PARAMS = {"search": 3, "skip": 0, "flat": 1.0, "outputs": ("forms", "ternary", "intensity")}


def _outputs(dem: xr.DataArray) -> xr.Dataset:
    """forms / ternary / intensity-like rasters on ``dem``'s grid, NULL where it is NaN."""
    valid = dem.notnull()
    zi = dem.fillna(0).astype(np.int64)
    forms = ((zi % 10) + 1).where(valid, 0).astype(np.uint8)
    tern = (zi % 6561).astype(np.float64).where(valid)  # NaN -> 65535 when written
    return xr.Dataset({"forms": forms.rename("forms"), "ternary": tern.rename("ternary"),
                       "intensity": (dem / 1000).rename("intensity")})


def _files(store: Path) -> dict[str, bytes]:
    """Every chunk file of the outputs (not metadata), by relative path."""
    out = {}
    for root, _, names in os.walk(store):
        for n in names:
            p = Path(root) / n
            rel = p.relative_to(store).as_posix()
            if "/c/" in rel and not rel.startswith(zarr_store.MARKER_GROUP):
                out[rel] = p.read_bytes()
    return out


def _chunk_shape(store: Path, name: str) -> list[int]:
    meta = json.loads((store / name / "zarr.json").read_text())
    return meta["chunk_grid"]["configuration"]["chunk_shape"]


def test_round_trip_real_dem(dems, tmp_path):
    dem = open_dem(dems / "srtm30s_luxembourg.tif", chunks=(32, 40))
    ds = _outputs(dem)
    summary = write_zarr(ds, tmp_path / "r.zarr", params=PARAMS, progress=False)
    assert summary["regions"] == 3 and summary["written"] == 3 and summary["skipped"] == 0
    back = open_result(tmp_path / "r.zarr")
    assert back.rio.crs == dem.rio.crs and back.rio.transform() == dem.rio.transform()
    assert back["forms"].rio.crs == dem.rio.crs
    assert back.attrs["ptrmgeo:params"] == json.loads(json.dumps(PARAMS))
    assert back.attrs["ptrmgeo:complete"] is True
    assert back["forms"].dtype == np.uint8 and back["ternary"].dtype == np.uint16
    assert back["intensity"].dtype == np.float32
    np.testing.assert_array_equal(back["forms"].values, ds["forms"].values)
    tern = ds["ternary"].values
    np.testing.assert_array_equal(back["ternary"].values, np.where(np.isnan(tern), 65535, tern))
    np.testing.assert_array_equal(back["intensity"].values, ds["intensity"].values)
    np.testing.assert_array_equal(back.y.values, dem.y.values)
    assert back["forms"].chunks == ((32, 32, 26), (40, 40, 15))
    assert back["forms"].attrs["source"] == dem.attrs["source"]
    assert (back["forms"].values == 0).sum() == int(dem.isnull().sum())  # NULL stays 0


def test_numpy_input_no_crs(dems, tmp_path, monkeypatch):
    monkeypatch.setattr(zarr_store, "DEFAULT_CHUNK", 32)
    dem = open_dem(dems / "r_volcano_maungawhau.tif")  # no CRS, 87 x 61
    write_zarr(dem, tmp_path / "v.zarr", params={}, progress=False)
    back = open_result(tmp_path / "v.zarr")
    assert list(back.data_vars) == ["elevation"]
    assert back.rio.crs is None and back.rio.transform() == dem.rio.transform()
    assert _chunk_shape(tmp_path / "v.zarr", "elevation") == [32, 32]
    np.testing.assert_array_equal(back["elevation"].values, dem.values)


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ys=st.lists(st.integers(5, 40), min_size=1, max_size=6),
       xs=st.lists(st.integers(5, 40), min_size=1, max_size=4))
def test_irregular_dask_chunks_become_whole_zarr_chunks(tmp_path_factory, ys, xs):
    h, w = sum(ys), sum(xs)
    vals = np.arange(h * w, dtype=np.float32).reshape(h, w)
    dem = dem_from_array(dsa.from_array(vals, chunks=(tuple(ys), tuple(xs))),
                         transform=(0, h, 1), crs="EPSG:32633")
    store = tmp_path_factory.mktemp("z") / "s.zarr"
    write_zarr(dem, store, params={"h": h}, progress=False)
    cy, cx = _chunk_shape(store, "elevation")
    back = open_result(store)["elevation"]
    for sizes, c in zip(back.chunks, (cy, cx), strict=True):
        assert all(s % c == 0 for s in sizes[:-1])
    def expected(sizes):
        regular = all(v == sizes[0] for v in sizes[:-1]) and sizes[-1] <= sizes[0]
        return sizes[0] if regular else max(sizes)

    assert (cy, cx) == (expected(ys), expected(xs))
    np.testing.assert_array_equal(back.values, vals)


def test_empty_chunks_not_written(tmp_path):
    vals = np.full((40, 40), np.nan, np.float32)
    vals[:10, :10] = 5.0  # only the first 10 x 10 chunk holds data
    dem = dem_from_array(vals, crs="EPSG:32633").chunk(10)
    write_zarr(_outputs(dem), tmp_path / "e.zarr", params={}, progress=False)
    files = _files(tmp_path / "e.zarr")
    for name in ("forms", "ternary", "intensity"):
        assert [k for k in files if k.startswith(f"{name}/")] == [f"{name}/c/0/0"]
    back = open_result(tmp_path / "e.zarr")
    assert int((back["forms"] == 0).sum()) == 1500 and int(back["intensity"].isnull().sum()) == 1500


def test_source_read_once(tmp_path, monkeypatch):
    """Geomorphons of a lazy DEM written region by region read every source cell once,
    though each region's halo reaches into the chunk rows above and below, and two outputs
    share one kernel run per chunk."""
    import threading

    import rasterio
    import rioxarray._io

    import ptrmgeo

    vals = np.random.default_rng(8).normal(500, 80, size=(60, 80)).astype(np.int16)
    vals[20:23, 30:34] = -32768  # SRTM voids
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=80, height=60, count=1,
                       dtype="int16", crs="EPSG:32633", nodata=-32768,
                       transform=rasterio.transform.from_origin(500000, 4000000, 30, 30)) as f:
        f.write(vals, 1)
    read = {"cells": 0}
    lock = threading.Lock()
    wrapper = rioxarray._io.RasterioArrayWrapper
    original = wrapper._getitem

    def counting(self, key):
        out = original(self, key)
        with lock:
            read["cells"] += out.size
        return out

    monkeypatch.setattr(wrapper, "_getitem", counting)
    dem = open_dem(path, chunks=(15, 40))
    for outputs in (("forms",), ("forms", "ternary")):
        read["cells"] = 0
        store = tmp_path / f"{len(outputs)}.zarr"
        write_zarr(ptrmgeo.geomorphons(dem, search=3, outputs=outputs), store, params={},
                   progress=False)
        assert read["cells"] == vals.size, outputs
        back = open_result(store)
        whole = ptrmgeo.geomorphons(open_dem(path), search=3, outputs=outputs)
        whole = whole.to_dataset() if isinstance(whole, xr.DataArray) else whole
        for name in outputs:
            np.testing.assert_array_equal(back[name].values, whole[name].values)


def test_rerun_deletes_chunk_that_became_empty(tmp_path):
    """An unmarked region rewritten with only nodata leaves no chunk file behind."""
    vals = np.random.default_rng(6).normal(500, 50, size=(20, 20)).astype(np.float32)
    store = tmp_path / "d.zarr"
    write_zarr(_outputs(dem_from_array(vals, crs="EPSG:32633").chunk(10)), store,
               params={"k": 3}, progress=False)
    assert "forms/c/1/0" in _files(store)
    (store / zarr_store.MARKER_GROUP / zarr_store.MARKER_ARRAY / "c" / "1").unlink()
    vals[10:, :] = np.nan
    s = write_zarr(_outputs(dem_from_array(vals, crs="EPSG:32633").chunk(10)), store,
                   params={"k": 3}, progress=False)
    assert (s["written"], s["skipped"]) == (1, 1)
    assert sorted(k for k in _files(store) if k.startswith("forms/")) == [
        "forms/c/0/0", "forms/c/0/1"]
    assert int((open_result(store)["forms"][10:] == 0).sum()) == 200


def test_store_chunks_narrower_than_dask_chunks(tmp_path):
    """Wide dask chunks (cheap per cell) can write square Zarr chunks; a rerun resumes."""
    vals = np.random.default_rng(5).normal(500, 50, size=(40, 70)).astype(np.float32)
    dem = dem_from_array(vals, crs="EPSG:32633").chunk({"y": 10, "x": 40})
    store = tmp_path / "s.zarr"
    write_zarr(_outputs(dem), store, params={}, progress=False, store_chunks=(10, 10))
    assert _chunk_shape(store, "forms") == [10, 10]
    assert len([k for k in _files(store) if k.startswith("forms/")]) == 4 * 7
    back = open_result(store)
    np.testing.assert_array_equal(back["forms"].values, _outputs(dem)["forms"].values)
    again = write_zarr(_outputs(dem), store, params={}, progress=False, store_chunks=(10, 10))
    assert again["written"] == 0 and again["skipped"] == 4
    with pytest.raises(ParameterError, match=r"store chunks 10x15 .* divide their widths"):
        write_zarr(_outputs(dem), tmp_path / "t.zarr", params={}, store_chunks=(10, 15))
    with pytest.raises(ParameterError, match="must have the dask chunks' 10 rows"):
        write_zarr(_outputs(dem), tmp_path / "u.zarr", params={}, store_chunks=(5, 10))


def test_params_guard_and_overwrite(tmp_path):
    dem = dem_from_array(np.ones((20, 20), np.float32), crs="EPSG:32633").chunk(10)
    store = tmp_path / "p.zarr"
    write_zarr(dem, store, params={"search": 3, "flat": 1.0}, progress=False)
    with pytest.raises(ParameterError, match=r"p\.zarr: exists with different parameters "
                                             r"\(flat, skip\)"):
        write_zarr(dem, store, params={"search": 3, "flat": 2.0, "skip": 1}, progress=False)
    with pytest.raises(ParameterError, match="different layout"):
        write_zarr(dem.chunk(5), store, params={"search": 3, "flat": 1.0}, progress=False)
    s = write_zarr(dem * 2, store, params={"search": 9}, overwrite=True, progress=False)
    assert s["written"] == 2
    back = open_result(store)
    assert back.attrs["ptrmgeo:params"] == {"search": 9}
    assert float(back["elevation"].max()) == 2.0
    again = write_zarr(dem * 2, store, params={"search": 9}, progress=False)
    assert again["written"] == 0 and again["skipped"] == 2


def test_bad_store_paths(tmp_path):
    dem = dem_from_array(np.ones((4, 4), np.float32))
    f = tmp_path / "file.zarr"
    f.write_text("not a store")
    with pytest.raises(InputError, match=r"file\.zarr: exists and is a regular file"):
        write_zarr(dem, f, params={})
    d = tmp_path / "stuff"
    d.mkdir()
    (d / "keep.txt").write_text("precious")
    with pytest.raises(InputError, match="not a Zarr store"):
        write_zarr(dem, d, params={}, overwrite=True)
    assert (d / "keep.txt").read_text() == "precious"
    with pytest.raises(InputError, match="not found"):
        open_result(tmp_path / "nothing.zarr")
    with pytest.raises(ParameterError, match="params must be a dict"):
        write_zarr(dem, tmp_path / "x.zarr", params=None)


def test_failed_run_resumes_and_matches_clean_run(tmp_path):
    """A run that dies (region 2 raises) leaves an incomplete store; the rerun completes it."""
    vals = np.random.default_rng(3).normal(500, 50, size=(40, 30)).astype(np.float32)
    good = dem_from_array(vals, crs="EPSG:32633").chunk({"y": 10, "x": 15})

    def fail_region_2(block, block_info=None):
        if block_info[None]["chunk-location"][0] == 2:
            raise RuntimeError("node lost")
        return block

    bad = good.copy(data=good.data.map_blocks(fail_region_2, dtype=np.float32))
    with pytest.raises(RuntimeError, match="node lost"):
        write_zarr(_outputs(bad), tmp_path / "a.zarr", params={"k": 1}, progress=False)
    assert open_result(tmp_path / "a.zarr").attrs["ptrmgeo:complete"] is False
    resumed = write_zarr(_outputs(good), tmp_path / "a.zarr", params={"k": 1}, progress=False)
    assert resumed["written"] >= 1 and resumed["written"] + resumed["skipped"] == 4
    write_zarr(_outputs(good), tmp_path / "b.zarr", params={"k": 1}, progress=False)
    xr.testing.assert_identical(open_result(tmp_path / "a.zarr"), open_result(tmp_path / "b.zarr"))
    assert _files(tmp_path / "a.zarr") == _files(tmp_path / "b.zarr")


def test_unmarked_half_written_region_is_rewritten(tmp_path):
    """Chunk files of an unmarked region (cut short) are rewritten; marked ones untouched."""
    vals = np.random.default_rng(4).normal(500, 50, size=(40, 30)).astype(np.float32)
    ds = _outputs(dem_from_array(vals, crs="EPSG:32633").chunk({"y": 10, "x": 15}))
    store = tmp_path / "h.zarr"
    write_zarr(ds, store, params={"k": 2}, progress=False)
    clean = _files(store)
    marker = store / zarr_store.MARKER_GROUP / zarr_store.MARKER_ARRAY / "c" / "2"
    marker.unlink()  # region 2 (chunk row 2) "never finished"
    (store / "intensity" / "c" / "2" / "1").write_bytes(b"\x00garbage")  # a torn chunk
    (store / "forms" / "c" / "2" / "0").unlink()
    (store / "forms" / "c" / "2" / "0.0123abc.partial").write_bytes(b"cut")  # zarr's temp file
    before = {k: v for k, v in _files(store).items() if "/c/2/" not in k}
    s = write_zarr(ds, store, params={"k": 2}, progress=False)
    assert (s["written"], s["skipped"]) == (1, 3)
    after = _files(store)
    assert after == clean  # the leftover .partial is gone too
    assert {k: v for k, v in after.items() if "/c/2/" not in k} == before


WRITER = textwrap.dedent("""
    import json, sys, time
    import dask, dask.array as da, numpy as np, xarray as xr
    from ptrmgeo.io.dem import dem_from_array
    from ptrmgeo.io.zarr_store import write_zarr

    store, slow = sys.argv[1], float(sys.argv[2])
    vals = (np.arange(240 * 60, dtype=np.float32).reshape(240, 60) % 997) * 1.5
    vals[100:140, :] = np.nan

    def slow_block(b):
        time.sleep(slow)
        return b

    arr = da.from_array(vals, chunks=(20, 60)).map_blocks(slow_block, dtype=np.float32)
    dem = dem_from_array(arr, transform=(500000, 4000000, 30), crs="EPSG:32633")
    forms = ((dem.fillna(0) % 10) + 1).where(dem.notnull(), 0).astype("uint8")
    ds = xr.Dataset({"forms": forms.rename("forms"), "elev": dem.rename("elev")})
    with dask.config.set(scheduler="threads", num_workers=2):
        summary = write_zarr(ds, store, params={"search": 3, "run": "kill-test"}, progress=True)
    print(json.dumps(summary))
""")


def _n_marked(marks: Path) -> int:
    """Marker chunks present (not zarr's ``.partial`` temp files)."""
    return sum(p.name.isdigit() for p in marks.iterdir()) if marks.is_dir() else 0


def _run_writer(script: Path, store: Path, monkeypatch, capsys) -> dict:
    monkeypatch.setattr(sys, "argv", [str(script), str(store), "0"])
    runpy.run_path(str(script), run_name="__main__")
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_sigkill_midway_then_rerun_equals_uninterrupted(tmp_path, monkeypatch, capsys):
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    store = tmp_path / "killed.zarr"
    marks = store / zarr_store.MARKER_GROUP / zarr_store.MARKER_ARRAY / "c"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, str(script), str(store), "0.4"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_when(proc, lambda: _n_marked(marks) >= 3, timeout=60, poll=0.02, what="writer")
    done_before = _n_marked(marks)
    assert 3 <= done_before < 12
    assert open_result(store).attrs["ptrmgeo:complete"] is False
    # rerun the same job (in-process, fast this time): only the missing regions are written
    summary = _run_writer(script, store, monkeypatch, capsys)
    assert summary["skipped"] >= done_before and summary["written"] == 12 - summary["skipped"]
    assert summary["written"] < 12
    clean = tmp_path / "clean.zarr"
    assert _run_writer(script, clean, monkeypatch, capsys)["written"] == 12
    a, b = open_result(store), open_result(clean)
    xr.testing.assert_identical(a, b)
    assert a.attrs["ptrmgeo:complete"] is True
    assert _files(store) == _files(clean)


def test_distributed_client_and_consolidated(tmp_path):
    distributed = pytest.importorskip("distributed")
    dem = dem_from_array(np.arange(900, dtype=np.float32).reshape(30, 30),
                         crs="EPSG:32633").chunk(10)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=":0"):
        s = write_zarr(_outputs(dem), tmp_path / "d.zarr", params={}, consolidated=True)
    assert s["written"] == 3
    meta = json.loads((tmp_path / "d.zarr" / "zarr.json").read_text())
    assert meta.get("consolidated_metadata")
    back = open_result(tmp_path / "d.zarr")
    np.testing.assert_array_equal(back["intensity"].values, dem.values / 1000)


def test_region_rows_and_summary_log(tmp_path, caplog):
    dem = dem_from_array(np.arange(50 * 20, dtype=np.float32).reshape(50, 20),
                         crs="EPSG:32633").chunk({"y": 8, "x": 20})
    caplog.set_level("INFO", logger="ptrmgeo.io.zarr_store")
    s = write_zarr(dem, tmp_path / "r.zarr", params={}, region_rows=20, progress=False)
    assert s["regions"] == 3  # 20 rows -> 24 (3 chunk rows) per region: 24 + 24 + 2
    assert "wrote 3 region(s)" in caplog.text
    back = open_result(tmp_path / "r.zarr")
    assert back.attrs["ptrmgeo:layout"]["region_rows"] == 24
    np.testing.assert_array_equal(back["elevation"].values, dem.values)


def test_plain_open_zarr_gives_crs_transform_and_no_warning(tmp_path):
    import warnings

    dem = dem_from_array(np.arange(40 * 30, dtype=np.float32).reshape(40, 30),
                         transform=(500000.0, 4000000.0, 30.0), crs="EPSG:32633").chunk(16)
    write_zarr(_outputs(dem), tmp_path / "p.zarr", params={"inputs": ["tiles/*.hgt"]},
               progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning (no consolidated metadata, ...) fails
        ds = xr.open_zarr(tmp_path / "p.zarr")
    assert "spatial_ref" in ds.coords and "spatial_ref" not in ds.data_vars
    assert ds["intensity"].rio.crs == dem.rio.crs
    assert ds["intensity"].rio.transform() == dem.rio.transform()
    assert ds.attrs["ptrmgeo:params"] == {"inputs": ["tiles/*.hgt"]}
    assert ds.attrs["ptrmgeo:version"]
    # GeoZarr (proj: / spatial: conventions) on the group and on each array, as stored
    root = json.loads((tmp_path / "p.zarr" / "zarr.json").read_text())["attributes"]
    arr = json.loads((tmp_path / "p.zarr" / "intensity" / "zarr.json").read_text())
    for attrs in (root, arr["attributes"]):
        assert {c["name"] for c in attrs["zarr_conventions"]} == {"proj", "spatial"}
        assert attrs["proj:code"] == "EPSG:32633"
        assert pyproj.CRS(attrs["proj:wkt2"]) == pyproj.CRS(attrs["proj:projjson"]) \
            == pyproj.CRS("EPSG:32633")
        assert attrs["spatial:transform"] == list(dem.rio.transform())[:6]
        assert attrs["spatial:shape"] == [40, 30] and attrs["spatial:dimensions"] == ["y", "x"]
        assert attrs["spatial:bbox"] == list(dem.rio.bounds())
    assert arr["dimension_names"] == attrs["spatial:dimensions"]


def test_geomorphons_cli_store_opens_plainly_naming_the_inputs(dems, tmp_path):
    import warnings

    from ptrmgeo.cli import main
    from ptrmgeo.io.dem import open_dem

    src = dems / "srtm3_N27E088_kangchenjunga.tif"
    out = tmp_path / "g.zarr"
    assert main(["-q", "geomorphons", str(src), str(out), "--chunks", "512,512",
                 "--cluster", "none", "--no-progress"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(out)
    dem = open_dem(str(src))
    assert ds["forms"].rio.crs == dem.rio.crs
    assert ds["forms"].rio.transform() == dem.rio.transform()
    assert ds.attrs["ptrmgeo:params"]["inputs"] == [str(src)]
    assert ds["forms"].attrs["proj:code"] == "EPSG:4326"
    assert ds["forms"].attrs["spatial:transform"] == list(dem.rio.transform())[:6]
