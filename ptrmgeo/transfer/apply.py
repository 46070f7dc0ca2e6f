"""Translate a whole DEM with a trained CycleGAN generator and write it as a GeoTIFF.

The DEM is normalized to [-1, 1] by its own min/max (one normalization for the whole DEM,
so tiles agree), nodata cells are filled from the nearest valid cell for the network and
set back to NaN afterwards, and DEMs larger than the tile are processed as overlapping
tiles blended with feathered (linear-ramp) weights, so no seams appear at tile edges.
Heights are restored to the input's range; the output keeps the input's grid and CRS.
The model was trained at its checkpoint's cell size (``cell_m``, usually 200 m); a DEM at a
very different cell size is translated anyway, with a warning, unless ``resample`` asks to
bring it to that cell size first (the output is then on the resampled grid).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.geo import cell_size_m
from ptrmgeo.transfer.data import denormalize, load_dem, prepare_dem
from ptrmgeo.transfer.model import CycleGAN
from ptrmgeo.transfer.train import load_checkpoint, model_from_checkpoint, select_device

log = logging.getLogger(__name__)

DIRECTIONS = {
    "s2r": "synthetic -> real (G_R: real features on synthetic terrain)",
    "r2s": "real -> synthetic (G_S: synthetic features on real terrain)",
}


def _fill_nearest(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Replace masked cells by the value of the nearest unmasked cell."""
    if not mask.any():
        return values
    from scipy.ndimage import distance_transform_edt

    idx = distance_transform_edt(mask, return_distances=False, return_indices=True)
    return values[tuple(idx)]


def _starts(length: int, tile: int, step: int) -> list[int]:
    """Tile origins covering [0, length) with tiles of ``tile``; the last one ends at length."""
    if length <= tile:
        return [0]
    starts = list(range(0, length - tile, step))
    starts.append(length - tile)
    return starts


def _ramp(tile: int, overlap: int) -> np.ndarray:
    """1-D feathering weights: linear ramps over ``overlap`` cells at both ends, > 0 everywhere."""
    i = np.arange(tile, dtype=np.float64)
    return np.minimum(np.minimum(i + 1, tile - i), overlap + 1) / (overlap + 1)


def _run(generator: torch.nn.Module, tiles: list[np.ndarray], device: torch.device
         ) -> list[np.ndarray]:
    with torch.no_grad():
        x = torch.from_numpy(np.stack(tiles)[:, None]).to(device)
        return list(generator(x)[:, 0].float().cpu().numpy())


