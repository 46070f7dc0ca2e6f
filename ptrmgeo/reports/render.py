"""Study stimuli: one fixed, non-photorealistic perspective rendering for every DEM.

Paper §8: camera about 45° above one corner, sky-dome light only (50 % grey at the
horizon to white at the zenith), global illumination approximated here by sky
visibility (horizon-based ambient occlusion), supersampling, and one colour map for all
terrains (sand yellow = low & flat, grass green = mid & flat, stone grey = high or steep).
Pure numpy + numba (a z-buffer triangle rasterizer in :mod:`ptrmgeo.reports._raster`);
the same DEM and settings always give the same pixels and the same PNG bytes.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, in_file
from ptrmgeo.geo import cell_size_m
from ptrmgeo.io.dem import open_dem
from ptrmgeo.reports import _raster
from ptrmgeo.reports.render_settings import RenderSettings, parse_size

log = logging.getLogger(__name__)

#: albedos of the three material classes (sRGB 0..1)
SAND = (0.89, 0.80, 0.55)
GRASS = (0.45, 0.62, 0.30)
STONE = (0.62, 0.62, 0.62)
#: albedo of water (``render(..., water=WATER)``)
WATER = (0.30, 0.45, 0.70)

__all__ = ["GRASS", "SAND", "STONE", "RenderSettings", "parse_size", "render", "render_file",
           "write_png", "open_dem_for_render", "heightfield"]


def _block_mean(z: np.ndarray, factor: int) -> np.ndarray:
    """NaN-aware block average by an integer factor (partial edge blocks kept; a block
    with no valid cell is NaN)."""
    blocks = xr.DataArray(z, dims=("y", "x")).coarsen(y=factor, x=factor, boundary="pad")
    return blocks.mean().values


def heightfield(dem: xr.DataArray, max_cells: int) -> tuple[np.ndarray, float, float]:
    """The DEM as float64 heights (m) and cell sizes (m), at most ``max_cells`` a side."""
    if dem.ndim != 2:
        raise InputError(f"{dem.attrs.get('source', 'DEM')}: expected a 2-D raster, got {dem.dims}")
    z = np.asarray(dem.values, dtype=np.float64)
    z[~np.isfinite(z)] = np.nan
    cx, cy = cell_size_m(dem)
    factor = max(1, math.ceil(max(z.shape) / max_cells))
    if factor > 1:
        z = _block_mean(z, factor)
        cx, cy = cx * factor, cy * factor
    return z, cx, cy


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def normals_and_slope(z: np.ndarray, cx: float, cy: float) -> tuple[np.ndarray, ...]:
    """Unit normals (x east, y north, z up) and slope (degrees) of a height array."""
    zf = z
    nan = ~np.isfinite(z)
    if nan.any() and (~nan).any():  # voids take their nearest valid height: no false cliffs
        from scipy.ndimage import distance_transform_edt

        idx = distance_transform_edt(nan, return_distances=False, return_indices=True)
        zf = z[tuple(idx)]
    elif nan.all():
        zf = np.zeros_like(z)
    dzdx = np.gradient(zf, cx, axis=1)
    dzdy = -np.gradient(zf, cy, axis=0)  # rows run south
    norm = np.sqrt(dzdx**2 + dzdy**2 + 1.0)
    nx, ny, nz = -dzdx / norm, -dzdy / norm, 1.0 / norm
    slope = np.degrees(np.arctan(np.hypot(dzdx, dzdy)))
    return nx, ny, nz, slope


def albedo(hn: np.ndarray, slope: np.ndarray, s: RenderSettings) -> np.ndarray:
    """Per-cell colour (rows, cols, 3) from normalised height and slope (degrees)."""
    b = s.blend
    w_stone = np.maximum(
        _smoothstep(s.high - b, s.high + b, hn), _smoothstep(s.steep - 3.0, s.steep + 3.0, slope)
    )
    w_grass = _smoothstep(s.low - b, s.low + b, hn)
    sand, grass, stone = (np.asarray(c) for c in (SAND, GRASS, STONE))
    low = (1.0 - w_grass)[..., None] * sand + w_grass[..., None] * grass
    return (1.0 - w_stone)[..., None] * low + w_stone[..., None] * stone


def _camera_project(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, s: RenderSettings, w: int, h: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Perspective projection onto a ``w`` x ``h`` screen, framed to fit the terrain."""
    az, el = math.radians(s.azimuth), math.radians(s.elevation)
    cam = np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
    cam *= s.distance
    fwd = -cam / np.linalg.norm(cam)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    px, py, pz = x - cam[0], y - cam[1], z - cam[2]
    xc = px * right[0] + py * right[1] + pz * right[2]
    yc = px * up[0] + py * up[1] + pz * up[2]
    zc = px * fwd[0] + py * fwd[1] + pz * fwd[2]
    u, v = xc / zc, yc / zc
    ok = np.isfinite(u) & np.isfinite(v)
    umin, umax = float(u[ok].min()), float(u[ok].max())
    vmin, vmax = float(v[ok].min()), float(v[ok].max())
    scale = min(
        w * (1 - 2 * s.margin) / max(umax - umin, 1e-12),
        h * (1 - 2 * s.margin) / max(vmax - vmin, 1e-12),
    )
    sx = w / 2 + scale * (u - (umax + umin) / 2)
    sy = h / 2 - scale * (v - (vmax + vmin) / 2)
    return sx, sy, 1.0 / zc


