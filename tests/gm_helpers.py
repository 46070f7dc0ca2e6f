"""Helpers for the geomorphon tests: small DEM files and GRASS comparisons."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin
from rasterio.windows import Window

from ptrmgeo.io.dem import open_dem
from ptrmgeo.outputs import FLOAT_NAMES as FLOAT_OUTPUTS
from ptrmgeo.params import GeomorphonParams

__all__ = ["FLOAT_OUTPUTS", "crop", "grass_args", "mismatches", "ours", "write_dem"]


def crop(src: Path, dst: Path, col: int, row: int, width: int, height: int) -> Path:
    """Write a window of ``src`` to ``dst`` (same dtype, nodata and CRS)."""
    with rasterio.open(src) as s:
        w = Window(col, row, width, height)
        data = s.read(1, window=w)
        prof = s.profile.copy()
        prof.update(driver="GTiff", width=width, height=height, transform=s.window_transform(w),
                    compress="deflate")
        for k in ("blockxsize", "blockysize", "tiled"):
            prof.pop(k, None)
    with rasterio.open(dst, "w", **prof) as o:
        o.write(data, 1)
    return dst


def write_dem(dst: Path, values: np.ndarray, *, crs: str, x0: float, y0: float,
              dx: float, dy: float, nodata: float | None = None) -> Path:
    """A GeoTIFF from an array (north-up, cell dx by dy)."""
    values = np.asarray(values)
    prof = dict(driver="GTiff", width=values.shape[1], height=values.shape[0], count=1,
                dtype=values.dtype, crs=crs, transform=from_origin(x0, y0, dx, dy),
                nodata=nodata)
    with rasterio.open(dst, "w", **prof) as o:
        o.write(values, 1)
    return dst


def mismatches(name: str, ours: np.ndarray, ref: np.ndarray) -> int:
    """Cells where ours differs from GRASS (NULLs compared too; floats exactly)."""
    if name == "forms":
        return int((ours.astype(np.int64) != ref.astype(np.int64)).sum())
    if name in ("ternary", "positive", "negative"):
        return int((ours.astype(np.int64) != ref.astype(np.int64)).sum())
    same = (ours == ref) | (np.isnan(ours) & np.isnan(ref))
    return int((~same).sum())


def ours(path: Path, outputs: tuple[str, ...], **kw) -> dict[str, np.ndarray]:
    from ptrmgeo.geomorphon.api import geomorphons

    res = geomorphons(open_dem(path), outputs=outputs, **kw)
    if len(outputs) == 1:
        return {outputs[0]: res.values}
    return {name: res[name].values for name in outputs}


def grass_args(kw: dict) -> list[str]:
    """r.geomorphon's options for the keyword arguments ``kw`` of geomorphons()."""
    return GeomorphonParams.from_dict(kw).grass_options()
