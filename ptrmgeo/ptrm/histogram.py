"""Geomorphon class histograms: counts and coverage fractions of the ten forms.

Only valid cells are counted: forms code 0 (NULL) never is, and an optional
``valid`` mask removes more.  Counts are integers, so the lazy (dask) result is
identical to the eager one for any chunking.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_CODE, FORMS, PAPER_ORDER, PAPER_ORDER_CODES

log = logging.getLogger(__name__)

#: codes 1..10 in GRASS order, as used for count vectors
N_FORMS = len(FORMS)


def _data(forms: xr.DataArray | np.ndarray) -> Any:
    data = forms.data if isinstance(forms, xr.DataArray) else forms
    return data


def form_counts(
    forms: xr.DataArray | np.ndarray, *, valid: xr.DataArray | np.ndarray | None = None
) -> Any:
    """Cell counts of forms 1..10 (GRASS code order) over valid cells.

    Returns a length-10 int64 numpy array, or a lazy dask array when ``forms`` is
    dask-backed.  Values outside 0..10 are reported when the counts are computed.
    """
    data = _data(forms)
    if not np.issubdtype(data.dtype, np.integer):
        raise InputError(
            f"forms must be an integer raster (uint8, 0 = NULL), got dtype {data.dtype}"
        )
    if valid is not None:
        mask = _data(valid)
        if mask.shape != data.shape:
            raise InputError(f"valid mask shape {mask.shape} != forms shape {data.shape}")
        if hasattr(data, "dask") or hasattr(mask, "dask"):
            import dask.array as da

            data = da.where(mask, data, 0)
        else:
            data = np.where(mask, data, 0)
    if hasattr(data, "dask"):
        import dask.array as da

        flat = data.ravel().astype(np.int16)
        flat = da.where((flat < 0) | (flat > N_FORMS), N_FORMS + 1, flat)
        counts = da.bincount(flat, minlength=N_FORMS + 2)
        return counts.map_blocks(_check_counts, dtype=np.int64, chunks=((N_FORMS,),))
    flat = np.asarray(data).ravel().astype(np.int16)
    flat = np.where((flat < 0) | (flat > N_FORMS), N_FORMS + 1, flat)
    return _check_counts(np.bincount(flat, minlength=N_FORMS + 2))


def _check_counts(counts: np.ndarray) -> np.ndarray:
    bad = int(counts[N_FORMS + 1 :].sum())
    if bad:
        raise InputError(f"forms raster has {bad} cells with values outside 0..10")
    return counts[1 : N_FORMS + 1].astype(np.int64)


def histogram_from_counts(counts: np.ndarray) -> pd.DataFrame:
    """A 10-row table (paper order) from counts of codes 1..10 in GRASS order.

    Columns: ``code``, ``grass_name``, ``short``, ``count``, ``fraction`` (of valid
    cells; NaN when there are none).  Index: paper names.
    """
    counts = np.asarray(counts, dtype=np.int64)
    if counts.shape != (N_FORMS,):
        raise InputError(f"need 10 counts (codes 1..10), got shape {counts.shape}")
    total = int(counts.sum())
    rows = []
    for code in PAPER_ORDER_CODES:
        f = BY_CODE[code]
        n = int(counts[code - 1])
        rows.append(
            {
                "code": code,
                "grass_name": f.name,
                "short": f.short,
                "count": n,
                "fraction": n / total if total else np.nan,
            }
        )
    df = pd.DataFrame(rows, index=pd.Index(PAPER_ORDER, name="form"))
    df.attrs["n_valid"] = total
    return df


def form_histogram(
    forms: xr.DataArray | np.ndarray, *, valid: xr.DataArray | np.ndarray | None = None
) -> pd.DataFrame:
    """Counts and coverage fractions of the ten forms over valid (non-0) cells.

    Rows are in the paper's order (index = paper names); columns ``code``,
    ``grass_name``, ``short``, ``count``, ``fraction``.  ``df.attrs["n_valid"]`` is
    the number of cells counted.  Dask-backed input is reduced lazily and computed
    once here; use :func:`form_counts` to keep it lazy.
    """
    counts = form_counts(forms, valid=valid)
    if hasattr(counts, "dask"):
        counts = counts.compute()
    hist = histogram_from_counts(counts)
    if hist.attrs["n_valid"] == 0:
        log.warning("forms raster has no valid cells: all fractions are NaN")
    return hist


def fractions_series(hist: pd.DataFrame) -> pd.Series:
    """The ``fraction`` column of a histogram as a Series indexed by paper name."""
    return hist["fraction"].astype(float).rename("fraction")
