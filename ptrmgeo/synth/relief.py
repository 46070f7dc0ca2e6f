"""Relief of the synthetic terrains: presets by local relief, or an exact elevation range.

``relief`` of :func:`ptrmgeo.synth.synth` is one of

- a preset name: the heights are scaled (times a constant, min at 0 m or, for coasts,
  sea level at 0 m) so that the **median 5-km local relief** (max − min height in every
  5 km × 5 km moving window, median over the land cells) equals the preset's target:

  ==========  =========  ===================================================
  preset      target m   real terrain it stands for (200 m cells)
  ==========  =========  ===================================================
  hills       200        hilly fluvial land (Franconia, Luxembourg): 120–270 m
  mountains   700        mountain ranges (Sierra Nevada, Pyrenees foothills; default)
  alpine      1300       Alpine / Himalayan ranges: 900–1500 m (Pyrenees, Himalaya)
  ==========  =========  ===================================================

- a number ``hi`` or a pair ``(lo, hi)`` in metres: the heights are mapped exactly onto
  [lo, hi] (the behaviour before presets existed; ``synth-set`` and old scripts that pass
  ``--relief LO HI`` get what they got).

Scaling by a constant keeps the drainage network (routing, depressions, θ, Hack) of the
landscape-evolution kinds unchanged; with the default slope exponent n = 1 it is exactly the
surface the same model reaches with uplift times that constant (the equations are linear in
height), which is how ``params["uplift_effective_m_per_yr"]`` is reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ptrmgeo.errors import ParameterError

#: preset name -> target median 5-km local relief (m)
PRESETS: dict[str, float] = {"hills": 200.0, "mountains": 700.0, "alpine": 1300.0}
#: the relief every kind gets when none is given
DEFAULT_PRESET = "mountains"
#: side of the moving window of the local-relief statistic (m)
WINDOW_M = 5000.0


def local_relief(z: np.ndarray, cell: float, *, window_m: float = WINDOW_M) -> np.ndarray:
    """Max − min height (m) in a ``window_m`` square moving window around every cell.

    NaN cells (sea, nodata) are left out of the windows (they count as neither max nor
    min); a window with no finite cell gives NaN.
    """
    from scipy import ndimage

    z = np.asarray(z, dtype=np.float64)
    size = max(3, int(round(window_m / cell)) | 1)  # odd number of cells
    ok = np.isfinite(z)
    hi = ndimage.maximum_filter(np.where(ok, z, -np.inf), size=size, mode="nearest")
    lo = ndimage.minimum_filter(np.where(ok, z, np.inf), size=size, mode="nearest")
    out = hi - lo
    out[~np.isfinite(out)] = np.nan
    return out


def median_local_relief(z: np.ndarray, cell: float, *, window_m: float = WINDOW_M) -> float:
    """Median over the finite cells of :func:`local_relief` (m)."""
    r = local_relief(z, cell, window_m=window_m)
    return float(np.nanmedian(r[np.isfinite(np.asarray(z, dtype=np.float64))]))


def parse_relief(relief: str | float | Sequence[float] | None) -> str | tuple[float, float]:
    """``relief`` checked: a preset name (lower case) or an exact (lo, hi) range in metres.

    None means :data:`DEFAULT_PRESET`.  Raises ParameterError for an unknown preset, a
    negative or zero relief, or lo ≥ hi.
    """
    if relief is None:
        return DEFAULT_PRESET
    if isinstance(relief, str):
        name = relief.strip().lower()
        if name in PRESETS:
            return name
        try:
            relief = float(name)
        except ValueError:
            raise ParameterError(
                f"relief {relief!r} is unknown; choose a preset ({', '.join(PRESETS)}) or metres"
            ) from None
    if isinstance(relief, bool):
        raise ParameterError(f"relief: expected a preset or metres, got {relief!r}")
    if isinstance(relief, int | float | np.number):
        lo, hi = 0.0, float(relief)
        if not hi > 0:
            raise ParameterError(f"relief = {hi:g} m: must be positive (or a (lo, hi) range)")
    else:
        try:
            lo, hi = (float(v) for v in relief)
        except (TypeError, ValueError):
            raise ParameterError(
                f"relief: expected a preset ({', '.join(PRESETS)}), hi or (lo, hi) in metres, "
                f"got {relief!r}"
            ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not hi > lo or hi - lo > 20000:
        raise ParameterError(
            f"relief = ({lo:g}, {hi:g}) m: need finite lo < hi with hi - lo <= 20000 m"
        )
    return lo, hi


def scale_factor(z: np.ndarray, cell: float, preset: str, *, base: float = 0.0) -> float:
    """Constant c such that (z − base)·c has the preset's median 5-km local relief."""
    r = median_local_relief(np.asarray(z, dtype=np.float64) - base, cell)
    return PRESETS[preset] / r if r > 0 else 1.0


def apply_relief(
    z: np.ndarray, cell: float, relief: str | tuple[float, float], *, base: float | None = None
) -> tuple[np.ndarray, float]:
    """Heights ``z`` scaled to ``relief`` (from :func:`parse_relief`) and the scale used.

    A preset scales z − base by a constant (base = min(z) unless given, e.g. the sea level
    of a coast, which stays at 0 m); a (lo, hi) range maps z affinely onto [lo, hi]
    (NaN cells stay NaN).
    """
    z = np.asarray(z, dtype=np.float64)
    if isinstance(relief, str):
        b = float(np.nanmin(z)) if base is None else float(base)
        c = scale_factor(z, cell, relief, base=b)
        return (z - b) * c, c
    lo, hi = relief
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    if zmax - zmin <= 0:
        return np.where(np.isfinite(z), lo, np.nan), 0.0
    c = (hi - lo) / (zmax - zmin)
    return lo + (z - zmin) * c, c
