"""Terrain statistics that identify the generators (used by tests, benchmarks, examples).

All take plain numpy arrays of heights in metres (row 0 = north) and a cell size in m.
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.synth import erosion_kernels


def slope_tan(z: np.ndarray, cell: float) -> np.ndarray:
    """Steepest drop to any of the 8 neighbours per cell, as tan(angle)."""
    return erosion_kernels.max_slope(np.asarray(z, dtype=np.float64), float(cell))


def flow_accumulation(z: np.ndarray) -> np.ndarray:
    """D8 flow accumulation (cells draining through each cell, itself included); pits stop flow."""
    z = np.asarray(z, dtype=np.float64)
    rec = erosion_kernels.d8_receivers(z)
    order = np.argsort(-z.ravel(), kind="stable")
    return erosion_kernels.accumulate(rec, order).reshape(z.shape)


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
