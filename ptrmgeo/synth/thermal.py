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

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth import erosion_kernels
from ptrmgeo.synth._dem import cell_size, heights, like

log = logging.getLogger(__name__)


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

    ``talus`` in degrees (0, 89] or None; ``talus_quantile`` in [0.05, 0.99]; ``rate`` is
    the fraction (0, 0.5] of the excess drop moved per iteration.  Mass is conserved.
    attrs gain ``talus_deg`` (the angle used).
    """
    if talus is not None and not 0 < talus <= 89:
        raise ParameterError(f"talus = {talus:g} is out of range; allowed (0, 89] deg")
    if not 0.05 <= talus_quantile <= 0.99:
        raise ParameterError(f"talus_quantile = {talus_quantile:g}; allowed [0.05, 0.99]")
    if not 0 < rate <= 0.5:
        raise ParameterError(f"rate = {rate:g} is out of range; allowed (0, 0.5]")
    if int(iterations) < 0:
        raise ParameterError(f"iterations = {iterations}; must be >= 0")
    cell = cell_size(dem)
    z = heights(dem)
    t = talus_tan(z, cell, talus, talus_quantile)
    log.debug("thermal erosion: talus %.2f° over %d iterations", math.degrees(math.atan(t)),
              iterations)
    out = erosion_kernels.thermal(z, t, cell, int(iterations), float(rate))
    return like(dem, out, talus_deg=math.degrees(math.atan(t)))
