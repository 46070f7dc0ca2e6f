"""Reading forms rasters: a GeoTIFF of geomorphon codes 1..10 or the ``forms`` output of a
Zarr store of ``ptrmgeo geomorphons`` (local paths or object-storage URLs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import rioxarray
import xarray as xr

from ptrmgeo.errors import InputError
from ptrmgeo.io import storage
from ptrmgeo.io.zarr_store import open_result


def open_forms(path: str | Path, *, chunks: Any = None) -> xr.DataArray:
    """Read a forms raster: a GeoTIFF of integer codes 1..10 (its nodata, if any, becomes
    0 = NULL) or the ``forms`` output of a Zarr store of ``ptrmgeo geomorphons``."""
    if storage.is_url(path):
        storage.head(str(path))  # one clear message for a missing object or bucket
    else:
        path = Path(path)
        if not path.exists():
            raise InputError(f"{path}: file not found")
        if is_zarr_store(path):
            return _open_forms_zarr(path, chunks=chunks)
    try:
        raw = rioxarray.open_rasterio(storage.gdal_name(path), chunks=chunks, masked=False)
    except (rasterio.errors.RasterioIOError, OSError) as exc:
        raise InputError(f"{path}: cannot read raster ({exc})") from exc
    if "band" in raw.dims:
        raw = raw.isel(band=0, drop=True)
    if not np.issubdtype(raw.dtype, np.integer):
        raise InputError(f"{path}: not a forms raster (dtype {raw.dtype}, expected integer codes)")
    if chunks is None:
        top = int(raw.max())
        if top > 10 and top != raw.rio.nodata:
            raise InputError(f"{path}: not a forms raster (values up to {top}; forms are 0..10)")
    nodata = raw.rio.nodata
    forms = raw
    if nodata is not None and nodata != 0:
        forms = raw.where(raw != nodata, 0)
    forms = forms.astype(np.uint8)
    forms.name = "forms"
    forms.attrs = {"source": str(path)}
    return forms.rio.write_crs(raw.rio.crs) if raw.rio.crs else forms


def is_zarr_store(path: str | Path) -> bool:
    """True for a Zarr v3 store (a folder with ``zarr.json``), as ``geomorphons`` writes."""
    path = Path(path)
    return path.is_dir() and (path / "zarr.json").is_file()


def _open_forms_zarr(path: Path, *, chunks: Any = None) -> xr.DataArray:
    """The ``forms`` output of a Zarr store written by :func:`ptrmgeo.io.write_zarr`."""
    ds = open_result(path)
    if "forms" not in ds.data_vars:
        raise InputError(f"{path}: the store has no 'forms' output (it has "
                         f"{', '.join(map(str, ds.data_vars)) or 'none'}); write it with "
                         "'ptrmgeo geomorphons ... --outputs forms,...'")
    forms = ds["forms"]
    forms = forms.chunk(chunks) if chunks is not None else forms.load()
    forms.attrs = {"source": str(path)}
    return forms.astype(np.uint8)


def is_forms_file(path: str | Path) -> bool:
    """True when the raster looks like a forms raster: 8-bit integers, all values <= 10.

    (Large rasters are checked on a decimated read.)  Anything else is treated as a DEM.
    """
    try:
        with rasterio.open(storage.gdal_name(path)) as src:
            dtype = np.dtype(src.dtypes[0])
            if dtype.kind not in "ui" or dtype.itemsize != 1:
                return False
            scale = max(1, int(np.ceil(np.sqrt(src.width * src.height / 4e6))))
            sample = src.read(1, out_shape=(max(1, src.height // scale),
                                            max(1, src.width // scale)))
            return bool(sample.size) and int(sample.max()) <= 10 and int(sample.min()) >= 0
    except Exception:  # noqa: BLE001 - not readable as a plain raster (e.g. .hgt.zip): a DEM
        return False
