"""Lazy reprojection / resampling to a :class:`~ptrmgeo.pipeline.grid.TargetGrid`.

One task per block of the target grid, *average* when the target cells are coarser than
the source's, *bilinear* when finer, as :func:`ptrmgeo.ptrm.prepare.prepare_dem`.
Two resamplers (``warp=``, ``ptrmgeo map --warp``: :data:`ptrmgeo.ptrm.prepare.Warp`, each
block resampled by :func:`ptrmgeo.ptrm.prepare.warp_array`, as ``prepare_dem`` does):

* ``"box"`` (default; average only, bilinear goes to ``"gdal"``): the window of the
  source under the block's footprint (plus a margin) is read as it is and averaged by
  :func:`ptrmgeo.ptrm.boxavg.box_average`, GDAL's average kernel with corners
  projected exactly (to 1e-4 px); about 4x faster than GDAL's warper on SRTM mosaics.
  It equals GDAL's average with an exact transformer to 0.07 m rms on Himalayan relief;
  ``prepare_dem``'s warp uses GDAL's *approximate* transformer (0.125 px), which moves
  cells by 4 m rms there, so the map differs from the in-memory one by that much
  (bounds in ``tests/test_map_lazy.py``, numbers in ``docs/cluster.md``);
* ``"gdal"``: a DEM read from a file (a GeoTIFF, ``.hgt``, or the VRT of a mosaic): the
  block is read from a GDAL ``WarpedVRT`` of the file on the whole target grid, so GDAL
  warps in its own chunks exactly as ``prepare_dem``'s whole-array warp does: the blocks
  are bit-identical to it (tested), and a task holds one block and its source window;
  any other (dask or numpy) DEM: the source window is warped with
  :func:`rasterio.warp.reproject`; equal to a whole-array warp up to GDAL's approximate
  transformer (0.125 px): a few metres on steep terrain.

Sea (:mod:`ptrmgeo.pipeline.sea`) is masked on the target grid after the warp.
"""

from __future__ import annotations

import math
import os
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.io.dem import _gdal_path
from ptrmgeo.io.storage import is_url
from ptrmgeo.pipeline.grid import TargetGrid
from ptrmgeo.pipeline.sea import SeaOverview
from ptrmgeo.ptrm.prepare import WARPS, Warp, resampling_method, warp_array

#: source cells added around a block's footprint (covers bilinear's neighbours)
MARGIN = 3


class FileWindow(NamedTuple):
    """Where a lazily read DEM lies in the file GDAL opens for it."""

    path: str
    row: int  #: row offset of the DEM's first row in the file
    col: int  #: column offset
    whole: bool  #: the DEM is the whole file


def _file_window(dem: xr.DataArray) -> FileWindow | None:
    """Where ``dem`` lies in the file it was read from, when it is that file or a window
    of it as read (a zone of a mosaic), else None (an array, a modified DEM)."""
    source = str(dem.attrs.get("source", ""))

    if not source or not (is_url(source) or os.path.isfile(source)) \
            or not hasattr(dem.data, "dask"):
        return None
    import rasterio

    try:
        path = _gdal_path(source)
        with rasterio.open(path) as src:
            t, ft = dem.rio.transform(), src.transform
            col, row = ~ft * (t.c, t.f)
            r0, c0 = int(round(row)), int(round(col))
            same = (abs(row - r0) < 1e-6 and abs(col - c0) < 1e-6 and r0 >= 0 and c0 >= 0
                    and r0 + dem.shape[0] <= src.height and c0 + dem.shape[1] <= src.width
                    and all(abs(a - b) <= 1e-9 * max(1.0, abs(b))
                            for a, b in zip(t[:2] + t[3:5], ft[:2] + ft[3:5], strict=True)))
            whole = (r0, c0) == (0, 0) and (src.height, src.width) == dem.shape
    except Exception:  # noqa: BLE001 - not readable as it was: warp the array instead
        return None
    return FileWindow(path, r0, c0, whole) if same else None


def _warped_vrt(src: Any, grid: TargetGrid, shape: tuple[int, int], transform: Any,
                method: Any) -> Any:
    from rasterio.crs import CRS
    from rasterio.vrt import WarpedVRT

    placeholder = CRS.from_epsg(3857)
    return WarpedVRT(src, src_crs=src.crs or placeholder, crs=grid.crs or placeholder,
                     transform=transform, width=shape[1], height=shape[0], resampling=method,
                     dtype="float32", nodata=np.nan, src_nodata=src.nodata)