def translate_array(norm: np.ndarray, generator: torch.nn.Module, *, tile: int = 256,
                    overlap: int | None = None, batch: int = 4,
                    device: torch.device | str = "cpu") -> np.ndarray:
    """Run ``generator`` over a normalized 2-D array (no NaN) by feathered overlapping tiles.

    ``tile`` (multiple of 4) is the largest tile; a smaller array runs as one tile padded
    (mirror) to a multiple of 4.  ``overlap`` defaults to a quarter of the tile and is at
    most half of it.
    """
    if tile < 8 or tile % 4:
        raise ParameterError(f"tile must be a multiple of 4 and >= 8, got {tile}")
    device = torch.device(device)
    h, w = norm.shape
    th, tw = min(tile, -(-h // 4) * 4), min(tile, -(-w // 4) * 4)
    ph, pw = max(h, th), max(w, tw)
    arr = np.pad(norm, ((0, ph - h), (0, pw - w)), mode="symmetric") if (ph, pw) != (h, w) \
        else norm
    if overlap is not None and overlap < 0:
        raise ParameterError(f"overlap must be >= 0 cells, got {overlap}")
    ov = min(min(th, tw) // 4 if overlap is None else overlap, min(th, tw) // 2)
    weight = np.outer(_ramp(th, min(ov, th - 1)), _ramp(tw, min(ov, tw - 1)))
    acc = np.zeros((ph, pw), dtype=np.float64)
    wsum = np.zeros((ph, pw), dtype=np.float64)
    origins = [(r, c) for r in _starts(ph, th, max(1, th - ov))
               for c in _starts(pw, tw, max(1, tw - ov))]
    for k in range(0, len(origins), batch):
        chunk = origins[k:k + batch]
        tiles = [np.ascontiguousarray(arr[r:r + th, c:c + tw], dtype=np.float32)
                 for r, c in chunk]
        for (r, c), out in zip(chunk, _run(generator, tiles, device), strict=True):
            acc[r:r + th, c:c + tw] += out * weight
            wsum[r:r + th, c:c + tw] += weight
    log.debug("translated %d×%d in %d tiles of %d×%d (overlap %d)", h, w, len(origins), th, tw,
              ov)
    return (acc / wsum)[:h, :w].astype(np.float32)


def translate(dem: xr.DataArray, model: CycleGAN, direction: str, *, tile: int = 256,
              overlap: int | None = None, batch: int = 4, device: str | torch.device = "cpu",
              train_cell_m: float | None = None) -> xr.DataArray:
    """Translate a DEM (float32 DataArray, NaN nodata) in ``direction`` ("r2s" or "s2r").

    Returns a DataArray on the same grid and CRS with heights in the input's [min, max]
    and NaN where the input had nodata.
    """
    if direction not in DIRECTIONS:
        raise ParameterError(f"direction must be 'r2s' or 's2r', not {direction!r}")
    src = dem.attrs.get("source", "DEM")
    values = np.asarray(dem.values, dtype=np.float32)
    if values.ndim != 2:
        raise in_file(src, f"expected a 2-D DEM, got shape {values.shape}")
    mask = ~np.isfinite(values)
    if mask.all():
        raise in_file(src, "DEM has no valid cell")
    if min(values.shape) < 4:
        raise in_file(src, f"DEM of {values.shape[0]}×{values.shape[1]} cells is too small")
    if train_cell_m is not None:
        cx, cy = cell_size_m(dem)
        ratio = max(cx, cy) / train_cell_m
        if not 0.5 <= ratio <= 2.0:
            log.warning("%s: cell size %.0f m is far from the %.0f m the model was trained at; "
                        "resample it first (ptrmgeo transfer apply --resample)", src, max(cx, cy),
                        train_cell_m)
    lo, hi = float(values[~mask].min()), float(values[~mask].max())
    span = hi - lo
    norm = np.zeros_like(values) if span <= 0 else (values - lo) * (2.0 / span) - 1.0
    norm = _fill_nearest(norm.astype(np.float32), mask)
    generator = model.generator(direction).eval()
    out = translate_array(norm, generator, tile=tile, overlap=overlap, batch=batch,
                          device=device)
    heights = denormalize(out, lo, hi)
    heights[mask] = np.nan
    result = dem.copy(data=heights)
    result.name = "elevation"
    result.attrs = {**dem.attrs, "transfer_direction": direction,
                    "transfer_description": DIRECTIONS[direction],
                    "transfer_input_min_m": lo, "transfer_input_max_m": hi}
    return result


def translate_file(ckpt: str | Path, dem_path: str | Path, out_path: str | Path,
                   direction: str, *, device: str = "auto", tile: int | None = None,
                   overlap: int | None = None, batch: int = 4, resample: bool = False
                   ) -> tuple[xr.DataArray, xr.DataArray, dict[str, Any]]:
    """Load a checkpoint and a DEM, translate, write ``out_path`` (GeoTIFF).

    Returns (input DEM, translated DEM, checkpoint dict).  ``tile`` defaults to the larger of
    the training tile size and 256.  With ``resample`` the DEM is first brought to the
    checkpoint's training cell size (as for training), and the output is on that grid;
    the returned input DEM is then the resampled one.
    """
    dev = select_device(device)
    loaded = load_checkpoint(ckpt, map_location=dev)
    model = model_from_checkpoint(loaded, dev)
    cfg = loaded["train_config"]
    dem = load_dem(dem_path)
    dem.attrs.setdefault("source", str(dem_path))
    if resample and cfg.get("cell_m"):
        dem = prepare_dem(dem, float(cfg["cell_m"]))
        dem.attrs.setdefault("source", str(dem_path))
    tile = tile or max(int(cfg["size"]), 256)
    out = translate(dem, model, direction, tile=tile, overlap=overlap, batch=batch, device=dev,
                    train_cell_m=cfg.get("cell_m"))
    out.attrs["transfer_checkpoint"] = loaded["path"]
    write_geotiff(out, out_path)
    return dem, out, loaded


def write_geotiff(da: xr.DataArray, path: str | Path) -> Path:
    """Write a float32 DEM as a tiled, deflate-compressed GeoTIFF with NaN nodata."""
    import rioxarray  # noqa: F401

    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    attrs = {k: v for k, v in da.attrs.items() if isinstance(v, str | int | float)}
    out = da.astype("float32").rio.write_nodata(np.nan, encoded=False)
    out.attrs = {k: v for k, v in attrs.items() if k not in ("scale_factor", "add_offset",
                                                              "_FillValue")}
    h, w = out.shape
    tiled = h >= 256 and w >= 256
    kwargs = {"tiled": True, "blockxsize": 256, "blockysize": 256} if tiled else {}
    try:
        out.rio.to_raster(path, dtype="float32", compress="deflate", **kwargs)
    except Exception as exc:  # GDAL/rasterio errors
        raise InputError(f"{path}: cannot write GeoTIFF ({exc})") from None
    return path
