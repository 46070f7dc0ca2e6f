"""Dask deployment and progress (ptrmgeo.parallel, ptrmgeo.progress): real LocalCluster,
real job scripts."""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import os
import re
import socket
import sys
import time
from pathlib import Path

import dask
import dask.array as da
import numpy as np
import pytest
import xarray as xr

from ptrmgeo import parallel, progress
from ptrmgeo.errors import ParameterError, PtrmgeoError
from ptrmgeo.parallel import ClusterOptions

REPO = Path(__file__).resolve().parents[1]


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parallel.add_cluster_arguments(parser)
    return parser.parse_args(argv)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def client():
    """One in-process LocalCluster (1 worker x 2 threads) shared by this module's tests."""
    with parallel.compute_context(workers=1, threads_per_worker=2, dashboard_address=":0") as c:
        yield c


# --------------------------------------------------------------------------- options


def test_cli_options_map_to_cluster_options():
    args = _parse(["--cluster", "slurm", "--workers", "4", "--threads-per-worker", "8",
                   "--memory-limit", "32GB", "--no-progress", "--dry-run"])
    o = ClusterOptions.from_any(args)
    assert (o.cluster, o.workers, o.threads_per_worker, o.memory_limit) == ("slurm", 4, 8, "32GB")
    assert o.progress is False and o.dry_run is True and o.scheduler is None
    defaults = ClusterOptions.from_any(_parse([]))
    assert defaults == ClusterOptions()
    assert defaults.cluster == "local" and defaults.progress and not defaults.dry_run


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"cluster": "kubernetes"}, "unknown cluster kind 'kubernetes'"),
        ({"scheduler": "tcp://h:8786", "cluster": "slurm"}, "exclude each other"),
        ({"workers": 0}, "--workers must be at least 1"),
        ({"threads_per_worker": -2}, "--threads-per-worker must be at least 1"),
        ({"memory_limit": "lots"}, "--memory-limit 'lots' is not a memory size"),
        ({"memory_limit": "1KB"}, "--memory-limit '1KB' is too small"),
        ({"cluster": "none", "performance_report": "r.html"}, "--cluster none"),
        ({"performance_report": "/no/such/folder/r.html"}, "/no/such/folder does not exist"),
    ],
)
def test_bad_options_are_parameter_errors(kwargs, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        ClusterOptions(**kwargs)


def test_local_cluster_that_cannot_start_is_a_clear_error():
    with pytest.raises(PtrmgeoError, match="could not start a LocalCluster.*no-such-host"):
        with parallel.compute_context(threads_per_worker=1,
                                      dashboard_address="no-such-host.invalid:0"):
            pass  # pragma: no cover


def test_unknown_cluster_kind_from_cli_is_refused():
    with pytest.raises(SystemExit):
        _parse(["--cluster", "k8s"])


# --------------------------------------------------------------------------- dry run


def test_slurm_dry_run_prints_job_script_with_requested_resources():
    from dask.utils import parse_bytes

    out = io.StringIO()
    args = _parse(["--cluster", "slurm", "--workers", "3", "--threads-per-worker", "8",
                   "--memory-limit", "24GB", "--dry-run"])
    assert parallel.dry_run(args, out=out) == 0
    script = out.getvalue()
    assert "#SBATCH" in script
    assert "#SBATCH --cpus-per-task=8" in script
    mem = re.search(r"#SBATCH --mem=(\d+)G", script)
    assert mem is not None, script
    assert abs(int(mem.group(1)) * 2**30 - parse_bytes("24GB")) < 2**30
    assert "--nthreads 8" in script and "3 job(s)" in script
    assert parallel.PLACEHOLDER_ADDRESS in script


def test_pbs_dry_run_through_the_cli(capsys):
    from ptrmgeo.cli import main

    code = main(["cluster", "--cluster", "pbs", "--threads-per-worker", "4",
                 "--memory-limit", "8GB", "--dry-run"])
    assert code == 0
    script = capsys.readouterr().out
    found = re.search(r"#PBS -l select=1:ncpus=4:mem=(\d+)(MB|GB)", script)
    assert found, script
    mebibytes = int(found.group(1)) * (1024 if found.group(2) == "GB" else 1)
    assert abs(mebibytes * 2**20 - 8e9) < 0.05 * 8e9  # 8GB asked, in the scheduler's units


def test_dry_run_uses_the_users_jobqueue_config():
    pytest.importorskip("dask_jobqueue")
    site = {"jobqueue.slurm.cores": 6, "jobqueue.slurm.memory": "12GB",
            "jobqueue.slurm.queue": "bigmem", "jobqueue.slurm.account": "geo42"}
    with dask.config.set(site):
        script = parallel.job_script(ClusterOptions(cluster="slurm"))
    assert "#SBATCH -p bigmem" in script and "#SBATCH -A geo42" in script
    assert "#SBATCH --cpus-per-task=6" in script


def test_jobqueue_without_cores_or_memory_says_how_to_fix():
    pytest.importorskip("dask_jobqueue")
    with dask.config.set({"jobqueue.slurm.cores": None, "jobqueue.slurm.memory": None}):
        with pytest.raises(ParameterError, match="--threads-per-worker and --memory-limit"):
            parallel.job_script(ClusterOptions(cluster="slurm"))


def test_missing_dask_jobqueue_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask_jobqueue", None)
    with pytest.raises(PtrmgeoError, match="needs the dask-jobqueue package"):
        parallel.job_script(ClusterOptions(cluster="pbs", threads_per_worker=2,
                                           memory_limit="4GB"))


def test_no_dry_run_returns_none_and_context_refuses_dry_run():
    assert parallel.dry_run(_parse([])) is None
    with pytest.raises(ParameterError, match="--dry-run"):
        with parallel.compute_context(dry_run=True):
            pass  # pragma: no cover


def _fake_batch_system(bin_dir, log_dir):
    """``sbatch`` that records each job script and prints a job id; ``scancel`` that logs."""
    bin_dir.mkdir()
    sbatch = bin_dir / "sbatch"
    sbatch.write_text(  # job id = this sbatch's pid, so concurrent submissions differ
        "#!/bin/sh\n"
        f'cp "$1" "{log_dir}/job$$.sh"\n'
        'echo "Submitted batch job $$"\n'
    )
    scancel = bin_dir / "scancel"
    scancel.write_text(f'#!/bin/sh\necho "$@" >> "{log_dir}/cancelled"\n')
    for f in (sbatch, scancel):
        f.chmod(0o755)


def test_slurm_cluster_submits_jobs_and_cancels_them_even_on_error(tmp_path, monkeypatch):
    pytest.importorskip("dask_jobqueue")
    logs = tmp_path / "logs"
    logs.mkdir()
    _fake_batch_system(tmp_path / "bin", logs)
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}:{os.environ['PATH']}")
    opts = _parse(["--cluster", "slurm", "--workers", "2", "--threads-per-worker", "3",
                   "--memory-limit", "6GB", "--dashboard-address", ":0"])
    with pytest.raises(RuntimeError, match="user code failed"), \
            parallel.compute_context(opts) as c:
        deadline = time.time() + 15
        while len(list(logs.glob("job*.sh"))) < 2 and time.time() < deadline:
            time.sleep(0.1)
        scripts = sorted(logs.glob("job*.sh"))
        assert len(scripts) == 2
        text = scripts[0].read_text()
        assert "#SBATCH --cpus-per-task=3" in text and "--nthreads 3" in text
        assert c.scheduler.address.split("://")[1].split(":")[0] in text  # the real scheduler
        raise RuntimeError("user code failed")  # the jobs must still be cancelled
    cancelled = (logs / "cancelled").read_text().split()
    assert sorted(cancelled) == sorted(p.stem.removeprefix("job") for p in scripts)


