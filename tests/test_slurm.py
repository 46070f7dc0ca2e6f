"""A real scheduler: score, geomorphons and map on a one-node Slurm (ci/slurm.sh) with
``--cluster slurm --workers 2`` give the same results as local runs.

The Slurm is started by ``ci/slurm.sh start`` (Debian's slurm-wlm + munge, as root) unless
one answers already (``sinfo`` with ``SLURM_CONF`` set); it is stopped at the end if this
module started it. Where Slurm cannot start, the tests are skipped with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rioxarray  # noqa: F401 - registers .rio
import xarray as xr

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "ci" / "slurm.sh"
DEMS = REPO / "catalogs" / "dems"
KANG = DEMS / "srtm3_N27E088_kangchenjunga.tif"
SLURM = ["--cluster", "slurm", "--workers", "2", "--threads-per-worker", "1",
         "--memory-limit", "2GB", "--no-progress"]


def _idle(env: dict) -> bool:
    """A node that runs jobs: busy (allocated, mixed), or idle and really running one (a
    controller left behind by a killed run can report a dead slurmd's node as idle for
    minutes). A busy node is not restarted: that would kill the jobs of another test
    session sharing this Slurm."""
    try:
        out = subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True,
                             text=True, timeout=10)
        states = set(out.stdout.split())
        if out.returncode != 0 or not states & {"idle", "mixed", "allocated"}:
            return False
        if states & {"mixed", "allocated"}:
            return True
        job = subprocess.run(["srun", "--immediate=20", "-N1", "true"], env=env,
                             capture_output=True, text=True, timeout=40)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return job.returncode == 0


@pytest.fixture(scope="module")
def slurm_env():
    env = dict(os.environ)
    env.setdefault("SLURM_CONF", os.environ.get("PTRMGEO_SLURM_DIR", "/tmp/ptrmgeo-slurm")
                   + "/slurm.conf")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(":")
    started = False
    if not _idle(env):
        if shutil.which("slurmctld") is None or shutil.which("munged") is None:
            pytest.skip("Slurm is not installed (apt-get install slurm-wlm munge; "
                        "ci/slurm.sh install)")
        if os.geteuid() != 0:
            pytest.skip("starting a one-node Slurm (ci/slurm.sh start) needs root")
        subprocess.run(["bash", str(SCRIPT), "stop"], env=env, capture_output=True, timeout=60)
        run = subprocess.run(["bash", str(SCRIPT), "start"], env=env, capture_output=True,
                             text=True, timeout=180)
        if run.returncode != 0:
            pytest.skip(f"one-node Slurm did not start: {run.stderr.strip()[-500:]}")
        started = True
    yield env
    if started:
        subprocess.run(["bash", str(SCRIPT), "stop"], env=env, capture_output=True,
                       timeout=60)


def _ptrmgeo(env: dict, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """Run ptrmgeo in ``cwd`` (where sbatch leaves the jobs' slurm-<id>.out logs)."""
    out = subprocess.run([sys.executable, "-m", "ptrmgeo", "-q", *args], env=env, cwd=cwd,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    return out


def test_score_on_slurm_equals_local(slurm_env, tmp_path):
    from ptrmgeo.io.catalog import read_results

    cat = tmp_path / "cat.csv"
    tiles = ["srtm3_N27E088_kangchenjunga.tif", "srtm3_jacksboro_fault_tennessee.tif",
             "srtmgl3_boulder_creek_colorado.tif", "N42E001.hgt"]
    cat.write_text("id,path\n" + "".join(f"d{i},{DEMS / t}\n" for i, t in enumerate(tiles)))
    _ptrmgeo(slurm_env, tmp_path, "score", str(cat), "--out", str(tmp_path / "slurm.parquet"),
             "--realism-model", "none", *SLURM)
    _ptrmgeo(slurm_env, tmp_path, "score", str(cat), "--out", str(tmp_path / "local.parquet"),
             "--realism-model", "none")
    a = read_results(tmp_path / "slurm.parquet").set_index("id")
    b = read_results(tmp_path / "local.parquet").set_index("id")
    assert sorted(a.index) == sorted(b.index) and (a["status"] == "ok").all()
    np.testing.assert_array_equal(a.loc[b.index, "ptrm"].to_numpy(), b["ptrm"].to_numpy())


def test_geomorphons_on_slurm_equals_local(slurm_env, tmp_path):
    for where, extra in (("slurm", SLURM), ("local", [])):
        _ptrmgeo(slurm_env, tmp_path, "geomorphons", str(KANG), str(tmp_path / f"{where}.zarr"),
                 "--search", "5", "--chunks", "512,512", "--outputs", "forms,intensity", *extra)
    a, b = xr.open_zarr(tmp_path / "slurm.zarr"), xr.open_zarr(tmp_path / "local.zarr")
    assert a["forms"].rio.crs == b["forms"].rio.crs
    xr.testing.assert_identical(a.compute(), b.compute())


def test_map_on_slurm_equals_local(slurm_env, tmp_path):
    for where, extra in (("slurm", SLURM), ("local", [])):
        _ptrmgeo(slurm_env, tmp_path, "map", str(KANG), str(tmp_path / f"{where}.zarr"), "--window",
                 "40km", "--step", "10km", *extra)
    a, b = xr.open_zarr(tmp_path / "slurm.zarr"), xr.open_zarr(tmp_path / "local.zarr")
    assert np.isfinite(b["ptrm"].values).sum() > 50
    xr.testing.assert_identical(a.compute(), b.compute())


# --------------------------------------------------------------------------- batch jobs
# Scheduled jobs as sites run them (issue 33): job scripts from 'ptrmgeo jobscript',
# submitted with sbatch; a job array over shares, one allocation with 2 tasks.

ALL_OUTPUTS = ",".join(__import__("ptrmgeo.outputs", fromlist=["NAMES"]).NAMES)
SMALL_MAP = ["--window", "20km", "--step", "1km", "--target-res", "50", "--model",
             "paper-eq1"]
MAP_RUN = ["map", str(KANG), "{out}", *SMALL_MAP, "--no-progress"]


@pytest.fixture
def job_name(slurm_env):
    """A name for this test's jobs; whatever is left of them is cancelled at the end, and
    the test fails if a job stays queued."""
    import uuid

    name = f"ptrmgeo-test-{uuid.uuid4().hex[:8]}"
    yield name
    subprocess.run(["scancel", f"--name={name}"], env=slurm_env, capture_output=True,
                   timeout=30)
    assert _wait_gone(slurm_env, name, 90), f"jobs named {name} still queued"


def _queued(env: dict, name: str) -> list[str]:
    out = subprocess.run(["squeue", "-h", f"--name={name}", "-o", "%i %T"], env=env,
                         capture_output=True, text=True, timeout=30)
    return [line for line in out.stdout.splitlines() if line.strip()]


def _wait_gone(env: dict, name: str, seconds: float) -> bool:
    import time

    deadline = time.monotonic() + seconds
    while _queued(env, name):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.5)
    return True


def _script(env: dict, cwd: Path, name: str, system_kind: list[str], words: list[str],
            tasks: int, out: Path) -> Path:
    """'ptrmgeo jobscript ...' for ``words`` ({out} replaced), written to cwd/NAME.sh."""
    cmd = [w.replace("{out}", str(out)) for w in words]
    made = _ptrmgeo(env, cwd, "jobscript", *system_kind, "--tasks", str(tasks), "--mem",
                    "1GB", "--time", "00:08:00", "--job-name", name, "--", *cmd)
    path = cwd / f"{name}-{out.name}.sh"
    path.write_text(made.stdout)
    return path


def _sbatch(env: dict, cwd: Path, script: Path, *extra: str, wait: bool = True) -> str:
    args = ["sbatch", "--parsable", *(["--wait"] if wait else []), *extra, str(script)]
    out = subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    logs = "".join(p.read_text()[-1500:] for p in sorted(cwd.glob("*.out")))
    assert out.returncode == 0, out.stderr + logs
    return out.stdout.strip().split(";")[0]


def _files(store: Path) -> dict[str, bytes]:
    return {p.relative_to(store).as_posix(): p.read_bytes()
            for p in sorted(store.rglob("*")) if p.is_file()}


def test_array_of_three_for_score_and_map_equals_local(slurm_env, tmp_path, job_name):
    from ptrmgeo.io.catalog import read_results

    cat = tmp_path / "cat.csv"
    tiles = ["srtm3_N27E088_kangchenjunga.tif", "srtm3_jacksboro_fault_tennessee.tif",
             "srtmgl3_boulder_creek_colorado.tif", "N42E001.hgt"]
    cat.write_text("id,path\n" + "".join(f"d{i},{DEMS / t}\n" for i, t in enumerate(tiles)))
    score = ["score", str(cat), "--out", "{out}", "--realism-model", "none"]
    scores, store = tmp_path / "array.parquet", tmp_path / "array.zarr"
    jobs = [_script(slurm_env, tmp_path, job_name, ["slurm", "array"], words, 3, out)
            for words, out in ((score, scores), (MAP_RUN, store))]
    assert "#SBATCH --array=1-3" in jobs[0].read_text()
    # both arrays at once: up to 2 tasks run side by side on the 2 cores
    first = subprocess.Popen(["sbatch", "--wait", str(jobs[0])], env=slurm_env, cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _sbatch(slurm_env, tmp_path, jobs[1])
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    assert len(list(scores.glob("part-shard-*.parquet"))) == 3
    # the same commands without --shard: nothing left to do
    rerun = _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(scores)) for w in score])
    assert "0 scored, 0 failed, 0 out of scale, 4 already done" in rerun.stdout
    chunks = {p: p.stat().st_mtime_ns for p in store.rglob("*") if "/c/" in p.as_posix()}
    _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(store)) for w in MAP_RUN])
    assert {p: p.stat().st_mtime_ns for p in store.rglob("*")
            if "/c/" in p.as_posix()} == chunks
    # equal to local runs
    _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(tmp_path / "local.parquet"))
                                    for w in score])
    _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(tmp_path / "local.zarr"))
                                    for w in MAP_RUN])
    a = read_results(scores).drop(columns="seconds")
    b = read_results(tmp_path / "local.parquet").drop(columns="seconds")
    __import__("pandas").testing.assert_frame_equal(a, b)
    assert _files(store) == _files(tmp_path / "local.zarr")


