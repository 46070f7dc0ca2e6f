"""Write geomorphon results (or DEMs) as GeoTIFF / Cloud-Optimized GeoTIFF.

Encodings are those of the GRASS oracle (``r.out.gdal`` as called by
``shared/tools/grass_geomorphon``), so files compare one to one:

==============================  =========  ===========
output                          type       nodata
==============================  =========  ===========
forms                           Byte       0
ternary, positive, negative     UInt16     65535
anything else                   Float32    NaN
==============================  =========  ===========

All files are DEFLATE-compressed, tiled (512 x 512, or 256 x 256 for rasters smaller
than 512 cells on a side) and on the input's grid and CRS. Forms files also get the
GRASS colour table (:func:`ptrmgeo.forms.colormap`) and the GRASS category names (in
the ``.aux.xml`` sidecar GDAL reads them from, and as band tags inside the TIFF).

File names (:func:`output_paths`): a DataArray is written to ``path``. A Dataset whose
only variable is ``forms`` is written to ``path``; otherwise every variable ``NAME`` goes
to ``<stem>.NAME.tif`` next to ``path`` (``out.tif`` -> ``out.forms.tif``,
``out.intensity.tif``, ...).

Every file is written under a temporary name in the target folder and renamed when
complete, so an interrupted run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np
import xarray as xr

from ptrmgeo import __version__
from ptrmgeo import outputs as registry
from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.forms import FORMS, GRASS_NAMES, colormap

log = logging.getLogger(__name__)

#: attrs describing the input DEM's file, which would mislabel an output file as tags
_DEM_ONLY_ATTRS = frozenset({"source_dtype", "source_nodata", "_FillValue", "scale_factor",
                             "add_offset"})


def output_encoding(name: str | None, dtype: Any = None) -> tuple[np.dtype, float]:
    """(numpy dtype, nodata) of the GeoTIFF for output ``name`` (:mod:`ptrmgeo.outputs`;
    an unnamed uint8 is forms, any other name or unnamed array float32 with NaN)."""
    if name is None and np.dtype(dtype or "f4") == np.uint8:
        name = "forms"
    try:
        o = registry.by_name(str(name))
    except ParameterError:
        return np.dtype(np.float32), float("nan")
    return o.dtype, float(o.nodata)


def _stem(path: Path) -> Path:
    lower = path.name.lower()
    for suffix in (".tiff", ".tif"):
        if lower.endswith(suffix):
            return path.with_name(path.name[: -len(suffix)])
    return path


def output_paths(obj: xr.DataArray | xr.Dataset, path: str | os.PathLike) -> dict[str, Path]:
    """The file each output of ``obj`` is written to by :func:`write_geotiff` (see module doc)."""
    path = Path(path)
    if isinstance(obj, xr.DataArray):
        if obj.name is not None:
            return {str(obj.name): path}
        return {"forms" if obj.dtype == np.uint8 else "data": path}
    names = [str(n) for n in obj.data_vars]
    if not names:
        raise ParameterError("write_geotiff: the Dataset has no variables to write")
    if names == ["forms"]:
        return {"forms": path}
    stem = _stem(path)
    return {n: stem.with_name(f"{stem.name}.{n}.tif") for n in names}


def _encode(da: xr.DataArray, name: str | None) -> tuple[xr.DataArray, float]:
    """``da`` as the oracle's dtype with nodata filled in, attrs/encoding stripped."""
    if da.ndim != 2 or set(da.dims) != {"y", "x"}:
        raise ParameterError(f"write_geotiff: {name or 'output'} must have dims (y, x), "
                             f"got {da.dims}")
    dtype, nodata = output_encoding(name, da.dtype)
    out = da.transpose("y", "x")
    if dtype.kind in "ui" and out.dtype.kind == "f":
        out = out.fillna(nodata)
    out = out.astype(dtype)
    out.attrs = {}
    out.encoding = {}
    return out, nodata


def _blocksize(shape: tuple[int, ...]) -> int:
    return 512 if min(shape) >= 512 else 256


