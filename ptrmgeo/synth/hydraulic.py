"""Hydraulic erosion (SF fluvial, SC coastal): particle (droplet) erosion.

Droplets (``rain`` per cell, start points drawn in numpy from the seed) follow the
downhill gradient and carry sediment up to a capacity that grows with slope, speed and
water (Beyer 2015, after the sediment-capacity model of Mei et al. 2007 / Šťava et al.
2008); they erode where under capacity and deposit where over it or where they climb,
which fills pits and carves connected drainage channels.  Heights are handled in cell
units (metres / cell size), so the parameters act on slopes and behave the same at any
cell size.  Coastal erosion weights the capacity by a Gaussian band around sea level and
deposits everything carried into the sea.

Mass: terrain after + sediment exported across the border = terrain before (rounding
only); the exported volume is in ``attrs["sediment_exported_m3"]``.  Cells within the
brush radius + 1 of the border are never eroded (fixed base level).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth import erosion_kernels
from ptrmgeo.synth._dem import cell_size, heights, like
from ptrmgeo.synth.params import Param, validate
from ptrmgeo.synth.rng import generator

_STREAM_RAIN = 3

#: parameters of :func:`hydraulic_erode` (and of the SF and SC kinds)
HYDRAULIC_PARAMS: tuple[Param, ...] = (
    Param("rain", 1.0, 0.0, 50.0, "droplets/cell", "droplets per cell", lo_open=True),
    Param("lifetime", 64, 2, 1024, "steps", "steps (≈ cells) per droplet", integer=True),
    Param("inertia", 0.05, 0.0, 0.99, "", "share of the previous direction kept"),
    Param("capacity", 1.5, 0.0, 100.0, "",
          "sediment capacity factor (× slope × speed × water)", lo_open=True),
    Param("min_slope", 0.01, 0.0, 1.0, "", "slope floor of the capacity"),
    Param("erosion", 0.3, 0.0, 1.0, "", "share of free capacity eroded per step", lo_open=True),
    Param("deposition", 0.3, 0.0, 1.0, "", "share of excess sediment deposited per step",
          lo_open=True),
    Param("evaporation", 0.01, 0.0, 0.5, "", "share of water lost per step"),
    Param("gravity", 4.0, 0.0, 100.0, "", "speed gain per unit drop", lo_open=True),
    Param("max_speed", 4.0, 0.0, 100.0, "", "speed cap", lo_open=True),
    Param("radius", 1, 0, 8, "cells", "erosion brush radius (1: channels 3 cells wide)",
          integer=True),
)


def brush(radius: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Erosion brush: row/column offsets and cone weights (sum 1) within ``radius`` cells."""
    di, dj = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    d = np.hypot(di, dj)
    inside = d <= radius
    w = np.maximum(radius + 1.0 - d[inside], 0.0)
    return (di[inside].astype(np.int64), dj[inside].astype(np.int64), w / w.sum())


def hydraulic_erode(
    dem: xr.DataArray,
    *,
    seed: int = 0,
    sea_level: float | None = None,
    band: float | None = None,
    **params: float,
) -> xr.DataArray:
    """Droplet-erode ``dem`` (projected, metres, no NaN); returns a float32 DEM on its grid.

    ``params`` are those of :data:`HYDRAULIC_PARAMS` (defaults filled in, bad values raise
    ParameterError).  With ``sea_level`` (m) and ``band`` (m, > 0) the erosion is coastal.
    attrs gain ``sediment_exported_m3``.
    """
    p = validate("hydraulic erosion", HYDRAULIC_PARAMS, params)
    coastal = sea_level is not None
    if coastal and (band is None or band <= 0):
        raise ParameterError(f"band = {band}; coastal erosion needs a band > 0 m")
    cell = cell_size(dem)
    z = heights(dem) / cell
    ny, nx = z.shape
    margin = int(p["radius"]) + 1
    if min(ny, nx) <= 2 * margin + 2:
        raise ParameterError(f"hydraulic erosion needs a grid wider than {2 * margin + 2} cells")
    n = max(1, int(round(float(p["rain"]) * ny * nx)))
    rng = generator(seed, _STREAM_RAIN)
    starts = np.empty((n, 2))
    starts[:, 0] = rng.uniform(margin, nx - 1 - margin, n)
    starts[:, 1] = rng.uniform(margin, ny - 1 - margin, n)
    bi, bj, bw = brush(int(p["radius"]))
    exported = erosion_kernels.droplets(
        z, starts, int(p["lifetime"]), float(p["inertia"]), float(p["capacity"]),
        float(p["min_slope"]), float(p["erosion"]), float(p["deposition"]),
        float(p["evaporation"]), float(p["gravity"]), bi, bj, bw, coastal,
        (sea_level or 0.0) / cell, (band or 1.0) / cell, margin, float(p["max_speed"]),
    )
    return like(dem, z * cell, sediment_exported_m3=float(exported) * cell * cell * cell)
