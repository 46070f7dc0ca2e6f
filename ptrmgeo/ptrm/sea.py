"""Sea detection: which cells of a DEM are open water at sea level, not terrain.

SRTM-class DEMs store the sea as exactly 0 m.  Counted as terrain it becomes a huge
``flat`` class and drags every realism score down (islands and coasts scored 0.04-0.21
with realism-v1 instead of 0.74-0.90 with the sea masked), so scoring masks it by
default (:func:`ptrmgeo.ptrm.prepare.prepare_dem`).  Land below sea level (Dead Sea
shore, Death Valley, polders, deltas) is terrain and must stay; voids (NaN) stay NaN.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError

#: least share of a DEM's cells a sea region must cover (0.5 %)
MIN_SEA_SHARE = 0.005
#: least share of a region's cells exactly at the sea level for the default (automatic)
#: detection to call it a water surface
FLAT_SHARE = 0.5

A = TypeVar("A", np.ndarray, xr.DataArray)


def sea_mask(
    dem: A,
    *,
    sea_level: float = 0.0,
    require_flat: bool = True,
    min_share: float = MIN_SEA_SHARE,
    flat_share: float = FLAT_SHARE,
    diagonal: bool = True,
) -> A:
    """Boolean mask of the sea in a DEM (True = sea).

    Sea is a connected region (8-neighbour; 4-neighbour with ``diagonal=False``) of cells
    at or below ``sea_level`` that

    * touches the DEM's edge (open water reaches beyond the raster),
    * covers at least ``min_share`` of the DEM's cells, and
    * with ``require_flat`` (the automatic default): has at least ``flat_share`` of its
      cells at exactly ``sea_level`` - a water surface, as SRTM stores the sea.  A basin
      of land below sea level is not flat and is kept even when it reaches the edge.
      With ``require_flat=False`` (a sea level the user gives, e.g. a topo-bathymetric
      DEM whose sea floor lies below 0) every large edge region at or below
      ``sea_level`` is sea.

    Land below sea level that is enclosed (polders, the Sacramento delta islands, Death
    Valley's floor) is never sea.  NaN cells (voids) are never sea and stay NaN.

    Parameters
    ----------
    dem : numpy.ndarray or xarray.DataArray
        2-D heights in metres at their native resolution (before resampling, so that
        sea at exactly 0 m is still exactly 0).
    sea_level : float
        Height of the water surface in metres (0 for SRTM).
    require_flat : bool
        Demand a flat water surface (see above).
    min_share : float
        Least share of all cells a sea region must cover, in [0, 1].
    flat_share : float
        Least share of a region's cells exactly at ``sea_level``, in [0, 1].
    diagonal : bool
        Cells touching at a corner are connected (8-neighbour regions); False: only cells
        sharing a side (4-neighbour), the out-of-core overview rule of
        :mod:`ptrmgeo.pipeline.sea`.

    Returns
    -------
    numpy.ndarray or xarray.DataArray
        Boolean mask of the same shape (a DataArray keeps ``dem``'s coordinates).

    Examples
    --------
    >>> import numpy as np
    >>> z = np.full((50, 50), 100.0)
    >>> z[:, :20] = 0.0            # sea along the west edge
    >>> z[30:35, 30:35] = -5.0     # an enclosed polder below sea level
    >>> m = sea_mask(z)
    >>> int(m.sum()), bool(m[32, 32])
    (1000, False)
    """
    from scipy import ndimage

    level = float(sea_level)
    if not math.isfinite(level):
        raise ParameterError(f"sea_level must be a finite number of metres, got {sea_level!r}")
    for name, v in (("min_share", min_share), ("flat_share", flat_share)):
        if not 0.0 <= float(v) <= 1.0:
            raise ParameterError(f"{name} must be within 0..1, got {v!r}")
    z = np.asarray(dem.values if isinstance(dem, xr.DataArray) else dem, dtype=np.float64)
    if z.ndim != 2:
        raise ParameterError(f"sea_mask needs a 2-D DEM, got shape {z.shape}")
    with np.errstate(invalid="ignore"):
        low = z <= level
    mask = np.zeros(z.shape, dtype=bool)
    if low.any() and z.size:
        labels, n = ndimage.label(low, structure=np.ones((3, 3), dtype=bool) if diagonal
                                  else None)
        edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        edge = edge[edge > 0]
        if edge.size:
            sizes = np.bincount(labels.ravel(), minlength=n + 1)
            keep = edge[sizes[edge] >= max(1.0, float(min_share) * z.size)]
            if require_flat and keep.size:
                at = np.bincount(labels.ravel(), weights=(z == level).ravel(), minlength=n + 1)
                keep = keep[at[keep] >= float(flat_share) * sizes[keep]]
            lut = np.zeros(n + 1, dtype=bool)
            lut[keep] = True
            mask = lut[labels]
    if isinstance(dem, xr.DataArray):
        return dem.copy(data=mask).rename("sea")
    return mask
