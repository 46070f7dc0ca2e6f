"""Wide extents in zones: each longitude band in its own centred projection, merged.

One projection cannot keep a wide extent at true scale: a centred azimuthal equidistant
is off by about 1.5 % at 1000 km from its centre and 6 % at 2000 km, so "100 km" windows
at the edge cover ground that much larger.  Above :data:`~ptrmgeo.pipeline.grid.
SCALE_ERROR_BOUND` (2 %) :func:`map_zones` splits the extent:

1. the source columns are cut into ``n`` bands of equal longitude (``n`` given, or the
   fewest, up to :data:`MAX_ZONES`, whose own worst scale error is within the bound:
   :func:`zone_count`); each band is widened by half a window plus a margin on each
   side, so that its windows near the band's edge see the same terrain as a map of the
   whole extent would;
2. each band is mapped by :func:`~ptrmgeo.pipeline.maps.map_dem` on its own grid (its
   own centred azimuthal equidistant projection, its scale error logged and stored);
3. the merged map is a lat-lon (EPSG:4326) grid at the step spacing (in degrees at the
   extent's central latitude, :func:`ptrmgeo.geo.metres_per_degree`): each cell takes
   the value of the zone whose core band holds its longitude, at the zone map's window
   whose centre is nearest to the cell's centre (nearest neighbour on the step grid, so
   values are the zones' own, not interpolated).

``ptrmgeo map --zones N|auto`` writes each zone's map as its own store beside the output
(``OUT.zones/zoneK.zarr``, resumable like any map; the projections differ, so they are
not one grid), then the merged map to ``OUT``.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.geo import cell_size_m, centre_lonlat, centred_aeqd, metres_per_degree
from ptrmgeo.io import storage
from ptrmgeo.io.dem import open_dem
from ptrmgeo.io.zarr_store import open_result
from ptrmgeo.pipeline.grid import (
    SCALE_ERROR_BOUND,
    _lonlat_samples,
    check_extent,
    worst_scale_error,
)
from ptrmgeo.pipeline.maps import SOURCE_CHUNKS, map_dem, write_map
from ptrmgeo.ptrm.lattice import ATTR as LATTICE_ATTR
from ptrmgeo.ptrm.window import parse_length

log = logging.getLogger(__name__)

#: most zones ``zones="auto"`` uses
MAX_ZONES = 24
#: source columns added to each side of a zone beyond half a window
MARGIN_CELLS = 8


def _lon_edges(dem: xr.DataArray) -> np.ndarray:
    """Longitude of each source column's left edge and of the right edge (cols + 1)."""
    from pyproj import Transformer

    t = dem.rio.transform()
    cols = np.arange(dem.sizes["x"] + 1, dtype=np.float64)
    xs = t.c + t.a * cols
    if dem.rio.crs.is_geographic:
        return xs
    yc = t.f + t.e * dem.sizes["y"] / 2
    lon, _ = Transformer.from_crs(dem.rio.crs, "EPSG:4326", always_xy=True).transform(
        xs, np.full_like(xs, yc))
    return np.unwrap(np.asarray(lon), period=360.0)


def zone_bounds(dem: xr.DataArray, n: int) -> list[tuple[int, int]]:
    """Source column ranges (c0, c1) of ``n`` bands of equal longitude."""
    edges = _lon_edges(dem)
    cuts = np.linspace(edges[0], edges[-1], n + 1)
    idx = np.clip(np.searchsorted(edges, cuts, side="left"), 0, dem.sizes["x"])
    idx[0], idx[-1] = 0, dem.sizes["x"]
    return [(int(a), int(b)) for a, b in zip(idx[:-1], idx[1:], strict=True) if b > a]


def _zone_error(dem: xr.DataArray, c0: int, c1: int) -> float:
    part = dem.isel(x=slice(c0, c1))
    lon, lat = _lonlat_samples(part)
    return worst_scale_error(centred_aeqd(*centre_lonlat(part, part.rio.crs)), lon, lat)


