"""Physical measures of terrain: drainage, slopes, hypsometry, spectrum, valley share.

Plain functions of a DEM (an ``xarray.DataArray`` on a projected grid in metres, or a 2-D
numpy array of heights in metres with ``cell=`` its cell size in metres) that return one
number each.  NaN cells (sea, voids) are left out everywhere; routing treats them, and the
DEM border, as base level (water leaving the land there is gone).  Routing and depression
filling are fastscapelib's (:mod:`ptrmgeo.synth.drainage`: D8 single-flow router,
priority-flood filling, MST routing across depressions).

A measure that is not defined for the input (a constant DEM has no slope–area relation,
a DEM with no land has nothing) raises :class:`UndefinedMeasure` with the reason;
:func:`terrain_measures` computes all of them, never raises for such input, and returns
NaN with the reason for each undefined one.

==============================  =========  ===========================================
measure (``terrain_measures``)  unit       the 40 real DEMs of the realism corpus at
                                           200 m (``ptrmgeo/data/evaluate-reference.csv``)
==============================  =========  ===========================================
valley_share                    fraction   0.015–0.197 (geomorphon *valley*, search 3;
                                           fluvial 0.13–0.20, glacial 0.09–0.16)
closed_depression_share         fraction   0.004–0.24 of the land (basin and range up
                                           to 0.24, the others ≤ 0.12); noise 0.15–0.3
concavity                       1          θ 0.11–0.47 (fluvial 0.11–0.32)
drainage_density                km⁻¹       0.45–1.03: channel length per land area,
                                           channels draining > 1 km²
slope_mean, slope_p10/50/90     degrees    mean 0.8–24.1 (glacial 6.6–24.1)
slope_at_matched_relief         degrees    10.0–26.2 (fluvial 12.7–17.4): mean slope
                                           with the heights scaled to a 700 m median
                                           5-km relief
relief_5km                      m          median 5-km local relief
hypsometric_integral            fraction   0.06–0.56: (mean − min) / (max − min)
spectral_slope                  1          1.8–3.6: β of P(k) ∝ k^-β, 0.8–20 km
==============================  =========  ===========================================

The measures are computed on the DEM's own grid: valley share (geomorphons at search 3
cells) and the drainage numbers depend on the cell size; give DEMs at 200 m cells
(``ptrmgeo.ptrm.prepare.prepare_dem``) to compare with the reference column.

Examples
--------
>>> import numpy as np
>>> from ptrmgeo import measures
>>> y, x = np.mgrid[0:128, 0:128]
>>> plane = 0.05 * x * 200.0                       # a plane inclined 5 % to the east
>>> round(measures.slope_stats(plane, cell=200.0)["slope_p50"], 2)   # atan 0.05
2.86
>>> m = measures.terrain_measures(np.zeros((64, 64)), cell=200.0)
>>> m.values["concavity"], m.reasons["concavity"]
(nan, 'constant DEM (no relief)')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, PtrmgeoError
from ptrmgeo.forms import BY_NAME
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import dem_from_array
from ptrmgeo.synth._dem import cell_size
from ptrmgeo.synth.diagnostics import radial_spectrum, slope_tan
from ptrmgeo.synth.drainage import closed_depression_share as _share
from ptrmgeo.synth.drainage import route
from ptrmgeo.synth.relief import median_local_relief
from ptrmgeo.synth.stats import slope_degrees as _slope

#: channels: cells draining more than this area (m²) for drainage density
CHANNEL_AREA_M2 = 1.0e6
#: median 5-km local relief (m) that :func:`slope_at_matched_relief` scales to
MATCHED_RELIEF_M = 700.0
#: wavelengths (m) of the spectral-slope fit
SPECTRUM_WAVELENGTHS_M = (800.0, 20000.0)
#: smallest number of land cells for any measure
MIN_CELLS = 16 * 16

#: unit of every measure of :func:`terrain_measures`
UNITS: dict[str, str] = {
    "valley_share": "fraction of land cells",
    "closed_depression_share": "fraction of land cells",
    "concavity": "1 (theta of S ~ A^-theta)",
    "drainage_density": "km of channel per km2 of land",
    "slope_mean": "degrees",
    "slope_p10": "degrees",
    "slope_p50": "degrees",
    "slope_p90": "degrees",
    "slope_at_matched_relief": f"degrees at {MATCHED_RELIEF_M:g} m median 5-km relief",
    "relief_5km": "m",
    "hypsometric_integral": "fraction",
    "spectral_slope": "1 (beta of P(k) ~ k^-beta)",
}


class UndefinedMeasure(PtrmgeoError, ValueError):
    """A measure is not defined for this DEM (the message says why)."""


def _heights(dem: xr.DataArray | np.ndarray, cell: float | None) -> tuple[np.ndarray, float]:
    """float64 heights (NaN = no data) and the square cell size in metres."""
    if isinstance(dem, xr.DataArray):
        c = cell_size(dem) if cell is None else float(cell)
        z = np.asarray(dem.values, dtype=np.float64)
    else:
        if cell is None:
            raise InputError("a numpy height map needs cell= (its cell size in metres)")
        c = float(cell)
        z = np.asarray(dem, dtype=np.float64)
    if z.ndim != 2:
        raise InputError(f"expected a 2-D height map, got shape {z.shape}")
    if not (math.isfinite(c) and c > 0):
        raise InputError(f"cell size must be a positive number of metres, got {c!r}")
    z = np.where(np.isfinite(z), z, np.nan)
    return z, c


def _check(z: np.ndarray, *, relief: bool = True) -> np.ndarray:
    """The land mask; UndefinedMeasure for too little land or (if ``relief``) no relief."""
    land = np.isfinite(z)
    n = int(land.sum())
    if n < MIN_CELLS:
        raise UndefinedMeasure(f"only {n} valid cells (need {MIN_CELLS})")
    if relief and float(np.nanmax(z) - np.nanmin(z)) <= 0.0:
        raise UndefinedMeasure("constant DEM (no relief)")
    return land


def valley_share(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
                 search: int = 3, flat: float = 1.0) -> float:
    """Share of land cells whose geomorphon is *valley* (GRASS ``r.geomorphon``, search
    ``search`` cells, flatness ``flat`` degrees).  Real terrain at 200 m: 0.02–0.20.

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:64, 0:64]
    >>> noise = np.random.default_rng(0).uniform(0, 0.5, size=x.shape)  # 0.5 m roughness
    >>> v = 20.0 * np.abs(x - 31.5) + 5.0 * y + noise  # one V-shaped valley running north
    >>> round(valley_share(v, cell=200.0), 4)           # its 2 axis columns of 64
    0.0312
    """
    z, c = _heights(dem, cell)
    land = _check(z, relief=False)
    ny, nx = z.shape
    da = dem_from_array(z, transform=(-nx * c / 2, ny * c / 2, c), crs="EPSG:3857")
    forms = np.asarray(geomorphons(da, search=search, flat=flat, threads=1).values)
    valid = land & (forms > 0)
    if not valid.any():
        raise UndefinedMeasure("no cell has a geomorphon (DEM too small for the search radius)")
    return float((forms[valid] == BY_NAME["valley"].code).mean())


def closed_depression_share(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
                            fill_tol: float = 0.5) -> float:
    """Share of land cells raised by more than ``fill_tol`` m when every closed depression is
    filled to its spill point (priority flood; NaN cells and the border drain).  Real terrain
    at 200 m: 0.005–0.11; noise terrain 0.2–0.4; a constant DEM 0.

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:64, 0:64]
    >>> r = np.hypot(x - 31.5, y - 31.5)
    >>> bowl = np.where(r < 20, 0.5 * r**2, 300.0 - r)  # a bowl of radius 20 cells on a dome
    >>> round(closed_depression_share(bowl, cell=200.0), 2)     # pi 20² / 64²
    0.31
    """
    z, c = _heights(dem, cell)
    _check(z, relief=False)
    return _share(z, c, fill_tol=fill_tol)


@dataclass(frozen=True)
class _Routing:
    area: np.ndarray  #: drainage area per node (m²)
    slope: np.ndarray  #: drop to the receiver over its distance (m/m)
    dist: np.ndarray  #: distance to the receiver (m)
    outlet: np.ndarray  #: node is its own receiver
    land: np.ndarray  #: flat land mask


def _route(z: np.ndarray, c: float) -> _Routing:
    r = route(z, c)
    rec, dist, area, land = r.receivers, r.distance, r.area, r.land
    zf = r.heights
    outlet = rec == np.arange(rec.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(outlet, 0.0, (zf - zf[rec]) / np.where(outlet, 1.0, dist))
    return _Routing(area, slope, dist, outlet, land)


def concavity(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
              min_area: float = 2.0e6, min_cells: int = 30) -> float:
    """Concavity θ of the slope–area relation S ∝ A^-θ: least squares of log S on log A
    over land cells draining more than ``min_area`` m² with S > 0 (D8, routed across
    depressions).  Real terrain: 0.15–0.50 (fluvial 0.26–0.50); noise 0.1–0.2.

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:32, 0:256]
    >>> d = 256.0 - x                                   # cells from the divide (east edge)
    >>> z = 5000.0 - 50.0 * np.sqrt(d)                  # S ~ d^-0.5, A ~ d: θ = 0.5
    >>> round(concavity(z, cell=200.0, min_area=1e5), 2)
    0.48
    >>> round(concavity(5000.0 - 0.1 * d, cell=200.0, min_area=1e5), 6)  # straight: θ = 0
    0.0
    >>> concavity(np.full((64, 64), 10.0), cell=200.0)
    Traceback (most recent call last):
    ...
    ptrmgeo.measures.UndefinedMeasure: constant DEM (no relief)
    """
    z, c = _heights(dem, cell)
    _check(z)
    return _concavity(_route(z, c), min_area=min_area, min_cells=min_cells)


def _concavity(r: _Routing, *, min_area: float = 2.0e6, min_cells: int = 30) -> float:
    sel = r.land & (r.area > min_area) & ~r.outlet & (r.slope > 0)
    la = np.log(r.area[sel])
    n = int(sel.sum())
    if n < min_cells or np.ptp(la) < math.log(4.0):
        raise UndefinedMeasure(
            f"{n} channel cells draining > {min_area / 1e6:g} km² with a downhill slope "
            f"(need {min_cells}, spanning a factor 4 of drainage area)")
    return -float(np.polyfit(la, np.log(r.slope[sel]), 1)[0])


def drainage_density(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
                     channel_area: float = CHANNEL_AREA_M2) -> float:
    """Channel length per land area (km⁻¹): the summed flow distances (m) of land cells that
    drain more than ``channel_area`` m² (D8, routed across depressions), over the land
    area.  The value depends on ``channel_area`` and the cell size; compare DEMs at the same.

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:100, 0:100]
    >>> plane = 0.05 * x * 200.0 + 0.001 * y * 200.0     # parallel rills draining west
    >>> # the border is base level: 73 cells of each of 98 rows drain > 25 cells (1 km²)
    >>> round(drainage_density(plane, cell=200.0), 3), round(73 * 98 * 0.2 / (100 * 100 * 0.04), 3)
    (3.577, 3.577)
    """
    z, c = _heights(dem, cell)
    _check(z)
    return _density(_route(z, c), c, channel_area=channel_area)


def _density(r: _Routing, c: float, *, channel_area: float = CHANNEL_AREA_M2) -> float:
    ch = r.land & (r.area > channel_area) & ~r.outlet
    length_km = float(r.dist[ch].sum()) / 1e3
    return length_km / (float(r.land.sum()) * c * c / 1e6)


def slope_degrees(dem: xr.DataArray | np.ndarray, *, cell: float | None = None) -> np.ndarray:
    """Slope per cell (degrees): steepest drop to the 8 neighbours; NaN cells stay NaN and
    are no neighbour (:func:`ptrmgeo.synth.stats.slope_degrees`)."""
    z, c = _heights(dem, cell)
    return _slope(z, c)


def slope_stats(dem: xr.DataArray | np.ndarray, *, cell: float | None = None
                ) -> dict[str, float]:
    """Mean and 10th/50th/90th percentiles of the slope (degrees) over the land cells."""
    z, c = _heights(dem, cell)
    _check(z, relief=False)
    s = slope_degrees(z, cell=c)
    s = s[np.isfinite(s)]
    p10, p50, p90 = np.percentile(s, [10, 50, 90])
    return {"slope_mean": float(s.mean()), "slope_p10": float(p10), "slope_p50": float(p50),
            "slope_p90": float(p90)}


def relief_5km(dem: xr.DataArray | np.ndarray, *, cell: float | None = None) -> float:
    """Median over the land of the 5-km local relief (max − min in 5 km windows, m)."""
    z, c = _heights(dem, cell)
    _check(z, relief=False)
    return median_local_relief(z, c)


def slope_at_matched_relief(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
                            relief: float = MATCHED_RELIEF_M) -> float:
    """Mean slope (degrees) of the DEM with its heights scaled so that its median 5-km local
    relief is ``relief`` m: the steepness of the shape, independent of the vertical scale
    (tan slope scales exactly with the heights).  Compares generators' slopes with real
    terrain "at equal relief".

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:64, 0:64]
    >>> z = 30.0 * np.sin(x / 5.0) * np.cos(y / 7.0)
    >>> a = slope_at_matched_relief(z, cell=200.0)
    >>> bool(np.isclose(a, slope_at_matched_relief(10 * z, cell=200.0)))
    True
    """
    z, c = _heights(dem, cell)
    land = _check(z)
    r = relief_5km(z, cell=c)
    if not r > 0:
        raise UndefinedMeasure("median 5-km local relief is 0 m")
    t = slope_tan(np.where(land, z, np.nan), c)
    t = t[land & np.isfinite(t)]
    return float(np.degrees(np.arctan(t * (relief / r))).mean())


def hypsometric_integral(dem: xr.DataArray | np.ndarray, *, cell: float | None = None
                         ) -> float:
    """(mean − min) / (max − min) of the land heights: 0.5 for a plane, high for plateaus
    cut by valleys, low for peaks over broad lowlands (Strahler 1952).

    >>> import numpy as np
    >>> hypsometric_integral(np.add.outer(np.arange(50.0), np.arange(50.0)), cell=30.0)
    0.5
    """
    z, c = _heights(dem, cell)
    _check(z)
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    return (float(np.nanmean(z)) - lo) / (hi - lo)


def spectral_slope(dem: xr.DataArray | np.ndarray, *, cell: float | None = None,
                   wavelengths: tuple[float, float] = SPECTRUM_WAVELENGTHS_M) -> float:
    """Exponent β of the radially averaged relief power spectrum, P(k) ∝ k^-β, fitted in
    log-log over ``wavelengths`` (m).  The best-fit plane is removed first, NaN cells are
    set to the land mean, and a Hann window tapers the edges.  Brownian (fBm, H = 1)
    surfaces give β ≈ 4; white noise 0; real landscapes about 2–4.

    Examples
    --------
    >>> import numpy as np
    >>> noise = np.random.default_rng(0).normal(size=(256, 256))
    >>> abs(spectral_slope(noise, cell=200.0)) < 0.5
    True
    """
    z, c = _heights(dem, cell)
    land = _check(z)
    ny, nx = z.shape
    lam_lo, lam_hi = wavelengths
    kmin, kmax = c / lam_hi, min(0.5, c / lam_lo)
    if kmin * max(ny, nx) < 1.0:
        kmin = 1.0 / max(ny, nx)
    if not kmax > 2 * kmin:
        raise UndefinedMeasure(f"DEM of {ny} x {nx} cells too small for wavelengths "
                               f"{lam_lo:g}-{lam_hi:g} m")
    yy, xx = np.mgrid[0:ny, 0:nx]
    a = np.column_stack([np.ones(int(land.sum())), xx[land], yy[land]])
    coef = np.linalg.lstsq(a, z[land], rcond=None)[0]
    resid = np.where(land, z - (coef[0] + coef[1] * xx + coef[2] * yy), 0.0)
    if float(np.abs(resid).max()) <= 1e-9 * max(1.0, float(np.ptp(z[land]))):
        raise UndefinedMeasure("no relief besides a plane")
    resid *= np.outer(np.hanning(ny), np.hanning(nx))
    k, p = radial_spectrum(resid)
    sel = (k >= kmin) & (k <= kmax) & (p > 0)
    if int(sel.sum()) < 3:
        raise UndefinedMeasure("fewer than 3 spectral bins with power in the fitted band")
    return -float(np.polyfit(np.log(k[sel]), np.log(p[sel]), 1)[0])


@dataclass(frozen=True)
class TerrainMeasures:
    """Every measure of one DEM (:func:`terrain_measures`): values, and for NaN values
    the reason."""

    values: dict[str, float]
    reasons: dict[str, str] = field(default_factory=dict)

    def to_row(self, prefix: str = "") -> dict[str, Any]:
        """Flat dict: ``<prefix><name>`` = value, plus ``<prefix>reasons`` ("name: why; ...")."""
        row: dict[str, Any] = {f"{prefix}{k}": v for k, v in self.values.items()}
        row[f"{prefix}reasons"] = "; ".join(f"{k}: {v}" for k, v in self.reasons.items())
        return row


def terrain_measures(dem: xr.DataArray | np.ndarray, *, cell: float | None = None
                     ) -> TerrainMeasures:
    """All measures of :data:`UNITS` for one DEM; NaN with a reason where undefined.

    Raises only for input that is no height map at all (not 2-D, no cell size).
    """
    z, c = _heights(dem, cell)
    values: dict[str, float] = {}
    reasons: dict[str, str] = {}
    for name, fn in {"valley_share": valley_share,
                     "closed_depression_share": closed_depression_share}.items():
        values[name], why = _guarded(fn, z, c)
        if why:
            reasons[name] = why
    try:  # one routing for both
        _check(z)
        routing = _route(z, c)
    except UndefinedMeasure as e:
        routing = None
        reasons["concavity"] = reasons["drainage_density"] = str(e)
    for name, fn in {"concavity": _concavity,
                     "drainage_density": lambda r: _density(r, c)}.items():
        values[name] = math.nan
        if routing is not None:
            try:
                values[name] = float(fn(routing))
            except UndefinedMeasure as e:
                reasons[name] = str(e)
    try:
        values.update(slope_stats(z, cell=c))
    except UndefinedMeasure as e:
        values.update(dict.fromkeys(("slope_mean", "slope_p10", "slope_p50", "slope_p90"),
                                    math.nan))
        reasons.update(dict.fromkeys(("slope_mean", "slope_p10", "slope_p50", "slope_p90"),
                                     str(e)))
    for name, fn in {"slope_at_matched_relief": slope_at_matched_relief,
                     "relief_5km": relief_5km, "hypsometric_integral": hypsometric_integral,
                     "spectral_slope": spectral_slope}.items():
        values[name], why = _guarded(fn, z, c)
        if why:
            reasons[name] = why
    return TerrainMeasures({k: values[k] for k in UNITS}, reasons)


def _guarded(fn: Any, z: np.ndarray, c: float) -> tuple[float, str]:
    try:
        return float(fn(z, cell=c)), ""
    except UndefinedMeasure as e:
        return math.nan, str(e)