def _align_chunks(da: xr.DataArray, block: int) -> xr.DataArray:
    """Dask chunks rounded up to whole TIFF tiles, so parallel writes never share a tile."""
    if da.chunks is None:
        return da
    new = {}
    for dim, sizes in zip(da.dims, da.chunks, strict=True):
        size = max(sizes)
        new[dim] = min(da.sizes[dim], -(-size // block) * block)
    return da.chunk(new)


def _lock(path: Path) -> Any:
    """A lock serialising the window writes: distributed's when a Client is active."""
    try:
        from distributed import Lock, get_client

        get_client()
    except (ImportError, ValueError):
        return threading.Lock()
    return Lock(f"ptrmgeo-geotiff-{path}")


def _tags(da: xr.DataArray) -> dict[str, str]:
    tags = {"TIFFTAG_SOFTWARE": f"ptrmgeo {__version__}"}
    for key, value in da.attrs.items():
        if key in _DEM_ONLY_ATTRS or key[:1] == "_":
            continue
        if isinstance(value, (str, int, float, bool, np.number)):
            tags[str(key)] = str(value)
    return tags


def _pam_categories() -> str:
    names = [""] * (max(f.code for f in FORMS) + 1)
    for f in FORMS:
        names[f.code] = f.name
    cats = "".join(f"<Category>{escape(n)}</Category>" for n in names)
    return (f'<PAMDataset><PAMRasterBand band="1"><CategoryNames>{cats}</CategoryNames>'
            "</PAMRasterBand></PAMDataset>\n")


def _remove(*paths: Path) -> None:
    for p in paths:
        for q in (p, Path(f"{p}.aux.xml")):
            try:
                q.unlink()
            except FileNotFoundError:
                pass


@dataclass
class _Job:
    """One file of :func:`write_geotiff` between its pixel write and its renaming."""

    name: str | None
    final: Path
    tmp: Path
    tmp_cog: Path
    block: int
    is_forms: bool
    shape: tuple[int, int]


def _start(da: xr.DataArray, name: str | None, final: Path) -> tuple[_Job, Any]:
    """Write ``da``'s pixels to a temporary file: now for in-memory data, else the dask
    ``Delayed`` of the write (computed with the other files' in one graph)."""
    import rioxarray  # noqa: F401  (registers .rio)

    attrs = dict(da.attrs)
    enc, nodata = _encode(da, name)
    block = _blocksize(enc.shape)
    job = _Job(name, final, final.with_name(f".{final.name}.{os.getpid()}.tmp.tif"),
               final.with_name(f".{final.name}.{os.getpid()}.cog.tmp.tif"), block,
               enc.dtype == np.uint8, enc.shape)
    kw: dict[str, Any] = dict(driver="GTiff", tiled=True, blockxsize=block, blockysize=block,
                              compress="DEFLATE", dtype=enc.dtype.name,
                              tags=_tags(xr.DataArray(attrs=attrs)), BIGTIFF="IF_SAFER",
                              recalc_transform=False)  # the grid's exact transform
    enc = enc.rio.write_nodata(nodata, encoded=False)  # rioxarray takes nodata from here
    if enc.chunks is not None:
        enc = _align_chunks(enc, block)
        return job, enc.rio.to_raster(job.tmp, lock=_lock(job.tmp), compute=False, **kw)
    enc.rio.to_raster(job.tmp, **kw)
    return job, None


def _finish(job: _Job, *, cog: bool) -> Path:
    """Tags, colours and categories, the COG conversion, and the rename to the final name."""
    import rasterio
    import rasterio.shutil

    final = job.final
    with rasterio.open(job.tmp, "r+") as dst:
        dst.update_tags(1, output=job.name or ("forms" if job.is_forms else "data"))
        if job.is_forms:
            dst.write_colormap(1, colormap())
            dst.update_tags(1, **{f"CATEGORY_{f.code}": f.name for f in FORMS},
                            flag_meanings=" ".join(GRASS_NAMES))
    written = job.tmp
    if cog:
        rasterio.shutil.copy(job.tmp, job.tmp_cog, driver="COG", COMPRESS="DEFLATE",
                             BLOCKSIZE=job.block, RESAMPLING="NEAREST", OVERVIEWS="AUTO",
                             BIGTIFF="IF_SAFER")
        written = job.tmp_cog
    os.replace(written, final)
    aux = Path(f"{final}.aux.xml")
    if job.is_forms:
        tmp_aux = aux.with_name(f".{aux.name}.{os.getpid()}.tmp")
        tmp_aux.write_text(_pam_categories())
        os.replace(tmp_aux, aux)
    elif aux.exists():
        aux.unlink()  # a stale sidecar of an earlier file would mislabel this one
    log.info("wrote %s (%s, %s, %d x %d)", final, job.name or "data",
             "COG" if cog else "tiled GeoTIFF", job.shape[0], job.shape[1])
    return final


def _write_all(arrays: dict[str, tuple[xr.DataArray, str | None]], targets: dict[str, Path], *,
               cog: bool) -> list[Path]:
    """Write every array to its target; dask-backed ones in one ``dask.compute``, so the
    geomorphon kernel runs once for all outputs (they share its graph)."""
    import dask
    from rasterio.errors import RasterioError

    jobs: list[_Job] = []
    current = next(iter(targets.values()))
    try:
        delayed = []
        for key, (da, enc_name) in arrays.items():
            current = targets[key]
            job, todo = _start(da, enc_name, current)
            jobs.append(job)
            if todo is not None:
                delayed.append(todo)
        if delayed:
            current = Path(targets[next(iter(targets))]).parent  # a failure of any of them
            dask.compute(*delayed)
        done = []
        for job in jobs:
            current = job.final
            done.append(_finish(job, cog=cog))
        return done
    except RasterioError as exc:
        raise in_file(current, f"cannot write GeoTIFF ({exc})") from None
    except OSError as exc:
        raise in_file(current, f"cannot write GeoTIFF ({exc.strerror or exc})") from None
    finally:
        for job in jobs:
            _remove(job.tmp, job.tmp_cog)


def write_geotiff(obj: xr.DataArray | xr.Dataset, path: str | os.PathLike, *,
                  cog: bool = False) -> list[Path]:
    """Write a forms DataArray (or any output) or a Dataset of outputs as GeoTIFF(s).

    ``cog=True`` makes Cloud-Optimized GeoTIFFs (written tiled first, in parallel for
    dask-backed data, then converted with GDAL's COG driver, with nearest-neighbour
    overviews). Returns the paths written, in the order of the outputs; file names
    follow :func:`output_paths`. Raises InputError when a file cannot be written.
    """
    targets = output_paths(obj, path)
    folder = Path(path).parent
    if not folder.is_dir():
        raise in_file(path, f"folder {folder} does not exist")
    if Path(path).is_dir():
        raise InputError(f"{path}: is a directory; give a .tif file name")
    arrays = {targets_name: (obj if isinstance(obj, xr.DataArray) else obj[targets_name])
              for targets_name in targets}
    for name, da in arrays.items():
        if "x" not in da.dims or "y" not in da.dims:
            raise ParameterError(f"write_geotiff: {name} must have dims (y, x), got {da.dims}")
    if isinstance(obj, xr.DataArray):  # an unnamed DataArray is encoded by its dtype
        (name, _), = targets.items()
        return _write_all({name: (obj, None if obj.name is None else name)}, targets, cog=cog)
    return _write_all({n: (arrays[n], n) for n in targets}, targets, cog=cog)