def _background(h: int) -> np.ndarray:
    """Sky gradient per image row: pale blue at the top to white at the bottom."""
    t = np.linspace(0.0, 1.0, h)[:, None]
    top, bottom = np.array([0.82, 0.89, 0.98]), np.array([1.0, 1.0, 1.0])
    return ((1 - t) * top + t * bottom).astype(np.float32)


def render(dem: xr.DataArray, settings: RenderSettings | None = None, *,
           water: tuple[float, float, float] | None = None) -> np.ndarray:
    """Render a DEM (DataArray y/x, metres) into an sRGB uint8 image of shape (height, width, 3).

    NaN cells are skipped (holes show the background), or with ``water`` (an sRGB 0..1
    albedo, e.g. :data:`WATER`) drawn as a flat water surface at the lowest valid height
    (sea, lakes, voids).  Deterministic.  Horizontal proportions are true metres
    (:func:`ptrmgeo.geo.cell_size_m`).

    Examples
    --------
    >>> import ptrmgeo
    >>> dem = ptrmgeo.open_dem("catalogs/dems/srtmgl3_boulder_creek_colorado.tif")
    >>> img = render(dem, RenderSettings(width=64, height=48, supersample=1))
    >>> img.shape, img.dtype
    ((48, 64, 3), dtype('uint8'))
    >>> bool((render(dem, RenderSettings(width=64, height=48, supersample=1)) == img).all())
    True
    """
    s = settings or RenderSettings()
    s.validate()
    src = dem.attrs.get("source", "DEM")
    z, cx, cy = heightfield(dem, s.max_cells)
    valid = np.isfinite(z)
    if valid.sum() < 4 or min(z.shape) < 2:
        raise in_file(src, "fewer than 2x2 valid cells: nothing to render")
    wet = None
    if water is not None and not valid.all():
        wet = ~valid
        z = np.where(valid, z, np.nanmin(z))
        valid = np.ones_like(valid)
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    relief = zmax - zmin
    hn = (z - zmin) / relief if relief > 0 else np.zeros_like(z)
    ze = (z - zmin) * s.exaggeration
    nx, ny, nz, slope = normals_and_slope(ze, cx, cy)
    light = _raster.sky_irradiance(
        np.ascontiguousarray(ze), nx, ny, nz, cx, cy, s.sky_directions, s.sky_radius, 8
    )
    base = albedo(np.nan_to_num(hn), slope, s)
    if wet is not None:
        base[wet] = water
    colour = base * np.clip(np.nan_to_num(light), 0, 1)[..., None]
    rows, cols = z.shape
    extent = max(cols * cx, rows * cy)
    xs = (np.arange(cols) - (cols - 1) / 2) * cx / extent
    ys = ((rows - 1) / 2 - np.arange(rows)) * cy / extent
    X, Y = np.meshgrid(xs, ys)
    Z = np.where(valid, ze - (np.nanmax(ze) / 2), 0.0) / extent
    ss = s.supersample
    W, H = s.width * ss, s.height * ss
    sx, sy, inv_w = _camera_project(X, Y, Z, s, W, H)
    img = _raster.rasterize(
        np.ascontiguousarray(sx), np.ascontiguousarray(sy), np.ascontiguousarray(inv_w),
        np.ascontiguousarray(colour), valid, W, H, _background(H),
    )
    img = xr.DataArray(img, dims=("y", "x", "band")).coarsen(y=ss, x=ss).mean().values
    srgb = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    log.debug("rendered %s: grid %s, cell %.1f x %.1f m", src, z.shape, cx, cy)
    return srgb


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB uint8 array as PNG without timestamps (same pixels -> same bytes)."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image, mode="RGB").save(path, format="PNG", optimize=False, compress_level=6)
    return path


def open_dem_for_render(path: str | Path) -> xr.DataArray:
    """Open a DEM with :func:`ptrmgeo.open_dem` (the project reader), as a numpy-backed array."""
    path = Path(path)
    if not path.exists():
        raise in_file(path, "file not found")
    return open_dem(path)


def render_file(dem_path: str | Path, out_png: str | Path, settings: RenderSettings | None = None
                ) -> Path:
    """Open, render and write one DEM as PNG; returns the PNG path."""
    dem = open_dem_for_render(dem_path)
    return write_png(render(dem, settings), out_png)
