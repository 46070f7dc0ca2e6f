"""``--cluster allocation``: a Dask cluster inside the batch job that runs the command.

A scheduled job (cron or a workflow manager calling ``sbatch`` / ``qsub``) runs whole
inside its allocation; nothing may stay behind on a login node. With
``--cluster allocation`` the command, run by the job's batch step:

1. starts a Dask scheduler in this process (:class:`distributed.LocalCluster` with no
   workers of its own, listening where the other nodes reach it: the ``interface`` of the
   user's ``jobqueue.slurm`` / ``jobqueue.pbs`` Dask config, else this host's name);
2. starts one ``dask worker`` per task of the allocation through the batch system's own
   launcher, the documented way of running Dask on an HPC allocation
   (``srun dask worker ADDRESS`` on Slurm, ``pbsdsh -u`` on PBS: one per node);
3. waits for the workers, runs the command on them, and at the end, on an error or when
   the job is cancelled (SIGTERM, as ``scancel`` / ``qdel`` send it) closes the client and
   the scheduler and ends the launcher step, so no worker outlives the command.

Sizes come from the allocation (``--workers``, ``--threads-per-worker`` and
``--memory-limit`` override them): Slurm's ``SLURM_NTASKS``, ``SLURM_CPUS_PER_TASK`` and
``SLURM_MEM_PER_CPU`` / ``SLURM_MEM_PER_NODE``; PBS's ``PBS_NODEFILE`` (unique nodes) and
``NCPUS``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from ptrmgeo.errors import ParameterError, PtrmgeoError

log = logging.getLogger(__name__)

#: seconds to wait for the allocation's workers to join
WORKERS_TIMEOUT_S = 300.0
#: seconds the launcher step gets to end after the workers were told to close
STOP_GRACE_S = 20.0


@dataclass(frozen=True)
class Allocation:
    """The batch job this process runs in, and the workers to start on it."""

    system: str  #: "slurm" or "pbs"
    job_id: str
    workers: int
    threads: int
    memory: str | None  #: per worker, dask byte notation; None: the worker's own default

    def launcher(self, address: str, extra: list[str] | None = None) -> list[str]:
        """The command that starts the workers on the allocation's tasks."""
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address,
                  "--nworkers", "1", "--nthreads", str(self.threads), "--no-nanny",
                  "--death-timeout", "60", *(extra or [])]
        if self.memory is not None:
            worker += ["--memory-limit", self.memory]
        if self.system == "slurm":
            return ["srun", f"--ntasks={self.workers}", f"--cpus-per-task={self.threads}",
                    "--kill-on-bad-exit=1", "--export=ALL", *worker]
        return ["pbsdsh", "-u", "--", *worker]


def detect(env: Mapping[str, str] | None = None) -> str:
    """"slurm" or "pbs": the batch system of the job this process runs in."""
    env = os.environ if env is None else env
    if env.get("SLURM_JOB_ID"):
        return "slurm"
    if env.get("PBS_JOBID"):
        return "pbs"
    raise ParameterError(
        "--cluster allocation runs inside a batch job (sbatch or qsub): this process has no "
        "SLURM_JOB_ID or PBS_JOBID. Submit the command in a job script ('ptrmgeo jobscript "
        "slurm allocation -- COMMAND' prints one), or use --cluster slurm|pbs from a login "
        "node")


def _int(env: Mapping[str, str], name: str) -> int | None:
    text = env.get(name, "").strip()
    return int(text) if text.isdigit() else None