def zone_count(dem: xr.DataArray, *, bound: float | None = None) -> int:
    """Fewest bands (<= :data:`MAX_ZONES`) whose centred projections each keep the worst
    scale error over their band within ``bound`` (default the grid's 2 %)."""
    bound = SCALE_ERROR_BOUND if bound is None else bound
    for n in range(1, MAX_ZONES + 1):
        errs = [_zone_error(dem, a, b) for a, b in zone_bounds(dem, n)]
        if max(errs) <= bound:
            return n
    log.warning("%s: even %d zones leave a scale error of %.1f%% (north-south extent too "
                "large for bands of longitude)", dem.attrs.get("source", "DEM"), MAX_ZONES,
                100 * max(errs))
    return MAX_ZONES


def map_zones(source: Any, *, zones: int | str = "auto", window: int | str = "100km",
              step: int | str = "10km", **kw: Any) -> tuple[list[xr.DataArray],
                                                            list[tuple[float, float]]]:
    """Lazy maps of the zones of ``source`` and the core longitude range of each.

    ``kw`` are :func:`~ptrmgeo.pipeline.maps.map_dem`'s options (``crs`` excluded: each
    zone has its own projection).  Lengths must be in metres here (``"100km"``).
    """
    if kw.get("crs") is not None:
        raise ParameterError("--zones gives each zone its own projection; it cannot go "
                             "with --crs")
    dem = source if isinstance(source, xr.DataArray) else open_dem(source,
                                                                   chunks=SOURCE_CHUNKS)
    if dem.rio.crs is None:
        raise ParameterError(f"{dem.attrs.get('source', 'DEM')}: has no CRS, so it cannot "
                             "be mapped in zones of longitude")
    check_extent(dem)
    number, unit = parse_length(window)
    if unit != "m":
        raise ParameterError(f"--zones needs the window in metres or km, got {window!r}")
    n = zone_count(dem) if zones == "auto" else int(zones)
    if n < 1:
        raise ParameterError(f"zones must be 'auto' or a positive number, got {zones!r}")
    bounds = zone_bounds(dem, n)
    pad = int(math.ceil(number / 2 / min(cell_size_m(dem)))) + MARGIN_CELLS
    edges = _lon_edges(dem)
    maps, cores = [], []
    for k, (c0, c1) in enumerate(bounds):
        part = dem.isel(x=slice(max(0, c0 - pad), min(dem.sizes["x"], c1 + pad)))
        m = map_dem(part, window=window, step=step, **kw)
        m.attrs["zone"] = k
        m.attrs["zone_lon"] = [float(edges[c0]), float(edges[c1])]
        maps.append(m)
        cores.append((float(edges[c0]), float(edges[c1])))
    log.info("%s: %d zones of longitude, worst scale errors %s", dem.attrs.get("source", "DEM"),
             len(maps), ", ".join(f"{m.attrs['scale_error_max']:.2%}" for m in maps))
    return maps, cores


