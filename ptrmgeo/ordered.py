"""Compute many independent results in order, a few at a time, so a kill loses little.

A resumable store is written region by region, each region marked done when its chunks
are durable. Computed as one graph, dask runs the regions' tasks in whatever order its
scheduler prefers, and regions finish late: a map killed at 55 % of its run reran in
94 % of the full time (issue 33). :func:`run_in_order` starts the regions in order and
keeps at most ``in_flight`` of them running, so that a run killed at x % has marked
about x % of the regions and a rerun takes about (1 - x) of a full run.

- On a distributed Client: a sliding window of futures; the next region is submitted
  as soon as one finishes. Regions share their neighbours' halo input; while both are in
  flight the scheduler computes that input once.
- On dask's threaded scheduler (no Client): batches of ``in_flight`` regions; what a
  batch shares with the next (halo input) is computed once and handed on as data
  (measured in ``benchmarks/bench_resume.py``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import Any

from ptrmgeo.progress import Timer, cpu_count, distributed_client_for

log = logging.getLogger(__name__)

#: regions in flight per worker thread on a distributed cluster
PER_THREAD = 1
#: least regions in flight (a region's tasks rarely fill every thread at its tail)
MIN_IN_FLIGHT = 2
#: seconds between progress lines
PROGRESS_EVERY_S = 10.0


def regions_in_flight(client: Any = None) -> int:
    """Default regions in flight: one per worker thread of ``client``, or per core on the
    threaded scheduler (one batch), at least :data:`MIN_IN_FLIGHT`."""
    if client is None:
        return max(MIN_IN_FLIGHT, cpu_count())
    workers = client.scheduler_info().get("workers", {}).values()
    threads = sum(int(w.get("nthreads", 1)) for w in workers)
    return max(MIN_IN_FLIGHT, PER_THREAD * threads)


def run_in_order(tasks: Sequence[Any], *, description: str, show: bool = True,
                 in_flight: int | None = None, client: Any = None) -> list[Any]:
    """Compute the dask collections ``tasks`` in order, at most ``in_flight`` at a time.

    ``client`` defaults to the distributed Client dask would use (None: the threaded
    scheduler). Progress is logged (``show``: every :data:`PROGRESS_EVERY_S` seconds, at
    INFO; else only the summary). Returns the results in the order of ``tasks``.
    """
    tasks = list(tasks)
    if not tasks:
        return []
    client = client or distributed_client_for(tasks)
    width = max(1, int(in_flight or regions_in_flight(client)))
    progress = _Progress(description, len(tasks), show)
    with Timer() as timer:
        if client is None:
            results = _batches(tasks, width, progress)
        else:
            results = _window(client, tasks, width, progress)
    log.info("%s: computed in %.2f s, %d at a time, in order", description, timer.seconds,
             width)
    return results


class _Progress:
    def __init__(self, description: str, total: int, show: bool) -> None:
        self.description, self.total, self.show = description, total, show
        self.done = 0
        self.start = self.last = time.perf_counter()

    def add(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if self.show and (now - self.last >= PROGRESS_EVERY_S or self.done == self.total):
            self.last = now
            log.info("%s: %d/%d done (%.0f%%, %.1f s)", self.description, self.done,
                     self.total, 100 * self.done / self.total, now - self.start)


def _batches(tasks: list[Any], width: int, progress: _Progress) -> list[Any]:
    """Batches of ``width`` tasks on dask's threaded scheduler, nothing computed twice.

    The results of tasks that a batch shares with the next (its neighbours' halo input,
    whole-extent tasks such as the sea overview) are kept: each batch also returns its
    *frontier* (shared tasks the next batch's own tasks read), and the next batch's graph
    holds those values as data, so their upstream is not run again.
    """
    from dask._task_spec import DataNode
    from dask.core import get_deps
    from dask.utils import ensure_dict

    graph: dict[Any, Any] = {}
    for t in tasks:
        graph.update(ensure_dict(t.__dask_graph__()))
    dependencies, dependents = get_deps(graph)
    batches = [tasks[k:k + width] for k in range(0, len(tasks), width)]

    def ancestors(keys: list[Any], known: dict[Any, Any]) -> set[Any]:
        seen: set[Any] = set()
        stack = list(keys)
        while stack:
            key = stack.pop()
            if key in seen:
                continue
            seen.add(key)
            if key not in known:  # a value kept from the last batch: no upstream
                stack.extend(dependencies.get(key, ()))
        return seen

    results: list[Any] = []
    kept: dict[Any, Any] = {}
    for b, batch in enumerate(batches):
        keys = [t.key for t in batch]
        mine = ancestors(keys, kept)
        frontier: list[Any] = []
        if b + 1 < len(batches):
            following = ancestors([t.key for t in batches[b + 1]], {})
            shared = mine & following
            frontier = [k for k in shared
                        if any(d in following and d not in shared for d in dependents[k])]
        sub = {k: (DataNode(k, kept[k]) if k in kept else graph[k]) for k in mine}
        values = _threaded(sub, keys + frontier)
        results.extend(values[:len(keys)])
        kept = dict(zip(frontier, values[len(keys):], strict=True))
        progress.add(len(batch))
    return results


def _threaded(graph: dict[Any, Any], keys: list[Any]) -> list[Any]:
    """``keys`` of ``graph`` computed by dask's threaded scheduler (its configured pool)."""
    import dask
    from dask.threaded import get

    num_workers = dask.config.get("num_workers", None)
    return list(get(graph, keys, num_workers=num_workers))


def _window(client: Any, tasks: list[Any], width: int, progress: _Progress) -> list[Any]:
    from distributed import as_completed

    results: list[Any] = [None] * len(tasks)
    order: dict[str, int] = {}
    pending = as_completed(with_results=False)
    nxt = 0

    def submit() -> None:
        nonlocal nxt
        # earlier regions first where the scheduler has a choice
        fut = client.compute(tasks[nxt], priority=len(tasks) - nxt)
        order[fut.key] = nxt
        pending.add(fut)
        nxt += 1

    while nxt < min(width, len(tasks)):
        submit()
    for fut in pending:
        results[order.pop(fut.key)] = fut.result()
        fut.release()
        progress.add()
        if nxt < len(tasks):
            submit()
    return results
