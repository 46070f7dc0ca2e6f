"""GDAL's *average* warp of one block, in numba: the ``"box"`` resampler (the lazy map's
default, :data:`ptrmgeo.ptrm.prepare.Warp`).

:func:`box_average` computes what GDAL's ``GWKAverageOrModeThread`` computes for the
*average* method: each destination cell's top-left and bottom-right corners are taken to
source pixel coordinates, the axis-aligned box between them is the cell's footprint, and
the result is the mean of the valid (non-NaN) source cells in the box, each weighted by
the fraction of it inside the box along each axis (a box inside one source cell takes
that cell).  The corners come from an exact projection (pyproj) on a lattice every
:data:`LATTICE` destination cells, bilinearly interpolated in between (GDAL's approximate
transformer does the same along rows, to 0.125 px; here the error is far below that on
the smooth projections a map uses).

It differs from GDAL only where the two corner computations differ (floating point, the
approximation), so a few cells per block move by a fraction of a source cell's weight;
the tests bound the effect on the map (``tests/test_map_lazy.py``).  It reads the source
window once (GDAL's warper reads it with per-pixel nodata and mask handling) and runs
about 4x faster than a ``WarpedVRT`` read of the same block.
"""

from __future__ import annotations

import functools
import math
import threading
from typing import Any

import numba
import numpy as np

#: destination cells between exactly projected corners
LATTICE = 16


