"""Open DEMs as contract DataArrays: GeoTIFF/COG, SRTM .hgt/.hgt.zip, VRT, tile sets.

The result of :func:`open_dem` (and :func:`dem_from_array`) is a float32
``xr.DataArray`` named ``"elevation"`` with dims ``("y", "x")``, cell-centre coords
(y descending), the CRS in ``spatial_ref`` (``.rio.crs``), nodata as NaN and these attrs:

- ``source``: the path (or the VRT built for a tile set; ``"array"`` for arrays)
- ``source_dtype``: the file's data type (e.g. ``"int16"``)
- ``source_nodata``: the file's declared nodata value (absent when it declares none)
- ``crs_missing``: True when the raster has no CRS (the grid is then unitless)
- ``tiles`` / ``skipped_tiles``: for tile sets, the tiles used / those that could not be read

Only *declared* nodata becomes NaN (GDAL declares -32768 for SRTM .hgt voids), which is
exactly what GRASS ``r.in.gdal`` turns into NULL. No ``_FillValue`` or nodata encoding is
left on the result, so writing it does not re-mask valid values later.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import logging
import math
import os
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.io import storage

log = logging.getLogger(__name__)

#: file name endings treated as DEMs when a directory is given
DEM_SUFFIXES: tuple[str, ...] = (".tif", ".tiff", ".hgt", ".hgt.zip")
#: target number of cells per chunk for ``chunks="auto"`` (64 MiB of float32)
AUTO_CHUNK_CELLS: int = 1 << 24
#: SRTM .hgt sizes: bytes -> (cells per side, arc-seconds)
HGT_SIZES: dict[int, tuple[int, int]] = {3601 * 3601 * 2: (3601, 1), 1201 * 1201 * 2: (1201, 3)}
_GLOB_CHARS = set("*?[")

_CHUNKS_HELP = "chunks: expected None, 'auto', an int, (rows, cols) or {'y': rows, 'x': cols}"
Chunks = None | str | int | tuple[int, int] | dict[str, int]


class _NoData(InputError):
    """The raster holds nodata only."""


@dataclass(frozen=True)
class _Raster:
    """What one raster file says about itself (from its header)."""

    path: str  #: the user's path
    gdal_path: str  #: what GDAL opens (``/vsizip/...`` for .hgt.zip)
    shape: tuple[int, int]  #: (rows, cols)
    transform: Any  #: affine.Affine
    crs: Any  #: rasterio CRS or None
    dtype: str
    nodata: float | None
    block: tuple[int, int]  #: (rows, cols) of the storage blocks
    count: int


# --------------------------------------------------------------------------- sources


def _expand(source: Any) -> tuple[list[str], bool]:
    """Paths named by ``source`` and whether it named a set of files (dir, glob, list)."""
    if isinstance(source, (str, os.PathLike)):
        text = os.fspath(source)
        if storage.is_url(text):
            return _expand_url(text)
        if os.path.isdir(text):
            names = sorted(
                os.path.join(text, n)
                for n in os.listdir(text)
                if n.lower().endswith(DEM_SUFFIXES) and os.path.isfile(os.path.join(text, n))
            )
            if not names:
                raise in_file(text, f"directory holds no DEM files ({', '.join(DEM_SUFFIXES)})")
            return names, True
        if not os.path.exists(text) and _GLOB_CHARS & set(text):
            names = sorted(glob.glob(text))
            if not names:
                raise in_file(text, "glob pattern matches no files")
            return names, True
        return [text], False
    if isinstance(source, Sequence):
        names = [os.fspath(s) for s in source]
        if not names:
            raise InputError("open_dem: empty list of DEM paths")
        return names, True
    raise ParameterError(f"open_dem: cannot open a {type(source).__name__}; give a path or paths")


def _expand_url(url: str) -> tuple[list[str], bool]:
    """Objects named by a URL: a glob, a folder-like prefix ending in ``/``, or one object."""
    if storage.has_glob(url):
        names = storage.glob(url)
        if not names:
            raise in_file(url, "glob pattern matches no objects")
        return names, True
    if url.endswith("/"):
        names = [u for u in storage.list_keys(url) if u.lower().endswith(DEM_SUFFIXES)]
        if not names:
            raise in_file(url, f"prefix holds no DEM files ({', '.join(DEM_SUFFIXES)})")
        return names, True
    return [url], False


def _gdal_url(url: str) -> str:
    """The GDAL name of a DEM object (``/vsis3/``, ``/vsicurl/``), after checking that it
    can be read (one clear message for a missing bucket or object, or bad credentials)."""
    size = int(storage.head(url).get("size", 0))
    name = storage.gdal_name(url)
    lower = url.lower()
    if lower.endswith(".zip"):
        member = _hgt_in_zip(url, lambda: contextlib.closing(storage.open_reader(url)))
        return f"/vsizip/{name}/{member}"
    if lower.endswith(".hgt"):
        _check_hgt_size(url, size)
    return name


def _hgt_in_zip(path: str, source: Callable[[], Any]) -> str:
    """The one ``.hgt`` member of the zip at ``path`` (its size checked); ``source()`` gives a
    context manager yielding what :class:`zipfile.ZipFile` opens (the path, or a reader)."""
    try:
        with source() as fh, zipfile.ZipFile(fh) as zf:
            members = [m for m in zf.namelist() if m.lower().endswith(".hgt")]
            sizes = {m: zf.getinfo(m).file_size for m in members}
    except (zipfile.BadZipFile, OSError) as exc:
        raise in_file(path, f"not a readable zip archive ({exc})") from None
    if len(members) != 1:
        raise in_file(path, f"expected one .hgt file in the zip, found {len(members)}")
    _check_hgt_size(path, sizes[members[0]])
    return members[0]


def _gdal_path(path: str) -> str:
    """The name GDAL opens for ``path``: ``/vsizip/`` for zipped .hgt, ``/vsis3/`` or
    ``/vsicurl/`` for URLs, else the path."""
    if storage.is_url(path):
        return _gdal_url(path)
    if not os.path.exists(path):
        raise in_file(path, "file not found")
    if os.path.isdir(path):
        raise in_file(path, "is a directory, not a DEM file")
    lower = path.lower()
    if lower.endswith(".zip"):
        member = _hgt_in_zip(path, lambda: contextlib.nullcontext(path))
        return f"/vsizip/{os.path.abspath(path)}/{member}"
    if lower.endswith(".hgt"):
        _check_hgt_size(path, os.path.getsize(path))
    return path


def _check_hgt_size(path: str, nbytes: int) -> None:
    """SRTM tiles are 3601² (1″) or 1201² (3″) big-endian int16; anything else is corrupt."""
    if nbytes not in HGT_SIZES:
        raise in_file(
            path,
            f"not an SRTM .hgt tile: {nbytes} bytes matches neither 1\u2033 (3601\u00b2) "
            "nor 3\u2033 (1201\u00b2) cells",
        )


def _inspect(path: str) -> _Raster:
    """Read the header of one raster; InputError when it cannot be opened."""
    from rasterio.errors import RasterioError

    gdal_path = _gdal_path(path)
    try:
        with _open_quiet(gdal_path) as src:
            return _Raster(
                path=path,
                gdal_path=gdal_path,
                shape=(src.height, src.width),
                transform=src.transform,
                crs=src.crs,
                dtype=src.dtypes[0],
                nodata=src.nodata,
                block=tuple(src.block_shapes[0]),
                count=src.count,
            )
    except RasterioError as exc:
        if storage.is_url(path) and storage.access_problem(str(exc)):
            raise storage.storage_error(path, exc) from None
        raise in_file(path, storage.redact(
            f"unreadable or corrupt raster ({_first_line(exc)})")) from None


def _corrupt(path: str, exc: BaseException) -> InputError:
    return in_file(path, storage.redact(
        f"corrupt raster, cannot read its data ({_first_line(exc)})"))


def _first_line(exc: BaseException) -> str:
    """The most specific message in ``exc``'s cause chain (GDAL's own words)."""
    while exc.__cause__ is not None and "previous exception" in str(exc):
        exc = exc.__cause__
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _open_quiet(gdal_path: str) -> Any:
    """``rasterio.open`` without the warning for rasters that have no geotransform."""
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        return rasterio.open(gdal_path)


def _check_grid(r: _Raster) -> None:
    t = r.transform
    if t.is_identity and r.crs is None:
        raise in_file(r.path, "raster has no georeferencing (no geotransform); "
                      "assign one (e.g. gdal_edit.py -a_ullr) before use")
    if t.b != 0 or t.d != 0 or t.e >= 0 or t.a <= 0:
        raise in_file(r.path, f"only north-up rasters without rotation are supported ({t!r})")


# --------------------------------------------------------------------------- validity probes


def _windows(shape: tuple[int, int], step: tuple[int, int]):
    from rasterio.windows import Window

    for r0 in range(0, shape[0], step[0]):
        for c0 in range(0, shape[1], step[1]):
            yield Window(c0, r0, min(step[1], shape[1] - c0), min(step[0], shape[0] - r0))


def _valid(values: np.ndarray, nodata: float | None) -> np.ndarray:
    ok = ~np.isnan(values) if values.dtype.kind == "f" else np.ones(values.shape, bool)
    if nodata is not None and not math.isnan(nodata):
        ok &= values != np.asarray(nodata).astype(values.dtype)
    return ok


def _probe(r: _Raster) -> None:
    """Read a few blocks (first, centre, last) and, only if those hold no data, the rest.

    Raises InputError for a corrupt raster (a block that cannot be decoded, e.g. a
    truncated file) or one that holds nodata only. Cheap for any raster with data.
    """
    from rasterio.errors import RasterioError
    from rasterio.windows import Window

    rows, cols = r.shape
    br, bc = min(r.block[0], rows), min(r.block[1], cols)
    corners = [(0, 0), ((rows // 2) // br * br, (cols // 2) // bc * bc),
               ((rows - 1) // br * br, (cols - 1) // bc * bc)]
    try:
        with _open_quiet(r.gdal_path) as src:
            found = False
            for r0, c0 in corners:  # all of them: a truncated file fails on its last block
                win = Window(c0, r0, min(bc, cols - c0), min(br, rows - r0))
                found |= bool(_valid(src.read(1, window=win), r.nodata).any())
            if found:
                return
            step_rows = max(br, (AUTO_CHUNK_CELLS // 4 // cols) // br * br)
            for win in _windows(r.shape, (step_rows, cols)):
                if _valid(src.read(1, window=win), r.nodata).any():
                    return
    except RasterioError as exc:
        raise _corrupt(r.path, exc) from None
    raise _NoData(f"{r.path}: raster holds nodata only (no valid elevation)")


# --------------------------------------------------------------------------- chunks


def _auto_chunks(shape: tuple[int, int], block: tuple[int, int]) -> dict[str, int]:
    """Chunks that are whole multiples of the storage blocks, about AUTO_CHUNK_CELLS each."""
    rows, cols = shape
    br, bc = max(1, min(block[0], rows)), max(1, min(block[1], cols))
    if bc >= cols:  # strips: full-width chunks of whole strips
        cy = max(br, (AUTO_CHUNK_CELLS // cols) // br * br)
        return {"y": min(rows, cy), "x": cols}
    k = max(1, math.isqrt(AUTO_CHUNK_CELLS // (br * bc)))
    return {"y": min(rows, k * br), "x": min(cols, k * bc)}


def _chunk_spec(chunks: Chunks, shape: tuple[int, int], block: tuple[int, int]) -> dict[str, int]:
    if chunks == "auto":
        return _auto_chunks(shape, block)
    if isinstance(chunks, bool):
        raise ParameterError(f"{_CHUNKS_HELP}; got {chunks!r}")
    if isinstance(chunks, int):
        spec = {"y": chunks, "x": chunks}
    elif isinstance(chunks, (tuple, list)) and len(chunks) == 2:
        spec = {"y": int(chunks[0]), "x": int(chunks[1])}
    elif isinstance(chunks, dict) and set(chunks) <= {"y", "x"}:
        spec = {"y": int(chunks.get("y", -1)), "x": int(chunks.get("x", -1))}
    else:
        raise ParameterError(f"{_CHUNKS_HELP}; got {chunks!r}")
    for dim, size in zip(("y", "x"), shape, strict=True):
        if spec[dim] == -1:
            spec[dim] = size
        if spec[dim] < 1:
            raise ParameterError(f"chunks: {dim} chunk size must be >= 1 or -1, got {spec[dim]}")
    return spec


# --------------------------------------------------------------------------- building the result


def _finish(raw: xr.DataArray, *, nodata: float | None, source: str, dtype: str,
            crs_missing: bool) -> xr.DataArray:
    """Band 1 of ``raw`` as a contract DEM: float32, nodata -> NaN, clean attrs/encoding."""
    if "band" in raw.dims:
        raw = raw.isel(band=0, drop=True)
    raw = raw.drop_vars([c for c in raw.coords if c not in ("y", "x", "spatial_ref")])
    values = raw.astype(np.float32)
    if nodata is not None and not math.isnan(nodata):
        values = values.where(raw != np.asarray(nodata).astype(raw.dtype))
    values = values.astype(np.float32)
    values.name = "elevation"
    values.encoding = {}
    values.attrs = {
        "source": source, "source_dtype": str(np.dtype(dtype)), "crs_missing": crs_missing,
    }
    if nodata is not None:
        values.attrs["source_nodata"] = float(nodata)
    values.attrs["units"] = "m"
    return values


def _read_all(r: _Raster) -> np.ndarray:
    """Decode band 1 completely (numpy path): InputError if corrupt or nodata only."""
    from rasterio.errors import RasterioError

    try:
        with _open_quiet(r.gdal_path) as src:
            values = src.read(1)
    except RasterioError as exc:
        raise _corrupt(r.path, exc) from None
    if not _valid(values, r.nodata).any():
        raise _NoData(f"{r.path}: raster holds nodata only (no valid elevation)")
    return values


def _open_one(r: _Raster, chunks: Chunks) -> xr.DataArray:
    """One raster file: numpy-backed when ``chunks`` is None, else dask-backed and lazy."""
    import rioxarray
    from rasterio.errors import RasterioError

    if r.count > 1:
        msg = f"{r.path}: has {r.count} bands; using band 1"
        log.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=3)
    values = None
    if chunks is not None:
        _probe(r)  # corrupt / nodata-only files fail here, before any grid complaint
    else:
        values = _read_all(r)
    _check_grid(r)
    try:
        if values is not None:  # rioxarray for the coords (no read), our band 1 as data
            lazy = rioxarray.open_rasterio(r.gdal_path, masked=False, cache=False)
            raw = lazy.isel(band=0, drop=True).copy(data=values)
            lazy.close()
        else:
            spec = _chunk_spec(chunks, r.shape, r.block)
            raw = rioxarray.open_rasterio(
                r.gdal_path, masked=False, chunks={"band": 1, **spec}, lock=False, cache=False
            )
    except RasterioError as exc:
        raise _corrupt(r.path, exc) from None
    if r.crs is None:
        log.info("%s: raster has no CRS; its grid is used as is (attrs crs_missing=True)", r.path)
    return _finish(raw, nodata=r.nodata, source=r.path, dtype=r.dtype, crs_missing=r.crs is None)


def _same_crs(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a == b


def _vrt_xml(tiles: list[_Raster]) -> tuple[str, tuple[int, int], Any]:
    """A Float32 VRT mosaic of ``tiles`` (same CRS, resolution and grid), gaps = NaN."""
    from affine import Affine

    ref = tiles[0]
    a, e = ref.transform.a, ref.transform.e
    x0 = min(t.transform.c for t in tiles)
    y0 = max(t.transform.f for t in tiles)
    x1 = max(t.transform.c + t.shape[1] * a for t in tiles)
    y1 = min(t.transform.f + t.shape[0] * e for t in tiles)
    width, height = round((x1 - x0) / a), round((y1 - y0) / e)
    srs = f"<SRS>{escape(ref.crs.to_wkt())}</SRS>" if ref.crs is not None else ""
    parts = [
        f'<VRTDataset rasterXSize="{width}" rasterYSize="{height}">',
        srs,
        f"<GeoTransform>{x0!r}, {a!r}, 0.0, {y0!r}, 0.0, {e!r}</GeoTransform>",
        '<VRTRasterBand dataType="Float32" band="1">',
        "<NoDataValue>nan</NoDataValue>",
    ]
    for t in tiles:
        col, row = round((t.transform.c - x0) / a), round((t.transform.f - y0) / e)
        rows, cols = t.shape
        nodata = "" if t.nodata is None else f"<NODATA>{t.nodata!r}</NODATA>"
        parts.append(
            "<ComplexSource>"
            f'<SourceFilename relativeToVRT="0">{escape(_absolute(t.gdal_path))}'
            "</SourceFilename><SourceBand>1</SourceBand>"
            f'<SrcRect xOff="0" yOff="0" xSize="{cols}" ySize="{rows}"/>'
            f'<DstRect xOff="{col}" yOff="{row}" xSize="{cols}" ySize="{rows}"/>'
            f"{nodata}</ComplexSource>"
        )
    parts.append("</VRTRasterBand></VRTDataset>")
    return "\n".join(p for p in parts if p), (height, width), Affine(a, 0, x0, 0, e, y0)


def _absolute(gdal_path: str) -> str:
    """An absolute GDAL name (``/vsizip/`` names already are; normpath would break them)."""
    return gdal_path if gdal_path.startswith("/vsi") else os.path.abspath(gdal_path)


def _cache_dir() -> Path:
    base = os.environ.get("PTRMGEO_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "ptrmgeo"
    )
    path = Path(base) / "vrt"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home: fall back to the temp folder
        path = Path(tempfile.gettempdir()) / f"ptrmgeo-{os.getuid()}" / "vrt"
        path.mkdir(parents=True, exist_ok=True)
    return path


def _check_compatible(ref: _Raster, t: _Raster) -> None:
    if not _same_crs(ref.crs, t.crs):
        raise in_file(t.path, f"CRS {t.crs} differs from {ref.crs} of {ref.path}; "
                      "all tiles must share one CRS")
    ra, re_ = ref.transform.a, ref.transform.e
    if not (math.isclose(t.transform.a, ra, rel_tol=1e-9) and
            math.isclose(t.transform.e, re_, rel_tol=1e-9)):
        raise in_file(t.path, f"resolution {t.transform.a!r} x {-t.transform.e!r} differs from "
                      f"{ra!r} x {-re_!r} of {ref.path}; all tiles must share one resolution")
    for off, res in ((t.transform.c - ref.transform.c, ra), (t.transform.f - ref.transform.f, re_)):
        cells = off / res
        if abs(cells - round(cells)) > 1e-6:
            raise in_file(t.path, f"grid is offset by {cells % 1:.6f} cells from the grid of "
                          f"{ref.path}; tiles must be aligned to one grid")


def _check_tile(path: str) -> tuple[_Raster | None, bool, InputError | None]:
    """(header, holds nodata only, problem) of one tile; header None when unreadable."""
    try:
        r = _inspect(path)
        _probe(r)
    except _NoData:
        return r, True, None
    except InputError as exc:
        return None, False, exc
    return r, False, None


def _open_mosaic(paths: list[str], chunks: Chunks, source: str) -> xr.DataArray:
    """Several tiles as one lazy dask-backed mosaic through a VRT in the cache folder."""
    import rioxarray

    tiles: list[_Raster] = []
    skipped: list[str] = []
    n_void = 0
    with ThreadPoolExecutor(max_workers=min(8, len(paths))) as pool:  # GDAL frees the GIL
        checked = list(pool.map(_check_tile, paths))
    for p, (r, void, problem) in zip(paths, checked, strict=True):
        if r is None:
            log.warning("skipping tile %s", problem)
            skipped.append(p)
            continue
        if void:
            log.info("%s: tile holds nodata only", p)  # legitimate inside a mosaic
            n_void += 1
        _check_grid(r)
        if tiles:
            _check_compatible(tiles[0], r)
        if r.count > 1:
            msg = f"{r.path}: has {r.count} bands; using band 1"
            log.warning(msg)
            warnings.warn(msg, UserWarning, stacklevel=3)
        tiles.append(r)
    if not tiles:
        raise in_file(source, f"none of the {len(paths)} tiles could be read")
    if len(tiles) == 1:  # one readable tile (others skipped): that file, still lazy
        out = _open_one(tiles[0], chunks or "auto")
        out.attrs.update(tiles=[tiles[0].path], skipped_tiles=skipped, mosaic_of=source)
        return out
    xml, shape, _ = _vrt_xml(tiles)
    digest = hashlib.sha256(xml.encode()).hexdigest()[:20]
    vrt = _cache_dir() / f"mosaic-{digest}.vrt"
    if not vrt.exists():  # content-addressed: an existing file is this very mosaic
        tmp = vrt.with_suffix(f".tmp{os.getpid()}")
        try:
            tmp.write_text(xml)
            os.replace(tmp, vrt)
        except OSError as exc:
            raise in_file(vrt, f"cannot write the mosaic VRT ({exc}); set PTRMGEO_CACHE") from None
    spec = _chunk_spec(chunks or "auto", shape, tiles[0].block)
    raw = rioxarray.open_rasterio(vrt, masked=False, chunks={"band": 1, **spec}, lock=False,
                                  cache=False)
    if n_void == len(tiles):
        raise in_file(source, "all tiles hold nodata only (no valid elevation)")
    out = _finish(raw, nodata=None, source=str(vrt), dtype=_common_dtype(tiles),
                  crs_missing=tiles[0].crs is None)
    nodatas = {t.nodata for t in tiles if t.nodata is not None}
    if len(nodatas) == 1:
        out.attrs["source_nodata"] = float(nodatas.pop())
    out.attrs["tiles"] = [t.path for t in tiles]
    out.attrs["skipped_tiles"] = skipped
    out.attrs["mosaic_of"] = source
    log.info("mosaic of %d tiles (%d skipped): %d x %d cells, VRT %s",
             len(tiles), len(skipped), shape[0], shape[1], vrt)
    return out


def _common_dtype(tiles: list[_Raster]) -> str:
    return str(np.result_type(*[np.dtype(t.dtype) for t in tiles]))


# --------------------------------------------------------------------------- public API


def open_dem(source: Any, *, chunks: Chunks = None) -> xr.DataArray:
    """Open a DEM (file, VRT, directory, glob or list of tiles) as a contract DataArray.

    Parameters
    ----------
    source : str, path or list of them
        A GeoTIFF/COG, SRTM ``.hgt``/``.hgt.zip``, VRT or any raster GDAL reads; a
        directory, a glob or a list of tiles for a mosaic.  A directory, glob or list
        naming just one file opens that file like its path.
    chunks : None, "auto", int, (rows, cols) or {"y": rows, "x": cols}
        None (one file: numpy-backed, read now), ``"auto"`` (dask chunks that are whole
        multiples of the file's storage blocks, ~64 MiB of float32 each), or cells per
        chunk (-1 = whole axis).  Several tiles always give a lazy dask-backed mosaic
        (``"auto"`` when ``chunks`` is None) read through a VRT written to
        ``$PTRMGEO_CACHE/vrt`` (default ``~/.cache/ptrmgeo/vrt``); SRTM's shared edge
        rows/columns are read once and gaps between tiles are NaN.

    Returns
    -------
    xarray.DataArray
        float32 elevations in metres on ``(y, x)`` with the file's CRS and transform
        (rioxarray); nodata cells are NaN.  ``attrs``: ``source``, ``source_dtype``,
        ``source_nodata``, ``crs_missing``, ``units``; unreadable tiles of a mosaic are
        skipped with a warning and listed in ``attrs["skipped_tiles"]``.

    Raises
    ------
    InputError
        For a missing, unreadable or corrupt file, a nodata-only raster, a rotated grid,
        or tiles with differing CRS, resolution or grid alignment (the message names the
        file).

    Examples
    --------
    >>> import ptrmgeo
    >>> dem = ptrmgeo.open_dem("catalogs/dems/srtm30m_bigtujunga_utm11.tif")
    >>> dem.shape, str(dem.dtype), dem.rio.crs.to_epsg(), dem.rio.resolution()
    ((643, 1197), 'float32', 32611, (30.0, -30.0))
    >>> dem.attrs["source_dtype"], dem.attrs["source_nodata"]
    ('int16', 32767.0)

    A raw SRTM tile, lazily in dask chunks; its voids (-32768) are NaN:

    >>> hgt = ptrmgeo.open_dem("catalogs/dems/N42E001.hgt", chunks=(600, 600))
    >>> hgt.chunks
    ((600, 600, 1), (600, 600, 1))
    >>> int(hgt.isnull().sum())
    7652
    """
    paths, is_set = _expand(source)
    label = os.fspath(source) if isinstance(source, (str, os.PathLike)) else "; ".join(paths)
    if is_set and len(paths) > 1:
        return _open_mosaic(paths, chunks, label)
    return _open_one(_inspect(paths[0]), chunks)


def dem_from_array(values: Any, *, transform: Any = None, crs: Any = None,
                   nodata: float | None = None, source: str = "array") -> xr.DataArray:
    """A contract DEM from a 2-D numpy (or dask) array of elevations in metres.

    ``transform``: an ``affine.Affine`` (north-up) or ``(x0, y0, res)`` = the upper-left
    corner of the grid and the square cell size, in CRS units (default ``(0, rows, 1)``:
    unit cells with the lower-left corner at 0, 0). ``crs``: anything rasterio's CRS
    accepts (e.g. ``"EPSG:32611"``) or None (then ``attrs["crs_missing"] = True``).
    NaN cells and cells equal to ``nodata`` become NaN.
    """
    import dask.array as dsa
    import rioxarray  # noqa: F401  (registers .rio)
    from affine import Affine
    from rasterio.crs import CRS

    arr = values if isinstance(values, dsa.Array) else np.asarray(values)
    if arr.ndim != 2:
        raise ParameterError(f"dem_from_array: expected a 2-D array, got shape {arr.shape}")
    rows, cols = arr.shape
    if rows < 1 or cols < 1:
        raise ParameterError(f"dem_from_array: empty array of shape {arr.shape}")
    if arr.dtype.kind not in "fiub":
        raise ParameterError(f"dem_from_array: numeric array expected, got dtype {arr.dtype}")
    if transform is None:
        transform = (0.0, float(rows), 1.0)
    if isinstance(transform, Affine):
        t = transform
    else:
        try:
            x0, y0, res = (float(v) for v in transform)
        except (TypeError, ValueError):
            raise ParameterError(
                f"dem_from_array: transform must be an Affine or (x0, y0, res), got {transform!r}"
            ) from None
        if not res > 0:
            raise ParameterError(f"dem_from_array: cell size must be > 0, got {res}")
        t = Affine(res, 0.0, x0, 0.0, -res, y0)
    if t.b != 0 or t.d != 0 or t.a <= 0 or t.e >= 0:
        raise ParameterError(f"dem_from_array: transform must be north-up without rotation: {t!r}")
    xs = t.c + (np.arange(cols) + 0.5) * t.a
    ys = t.f + (np.arange(rows) + 0.5) * t.e
    data = arr.astype(np.float32)
    if nodata is not None and not math.isnan(nodata):
        data = dsa.where(arr == nodata, np.float32(np.nan), data) if isinstance(
            data, dsa.Array) else np.where(arr == nodata, np.float32(np.nan), data)
    da = xr.DataArray(data, dims=("y", "x"), coords={"y": ys, "x": xs}, name="elevation")
    crs_obj = CRS.from_user_input(crs) if crs is not None else None
    if crs_obj is not None:
        da = da.rio.write_crs(crs_obj)
    da = da.rio.write_transform(t)
    da.attrs = {"source": source, "source_dtype": str(arr.dtype), "crs_missing": crs_obj is None,
                "units": "m"}
    if nodata is not None:
        da.attrs["source_nodata"] = float(nodata)
    da.encoding = {}
    return da
