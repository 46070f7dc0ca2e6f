"""Edge handling of the scoring path: GRASS's NULL frame, or a DEM padded with nodata.

``r.geomorphon`` (and :func:`ptrmgeo.geomorphons`, which reproduces it cell for cell)
leaves a frame of ``skip + 1`` cells NULL around the raster and, through its row
buffer, reads fewer rows near the bottom edge.  rgeomorphon 0.4 instead pads the DEM
with NA (``terra::extend``), classifies, and crops back, so the outer ring gets a form
and the rows near the edges see all the DEM there is.  :func:`forms_with_edges` offers
both for scoring; the geomorphon engine itself is never changed (its outputs stay
GRASS's).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.geomorphon.api import geomorphons, region_of
from ptrmgeo.geomorphon.grid import derive_constants, halo_depth
from ptrmgeo.params import GeomorphonParams

#: edge conventions of :func:`forms_with_edges`
EDGES = ("grass", "pad")


def pad_width(dem: xr.DataArray,
              params: GeomorphonParams | Mapping[str, Any]) -> tuple[int, int]:
    """Rows and columns of nodata that put every edge cell out of reach of GRASS's edge
    rules: the halo a chunk of ``dem`` needs at ``params`` (the rays' reach and the row
    window), in cells.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> dem = xr.DataArray(np.zeros((40, 50), np.float32), dims=("y", "x"),
    ...                    coords={"y": 1000.0 - 10 * np.arange(40), "x": 10.0 * np.arange(50)})
    >>> pad_width(dem, {"search": 3})
    (4, 4)
    """
    gp = GeomorphonParams.of(params)
    region = region_of(dem, units=gp.units)
    return halo_depth(region, derive_constants(region, gp))


def pad_nodata(dem: xr.DataArray, rows: int, cols: int) -> xr.DataArray:
    """``dem`` with ``rows`` rows and ``cols`` columns of NaN on every side, its x/y
    coordinates continued at the same spacing (CRS kept; dask stays lazy).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> dem = xr.DataArray(np.ones((2, 3), np.float32), dims=("y", "x"),
    ...                    coords={"y": [15.0, 5.0], "x": [5.0, 15.0, 25.0]})
    >>> p = pad_nodata(dem, 1, 2)
    >>> p.shape, p["x"].values.tolist(), p["y"].values.tolist()
    ((4, 7), [-15.0, -5.0, 5.0, 15.0, 25.0, 35.0, 45.0], [25.0, 15.0, 5.0, -5.0])
    >>> int(np.isnan(p.values).sum())
    22
    """
    ydim, xdim = dem.dims[-2], dem.dims[-1]
    out = dem.astype(np.float32).pad({ydim: (rows, rows), xdim: (cols, cols)},
                                     mode="constant", constant_values=np.nan)
    for dim, n in ((ydim, rows), (xdim, cols)):
        if dim in dem.coords and dem.sizes[dim] > 1:
            v = dem[dim].values.astype(np.float64)
            step = (v[-1] - v[0]) / (v.size - 1)
            out = out.assign_coords({dim: v[0] + step * np.arange(-n, v.size + n)})
    if dem.chunks:  # the pads become the edge chunks' own cells, not chunks of their own
        grow = {ydim: rows, xdim: cols}
        out = out.chunk({dim: _grown(dem.chunksizes[dim], grow[dim])
                         for dim in (ydim, xdim)})
    crs = dem.rio.crs
    out.attrs = dict(dem.attrs)
    return out.rio.write_crs(crs) if crs is not None else out


def _grown(chunks: tuple[int, ...], n: int) -> tuple[int, ...]:
    """Chunk sizes with ``n`` cells added to the first and the last chunk."""
    if len(chunks) == 1:
        return (chunks[0] + 2 * n,)
    return (chunks[0] + n, *chunks[1:-1], chunks[-1] + n)


def forms_with_edges(dem: xr.DataArray, params: GeomorphonParams | Mapping[str, Any], *,
                     edges: str = "grass") -> xr.DataArray:
    """Forms of ``dem`` at geomorphon ``params`` (a :class:`~ptrmgeo.params.GeomorphonParams`
    or a mapping of some of its names) with an edge convention.

    ``edges="grass"``: :func:`ptrmgeo.geomorphons` as it is (identical to GRASS
    ``r.geomorphon``: a NULL frame of ``skip + 1`` cells).  ``edges="pad"``: the DEM is
    padded with nodata by :func:`pad_width` cells, classified, and cropped back, as
    rgeomorphon does: the outer ring gets a form (its rays off the DEM are absent, as
    beside any nodata) and cells near the edges keep every row of the DEM in reach.
    On lat-lon grids GRASS takes the search distance from the first row, which padding
    moves north or south by the pad: prepare lat-lon DEMs to a projection first (as
    :func:`ptrmgeo.ptrm.prepare.prepare_dem` does).

    Examples
    --------
    >>> import ptrmgeo
    >>> dem = ptrmgeo.open_dem("catalogs/dems/r_volcano_maungawhau.tif")
    >>> grass = forms_with_edges(dem, {"search": 3})
    >>> padded = forms_with_edges(dem, {"search": 3}, edges="pad")
    >>> int((grass.values == 0).sum()), int((padded.values == 0).sum())
    (292, 0)
    """
    if edges not in EDGES:
        raise ParameterError(f"edges must be one of {EDGES}, got {edges!r}")
    params = GeomorphonParams.of(params)
    if edges == "grass":
        return geomorphons(dem, params, outputs=("forms",))
    rows, cols = pad_width(dem, params)
    forms = geomorphons(pad_nodata(dem, rows, cols), params, outputs=("forms",))
    ydim, xdim = forms.dims[-2], forms.dims[-1]
    out = forms.isel({ydim: slice(rows, rows + dem.sizes[dem.dims[-2]]),
                      xdim: slice(cols, cols + dem.sizes[dem.dims[-1]])})
    out.attrs["edges"] = "pad"
    return out