def merge_zones(maps: list[xr.DataArray], cores: list[tuple[float, float]], *,
                step_m: float) -> xr.DataArray:
    """The zone maps (computed, small) on one lat-lon grid at ``step_m`` spacing: each
    cell the value of its zone's nearest window (see the module's doc)."""
    from pyproj import Transformer

    lats = []
    for m in maps:
        t = Transformer.from_crs(m.rio.crs, "EPSG:4326", always_xy=True)
        left, bottom, right, top = m.rio.bounds()
        xs, ys = np.meshgrid(np.linspace(left, right, 11), np.linspace(bottom, top, 11))
        lats.append(np.asarray(t.transform(xs, ys)[1]))
    lat0, lat1 = float(min(a.min() for a in lats)), float(max(a.max() for a in lats))
    lon0, lon1 = cores[0][0], cores[-1][1]
    per_degree = metres_per_degree((lat0 + lat1) / 2)
    dlat = step_m / per_degree.y
    dlon = step_m / max(per_degree.x, 0.05 * metres_per_degree(0.0).x)
    ny = max(1, int(math.ceil((lat1 - lat0) / dlat)))
    nx = max(1, int(math.ceil((lon1 - lon0) / dlon)))
    lon = lon0 + (np.arange(nx) + 0.5) * dlon
    lat = lat1 - (np.arange(ny) + 0.5) * dlat
    out = np.full((ny, nx), np.nan, np.float32)
    which = np.clip(np.searchsorted([c[1] for c in cores], lon, side="right"), 0,
                    len(cores) - 1)
    for k, m in enumerate(maps):
        cols = np.nonzero(which == k)[0]
        if cols.size == 0:
            continue
        glon, glat = np.meshgrid(lon[cols], lat)
        x, y = Transformer.from_crs("EPSG:4326", m.rio.crs, always_xy=True).transform(
            glon, glat)
        inv = ~m.rio.transform()
        c = np.floor(inv.a * x + inv.b * y + inv.c).astype(np.int64)
        r = np.floor(inv.d * x + inv.e * y + inv.f).astype(np.int64)
        ok = (r >= 0) & (r < m.sizes["y"]) & (c >= 0) & (c < m.sizes["x"])
        vals = np.asarray(m.values, dtype=np.float32)
        block = np.full(glon.shape, np.nan, np.float32)
        block[ok] = vals[r[ok], c[ok]]
        out[:, cols] = block
    from affine import Affine

    merged = xr.DataArray(out, dims=("y", "x"), coords={"y": lat, "x": lon}, name="ptrm")
    merged = merged.rio.write_crs("EPSG:4326").rio.write_transform(
        Affine(dlon, 0, lon0, 0, -dlat, lat1))
    first = maps[0].attrs
    merged.attrs.update({k: v for k, v in first.items()
                         if k in ("long_name", "model", "window", "step", "min_valid",
                                  "settings", "window_cells", "step_cells", LATTICE_ATTR,
                                  "warp")})
    merged.attrs["zones"] = "; ".join(
        f"zone {k}: lon {a:.4f}..{b:.4f}, {m.attrs['projection']}"
        for k, ((a, b), m) in enumerate(zip(cores, maps, strict=True)))
    merged.attrs["scale_error_max"] = float(max(m.attrs["scale_error_max"] for m in maps))
    merged.attrs["projection"] = (f"{len(maps)} zones of longitude, each in its own centred "
                                  "projection, merged on a lat-lon grid (nearest window)")
    merged.attrs["input_cells"] = int(sum(m.attrs.get("input_cells", 0) for m in maps))
    return merged


def write_zoned_map(source: Any, out: Any, *, zones: int | str, model: Any,
                    window: int | str, step: int | str, min_valid: float,
                    target_res: float | None, sea_level: float | None, keep_sea: bool,
                    warp: str, crs: Any, geomorphon: Any,
                    params: dict[str, Any], source_name: str, overwrite: bool = False,
                    progress: bool = True, client: Any = None,
                    cog: bool = False) -> tuple[xr.DataArray, dict[str, Any]]:
    """Map ``source`` in ``zones`` (:func:`map_zones`), each zone's map written to
    ``OUT.zones/zoneK.zarr`` (resumable, ``params`` plus the zone), then merged
    (:func:`merge_zones`) and written to ``out``. Returns the merged map and the summary
    of :func:`~ptrmgeo.pipeline.maps.write_map` (seconds: all zones' and the merge's)."""
    maps, cores = map_zones(source, zones=zones, model=model, window=window, step=step,
                            min_valid=min_valid, target_res=target_res, sea_level=sea_level,
                            keep_sea=keep_sea, warp=warp, crs=crs, geomorphon=geomorphon)
    done, seconds = [], 0.0
    for k, m in enumerate(maps):
        store = storage.join(f"{out}.zones", f"zone{k}.zarr")
        seconds += write_map(m, store, params={**params, "zones": str(zones), "zone": k},
                             overwrite=overwrite, progress=progress,
                             client=client)["seconds"]
        done.append(open_result(store)["ptrm"].load())
    merged = merge_zones(done, cores, step_m=parse_length(step)[0])
    merged.attrs["source"] = source_name
    info = write_map(merged, out, params={**params, "zones": str(zones)},
                     overwrite=overwrite, progress=False, client=client, cog=cog)
    info["input_cells"] = merged.attrs["input_cells"]
    info["seconds"] += seconds
    return merged, info
