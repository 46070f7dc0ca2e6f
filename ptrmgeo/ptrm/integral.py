"""Window class counts from integral images (summed-area tables): plain arrays only.

The cost is O(cells) whatever the window size.  Window edges fall on a lattice: with a
step ``s``, a window ``w`` and the array's ``origin``, every edge is a multiple of
``g = gcd(s, w, (s - w) // 2, origin)`` cells (25 for 100 km windows every 10 km at 200 m).
So the forms are first reduced to a class histogram of ``g x g`` cells (one pass, numba),
and the integral images are built on that histogram, ``g**2`` times smaller, then four
look-ups per window.  Everything outside the array counts as NULL (zero padding), so a
block padded with a halo gives the same numbers as the whole array.
"""

from __future__ import annotations

import math

import numba
import numpy as np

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


def window_counts(
    forms: np.ndarray,
    *,
    window: tuple[int, int],
    step: tuple[int, int],
    k0: tuple[int, int] = (0, 0),
    n_out: tuple[int, int] | None = None,
    origin: tuple[int, int] = (0, 0),
) -> np.ndarray:
    """Per-window counts of forms 1..10 -> int32 array (10, n_out_y, n_out_x).

    ``forms`` is a 2-D integer array (0 = NULL) whose element [0, 0] is global cell
    ``origin``; outputs ``k0 ..`` along each axis are computed.  Defaults: the whole
    array, ``ceil(size / step)`` outputs per axis.
    """
    ny, nx = forms.shape
    if n_out is None:
        n_out = (-(-ny // step[0]), -(-nx // step[1]))
    g = tuple(math.gcd(lattice(s, w), o) for s, w, o in zip(step, window, origin, strict=True))
    hist = class_histogram(forms, g)
    bounds = []
    for axis in range(2):
        s, w, o, gg = step[axis], window[axis], origin[axis], g[axis]
        bounds.append(window_bounds(k0[axis], n_out[axis], s // gg, w // gg, o // gg,
                                    hist.shape[1 + axis], offset=((s - w) // 2) // gg))
    (r0, r1), (c0, c1) = bounds
    hy, hx = hist.shape[1:]
    out = np.zeros((N_FORMS, n_out[0], n_out[1]), dtype=np.int32)
    # one integral image at a time (int32 is exact below 2**31 cells)
    ii = np.zeros((hy + 1, hx + 1), dtype=np.int32 if ny * nx < 2**31 else np.int64)
    for code in range(N_FORMS):
        np.cumsum(hist[code], axis=0, out=ii[1:, 1:])
        np.cumsum(ii[1:, 1:], axis=1, out=ii[1:, 1:])
        out[code] = (
            ii[np.ix_(r1, c1)] - ii[np.ix_(r0, c1)] - ii[np.ix_(r1, c0)] + ii[np.ix_(r0, c0)]
        )
    return out
