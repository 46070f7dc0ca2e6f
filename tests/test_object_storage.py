"""DEMs, catalogs, score tables and Zarr maps in object storage: a real S3 API on 127.0.0.1.

moto's server mode runs in a subprocess (tests/s3server.py); everything here goes through
the standard variables a user sets (``AWS_ENDPOINT_URL``, the key and the secret).
Results read from the bucket are compared with the same files read locally, bit for bit.
"""

from __future__ import annotations

import json
import os
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

pytest.importorskip("moto.server", reason="moto[server] (the dev extra) is not installed")
pytest.importorskip("obstore", reason="obstore is not installed")

from tests import s3server  # noqa: E402
from tests.proc_helpers import kill_when  # noqa: E402
from tests.test_io_zarr import WRITER  # noqa: E402  (the local kill test's job, reused)

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"
TILES = ("N42E001.hgt", "N49E011.hgt.zip", "srtm30m_bigtujunga_utm11.tif")


def _use(monkeypatch, env: dict[str, str]) -> None:
    for k in s3server.CLEARED:
        monkeypatch.delenv(k, raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)


@pytest.fixture(scope="module")
def server():
    """A moto S3 server (accepting any key: its listing signatures are checked wrongly)
    with the bundled DEMs uploaded to ``s3://dems/tiles/``."""
    srv = s3server.start(check_credentials=False)
    try:
        srv.bucket("dems")
        for name in TILES:
            srv.upload(DEMS / name, f"s3://dems/tiles/{name}")
        yield srv
    finally:
        srv.stop()


@pytest.fixture
def s3(server, monkeypatch):
    _use(monkeypatch, server.env)
    return server


@pytest.fixture(scope="module")
def strict():
    """A moto S3 server that checks credentials, holding one DEM."""
    srv = s3server.start(check_credentials=True)
    try:
        srv.bucket("strict")
        srv.upload(DEMS / "N42E001.hgt", "s3://strict/N42E001.hgt")
        yield srv
    finally:
        srv.stop()


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in s3server.CLEARED}
    return {**env, **extra, "PYTHONPATH": str(REPO)}


# --------------------------------------------------------------------------- inputs


def test_dems_from_the_bucket_equal_the_local_files(s3):
    from ptrmgeo import open_dem

    for name in TILES:
        url = f"s3://dems/tiles/{name}"
        local = open_dem(str(DEMS / name))
        remote = open_dem(url)
        assert remote.attrs["source"] == url
        np.testing.assert_array_equal(remote.values, local.values)
        assert remote.rio.transform() == local.rio.transform()
        assert remote.rio.crs == local.rio.crs
        lazy = open_dem(url, chunks=(512, 512))
        np.testing.assert_array_equal(lazy.values, local.values)
    # a glob of objects is a mosaic, as a glob of files is
    remote = open_dem("s3://dems/tiles/N4*.hgt*")
    local = open_dem(str(DEMS / "N4*.hgt*"))
    assert remote.shape == local.shape == (9601, 13201)
    assert remote.attrs["tiles"] == [f"s3://dems/tiles/{n}" for n in TILES[:2]]
    np.testing.assert_array_equal(remote[::50, ::50].values, local[::50, ::50].values)


def test_missing_object_and_bucket_each_give_one_clear_message(s3):
    from ptrmgeo import open_dem
    from ptrmgeo.errors import InputError

    with pytest.raises(InputError) as e:
        open_dem("s3://dems/tiles/nothere.tif")
    assert str(e.value) == "s3://dems/tiles/nothere.tif: object not found"
    with pytest.raises(InputError) as e:
        open_dem("s3://no-such-bucket/dem.tif")
    assert str(e.value) == "s3://no-such-bucket/dem.tif: bucket 'no-such-bucket' does not exist"
    with pytest.raises(InputError, match="glob pattern matches no objects"):
        open_dem("s3://dems/tiles/*.nope")
    # a prefix is listed like a folder: here its tiles do not share a CRS, which is said
    with pytest.raises(InputError, match="tiles must share one CRS"):
        open_dem("s3://dems/tiles/")
    # an output in a missing bucket: one message before anything is scored
    from ptrmgeo.pipeline.score import score_catalog

    with pytest.raises(InputError) as e:
        score_catalog(["s3://dems/tiles/N42E001.hgt"], "s3://no-such-bucket/s.csv")
    assert str(e.value) == "s3://no-such-bucket/s.csv: bucket 'no-such-bucket' does not exist"