def test_cluster_command_gives_up_on_queued_jobs_and_cancels_them(tmp_path, monkeypatch,
                                                                   capsys):
    pytest.importorskip("dask_jobqueue")
    from ptrmgeo.cli import main

    logs = tmp_path / "logs"
    logs.mkdir()
    _fake_batch_system(tmp_path / "bin", logs)  # jobs "queue" forever: no worker starts
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}:{os.environ['PATH']}")
    code = main(["-q", "cluster", "--cluster", "slurm", "--threads-per-worker", "1",
                 "--memory-limit", "1GB", "--dashboard-address", ":0", "--wait-workers", "1"])
    assert code == 2
    assert "no Dask worker joined within 1 s" in capsys.readouterr().err
    submitted = [p.stem.removeprefix("job") for p in logs.glob("job*.sh")]
    assert len(submitted) == 1
    assert (logs / "cancelled").read_text().split() == submitted


def test_slurm_without_sbatch_says_so(tmp_path, monkeypatch):
    pytest.importorskip("dask_jobqueue")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(PtrmgeoError, match="'sbatch' is not on PATH"):
        with parallel.compute_context(cluster="slurm", threads_per_worker=1, memory_limit="1GB"):
            pass  # pragma: no cover


# --------------------------------------------------------------------------- scheduler


