"""Window class counts from integral images (summed-area tables): plain arrays only.

The cost is O(cells) whatever the window size.  Window edges fall on a lattice: with a
step ``s``, a window ``w`` and the array's ``origin``, every edge is a multiple of
``g = gcd(s, w, (s - w) // 2, origin)`` cells (25 for 100 km windows every 10 km at 200 m).
So the forms are first reduced to a class histogram of ``g x g`` cells (one pass, numba),
and the integral images are built on that histogram, ``g**2`` times smaller, then four
look-ups per window.  Everything outside the array counts as NULL (zero padding), so a
block padded with a halo gives the same numbers as the whole array.

Same-class pair counts (:mod:`ptrmgeo.ptrm.adjacency`) go the same way: a pair inside one
``g x g`` block is counted in that block; a pair across a lattice line is counted in the
block of its right (lower) cell and is inside a window only when that block is not the
window's first block column (row), so the window's pairs are three integral-image sums.
"""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np

from ptrmgeo.ptrm.adjacency import N_PAIR_LAYERS

N_FORMS = 10


def window_bounds(
    k0: int, n_out: int, step: int, window: int, origin: int, size: int,
    offset: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Start/stop indices (local to an array of ``size`` whose index 0 is global ``origin``)
    of the windows of output cells ``k0 .. k0 + n_out - 1``, clipped to the array.

    Output cell k is the coarse cell ``[k*step, (k+1)*step)``; its window is
    ``window`` cells starting at ``k*step + offset``, by default
    ``offset = (step - window)//2`` (centred on it, to half a cell when ``step - window``
    is odd).
    """
    if offset is None:
        offset = (step - window) // 2
    k = np.arange(k0, k0 + n_out, dtype=np.int64)
    start = k * step + offset - origin
    stop = start + window
    return np.clip(start, 0, size), np.clip(stop, 0, size)


def lattice(step: int, window: int) -> int:
    """Cells between the possible window edges: ``gcd(step, window, (step - window)//2)``."""
    return math.gcd(step, window, (step - window) // 2)


@numba.njit(nogil=True, cache=True)
def _histogram(forms, gy, gx, out):  # pragma: no cover - compiled
    ny, nx = forms.shape
    for i in range(ny):
        ci = i // gy
        for j in range(nx):
            v = forms[i, j]
            if v >= 1 and v <= 10:
                out[v - 1, ci, j // gx] += 1


def class_histogram(forms: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """Counts of forms 1..10 per ``cell`` (rows, cols) block: int32 (10, ceil(ny/gy), ...)."""
    gy, gx = cell
    ny, nx = forms.shape
    out = np.zeros((N_FORMS, -(-ny // gy), -(-nx // gx)), dtype=np.int32)
    _histogram(np.ascontiguousarray(forms), gy, gx, out)
    return out


@numba.njit(nogil=True, cache=True)
def _pair_histogram(forms, gy, gx, inner, across_x, across_y):  # pragma: no cover - compiled
    ny, nx = forms.shape
    for i in range(ny):
        ci = i // gy
        for j in range(nx):
            v = forms[i, j]
            if v < 1 or v > 10:
                continue
            if j + 1 < nx:
                w = forms[i, j + 1]
                if w >= 1 and w <= 10:
                    if (j + 1) % gx == 0:  # across a lattice line: the right cell's block
                        across_x[10, ci, (j + 1) // gx] += 1
                        if w == v:
                            across_x[v - 1, ci, (j + 1) // gx] += 1
                    else:
                        inner[10, ci, j // gx] += 1
                        if w == v:
                            inner[v - 1, ci, j // gx] += 1
            if i + 1 < ny:
                w = forms[i + 1, j]
                if w >= 1 and w <= 10:
                    if (i + 1) % gy == 0:  # across a lattice line: the lower cell's block
                        across_y[10, (i + 1) // gy, j // gx] += 1
                        if w == v:
                            across_y[v - 1, (i + 1) // gy, j // gx] += 1
                    else:
                        inner[10, ci, j // gx] += 1
                        if w == v:
                            inner[v - 1, ci, j // gx] += 1


def _lattice_bounds(shape, window, step, k0, n_out, origin):
    """Lattice cell (g) and each axis' window bounds in lattice blocks."""
    ny, nx = shape
    if n_out is None:
        n_out = (-(-ny // step[0]), -(-nx // step[1]))
    g = tuple(math.gcd(lattice(s, w), o) for s, w, o in zip(step, window, origin, strict=True))
    hshape = (-(-ny // g[0]), -(-nx // g[1]))
    bounds = []
    for axis in range(2):
        s, w, o, gg = step[axis], window[axis], origin[axis], g[axis]
        bounds.append(window_bounds(k0[axis], n_out[axis], s // gg, w // gg, o // gg,
                                    hshape[axis], offset=((s - w) // 2) // gg))
    return g, n_out, bounds


def _window_sums(hist: np.ndarray, bounds, n_out, cells: int, *,
                 skip_first: tuple[int, int] = (0, 0)) -> np.ndarray:
    """Per-window sums of every layer of a lattice histogram (layers, hy, hx); with
    ``skip_first`` = 1 on an axis, each window's first lattice block on it is left out."""
    (r0, r1), (c0, c1) = bounds
    r0 = np.minimum(r0 + skip_first[0], r1)
    c0 = np.minimum(c0 + skip_first[1], c1)
    layers, hy, hx = hist.shape
    out = np.zeros((layers, n_out[0], n_out[1]), dtype=np.int32)
    # one integral image at a time (int32 is exact below 2**31 cells)
    ii = np.zeros((hy + 1, hx + 1), dtype=np.int32 if cells < 2**31 else np.int64)
    for k in range(layers):
        np.cumsum(hist[k], axis=0, out=ii[1:, 1:])
        np.cumsum(ii[1:, 1:], axis=1, out=ii[1:, 1:])
        out[k] = (
            ii[np.ix_(r1, c1)] - ii[np.ix_(r0, c1)] - ii[np.ix_(r1, c0)] + ii[np.ix_(r0, c0)]
        )
    return out


def window_counts(
    forms: np.ndarray,
    *,
    window: tuple[int, int],
    step: tuple[int, int],
    k0: tuple[int, int] = (0, 0),
    n_out: tuple[int, int] | None = None,
    origin: tuple[int, int] = (0, 0),
    what: Literal["classes", "pairs"] = "classes",
) -> np.ndarray:
    """Per-window counts -> int32 array (layers, n_out_y, n_out_x).

    ``forms`` is a 2-D integer array (0 = NULL) whose element [0, 0] is global cell
    ``origin``; outputs ``k0 ..`` along each axis are computed.  Defaults: the whole
    array, ``ceil(size / step)`` outputs per axis.

    ``what="classes"``: counts of forms 1..10 (10 layers).  ``what="pairs"``: adjacent-pair
    counts (11 layers): pairs (a cell and its right or lower neighbour, both inside the
    window, both valid) whose two cells are code ``k`` at ``k - 1`` for codes 1..10, all
    valid pairs at 10 (as :func:`ptrmgeo.ptrm.adjacency.pair_counts` of the window's cells).
    """
    g, n_out, bounds = _lattice_bounds(forms.shape, window, step, k0, n_out, origin)
    if what == "classes":
        return _window_sums(class_histogram(forms, g), bounds, n_out, forms.size)

    ny, nx = forms.shape
    hshape = (N_PAIR_LAYERS, -(-ny // g[0]), -(-nx // g[1]))
    inner, across_x, across_y = (np.zeros(hshape, dtype=np.int32) for _ in range(3))
    _pair_histogram(np.ascontiguousarray(forms), g[0], g[1], inner, across_x, across_y)
    cells = 2 * forms.size  # up to two pairs per cell
    return (_window_sums(inner, bounds, n_out, cells)
            + _window_sums(across_x, bounds, n_out, cells, skip_first=(0, 1))
            + _window_sums(across_y, bounds, n_out, cells, skip_first=(1, 0)))
