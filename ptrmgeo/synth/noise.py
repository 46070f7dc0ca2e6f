"""Gradient-noise terrains: Perlin fBm (SP) and ridged multifractal (SR).

Random inputs are drawn here in numpy (see :mod:`ptrmgeo.synth.rng`); the kernels in
:mod:`ptrmgeo.synth.noise_kernels` only do arithmetic.  Results are unscaled float64
arrays; :func:`ptrmgeo.synth.api.synth` maps them onto the requested relief.
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.synth import noise_kernels
from ptrmgeo.synth.rng import generator

_STREAM_NOISE = 1  # SeedSequence key of the noise-lattice stream


def _lattices(seed: int, octaves: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-octave permutation tables int64[oct, 512], gradients float64[oct, 256, 2], offsets."""
    rng = generator(seed, _STREAM_NOISE)
    perms = np.empty((octaves, 512), dtype=np.int64)
    for o in range(octaves):
        p = rng.permutation(256).astype(np.int64)
        perms[o] = np.concatenate([p, p])
    angles = rng.uniform(0.0, 2.0 * np.pi, size=(octaves, 256))
    grads = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    offsets = rng.uniform(0.0, 256.0, size=(octaves, 2))
    return perms, np.ascontiguousarray(grads), offsets


def perlin_fbm(
    shape: tuple[int, int],
    cell: float,
    seed: int,
    *,
    wavelength: float,
    octaves: int,
    persistence: float,
    lacunarity: float,
) -> np.ndarray:
    """Perlin gradient noise summed over ``octaves``; first-octave ``wavelength`` in metres."""
    perms, grads, offsets = _lattices(seed, octaves)
    return noise_kernels.fbm_perlin(
        shape[0], shape[1], cell / wavelength, lacunarity, persistence, perms, grads, offsets
    )


def ridged_multifractal(
    shape: tuple[int, int],
    cell: float,
    seed: int,
    *,
    wavelength: float,
    octaves: int,
    lacunarity: float,
    h: float,
    offset: float,
    gain: float,
) -> np.ndarray:
    """Musgrave ridged multifractal of Perlin noise; first-octave ``wavelength`` in metres."""
    perms, grads, offsets = _lattices(seed, octaves)
    return noise_kernels.ridged_perlin(
        shape[0], shape[1], cell / wavelength, lacunarity, h, offset, gain, perms, grads, offsets
    )
