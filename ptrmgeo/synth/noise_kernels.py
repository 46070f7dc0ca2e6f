"""numba kernels for gradient (Perlin) noise: arrays in, arrays out, no RNG, no xarray.

All random inputs (permutations, gradient directions, octave offsets) are drawn in numpy
by :mod:`ptrmgeo.synth.noise` and passed in, so results depend only on those arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: 2-D Perlin noise with unit gradients lies in [-sqrt(2)/2, sqrt(2)/2]; times UNIT it spans
#: [-1, 1], the range Musgrave's multifractal definitions (offset, gain) are written for
UNIT = math.sqrt(2.0)


@numba.njit(nogil=True, cache=True)
def _fade(t: float) -> float:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@numba.njit(nogil=True, cache=True)
def perlin2(x: float, y: float, perm: np.ndarray, grad: np.ndarray) -> float:
    """2-D gradient noise at (x, y) in lattice units; ``perm`` int64[512], ``grad`` float64[256, 2].

    Range about [-0.71, 0.71]; zero at every lattice point.
    """
    xf = math.floor(x)
    yf = math.floor(y)
    xi = int(xf) & 255
    yi = int(yf) & 255
    fx = x - xf
    fy = y - yf
    u = _fade(fx)
    v = _fade(fy)
    a = perm[xi] + yi
    b = perm[xi + 1] + yi
    g00 = perm[a] & 255
    g01 = perm[a + 1] & 255
    g10 = perm[b] & 255
    g11 = perm[b + 1] & 255
    n00 = grad[g00, 0] * fx + grad[g00, 1] * fy
    n10 = grad[g10, 0] * (fx - 1.0) + grad[g10, 1] * fy
    n01 = grad[g01, 0] * fx + grad[g01, 1] * (fy - 1.0)
    n11 = grad[g11, 0] * (fx - 1.0) + grad[g11, 1] * (fy - 1.0)
    nx0 = n00 + u * (n10 - n00)
    nx1 = n01 + u * (n11 - n01)
    return nx0 + v * (nx1 - nx0)


@numba.njit(nogil=True, cache=True)
def _unit_octave(i: int, j: int, s: float, o: int, perms: np.ndarray, grads: np.ndarray,
                 offsets: np.ndarray) -> float:
    """Octave ``o`` of Perlin noise times UNIT at cell (i, j); ``s`` = lattice step."""
    return UNIT * perlin2((j + 0.5) * s + offsets[o, 0], (i + 0.5) * s + offsets[o, 1],
                          perms[o], grads[o])


@numba.njit(nogil=True, cache=True)
def fbm_perlin(
    ny: int,
    nx: int,
    step: float,
    lacunarity: float,
    persistence: float,
    perms: np.ndarray,
    grads: np.ndarray,
    offsets: np.ndarray,
) -> np.ndarray:
    """Sum of octaves of Perlin noise on an (ny, nx) grid; float64, unscaled.

    ``step`` is the lattice distance between cell centres in the first octave (cell /
    wavelength); octave i has frequency lacunarity**i and amplitude persistence**i and uses
    perms[i], grads[i], offsets[i].
    """
    out = np.zeros((ny, nx))
    noct = perms.shape[0]
    freq = 1.0
    amp = 1.0
    for o in range(noct):
        p = perms[o]
        g = grads[o]
        ox = offsets[o, 0]
        oy = offsets[o, 1]
        s = step * freq
        for i in range(ny):
            y = (i + 0.5) * s + oy
            for j in range(nx):
                out[i, j] += amp * perlin2((j + 0.5) * s + ox, y, p, g)
        freq *= lacunarity
        amp *= persistence
    return out


@numba.njit(nogil=True, cache=True)
def ridged_perlin(
    ny: int,
    nx: int,
    step: float,
    lacunarity: float,
    weights: np.ndarray,
    offset: float,
    gain: float,
    perms: np.ndarray,
    grads: np.ndarray,
    offsets: np.ndarray,
) -> np.ndarray:
    """Musgrave's ridged multifractal (Ebert et al., *Texturing & Modeling*) of Perlin noise.

    noise is Perlin noise times :data:`UNIT` (range [-1, 1], as Musgrave's ``Noise3``);
    signal = (offset - |noise|)**2, each octave weighted by the previous octave's signal
    times ``gain`` (clamped to [0, 1]) and by ``weights[o]`` (frequency**-H, computed by
    the caller).  float64, unscaled.
    """
    out = np.empty((ny, nx))
    noct = perms.shape[0]
    for i in range(ny):
        for j in range(nx):
            freq = 1.0
            result = 0.0
            weight = 1.0
            for o in range(noct):
                s = step * freq
                signal = offset - abs(_unit_octave(i, j, s, o, perms, grads, offsets))
                signal *= signal
                signal *= weight
                result += signal * weights[o]
                weight = signal * gain
                if weight > 1.0:
                    weight = 1.0
                elif weight < 0.0:
                    weight = 0.0
                freq *= lacunarity
            out[i, j] = result
    return out


@numba.njit(nogil=True, cache=True)
def hybrid_perlin(
    ny: int,
    nx: int,
    step: float,
    lacunarity: float,
    weights: np.ndarray,
    offset: float,
    perms: np.ndarray,
    grads: np.ndarray,
    offsets: np.ndarray,
) -> np.ndarray:
    """Musgrave's hybrid multifractal (Ebert et al., *Texturing & Modeling*, ch. 16).

    result = (noise_0 + offset)·w_0; weight = result; then per octave i ≥ 1:
    weight = min(weight, 1); signal = (noise_i + offset)·w_i; result += weight·signal;
    weight *= signal.  noise is Perlin noise times :data:`UNIT` ([-1, 1]); ``weights[i]``
    = lacunarity**(-i·H) from the caller.  Valleys (low signal) stay smooth, peaks get
    rough: the heterogeneity of real terrain.  float64, unscaled.
    """
    out = np.empty((ny, nx))
    noct = perms.shape[0]
    for i in range(ny):
        for j in range(nx):
            result = (_unit_octave(i, j, step, 0, perms, grads, offsets) + offset) * weights[0]
            weight = result
            freq = lacunarity
            for o in range(1, noct):
                if weight > 1.0:
                    weight = 1.0
                n = _unit_octave(i, j, step * freq, o, perms, grads, offsets)
                signal = (n + offset) * weights[o]
                result += weight * signal
                weight *= signal
                freq *= lacunarity
            out[i, j] = result
    return out