@numba.njit(nogil=True, cache=True)
def _lattice_weights(n: int, step: int, nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """For corners 0..n: the lattice interval each lies in and its fraction along it."""
    g = np.empty(n + 1, np.int64)
    f = np.empty(n + 1, np.float64)
    for i in range(n + 1):
        gi = min(i // step, nodes - 2)
        i0 = gi * step
        i1 = min(i0 + step, n)
        g[i] = gi
        f[i] = (i - i0) / (i1 - i0)
    return g, f


@numba.njit(nogil=True, cache=True)
def _interp_corners(coarse: np.ndarray, rows: int, cols: int, step: int) -> np.ndarray:
    """(rows + 1, cols + 1) values bilinearly interpolated from ``coarse``, which holds
    them at every ``step``-th corner (and at the last one)."""
    out = np.empty((rows + 1, cols + 1), np.float64)
    gy, fy = _lattice_weights(rows, step, coarse.shape[0])
    gx, fx = _lattice_weights(cols, step, coarse.shape[1])
    for i in range(rows + 1):
        a, b = gy[i], fy[i]
        for j in range(cols + 1):
            g, f = gx[j], fx[j]
            top = coarse[a, g] + (coarse[a, g + 1] - coarse[a, g]) * f
            bottom = coarse[a + 1, g] + (coarse[a + 1, g + 1] - coarse[a + 1, g]) * f
            out[i, j] = top + (bottom - top) * b
    return out


@numba.njit(nogil=True, cache=True, inline="always")
def _weight(k: int, k0: int, k1: int, lo: float, hi: float) -> float:
    """Share of source cell ``k`` (of cells k0..k1-1) inside the box lo..hi, as GDAL
    weighs it (a box within one cell takes the whole cell)."""
    if k == k0:
        return 1.0 if k0 + 1 == k1 else 1.0 - (lo - k0)
    if k + 1 == k1:
        return 1.0 - (k1 - hi)
    return 1.0


@numba.njit(nogil=True, cache=True)
def _average(z: np.ndarray, sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
    rows, cols = sx.shape[0] - 1, sx.shape[1] - 1
    h, w = z.shape
    out = np.full((rows, cols), np.nan, np.float32)
    for i in range(rows):
        for j in range(cols):
            x0, x1 = sx[i, j], sx[i + 1, j + 1]
            y0, y1 = sy[i, j], sy[i + 1, j + 1]
            if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(y0)
                    and math.isfinite(y1)):
                continue
            if x0 > x1:
                x0, x1 = x1, x0
            if y0 > y1:
                y0, y1 = y1, y0
            ix0 = max(int(math.floor(x0 + 1e-10)), 0)
            ix1 = min(int(math.ceil(x1 - 1e-10)), w)
            iy0 = max(int(math.floor(y0 + 1e-10)), 0)
            iy1 = min(int(math.ceil(y1 - 1e-10)), h)
            if ix0 == ix1 and ix1 < w:
                ix1 += 1
            if iy0 == iy1 and iy1 < h:
                iy1 += 1
            total = 0.0
            weight = 0.0
            for y in range(iy0, iy1):
                wy = _weight(y, iy0, iy1, y0, y1)
                for x in range(ix0, ix1):
                    v = z[y, x]
                    if not math.isfinite(v):
                        continue
                    wx = _weight(x, ix0, ix1, x0, x1)
                    total += wx * wy * v
                    weight += wx * wy
            if weight > 1e-10:
                out[i, j] = total / weight
    return out


def _transformer(src_wkt: str, dst_wkt: str) -> Any:
    """A pyproj Transformer, one per thread (they are not shared between threads)."""
    return _thread_transformer(src_wkt, dst_wkt, threading.get_ident())


@functools.lru_cache(maxsize=64)
def _thread_transformer(src_wkt: str, dst_wkt: str, thread: int) -> Any:
    from pyproj import Transformer

    return Transformer.from_crs(src_wkt, dst_wkt, always_xy=True)


def corner_coordinates(*, dst_transform: Any, dst_crs: Any, src_transform: Any, src_crs: Any,
                       shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Source pixel coordinates (x, y) of the (rows + 1, cols + 1) corners of a
    ``shape``-cell destination block (NaN where a corner does not project)."""
    rows, cols = shape
    ri = np.unique(np.r_[np.arange(0, rows, LATTICE), rows])
    ci = np.unique(np.r_[np.arange(0, cols, LATTICE), cols])
    cc, rr = np.meshgrid(ci.astype(np.float64), ri.astype(np.float64))
    t = dst_transform
    x = t.c + t.a * cc + t.b * rr
    y = t.f + t.d * cc + t.e * rr
    if dst_crs is not None and src_crs is not None and dst_crs != src_crs:
        x, y = _transformer(dst_crs.to_wkt(), src_crs.to_wkt()).transform(x, y, errcheck=False)
    inv = ~src_transform
    px = inv.c + inv.a * np.asarray(x) + inv.b * np.asarray(y)
    py = inv.f + inv.d * np.asarray(x) + inv.e * np.asarray(y)
    px[~np.isfinite(px)] = np.nan
    py[~np.isfinite(py)] = np.nan
    if len(ri) < 2 or len(ci) < 2:  # a block of one row or column of corners cannot be
        raise ValueError("block needs at least one cell")  # interpolated
    return (_interp_corners(px, rows, cols, LATTICE), _interp_corners(py, rows, cols, LATTICE))


def box_average(z: np.ndarray, *, src_transform: Any, src_crs: Any, dst_transform: Any,
                dst_crs: Any, shape: tuple[int, int]) -> np.ndarray:
    """``z`` (float32, NaN = nodata, georeferenced by ``src_transform`` / ``src_crs``)
    averaged onto the ``shape``-cell block at ``dst_transform`` / ``dst_crs``.

    Examples
    --------
    >>> import numpy as np
    >>> from affine import Affine
    >>> z = np.arange(16, dtype=np.float32).reshape(4, 4)
    >>> box_average(z, src_transform=Affine(1, 0, 0, 0, -1, 4), src_crs=None,
    ...             dst_transform=Affine(2, 0, 0, 0, -2, 4), dst_crs=None, shape=(2, 2))
    array([[ 2.5,  4.5],
           [10.5, 12.5]], dtype=float32)
    """
    sx, sy = corner_coordinates(dst_transform=dst_transform, dst_crs=dst_crs,
                                src_transform=src_transform, src_crs=src_crs, shape=shape)
    return _average(np.ascontiguousarray(z, dtype=np.float32), sx, sy)
