"""Summary statistics of a terrain on its own grid: slope, local relief, drainage.

The numbers of the ``docs/synth.md`` table (synthetic kinds and presets beside real tiles):
slope mean and 90th percentile (degrees, steepest drop to the 8 neighbours), median 5-km
local relief (m, :mod:`ptrmgeo.synth.relief`), and the drainage metrics of
:mod:`ptrmgeo.synth.drainage`.  NaN cells (sea, nodata) are left out.

Example
-------
>>> import ptrmgeo
>>> from ptrmgeo.synth.stats import terrain_stats
>>> s = terrain_stats(ptrmgeo.synth("SP", size=64, seed=1).values, 200.0)
>>> sorted(s)[:3]
['closed_depression_share', 'concavity', 'hack_exponent']
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.synth.diagnostics import slope_tan
from ptrmgeo.synth.drainage import drainage_metrics
from ptrmgeo.synth.relief import median_local_relief


def slope_degrees(z: np.ndarray, cell: float) -> np.ndarray:
    """Steepest drop to any of the 8 neighbours per cell (degrees); NaN cells stay NaN and
    are no neighbour (a coast cell's slope is over land)."""
    z = np.asarray(z, dtype=np.float64)
    out = np.degrees(np.arctan(slope_tan(z, cell)))
    out[~np.isfinite(z)] = np.nan
    return out


def terrain_stats(z: np.ndarray, cell: float) -> dict[str, float]:
    """slope_mean, slope_p90 (deg), relief5_m, closed_depression_share, concavity,
    hack_exponent of heights ``z`` (m; NaN = sea/nodata)."""
    s = slope_degrees(z, cell)
    s = s[np.isfinite(s)]
    d = drainage_metrics(z, cell)
    return {
        "slope_mean": float(s.mean()), "slope_p90": float(np.percentile(s, 90)),
        "relief5_m": median_local_relief(z, cell),
        "closed_depression_share": d.closed_depression_share, "concavity": d.concavity,
        "hack_exponent": d.hack_exponent,
    }
