"""Drainage organisation of a DEM on its own grid: closed depressions, concavity, Hack's law.

D8 flow routing (steepest descent to one of the 8 neighbours) with fastscapelib's flow
graph.  Border cells and NaN cells (sea, nodata) are base level: water leaving the land
there is gone.  Three numbers tell a drainage-organised (fluvial) surface from noise:

- **closed-depression share**: share of land cells raised by more than ``fill_tol`` (0.5 m)
  when every closed depression is filled to its spill point.  Real tiles
  at 200 m: 0.005–0.11 (fluvial ones 0.01–0.04); noise terrains 0.2–0.4.
- **concavity θ**: least-squares slope of log S against log A, S ~ A^-θ, over land cells
  draining more than ``min_area`` (2 km²); S is the drop to the D8 receiver over its
  distance on the depression-routed graph (cells with S ≤ 0 left out), A the drainage area.
  Real tiles: 0.15–0.50 (fluvial 0.26–0.50).
- **Hack exponent h**: least-squares slope of log L against log A over the same cells, L
  the length of the longest flow path upstream of a cell (the main stream) — Hack's law
  L ~ A^h, h ≈ 0.5–0.6 in real river networks.

Example
-------
>>> import ptrmgeo
>>> from ptrmgeo.synth.drainage import drainage_metrics
>>> m = drainage_metrics(ptrmgeo.synth("SF", size=128, seed=1).values, 200.0)
>>> m.closed_depression_share < 0.06 and 0.25 < m.concavity < 0.7
True
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numba
import numpy as np

from ptrmgeo.errors import InputError

#: cells raised by more than this (m) when depressions are filled lie in a closed depression
FILL_TOL_M = 0.5
#: smallest drainage area (m²) of the cells in the slope–area and Hack regressions
MIN_AREA_M2 = 2.0e6
#: NaN cells are given this height below the lowest land cell (m) for routing
_SEA_DROP = 1000.0


@dataclass(frozen=True)
class DrainageMetrics:
    """Drainage statistics of one DEM (see the module docstring for definitions)."""

    closed_depression_share: float  #: share of land cells in closed depressions
    concavity: float  #: θ of S ~ A^-θ (NaN with fewer than 30 channel cells)
    hack_exponent: float  #: h of L ~ A^h (NaN with fewer than 30 channel cells)
    channel_cells: int  #: land cells draining more than min_area with S > 0
    land_cells: int

    def as_dict(self) -> dict:
        """The metrics as a plain dict (for tables and JSON)."""
        return asdict(self)


def _graph(shape: tuple[int, int], sea: np.ndarray, cell: float):
    import fastscapelib as fs

    status = {}
    if sea.any():
        # NaN cells next to land are outlets (fixed value); the rest never receive flow
        from scipy import ndimage

        ring = sea & ndimage.binary_dilation(~sea, structure=np.ones((3, 3), bool))
        status = {(int(i), int(j)): fs.NodeStatus.FIXED_VALUE for i, j in np.argwhere(ring)}
    grid = fs.RasterGrid(list(shape), [cell, cell], fs.NodeStatus.FIXED_VALUE, status)
    # fastscapelib's MST sink resolver routes across closed depressions and returns the
    # heights with every depression filled to its spill point: the same surface as its
    # priority-flood resolver (to 1e-11 m), so one graph gives the filled surface and the
    # routes.  The caller keeps the grid alive as long as the graph (it does not own it).
    return grid, fs.FlowGraph(grid, [fs.SingleFlowRouter(), fs.MSTSinkResolver()])


def _routable(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=np.float64)
    land = np.isfinite(z)
    if not land.any():
        raise InputError("drainage metrics: the DEM has no valid (land) cell")
    out = z.copy()
    out[~land] = float(z[land].min()) - _SEA_DROP
    return out, land


@dataclass(frozen=True)
class Routes:
    """D8 routes of a DEM (flattened, row-major), from one fastscapelib flow graph."""

    heights: np.ndarray  #: routable heights (m; NaN cells lowered to base level)
    filled: np.ndarray  #: heights with every closed depression filled to its spill point
    land: np.ndarray  #: finite cells of the input
    area: np.ndarray  #: drainage area (m²)
    receivers: np.ndarray  #: index of each node's receiver (itself at outlets)
    distance: np.ndarray  #: distance to the receiver (m)
    bottomup: np.ndarray  #: node indices, receivers before their donors

    def closed_depression_share(self, fill_tol: float = FILL_TOL_M) -> float:
        """Share of land cells raised by more than ``fill_tol`` m by the filling."""
        return float(((self.filled - self.heights) > fill_tol)[self.land].mean())


def route(z: np.ndarray, cell: float) -> Routes:
    """Route heights ``z`` (m; NaN = sea / nodata, base level) on square cells of ``cell`` m:
    single-flow (D8) routing across closed depressions (module docstring)."""
    zr, land = _routable(z)
    grid, fg = _graph(zr.shape, ~land, cell)
    filled = np.asarray(fg.update_routes(zr), dtype=np.float64).ravel()
    area = np.asarray(fg.accumulate(1.0), dtype=np.float64).ravel()
    impl = fg.impl()
    out = Routes(heights=zr.ravel(), filled=filled, land=land.ravel(), area=area,
                 receivers=np.asarray(impl.receivers[:, 0], dtype=np.int64),
                 distance=np.asarray(impl.receivers_distance[:, 0], dtype=np.float64),
                 bottomup=np.asarray(impl.nodes_indices_bottomup, dtype=np.int64))
    del grid
    return out


def closed_depression_share(z: np.ndarray, cell: float, *, fill_tol: float = FILL_TOL_M) -> float:
    """Share of land (finite) cells raised by more than ``fill_tol`` m by depression filling."""
    return route(z, cell).closed_depression_share(fill_tol)


@numba.njit(cache=True, nogil=True)
def _longest_upstream(rec: np.ndarray, dist: np.ndarray, bottomup: np.ndarray) -> np.ndarray:
    """Length of the longest flow path ending at each node (0 at ridges)."""
    length = np.zeros(rec.size)
    for k in range(bottomup.size - 1, -1, -1):  # top-down: donors before receivers
        i = bottomup[k]
        r = rec[i]
        if r != i:
            cand = length[i] + dist[i]
            if cand > length[r]:
                length[r] = cand
    return length


def drainage_metrics(
    z: np.ndarray, cell: float, *, min_area: float = MIN_AREA_M2, fill_tol: float = FILL_TOL_M
) -> DrainageMetrics:
    """Closed-depression share, concavity θ and Hack exponent of heights ``z`` (m).

    Parameters
    ----------
    z : 2-D array of heights in metres (row 0 = north); NaN = sea / nodata (base level).
    cell : cell size in metres (square cells).
    min_area : smallest drainage area (m²) of the cells used in the regressions.
    fill_tol : height (m) a filled cell must rise by to count as in a closed depression.

    Returns
    -------
    DrainageMetrics
    """
    r = route(z, cell)
    share = r.closed_depression_share(fill_tol)
    rec, dist, area, land = r.receivers, r.distance, r.area, r.land
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (r.heights - r.heights[rec]) / dist
    length = _longest_upstream(rec, dist, r.bottomup)
    sel = land & (area > min_area) & (rec != np.arange(rec.size)) & (slope > 0)
    n = int(sel.sum())
    theta = hack = float("nan")
    if n >= 30:
        la = np.log(area[sel])
        theta = -float(np.polyfit(la, np.log(slope[sel]), 1)[0])
        hack = float(np.polyfit(la, np.log(length[sel]), 1)[0])
    return DrainageMetrics(share, theta, hack, n, int(land.sum()))
