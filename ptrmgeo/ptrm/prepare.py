"""Bring a DEM to the scale PTRM is calibrated at (about 512 x 512 cells of 200 m).

The one DEM-preparation path (docs/architecture.md, "DEM preparation: one path"): the
grid (:func:`choose_projection`, :func:`choose_grid`), the resampler (:data:`Warp`,
:func:`resampling_method`, :func:`warp_array`) and the sea rule (:class:`SeaRule`,
:func:`sea_rule`) are defined here once.  :func:`prepare_dem` runs them on one DEM in
memory (scores); the map pipeline (:mod:`ptrmgeo.pipeline.grid`, ``warp``, ``sea``) runs
them block by block on a mosaic of any size, with its own defaults (``warp="box"``, sea
on an overview) and its own checks.

Policy (documented in docs/ptrm.md):

* **Projection.** A DEM in a projected CRS whose scale at the DEM's centre is within
  1 % of true (UTM, national grids, ...) keeps its CRS.  A geographic (lat-lon) DEM,
  or one whose projection distorts distances by more than 1 % there (e.g. Web
  Mercator away from the equator), is reprojected to an **azimuthal equidistant**
  projection centred on the DEM (WGS84): distances from the centre are true, and over
  100 km the scale error stays below 0.02 %; it works everywhere (no UTM zone edges,
  poles included).  A DEM without a CRS is taken to be in metres (logged).
* **Resampling.** Average when the target cell is coarser than the source cell
  (downsampling, so every source cell contributes), bilinear when finer (upsampling).
  No resampling when a projected DEM's cells are already within 1 % of the target.
* **Nodata and sea.** Nodata (NaN) is excluded; averaging ignores it.  Sea is masked
  by default (:func:`ptrmgeo.ptrm.sea.sea_mask`): a large region at exactly 0 m that
  touches the DEM's edge becomes nodata *before* resampling, so sea neither becomes
  "flat" nor is averaged into the coast; land below sea level stays.  ``sea_level=z``
  masks the large edge regions at or below z instead (any sea floor), and
  ``keep_sea=True`` masks nothing.
* **Scale guard.** A DEM whose cells are more than :data:`MAX_UPSAMPLE` (1.5) times
  coarser than the target is not upsampled (interpolation is not terrain):
  :class:`ptrmgeo.errors.OutOfScaleError`.  So is a result smaller than ``min_cells``.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import rioxarray  # noqa: F401 - registers the .rio accessor
import xarray as xr

from ptrmgeo import geo
from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError, source_name
from ptrmgeo.ptrm.sea import MIN_SEA_SHARE, sea_mask

log = logging.getLogger(__name__)

#: the setting PTRM was calibrated in (paper: 512 x 512 cells at ~200 m)
CALIBRATED_CELLS = 512
CALIBRATED_RES_M = 200.0
#: warn when a side is more than this factor away from the calibrated 512 cells
EXTENT_TOLERANCE = 2.0
#: a DEM whose cells are more than this factor coarser than the target is out of scale
MAX_UPSAMPLE = 1.5
#: a projected CRS is kept when its scale at the DEM's centre is within this of true
KEEP_CRS_TOLERANCE = 0.01
#: cells within this share of the target (in a kept CRS) are used as they are
KEEP_RES_TOLERANCE = 0.01

#: the resamplers where cells are averaged: ``"gdal"``, GDAL's warper (its approximate
#: transformer, 0.125 px; :func:`prepare_dem`'s default), or ``"box"``,
#: :func:`ptrmgeo.ptrm.boxavg.box_average` (GDAL's average kernel with exactly projected
#: corners, about 4x faster; the map's default).  Bilinear (upsampling) is GDAL's in both.
Warp = Literal["box", "gdal"]
WARPS: tuple[str, ...] = ("box", "gdal")

#: where sea is masked: ``"source"``, on the DEM's own grid at full resolution before
#: resampling (:func:`prepare_dem`); ``"overview"``, by a coarse overview on the target
#: grid after it (the map of a mosaic that cannot be held: :mod:`ptrmgeo.pipeline.sea`)
SeaWhere = Literal["source", "overview"]
#: least share of the overview a sea region must cover (``"overview"``)
OVERVIEW_MIN_SHARE = 0.001


class ScaleWarning(UserWarning):
    """The DEM is far from the scale or extent PTRM was calibrated at."""


@dataclass(frozen=True)
class Projection:
    """The CRS a DEM is prepared in (:func:`choose_projection`)."""

    crs: Any  #: rasterio CRS of the grid; None for a DEM without one (units are metres)
    kept: bool  #: the DEM's own CRS (or none): cells are laid from its top-left corner
    reason: str  #: "no CRS", "kept", "given", "geographic CRS" or "scale error x.x%"
    centre: tuple[float, float] | None  #: (lon, lat) of the DEM's centre, if computed


@dataclass(frozen=True)
class Grid:
    """The grid a DEM is prepared on (:func:`choose_grid`)."""

    projection: Projection
    transform: Any  #: affine.Affine of the grid
    shape: tuple[int, int]  #: (rows, cols)
    resample: bool  #: False: the DEM's own grid is used as it is
    cell: geo.CellSize  #: the source's cell size in metres
    method: Any  #: rasterio Resampling: average down, bilinear up

    @property
    def crs(self) -> Any:
        """The grid's CRS (None for a DEM without one)."""
        return self.projection.crs


