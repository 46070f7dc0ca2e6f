"""Spatial arrangement of the forms: counts of adjacent same-class cell pairs.

A *pair* is a cell and its right or lower neighbour, both valid (forms code 1..10).  Per
class ``c`` the count of pairs whose two cells are both ``c`` against the count of all
valid pairs gives the class's *adjacency share*; set against the class's coverage it says
how clumped the class is (its patches' compactness): see :func:`clumping`.  Counts are
integers and additive over cells (each pair is counted at its left / upper cell), so lazy
(dask) results equal eager ones for any chunking and window maps take them from integral
images (:func:`ptrmgeo.ptrm.window.window_pair_counts`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ptrmgeo.errors import InputError
from ptrmgeo.forms import PAPER_ORDER_CODES

#: codes 1..10, then the count of all valid pairs
N_PAIR_LAYERS = 11
#: prefix of a class's adjacency share in score tables and model inputs
ADJACENCY_PREFIX = "adj_"
#: prefix of a class's clumping feature in model feature names
CLUMP_PREFIX = "clump_"


def adj_col(name: str) -> str:
    """Key of a class's adjacency share (``adj_<class>``)."""
    return ADJACENCY_PREFIX + name


def pair_counts(forms: Any) -> Any:
    """Same-class pair counts of codes 1..10 (GRASS order) and the number of valid pairs.

    ``forms``: 2-D integer array (numpy, dask or a DataArray; 0 = NULL).  Returns an int64
    array of 11 values (lazy for dask input): pairs whose two cells are both code ``k`` at
    index ``k - 1``, all pairs of two valid cells at index 10.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.array([[1, 1, 2], [1, 0, 2]], dtype="u1")
    >>> pair_counts(f).tolist()  # 1-1 twice (right, down), 2-2 once (down); 4 valid pairs
    [2, 1, 0, 0, 0, 0, 0, 0, 0, 0, 4]
    """
    data = forms.data if hasattr(forms, "dims") else forms
    if not np.issubdtype(data.dtype, np.integer):
        raise InputError(f"forms must be an integer raster (0 = NULL), got dtype {data.dtype}")
    if data.ndim != 2:
        raise InputError(f"forms must be 2-D, got shape {data.shape}")
    lazy = hasattr(data, "dask")
    if lazy:
        import dask.array as xp
    else:
        xp = np
        data = np.asarray(data)
    f = data.astype(np.int16)
    f = xp.where((f < 0) | (f > 10), 0, f)  # out-of-range codes count as NULL here
    total = 0
    parts = []
    for a, b in ((f[:, :-1], f[:, 1:]), (f[:-1, :], f[1:, :])):
        both = (a > 0) & (b > 0)
        same = xp.where(both & (a == b), a, 0).ravel()
        parts.append(xp.bincount(same, minlength=11)[1:11] if same.size else xp.zeros(
            10, dtype=np.int64))
        total = total + both.sum()
    same_counts = (parts[0] + parts[1]).astype(np.int64)
    out = xp.concatenate([same_counts, xp.asarray(total, dtype=np.int64)[None]])
    return out


def adjacency_shares(counts: np.ndarray) -> np.ndarray:
    """Adjacency share per class in paper order from :func:`pair_counts`' 11 values
    (NaN where there is no valid pair); the last axis holds the 11 layers."""
    counts = np.asarray(counts, dtype=np.float64)
    total = counts[..., 10:11]
    with np.errstate(invalid="ignore", divide="ignore"):
        share = counts[..., [c - 1 for c in PAPER_ORDER_CODES]] / total
    return np.where(total > 0, share, np.nan)


def clumping(adjacency: np.ndarray, fractions: np.ndarray, eps: float) -> np.ndarray:
    """``ln((adjacency share + eps) / (coverage fraction + eps))`` per class.

    Near 0 where the class forms large compact patches (almost every neighbour of a c
    cell is c, so a pair is c-c about as often as a cell is c); about ``ln f`` where its
    cells are scattered at random (a pair is c-c with probability ``f**2``); lower still
    where its cells avoid each other (one-cell-wide lines, a checkerboard).

    Examples
    --------
    >>> import numpy as np
    >>> round(float(clumping(np.array([0.25]), np.array([0.25]), 0.002)[0]), 3)  # compact
    0.0
    >>> round(float(clumping(np.array([0.0625]), np.array([0.25]), 0.002)[0]), 2)  # random
    -1.36
    """
    return np.log((np.asarray(adjacency, dtype=np.float64) + eps)
                  / (np.asarray(fractions, dtype=np.float64) + eps))