def _read_warped(path: str, *, grid: TargetGrid, method: Any, window: tuple[int, int, int, int]
                 ) -> np.ndarray:
    """Rows r0:r1, columns c0:c1 of ``path`` warped onto the whole ``grid``."""
    import rasterio
    from rasterio.windows import Window

    r0, r1, c0, c1 = window
    with rasterio.open(path) as src, _warped_vrt(src, grid, grid.shape, grid.transform,
                                                 method) as vrt:
        return vrt.read(1, window=Window(c0, r0, c1 - c0, r1 - r0))


def _read_box(path: str, *, window: tuple[int, int, int, int], src_transform: Any,
              src_crs: Any, dst_transform: Any, dst_crs: Any, shape: tuple[int, int]
              ) -> np.ndarray:
    """Source rows r0:r1, columns c0:c1 of ``path`` (nodata as NaN) box-averaged onto
    the block at ``dst_transform``."""
    import rasterio
    from rasterio.enums import MaskFlags, Resampling
    from rasterio.windows import Window

    r0, r1, c0, c1 = window
    win = Window(c0, r0, c1 - c0, r1 - r0)
    with rasterio.open(path) as src:
        flags = src.mask_flag_enums[0]
        if all(f in (MaskFlags.all_valid, MaskFlags.nodata) for f in flags):
            z = src.read(1, window=win, out_dtype="float32")
            if src.nodata is not None and not math.isnan(src.nodata):
                z[z == np.float32(src.nodata)] = np.nan
        else:  # an explicit mask band or alpha: let GDAL apply it
            z = np.ma.filled(src.read(1, window=win, masked=True).astype(np.float32), np.nan)
    return warp_array(z, src_transform=src_transform, src_crs=src_crs,
                      dst_transform=dst_transform, dst_crs=dst_crs, shape=shape,
                      method=Resampling.average, warp="box")


def _mask_block(z: np.ndarray, *, sea: SeaOverview, block_info: Any = None) -> np.ndarray:
    (r0, _), (c0, _) = block_info[0]["array-location"]
    return sea.apply(z, r0, c0)