def test_unreachable_scheduler_fails_quickly_naming_the_address():
    address = f"tcp://127.0.0.1:{_free_port()}"
    started = time.perf_counter()
    with pytest.raises(PtrmgeoError, match=re.escape(address)):
        with parallel.compute_context(scheduler=address, connect_timeout=1):
            pass  # pragma: no cover
    assert time.perf_counter() - started < 5


def test_unreachable_scheduler_through_the_cli(capsys):
    from ptrmgeo.cli import main

    port = _free_port()
    code = main(["cluster", "--scheduler", f"127.0.0.1:{port}", "--connect-timeout", "0.5"])
    assert code == 2
    assert f"127.0.0.1:{port}" in capsys.readouterr().err


@pytest.mark.parametrize("address", ["::::", "tcp://host-without-port", "tcp://h:port"])
def test_malformed_scheduler_address_is_a_parameter_error(address):
    with pytest.raises(ParameterError, match="is not a scheduler address"):
        with parallel.compute_context(scheduler=address):
            pass  # pragma: no cover


def test_missing_scheduler_file_is_an_input_error(tmp_path):
    with pytest.raises(PtrmgeoError, match="scheduler file does not exist"):
        with parallel.compute_context(scheduler=str(tmp_path / "scheduler.json")):
            pass  # pragma: no cover


# --------------------------------------------------------------------------- local cluster


def test_local_cluster_computes_a_sum(client):
    info = client.scheduler_info()["workers"]
    assert len(info) == 1 and next(iter(info.values()))["nthreads"] == 2
    x = da.arange(1_000_000, chunks=100_000, dtype="int64")
    out = io.StringIO()
    total = parallel.run_with_progress(x.sum(), description="sum", client=client, stream=out)
    assert int(total) == 999_999 * 1_000_000 // 2
    assert "100% Completed" in out.getvalue()


def test_existing_scheduler_by_address_and_by_scheduler_file(tmp_path):
    import json

    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        with parallel.compute_context(_parse(["--scheduler", address])) as c:
            assert c.scheduler.address == address
            assert int(parallel.run_with_progress(da.ones(8, chunks=4).sum(),
                                                  description="remote", show=False)) == 8
        assert c.status == "closed"
        assert cluster.status.name == "running"  # we close only what we opened
        scheduler_file = tmp_path / "scheduler.json"
        scheduler_file.write_text(json.dumps({"type": "Scheduler", "address": address}))
        with parallel.compute_context(scheduler=str(scheduler_file)) as c:
            assert c.scheduler.address == address


def test_closing_right_after_a_progress_bar_logs_no_error(caplog):
    from distributed import Client, LocalCluster

    with caplog.at_level(logging.ERROR):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                          dashboard_address=":0") as cluster, Client(cluster) as c:
            parallel.run_with_progress(da.ones(8, chunks=4).sum(), description="bar",
                                       client=c, stream=io.StringIO())
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR], caplog.text


def test_something_that_is_not_a_scheduler_is_named(tmp_path):
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]

    def answer_http():
        with contextlib.suppress(OSError):
            conn, _ = server.accept()
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 8)
            time.sleep(0.5)
            conn.close()

    threading.Thread(target=answer_http, daemon=True).start()
    try:
        with pytest.raises(PtrmgeoError, match=f"127.0.0.1:{port}"):
            with parallel.compute_context(scheduler=f"127.0.0.1:{port}", connect_timeout=1):
                pass  # pragma: no cover
    finally:
        server.close()
    bad = tmp_path / "scheduler.json"
    bad.write_text("{not json")
    with pytest.raises(PtrmgeoError, match="not a Dask scheduler file"):
        with parallel.compute_context(scheduler=str(bad)):
            pass  # pragma: no cover


