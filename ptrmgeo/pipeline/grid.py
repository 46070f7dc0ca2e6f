"""The grid a PTRM map is computed on: projection chosen for the extent, model resolution.

The grid is :func:`ptrmgeo.ptrm.prepare.choose_grid`'s, the one
:func:`ptrmgeo.ptrm.prepare.prepare_dem` uses for a single DEM, so the lazy map and the
in-memory path share their grid cell for cell:

* a projected CRS whose scale is within 1 % of true at the DEM's centre is kept, with
  square cells of ``target_res`` metres from the top-left corner;
* otherwise (lat-lon, Web Mercator away from the equator, ...) an azimuthal equidistant
  projection centred on the DEM (WGS84), its grid from GDAL's
  ``calculate_default_transform`` at ``target_res``;
* ``crs=`` (``--crs``) overrides the projection; a CRS that cannot represent the extent
  (points that do not transform, or do not transform back, or a scale off by more than
  :data:`CRS_SCALE_LIMIT` somewhere on the extent) raises :class:`ParameterError`.

The map's own here are those checks, the lat-lon extent check (antimeridian, latitudes)
and the worst scale error over the extent (largest ``|Tissot axis - 1|`` on a 21 x 21
grid of points), which is logged and stored: windows in metres are measured at the
centre, so a window at the edge covers ``(1 + e)`` times its nominal side there.  Above
:data:`SCALE_ERROR_BOUND` the log says so and points to ``--zones auto``
(:mod:`ptrmgeo.pipeline.zones`: bands of longitude, each in its own centred projection,
merged on a lat-lon grid) or a ``--crs`` chosen for the region.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.ptrm.prepare import choose_grid, choose_projection

log = logging.getLogger(__name__)

#: worst scale error over the extent above which the log warns (windows at the edge are
#: then more than 2 % longer or shorter on the ground than at the centre)
SCALE_ERROR_BOUND = 0.02
#: a --crs whose worst scale error over the extent exceeds this cannot represent it: windows
#: of "100 km" would cover ground 10 % larger or smaller than that
CRS_SCALE_LIMIT = 0.10
#: sample points per axis for the scale error and the CRS check
SAMPLES = 21


@dataclass(frozen=True)
class TargetGrid:
    """Where the map's DEM lives: CRS, affine transform, (rows, cols), how it was chosen."""

    crs: Any  #: rasterio CRS (None for a DEM without CRS: map units are metres)
    transform: Any  #: affine.Affine of the target grid
    shape: tuple[int, int]
    scale_error: float  #: worst relative scale error over the extent (0 = true scale)
    note: str  #: one line saying what was done
    resample: bool  #: False when the DEM's own grid is used as is

    def coords(self) -> dict[str, np.ndarray]:
        """Cell-centre ``y`` and ``x`` coordinates of the grid."""
        h, w = self.shape
        t = self.transform
        return {"y": t.f + t.e * (np.arange(h) + 0.5), "x": t.c + t.a * (np.arange(w) + 0.5)}

    def template(self) -> xr.DataArray:
        """A DataArray on the grid (coordinates, CRS, transform; no data of its own): what
        lengths in metres are resolved on before the DEM is warped to it."""
        import rioxarray  # noqa: F401 - registers the .rio accessor

        out = xr.DataArray(np.broadcast_to(np.float32(np.nan), tuple(self.shape)),
                           dims=("y", "x"), coords=self.coords())
        # in place: a copy would be deep, and make the broadcast NaN a full array (1 CPU s
        # and 4 bytes a cell of the grid, at every start of a 216 M-cell map)
        if self.crs is not None:
            out.rio.write_crs(self.crs, inplace=True)
        return out.rio.write_transform(self.transform, inplace=True)

    def attrs(self) -> dict[str, Any]:
        """Metadata stored with the map."""
        return {"projection": self.note, "scale_error_max": float(self.scale_error),
                "crs_wkt": "" if self.crs is None else self.crs.to_wkt()}


