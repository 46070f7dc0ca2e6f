"""PTRM maps of mosaics of any extent, lazily: ``ptrmgeo map`` and :func:`map_dem`.

mosaic (lazy, :func:`ptrmgeo.open_dem`) -> grid for the extent
(:func:`~ptrmgeo.pipeline.grid.target_grid`: projection, worst scale error) -> per-block
warp to the model's resolution (:func:`~ptrmgeo.pipeline.warp.warp_to_grid`) -> sea
masked (:mod:`~ptrmgeo.pipeline.sea`) -> forms at every setting of the model
(:func:`ptrmgeo.geomorphons`, halo per chunk) -> window counts from integral images ->
the model per window (:func:`ptrmgeo.ptrm.window.ptrm_map`). Nothing is computed until
the result is written (:func:`write_map`: Zarr region by region, resumable after a
kill, or GeoTIFF/COG); memory is a few blocks per thread whatever the extent.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.io import storage
from ptrmgeo.io.dem import open_dem
from ptrmgeo.io.write import write_geotiff
from ptrmgeo.io.zarr_store import write_zarr
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.pipeline.grid import TargetGrid, target_grid
from ptrmgeo.pipeline.sea import overview_shape, sea_overview
from ptrmgeo.pipeline.warp import overview, warp_to_grid
from ptrmgeo.progress import Timer, run_with_progress
from ptrmgeo.ptrm.defaults import DEFAULT_MAP_MODEL
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.ptrm.prepare import Warp
from ptrmgeo.ptrm.window import Lattice, ptrm_map

log = logging.getLogger(__name__)

#: target cells per block side of the model-grid DEM (rounded up to whole steps)
BLOCK = 1024
#: dask chunks of the mosaic read for the in-memory-free path (cells)
SOURCE_CHUNKS = (2048, 2048)


def _block_size(step_cells: int) -> int:
    return max(1, -(-BLOCK // step_cells)) * step_cells


def map_dem(source: Any, *, model: PTRMModel | str = DEFAULT_MAP_MODEL, window: int | str = "100km",
            step: int | str = "10km", min_valid: float = 0.5, target_res: float | None = None,
            resample: bool = True, sea_level: float = 0.0, keep_sea: bool = False,
            crs: Any = None, geomorphon: GeomorphonParams | dict[str, Any] | None = None,
            warp: Warp = "box") -> xr.DataArray:
    """Lazy sliding-window PTRM map of a DEM or mosaic (paths, glob, VRT, or a DataArray).

    Parameters
    ----------
    source
        What :func:`ptrmgeo.open_dem` opens (a file, VRT, directory, glob, list of tiles;
        missing tiles are gaps) or a DEM DataArray (numpy or dask).
    model, window, step, min_valid, geomorphon
        As :func:`ptrmgeo.ptrm.window.ptrm_map`; every model kind (linear, logistic,
        stacked settings).
    target_res
        Metres per cell of the grid the forms are computed on (default: the model's).
    resample
        False: use the DEM's own grid (no reprojection).
    sea_level, keep_sea
        Cells at or below ``sea_level`` (m) in large regions touching the extent's edge
        are nodata (:mod:`ptrmgeo.pipeline.sea`), unless ``keep_sea``.
    crs
        Projection of the map (default: chosen for the extent, see
        :mod:`ptrmgeo.pipeline.grid`).
    warp
        Resampler where cells are averaged (:mod:`ptrmgeo.pipeline.warp`): ``"box"``
        (GDAL's average kernel with exactly projected corners, fast) or ``"gdal"`` (GDAL's
        warper: the same cells as :func:`ptrmgeo.ptrm.prepare.prepare_dem`).

    Returns
    -------
    xarray.DataArray
        float32 "ptrm" on the step grid (dask-backed), CRS and transform written; attrs
        record the projection, its worst scale error and the sea masked.

    Examples
    --------
    >>> m = map_dem("catalogs/dems/srtm3_N27E088_kangchenjunga.tif", window="40km",
    ...             step="10km")  # doctest: +SKIP
    >>> float(m.max()) > 0  # doctest: +SKIP
    True
    """
    mdl = PTRMModel.load(model)
    res = float(target_res if target_res is not None else mdl.resolution)
    dem = source if isinstance(source, xr.DataArray) else open_dem(source, chunks=SOURCE_CHUNKS)
    if np.issubdtype(dem.dtype, np.integer):  # a forms raster: used as is
        return ptrm_map(dem, window=window, step=step, model=mdl, min_valid=min_valid,
                        geomorphon=geomorphon)
    if resample:
        grid = target_grid(dem, target_res=res, crs=crs)
    else:
        if crs is not None:
            raise ParameterError("--crs reprojects the DEM; it cannot go with --no-resample")

        grid = TargetGrid(dem.rio.crs, dem.rio.transform(), dem.shape, 0.0,
                          "the DEM's own grid (not resampled)", False)
    # the windows on the map's grid, once: the blocks are whole steps
    lattice = Lattice.resolve(window, step, like=grid.template() if resample else dem)
    chunk = _block_size(lattice.step[0])
    sea = None
    if not keep_sea:
        if not np.isfinite(float(sea_level)):
            raise ParameterError(f"sea_level must be a finite number, got {sea_level!r}")
        shape = overview_shape(grid.shape)
        z = overview(dem, grid, shape, target_res=res)
        sea = sea_overview(z, shape=grid.shape, sea_level=float(sea_level),
                           source=str(dem.attrs.get("source", "DEM")))
    dem200 = warp_to_grid(dem, grid, target_res=res, chunk=chunk, sea=sea, warp=warp)
    result = ptrm_map(dem200, lattice=lattice, model=mdl, min_valid=min_valid,
                      geomorphon=geomorphon)
    result.attrs.update(grid.attrs())
    result.attrs["sea"] = ("kept" if keep_sea else
                           f"<= {float(sea_level):g} m connected to the edge: "
                           f"{0.0 if sea is None else sea.fraction:.2%} of the extent")
    result.attrs["input_cells"] = int(dem.shape[0] * dem.shape[1])
    result.attrs["warp"] = warp if grid.resample else "none"
    return result


def write_map(result: xr.DataArray, out: str | Path, *, params: dict[str, Any],
              overwrite: bool = False, progress: bool = True, client: Any = None,
              cog: bool = False, shard: Any = None,
              in_flight: int | None = None) -> dict[str, Any]:
    """Compute and write a map from :func:`map_dem`: ``.zarr`` region by region, in order
    (resumable: a rerun with the same ``params`` writes only what a killed run left;
    ``shard``: a :class:`ptrmgeo.shard.Shard`, only its share of the regions;
    ``in_flight``: regions at a time, see :func:`ptrmgeo.ordered.run_in_order`), ``.tif``
    as a GeoTIFF (``cog``: Cloud-Optimized). Returns a summary dict."""
    out = storage.output_location(out, (".tif", ".tiff", ".zarr"))
    suffix = storage.suffix(out)
    if isinstance(out, Path):
        out.parent.mkdir(parents=True, exist_ok=True)
    cells = int(result.attrs.get("input_cells", result.size))
    with Timer() as timer:
        if suffix == ".zarr":
            info = write_zarr(result.to_dataset(name="ptrm"), out, params=params,
                              overwrite=overwrite, progress=progress, shard=shard,
                              in_flight=in_flight)
        else:
            if shard is not None:
                raise ParameterError(f"{out}: --shard writes shares of a Zarr store; give "
                                     "OUT.zarr")
            if out.exists() and not overwrite:
                raise ParameterError(f"{out}: exists; pass --overwrite to replace it")
            result = run_with_progress(result, description="ptrm map", client=client,
                                       show=progress, cells=cells)
            write_geotiff(result, out, cog=cog)
            info = {"store": str(out)}
    info["seconds"] = timer.seconds
    info["input_cells"] = cells
    log.info("ptrm map: %s of input -> %s", timer.summary(cells), out)
    return info