def _source_window(t: Any, dst_crs: Any, src_crs: Any, src_transform: Any, src_shape: tuple,
                   r: tuple[int, int], c: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """(row0, row1, col0, col1) of the source cells under the target rows ``r`` and
    columns ``c`` of the grid with transform ``t`` (plus :data:`MARGIN`)."""
    from rasterio.warp import transform_bounds

    x0, x1 = t.c + t.a * c[0], t.c + t.a * c[1]
    y0, y1 = t.f + t.e * r[1], t.f + t.e * r[0]
    try:
        left, bottom, right, top = transform_bounds(dst_crs, src_crs, x0, y0, x1, y1,
                                                    densify_pts=21)
    except Exception:  # noqa: BLE001 - a footprint that does not project: take no source
        return None
    if not all(map(math.isfinite, (left, bottom, right, top))):
        return None
    inv = ~src_transform
    cs, rs = zip(*(inv @ (x, y) for x in (left, right) for y in (bottom, top)), strict=True)
    row0 = max(0, math.floor(min(rs)) - MARGIN)
    row1 = min(src_shape[0], math.ceil(max(rs)) + MARGIN)
    col0 = max(0, math.floor(min(cs)) - MARGIN)
    col1 = min(src_shape[1], math.ceil(max(cs)) + MARGIN)
    if row0 >= row1 or col0 >= col1:
        return None
    return row0, row1, col0, col1


def overview(dem: xr.DataArray, grid: TargetGrid, shape: tuple[int, int], *,
             target_res: float) -> np.ndarray:
    """``dem`` on ``grid`` at ``shape`` cells (coarser), read now, NaN = nodata.

    From a file: GDAL reads the source decimated (every k-th cell, so about ``shape``
    cells are read), then that small array is warped (nearest) onto the coarse grid.
    """
    where = _file_window(dem) if grid.resample else None
    from affine import Affine

    coarse = grid.transform @ Affine.scale(grid.shape[1] / shape[1], grid.shape[0] / shape[0])
    if where is not None:
        import rasterio
        from rasterio.crs import CRS
        from rasterio.enums import Resampling
        from rasterio.warp import reproject
        from rasterio.windows import Window

        path, r_off, c_off, _ = where
        height, width = dem.shape
        with rasterio.open(path) as src:
            k = max(1, int(math.sqrt(height * width / (shape[0] * shape[1]))))
            small = (max(1, height // k), max(1, width // k))
            z = src.read(1, window=Window(c_off, r_off, width, height), out_shape=small,
                         resampling=Resampling.nearest, masked=True)
            z = np.ma.filled(z.astype(np.float32), np.nan)
            src_t = dem.rio.transform() @ Affine.scale(width / small[1], height / small[0])
            placeholder = CRS.from_epsg(3857)
            out = np.full(shape, np.nan, dtype=np.float32)
            reproject(z, out, src_transform=src_t, src_crs=src.crs or placeholder,
                      src_nodata=np.nan, dst_transform=coarse, dst_crs=grid.crs or placeholder,
                      dst_nodata=np.nan, resampling=Resampling.nearest)
            return out
    lazy = warp_to_grid(dem, grid, target_res=target_res, chunk=2048).data
    rows = (np.arange(shape[0]) * grid.shape[0]) // shape[0]
    cols = (np.arange(shape[1]) * grid.shape[1]) // shape[1]
    return np.asarray(lazy[rows][:, cols].compute(), dtype=np.float32)


def warp_to_grid(dem: xr.DataArray, grid: TargetGrid, *, target_res: float, chunk: int,
                 sea: SeaOverview | None = None, warp: Warp = "box") -> xr.DataArray:
    """``dem`` on ``grid``: a lazy float32 "elevation" DataArray in ``chunk``-cell blocks,
    sea cells (``sea``) set to NaN; ``warp`` the resampler (see the module's doc)."""
    import dask
    import dask.array as da
    from affine import Affine
    from rasterio.crs import CRS

    if not grid.resample:
        data = da.asarray(dem.data).astype(np.float32).rechunk(chunk)
        out = dem.copy(data=data)
    else:
        placeholder = CRS.from_epsg(3857)
        src_crs, dst_crs = dem.rio.crs or placeholder, grid.crs or placeholder
        src_transform = dem.rio.transform()
        if warp not in WARPS:
            raise ParameterError(f"warp must be one of {', '.join(WARPS)}, got {warp!r}")
        method = resampling_method(dem, target_res)
        box = warp == "box" and method.name == "average"
        found = _file_window(dem)
        # box: read the file's window and average it; GDAL's warper: the whole file only
        where = found if box else None
        path = found.path if found is not None and found.whole and not box else None
        data = None if path is not None or where is not None else da.asarray(dem.data)
        h, w = grid.shape
        blocks = []
        for r in [(r, min(h, r + chunk)) for r in range(0, h, chunk)]:
            line = []
            for c in [(c, min(w, c + chunk)) for c in range(0, w, chunk)]:
                shape = (r[1] - r[0], c[1] - c[0])
                win = _source_window(grid.transform, dst_crs, src_crs, src_transform,
                                     dem.shape, r, c)
                if win is None:  # nothing of the source under this block
                    line.append(da.full(shape, np.nan, dtype=np.float32))
                    continue
                r0, r1, c0, c1 = win
                at = {"src_transform": src_transform @ Affine.translation(c0, r0),
                         "src_crs": src_crs, "dst_crs": dst_crs, "shape": shape,
                         "dst_transform": grid.transform @ Affine.translation(c[0], r[0])}
                if where is not None:  # the file, or the window of it that dem is
                    file, r_off, c_off, _ = where
                    block = dask.delayed(_read_box, pure=True)(
                        file, window=(r0 + r_off, r1 + r_off, c0 + c_off, c1 + c_off), **at)
                elif path is not None:
                    block = dask.delayed(_read_warped, pure=True)(
                        path, grid=grid, method=method, window=(*r, *c))
                else:
                    block = dask.delayed(warp_array, pure=True)(
                        data[r0:r1, c0:c1], method=method, warp=warp, **at)
                line.append(da.from_delayed(block, shape, dtype=np.float32,
                                            meta=np.empty((0, 0), np.float32)))
            blocks.append(line)
        out = xr.DataArray(da.block(blocks), dims=("y", "x"), coords=grid.coords(),
                           name="elevation", attrs={k: v for k, v in dem.attrs.items()
                                                    if k not in ("_FillValue", "scale_factor")})
        if grid.crs is not None:
            out = out.rio.write_crs(grid.crs)
        out = out.rio.write_transform(grid.transform).rio.write_nodata(np.nan, encoded=False)
    if sea is not None:
        out = out.copy(data=out.data.map_blocks(_mask_block, sea=sea, dtype=np.float32,
                                                meta=np.empty((0, 0), np.float32)))
    return out
