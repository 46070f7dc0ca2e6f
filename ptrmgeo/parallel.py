"""Where dask work runs, and how long it took: Dask's own deployments plus progress.

One set of command-line options (:func:`add_cluster_arguments`) picks a deployment;
:func:`compute_context` starts it and yields a :class:`distributed.Client` (or ``None`` for
dask's threaded scheduler), closing everything on exit. :func:`run_with_progress` computes
or persists dask collections with a progress bar that works on both the local and the
distributed schedulers, and logs "N cells in S s (X Mcells/s)" at the end.

Deployments (nothing here schedules tasks itself):

- ``local`` (default): a :class:`distributed.LocalCluster` with threads, not processes
  (``processes=False``), because the numba kernels release the GIL; one worker with as
  many threads as this machine gives the process.
- ``none``: no cluster at all; dask's threaded scheduler in this process.
- ``--scheduler ADDRESS``: a ``Client`` on a running scheduler (or a scheduler JSON file).
- ``slurm`` / ``pbs``: dask-jobqueue's ``SLURMCluster`` / ``PBSCluster``, configured from
  the user's ``jobqueue`` dask config; only the options the user gave are passed on.
- ``allocation``: inside a batch job, the scheduler in this process and one ``dask
  worker`` per task of the allocation (``srun`` / ``pbsdsh``): :mod:`ptrmgeo.allocation`.

This module imports only the standard library at import time, so CLI modules can call
:func:`add_cluster_arguments` without making ``ptrmgeo --help`` slow.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import IO, Any

from ptrmgeo.errors import InputError, ParameterError, PtrmgeoError

log = logging.getLogger(__name__)

#: values of ``--cluster``
CLUSTER_KINDS: tuple[str, ...] = ("local", "none", "slurm", "pbs", "allocation")
#: cluster kinds served by dask-jobqueue, with the class that deploys them
JOBQUEUE_CLASSES: dict[str, str] = {"slurm": "SLURMCluster", "pbs": "PBSCluster"}
#: seconds to wait for an existing scheduler before giving up
DEFAULT_CONNECT_TIMEOUT: float = 5.0
#: scheduler address dask-jobqueue shows in a job script before a scheduler exists
PLACEHOLDER_ADDRESS = "tcp://<insert-scheduler-address-here>:8786"
#: smallest --memory-limit accepted: a worker under it pauses at once and work hangs
MIN_WORKER_MEMORY: int = 256 * 2**20
#: local progress bars appear only for computations longer than this (seconds)
PROGRESS_MINIMUM_S: float = 0.5
#: when progress goes to a file (a batch job's log), one line at most this often (seconds)
PROGRESS_FILE_EVERY_S: float = 10.0


# --------------------------------------------------------------------------- options


@dataclass(frozen=True)
class ClusterOptions:
    """How to deploy dask; the fields mirror the options of :func:`add_cluster_arguments`.

    ``workers`` is the number of workers (local) or of batch jobs (slurm/pbs, one worker
    each when ``threads_per_worker`` is given). ``memory_limit`` is per worker (local) or
    per job (slurm/pbs), in dask's byte notation ("4GB", "16GiB"). ``connect_timeout`` is
    in seconds.
    """

    scheduler: str | None = None
    cluster: str = "local"
    workers: int | None = None
    threads_per_worker: int | None = None
    memory_limit: str | None = None
    dry_run: bool = False
    performance_report: str | None = None
    progress: bool = True
    dashboard_address: str | None = None
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def from_any(cls, obj: ClusterOptions | argparse.Namespace | Mapping[str, Any] | None
                 = None, **overrides: Any) -> ClusterOptions:
        """Options from parsed arguments, a mapping, another ClusterOptions or defaults.

        Unknown names in a Namespace or mapping are ignored (a command's own options).
        A ``None`` value means "not given" and keeps the default.
        """
        given_overrides = {k: v for k, v in overrides.items() if v is not None}
        if isinstance(obj, ClusterOptions):
            return replace(obj, **given_overrides) if given_overrides else obj
        if obj is None:
            given: Mapping[str, Any] = {}
        elif isinstance(obj, argparse.Namespace):
            given = vars(obj)
        elif isinstance(obj, Mapping):
            given = obj
        else:
            raise TypeError(f"cluster options must be a Namespace or mapping, not {type(obj)}")
        names = {f.name for f in fields(cls)}
        values = {k: v for k, v in given.items() if k in names and v is not None}
        if "no_progress" in given and given["no_progress"] is not None:
            values["progress"] = not given["no_progress"]
        values.update(given_overrides)
        return cls(**values)

    @property
    def kind(self) -> str:
        """The deployment: ``scheduler`` for an existing one, else the cluster kind."""
        return "scheduler" if self.scheduler else self.cluster


def _validate(o: ClusterOptions) -> None:
    if o.cluster not in CLUSTER_KINDS:
        raise ParameterError(
            f"unknown cluster kind {o.cluster!r}; choose one of {', '.join(CLUSTER_KINDS)}"
        )
    if o.scheduler is not None and not str(o.scheduler).strip():
        raise ParameterError("--scheduler needs an address such as tcp://host:8786")
    if o.scheduler and o.cluster != "local":
        raise ParameterError(
            f"--scheduler and --cluster {o.cluster} exclude each other: "
            "either connect to a running scheduler or start a cluster"
        )
    if o.workers is not None and o.workers < 1:
        raise ParameterError(f"--workers must be at least 1, got {o.workers}")
    if o.threads_per_worker is not None and o.threads_per_worker < 1:
        raise ParameterError(f"--threads-per-worker must be at least 1, got {o.threads_per_worker}")
    if o.memory_limit is not None:
        _parse_memory(o.memory_limit)
    if not o.connect_timeout > 0:
        raise ParameterError(f"connect timeout must be positive seconds, got {o.connect_timeout}")
    if o.performance_report is not None:
        if o.cluster == "none" and not o.scheduler:
            raise ParameterError(
                "--performance-report needs a distributed scheduler; it does not work with "
                "--cluster none"
            )
        parent = Path(o.performance_report).expanduser().resolve().parent
        if not parent.is_dir():
            raise ParameterError(
                f"--performance-report {o.performance_report}: folder {parent} does not exist"
            )


def _parse_memory(text: str) -> int:
    """Bytes in ``text`` ("4GB", "16GiB", "2e9"); ParameterError if it is not a size."""
    from dask.utils import parse_bytes

    try:
        value = int(parse_bytes(text))
    except (ValueError, TypeError) as exc:
        raise ParameterError(
            f"--memory-limit {text!r} is not a memory size (examples: 4GB, 16GiB)"
        ) from exc
    if value < MIN_WORKER_MEMORY:
        raise ParameterError(
            f"--memory-limit {text!r} is too small for a Dask worker (at least 256MiB); "
            "a worker over its limit pauses and the work never finishes"
        )
    return value


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options that choose where dask work runs (one argument group)."""
    g = parser.add_argument_group(
        "compute", "where the work runs (see docs/cluster.md); default: threads on this machine"
    )
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="connect to a running Dask scheduler (tcp://host:8786) or a scheduler "
                        "JSON file instead of starting a cluster")
    g.add_argument("--cluster", choices=CLUSTER_KINDS, default=None,
                   help="local: a LocalCluster of threads (default); none: dask's threaded "
                        "scheduler, no dashboard; slurm/pbs: batch jobs via dask-jobqueue "
                        "using your jobqueue config; allocation: inside a batch job, "
                        "workers on its tasks (srun / pbsdsh)")
    g.add_argument("--workers", type=int, metavar="N", default=None,
                   help="local: workers (default 1); slurm/pbs: jobs to submit (default 1)")
    g.add_argument("--threads-per-worker", type=int, metavar="N", default=None,
                   help="threads per worker (local default: all cores); slurm/pbs: cores per "
                        "job, one worker process per job")
    g.add_argument("--memory-limit", metavar="SIZE", default=None,
                   help="memory per worker (local) or per job (slurm/pbs), e.g. 16GB")
    g.add_argument("--dashboard-address", metavar="ADDR", default=None,
                   help="where the Dask dashboard listens, e.g. :8787 (local: off unless "
                        "given; batch: the jobqueue default unless given)")
    g.add_argument("--connect-timeout", type=float, metavar="SECONDS", default=None,
                   help=f"give up on --scheduler after this long (default "
                        f"{DEFAULT_CONNECT_TIMEOUT:g} s)")
    g.add_argument("--dry-run", action="store_true", default=None,
                   help="print the job script dask-jobqueue would submit (or what would be "
                        "started) and exit without computing")
    g.add_argument("--performance-report", metavar="FILE.html", default=None,
                   help="write Dask's HTML performance report of the run to FILE.html")
    g.add_argument("--no-progress", action="store_true", default=None,
                   help="no progress bar (the summary line is still logged)")


