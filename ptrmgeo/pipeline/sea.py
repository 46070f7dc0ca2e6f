"""Sea on a mosaic too large for memory: connected regions found on a coarse overview.

The rule is :func:`ptrmgeo.ptrm.sea.sea_mask`'s: a cell at or below ``sea_level`` is sea
when it lies in a *large* connected region of such cells that *touches the extent's edge*;
inland depressions (the Dead Sea, a polder, a quarry) stay land.  Its settings are the
``"overview"`` :func:`ptrmgeo.ptrm.prepare.sea_rule`, not ``prepare_dem``'s ``"source"``
one, kept as the lazy map has always used them so that maps do not change: no flat water
surface is required (``require_flat=False``), regions are 4-neighbour (``diagonal=False``,
not 8) and the least region share is :data:`~ptrmgeo.ptrm.prepare.OVERVIEW_MIN_SHARE`
(0.1 %, not 0.5 %).  Out of core the connectivity is decided on an overview of at most
:data:`OVERVIEW_CELLS` cells (every k-th cell, read decimated by GDAL, or strided from a
dask array): an overview cell is *low* when its sample is at or below the level; low
regions touching the overview's edge with at least that share of the overview are sea,
grown by one overview cell so that the coast is covered.  A full resolution cell is then
sea when it is at or below the level and its overview cell is sea.  Here the grid is the
map's (200 m) grid, the overview read from it decimated.  The approximation: connections
narrower than the overview's spacing (a lagoon's outlet) are not seen, so such a water
body stays land unless it is large on its own.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ptrmgeo.ptrm.prepare import sea_rule

log = logging.getLogger(__name__)

#: most cells of the overview the connectivity is decided on
OVERVIEW_CELLS = 2**22


@dataclass(frozen=True)
class SeaOverview:
    """Which overview cells are sea, on a ``shape``-cell source grid."""

    level: float  #: cells at or below this height (m) may be sea
    mask: np.ndarray  #: bool (oy, ox): overview cells that are sea (grown by one cell)
    shape: tuple[int, int]  #: (rows, cols) of the full-resolution grid

    def apply(self, z: np.ndarray, r0: int, c0: int) -> np.ndarray:
        """``z`` (a window of the source grid starting at row ``r0``, column ``c0``) with
        its sea cells set to NaN (a copy)."""
        oy, ox = self.mask.shape
        rows = (np.arange(r0, r0 + z.shape[0]) * oy) // self.shape[0]
        cols = (np.arange(c0, c0 + z.shape[1]) * ox) // self.shape[1]
        sea = self.mask[np.ix_(np.clip(rows, 0, oy - 1), np.clip(cols, 0, ox - 1))]
        out = np.array(z, dtype=np.float32, copy=True)
        out[sea & (out <= self.level)] = np.nan
        return out

    @property
    def fraction(self) -> float:
        """Share of the overview that is sea."""
        return float(self.mask.mean())


def overview_shape(shape: tuple[int, int]) -> tuple[int, int]:
    """(rows, cols) of the overview of a ``shape`` grid: every k-th cell, <= OVERVIEW_CELLS."""
    ny, nx = shape
    k = max(1, math.ceil(math.sqrt(ny * nx / OVERVIEW_CELLS)))
    return max(1, ny // k), max(1, nx // k)


def sea_overview(z: np.ndarray, *, shape: tuple[int, int], sea_level: float = 0.0,
                 source: str = "DEM") -> SeaOverview | None:
    """The sea of a ``shape``-cell grid from its overview ``z`` (elevations, NaN = nodata;
    cell (i, j) samples the grid near row ``i * rows / oy``, column ``j * cols / ox``),
    or None when it has none.

    Examples
    --------
    >>> import numpy as np
    >>> z = np.full((40, 40), 50.0); z[:, :10] = -5.0; z[20:25, 20:25] = -3.0
    >>> sea = sea_overview(z, shape=(400, 400))
    >>> bool(sea.mask[0, 0]), bool(sea.mask[22, 22])  # the coast's water, not the pit
    (True, False)
    """
    from scipy import ndimage

    ny, nx = shape
    # the level as z's own float type compares it (sea_mask compares in float64)
    level = float(z.dtype.type(sea_level)) if z.dtype.kind == "f" else float(sea_level)
    low = sea_rule("overview", sea_level).mask(z, level=level)
    if not low.any():
        return None
    mask = ndimage.binary_dilation(low, iterations=1)
    out = SeaOverview(level=float(sea_level), mask=mask, shape=(ny, nx))
    log.info("%s: sea (<= %g m, connected to the edge) covers %.1f%% of the extent "
             "(decided on a %d x %d cell overview, rows x cols)", source, sea_level,
             100 * out.fraction, z.shape[0], z.shape[1])
    return out
