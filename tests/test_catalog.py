"""Catalogs (CSV, STAC), results tables, and `ptrmgeo score` batches with failures and resume."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rasterio
from rasterio.transform import from_origin

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.io.catalog import ResultsTable, read_catalog, read_results
from tests.proc_helpers import kill_when

REPO = Path(__file__).resolve().parents[1]


def _forms_tif(path: Path, seed: int, size: int = 512) -> Path:
    """A uint8 forms GeoTIFF at 200 m (the calibrated scale), 0 = NULL."""
    rng = np.random.default_rng(seed)
    values = rng.choice(np.arange(1, 11), p=rng.dirichlet(np.ones(10)), size=(size, size))
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1,
                       dtype="uint8", crs="EPSG:32633", nodata=0,
                       transform=from_origin(400000, 5000000, 200, 200)) as dst:
        dst.write(values.astype(np.uint8), 1)
    return path


def _catalog(tmp_path: Path, rows: list[str], header: str = "id,path,group,category,score"):
    path = tmp_path / "cat.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def test_csv_catalog_paths_relative_to_the_file(tmp_path):
    sub = tmp_path / "dems"
    sub.mkdir()
    cat = _catalog(tmp_path, ["a,dems/a.tif,real,RG,0.7", "b,/abs/b.tif,synthetic,SR,"])
    items = read_catalog(cat)
    assert items[0].path == str(tmp_path / "dems" / "a.tif") and items[0].score == 0.7
    assert items[1].path == "/abs/b.tif" and math.isnan(items[1].score)
    assert items[1].group == "synthetic" and items[1].category == "SR"


def test_csv_catalog_bad_rows_are_all_reported(tmp_path):
    cat = _catalog(tmp_path, ["a,x.tif,real,RG,", "a,y.tif,real,RG,", "c,,real,RF,",
                              "d,z.tif,real,RF,high"])
    with pytest.raises(InputError) as err:
        read_catalog(cat)
    msg = str(err.value)
    assert "cat.csv" in msg and "line 3: duplicate id 'a' (first on line 2)" in msg
    assert "line 4: id 'c' has no path" in msg and "line 5" in msg and "'high'" in msg
    with pytest.raises(InputError, match=r"missing column\(s\) \['path'\]"):
        read_catalog(_catalog(tmp_path, ["a,real"], header="id,group"))


def test_stac_collection_and_item(tmp_path):
    import pystac

    coll = pystac.Collection("dems", "test DEMs", pystac.Extent(
        pystac.SpatialExtent([[-180, -90, 180, 90]]), pystac.TemporalExtent([[None, None]])))
    for i, role in enumerate(("data", None)):
        item = pystac.Item(f"dem{i}", None, None, pd.Timestamp("2020-01-01").to_pydatetime(),
                           {"ptrm:group": "real", "ptrm:category": "RF", "ptrm:score": 0.5 + i})
        key = "data" if role else "elevation"
        item.add_asset(key, pystac.Asset(f"./dem{i}.tif", media_type=pystac.MediaType.GEOTIFF))
        coll.add_item(item)
    coll.normalize_hrefs(str(tmp_path / "stac"))
    coll.save(pystac.CatalogType.SELF_CONTAINED)
    items = read_catalog(tmp_path / "stac" / "collection.json")
    assert [it.id for it in items] == ["dem0", "dem1"]
    assert items[0].path.endswith("dem0/dem0.tif") and Path(items[0].path).is_absolute()
    assert items[1].score == 1.5 and items[1].category == "RF"
    one = read_catalog(tmp_path / "stac" / "dem1" / "dem1.json")
    assert len(one) == 1 and one[0].id == "dem1"


def test_bundled_sample_catalogs_are_valid():
    items = read_catalog(REPO / "catalogs" / "sample.csv")
    assert len(items) >= 8 and all(Path(it.path).exists() for it in items)
    assert {it.group for it in items} == {"real"}
    assert {"RG", "RF", "RC"} <= {it.category for it in items}
    stac = read_catalog(REPO / "catalogs" / "stac" / "collection.json")
    assert len(stac) == 2 and all(Path(it.path).exists() for it in stac)


def test_results_table_resume_bookkeeping(tmp_path):
    for name in ("r.csv", "r.parquet"):
        path = tmp_path / name
        t = ResultsTable(path, ["id", "status", "ptrm", "error"])
        t.append({"id": "a", "status": "ok", "ptrm": 0.5, "error": ""})
        t.append({"id": "b", "status": "error", "ptrm": np.nan, "error": "boom"})
        again = ResultsTable(path, ["id", "status", "ptrm", "error"])
        assert again.done == {"a"}
        again.append({"id": "b", "status": "ok", "ptrm": 0.25, "error": ""})
        df = read_results(path)
        assert list(df["id"]) == ["a", "b"] and list(df["status"]) == ["ok", "ok"]
        assert df.loc[1, "ptrm"] == 0.25
    with pytest.raises(InputError, match=r"\.csv or \.parquet"):
        ResultsTable(tmp_path / "r.xlsx", ["id"])


def test_score_batch_failure_rows_and_resume(tmp_path, capsys, caplog):
    _forms_tif(tmp_path / "f1.tif", 1)
    _forms_tif(tmp_path / "f2.tif", 2)
    (tmp_path / "corrupt.tif").write_bytes(b"II*\x00 this is not a GeoTIFF" * 10)
    cat = _catalog(tmp_path, ["one,f1.tif,real,RF,0.8", "gone,missing.tif,real,RG,0.6",
                              "bad,corrupt.tif,synthetic,SR,0.1", "two,f2.tif,synthetic,SP,0.3"])
    out = tmp_path / "scores.csv"
    caplog.set_level("INFO", logger="ptrmgeo")
    rc = main(["score", str(cat), "--out", str(out), "--model", "paper-eq1"])
    assert rc == 1  # some rows failed, the batch went on
    df = read_results(out)
    assert list(df["id"]) == ["one", "gone", "bad", "two"]
    assert list(df["status"]) == ["ok", "error", "error", "ok"]
    assert "missing.tif" in df.loc[1, "error"] and "corrupt.tif" in df.loc[2, "error"]
    ok = df[df["status"] == "ok"]
    fr = ok[[f"frac_{n}" for n in PAPER_ORDER]].to_numpy()
    np.testing.assert_allclose(fr.sum(axis=1), 1.0)
    assert ok["ptrm"].notna().all() and ok[[f"G_{n}" for n in PAPER_ORDER]].notna().all().all()
    assert list(ok["score"]) == [0.8, 0.3] and list(ok["category"]) == ["RF", "SP"]
    assert (ok["input"] == "forms").all() and (ok["model"] == "paper-eq1").all()
    assert ok["search"].isna().all()  # forms given: their parameters are unknown
    assert any("1/4 one ptrm=" in r.getMessage() for r in caplog.records)
    # rerun: ok rows are skipped, failures retried; fixing a file turns its row ok
    _forms_tif(tmp_path / "missing.tif", 3)
    caplog.clear()
    rc = main(["score", str(cat), "--out", str(out), "--model", "paper-eq1"])
    df2 = read_results(out)
    assert list(df2["status"]) == ["ok", "ok", "error", "ok"]
    assert df2.loc[0, "ptrm"] == df.loc[0, "ptrm"]
    assert "2 already done" in capsys.readouterr().out
    assert not any(" one ptrm=" in r.getMessage() for r in caplog.records)


def test_score_with_fitted_model_and_parquet(tmp_path):
    paths = [_forms_tif(tmp_path / f"f{i}.tif", i, size=128) for i in range(20)]
    rng = np.random.default_rng(0)
    rows = [f"d{i},{p.name},real,RF,{rng.random():.3f}" for i, p in enumerate(paths)]
    cat = _catalog(tmp_path, rows)
    scores = tmp_path / "scores.parquet"
    main(["-q", "score", str(cat), "--out", str(scores), "--model", "paper-eq1"])
    model = tmp_path / "m.json"
    assert main(["fit", str(scores), "--target", "score", "--out", str(model),
                 "--splits", "0"]) == 0
    rescored = tmp_path / "rescored.csv"
    assert main(["-q", "score", str(cat), "--out", str(rescored), "--model", str(model)]) == 0
    df = read_results(rescored)
    assert (df["model"] == "m").all() and df["ptrm"].notna().all()
    assert read_results(scores)["ptrm"].dtype.kind == "f"


def test_score_with_swapped_reference(tmp_path):
    import json

    _forms_tif(tmp_path / "f.tif", 5, size=128)
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps({"lo": {n: 0.0 for n in PAPER_ORDER},
                               "hi": {n: 1.0 for n in PAPER_ORDER}}))
    out = tmp_path / "s.csv"
    assert main(["-q", "score", str(tmp_path / "f.tif"), "--out", str(out),
                 "--reference", str(ref), "--model", "paper-eq1"]) == 0
    row = read_results(out).iloc[0]
    fr = np.array([row[f"frac_{n}"] for n in PAPER_ORDER])
    eq1 = np.array([3.55, 1.75, 25.12, 9.61, 7.59, 6.71, 9.02, 7.31, 28.95, 7.63])
    assert row["ptrm"] == pytest.approx((-38.02 + fr @ eq1) / 69.96)
    assert main(["-q", "score", str(tmp_path / "f.tif"), "--out", str(out), "--reference",
                 str(ref), "--model", str(ref)]) == 2


@pytest.mark.skipif(importlib.util.find_spec("ptrmgeo.geomorphon.api") is None,
                    reason="ptrmgeo.geomorphons not available yet")
def test_score_real_dems_from_the_stac_sample(tmp_path):
    out = tmp_path / "stac_scores.parquet"
    assert main(["-q", "score", str(REPO / "catalogs" / "stac" / "collection.json"),
                 "--out", str(out)]) == 0
    df = read_results(out)
    assert list(df["id"]) == ["kangchenjunga", "big_tujunga"]
    assert (df["status"] == "ok").all() and (df["input"] == "dem").all()
    assert (df["search"] == 3).all() and (df["target_res"] == 200.0).all()
    assert df.loc[1, "notes"].count("far from the calibrated") == 1  # 180 x 96 cells
    assert df["ptrm"].between(-0.55, 1.0).all()


def test_score_on_a_local_dask_cluster_matches_in_process(tmp_path):
    paths = [_forms_tif(tmp_path / f"f{i}.tif", 10 + i, size=64) for i in range(4)]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["-q", "score", *map(str, paths), "--out", str(a), "--model", "paper-eq1"]) == 0
    assert main(["-q", "score", *map(str, paths), "--out", str(b), "--model", "paper-eq1",
                 "--cluster", "local",
                 "--workers", "2", "--threads-per-worker", "1"]) == 0
    da, db = read_results(a).set_index("id"), read_results(b).set_index("id")
    assert sorted(db.index) == sorted(da.index)
    pd.testing.assert_series_equal(da["ptrm"], db.loc[da.index, "ptrm"])


def test_parquet_journal_survives_a_kill(tmp_path):
    path = tmp_path / "r.parquet"
    t = ResultsTable(path, ["id", "status", "ptrm"], rewrite_seconds=3600)
    t.append({"id": "a", "status": "ok", "ptrm": 0.5})
    t.append({"id": "b", "status": "ok", "ptrm": np.float64(0.25)})
    # no close(): as if killed; the rows are in the journal, a torn last line is ignored
    journal = tmp_path / "r.parquet.journal.jsonl"
    with open(journal, "a") as fh:
        fh.write('{"id": "c", "stat')
    df = read_results(path)
    assert list(df["id"]) == ["a", "b"] and df["ptrm"].tolist() == [0.5, 0.25]
    again = ResultsTable(path, ["id", "status", "ptrm"])
    assert again.done == {"a", "b"} and not journal.exists() and path.exists()
    with again:
        again.append({"id": "c", "status": "error", "ptrm": np.nan})
    assert not journal.exists()
    assert list(read_results(path)["status"]) == ["ok", "ok", "error"]


def test_score_catalog_library_entry_point_and_out_of_scale(tmp_path, monkeypatch):
    import ptrmgeo
    import ptrmgeo.pipeline.score as scoring
    from ptrmgeo.errors import OutOfScaleError

    paths = [_forms_tif(tmp_path / f"f{i}.tif", 30 + i, size=64) for i in range(5)]
    cat = _catalog(tmp_path, [f"d{i},{p.name},real,RF," for i, p in enumerate(paths)])
    one = ptrmgeo.score_catalog(cat, tmp_path / "a.parquet", model="paper-eq1", realism=None,
                                jobs=1)
    two = ptrmgeo.score_catalog(cat, tmp_path / "b.parquet", model="paper-eq1", realism=None,
                                jobs=2)
    assert (one.ok, two.ok, one.failed, one.skipped) == (5, 5, 0, 0) and two.dems_per_s > 0
    a, b = read_results(tmp_path / "a.parquet"), read_results(tmp_path / "b.parquet")
    assert list(b["id"]) == [f"d{i}" for i in range(5)]  # catalog order, not completion
    pd.testing.assert_series_equal(a["ptrm"], b["ptrm"])
    # each DEM keeps its own scale notes in worker processes (threads lost them)
    assert a["notes"].str.contains("far from the calibrated").all()
    pd.testing.assert_series_equal(a["notes"], b["notes"])
    again = ptrmgeo.score_catalog(cat, tmp_path / "b.parquet", model="paper-eq1", realism=None)
    assert again.skipped == 5 and again.ok == 0 and "5 already done" in str(again)

    real = scoring.ptrm

    def too_coarse(path, **kw):
        if str(path).endswith("f2.tif"):
            raise OutOfScaleError(f"{path}: cells of 1000 m are coarser than 200 m")
        return real(path, **kw)

    monkeypatch.setattr(scoring, "ptrm", too_coarse)  # the function score_catalog calls
    s = ptrmgeo.score_catalog(cat, tmp_path / "c.csv", model="paper-eq1", realism=None)
    df = read_results(tmp_path / "c.csv")
    assert s.out_of_scale == 1 and s.failed == 0
    assert df.loc[2, "status"] == "out_of_scale" and "coarser than 200 m" in df.loc[2, "error"]


def test_score_killed_mid_catalog_resumes_to_the_same_table(tmp_path):
    import os
    import subprocess
    import sys

    paths = [_forms_tif(tmp_path / f"f{i}.tif", 50 + i, size=256) for i in range(40)]
    cat = _catalog(tmp_path, [f"d{i},{p.name},real,RF," for i, p in enumerate(paths)])
    out = tmp_path / "s.parquet"
    journal = tmp_path / "s.parquet.journal.jsonl"
    cmd = [sys.executable, "-m", "ptrmgeo", "-q", "score", str(cat), "--out", str(out),
           "--model", "paper-eq1", "--realism-model", "none", "--jobs", "1"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_when(proc, lambda: journal.exists() and journal.read_text().count("\n") >= 3,
              timeout=120, what="score")
    partial = read_results(out)
    assert 3 <= len(partial) < 40  # killed midway, the rows so far readable
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    clean = tmp_path / "clean.parquet"
    assert main(["-q", "score", str(cat), "--out", str(clean), "--model", "paper-eq1",
                 "--realism-model", "none"]) == 0
    a, b = read_results(out), read_results(clean)
    assert list(a["id"]) == list(b["id"]) == [f"d{i}" for i in range(40)]
    pd.testing.assert_series_equal(a["ptrm"], b["ptrm"])
    assert not journal.exists()