def test_shard_killed_midway_and_rerun_equals_local(slurm_env, tmp_path, job_name):
    """Task 2 of a 3-task geomorphons array is killed (SIGKILL) once it has marked a
    region; its resubmission alone (sbatch --array=2) finishes the store, which then
    equals a local run."""
    import time

    from ptrmgeo.shard import split

    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_continental import mosaic_vrt

    vrt, _ = mosaic_vrt(3, tmp_path, cols=1)  # 3601 x 1201 cells
    words = ["geomorphons", str(vrt), "{out}", "--search", "20", "--chunks", "96,1201",
             "--outputs", ALL_OUTPUTS, "--no-progress"]
    store = tmp_path / "killed.zarr"
    script = _script(slurm_env, tmp_path, job_name, ["slurm", "array"], words, 3, store)
    job = _sbatch(slurm_env, tmp_path, script, "--cpus-per-task=1", wait=False)
    regions = -(-3601 // 96)
    second = set(split([1] * regions, 3)[1])
    marks = store / "_ptrmgeo" / "regions_done" / "c"
    deadline = time.monotonic() + 300
    while not (marks.is_dir() and second & {int(p.name) for p in marks.iterdir()
                                            if p.name.isdigit()}):
        assert time.monotonic() < deadline, "task 2 marked no region in 5 minutes"
        time.sleep(0.1)
    subprocess.run(["scancel", "--signal=KILL", f"{job}_2"], env=slurm_env, check=True,
                   timeout=30)
    assert _wait_gone(slurm_env, job_name, 300)
    done = {int(p.name) for p in marks.iterdir() if p.name.isdigit()}
    assert 0 < len(second & done) < len(second), "the kill did not land midway"
    _sbatch(slurm_env, tmp_path, script, "--array=2")
    local = tmp_path / "local.zarr"
    _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(local)) for w in words])
    assert _files(store) == _files(local)


