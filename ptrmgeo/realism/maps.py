"""Sliding-window maps for models that stack several geomorphon settings.

Kept for callers of :func:`stacked_map`: :func:`ptrmgeo.ptrm.window.ptrm_map` is the one
window-map path and scores every model, stacked ones included, from a DEM.
"""

from __future__ import annotations

import xarray as xr

from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.ptrm.window import ptrm_map


def stacked_map(dem: xr.DataArray, model: PTRMModel, *, window: int | str, step: int | str,
                min_valid: float = 0.5, overrides: dict | None = None) -> xr.DataArray:
    """:func:`ptrmgeo.ptrm.window.ptrm_map` of a (prepared) DEM under ``model``;
    ``overrides``: geomorphon parameters replacing the primary setting's."""
    return ptrm_map(dem, window=window, step=step, model=model, min_valid=min_valid,
                    geomorphon=overrides)
