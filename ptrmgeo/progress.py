"""How long dask work took, with a progress bar: :func:`run_with_progress`, :class:`Timer`.

:func:`run_with_progress` computes or persists dask collections with a progress bar that
works on both the local and the distributed schedulers, and logs "N cells in S s (X
Mcells/s)" at the end; :func:`distributed_client_for` and :func:`cpu_count` say what runs
the work. Where it runs is :mod:`ptrmgeo.parallel`'s business.

This module imports only the standard library at import time.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import time
from collections.abc import Mapping
from typing import IO, Any

log = logging.getLogger(__name__)

#: local progress bars appear only for computations longer than this (seconds)
PROGRESS_MINIMUM_S: float = 0.5
#: when progress goes to a file (a batch job's log), one line at most this often (seconds)
PROGRESS_FILE_EVERY_S: float = 10.0


def cpu_count() -> int:
    """Cores this process may use (affinity and cgroup aware, as dask counts them)."""
    try:
        from distributed.system import CPU_COUNT

        return int(CPU_COUNT)
    except ImportError:  # pragma: no cover - distributed is a dependency
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)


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


def distributed_client_for(objs: list[Any]) -> Any:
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
            client = client or distributed_client_for(todo)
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
