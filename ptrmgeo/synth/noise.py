"""Gradient-noise terrains: Perlin fBm (SP), ridged (SR) and hybrid (SM) multifractals.

Musgrave's definitions (F. K. Musgrave, "Procedural fractal terrains", ch. 16 of Ebert,
Musgrave, Peachey, Perlin & Worley, *Texturing & Modeling: A Procedural Approach*, 3rd ed.,
Morgan Kaufmann 2003): fBm sums octaves of noise with amplitude frequency**-H; the ridged
multifractal sums (offset − |noise|)² weighted by the previous octave (gain); the hybrid
multifractal sums (noise + offset) weighted by the running product of the previous
octaves' values, so low areas stay smooth and high areas become rough.

Random inputs are drawn here in numpy (see :mod:`ptrmgeo.synth.rng`); the kernels in
:mod:`ptrmgeo.synth.noise_kernels` only do arithmetic.  Results are unscaled float64
arrays; :func:`ptrmgeo.synth.api.synth` maps them onto the requested relief.
"""

from __future__ import annotations

import math

import numpy as np

from ptrmgeo.synth import noise_kernels
from ptrmgeo.synth.rng import generator

_STREAM_NOISE = 1  # SeedSequence key of the noise-lattice stream


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` random unit vectors, float64[n, 2], from uniform draws by rejection.

    Only IEEE-exact operations (no sin/cos, whose last bits differ between CPUs' SIMD
    code paths), so the gradients are the same bits on every machine.
    """
    out = np.empty((0, 2))
    while out.shape[0] < n:
        v = rng.uniform(-1.0, 1.0, size=(2 * n, 2))
        r2 = v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1]
        v = v[(r2 > 1e-4) & (r2 <= 1.0)]
        out = np.concatenate([out, v / np.sqrt(r2[(r2 > 1e-4) & (r2 <= 1.0)])[:, None]])
    return out[:n]


def _lattices(seed: int, octaves: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-octave permutation tables int64[oct, 512], gradients float64[oct, 256, 2], offsets."""
    rng = generator(seed, _STREAM_NOISE)
    perms = np.empty((octaves, 512), dtype=np.int64)
    grads = np.empty((octaves, 256, 2))
    for o in range(octaves):
        p = rng.permutation(256).astype(np.int64)
        perms[o] = np.concatenate([p, p])
        grads[o] = _unit_vectors(rng, 256)
    offsets = rng.uniform(0.0, 256.0, size=(octaves, 2))
    return perms, grads, offsets


def resolvable_octaves(wavelength: float, cell: float, lacunarity: float, octaves: int) -> int:
    """How many of ``octaves`` have a wavelength of at least 2 cells (at least 1).

    Finer octaves would alias (their detail is above the grid's Nyquist frequency), so the
    generators leave them out.
    """
    n = 0
    while n < octaves and wavelength / lacunarity**n >= 2.0 * cell:
        n += 1
    return max(n, 1)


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
    """Perlin gradient noise summed over ``octaves`` (those finer than 2 cells left out);
    first-octave ``wavelength`` in metres."""
    perms, grads, offsets = _lattices(seed, resolvable_octaves(wavelength, cell, lacunarity,
                                                               octaves))
    return noise_kernels.fbm_perlin(
        shape[0], shape[1], cell / wavelength, lacunarity, persistence, perms, grads, offsets
    )


def _multifractal_inputs(cell, seed, wavelength, octaves, lacunarity, h):
    """Lattices and octave weights frequency**-H of Musgrave's multifractals."""
    octaves = resolvable_octaves(wavelength, cell, lacunarity, octaves)
    perms, grads, offsets = _lattices(seed, octaves)
    weights = np.array([math.pow(lacunarity, -h * o) for o in range(octaves)])
    return perms, grads, offsets, weights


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
    """Musgrave ridged multifractal of Perlin noise (octaves finer than 2 cells left out);
    first-octave ``wavelength`` in metres."""
    perms, grads, offsets, weights = _multifractal_inputs(cell, seed, wavelength, octaves,
                                                          lacunarity, h)
    return noise_kernels.ridged_perlin(
        shape[0], shape[1], cell / wavelength, lacunarity, weights, offset, gain, perms, grads,
        offsets,
    )


def hybrid_multifractal(
    shape: tuple[int, int],
    cell: float,
    seed: int,
    *,
    wavelength: float,
    octaves: int,
    lacunarity: float,
    h: float,
    offset: float,
) -> np.ndarray:
    """Musgrave hybrid multifractal of Perlin noise (octaves finer than 2 cells left out);
    first-octave ``wavelength`` in metres."""
    perms, grads, offsets, weights = _multifractal_inputs(cell, seed, wavelength, octaves,
                                                          lacunarity, h)
    return noise_kernels.hybrid_perlin(
        shape[0], shape[1], cell / wavelength, lacunarity, weights, offset, perms, grads, offsets,
    )