def test_progress_summary_reports_cells_and_rate(client, caplog):
    dem = xr.DataArray(da.ones((300, 400), chunks=100, dtype="float32"), dims=("y", "x"))
    with caplog.at_level(logging.INFO, logger="ptrmgeo.progress"):
        result = parallel.run_with_progress(dem * 2, description="forms", client=client,
                                            show=False)
    assert isinstance(result, xr.DataArray) and float(result.sum()) == 2 * 120_000
    line = [r.getMessage() for r in caplog.records if r.getMessage().startswith("forms:")]
    assert len(line) == 1
    assert re.fullmatch(r"forms: computed 120,000 cells in \d+\.\d\d s \(\d+\.\d\d Mcells/s\)",
                        line[0]), line


def test_progress_with_explicit_cells_and_several_collections(client, caplog):
    a, b = da.ones(10, chunks=5), da.zeros(4, chunks=2)
    with caplog.at_level(logging.INFO, logger="ptrmgeo.progress"):
        ra, rb = parallel.run_with_progress((a, b), description="pair", client=client,
                                            show=False, cells=777)
    np.testing.assert_array_equal(ra, np.ones(10))
    np.testing.assert_array_equal(rb, np.zeros(4))
    assert any("777 cells in" in r.getMessage() for r in caplog.records)


def test_dataset_summary_counts_cells_of_the_grid(client, caplog):
    grid = (("y", "x"), da.ones((30, 70), chunks=10))
    ds = xr.Dataset({"forms": grid, "intensity": grid})
    with caplog.at_level(logging.INFO, logger="ptrmgeo.progress"):
        parallel.run_with_progress(ds, description="outputs", client=client, show=False)
    assert any(r.getMessage().startswith("outputs: computed 2,100 cells in")
               for r in caplog.records)


def test_persist_keeps_a_dask_collection(client):
    x = da.ones((100, 100), chunks=50)
    kept = parallel.run_with_progress(x + 1, description="persist", client=client,
                                      persist=True, show=False)
    assert dask.is_dask_collection(kept)
    assert float(kept.sum().compute()) == 20_000


def test_task_errors_reach_the_caller(client):
    def boom(block):
        raise ValueError("bad block")

    x = da.ones(10, chunks=5).map_blocks(boom, dtype=float)
    with pytest.raises(ValueError, match="bad block"):
        parallel.run_with_progress(x, description="boom", client=client, show=False)


def test_warm_workers_runs_once_per_worker_now_and_for_new_workers(client, tmp_path):
    log_file = tmp_path / "warm.log"

    def warm(value):
        with open(log_file, "a") as f:  # a file: the plugin's copy of fn runs unpickled
            f.write(f"{value}\n")
        return value * 2

    def calls() -> int:
        return len(log_file.read_text().split()) if log_file.exists() else 0

    results = parallel.warm_workers(client, warm, 21)
    assert list(results.values()) == [42]
    assert set(results) == set(client.scheduler_info()["workers"])
    before = calls()
    assert before >= 1
    client.cluster.scale(2)
    try:
        client.wait_for_workers(2, timeout=20)
        deadline = time.time() + 10
        while calls() <= before and time.time() < deadline:
            time.sleep(0.05)
        assert calls() > before, "a worker that joined later was not warmed"
    finally:
        client.cluster.scale(1)
        # retirement is asynchronous: leave the shared cluster settled for the next test
        deadline = time.time() + 20
        while len(client.run(lambda: None, on_error="ignore")) > 1 and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)


def test_warm_geomorphons_compiles_the_kernels_on_each_worker(client):
    pytest.importorskip("ptrmgeo.geomorphon.api", reason="geomorphons() not in this checkout")
    seconds = parallel.warm_workers(client, parallel.warm_geomorphons, search=5,
                                    outputs=("forms", "intensity"), future_workers=False)
    # the live workers now (scheduler_info() is a cached identity that may lag behind a
    # worker added or retired by an earlier test on this shared cluster)
    live = set(client.run(lambda: None))
    assert set(seconds) == live
    assert all(isinstance(s, float) and s > 0 for s in seconds.values())
    with pytest.raises(ParameterError):
        parallel.warm_geomorphons(comparison="no-such-mode")


