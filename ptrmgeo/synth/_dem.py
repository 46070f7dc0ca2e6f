"""Checks shared by the erosion functions that take a DEM DataArray."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, source_name
from ptrmgeo.geo import cell_size_m


def cell_size(dem: xr.DataArray) -> float:
    """Square cell size in metres (:func:`ptrmgeo.geo.cell_size_m`) of a projected DEM.

    InputError for a lat-lon DEM or cells that are not square on the ground.
    """
    import rioxarray  # noqa: F401

    name = source_name(dem)
    if dem.ndim != 2:
        raise InputError(f"{name}: expected a 2-D (y, x) DEM, got dims {dem.dims}")
    crs = dem.rio.crs
    if crs is not None and not crs.is_projected:
        raise InputError(f"{name}: erosion needs a projected CRS in metres, got {crs}")
    dx, dy = cell_size_m(dem)
    if dx <= 0 or not np.isclose(dx, dy, rtol=1e-6):
        raise InputError(f"{name}: erosion needs square cells, got {dx:g} x {dy:g} m")
    return float(dx)


def heights(dem: xr.DataArray) -> np.ndarray:
    """The DEM's values as a float64 numpy array; InputError if any is NaN/inf."""
    z = np.asarray(dem.values, dtype=np.float64)
    if not np.isfinite(z).all():
        name = source_name(dem)
        raise InputError(f"{name}: erosion needs a DEM without NaN/nodata cells")
    return z


def like(dem: xr.DataArray, z: np.ndarray, **attrs: object) -> xr.DataArray:
    """``z`` (float32) on ``dem``'s grid with its attrs updated by ``attrs``."""
    out = dem.copy(data=z.astype(np.float32))
    out.attrs = {**dem.attrs, **attrs}
    return out