def _lonlat_samples(dem: xr.DataArray) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes and latitudes of a SAMPLES x SAMPLES grid of points over the extent."""
    from pyproj import Transformer

    left, bottom, right, top = dem.rio.bounds()
    xs, ys = np.meshgrid(np.linspace(left, right, SAMPLES), np.linspace(bottom, top, SAMPLES))
    crs = dem.rio.crs
    if crs.is_geographic:
        return xs.ravel(), ys.ravel()
    t = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    lon, lat = t.transform(xs.ravel(), ys.ravel())
    return np.asarray(lon), np.asarray(lat)


def worst_scale_error(crs: Any, lon: np.ndarray, lat: np.ndarray) -> float:
    """Largest ``|a - 1|``, ``|b - 1|`` of the Tissot indicatrix of ``crs`` at the points."""
    from pyproj import Proj

    try:
        f = Proj(crs).get_factors(lon, lat)
        a, b = np.asarray(f.tissot_semimajor), np.asarray(f.tissot_semiminor)
    except Exception:  # noqa: BLE001 - projections pyproj cannot evaluate
        return math.inf
    err = np.maximum(np.abs(a - 1.0), np.abs(b - 1.0))
    return float(np.max(err)) if np.isfinite(err).all() else math.inf


def check_extent(dem: xr.DataArray) -> None:
    """InputError for a lat-lon extent that crosses the antimeridian or leaves -90..90."""
    crs = dem.rio.crs
    if crs is None or not crs.is_geographic:
        return
    src = dem.attrs.get("source", "DEM")
    left, bottom, right, top = dem.rio.bounds()
    if bottom < -90 - 1e-9 or top > 90 + 1e-9:
        raise InputError(f"{src}: latitudes {bottom:.4f}..{top:.4f} leave -90..90; the grid "
                         "is not a valid lat-lon grid")
    if right - left > 180:
        raise InputError(
            f"{src}: the mosaic spans {right - left:.1f} degrees of longitude "
            f"({left:.2f}..{right:.2f}); tiles on both sides of the antimeridian are joined "
            "the long way round the globe. Map each side separately, or give the eastern "
            "tiles longitudes beyond 180 (one continuous grid)")


def _check_crs(dst: Any, lon: np.ndarray, lat: np.ndarray, label: str) -> None:
    from pyproj import Transformer

    fwd = Transformer.from_crs("EPSG:4326", dst, always_xy=True)
    x, y = fwd.transform(lon, lat, errcheck=False)
    x, y = np.asarray(x), np.asarray(y)
    bad = ~(np.isfinite(x) & np.isfinite(y))
    if not bad.any():
        back_lon, back_lat = fwd.transform(x, y, direction="INVERSE", errcheck=False)
        dlon = np.abs((np.asarray(back_lon) - lon + 180.0) % 360.0 - 180.0)
        # a longitude error is a distance only off the poles (at 90 degrees all are one)
        ground = dlon * np.cos(np.radians(np.clip(lat, -90.0, 90.0)))
        bad = ~(np.abs(np.asarray(back_lat) - lat) < 1e-6) | ~(ground < 1e-6)
    if bad.any():
        raise ParameterError(
            f"--crs {label} cannot represent the extent (lon {lon.min():.3f}..{lon.max():.3f}, "
            f"lat {lat.min():.3f}..{lat.max():.3f}): {int(bad.sum())} of {bad.size} sample "
            "points do not project there and back; choose a CRS that covers the region")


def target_grid(dem: xr.DataArray, *, target_res: float, crs: Any = None) -> TargetGrid:
    """The grid of the map for ``dem`` (lazy or not; only its georeference is read).

    The grid :func:`ptrmgeo.ptrm.prepare.choose_grid` chooses (the rules of
    :func:`~ptrmgeo.ptrm.prepare.prepare_dem`), after the map's checks (a lat-lon extent,
    ``crs``); ``crs`` overrides the projection (any pyproj/rasterio CRS spelling, e.g.
    ``"EPSG:3035"``).
    """
    from rasterio.crs import CRS

    if not (isinstance(target_res, int | float) and target_res > 0):
        raise ParameterError(f"target_res must be a positive number of metres, got {target_res!r}")
    check_extent(dem)
    src_crs = dem.rio.crs
    given = None
    if src_crs is None:
        if crs is not None:
            raise ParameterError(f"{dem.attrs.get('source', 'DEM')}: has no CRS, so --crs "
                                 "cannot reproject it")
    else:
        lon, lat = _lonlat_samples(dem)
        if crs is not None:
            try:
                given = CRS.from_user_input(crs)
            except Exception as exc:  # noqa: BLE001 - rasterio's CRSError and friends
                raise ParameterError(f"--crs {crs!r} is not a CRS ({exc})") from None
            if given.is_geographic:
                raise ParameterError(f"--crs {crs!r} is geographic; PTRM maps need a "
                                     "projected CRS in metres")
            _check_crs(given, lon, lat, str(crs))
    proj = choose_projection(dem, given)
    err = 0.0
    if src_crs is not None:
        err = worst_scale_error(proj.crs, lon, lat)
        if crs is not None and not err <= CRS_SCALE_LIMIT:
            raise ParameterError(
                f"--crs {crs} cannot represent the extent (lon {lon.min():.3f}.."
                f"{lon.max():.3f}, lat {lat.min():.3f}..{lat.max():.3f}) at true scale: its "
                f"scale is off by up to {err:.0%} there (limit {CRS_SCALE_LIMIT:.0%}); choose "
                "a CRS made for the region, or leave --crs out")
    grid = choose_grid(dem, target_res=target_res, projection=proj)
    if proj.reason == "no CRS":
        why = "no CRS: map units taken as metres"
    elif proj.reason == "given":
        why = f"--crs {crs}"
    elif proj.kept:
        why = "kept the DEM's CRS"
    else:
        clon, clat = proj.centre
        why = f"azimuthal equidistant at {clat:.4f},{clon:.4f}"
    if not grid.resample:
        why += f"; kept {grid.cell.x:.4g} x {grid.cell.y:.4g} m cells"
    shape = grid.shape
    note = f"{why}; {shape[0]} x {shape[1]} cells (rows x cols) of {target_res:g} m; " \
           f"worst scale error over the extent {err:.3%}"
    src = dem.attrs.get("source", "DEM")
    log.info("%s: %s", src, note)
    if err > SCALE_ERROR_BOUND:
        log.warning("%s: one projection distorts this extent by up to %.1f%% (bound %.0f%%): "
                    "windows at its edge are that much longer or shorter on the ground; "
                    "--zones auto maps it in bands of longitude, each in its own centred "
                    "projection, merged on a lat-lon grid (or give a --crs made for the "
                    "region)", src, 100 * err, 100 * SCALE_ERROR_BOUND)
    return TargetGrid(crs=proj.crs, transform=grid.transform, shape=shape, scale_error=err,
                      note=note, resample=grid.resample)