def choose_projection(dem: xr.DataArray, crs: Any = None) -> Projection:
    """The CRS ``dem`` is prepared in: its own projected CRS when true to
    :data:`KEEP_CRS_TOLERANCE` at its centre, else an azimuthal equidistant centred on it;
    ``crs`` (a rasterio CRS the caller has checked) is taken as given."""
    from rasterio.crs import CRS

    src = dem.rio.crs
    if crs is not None:
        return Projection(crs, crs == src, "given", None)
    if src is None:
        return Projection(None, True, "no CRS", None)
    lon, lat = geo.centre_lonlat(dem, src)
    err = 0.0 if src.is_geographic else geo.scale_error(src, lon, lat)
    if src.is_geographic or err > KEEP_CRS_TOLERANCE:
        why = "geographic CRS" if src.is_geographic else f"scale error {err:.1%}"
        return Projection(CRS.from_proj4(geo.centred_aeqd(lon, lat)), False, why, (lon, lat))
    return Projection(src, True, "kept", (lon, lat))


def resampling_method(dem: xr.DataArray, target_res: float) -> Any:
    """GDAL resampling for ``dem`` -> ``target_res`` m: average down, bilinear up."""
    from rasterio.enums import Resampling

    return Resampling.average if target_res >= max(geo.cell_size_m(dem)) \
        else Resampling.bilinear


def choose_grid(dem: xr.DataArray, *, target_res: float,
                projection: Projection | None = None) -> Grid:
    """The grid of ``target_res``-metre cells ``dem`` is prepared on (only its
    georeference is read; lazy or not).

    In the DEM's own CRS (or none): its own grid when the cells are within
    :data:`KEEP_RES_TOLERANCE` of the target (not for a CRS given), else square cells of
    ``target_res`` metres from the top-left corner (the right and bottom edges move by
    less than half a cell); in another CRS: GDAL's ``calculate_default_transform`` at
    ``target_res``.  ``projection``: default :func:`choose_projection`.
    """
    from rasterio.transform import from_origin
    from rasterio.warp import calculate_default_transform

    proj = choose_projection(dem) if projection is None else projection
    cell = geo.cell_size_m(dem)
    dx, dy = cell
    method = resampling_method(dem, target_res)
    ny, nx = dem.shape
    tol = KEEP_RES_TOLERANCE * target_res
    if proj.kept and proj.reason != "given" and abs(dy - target_res) <= tol \
            and abs(dx - target_res) <= tol:
        return Grid(proj, dem.rio.transform(), (ny, nx), False, cell, method)
    left, bottom, right, top = dem.rio.bounds()
    if proj.kept:
        ux = target_res * (right - left) / (nx * dx)
        uy = target_res * (top - bottom) / (ny * dy)
        w, h = max(1, int(round((right - left) / ux))), max(1, int(round((top - bottom) / uy)))
        transform = from_origin(left, top, ux, uy)
    else:
        transform, w, h = calculate_default_transform(dem.rio.crs, proj.crs, nx, ny, left,
                                                      bottom, right, top,
                                                      resolution=target_res)
    return Grid(proj, transform, (int(h), int(w)), True, cell, method)