def from_environment(options: Any, env: Mapping[str, str] | None = None) -> Allocation:
    """The :class:`Allocation` of this job, sized by the batch system and ``options``
    (a :class:`ptrmgeo.parallel.options.ClusterOptions`)."""
    env = os.environ if env is None else env
    system = detect(env)
    if system == "slurm":
        workers = options.workers or _int(env, "SLURM_NTASKS") or 1
        threads = options.threads_per_worker or _int(env, "SLURM_CPUS_PER_TASK") or 1
        memory = options.memory_limit
        if memory is None and _int(env, "SLURM_MEM_PER_CPU"):
            memory = f"{_int(env, 'SLURM_MEM_PER_CPU') * threads}MiB"
        elif memory is None and _int(env, "SLURM_MEM_PER_NODE"):
            nodes = _int(env, "SLURM_JOB_NUM_NODES") or 1
            per_node = -(-workers // nodes)
            memory = f"{_int(env, 'SLURM_MEM_PER_NODE') // per_node}MiB"
        return Allocation("slurm", env["SLURM_JOB_ID"], workers, threads, memory)
    nodes = 1
    nodefile = env.get("PBS_NODEFILE")
    if nodefile and os.path.isfile(nodefile):
        with open(nodefile, encoding="utf-8") as fh:
            nodes = len({line.strip() for line in fh if line.strip()}) or 1
    threads = options.threads_per_worker or _int(env, "NCPUS") or 1
    if options.workers not in (None, nodes):
        log.warning("--workers %d ignored on PBS: pbsdsh -u starts one worker per node (%d)",
                    options.workers, nodes)
    return Allocation("pbs", env["PBS_JOBID"], nodes, threads, options.memory_limit)


def describe(options: Any) -> str:
    """What :func:`start` would run here, in words (for ``--dry-run``)."""
    try:
        alloc = from_environment(options)
    except ParameterError as exc:
        return f"--cluster allocation: {exc}"
    command = shlex.join(alloc.launcher("tcp://SCHEDULER:PORT"))
    return (f"would start a Dask scheduler in this {alloc.system} job ({alloc.job_id}) and "
            f"{alloc.workers} worker(s) x {alloc.threads} thread(s) with:\n{command}")


def _host(system: str) -> dict[str, Any]:
    import dask

    interface = dask.config.get(f"jobqueue.{system}.interface", None)
    if interface:
        return {"interface": interface}
    return {"host": socket.gethostname()}


@contextlib.contextmanager
def _cancel_as_exit() -> Iterator[None]:
    """SIGTERM (``scancel``, ``qdel``) raises SystemExit here, so cleanup runs."""
    def handler(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def start(options: Any, stack: contextlib.ExitStack, close: Any) -> Any:
    """Scheduler here, workers on the allocation's tasks; all closed by ``stack``.

    ``close(obj, what)`` closes a Dask object without hiding the error being raised
    (:func:`ptrmgeo.parallel.deployment._close`). Returns the :class:`distributed.Client`.
    """
    from distributed import Client, LocalCluster

    alloc = from_environment(options)
    stack.enter_context(_cancel_as_exit())
    kwargs: dict[str, Any] = {"n_workers": 0, "processes": False, "protocol": "tcp://",
                              "scheduler_port": 0,
                              "dashboard_address": options.dashboard_address,
                              **_host(alloc.system)}
    try:
        cluster = LocalCluster(**kwargs)
    except (RuntimeError, OSError, ValueError, TypeError) as exc:
        raise PtrmgeoError(f"--cluster allocation: could not start the scheduler here: "
                           f"{exc}") from exc
    stack.callback(close, cluster, "scheduler")
    address = cluster.scheduler_address
    command = alloc.launcher(address)
    log.info("%s job %s: scheduler at %s; starting %d worker(s) x %d thread(s): %s",
             alloc.system, alloc.job_id, address, alloc.workers, alloc.threads,
             shlex.join(command))
    try:
        launcher = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
    except OSError as exc:
        raise PtrmgeoError(f"--cluster allocation: could not run {command[0]!r} "
                           f"({exc}); is this a {alloc.system} job?") from exc
    stack.callback(_stop, launcher)
    client = Client(cluster)
    stack.callback(_shutdown_workers, client, close)
    _wait_for_workers(client, launcher, alloc.workers)
    log.info("%d worker(s) joined", alloc.workers)
    return client


def _wait_for_workers(client: Any, launcher: subprocess.Popen, n: int) -> None:
    deadline = time.monotonic() + WORKERS_TIMEOUT_S
    while len(client.scheduler_info().get("workers", {})) < n:
        if launcher.poll() is not None:
            raise PtrmgeoError(f"--cluster allocation: the worker launcher ended with status "
                               f"{launcher.returncode} before {n} worker(s) joined (see the "
                               "job's log)")
        if time.monotonic() > deadline:
            raise PtrmgeoError(f"--cluster allocation: only "
                               f"{len(client.scheduler_info().get('workers', {}))} of {n} "
                               f"worker(s) joined within {WORKERS_TIMEOUT_S:g} s")
        time.sleep(0.2)


def _shutdown_workers(client: Any, close: Any) -> None:
    """Tell the workers to close, then close the client (the scheduler closes after)."""
    with contextlib.suppress(Exception):  # all of them: without a list it picks a few
        workers = list(client.scheduler_info().get("workers", {}))
        client.retire_workers(workers=workers, close_workers=True, remove=True)
    close(client, "client")


def _stop(launcher: subprocess.Popen) -> None:
    """End the launcher step: let it finish, else SIGTERM its session, then SIGKILL."""
    try:
        launcher.wait(STOP_GRACE_S)
        return
    except subprocess.TimeoutExpired:
        pass
    for sig, wait in ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(launcher.pid, sig)
        try:
            launcher.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue
    log.warning("the worker launcher (pid %d) did not end", launcher.pid)