# --------------------------------------------------------------------------- no cluster


def test_cluster_none_uses_dasks_threaded_scheduler(caplog, monkeypatch):
    monkeypatch.setattr(progress, "PROGRESS_MINIMUM_S", 0.0)
    x = da.ones((200, 50), chunks=50)
    out = io.StringIO()
    with parallel.compute_context(cluster="none", threads_per_worker=2) as c:
        assert c is None
        assert dask.config.get("scheduler") == "threads"
        assert dask.config.get("num_workers") == 2
        with caplog.at_level(logging.INFO, logger="ptrmgeo.progress"):
            doubled = parallel.run_with_progress(x * 2, description="local", stream=out)
        assert parallel.warm_workers(None, lambda: 7) == {"local": 7}
    assert isinstance(doubled, np.ndarray) and float(doubled.sum()) == 20_000
    assert "local: 100%|" in out.getvalue()  # tqdm's bar, named by the description
    assert any("local: computed 10,000 cells" in r.getMessage() for r in caplog.records)


def test_progress_into_a_log_file_is_a_few_whole_lines(monkeypatch, tmp_path):
    monkeypatch.setattr(progress, "PROGRESS_MINIMUM_S", 0.0)
    slow = dask.delayed(time.sleep)(0.6)
    log_path = tmp_path / "job.log"
    with dask.config.set(scheduler="threads"), open(log_path, "w") as log_file:
        parallel.run_with_progress(slow, description="slow", stream=log_file)
    lines = log_path.read_text().splitlines()
    assert 1 <= len(lines) <= 3, lines  # not one redraw per 0.1 s
    assert "\r" not in log_path.read_text()
    assert lines[-1].startswith("slow: 100%|") and "1/1" in lines[-1]


def test_non_dask_input_passes_through():
    arr = np.arange(6).reshape(2, 3)
    assert parallel.run_with_progress(arr, description="eager", show=False) is arr


# --------------------------------------------------------------------------- formatting


def test_throughput_summary_format():
    text = parallel.throughput_summary(2_500_000, 2.0)
    assert text == "2,500,000 cells in 2.00 s (1.25 Mcells/s)"
    assert parallel.throughput_summary(10, 0.0).endswith("(inf Mcells/s)")


def test_timer_measures_wall_time():
    with parallel.Timer() as t:
        time.sleep(0.05)
    assert 0.04 < t.seconds < 1.0
    assert t.summary(1_000).startswith("1,000 cells in 0.0")


# --------------------------------------------------------------------------- whole command


def test_cluster_command_checks_a_local_cluster_and_writes_a_report(tmp_path, capsys):
    pytest.importorskip("bokeh", reason="Dask's performance report needs bokeh")
    from ptrmgeo.cli import main

    report = tmp_path / "report.html"
    code = main(["-q", "cluster", "--threads-per-worker", "2", "--dashboard-address", ":0",
                 "--test-size", "512", "--performance-report", str(report), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert re.search(r"workers\s+1 \(2 threads", out)
    assert "numba     compiled and ran on 1/1 worker(s)" in out
    assert re.search(r"kernels   geomorphon kernels (ready on 1 worker|not available)", out)
    assert "test sum  ok: 262,144 cells" in out
    assert report.is_file() and "Dask Performance Report" in report.read_text()


def test_jobqueue_config_example_in_the_docs_works():
    pytest.importorskip("dask_jobqueue")
    import yaml

    doc = (REPO / "docs" / "cluster.md").read_text()
    example = yaml.safe_load(re.search(r"```yaml\n(.*?)```", doc, re.S).group(1))
    flat = {f"jobqueue.{kind}.{k}": v for kind, conf in example["jobqueue"].items()
            for k, v in conf.items()}
    with dask.config.set(flat):
        slurm = parallel.job_script(ClusterOptions(cluster="slurm"))
        pbs = parallel.job_script(ClusterOptions(cluster="pbs", threads_per_worker=4))
    assert "#SBATCH -p normal" in slurm and "#SBATCH --cpus-per-task=16" in slurm
    assert "source ~/venvs/ptrmgeo/bin/activate" in slurm
    assert "#PBS -q workq" in pbs and "ncpus=4" in pbs  # the option beats the config
