"""Cell sizes in metres on any CRS: one answer for the whole package.

Conventions (the same wherever a cell size in metres is needed):

* **Geographic** (lat-lon) grids: the ground size of one cell at the grid's centre
  latitude on the CRS's own ellipsoid (WGS 84 for EPSG:4326), from the local radii of
  curvature — meridional ``M`` for north–south, prime vertical ``N cos φ`` for east–west.
  Exact for an infinitesimal cell; for a 3" SRTM cell it agrees with the geodesic length to
  well under 1 mm.  (GRASS's own distances on lat-lon grids are a different job:
  :mod:`ptrmgeo.geomorphon.grid` reproduces them literally.)
* **Projected** grids: map units times the CRS's metres per unit; where the projection's
  scale at the centre is off by more than 1 % (e.g. Web Mercator away from the equator)
  the true ground size instead, map size divided by the local meridional and parallel
  scale factors.
* **No CRS**: map units are taken as metres; a DataArray without a grid at all gets 1 m.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:
    import xarray as xr

#: scale error of a projection above which its map units are not taken as ground metres
SCALE_TOLERANCE = 0.01


class CellSize(NamedTuple):
    """Size of one cell in metres on the ground (both positive)."""

    x: float  #: east–west, metres
    y: float  #: north–south, metres


def pyproj_crs(crs: Any):
    """``crs`` (a pyproj or rasterio CRS, or anything pyproj reads) as a pyproj CRS."""
    from pyproj import CRS

    if isinstance(crs, CRS):
        return crs
    return CRS.from_user_input(crs.to_wkt() if hasattr(crs, "to_wkt") else crs)


def _centre(dem: xr.DataArray) -> tuple[float, float]:
    x, y = dem["x"].values, dem["y"].values
    return float(x[len(x) // 2]), float(y[len(y) // 2])


def centre_lonlat(dem: xr.DataArray, crs: Any = None) -> tuple[float, float]:
    """(lon, lat) in degrees of ``dem``'s centre cell (``crs``: default the DEM's own).

    Examples
    --------
    >>> import ptrmgeo
    >>> dem = ptrmgeo.open_dem("catalogs/dems/srtm30m_bigtujunga_utm11.tif")
    >>> [round(v, 3) for v in centre_lonlat(dem)]
    [-118.149, 34.32]
    """
    crs = dem.rio.crs if crs is None else crs
    x, y = _centre(dem)
    pcrs = pyproj_crs(crs)
    if pcrs.is_geographic:
        return x, y
    from pyproj import Transformer

    lon, lat = Transformer.from_crs(pcrs, "EPSG:4326", always_xy=True).transform(x, y)
    return float(lon), float(lat)


def centred_aeqd(lon: float, lat: float) -> str:
    """PROJ string of the azimuthal equidistant projection centred on (lon, lat) degrees
    on WGS 84, metres: the projection the in-memory path, the map and its zones choose
    where a DEM's own is geographic or not true to scale (centre to 1e-6 degree).

    >>> centred_aeqd(7.25, 46.5)
    '+proj=aeqd +lat_0=46.500000 +lon_0=7.250000 +datum=WGS84 +units=m +no_defs'
    """
    return f"+proj=aeqd +lat_0={lat:.6f} +lon_0={lon:.6f} +datum=WGS84 +units=m +no_defs"


def metres_per_degree(lat: float, *, a: float = 6_378_137.0,
                      inverse_flattening: float = 298.257223563) -> CellSize:
    """Metres per degree of longitude (x) and latitude (y) at ``lat`` on an ellipsoid.

    Defaults: WGS 84.  ``inverse_flattening=0`` means a sphere of radius ``a``.

    Examples
    --------
    >>> m = metres_per_degree(0.0)
    >>> round(m.x, 1), round(m.y, 1)
    (111319.5, 110574.3)
    >>> round(metres_per_degree(45.0).y, 1)
    111131.8
    """
    f = 1.0 / inverse_flattening if inverse_flattening else 0.0
    e2 = f * (2.0 - f)
    phi = math.radians(lat)
    w = math.sqrt(1.0 - e2 * math.sin(phi) ** 2)
    rad = math.pi / 180.0
    return CellSize(x=rad * a / w * math.cos(phi), y=rad * a * (1.0 - e2) / w**3)


def scale_factors(crs: Any, lon: float, lat: float) -> tuple[float, float] | None:
    """(parallel, meridional) scale of a projected ``crs`` at (lon, lat); None if unknown."""
    from pyproj import Proj

    try:
        f = Proj(pyproj_crs(crs)).get_factors(lon, lat)
    except Exception:  # noqa: BLE001 - projections pyproj cannot evaluate
        return None
    if not (math.isfinite(f.parallel_scale) and math.isfinite(f.meridional_scale)):
        return None
    return float(f.parallel_scale), float(f.meridional_scale)


def scale_error(crs: Any, lon: float, lat: float) -> float:
    """Largest relative departure from true scale of projected ``crs`` at (lon, lat).

    ``inf`` where pyproj cannot evaluate the projection there (taken as distorted).

    Examples
    --------
    >>> round(scale_error("EPSG:3857", 0.0, 60.0), 3)
    1.0
    >>> scale_error("EPSG:32611", -117.0, 34.0) < 0.001
    True
    """
    scale = scale_factors(crs, lon, lat)
    return math.inf if scale is None else max(abs(scale[0] - 1.0), abs(scale[1] - 1.0))


def cell_size_m(dem: xr.DataArray) -> CellSize:
    """Ground size of one cell of ``dem`` in metres at its centre (see the module docstring).

    Parameters
    ----------
    dem : xarray.DataArray
        A raster with ``x``/``y`` coordinates and, usually, a CRS (rioxarray).

    Returns
    -------
    CellSize
        ``(x, y)``: east–west and north–south metres per cell.

    Examples
    --------
    >>> import ptrmgeo
    >>> utm = ptrmgeo.open_dem("catalogs/dems/srtm30m_bigtujunga_utm11.tif")
    >>> cell_size_m(utm)
    CellSize(x=30.0, y=30.0)
    >>> ll = ptrmgeo.open_dem("catalogs/dems/srtm3_N27E088_kangchenjunga.tif")
    >>> [round(v, 2) for v in cell_size_m(ll)]
    [82.34, 92.34]
    """
    try:
        res_x, res_y = (abs(float(r)) for r in dem.rio.resolution())
        crs = dem.rio.crs
    except Exception:  # noqa: BLE001 - no grid at all (no x/y coordinates): unit cells
        return CellSize(1.0, 1.0)
    if crs is None:
        return CellSize(res_x, res_y)
    pcrs = pyproj_crs(crs)
    if pcrs.is_geographic:
        ell = pcrs.ellipsoid
        _, lat = _centre(dem)
        m = metres_per_degree(lat, a=ell.semi_major_metre,
                              inverse_flattening=ell.inverse_flattening)
        return CellSize(res_x * m.x, res_y * m.y)
    unit = pcrs.axis_info[0].unit_conversion_factor if pcrs.axis_info else 1.0
    dx, dy = res_x * unit, res_y * unit
    lon, lat = centre_lonlat(dem, pcrs)
    scale = scale_factors(pcrs, lon, lat)
    if scale is None or max(abs(scale[0] - 1.0), abs(scale[1] - 1.0)) <= SCALE_TOLERANCE:
        return CellSize(dx, dy)
    return CellSize(dx / scale[0], dy / scale[1])
