"""Bring a DEM to the scale PTRM is calibrated at (about 512 x 512 cells of 200 m).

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
from typing import Any

import numpy as np
import rioxarray  # noqa: F401 - registers the .rio accessor
import xarray as xr

from ptrmgeo import geo
from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError, source_name
from ptrmgeo.ptrm.sea import sea_mask

log = logging.getLogger(__name__)

#: the setting PTRM was calibrated in (paper: 512 x 512 cells at ~200 m)
CALIBRATED_CELLS = 512
CALIBRATED_RES_M = 200.0
#: warn when a side is more than this factor away from the calibrated 512 cells
EXTENT_TOLERANCE = 2.0
#: a DEM whose cells are more than this factor coarser than the target is out of scale
MAX_UPSAMPLE = 1.5


class ScaleWarning(UserWarning):
    """The DEM is far from the scale or extent PTRM was calibrated at."""




def mask_sea(dem: xr.DataArray, sea_level: float | None, *, auto: bool = False
             ) -> xr.DataArray:
    """``dem`` with its sea (:func:`ptrmgeo.ptrm.sea.sea_mask`) set to NaN.

    ``sea_level=None``: no-op.  ``auto=True`` is the default detection (a flat water
    surface at exactly ``sea_level``); ``auto=False`` masks every large edge region at or
    below ``sea_level``.  The masked share of cells is in ``attrs["sea_fraction"]``.
    """
    if sea_level is None:
        return dem
    if not math.isfinite(float(sea_level)):
        raise ParameterError(f"sea_level must be a finite number, got {sea_level!r}")
    sea = sea_mask(np.asarray(dem.values), sea_level=float(sea_level), require_flat=auto)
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
) -> xr.DataArray:
    """Resample (and if needed reproject) a DEM to ``target_res`` metres per cell.

    Returns a numpy-backed float32 "elevation" DataArray (y, x) with the CRS written.
    ``attrs`` record what was done: ``ptrm_prepare`` (one line), ``sea_level``,
    ``target_res``, ``nodata_fraction``, ``sea_fraction`` (share of the source cells
    masked as sea).  Sea: by default a flat water surface at 0 m touching the edge
    (:func:`ptrmgeo.ptrm.sea.sea_mask`); ``sea_level=z`` masks the large edge regions at
    or below z; ``keep_sea=True`` masks nothing.  Warns (:class:`ScaleWarning`) when a
    side is more than 2x away from the calibrated 512 cells.  Raises
    :class:`ptrmgeo.errors.OutOfScaleError` when the source cells are more than
    ``max_upsample`` times coarser than ``target_res`` (None: no limit) or the result is
    smaller than ``min_cells`` on a side, :class:`InputError` when no cell is valid.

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
    from rasterio.enums import Resampling
    from rasterio.warp import calculate_default_transform, reproject

    src_name = source_name(dem)
    if not (isinstance(target_res, int | float) and target_res > 0):
        raise ParameterError(f"target_res must be a positive number of metres, got {target_res!r}")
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
        level = 0.0 if sea_level is None else float(sea_level)
        dem = mask_sea(dem, level, auto=sea_level is None)
        sea_fraction = float(dem.attrs.get("sea_fraction", 0.0))
        if sea_fraction > 0:
            steps.append(f"{sea_fraction:.1%} of the cells masked as sea (edge region at "
                         f"{'exactly ' if sea_level is None else 'or below '}{level:g} m)")

    src = np.asarray(dem.values, dtype=np.float32)
    transform = dem.rio.transform()
    ny, nx = src.shape
    placeholder = CRS.from_epsg(3857)
    if crs is None:
        log.info("%s: no CRS; cell size taken to be %.3g x %.3g metres", src_name, dy, dx)
        src_crs = dst_crs = placeholder
        steps.append("no CRS: map units taken as metres")
        reproject_needed = False
    else:
        lon, lat = geo.centre_lonlat(dem, crs)
        err = 0.0 if crs.is_geographic else geo.scale_error(crs, lon, lat)
        reproject_needed = crs.is_geographic or err > 0.01
        src_crs = crs
        if reproject_needed:
            dst_crs = CRS.from_proj4(geo.centred_aeqd(lon, lat))
            why = "geographic CRS" if crs.is_geographic else f"scale error {err:.1%}"
            steps.append(f"reprojected ({why}) to azimuthal equidistant at {lat:.4f},{lon:.4f}")
        else:
            dst_crs = crs
    same_res = (
        not reproject_needed
        and abs(dy - target_res) <= 0.01 * target_res
        and abs(dx - target_res) <= 0.01 * target_res
    )
    method = Resampling.average if target_res >= src_res_m else Resampling.bilinear
    if same_res:
        out = src
        dst_transform = transform
        steps.append(f"kept {dx:.4g} x {dy:.4g} m cells (within 1% of {target_res:g} m)")
    else:
        left, bottom, right, top = dem.rio.bounds()
        if reproject_needed:
            dst_transform, w, h = calculate_default_transform(
                src_crs, dst_crs, nx, ny, left, bottom, right, top, resolution=target_res
            )
        else:
            # keep the CRS: square cells of target_res metres from the top-left corner
            # (right/bottom edges move by less than half a cell)
            ux = target_res * (right - left) / (nx * dx)
            uy = target_res * (top - bottom) / (ny * dy)
            w = max(1, int(round((right - left) / ux)))
            h = max(1, int(round((top - bottom) / uy)))
            from rasterio.transform import from_origin

            dst_transform = from_origin(left, top, ux, uy)
        out = np.full((h, w), np.nan, dtype=np.float32)
        reproject(
            src,
            out,
            src_transform=transform,
            src_crs=src_crs,
            src_nodata=np.nan,
            dst_transform=dst_transform,
            dst_crs=dst_crs,
            dst_nodata=np.nan,
            resampling=method,
        )
        steps.append(
            f"resampled {dx:.4g} x {dy:.4g} m -> {target_res:g} m ({method.name}), "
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
    result = _to_dataarray(out, dst_transform, None if crs is None else dst_crs, dem.attrs)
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
