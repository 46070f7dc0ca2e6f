"""Window class counts from integral images (summed-area tables): plain arrays only.

The cost is O(cells) per class whatever the window size: one cumulative sum per
class, then four look-ups per window.  Everything outside the array counts as
NULL (zero padding), so a block padded with a halo gives the same numbers as the
whole array.
"""

from __future__ import annotations

import numpy as np

N_FORMS = 10


def window_bounds(
    k0: int, n_out: int, step: int, window: int, origin: int, size: int
) -> tuple[np.ndarray, np.ndarray]:
    """Start/stop indices (local to an array of ``size`` whose index 0 is global ``origin``)
    of the windows of output cells ``k0 .. k0 + n_out - 1``, clipped to the array.

    Output cell k is the coarse cell ``[k*step, (k+1)*step)``; its window is
    ``window`` cells starting at ``k*step + (step - window)//2`` (centred on it, to
    half a cell when ``step - window`` is odd).
    """
    k = np.arange(k0, k0 + n_out, dtype=np.int64)
    start = k * step + (step - window) // 2 - origin
    stop = start + window
    return np.clip(start, 0, size), np.clip(stop, 0, size)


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
    r0, r1 = window_bounds(k0[0], n_out[0], step[0], window[0], origin[0], ny)
    c0, c1 = window_bounds(k0[1], n_out[1], step[1], window[1], origin[1], nx)
    out = np.zeros((N_FORMS, n_out[0], n_out[1]), dtype=np.int32)
    # one integral image at a time (int32 is exact below 2**31 cells)
    ii = np.zeros((ny + 1, nx + 1), dtype=np.int32 if ny * nx < 2**31 else np.int64)
    for code in range(1, N_FORMS + 1):
        np.cumsum(forms == code, axis=0, out=ii[1:, 1:])
        np.cumsum(ii[1:, 1:], axis=1, out=ii[1:, 1:])
        out[code - 1] = (
            ii[np.ix_(r1, c1)] - ii[np.ix_(r0, c1)] - ii[np.ix_(r1, c0)] + ii[np.ix_(r0, c0)]
        )
    return out

