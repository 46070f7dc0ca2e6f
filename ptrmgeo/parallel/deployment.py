"""Start the Dask deployment the options ask for, and close it: :func:`compute_context`.

Nothing here schedules tasks itself; see :mod:`ptrmgeo.parallel` for the deployments.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from ptrmgeo.errors import InputError, ParameterError, PtrmgeoError
from ptrmgeo.parallel import allocation, jobqueue
from ptrmgeo.parallel.jobqueue import JOBQUEUE_CLASSES, job_script
from ptrmgeo.parallel.options import ClusterOptions
from ptrmgeo.progress import cpu_count

log = logging.getLogger(__name__)


def _local_sizes(o: ClusterOptions) -> tuple[int, int]:
    """(workers, threads per worker) of the LocalCluster for these options."""
    workers = o.workers or 1
    threads = o.threads_per_worker or max(1, cpu_count() // workers)
    return workers, threads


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
                     o.threads_per_worker or cpu_count())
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
        return allocation.start(o, stack, _close)
    if o.kind in JOBQUEUE_CLASSES:
        cluster = jobqueue.start(o, stack, _close)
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
