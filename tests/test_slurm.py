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
    """A node says idle and really runs a job (a controller left behind by a killed run
    can report a dead slurmd's node as idle for minutes)."""
    try:
        out = subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True,
                             text=True, timeout=10)
        if out.returncode != 0 or "idle" not in out.stdout:
            return False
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