def _stac_catalog(root: str):
    """A STAC Catalog -> Collection -> Items tree, items' assets relative hrefs into the
    bucket, saved to ``root`` through the object-store StacIO."""
    import pystac

    from ptrmgeo.io.catalog import _stac_io

    cat = pystac.Catalog("dems", "bundled DEMs")
    col = pystac.Collection("srtm", "SRTM tiles", pystac.Extent(
        pystac.SpatialExtent([[-180, -90, 180, 90]]),
        pystac.TemporalExtent([[None, None]])))
    cat.add_child(col)
    for name, group, score in (("N42E001.hgt", "real", 0.8), ("N49E011.hgt.zip", "real", "")):
        item = pystac.Item(name.split(".")[0], None, None, pystac.utils.str_to_datetime(
            "2000-02-11T00:00:00Z"), {"ptrm:group": group, "ptrm:score": score})
        item.add_asset("data", pystac.Asset(f"s3://dems/tiles/{name}", roles=["data"]))
        col.add_item(item)
    cat.normalize_hrefs(root)
    cat.make_all_asset_hrefs_relative()
    cat.save(pystac.CatalogType.SELF_CONTAINED, stac_io=_stac_io())
    return cat


def test_stac_catalog_in_the_bucket_points_into_the_bucket(s3):
    from ptrmgeo.io.catalog import read_catalog

    _stac_catalog("s3://dems/stac")
    child = json.loads(s3.client().get_object(
        Bucket="dems", Key="stac/srtm/N42E001/N42E001.json")["Body"].read())
    assert child["assets"]["data"]["href"] == "../../../tiles/N42E001.hgt"  # relative
    items = read_catalog("s3://dems/stac/catalog.json")
    assert [(i.id, i.path, i.group) for i in items] == [
        ("N42E001", "s3://dems/tiles/N42E001.hgt", "real"),
        ("N49E011", "s3://dems/tiles/N49E011.hgt.zip", "real")]
    assert items[0].score == 0.8 and np.isnan(items[1].score)
    # an ItemCollection (what a STAC API search returns) and a single Item
    feats = [json.loads(s3.client().get_object(
        Bucket="dems", Key=f"stac/srtm/{i}/{i}.json")["Body"].read())
        for i in ("N42E001", "N49E011")]
    for f in feats:
        f["assets"]["data"]["href"] = f"s3://dems/tiles/{'N42E001.hgt' if f['id'] == 'N42E001' else 'N49E011.hgt.zip'}"  # noqa: E501
        f["links"] = []
    s3.put("s3://dems/search.json", json.dumps(
        {"type": "FeatureCollection", "features": feats}).encode())
    got = read_catalog("s3://dems/search.json")
    assert [(i.id, i.path) for i in got] == [(i.id, i.path) for i in items]
    one = read_catalog("s3://dems/stac/srtm/N42E001/N42E001.json")
    assert [(i.id, i.path) for i in one] == [("N42E001", "s3://dems/tiles/N42E001.hgt")]


def test_csv_catalog_in_the_bucket_resolves_relative_paths_there(s3):
    from ptrmgeo.errors import InputError
    from ptrmgeo.io.catalog import read_catalog

    s3.put("s3://dems/cats/c.csv", b"id,path,group\na,../tiles/N42E001.hgt,real\n"
           b"b,s3://dems/tiles/N49E011.hgt.zip,real\n")
    items = read_catalog("s3://dems/cats/c.csv")
    assert [i.path for i in items] == ["s3://dems/tiles/N42E001.hgt",
                                       "s3://dems/tiles/N49E011.hgt.zip"]
    with pytest.raises(InputError) as e:
        read_catalog("s3://dems/cats/none.csv")
    assert str(e.value) == "s3://dems/cats/none.csv: catalog not found"
    with pytest.raises(InputError) as e:
        read_catalog("s3://dems/stac/none.json")
    assert str(e.value) == "s3://dems/stac/none.json: STAC file not found"


# --------------------------------------------------------------------------- outputs


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    """A results table without what names the file (path, notes quoting it) or times."""
    df = df.copy()
    df["notes"] = [str(n).replace(str(p), "DEM") for n, p in zip(df["notes"], df["path"],
                                                                  strict=True)]
    return df.drop(columns=["path", "seconds"]).set_index("id")