# --------------------------------------------------------------------------- deployment


def _cpu_count() -> int:
    """Cores this process may use (affinity and cgroup aware, as dask counts them)."""
    try:
        from distributed.system import CPU_COUNT

        return int(CPU_COUNT)
    except ImportError:  # pragma: no cover - distributed is a dependency
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)


def _local_sizes(o: ClusterOptions) -> tuple[int, int]:
    """(workers, threads per worker) of the LocalCluster for these options."""
    workers = o.workers or 1
    threads = o.threads_per_worker or max(1, _cpu_count() // workers)
    return workers, threads


def _jobqueue_class(kind: str) -> type:
    try:
        import dask_jobqueue
    except ImportError as exc:
        raise PtrmgeoError(
            f"--cluster {kind} needs the dask-jobqueue package, which is not installed "
            "(pip install dask-jobqueue)"
        ) from exc
    return getattr(dask_jobqueue, JOBQUEUE_CLASSES[kind])


def _jobqueue_kwargs(o: ClusterOptions) -> dict[str, Any]:
    """Only what the user gave; everything else comes from their jobqueue config."""
    kwargs: dict[str, Any] = {}
    if o.threads_per_worker is not None:
        kwargs["cores"] = o.threads_per_worker
        kwargs["processes"] = 1
    if o.memory_limit is not None:
        kwargs["memory"] = o.memory_limit
    from ptrmgeo.io.storage import job_script_lines

    exports = job_script_lines()  # object-storage settings, secrets left out (see there)
    if exports:
        import dask

        prologue = dask.config.get(f"jobqueue.{o.kind}.job-script-prologue", None) or []
        kwargs["job_script_prologue"] = [*prologue, *exports]
    return kwargs


def _jobqueue_error(kind: str, exc: Exception) -> PtrmgeoError:
    text = str(exc)
    if "cores and memory" in text:
        return ParameterError(
            f"--cluster {kind}: each job needs cores and memory; pass --threads-per-worker and "
            f"--memory-limit, or set jobqueue.{kind}.cores and jobqueue.{kind}.memory in "
            "~/.config/dask/jobqueue.yaml"
        )
    return ParameterError(f"--cluster {kind}: dask-jobqueue rejected the settings: {text}")


def job_script(options: ClusterOptions | argparse.Namespace | Mapping[str, Any]) -> str:
    """The batch script dask-jobqueue would submit for each job (slurm/pbs only).

    Built by the cluster's own job class from the user's jobqueue config plus the options
    given, exactly as ``cluster.job_script()`` builds it, but without starting a scheduler:
    the scheduler address in it is dask-jobqueue's placeholder.
    """
    o = ClusterOptions.from_any(options)
    if o.kind not in JOBQUEUE_CLASSES:
        raise ParameterError(f"a job script exists only for --cluster slurm or pbs, not {o.kind}")
    return str(_make_job(o).job_script())


def _make_job(o: ClusterOptions) -> Any:
    """The jobqueue Job the cluster would submit, built without starting a scheduler."""
    cls = _jobqueue_class(o.kind)
    try:
        return cls.job_cls(PLACEHOLDER_ADDRESS, name="dummy-name", **_jobqueue_kwargs(o))
    except (ValueError, TypeError) as exc:
        raise _jobqueue_error(o.kind, exc) from exc


def _check_submit_command(o: ClusterOptions, job: Any) -> None:
    """PtrmgeoError unless the batch system's submit command is on PATH."""
    import shlex
    import shutil

    command = shlex.split(str(job.submit_command))[0]
    if shutil.which(command) is None:
        raise PtrmgeoError(
            f"--cluster {o.kind}: the batch submit command {command!r} is not on PATH; run "
            "this on a login node of the cluster (add --dry-run to see the job script)"
        )


def describe(options: ClusterOptions | argparse.Namespace | Mapping[str, Any]) -> str:
    """What :func:`compute_context` would start, in words (the job script for slurm/pbs)."""
    o = ClusterOptions.from_any(options)
    if o.kind in JOBQUEUE_CLASSES:
        jobs = o.workers or 1
        return (f"# dask-jobqueue {JOBQUEUE_CLASSES[o.kind]}: would submit {jobs} job(s) "
                f"with this script\n{job_script(o)}")
    if o.kind == "scheduler":
        return f"would connect to the Dask scheduler at {o.scheduler}"
    if o.kind == "allocation":
        from ptrmgeo import allocation

        return allocation.describe(o)
    if o.kind == "none":
        return "would compute with dask's threaded scheduler in this process (no cluster)"
    workers, threads = _local_sizes(o)
    memory = o.memory_limit or "auto (a share of this machine's memory)"
    return (f"would start a LocalCluster of {workers} worker(s) x {threads} thread(s) "
            f"(threads, processes=False), memory limit per worker: {memory}")


def dry_run(args: ClusterOptions | argparse.Namespace | Mapping[str, Any],
            out: IO[str] | None = None) -> int | None:
    """For CLI handlers: if ``--dry-run`` was given, print :func:`describe` and return 0.

    Returns ``None`` when there is no dry run, so a handler reads
    ``if (code := dry_run(args)) is not None: return code``.
    """
    o = ClusterOptions.from_any(args)
    if not o.dry_run:
        return None
    print(describe(o), file=out or sys.stdout)
    return 0


def _address_in_scheduler_file(path: Path) -> str:
    """The ``address`` a scheduler wrote to its ``--scheduler-file`` JSON."""
    import json

    if not path.is_file():
        raise InputError(f"{path}: scheduler file does not exist")
    try:
        address = json.loads(path.read_text())["address"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(
            f"{path}: not a Dask scheduler file (JSON with an 'address'): {exc}"
        ) from exc
    if not isinstance(address, str) or not address:
        raise InputError(f"{path}: the scheduler file's 'address' is empty")
    return address


def _probe(address: str, timeout: float) -> None:
    """Open and close one comm to ``address``; PtrmgeoError naming it if that fails."""
    import asyncio

    from distributed.comm import connect

    async def attempt() -> None:
        comm = await connect(address, timeout=timeout)
        await comm.close()

    try:
        asyncio.get_running_loop()
    except RuntimeError:
        pass
    else:  # inside a running event loop (e.g. a notebook): let Client report instead
        return
    try:
        asyncio.run(asyncio.wait_for(attempt(), timeout + 1.0))
    except OSError as exc:  # refused, unroutable, timed out, closed during the handshake
        raise PtrmgeoError(
            f"cannot reach the Dask scheduler at {address} within {timeout:g} s: "
            f"{str(exc) or type(exc).__name__}"
        ) from exc
    except Exception as exc:  # something answered, but not in Dask's protocol
        raise PtrmgeoError(
            f"{address} answered, but not as a Dask scheduler "
            f"({type(exc).__name__}: {str(exc)[:200]}); check the host and port"
        ) from exc


def _connect(o: ClusterOptions) -> Any:
    """A Client on the scheduler at ``o.scheduler`` (an address or a scheduler file)."""
    from distributed import Client
    from distributed.comm import get_address_host_port, parse_address

    given = str(o.scheduler)
    as_file = Path(given).expanduser()
    source = ""
    if given.endswith(".json") or as_file.is_file():
        address, source = _address_in_scheduler_file(as_file), f"{as_file}: "
    else:
        address = given if "://" in given else f"tcp://{given}"
    try:
        if parse_address(address)[0] in ("tcp", "tls", "ws", "wss", "ucx"):
            get_address_host_port(address)
    except ValueError as exc:
        raise ParameterError(f"{source}{given!r} is not a scheduler address: {exc}") from exc
    try:
        _probe(address, o.connect_timeout)
        return Client(address, timeout=o.connect_timeout)
    except PtrmgeoError as exc:
        raise PtrmgeoError(f"{source}{exc}") from exc
    except (OSError, ValueError) as exc:
        raise PtrmgeoError(
            f"{source}cannot reach the Dask scheduler at {address} within "
            f"{o.connect_timeout:g} s: {exc}"
        ) from exc


def _ignoring_extra(o: ClusterOptions) -> None:
    extra = [name for name, value in (("--workers", o.workers),
                                      ("--threads-per-worker", o.threads_per_worker),
                                      ("--memory-limit", o.memory_limit)) if value is not None]
    if o.kind == "none":
        extra = [e for e in extra if e != "--threads-per-worker"]
    if extra and o.kind in ("scheduler", "none"):
        log.warning("%s ignored: %s", ", ".join(extra),
                    "the cluster at --scheduler is already sized" if o.kind == "scheduler"
                    else "--cluster none runs in this process")


@contextlib.contextmanager
def compute_context(
    options: ClusterOptions | argparse.Namespace | Mapping[str, Any] | None = None,
    **overrides: Any,
) -> Iterator[Any]:
    """Start (or connect to) the deployment the options ask for; close it all on exit.

    Yields a :class:`distributed.Client` set as dask's default, or ``None`` for
    ``--cluster none`` (dask's threaded scheduler, ``threads_per_worker`` threads).
    Wraps the block in ``distributed.performance_report`` when one is asked for. A dry
    run must be handled before (see :func:`dry_run`); asking this for one raises
    ParameterError rather than starting anything.
    """
    o = ClusterOptions.from_any(options, **overrides)
    if o.dry_run:
        raise ParameterError("--dry-run: nothing is started; this command does not support it")
    _ignoring_extra(o)
    with contextlib.ExitStack() as stack:
        if o.kind == "none":
            import dask

            settings: dict[str, Any] = {"scheduler": "threads"}
            if o.threads_per_worker:
                settings["num_workers"] = o.threads_per_worker
            stack.enter_context(dask.config.set(settings))
            log.info("computing with dask's threaded scheduler (%s threads)",
                     o.threads_per_worker or _cpu_count())
            yield None
            return
        client = _start(o, stack)
        if o.performance_report:
            stack.enter_context(_performance_report(o.performance_report))
        yield client


def _start(o: ClusterOptions, stack: contextlib.ExitStack) -> Any:
    """Start the cluster and client, registering their closing on ``stack``."""
    from distributed import Client, LocalCluster

    if o.kind == "scheduler":
        client = _connect(o)
        stack.callback(_close, client, "client")
        log.info("connected to the Dask scheduler at %s (%d workers)", client.scheduler.address,
                 len(client.scheduler_info().get("workers", {})))
        return client
    if o.kind == "allocation":
        from ptrmgeo import allocation

        return allocation.start(o, stack, _close)
    if o.kind in JOBQUEUE_CLASSES:
        cls = _jobqueue_class(o.kind)
        _check_submit_command(o, _make_job(o))
        kwargs = _jobqueue_kwargs(o)
        if o.dashboard_address is not None:
            kwargs["scheduler_options"] = {"dashboard_address": o.dashboard_address}
        try:
            cluster = cls(**kwargs)
        except (ValueError, TypeError) as exc:
            raise _jobqueue_error(o.kind, exc) from exc
        except (RuntimeError, OSError) as exc:
            raise PtrmgeoError(f"could not start the {JOBQUEUE_CLASSES[o.kind]} scheduler "
                               f"here: {exc}") from exc
        stack.callback(_close, cluster, "cluster")
        jobs = o.workers or 1
        cluster.scale(jobs=jobs)
        log.info("%s: asked for %d job(s); work starts as workers join (dashboard %s)",
                 JOBQUEUE_CLASSES[o.kind], jobs, cluster.dashboard_link)
    else:
        workers, threads = _local_sizes(o)
        kwargs = {"n_workers": workers, "threads_per_worker": threads, "processes": False}
        if o.memory_limit is not None:
            kwargs["memory_limit"] = o.memory_limit
        # off unless asked for: starting it costs ~0.35 s of a run, and batch jobs rarely
        # have anyone watching
        kwargs["dashboard_address"] = o.dashboard_address
        try:
            cluster = LocalCluster(**kwargs)
        except (RuntimeError, OSError, ValueError, TypeError) as exc:
            given = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
            raise PtrmgeoError(f"could not start a LocalCluster ({given}): {exc}") from exc
        stack.callback(_close, cluster, "cluster")
        log.info("LocalCluster: %d worker(s) x %d thread(s), dashboard %s", workers, threads,
                 cluster.dashboard_link if o.dashboard_address is not None
                 else "off (--dashboard-address :8787 turns it on)")
    client = Client(cluster)
    stack.callback(_close, client, "client")
    return client


class _DropFeedCancelled(logging.Filter):
    """Drop the CancelledError that distributed logs for a finished progress bar's feed.

    The scheduler's ``feed`` loop behind ``distributed.progress`` sleeps between updates
    and does not notice that the bar closed its end (never over inproc:// comms); closing
    the scheduler then cancels it and logs an ERROR with an empty message and that
    traceback. Nothing failed; only records whose traceback runs through ``feed`` go.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        import asyncio

        exc = record.exc_info[1] if record.exc_info else None
        if not isinstance(exc, asyncio.CancelledError) or record.getMessage().strip():
            return True
        tb = exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_name == "feed":
                return False
            tb = tb.tb_next
        return True


def _quiet_progress_feed() -> None:
    """Install :class:`_DropFeedCancelled` on distributed's scheduler logger, once."""
    scheduler_log = logging.getLogger("distributed.scheduler")
    if not any(isinstance(f, _DropFeedCancelled) for f in scheduler_log.filters):
        scheduler_log.addFilter(_DropFeedCancelled())


def _close(obj: Any, what: str) -> None:
    try:
        obj.close()
    except Exception as exc:  # closing must not hide the error that brought us here
        log.warning("closing the Dask %s failed: %s", what, exc)


def _performance_report(filename: str) -> contextlib.AbstractContextManager[Any]:
    try:
        import bokeh  # noqa: F401  (distributed needs it for the report)
    except ImportError as exc:
        raise PtrmgeoError(
            "--performance-report needs the bokeh package, which is not installed "
            "(pip install 'bokeh>=3.1')"
        ) from exc
    from distributed import performance_report

    path = Path(filename).expanduser()
    log.info("performance report will be written to %s", path)
    return performance_report(filename=str(path))


# --------------------------------------------------------------------------- warm-up


def warm_workers(client: Any, fn: Callable[..., Any], *args: Any,
                 future_workers: bool = True, **kwargs: Any) -> dict[str, Any]:
    """Run ``fn(*args, **kwargs)`` once on every worker (e.g. to compile numba kernels).

    Returns ``{worker address: result}`` (``{"local": result}`` when ``client`` is None,
    for the threaded scheduler, where one run warms the whole process). With
    ``future_workers`` the same call is also registered as a worker plugin, so workers
    that join later (batch jobs still queued) warm up before they take work.
    """
    import functools

    started = time.perf_counter()
    call = functools.partial(fn, *args, **kwargs)
    if client is None:
        results = {"local": call()}
    else:
        # a worker that leaves while we broadcast (a batch job ending, a worker retired)
        # is not an error; an exception raised by ``fn`` on a live worker still is
        from distributed.comm.core import CommClosedError

        results = {}
        for addr, res in client.run(call, on_error="return").items():
            if isinstance(res, CommClosedError | OSError):
                log.info("worker %s left before it could be warmed: %s", addr, res)
                continue
            if isinstance(res, BaseException):
                raise res
            results[addr] = res
        if future_workers:
            from dask.base import tokenize

            name = getattr(fn, "__qualname__", "fn")
            client.register_plugin(_warmup_plugin(call),
                                   name=f"ptrmgeo-warmup-{name}-{tokenize(args, kwargs)}")
    log.info("warmed %d worker(s) with %s in %.2f s", len(results),
             getattr(fn, "__name__", repr(fn)), time.perf_counter() - started)
    return results


def warm_geomorphons(**params: Any) -> float:
    """Compile the geomorphon kernels in this process; returns the seconds it took.

    Computes :func:`ptrmgeo.geomorphons` (numpy path, one thread unless ``threads`` is
    given) on a small synthetic DEM in a projected CRS, with ``params`` (its keyword
    options; the grid grows to fit ``search``).
    Meant for :func:`warm_workers`: ``warm_workers(client, warm_geomorphons, search=10)``.
    """
    import math

    import numpy as np
    import rioxarray  # noqa: F401  (registers .rio)
    import xarray as xr

    from ptrmgeo import geomorphons

    cell = 30.0  # m
    search = float(params.get("search", 3))
    reach = search if params.get("units", "cells") == "cells" else search / cell
    n = max(24, 2 * math.ceil(reach) + 9)
    i = np.arange(n, dtype="float64")
    z = (40.0 * np.add.outer(np.sin(i / 3.0), np.cos(i / 4.0)) + 5.0 * np.add.outer(i, i % 3))
    dem = xr.DataArray(
        z.astype("float32"), dims=("y", "x"), name="elevation",
        coords={"y": (n - 1 - i) * cell + cell / 2, "x": i * cell + cell / 2},
    ).rio.write_crs("EPSG:32633")
    started = time.perf_counter()
    result = geomorphons(dem, **{"threads": 1, **params})
    if hasattr(result, "values"):
        result.values  # noqa: B018  (make sure nothing stays lazy)
    return time.perf_counter() - started


def _warmup_plugin(call: Callable[[], Any]) -> Any:
    """A WorkerPlugin that calls ``call()`` when a worker starts."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmUp(WorkerPlugin):
        idempotent = True

        def __init__(self) -> None:
            self.call = call

        def setup(self, worker: Any) -> None:
            self.call()

    return WarmUp()


# --------------------------------------------------------------------------- progress


def throughput_summary(cells: int, seconds: float) -> str:
    """``"N cells in S s (X Mcells/s)"`` with N grouped by thousands."""
    cells = int(cells)
    rate = cells / seconds / 1e6 if seconds > 0 else float("inf")
    return f"{cells:,} cells in {seconds:.2f} s ({rate:.2f} Mcells/s)"


class Timer:
    """Wall-clock timer: ``with Timer() as t: ...`` then ``t.seconds``, ``t.summary(cells)``."""

    def __init__(self) -> None:
        self.start: float | None = None
        self.end: float | None = None

    def __enter__(self) -> Timer:
        self.start, self.end = time.perf_counter(), None
        return self

    def __exit__(self, *exc: object) -> None:
        self.end = time.perf_counter()

    @property
    def seconds(self) -> float:
        """Seconds since entering (still running) or between entering and leaving."""
        if self.start is None:
            return 0.0
        return (self.end if self.end is not None else time.perf_counter()) - self.start

    def summary(self, cells: int) -> str:
        """:func:`throughput_summary` of ``cells`` over this timer's seconds."""
        return throughput_summary(cells, self.seconds)


def _distributed_client_for(objs: list[Any]) -> Any:
    """The Client dask would use for these collections right now, or None."""
    from dask.base import get_scheduler

    scheduler = get_scheduler(collections=objs)
    owner = getattr(scheduler, "__self__", None)
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        return None
    return owner if isinstance(owner, Client) else None


def _infer_cells(obj: Any) -> int | None:
    """Cells of one raster: y x x of a DataArray/Dataset, else the last two dims of an array.

    None when ``obj`` is not a raster (a reduction, a delayed object, unknown sizes).
    """
    from dask.delayed import Delayed

    sizes = getattr(obj, "sizes", None)
    if isinstance(sizes, Mapping) and "y" in sizes and "x" in sizes:
        return int(sizes["y"]) * int(sizes["x"])
    shape = None if isinstance(obj, Delayed) else getattr(obj, "shape", None)
    if not isinstance(shape, tuple) or len(shape) < 2:
        return None
    try:
        return int(shape[-2] * shape[-1])
    except (TypeError, ValueError):  # unknown (NaN) chunk sizes
        return None


def run_with_progress(obj: Any, *, description: str, client: Any = None, show: bool = True,
                      cells: int | None = None, persist: bool = False,
                      stream: IO[str] | None = None) -> Any:
    """Compute (or persist) dask collections with a progress bar; log a summary line.

    ``obj`` is one collection (dask array, DataArray, Dataset, delayed ...) or a list /
    tuple of them; the result has the same shape (a list for a list). Non-dask objects
    pass through. The bar goes to ``stream`` (default stderr): ``distributed.progress``
    when a distributed client runs the work, tqdm's dask callback otherwise.
    ``cells`` (grid cells processed, for Mcells/s) defaults to y x x of a single
    DataArray/Dataset (last two dims of a plain array). Returns the computed (or
    persisted) object(s).
    """
    import dask

    many = isinstance(obj, (list, tuple))
    objs = list(obj) if many else [obj]
    if cells is None:
        cells = None if many else _infer_cells(obj)
    out = stream or sys.stderr
    lazy = [i for i, x in enumerate(objs) if dask.is_dask_collection(x)]
    with Timer() as timer:
        if lazy:
            todo = [objs[i] for i in lazy]
            client = client or _distributed_client_for(todo)
            if client is not None:
                done = _run_distributed(client, todo, persist=persist, show=show, out=out)
            else:
                done = _run_local(todo, persist=persist, show=show, out=out,
                                  description=description)
            for i, value in zip(lazy, done, strict=True):
                objs[i] = value
    verb = "persisted" if persist else "computed"
    if cells is not None:
        log.info("%s: %s %s", description, verb, timer.summary(cells))
    else:
        log.info("%s: %s in %.2f s", description, verb, timer.seconds)
    if many:
        return type(obj)(objs) if isinstance(obj, tuple) else objs
    return objs[0]


def _bar_stream(out: IO[str]) -> IO[str]:
    """``out`` itself on a terminal; else a :class:`_LogLines` writer over it."""
    try:
        tty = out.isatty()
    except (AttributeError, ValueError):
        tty = False
    return out if tty else _LogLines(out, PROGRESS_FILE_EVERY_S)


class _LogLines(io.TextIOBase):
    """Turns a redrawn ``\\r`` progress bar into a line every ``every`` seconds.

    A batch job's log otherwise gains a redraw ten times a second. The first state, the
    100 % state and one state per ``every`` seconds are written, each on its own line.
    """

    def __init__(self, out: IO[str], every: float) -> None:
        self.out, self.every = out, every
        self.last: float | None = None
        self.finished = False

    def write(self, text: str) -> int:
        line = text.replace("\x1b[2K", "").replace("\r", "").strip()
        if not line or self.finished:
            return len(text)
        now = time.monotonic()
        final = "100%" in line
        if final or self.last is None or now - self.last >= self.every:
            self.out.write(line + "\n")
            self.out.flush()
            self.last, self.finished = now, final
        return len(text)

    def flush(self) -> None:
        self.out.flush()

    def writable(self) -> bool:
        return True


def _run_local(todo: list[Any], *, persist: bool, show: bool, out: IO[str],
               description: str) -> list[Any]:
    import dask
    from tqdm.dask import TqdmCallback
    from tqdm.std import tqdm

    # tqdm's dask callback: tasks done of the graph, rate and time left, named by the
    # description; nothing is shown for work under PROGRESS_MINIMUM_S (``delay``)
    bar = TqdmCallback(tqdm_class=tqdm, desc=description, file=_bar_stream(out),
                       delay=PROGRESS_MINIMUM_S, unit="task") if show \
        else contextlib.nullcontext()
    with bar:
        return list(dask.persist(*todo) if persist else dask.compute(*todo))


def _run_distributed(client: Any, todo: list[Any], *, persist: bool, show: bool,
                     out: IO[str]) -> list[Any]:
    from distributed import progress, wait

    if persist:
        handles = client.persist(todo)
    else:
        handles = client.compute(todo)
    if show:
        _quiet_progress_feed()
        with contextlib.redirect_stdout(_bar_stream(out)):
            progress(handles, notebook=False)
    if persist:
        wait(handles)
        # raise a task's error here, as compute would
        for fut in _futures_of(handles):
            if fut.status == "error":
                fut.result()
        return list(handles)
    return list(client.gather(handles))


def _futures_of(objs: list[Any]) -> list[Any]:
    from distributed import futures_of

    return list(futures_of(objs))
