"""Chunks with their neighbours' halo, one task per chunk.

``dask.array.overlap`` cuts every halo strip out of a neighbouring chunk in a task of its
own (a chunk of a 2-D array with eight neighbours gains eight ``getitem`` tasks and a
concatenation), and a distributed scheduler pays about a millisecond of its own work
per task: 800 tasks for the 66 chunks of a 21601² mosaic cost a LocalCluster ~0.8 s of a
10 s run that dask's threaded scheduler does not pay.  :func:`map_halo` hands a task
the neighbouring chunks whole and cuts the strips inside it, so the graph gains one task
per chunk; the block a function sees is the one ``overlap(..., boundary="none")``
builds, cell for cell.

Whole neighbours cost nothing to hand over within one process (dask's threaded scheduler,
a LocalCluster of threads), but a cluster of worker processes would ship eight whole
chunks to each task instead of eight strips: :func:`shares_memory` tells callers which
case they are in (``geomorphons()`` keeps ``dask.array.overlap`` for the second).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import numpy as np


def with_halo(parts: list[list[np.ndarray | None]], depth: tuple[int, int],
              dtype: np.dtype | type = np.float32) -> np.ndarray:
    """A chunk and ``depth = (rows, columns)`` cells of each neighbour around it.

    ``parts[a][b]`` is the chunk at offset (a - 1, b - 1) from the centre ``parts[1][1]``,
    None where there is none (the raster's edge, or no halo along that axis): no cells
    are added there, as ``dask.array.overlap`` does with ``boundary="none"``.  Neighbours
    must be at least ``depth`` cells deep.  Returns a C-contiguous array of ``dtype``.

    Examples
    --------
    >>> a = np.arange(16).reshape(4, 4)
    >>> parts = [[None, None, None], [None, a[:, :2], a[:, 2:]], [None, None, None]]
    >>> with_halo(parts, (0, 1), dtype=np.int64)
    array([[ 0,  1,  2],
           [ 4,  5,  6],
           [ 8,  9, 10],
           [12, 13, 14]])
    """
    dr, dc = depth
    centre = parts[1][1]
    assert centre is not None
    h, w = centre.shape
    top = dr if parts[0][1] is not None else 0
    bottom = dr if parts[2][1] is not None else 0
    left = dc if parts[1][0] is not None else 0
    right = dc if parts[1][2] is not None else 0
    out = np.empty((top + h + bottom, left + w + right), dtype=dtype)
    # (destination, source) per offset; a neighbour present along an axis means a halo
    # there (top, bottom, left, right > 0)
    rows = ((slice(0, top), slice(-top, None)), (slice(top, top + h), slice(None)),
            (slice(top + h, top + h + bottom), slice(0, bottom)))
    cols = ((slice(0, left), slice(-left, None)), (slice(left, left + w), slice(None)),
            (slice(left + w, left + w + right), slice(0, right)))
    for a in range(3):
        for b in range(3):
            p = parts[a][b]
            if p is not None:
                out[rows[a][0], cols[b][0]] = p[rows[a][1], cols[b][1]]
    return out


def shares_memory() -> bool:
    """Whether dask computes in this process now: no distributed client is current, or
    every worker of the current one runs in this process (``inproc://`` addresses, a
    LocalCluster with ``processes=False``).

    Examples
    --------
    >>> shares_memory()  # dask's threaded scheduler
    True
    """
    if "distributed" not in sys.modules:  # no client without it
        return True
    from distributed import default_client

    try:
        client = default_client()
    except ValueError:
        return True
    workers = client.scheduler_info().get("workers", {})
    return all(str(addr).startswith("inproc://") for addr in workers)


def _task(func: Callable[..., np.ndarray], parts: list[list[np.ndarray | None]],
          depth: tuple[int, int], dtype: np.dtype, bi: int, bj: int) -> np.ndarray:
    return func(with_halo(parts, depth, dtype), bi, bj)


def map_halo(func: Callable[[np.ndarray, int, int], np.ndarray], data: Any,
             depth: tuple[int, int], *, name: str, chunks: tuple, meta: np.ndarray,
             block_dtype: np.dtype | type = np.float32, leading: bool = False) -> Any:
    """``func(block, bi, bj)`` on every chunk (bi, bj) of the 2-D dask array ``data``
    grown by ``depth = (rows, columns)`` cells of its neighbours (:func:`with_halo`, as
    ``block_dtype``), one task per chunk.

    ``name``: the output's key prefix (unique to the input and the function's
    parameters); ``chunks``, ``meta``: the output's; ``leading``: the output has one
    more, leading axis in a single chunk (keys ``(name, 0, bi, bj)``).  An axis with a
    halo needs chunks at least that deep.

    Examples
    --------
    >>> import dask.array as da
    >>> x = da.arange(36, chunks=3).reshape(6, 6).rechunk(3)
    >>> sums = map_halo(lambda b, i, j: np.full((3, 3), b.sum()), x, (1, 1), name="sums",
    ...                 chunks=x.chunks, meta=np.empty((0, 0)), block_dtype=np.int64)
    >>> int(sums.compute()[0, 0]) == int(x[:4, :4].sum().compute())
    True
    """
    import dask.array as da
    from dask.highlevelgraph import HighLevelGraph

    nr, nc = data.numblocks
    dr, dc = depth
    dtype = np.dtype(block_dtype)

    def key(i: int, j: int, a: int, b: int) -> tuple | None:
        if (a and not dr) or (b and not dc) or not (0 <= i + a < nr and 0 <= j + b < nc):
            return None
        return (data.name, i + a, j + b)

    dsk = {}
    for i in range(nr):
        for j in range(nc):
            parts = [[key(i, j, a, b) for b in (-1, 0, 1)] for a in (-1, 0, 1)]
            out = (name, 0, i, j) if leading else (name, i, j)
            dsk[out] = (_task, func, parts, depth, dtype, i, j)
    graph = HighLevelGraph.from_collections(name, dsk, dependencies=[data])
    return da.Array(graph, name, chunks, meta=meta)