def test_score_into_the_bucket_equals_local_scores(s3, tmp_path):
    from ptrmgeo.io.catalog import read_results
    from ptrmgeo.pipeline.score import score_catalog

    names = ["N42E001.hgt", "srtm30m_bigtujunga_utm11.tif"]
    remote = score_catalog([f"s3://dems/tiles/{n}" for n in names],
                           "s3://dems/run/scores.parquet", model="paper-eq1", realism=None)
    local = score_catalog([str(DEMS / n) for n in names], tmp_path / "scores.parquet",
                          model="paper-eq1", realism=None)
    assert remote.ok == local.ok == 2
    a, b = read_results("s3://dems/run/scores.parquet"), read_results(tmp_path / "scores.parquet")
    pd.testing.assert_frame_equal(_comparable(a), _comparable(b))
    assert list(a["path"]) == [f"s3://dems/tiles/{n}" for n in names]
    # merged on close: the table object only, no journal objects left
    assert s3.keys("s3://dems/run/") == ["run/scores.parquet"]
    # a rerun skips both; a CSV table in the bucket works the same way
    again = score_catalog([f"s3://dems/tiles/{n}" for n in names],
                          "s3://dems/run/scores.parquet", model="paper-eq1", realism=None)
    assert again.skipped == 2 and again.ok == 0