def warp_array(z: np.ndarray, *, src_transform: Any, src_crs: Any, dst_transform: Any,
               dst_crs: Any, shape: tuple[int, int], method: Any, warp: Warp = "gdal"
               ) -> np.ndarray:
    """``z`` (NaN = nodata) resampled onto ``shape`` cells at ``dst_transform``: float32,
    all NaN where ``z`` has no valid cell; ``warp="box"`` with the *average* ``method``
    is :func:`~ptrmgeo.ptrm.boxavg.box_average`, anything else GDAL's warper."""
    from rasterio.warp import reproject

    out = np.full(shape, np.nan, dtype=np.float32)
    z = np.asarray(z, dtype=np.float32)
    if not np.isfinite(z).any():  # all void: nothing to warp
        return out
    if warp == "box" and getattr(method, "name", None) == "average":
        from ptrmgeo.ptrm.boxavg import box_average  # numba: compiled on first use

        return box_average(z, src_transform=src_transform, src_crs=src_crs,
                           dst_transform=dst_transform, dst_crs=dst_crs, shape=shape)
    reproject(z, out, src_transform=src_transform, src_crs=src_crs, src_nodata=np.nan,
              dst_transform=dst_transform, dst_crs=dst_crs, dst_nodata=np.nan,
              resampling=method)
    return out


@dataclass(frozen=True)
class SeaRule:
    """How sea is found (:func:`ptrmgeo.ptrm.sea.sea_mask`'s settings) and where."""

    where: SeaWhere
    level: float  #: cells at or below this height (m) may be sea
    require_flat: bool  #: a water surface at exactly ``level`` is required
    diagonal: bool  #: 8-neighbour regions (False: 4-neighbour)
    min_share: float  #: least share of the cells a sea region covers

    def mask(self, z: np.ndarray, level: float | None = None) -> np.ndarray:
        """The sea of ``z`` (bool), at ``level`` if given (else the rule's)."""
        return sea_mask(z, sea_level=self.level if level is None else level,
                        require_flat=self.require_flat, min_share=self.min_share,
                        diagonal=self.diagonal)


def sea_rule(where: SeaWhere, sea_level: float | None = None) -> SeaRule:
    """The sea rule of each caller.

    ``"source"`` (scores): ``sea_level=None`` is a flat water surface at exactly 0 m
    (SRTM's sea), a level given is every large edge region at or below it; 8-neighbour,
    0.5 % least share.  ``"overview"`` (maps, default level 0): every large edge region
    at or below the level, 4-neighbour, 0.1 % of the overview, as maps have always been.
    """
    level = 0.0 if sea_level is None else float(sea_level)
    if where == "source":
        return SeaRule("source", level, sea_level is None, True, MIN_SEA_SHARE)
    if where == "overview":
        return SeaRule("overview", level, False, False, OVERVIEW_MIN_SHARE)
    raise ParameterError(f"sea must be masked on 'source' or 'overview', got {where!r}")


def mask_sea(dem: xr.DataArray, sea_level: float | None, *, auto: bool = False
             ) -> xr.DataArray:
    """``dem`` with its sea (:func:`ptrmgeo.ptrm.sea.sea_mask`) set to NaN.

    ``sea_level=None``: no-op.  ``auto=True`` is the default detection (a flat water
    surface at exactly ``sea_level``); ``auto=False`` masks every large edge region at or
    below ``sea_level`` (the ``"source"`` :func:`sea_rule`).  The masked share of cells is
    in ``attrs["sea_fraction"]``.
    """
    if sea_level is None:
        return dem
    if not math.isfinite(float(sea_level)):
        raise ParameterError(f"sea_level must be a finite number, got {sea_level!r}")
    rule = sea_rule("source", None if auto else sea_level)
    sea = rule.mask(np.asarray(dem.values), level=float(sea_level))
    out = dem.where(~sea) if sea.any() else dem.copy()
    out.attrs = {**dem.attrs, "sea_fraction": float(sea.mean())}
    return out


