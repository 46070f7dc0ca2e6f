"""Spectral-synthesis fBm surfaces (SM): random phases with a power-law power spectrum.

The 2-D power spectrum is P(k) ∝ |k|^(-beta) with beta = 2 H + 2 (H the Hurst exponent,
0 < H < 1 for fractional Brownian surfaces).  Gaussian complex amplitudes are drawn in
numpy, shaped by |k|^(-beta/2) and inverse-FFT'd; the surface is periodic (tiles
seamlessly).  Optional ``max_wavelength`` flattens the spectrum below that frequency
(so the largest scales do not dominate the whole DEM).
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.synth.rng import generator

_STREAM_FBM = 2


def beta_from_hurst(h: float) -> float:
    """Spectral exponent beta of a 2-D fBm surface with Hurst exponent ``h``: 2 h + 2."""
    return 2.0 * h + 2.0


def spectral_fbm(
    shape: tuple[int, int], cell: float, seed: int, *, beta: float, max_wavelength: float | None
) -> np.ndarray:
    """fBm surface with power spectrum ∝ |k|^-beta; ``max_wavelength`` in metres or None."""
    ny, nx = shape
    rng = generator(seed, _STREAM_FBM)
    ky = np.fft.fftfreq(ny)[:, None]  # cycles per cell
    kx = np.fft.rfftfreq(nx)[None, :]
    k = np.hypot(ky, kx)
    if max_wavelength is not None:
        k = np.maximum(k, cell / max_wavelength)
    k[0, 0] = np.inf  # no mean
    amp = k ** (-beta / 2.0)
    coef = rng.standard_normal(k.shape) + 1j * rng.standard_normal(k.shape)
    return np.fft.irfft2(coef * amp, s=(ny, nx))
