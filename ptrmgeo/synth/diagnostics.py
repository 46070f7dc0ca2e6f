"""Terrain statistics that identify the generators (used by tests, benchmarks, examples).

All take plain numpy arrays of heights in metres (row 0 = north) and a cell size in m.
"""

from __future__ import annotations

import fastscapelib as fs
import numpy as np

from ptrmgeo.errors import InputError
from ptrmgeo.synth import erosion_kernels


def slope_tan(z: np.ndarray, cell: float) -> np.ndarray:
    """Steepest drop to any of the 8 neighbours per cell, as tan(angle)."""
    return erosion_kernels.max_slope(np.asarray(z, dtype=np.float64), float(cell))


def flow_accumulation(z: np.ndarray) -> np.ndarray:
    """D8 flow accumulation (cells draining through each cell, itself included); pits stop flow.

    Each cell drains to its steepest-descent neighbour of the 8 (slope = drop / distance,
    diagonal distance √2; the first of equally steep neighbours in row-major order); a cell
    with no lower neighbour, a flat or a NaN cell drains nowhere, and no flow leaves across
    the border.  fastscapelib's single-flow router on a grid whose nodes are all core nodes
    (no base level) does exactly this.

    Parameters
    ----------
    z : 2-D array of heights (any unit; row 0 = north), at least 2 × 2 cells.

    Returns
    -------
    float64 array of the shape of ``z``: number of cells (≥ 1).

    Examples
    --------
    >>> import numpy as np
    >>> flow_accumulation(np.array([[3.0, 2.0, 1.0], [3.0, 2.0, 1.0]]))[0]
    array([1., 2., 3.])
    """
    z = np.ascontiguousarray(z, dtype=np.float64)
    if z.ndim != 2 or min(z.shape) < 2:
        raise InputError(f"flow accumulation: needs a 2-D grid of at least 2 x 2 cells, "
                         f"got shape {z.shape}")
    grid = fs.RasterGrid(list(z.shape), [1.0, 1.0], fs.NodeStatus.CORE, {})
    graph = fs.FlowGraph(grid, [fs.SingleFlowRouter()])
    graph.update_routes(z)
    acc = np.array(graph.accumulate(1.0), dtype=np.float64).reshape(z.shape)
    del graph, grid  # the graph does not own the grid: drop both together
    return acc


def gini(values: np.ndarray) -> float:
    """Gini coefficient of non-negative values (0 = all equal, → 1 = concentrated)."""
    a = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = a.size
    if n == 0 or a.sum() == 0:
        return 0.0
    return float((2 * np.arange(1, n + 1) - n - 1).dot(a) / (n * a.sum()))


def radial_spectrum(z: np.ndarray, nbins: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Radially averaged power spectrum: (frequency in cycles/cell, mean power), log bins."""
    z = np.asarray(z, dtype=np.float64)
    ny, nx = z.shape
    p = np.abs(np.fft.rfft2(z - z.mean())) ** 2
    k = np.hypot(np.fft.fftfreq(ny)[:, None], np.fft.rfftfreq(nx)[None, :])
    edges = np.geomspace(1.0 / max(ny, nx), 0.5, nbins + 1)
    idx = np.digitize(k.ravel(), edges) - 1
    ok = (idx >= 0) & (idx < nbins)
    sums = np.bincount(idx[ok], weights=p.ravel()[ok], minlength=nbins)
    counts = np.bincount(idx[ok], minlength=nbins)
    keep = counts > 0
    centres = np.sqrt(edges[:-1] * edges[1:])
    return centres[keep], sums[keep] / counts[keep]


def spectral_slope(z: np.ndarray, kmin: float = 0.01, kmax: float = 0.25) -> float:
    """Exponent beta of P(k) ∝ k^-beta, log-log least squares on [kmin, kmax] cycles/cell."""
    k, p = radial_spectrum(z)
    sel = (k >= kmin) & (k <= kmax) & (p > 0)
    slope = np.polyfit(np.log(k[sel]), np.log(p[sel]), 1)[0]
    return float(-slope)
