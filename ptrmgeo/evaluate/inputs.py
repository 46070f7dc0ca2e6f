"""Height maps as terrain-generator authors hold them: GeoTIFF (anything GDAL reads), 16-bit
PNG and ``.npy`` arrays without georeferencing.

A file that carries its own grid (a GeoTIFF with a CRS) is read with
:func:`ptrmgeo.open_dem`.  A PNG, ``.npy`` or a raster without a CRS is a bare array of
heights: it needs the cell size in metres (``cell_size``) and the height of one stored unit
in metres (``z_scale``, default 1: the values are metres); it is placed on an EPSG:3857 grid
centred on (0 m, 0 m), where the nominal cell size is the ground distance, as the synthetic
generators' output is.

Examples
--------
>>> parse_length("30m"), parse_length("0.2 km"), parse_length(90)
(30.0, 200.0, 90.0)
>>> import numpy as np, tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "h.npy"); np.save(p, np.zeros((4, 4)))
>>> load_height_map(p)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
ptrmgeo.errors.InputError: ...h.npy: a bare height map has no cell size; give it with ...
>>> load_height_map(p, cell_size=200.0).shape
(4, 4)
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.io.dem import dem_from_array, open_dem

#: file suffixes read as bare arrays (no georeferencing)
ARRAY_SUFFIXES = (".npy", ".png")
#: suffixes a folder is searched for
HEIGHT_MAP_SUFFIXES = (".tif", ".tiff", ".hgt", ".zip", ".asc", ".vrt", ".img", ".npy", ".png")

_UNITS = {"m": 1.0, "km": 1000.0, "": 1.0}


def parse_length(text: str | float | int) -> float:
    """A length in metres from ``30``, ``"30m"`` or ``"0.03km"``; ParameterError otherwise."""
    if isinstance(text, int | float) and not isinstance(text, bool):
        value = float(text)
    else:
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(m|km)?\s*", str(text))
        if not m:
            raise ParameterError(f"cell size {text!r}: expected metres, e.g. 30, 30m or 0.03km")
        try:
            value = float(m.group(1)) * _UNITS[m.group(2) or ""]
        except ValueError:
            raise ParameterError(f"cell size {text!r}: not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"cell size {text!r}: must be a positive length")
    return value


def _no_cell(path: Path) -> InputError:
    return InputError(
        f"{path}: a bare height map has no cell size; give it with --cell-size (e.g. "
        "--cell-size 30m; library: cell_size=30.0) and the height of one stored unit with "
        "--z-scale (metres per unit, default 1)")


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            if im.mode in ("RGB", "RGBA", "P", "LA", "CMYK", "YCbCr"):
                raise InputError(
                    f"{path}: PNG mode {im.mode} is a colour image, not a height map; save "
                    "heights as a 16-bit (or 8-bit) greyscale PNG")
            arr = np.asarray(im)
    except (OSError, UnidentifiedImageError, SyntaxError) as exc:
        raise InputError(f"{path}: cannot read as PNG ({exc})") from None
    return arr


def _read_npy(path: Path) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"{path}: cannot read as .npy ({exc})") from None
    return arr


def bare_array(z: np.ndarray, cell_size: float, *, z_scale: float = 1.0,
               source: str = "array") -> xr.DataArray:
    """Heights ``z × z_scale`` (m) on an EPSG:3857 grid of ``cell_size`` m centred on (0, 0)."""
    z = np.asarray(z)
    if z.ndim == 3 and z.shape[-1] == 1:
        z = z[..., 0]
    if z.ndim != 2:
        raise InputError(f"{source}: expected a 2-D height map, got shape {z.shape}")
    if z.dtype.kind not in "fiub":
        raise InputError(f"{source}: expected numbers, got dtype {z.dtype}")
    if not (math.isfinite(z_scale) and z_scale > 0):
        raise ParameterError(f"z scale {z_scale!r}: must be a positive number of metres per unit")
    heights = z.astype(np.float64) * z_scale
    ny, nx = heights.shape
    return dem_from_array(heights, transform=(-nx * cell_size / 2, ny * cell_size / 2,
                                              cell_size), crs="EPSG:3857", source=source)


def load_height_map(path: str | Path, *, cell_size: float | str | None = None,
                    z_scale: float = 1.0) -> xr.DataArray:
    """One height map as a DEM DataArray (metres, projected or lat-lon as the file says).

    GeoTIFFs and other GDAL rasters with a CRS keep their own grid (``cell_size`` is then
    ignored; ``z_scale`` still multiplies the heights).  PNG, ``.npy`` and rasters without a
    CRS need ``cell_size``.  Raises :class:`InputError` naming the file and the problem.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    cell = None if cell_size is None else parse_length(cell_size)
    if path.suffix.lower() in ARRAY_SUFFIXES:
        z = _read_png(path) if path.suffix.lower() == ".png" else _read_npy(path)
        if cell is None:
            raise _no_cell(path)
        return bare_array(z, cell, z_scale=z_scale, source=str(path))

    dem = open_dem(str(path))
    if dem.attrs.get("crs_missing") or dem.rio.crs is None:
        if cell is None:
            raise _no_cell(path)
        return bare_array(np.asarray(dem.values), cell, z_scale=z_scale, source=str(path))
    dem = dem.load()
    if z_scale != 1.0:
        attrs = dict(dem.attrs)
        dem = dem * float(z_scale)
        dem.attrs = attrs
    return dem


def expand_inputs(items: list[str | Path]) -> list[tuple[str, Path]]:
    """(set name, file) for every input: a folder gives its height-map files (sorted, not
    recursive; set = the folder's name as given, so a link names its set), a file its own
    (set = its folder's name).  A name that
    is neither is kept (its error is recorded when it is read)."""
    out: list[tuple[str, Path]] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            files = sorted(f for f in p.iterdir()
                           if f.is_file() and f.suffix.lower() in HEIGHT_MAP_SUFFIXES)
            if not files:
                raise InputError(f"{p}: no height maps ({', '.join(HEIGHT_MAP_SUFFIXES)}) "
                                 "in this folder")
            out += [(p.name or p.resolve().name, f) for f in files]
        else:
            out.append((p.parent.name or p.resolve().parent.name or "inputs", p))
    return out