def prepare_dem(
    dem: xr.DataArray,
    *,
    target_res: float = CALIBRATED_RES_M,
    sea_level: float | None = None,
    keep_sea: bool = False,
    min_cells: int = 16,
    max_upsample: float | None = MAX_UPSAMPLE,
    warp: Warp = "gdal",
) -> xr.DataArray:
    """Resample (and if needed reproject) a DEM to ``target_res`` metres per cell.

    Returns a numpy-backed float32 "elevation" DataArray (y, x) with the CRS written.
    ``attrs`` record what was done: ``ptrm_prepare`` (one line), ``sea_level``,
    ``target_res``, ``nodata_fraction``, ``sea_fraction`` (share of the source cells
    masked as sea).  Sea: by default a flat water surface at 0 m touching the edge
    (:func:`ptrmgeo.ptrm.sea.sea_mask`); ``sea_level=z`` masks the large edge regions at
    or below z; ``keep_sea=True`` masks nothing.  ``warp``: the resampler where cells are
    averaged (:data:`Warp`; GDAL's warper by default, ``"box"`` the map's).  Warns
    (:class:`ScaleWarning`) when a side is more than 2x away from the calibrated 512
    cells.  Raises :class:`ptrmgeo.errors.OutOfScaleError` when the source cells are more
    than ``max_upsample`` times coarser than ``target_res`` (None: no limit) or the result
    is smaller than ``min_cells`` on a side, :class:`InputError` when no cell is valid.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> z = np.full((200, 200), 300.0, dtype="float32"); z[:, :50] = 0.0
    >>> dem = xr.DataArray(z, dims=("y", "x"),
    ...                    coords={"y": np.arange(200)[::-1] * 200.0, "x": np.arange(200) * 200.0})
    >>> out = prepare_dem(dem)
    >>> round(out.attrs["sea_fraction"], 2), int(np.isnan(out.values).sum())
    (0.25, 10000)
    """
    from rasterio.crs import CRS

    src_name = source_name(dem)
    if not (isinstance(target_res, int | float) and target_res > 0):
        raise ParameterError(f"target_res must be a positive number of metres, got {target_res!r}")
    if warp not in WARPS:
        raise ParameterError(f"warp must be one of {', '.join(WARPS)}, got {warp!r}")
    if dem.ndim != 2:
        raise InputError(f"{src_name}: DEM must be 2-D (y, x), got dims {dem.dims}")
    crs = dem.rio.crs
    dx, dy = geo.cell_size_m(dem)
    src_res_m = max(dy, dx)
    if max_upsample is not None and src_res_m > float(max_upsample) * target_res:
        raise OutOfScaleError(
            f"{src_name}: cells of about {src_res_m:.4g} m are {src_res_m / target_res:.1f}x "
            f"coarser than the {target_res:g} m the model is calibrated at (limit "
            f"{float(max_upsample):g}x); upsampling would score interpolation, not terrain")
    steps: list[str] = []
    sea_fraction = 0.0
    if not keep_sea:
        rule = sea_rule("source", sea_level)
        dem = mask_sea(dem, rule.level, auto=rule.require_flat)
        sea_fraction = float(dem.attrs.get("sea_fraction", 0.0))
        if sea_fraction > 0:
            steps.append(f"{sea_fraction:.1%} of the cells masked as sea (edge region at "
                         f"{'exactly ' if rule.require_flat else 'or below '}{rule.level:g} m)")

    grid = choose_grid(dem, target_res=target_res)
    proj = grid.projection
    src = np.asarray(dem.values, dtype=np.float32)
    ny, nx = src.shape
    placeholder = CRS.from_epsg(3857)
    if crs is None:
        log.info("%s: no CRS; cell size taken to be %.3g x %.3g metres", src_name, dy, dx)
        steps.append("no CRS: map units taken as metres")
    elif not proj.kept:
        lon, lat = proj.centre
        steps.append(f"reprojected ({proj.reason}) to azimuthal equidistant at "
                     f"{lat:.4f},{lon:.4f}")
    dst_transform = grid.transform
    if not grid.resample:
        out = src
        steps.append(f"kept {dx:.4g} x {dy:.4g} m cells (within 1% of {target_res:g} m)")
    else:
        h, w = grid.shape
        out = warp_array(src, src_transform=dem.rio.transform(),
                         src_crs=placeholder if crs is None else crs,
                         dst_transform=dst_transform,
                         dst_crs=placeholder if proj.crs is None else proj.crs,
                         shape=(h, w), method=grid.method, warp=warp)
        boxed = "box " if warp == "box" and grid.method.name == "average" else ""
        steps.append(
            f"resampled {dx:.4g} x {dy:.4g} m -> {target_res:g} m ({boxed}{grid.method.name}), "
            f"{ny} x {nx} -> {h} x {w} cells (rows x cols)"
        )
    h, w = out.shape
    if h < min_cells or w < min_cells:
        raise OutOfScaleError(
            f"{src_name}: only {h} x {w} cells (rows x cols) at {target_res:g} m (need at least "
            f"{min_cells} per side); PTRM is calibrated on {CALIBRATED_CELLS} x "
            f"{CALIBRATED_CELLS} cells of {CALIBRATED_RES_M:g} m"
        )
    valid = np.isfinite(out)
    if not valid.any():
        raise InputError(f"{src_name}: no valid cells after nodata/sea masking")
    result = _to_dataarray(out, dst_transform, proj.crs, dem.attrs)
    note = "; ".join(steps)
    result.attrs.update(
        {
            "source": src_name,
            "ptrm_prepare": note,
            "target_res": float(target_res),
            "sea_level": "keep" if keep_sea else ("auto" if sea_level is None
                                                  else float(sea_level)),
            "sea_fraction": sea_fraction,
            "nodata_fraction": float(1.0 - valid.mean()),
        }
    )
    log.info("%s: %s", src_name, note)
    _warn_extent(src_name, w, h, target_res)
    return result


