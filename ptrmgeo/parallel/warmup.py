"""Compile the numba kernels on every worker before work starts: :func:`warm_workers`."""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rioxarray  # noqa: F401  (registers .rio)
import xarray as xr

from ptrmgeo.geomorphon.api import geomorphons

log = logging.getLogger(__name__)


def warm_workers(client: Any, fn: Callable[..., Any], *args: Any,
                 future_workers: bool = True, **kwargs: Any) -> dict[str, Any]:
    """Run ``fn(*args, **kwargs)`` once on every worker (e.g. to compile numba kernels).

    Returns ``{worker address: result}`` (``{"local": result}`` when ``client`` is None,
    for the threaded scheduler, where one run warms the whole process). With
    ``future_workers`` the same call is also registered as a worker plugin, so workers
    that join later (batch jobs still queued) warm up before they take work.
    """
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
