"""--shard K/N (job arrays), regions in order, job scripts, and score resumes that refuse
other settings; on this machine, tasks as processes (tests/test_slurm.py: on Slurm)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ptrmgeo.batchscript import JobSpec, batch_script
from ptrmgeo.cli import main
from ptrmgeo.errors import ParameterError
from ptrmgeo.io.catalog import read_results
from ptrmgeo.shard import Shard, parse_shard, split
from tests.proc_helpers import kill_when

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"
KANG = DEMS / "srtm3_N27E088_kangchenjunga.tif"
TILES = ["srtm3_N27E088_kangchenjunga.tif", "srtm3_jacksboro_fault_tennessee.tif",
         "srtmgl3_boulder_creek_colorado.tif", "N42E001.hgt"]
#: columns that differ between two runs of the same DEM (timing) or say how it was run
VOLATILE = ["seconds"]


def _store_files(store: Path) -> dict[str, bytes]:
    """Every file of a Zarr store, metadata and markers included, by relative path."""
    out = {}
    for root, _, names in os.walk(store):
        for n in names:
            p = Path(root) / n
            out[p.relative_to(store).as_posix()] = p.read_bytes()
    return out


def _ptrmgeo(*args: str, cwd: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "ptrmgeo", "-q", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


# --------------------------------------------------------------------------- K/N


def test_parse_shard_forms(monkeypatch):
    assert parse_shard("2/3") == Shard(2, 3)
    assert parse_shard(" 3 / 3 ") == Shard(3, 3)
    # an array task's id is K whatever the environment says (a task resubmitted alone,
    # sbatch --array=2, does the same share as in the whole array)
    monkeypatch.setenv("SLURM_ARRAY_TASK_ID", "2")
    monkeypatch.setenv("SLURM_ARRAY_TASK_MIN", "2")
    assert parse_shard("2/3") == Shard(2, 3)


@pytest.mark.parametrize("text, message", [
    ("0/3", r"K counts from 1.*SLURM_ARRAY_TASK_ID \+ 1"), ("4/3", "within 1..3"),
    ("/3", "expected K/N"),
    ("2/", "expected K/N"), ("a/b", "expected K/N"), ("1/0", "at least 1")])
def test_parse_shard_refuses(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_shard(text)


def test_bad_shard_on_the_command_line_names_it(capsys):
    with pytest.raises(SystemExit):
        main(["score", "x.csv", "--out", "x.parquet", "--shard", "0/3"])
    assert "K counts from 1" in capsys.readouterr().err


def test_split_is_contiguous_balanced_and_covers_everything():
    rng = np.random.default_rng(3)
    for _ in range(50):
        sizes = rng.integers(1, 100, rng.integers(1, 40)).tolist()
        n = int(rng.integers(1, 8))
        shares = split(sizes, n)
        flat = [i for s in shares for i in s]
        assert flat == list(range(len(sizes)))  # each item once, contiguous, in order
        assert shares == split(sizes, n)  # deterministic
        loads = [sum(sizes[i] for i in s) for s in shares]
        # no share exceeds its fair part by more than its largest item
        assert max(loads) <= sum(sizes) / n + max(sizes)
    assert split([10, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1], 2) == [[0], list(range(1, 11))]


# --------------------------------------------------------------------------- score


@pytest.fixture
def catalog(tmp_path):
    cat = tmp_path / "cat.csv"
    cat.write_text("id,path\n" + "".join(f"d{i},{DEMS / t}\n" for i, t in enumerate(TILES)))
    return cat


def test_score_shards_at_once_equal_a_local_run_and_the_rerun_scores_nothing(catalog,
                                                                              tmp_path):
    common = ["--realism-model", "none", "--model", "paper-eq1"]
    out = tmp_path / "sharded.parquet"
    procs = [_ptrmgeo("score", str(catalog), "--out", str(out), "--shard", f"{k}/3", *common,
                      cwd=tmp_path) for k in (1, 2, 3)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
    parts = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert parts == [f"part-shard-00{k}-of-003.parquet" for k in (1, 2, 3)]
    assert main(["-q", "score", str(catalog), "--out", str(tmp_path / "local.parquet"),
                 *common]) == 0
    # the unsharded rerun finds everything done
    again = _ptrmgeo("score", str(catalog), "--out", str(out), *common, cwd=tmp_path)
    text, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert "0 scored, 0 failed, 0 out of scale, 4 already done" in text
    assert not (out / "part-unsharded.parquet").exists()
    a = read_results(out).drop(columns=VOLATILE)
    b = read_results(tmp_path / "local.parquet").drop(columns=VOLATILE)
    # the dataset reads as one table (pandas / pyarrow too), rows in catalog order
    assert len(__import__("pandas").read_parquet(out)) == 4
    __import__("pandas").testing.assert_frame_equal(a, b)


def test_score_unsharded_run_does_only_the_missing_shard(catalog, tmp_path):
    common = ["--realism-model", "none", "--model", "paper-eq1"]
    out = tmp_path / "s.parquet"
    assert main(["-q", "score", str(catalog), "--out", str(out), "--shard", "2/2",
                 *common]) == 0
    done = set(read_results(out)["id"])
    assert 0 < len(done) < 4
    assert main(["-q", "score", str(catalog), "--out", str(out), *common]) == 0
    rest = read_results(out / "part-unsharded.parquet")
    assert set(rest["id"]) == {f"d{i}" for i in range(4)} - done
    assert sorted(read_results(out)["id"]) == [f"d{i}" for i in range(4)]


def test_score_shard_needs_a_parquet_dataset(catalog, tmp_path):
    with pytest.raises(ParameterError, match="give --out NAME.parquet"):
        _score_api(catalog, tmp_path / "x.csv", shard=Shard(1, 2))
    (tmp_path / "one.parquet").write_bytes(b"")
    with pytest.raises(ParameterError, match="one-file table"):
        _score_api(catalog, tmp_path / "one.parquet", shard=Shard(1, 2))


def _score_api(catalog, out, **kw):
    from ptrmgeo.pipeline.score import score_catalog

    return score_catalog([str(catalog)], out, model="paper-eq1", realism=None, **kw)


def test_score_resume_with_other_settings_refuses_and_rescore_replaces(catalog, tmp_path,
                                                                       capsys):
    """Issue 32: a rerun into a table scored with another model appended its rows."""
    out = tmp_path / "s.csv"
    one = tmp_path / "one.csv"
    one.write_text(catalog.read_text().splitlines()[0] + "\n"
                   + catalog.read_text().splitlines()[1] + "\n")
    assert main(["-q", "score", str(one), "--out", str(out), "--realism-model", "none",
                 "--model", "paper-eq1"]) == 0
    for other in (["--model", "paper-eq2"], ["--model", "paper-eq1", "--search", "7"],
                  ["--model", "paper-eq1", "--target-res", "300"]):
        code = main(["-q", "score", str(one), "--out", str(out), "--realism-model", "none",
                     *other])
        err = capsys.readouterr().err
        assert code == 2, other
        assert "other settings" in err and "--rescore" in err and "new --out" in err
    assert "model: 'paper-eq1' there, 'paper-eq2' now" in _refusal(one, out, capsys)
    assert len(read_results(out)) == 1 and read_results(out)["model"].iloc[0] == "paper-eq1"
    # the same settings resume; --rescore replaces the rows with the new model's
    assert main(["-q", "score", str(one), "--out", str(out), "--realism-model", "none",
                 "--model", "paper-eq1"]) == 0
    assert "1 already done" in capsys.readouterr().out
    assert main(["-q", "score", str(one), "--out", str(out), "--realism-model", "none",
                 "--model", "paper-eq2", "--rescore"]) == 0
    table = read_results(out)
    assert len(table) == 1 and table["model"].iloc[0] == "paper-eq2"
    settings = json.loads(table["settings"].iloc[0])
    assert settings["model"] == "paper-eq2" and settings["realism_model"] is None


def _refusal(one, out, capsys) -> str:
    main(["-q", "score", str(one), "--out", str(out), "--realism-model", "none",
          "--model", "paper-eq2"])
    return capsys.readouterr().err


# --------------------------------------------------------------------------- Zarr


@pytest.mark.parametrize("command", ["geomorphons", "map"])
def test_zarr_shards_at_once_equal_a_local_run_bit_for_bit(command, tmp_path):
    if command == "geomorphons":
        args = [str(KANG), "{out}", "--search", "5", "--chunks", "128,256",
                "--outputs", "forms,intensity"]
    else:
        # 50 m cells, 1 km steps: blocks of 1040 rows, 3 regions
        args = [str(KANG), "{out}", "--window", "20km", "--step", "1km", "--target-res",
                "50", "--model", "paper-eq1"]
    out = tmp_path / "sharded.zarr"
    local = tmp_path / "local.zarr"
    procs = [_ptrmgeo(command, *[a.replace("{out}", str(out)) for a in args],
                      "--shard", f"{k}/3", cwd=tmp_path) for k in (1, 2, 3)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
    assert main(["-q", command, *[a.replace("{out}", str(local)) for a in args]]) == 0
    marks = sorted((out / "_ptrmgeo" / "regions_done" / "c").iterdir())
    assert len(marks) >= 2  # map: 2 regions for 3 shards, one shard has none
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert main(["-q", command, *[a.replace("{out}", str(out)) for a in args]]) == 0
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    # the unsharded rerun computed nothing: no chunk or marker file was written again
    assert {p for p in after if "/c/" in p.as_posix() and after[p] != before.get(p)} == set()
    assert _store_files(out) == _store_files(local)
    xr.testing.assert_identical(xr.open_zarr(out).compute(), xr.open_zarr(local).compute())


def test_shard_with_overwrite_or_geotiff_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="--overwrite cannot go with --shard"):
        from ptrmgeo.io.zarr_store import write_zarr

        write_zarr(xr.Dataset({"forms": (("y", "x"), np.ones((4, 4), "u1"))}),
                   tmp_path / "a.zarr", params={}, overwrite=True, shard=Shard(1, 2))
    assert main(["map", str(KANG), str(tmp_path / "m.tif"), "--shard", "1/2"]) == 2


def test_shard_with_zones_or_an_object_store_is_refused_plainly(tmp_path, capsys):
    """Not supported yet: one clear error each, before any work (the object store is not
    reached: no server is needed for the refusal)."""
    from ptrmgeo.io.zarr_store import write_zarr

    assert main(["map", str(KANG), str(tmp_path / "z.zarr"), "--zones", "2",
                 "--shard", "1/2"]) == 2
    assert "--shard cannot go with --zones" in capsys.readouterr().err
    assert not (tmp_path / "z.zarr").exists()
    with pytest.raises(ParameterError, match="--shard writes a local"):
        write_zarr(xr.Dataset({"forms": (("y", "x"), np.ones((4, 4), "u1"))}),
                   "s3://no-such-bucket/out.zarr", params={}, shard=Shard(1, 2))


def test_regions_complete_in_order(tmp_path):
    """At most ``in_flight`` regions run at a time, started in order: region i is marked
    before region i + in_flight starts, on the threaded and on the distributed
    scheduler; the result equals an all-at-once write."""
    from distributed import Client, LocalCluster

    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.io.zarr_store import write_zarr

    dem = open_dem(KANG, chunks=(64, 1201))
    forms = geomorphons(dem, search=4)
    write_zarr(forms, tmp_path / "all.zarr", params={}, progress=False, in_flight=1000)
    reference = _store_files(tmp_path / "all.zarr")

    def marked_order(store: Path) -> list[int]:
        folder = store / "_ptrmgeo" / "regions_done" / "c"
        return [int(p.name) for p in sorted(folder.iterdir(),
                                             key=lambda p: p.stat().st_mtime_ns)]

    for where in ("threads", "distributed"):
        store = tmp_path / f"{where}.zarr"
        if where == "threads":
            write_zarr(forms, store, params={}, progress=False, in_flight=2)
        else:
            with LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                              dashboard_address=None) as c, Client(c):
                write_zarr(forms, store, params={}, progress=False, in_flight=2)
        order = marked_order(store)
        assert sorted(order) == list(range(19))
        # region i is marked no later than two places after its turn
        assert all(abs(pos - i) <= 2 for pos, i in enumerate(order)), (where, order)
        got = _store_files(store)
        assert got == reference, where


def test_kill_midway_on_a_local_cluster_keeps_the_finished_regions(tmp_path):
    """``geomorphons`` to Zarr on a LocalCluster (the default deployment), SIGKILLed once
    a few regions are marked: the marked regions are the first ones (a kill loses at most
    the two in flight), and the rerun writes exactly the unmarked regions' markers and
    chunks, none of the finished ones, ending equal to an uninterrupted run."""
    import time

    args = ["geomorphons", str(KANG), "{out}", "--search", "12", "--chunks", "64,1201",
            "--cluster", "local", "--threads-per-worker", "2", "--no-progress"]
    regions = 19  # 1201 rows in chunk rows of 64, one region each
    store = tmp_path / "killed.zarr"
    marks = store / "_ptrmgeo" / "regions_done" / "c"

    def marked() -> set[int]:
        return {int(p.name) for p in marks.iterdir() if p.name.isdigit()} \
            if marks.is_dir() else set()

    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(  # not -q: its log names the deployment
        [sys.executable, "-m", "ptrmgeo", *[a.replace("{out}", str(store)) for a in args]],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    kill_when(proc, lambda: len(marked()) >= 4, timeout=240, poll=0.005, what="the run")
    _, err = proc.communicate(timeout=30)
    assert "LocalCluster" in err  # the kill hit a run on the distributed scheduler
    kept = marked()
    assert 4 <= len(kept) < regions
    # in order: below the last marked region at most the two in flight are missing
    assert len(set(range(max(kept) + 1)) - kept) <= 2, sorted(kept)

    start = time.time_ns()
    rerun = _ptrmgeo(*[a.replace("{out}", str(store)) for a in args], cwd=tmp_path)
    _, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err[-2000:]
    rewritten = {p.relative_to(store).parts for p in store.rglob("*")
                 if p.is_file() and "c" in p.relative_to(store).parts
                 and p.stat().st_mtime_ns >= start}
    redone = {int(parts[-1]) for parts in rewritten if parts[0] == "_ptrmgeo"}
    assert redone == set(range(regions)) - kept
    # chunk files written again: only in the unmarked regions' chunk rows (row = region)
    rows = {int(parts[2]) for parts in rewritten if parts[0] != "_ptrmgeo"}
    assert rows and rows <= set(range(regions)) - kept, (sorted(rows), sorted(kept))
    clean = tmp_path / "clean.zarr"
    assert main(["-q", *[a.replace("{out}", str(clean)) for a in args]]) == 0
    assert _store_files(store) == _store_files(clean)


# --------------------------------------------------------------------------- scripts


def test_job_scripts(tmp_path):
    text = batch_script("slurm", "array", ["ptrmgeo", "map", "tiles/*.hgt", "o.zarr"],
                        JobSpec(tasks=5, cpus=4, memory="8GiB", max_running=2),
                        workdir=tmp_path, python="/opt/py/bin/python")
    assert "#SBATCH --array=1-5%2" in text and "#SBATCH --cpus-per-task=4" in text
    assert "#SBATCH --mem=8192M" in text and f"cd {tmp_path}" in text
    assert ("/opt/py/bin/python -m ptrmgeo map 'tiles/*.hgt' o.zarr --shard "
            '"$SLURM_ARRAY_TASK_ID/5"') in text
    text = batch_script("pbs", "allocation", ["score", "c.csv", "--out", "s.parquet"],
                        JobSpec(tasks=3, cpus=2, memory="4GiB"), python="python")
    assert "#PBS -l select=3:ncpus=2:mem=4096mb" in text
    assert text.rstrip().endswith("python -m ptrmgeo score c.csv --out s.parquet "
                                  "--cluster allocation")
    text = batch_script("pbs", "array", ["geomorphons", "d.vrt", "f.zarr"], JobSpec(tasks=2))
    assert "#PBS -J 1-2" in text and '--shard "$PBS_ARRAY_INDEX/2"' in text
    for kind, words, message in (("array", ["fit", "x.csv"], "cannot be split"),
                                 ("array", ["map", "a", "b", "--shard", "1/2"], "adds --shard"),
                                 ("allocation", ["map", "a", "b", "--cluster", "local"],
                                  "adds --cluster allocation"),
                                 ("array", [], "give the ptrmgeo command")):
        with pytest.raises(ParameterError, match=message):
            batch_script("slurm", kind, words)


def test_jobscript_command_line(capsys):
    assert main(["jobscript", "slurm", "allocation", "--tasks", "2", "--", "map", "a.tif",
                 "b.zarr", "--window", "40km"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("#!/bin/bash\n#SBATCH") and "#SBATCH --ntasks=2" in out
    assert "map a.tif b.zarr --window 40km --cluster allocation" in out


def test_allocation_outside_a_job_says_so(monkeypatch):
    from ptrmgeo.parallel import compute_context

    for var in ("SLURM_JOB_ID", "PBS_JOBID"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(ParameterError, match="runs inside a batch job"):
        with compute_context(cluster="allocation"):
            pass