def _worker_processes(token: str) -> list[int]:
    """Pids of dask workers whose command line holds ``token``."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "dask_worker" in cmd and token in cmd:
            pids.append(int(proc.name))
    return pids


def test_allocation_with_two_tasks_equals_local_and_ends_on_cancel(slurm_env, tmp_path,
                                                                   job_name):
    import time

    store = tmp_path / "alloc.zarr"
    script = _script(slurm_env, tmp_path, job_name, ["slurm", "allocation"], MAP_RUN, 2,
                     store)
    assert "#SBATCH --ntasks=2" in script.read_text()
    _sbatch(slurm_env, tmp_path, script)
    log = "".join(p.read_text() for p in tmp_path.glob(f"{job_name}-*.out"))
    assert "2 worker(s) joined" in log, log[-3000:]
    _ptrmgeo(slurm_env, tmp_path, *[w.replace("{out}", str(tmp_path / "local.zarr"))
                                    for w in MAP_RUN])
    assert _files(store) == _files(tmp_path / "local.zarr")
    # cancelled while it computes: the workers end with the job
    slow = tmp_path / "slow.zarr"
    words = ["geomorphons", str(KANG), "{out}", "--search", "40", "--chunks", "64,1201",
             "--outputs", ALL_OUTPUTS, "--no-progress"]
    script = _script(slurm_env, tmp_path, job_name, ["slurm", "allocation"], words, 2, slow)
    job = _sbatch(slurm_env, tmp_path, script, wait=False)
    deadline = time.monotonic() + 240
    marks = slow / "_ptrmgeo" / "regions_done" / "c"
    while not (marks.is_dir() and any(marks.iterdir())):
        assert time.monotonic() < deadline, "the allocation job wrote no region in 4 min"
        time.sleep(0.2)
    log = "".join(p.read_text() for p in tmp_path.glob(f"{job_name}-{job}.out"))
    address = log.split("scheduler at ")[1].split(";")[0]
    assert _worker_processes(address), "no worker process found while the job ran"
    subprocess.run(["scancel", job], env=slurm_env, check=True, timeout=30)
    assert _wait_gone(slurm_env, job_name, 120)
    deadline = time.monotonic() + 60
    while _worker_processes(address) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert _worker_processes(address) == [], f"workers of {address} outlived the job"