def extent_note(width: int, height: int, res: float = CALIBRATED_RES_M) -> str | None:
    """A sentence saying how far ``width`` x ``height`` cells are from 512 x 512, or None."""
    lo, hi = CALIBRATED_CELLS / EXTENT_TOLERANCE, CALIBRATED_CELLS * EXTENT_TOLERANCE
    if lo <= width <= hi and lo <= height <= hi:
        return None
    area = width * height / CALIBRATED_CELLS**2
    return (
        f"{height} x {width} cells (rows x cols) at {res:g} m ({height * res / 1000:.1f} x "
        f"{width * res / 1000:.1f} km) is far from the calibrated {CALIBRATED_CELLS} x "
        f"{CALIBRATED_CELLS} cells ({CALIBRATED_CELLS * CALIBRATED_RES_M / 1000:.1f} km square): "
        f"{area:.3g}x the calibrated area"
    )


def cell_scale_note(arr: xr.DataArray, model: Any) -> tuple[float | None, str | None]:
    """(cell size in m, a note when it is more than 10 % from the ``model``'s resolution).

    The one scale check of rasters that are not resampled (forms, ``resample=False``, map
    inputs): ``(None, None)`` for an array without a usable georeference.

    >>> import numpy as np, xarray as xr, types
    >>> centres = [50.0, 150.0, 250.0, 350.0]  # 100 m cells
    >>> forms = xr.DataArray(np.ones((4, 4), "uint8"), dims=("y", "x"),
    ...                      coords={"y": centres[::-1], "x": centres})
    >>> cell_scale_note(forms, types.SimpleNamespace(name="m", resolution=200.0))
    (100.0, "cells are about 100 m but model 'm' is calibrated at 200 m")
    """
    try:
        res = max(geo.cell_size_m(arr))
    except Exception:  # noqa: BLE001 - arrays without georeference: cannot judge the scale
        return None, None
    if abs(res - model.resolution) > 0.1 * model.resolution:
        return res, (f"cells are about {res:.4g} m but model {model.name!r} is calibrated "
                     f"at {model.resolution:g} m")
    return res, None


def _warn_extent(src_name: str, width: int, height: int, res: float) -> None:
    note = extent_note(width, height, res)
    if note:
        warnings.warn(f"{src_name}: {note}", ScaleWarning, stacklevel=3)


def _to_dataarray(values: np.ndarray, transform, crs, attrs: dict) -> xr.DataArray:
    h, w = values.shape
    xs = transform.c + transform.a * (np.arange(w) + 0.5)
    ys = transform.f + transform.e * (np.arange(h) + 0.5)
    da = xr.DataArray(
        values.astype(np.float32),
        dims=("y", "x"),
        coords={"y": ys, "x": xs},
        name="elevation",
        attrs={k: v for k, v in attrs.items() if k not in ("_FillValue", "scale_factor")},
    )
    if crs is not None:
        da = da.rio.write_crs(crs)
    da = da.rio.write_transform(transform)
    return da.rio.write_nodata(np.nan, encoded=False)
