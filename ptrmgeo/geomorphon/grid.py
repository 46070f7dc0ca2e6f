"""GRASS region arithmetic for r.geomorphon: region values, derived constants, halo depth.

Everything here reproduces what GRASS GIS 8.2.1 does before the first cell is
computed (spec ``geomorphons.md`` sections 2–3): the region header as
``r.in.gdal`` writes and reads it back, the distances that drive the lines of
sight, and from them the halo (in cells, per axis) a chunk needs so that a chunked
run sees exactly what a whole-raster run sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptrmgeo.errors import ParameterError
from ptrmgeo.geomorphon.geodesy import geodesic
from ptrmgeo.params import COMPARISONS, GeomorphonParams

#: WGS84, the ellipsoid GRASS uses for an EPSG:4326 location
WGS84_A = 6378137.0
_WGS84_RF = 1.0 / 298.257223563
WGS84_E2 = 2 * _WGS84_RF - _WGS84_RF * _WGS84_RF

PI2 = 2.0 * math.atan(1.0)  # pi/2 as GRASS writes it


# --- region header as GRASS holds it ------------------------------------------------------


def _trim_decimal(text: str) -> str:
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def _ll_format(value: float, hemispheres: str) -> str:
    """G_lat_format / G_lon_format: ``D:MM:SS.ffffff`` plus hemisphere letter."""
    h = hemispheres[0] if value < 0 else hemispheres[1]
    ll = -value if value < 0 else value
    if ll == 0.0:
        d, m, s = 0, 0, 0.0
    else:
        d = int(ll)
        m = int((ll - d) * 60)
        m = max(m, 0)
        s = ((ll - d) * 60 - m) * 60
        s = max(s, 0.0)
    ss = float("%f" % s)
    if ss >= 60:
        ss = 0.0
        m += 1
        if m >= 60:
            m = 0
            d += 1
    temp = ("0%f" % ss) if ss < 10.0 else ("%f" % ss)
    temp = _trim_decimal(temp)
    if temp not in ("00", "0"):
        return "%d:%02d:%s%s" % (d, m, temp, h)
    if m > 0:
        return "%d:%02d%s" % (d, m, h)
    if d > 0:
        return "%d%s" % (d, h)
    return "0"


def _ll_scan(text: str, hemispheres: str) -> float:
    """G_lat_scan / G_lon_scan for the strings :func:`_ll_format` writes."""
    if text == "0":
        return 0.0
    h = text[-1]
    body = text[:-1]
    parts = body.split(":")
    d = int(parts[0])
    m = int(parts[1]) if len(parts) > 1 else 0
    s = 0
    p = 0.0
    if len(parts) > 2:
        sec = parts[2]
        if "." in sec:
            whole, frac = sec.split(".")
            s = int(whole)
            f = 0.1
            for ch in frac:
                p += (ord(ch) - 48) * f
                f /= 10.0
        else:
            s = int(sec)
    result = d + (m + 0.0) / 60.0 + (s + p) / 3600.0
    if h == hemispheres[0] and result != 0.0:
        result = -result
    return result


def _quantize_projected(v: float) -> float:
    return float(_trim_decimal("%.8f" % v))


@dataclass(frozen=True)
class Region:
    """A GRASS region (cell header) for a raster: bounds and resolutions as GRASS holds them."""

    rows: int
    cols: int
    north: float
    south: float
    west: float
    east: float
    ns_res: float
    ew_res: float
    latlon: bool
    #: metres per map unit (projected); 1.0 for metre CRSs
    meters_per_unit: float = 1.0
    ellipsoid_a: float = WGS84_A
    ellipsoid_e2: float = WGS84_E2

    def northing(self, row: np.ndarray | float) -> np.ndarray | float:
        """Northing/latitude of the centre of global row(s) ``row`` (Rast_row_to_northing)."""
        return self.north - (np.asarray(row, dtype=np.float64) + 0.5) * self.ns_res

    def easting(self, col: np.ndarray | float) -> np.ndarray | float:
        """Easting/longitude of the centre of global column(s) ``col`` (Rast_col_to_easting)."""
        return self.west + (np.asarray(col, dtype=np.float64) + 0.5) * self.ew_res


def region_from_grid(
    transform: tuple[float, ...] | object,
    shape: tuple[int, int],
    *,
    latlon: bool,
    meters_per_unit: float = 1.0,
    ellipsoid: tuple[float, float] = (WGS84_A, WGS84_E2),
) -> Region:
    """The region GRASS builds from a north-up GeoTIFF (r.in.gdal + header round trip).

    ``transform`` is an affine transform (``rasterio``/``affine``) or a GDAL geotransform tuple.
    """
    if hasattr(transform, "to_gdal"):
        gt = transform.to_gdal()
    else:
        gt = tuple(transform)
    x0, dx, rx, y0, ry, dy = (float(v) for v in gt)
    if rx != 0.0 or ry != 0.0:
        raise ParameterError("rotated rasters are not supported (GRASS needs a north-up grid)")
    rows, cols = int(shape[0]), int(shape[1])
    north = y0
    south = north - rows * abs(dy)
    west = x0
    east = west + cols * dx
    if latlon:
        north = _ll_scan(_ll_format(north, "SN"), "SN")
        south = _ll_scan(_ll_format(south, "SN"), "SN")
        west = _ll_scan(_ll_format(west, "WE"), "WE")
        east = _ll_scan(_ll_format(east, "WE"), "WE")
    else:
        north, south = _quantize_projected(north), _quantize_projected(south)
        west, east = _quantize_projected(west), _quantize_projected(east)
    return Region(
        rows=rows,
        cols=cols,
        north=north,
        south=south,
        west=west,
        east=east,
        ns_res=(north - south) / rows,
        ew_res=(east - west) / cols,
        latlon=latlon,
        meters_per_unit=meters_per_unit,
        ellipsoid_a=ellipsoid[0],
        ellipsoid_e2=ellipsoid[1],
    )


# --- geodesic distance (lib/gis/geodist.c, GRASS 8.2.1 native series) ---------------------


def _rad(x: float) -> float:
    return x * math.pi / 180.0


def geodesic_distance(lon1: float, lat1: float, lon2: float, lat2: float, a: float, e2: float
                      ) -> float:
    """G_geodesic_distance of GRASS 8.2.1 (P. D. Thomas 1970 series), metres.

    The series itself is the kernel's (:func:`ptrmgeo.geomorphon.geodesy.geodesic`), so the
    search distance derived here and the ray distances in the kernel are one formula."""
    boa = math.sqrt(1.0 - e2)
    f = 1.0 - boa
    beta1 = math.atan(boa * math.tan(_rad(lat1)))
    beta2 = math.atan(boa * math.tan(_rad(lat2)))
    return float(geodesic(beta1, beta2, lon2 - lon1, a, f, f * f / 64.0))


def distance(region: Region, e1: float, n1: float, e2: float, n2: float) -> float:
    """G_distance between two points given in map coordinates, metres."""
    if region.latlon:
        return geodesic_distance(e1, n1, e2, n2, region.ellipsoid_a, region.ellipsoid_e2)
    return region.meters_per_unit * float(np.hypot(e1 - e2, n1 - n2))


# --- derived constants (main.c) ------------------------------------------------------------


@dataclass(frozen=True)
class Constants:
    """The constants r.geomorphon derives from the parameters and the region (section 3)."""

    search_cells: int
    row_radius: int  #: R, half height of the row buffer
    search_distance: float  #: S (metres for lat-lon)
    skip_cells: int
    skip_distance: float
    flat_threshold: float  #: thr, radians
    flat_distance: float  #: Fd (0 = off)
    flat_height: float  #: Fh
    ns_resolution: float
    max_resolution: float
    comparison: int  #: index into COMPARISONS
    extended: bool  #: -e requested and active (S > 10 max_resolution)
    ext_search_distance: float  #: S' for the second pass of -e


def derive_constants(
    region: Region,
    params: GeomorphonParams | None = None,
    **values: object,
) -> Constants:
    """Derive r.geomorphon's constants from its parameters and the region.

    ``params`` is a :class:`~ptrmgeo.params.GeomorphonParams` (which checks what needs no
    grid); without it the keyword ``values`` (search, skip, flat, dist, comparison, units,
    extended) build one.  Only the checks that need the grid are made here: a radius in
    metres shorter than one cell, and skip >= search once both are whole cells.
    """
    if params is None:
        params = GeomorphonParams.from_dict(values)
    elif values:
        raise TypeError("derive_constants: give params or keyword values, not both")
    search, skip, flat, dist = params.search, params.skip, params.flat, params.dist
    meters = params.units != "cells"
    comparison, extended = params.comparison, params.extended

    if region.latlon:
        ns_resolution = distance(region, 0.0, region.north, 0.0, region.north - region.ns_res)
        max_resolution = ns_resolution
    else:
        ns_resolution = region.ns_res
        max_resolution = max(region.ns_res, region.ew_res)
    search_cells = math.trunc(search / max_resolution) if meters else search
    if search_cells < 1:
        raise ParameterError(
            f"search={search} m is smaller than one cell ({max_resolution:g} m)"
        )
    row_radius = math.ceil(search / ns_resolution) if meters else search
    search_distance = float(search) if meters else ns_resolution * search_cells
    skip_cells = math.trunc(skip / max_resolution) if meters else skip
    if skip_cells >= search_cells:
        raise ParameterError(
            f"skip ({skip_cells} cells) must be smaller than search ({search_cells} cells)"
        )
    skip_distance = float(skip) if meters else ns_resolution * skip_cells
    thr = flat / (180.0 / math.pi)
    fd = float(dist) if meters else ns_resolution * dist
    fh = math.tan(thr) * fd
    if (fd > 0 and fd <= skip_distance) or fd >= search_distance:
        fd = 0.0
    ext_active = bool(extended) and search_distance > 10 * max_resolution
    s2 = search_distance / 2
    if s2 < 4 * max_resolution:
        s2 = 4 * max_resolution
    return Constants(
        search_cells=search_cells,
        row_radius=row_radius,
        search_distance=search_distance,
        skip_cells=skip_cells,
        skip_distance=skip_distance,
        flat_threshold=thr,
        flat_distance=fd,
        flat_height=fh,
        ns_resolution=ns_resolution,
        max_resolution=max_resolution,
        comparison=COMPARISONS.index(comparison),
        extended=ext_active,
        ext_search_distance=s2,
    )


def min_rows(constants: Constants) -> int:
    """Fewest raster rows GRASS accepts (2R + 2)."""
    return 2 * constants.row_radius + 2


# --- halo depth ----------------------------------------------------------------------------


def _reach(region: Region, row: int, dr: int, dc: int, s: float, limit: int) -> int:
    """Largest step j (<= limit) with distance < s from the centre of ``row`` along (dr, dc)."""
    n1 = float(region.northing(row))
    e1 = float(region.easting(0))
    j = 0
    while j < limit:
        jj = j + 1
        n2 = float(region.northing(row + jj * dr))
        e2 = float(region.easting(jj * dc))
        if distance(region, e1, n1, e2, n2) >= s:
            break
        j = jj
    return j


def halo_depth(region: Region, constants: Constants) -> tuple[int, int]:
    """Rows and columns a chunk must borrow from its neighbours (per axis), in cells.

    Rows: no ray reads further than the row window allows (2R) nor than its N-S
    reach; columns: the E-W reach, which on lat-lon grids grows with 1/cos(lat) and is
    evaluated on the rows closest to the poles.  One cell is added to both as a margin
    against rounding in the distance tests.
    """
    s = constants.search_distance
    rmax = 2 * constants.row_radius
    cmax = region.cols - 1
    if region.latlon:
        # N-S step length is shortest nearest the equator; E-W longest nearest the poles.
        lats = [0, region.rows - 1]
        north_lat, south_lat = region.north, region.south
        if north_lat > 0 > south_lat:
            lats.append(int(np.clip(round(north_lat / region.ns_res - 0.5), 0, region.rows - 1)))
        row_reach = 0
        for r in lats:
            for dr in (1, -1):
                rr = min(r, region.rows - 1 - rmax) if dr == 1 else max(r, rmax)
                rr = int(np.clip(rr, 0, region.rows - 1))
                row_reach = max(row_reach, _reach(region, rr, dr, 0, s, rmax + 1))
        col_reach = 0
        for r in (0, region.rows - 1):
            col_reach = max(col_reach, _reach(region, r, 0, 1, s, cmax + 1))
    else:
        ns = region.ns_res * region.meters_per_unit
        ew = region.ew_res * region.meters_per_unit
        row_reach = math.ceil(s / ns)
        col_reach = math.ceil(s / ew)
    depth_r = min(row_reach + 1, rmax, region.rows - 1)
    depth_c = min(col_reach + 1, cmax)
    return max(depth_r, 0), max(depth_c, 0)