def test_map_and_geomorphons_into_the_bucket_equal_local(s3, tmp_path):
    from ptrmgeo.cli import main
    from ptrmgeo.io.zarr_store import open_result

    src = "srtm30m_bigtujunga_utm11.tif"
    common = ["--cluster", "none", "--no-progress"]
    margs = ["--window", "10km", "--step", "2km", "--model", "paper-eq1", "--keep-sea"]
    assert main(["-q", "map", f"s3://dems/tiles/{src}", "s3://dems/out/map.zarr",
                 *margs, *common]) == 0
    assert main(["-q", "map", str(DEMS / src), str(tmp_path / "map.zarr"), *margs,
                 *common]) == 0
    a, b = open_result("s3://dems/out/map.zarr"), open_result(tmp_path / "map.zarr")
    assert a.attrs["ptrmgeo:complete"] and np.isfinite(a["ptrm"].values).any()
    np.testing.assert_array_equal(a["ptrm"].values, b["ptrm"].values)
    assert a["ptrm"].rio.transform() == b["ptrm"].rio.transform()
    assert a["ptrm"].rio.crs == b["ptrm"].rio.crs
    assert a.attrs["ptrmgeo:params"]["inputs"] == [f"s3://dems/tiles/{src}"]
    with xr.set_options(keep_attrs=True):  # plain xarray opens it too (consolidated)
        import zarr.storage
        from obstore.store import S3Store

        store = S3Store("dems", prefix="out/map.zarr", config={
            "endpoint": s3.endpoint, "region": "us-east-1"},
            client_options={"allow_http": True})
        plain = xr.open_zarr(zarr.storage.ObjectStore(store, read_only=True))
        np.testing.assert_array_equal(plain["ptrm"].values, b["ptrm"].values)
    gargs = ["--outputs", "forms,intensity", "--chunks", "256,512"]
    assert main(["-q", "geomorphons", f"s3://dems/tiles/{src}", "s3://dems/out/forms.zarr",
                 *gargs, *common]) == 0
    assert main(["-q", "geomorphons", str(DEMS / src), str(tmp_path / "forms.zarr"),
                 *gargs, *common]) == 0
    a, b = open_result("s3://dems/out/forms.zarr"), open_result(tmp_path / "forms.zarr")
    for name in ("forms", "intensity"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    # no secret in any object written (attributes, params, metadata)
    secret = s3.env["AWS_SECRET_ACCESS_KEY"].encode()
    for key in s3.keys("s3://dems/out/"):
        body = s3.client().get_object(Bucket="dems", Key=key)["Body"].read()
        assert secret not in body, key
    # a GeoTIFF is not written to a bucket: one clear message
    assert main(["-q", "geomorphons", f"s3://dems/tiles/{src}", "s3://dems/out/f.tif",
                 *common]) == 2




def _markers(s3, store: str) -> list[str]:
    return [k for k in s3.keys(f"{store}/_ptrmgeo/regions_done/c/")
            if k.rsplit("/", 1)[-1].isdigit()]


def test_zarr_in_the_bucket_resumes_after_sigkill(s3, tmp_path, monkeypatch):
    from ptrmgeo.io.zarr_store import open_result

    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    store = "s3://dems/kill/forms.zarr"
    env = _env(s3.env)
    proc = subprocess.Popen([sys.executable, str(script), store, "0.4"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_when(proc, lambda: len(_markers(s3, store)) >= 3, timeout=120, what="writer")
    done = _markers(s3, store)
    assert 3 <= len(done) < 12
    assert open_result(store).attrs["ptrmgeo:complete"] is False
    before = {k: s3.client().get_object(Bucket="dems", Key=k)["LastModified"] for k in done}
    out = subprocess.run([sys.executable, str(script), store, "0"], env=env, check=True,
                         capture_output=True, text=True).stdout
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["skipped"] >= len(done) and summary["written"] == 12 - summary["skipped"]
    after = {k: s3.client().get_object(Bucket="dems", Key=k)["LastModified"] for k in done}
    assert after == before  # finished regions were not redone
    clean = tmp_path / "clean.zarr"  # the same job, uninterrupted, in this process
    monkeypatch.setattr(sys, "argv", [str(script), str(clean), "0"])
    runpy.run_path(str(script), run_name="__main__")
    a, b = open_result(store), open_result(clean)
    xr.testing.assert_identical(a, b)
    assert a.attrs["ptrmgeo:complete"] is True


def test_score_into_the_bucket_resumes_after_sigkill(s3, tmp_path):
    from ptrmgeo.io.catalog import read_results
    from ptrmgeo.pipeline.score import score_catalog

    names = ["N42E001.hgt", "N49E011.hgt.zip", "srtm30m_bigtujunga_utm11.tif"]
    out = "s3://dems/killscore/scores.parquet"
    cmd = [sys.executable, "-m", "ptrmgeo", "score", *[f"s3://dems/tiles/{n}" for n in names],
           "--out", out, "--model", "paper-eq1", "--realism-model", "none", "--jobs", "1"]
    env = _env(s3.env)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_when(proc, lambda: bool(s3.keys("s3://dems/killscore/scores.parquet.journal/")),
              timeout=240, what="score")
    first = read_results(out)
    assert 1 <= len(first) < 3 and (first["status"] == "ok").all()
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(first)} already done" in rerun.stdout
    final = read_results(out)
    assert list(final["id"]) == [n.split(".")[0] for n in names]
    # the rows written before the kill were not redone (same seconds, same values)
    pd.testing.assert_frame_equal(final.iloc[:len(first)].reset_index(drop=True),
                                  first.reindex(columns=final.columns))
    local = tmp_path / "local.parquet"  # the same DEMs read locally, in this process
    score_catalog([str(DEMS / n) for n in names], local, model="paper-eq1", realism=None,
                  jobs=1)
    pd.testing.assert_frame_equal(_comparable(final), _comparable(read_results(local)))


# --------------------------------------------------------------------------- errors, secrets


def test_wrong_credentials_missing_bucket_and_object_in_one_batch(strict, tmp_path, monkeypatch):
    """Each failure is one clear row naming the URL; the batch goes on; no secret leaks."""
    from ptrmgeo.io.catalog import read_results

    out = tmp_path / "scores.csv"
    urls = ["s3://strict/N42E001.hgt", "s3://no-such-bucket/other.hgt",
            "s3://strict/missing.hgt"]
    cmd = [sys.executable, "-m", "ptrmgeo", "-vv", "score", *urls, "--out", str(out),
           "--model", "paper-eq1", "--realism-model", "none", "--jobs", "1"]
    done = subprocess.run(cmd, env=_env(strict.env), capture_output=True, text=True)
    df = read_results(out).set_index("id")
    assert list(df["status"]) == ["ok", "error", "error"], done.stderr
    assert df.loc["N42E001", "ptrm"] == df.loc["N42E001", "ptrm"]  # a number
    errors = list(df["error"])[1:]
    assert errors[0] == "s3://no-such-bucket/other.hgt: bucket 'no-such-bucket' does not exist"
    assert errors[1] == "s3://strict/missing.hgt: object not found"
    secret = strict.env["AWS_SECRET_ACCESS_KEY"]
    assert secret not in done.stdout + done.stderr + out.read_text()
    # the same batch with a wrong secret: every row says the credentials were rejected
    wrong = {**strict.env, "AWS_SECRET_ACCESS_KEY": "not-the-secret-" + "x" * 24,
             "AWS_SESSION_TOKEN": "token-that-must-not-show"}
    out2 = tmp_path / "denied.csv"
    done = subprocess.run([*cmd[:-8], "--out", str(out2), *cmd[-6:]], env=_env(wrong),
                          capture_output=True, text=True)
    assert done.returncode == 1
    df = read_results(out2)
    assert list(df["status"]) == ["error"] * 3
    for url, err in zip(urls, df["error"], strict=True):
        assert err.startswith(f"{url}: access denied: the credentials were rejected"), err
    text = done.stdout + done.stderr + out2.read_text()
    for value in (wrong["AWS_SECRET_ACCESS_KEY"], wrong["AWS_SESSION_TOKEN"], secret):
        assert value not in text


def test_redaction_and_worker_settings(s3, monkeypatch):
    from ptrmgeo.errors import InputError
    from ptrmgeo.io import storage

    monkeypatch.setenv("AWS_SESSION_TOKEN", "session-token-value")
    err = storage.storage_error("s3://b/k", "denied for session-token-value <Code>"
                                "AccessDenied</Code>")
    assert isinstance(err, InputError) and "session-token-value" not in str(err)
    env = storage.worker_environment()
    assert env["AWS_S3_ENDPOINT"] == s3.endpoint.removeprefix("http://")
    assert env["AWS_HTTPS"] == "NO" and env["AWS_VIRTUAL_HOSTING"] == "FALSE"
    lines = storage.job_script_lines()
    assert f"export AWS_ENDPOINT_URL={s3.endpoint}" in lines
    text = "\n".join(lines)
    assert s3.env["AWS_SECRET_ACCESS_KEY"] not in text and "session-token-value" not in text


def test_slurm_job_script_carries_the_endpoint_not_the_secret(s3):
    pytest.importorskip("dask_jobqueue")
    from ptrmgeo.parallel import job_script

    script = job_script({"cluster": "slurm", "threads_per_worker": 1, "memory_limit": "1GiB"})
    assert f"export AWS_S3_ENDPOINT={s3.endpoint.removeprefix('http://')}" in script
    assert "export AWS_HTTPS=NO" in script
    assert s3.env["AWS_SECRET_ACCESS_KEY"] not in script


def test_process_workers_read_the_bucket(s3):
    """Workers in other processes (a LocalCluster of processes) get the same settings."""
    from distributed import Client, LocalCluster

    from ptrmgeo import open_dem

    local = float(np.nansum(open_dem(str(DEMS / "N42E001.hgt")).values))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        total = client.submit(lambda u: float(np.nansum(open_dem(u).values)),
                              "s3://dems/tiles/N42E001.hgt").result()
    assert total == local


# --------------------------------------------------------------------------- STAC API


def _stac_api(features: list[dict]) -> tuple[str, list[dict], object]:
    """A minimal STAC API (landing page, POST /search by collection and bbox) on
    127.0.0.1; returns its URL, the list of search bodies it received, and the server."""
    import threading
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    bodies: list[dict] = []

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):  # quiet
            pass

        def _send(self, doc: dict) -> None:
            data = json.dumps(doc).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_GET(self):
            root = f"http://127.0.0.1:{self.server.server_port}"
            self._send({"type": "Catalog", "id": "api", "stac_version": "1.0.0",
                        "description": "test API", "conformsTo": [
                            "https://api.stacspec.org/v1.0.0/core",
                            "https://api.stacspec.org/v1.0.0/item-search",
                            "https://api.stacspec.org/v1.0.0/item-search#query"],
                        "links": [{"rel": "self", "href": root},
                                  {"rel": "root", "href": root},
                                  {"rel": "search", "href": f"{root}/search",
                                   "type": "application/geo+json", "method": "POST"}]})

        def do_POST(self):
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            bodies.append(body)
            w, s, e, n = body.get("bbox", [-180, -90, 180, 90])
            hits = [f for f in features
                    if f["collection"] in body.get("collections", [f["collection"]])
                    and f["bbox"][0] <= e and f["bbox"][2] >= w
                    and f["bbox"][1] <= n and f["bbox"][3] >= s]
            self._send({"type": "FeatureCollection", "features": hits, "links": []})

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f"http://127.0.0.1:{server.server_port}", bodies, server


def _feature(item_id: str, href: str, bbox: list[float]) -> dict:
    w, s, e, n = bbox
    return {"type": "Feature", "stac_version": "1.0.0", "id": item_id, "collection": "srtm",
            "bbox": bbox, "geometry": {"type": "Polygon", "coordinates": [
                [[w, s], [e, s], [e, n], [w, n], [w, s]]]},
            "properties": {"datetime": "2000-02-11T00:00:00Z", "ptrm:group": "real"},
            "assets": {"data": {"href": href, "roles": ["data"]}}, "links": []}


def test_stac_api_search_is_a_catalog_source(s3):
    from ptrmgeo.cli import main
    from ptrmgeo.io.catalog import read_results, search_stac_api

    features = [_feature("N42E001", "s3://dems/tiles/N42E001.hgt", [1, 42, 2, 43]),
                _feature("N49E011", "s3://dems/tiles/N49E011.hgt.zip", [11, 49, 12, 50])]
    url, bodies, server = _stac_api(features)
    try:
        items = search_stac_api(url, collections=["srtm"], bbox=[0, 40, 5, 45],
                                query=["gsd<=90"])
        assert [(i.id, i.path, i.group) for i in items] == [
            ("N42E001", "s3://dems/tiles/N42E001.hgt", "real")]
        assert bodies[-1]["collections"] == ["srtm"] and bodies[-1]["bbox"] == [0, 40, 5, 45]
        assert bodies[-1]["query"] == {"gsd": {"lte": 90}}
        rc = main(["-q", "score", "--stac-api", url, "--collections", "srtm", "--bbox",
                   "0,40,15,55", "--out", "s3://dems/api/scores.csv", "--model", "paper-eq1",
                   "--realism-model", "none", "--jobs", "1"])
        assert rc == 0
        df = read_results("s3://dems/api/scores.csv")
        assert list(df["id"]) == ["N42E001", "N49E011"] and (df["status"] == "ok").all()
    finally:
        server.shutdown()


def test_a_profile_gives_gdal_and_obstore_the_credentials(strict, tmp_path, monkeypatch):
    """AWS_PROFILE alone (no key variables): GDAL and obstore both sign with its keys."""
    from ptrmgeo import open_dem
    from ptrmgeo.io import storage

    creds = tmp_path / "credentials"
    creds.write_text(f"[ptrm]\naws_access_key_id = {strict.env['AWS_ACCESS_KEY_ID']}\n"
                     f"aws_secret_access_key = {strict.env['AWS_SECRET_ACCESS_KEY']}\n")
    _use(monkeypatch, {"AWS_ENDPOINT_URL": strict.endpoint, "AWS_REGION": "us-east-1",
                       "AWS_PROFILE": "ptrm", "AWS_SHARED_CREDENTIALS_FILE": str(creds),
                       "AWS_CONFIG_FILE": str(tmp_path / "none")})
    dem = open_dem("s3://strict/N42E001.hgt")
    np.testing.assert_array_equal(dem.values, open_dem(str(DEMS / "N42E001.hgt")).values)
    assert storage.read_bytes("s3://strict/N42E001.hgt")[:4] == (DEMS / "N42E001.hgt"
                                                                 ).read_bytes()[:4]


def test_dems_and_catalogs_over_plain_https_urls(s3):
    """``http(s)://`` URLs (GDAL /vsicurl/, obstore's HTTP store): moto serves the
    bucket's objects to unsigned GETs too, with ranged reads, as a web server does."""
    from ptrmgeo import open_dem
    from ptrmgeo.errors import InputError
    from ptrmgeo.io.catalog import read_catalog

    s3.bucket("web")
    client = s3.client()
    for name in ("N42E001.hgt", "srtm30m_bigtujunga_utm11.tif"):  # readable by anyone
        client.put_object(Bucket="web", Key=f"tiles/{name}", ACL="public-read",
                          Body=(DEMS / name).read_bytes())
    client.put_object(Bucket="web", Key="cat/c.csv", ACL="public-read",
                      Body=b"id,path\na,../tiles/srtm30m_bigtujunga_utm11.tif\n")
    base = f"{s3.endpoint}/web"
    dem = open_dem(f"{base}/tiles/N42E001.hgt")
    np.testing.assert_array_equal(dem.values, open_dem(str(DEMS / "N42E001.hgt")).values)
    items = read_catalog(f"{base}/cat/c.csv")
    assert [i.path for i in items] == [f"{base}/tiles/srtm30m_bigtujunga_utm11.tif"]
    lazy = open_dem(items[0].path, chunks="auto")
    local = open_dem(str(DEMS / "srtm30m_bigtujunga_utm11.tif"))
    np.testing.assert_array_equal(lazy.values, local.values)
    with pytest.raises(InputError) as e:
        open_dem(f"{base}/tiles/nothere.tif")
    assert str(e.value) == f"{base}/tiles/nothere.tif: object not found"
