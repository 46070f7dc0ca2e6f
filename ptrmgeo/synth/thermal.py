"""Thermal erosion (ST): Musgrave-style talus-angle material transport.

The talus threshold is relative by default: ``talus_quantile`` = q sets tan(talus) to the
q-quantile of the input's steepest-descent slopes, so it scales with the cell size and
the relief.  (At 200 m cells no noise terrain is steeper than about 33°, so a fixed talus
angle of 30–35° would move nothing.)  An explicit ``talus`` angle in degrees overrides it;
one steeper than every slope of the input is logged as a warning (it does nothing).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import xarray as xr

from ptrmgeo.synth import erosion_kernels
from ptrmgeo.synth._dem import cell_size, heights, like
from ptrmgeo.synth.params import Param, validate

log = logging.getLogger(__name__)

#: parameters of :func:`thermal_erode` (and of the ST kind)
THERMAL_PARAMS: tuple[Param, ...] = (
    Param("talus", None, 0.0, 89.0, "deg",
          "talus angle; default: relative, from talus_quantile", lo_open=True),
    Param("talus_quantile", 0.5, 0.05, 0.99, "",
          "tan(talus) = this quantile of the input's slopes (scales with cell size and relief)"),
    Param("iterations", 500, 1, 100000, "", "thermal iterations", integer=True),
    Param("rate", 0.5, 0.0, 0.5, "", "fraction of the excess drop moved per iteration",
          lo_open=True),
)


def talus_tan(z: np.ndarray, cell: float, talus: float | None, quantile: float) -> float:
    """tan(talus angle) to use: from ``talus`` degrees, else the slope ``quantile``."""
    slopes = erosion_kernels.max_slope(z, cell)
    if talus is not None:
        t = math.tan(math.radians(talus))
        steepest = float(slopes.max())
        if t >= steepest:
            log.warning(
                "thermal erosion: talus %.1f° is steeper than every slope of the input "
                "(max %.1f°); nothing will move — use talus_quantile instead",
                talus, math.degrees(math.atan(steepest)),
            )
        return t
    return float(np.quantile(slopes, quantile))


def thermal_erode(
    dem: xr.DataArray,
    *,
    talus: float | None = None,
    talus_quantile: float = 0.5,
    iterations: int = 500,
    rate: float = 0.5,
) -> xr.DataArray:
    """Thermally erode ``dem`` (projected, metres, no NaN); returns a float32 DEM on its grid.

    Parameters as in :data:`THERMAL_PARAMS` (``talus`` degrees or None, ``talus_quantile``,
    ``iterations``, ``rate``); bad values raise ParameterError.  Mass is conserved.
    attrs gain ``talus_deg`` (the angle used).
    """
    p = validate("thermal erosion", THERMAL_PARAMS, {
        "talus": talus, "talus_quantile": talus_quantile, "iterations": iterations, "rate": rate})
    cell = cell_size(dem)
    z = heights(dem)
    t = talus_tan(z, cell, p["talus"], p["talus_quantile"])
    log.debug("thermal erosion: talus %.2f° over %d iterations", math.degrees(math.atan(t)),
              p["iterations"])
    out = erosion_kernels.thermal(z, t, cell, p["iterations"], p["rate"])
    return like(dem, out, talus_deg=math.degrees(math.atan(t)))
