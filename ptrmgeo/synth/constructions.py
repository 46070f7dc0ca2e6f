"""Fake terrain families beyond the paper's six categories: what the realism model is
validated against when it has never seen them (``docs/realism/validation.md``).

Each family is a function ``(n, cell, seed) -> heights`` (float32 metres, ``n x n`` cells
of ``cell`` metres, row 0 = north), deterministic in ``seed``; its parameters are drawn
per seed over wide ranges, and the relief cycles through 150, 600, 1500 and 3000 m by seed
(the near-flat family excepted).  :data:`FAMILIES` names them:

``YS`` spectral synthesis
    Gaussian noise filtered to a power spectrum ``k^-beta``, beta 1.6-3.6, optionally
    stretched along a random direction.
``YC`` cellular
    Worley noise: the distance to the nearest (``F1``) or the difference of the two
    nearest (``F2 - F1``) of random feature points, 1-4 octaves, as hills or as pits.
``YW`` domain-warped noise
    spectral noise sampled at coordinates displaced by another noise field (10-60 cells).
``YD`` diamond-square
    the classic midpoint displacement with roughness 0.3-0.9.
``YG`` geometric constructions
    sums of cones, pyramids, Gaussian hills, terraced ramps and sinusoidal ridges.
``YF`` near-flat surfaces
    a plain, a gently tilted plane (0.05-1.5°) or low smooth bumps (2-30 m), each with
    white noise of 0.2-6 m: how lowlands look to a careless generator.
``YL`` landscape evolution, other set-ups
    fastscapelib runs with boundary conditions, exponents and durations unlike ``SF``: one
    or two open sides (the others looped or closed), stream-power slope exponent n 0.7-2,
    patchy random uplift, diffusion from none to strong, stopped before or at steady state.

Transforms of real DEMs (they take the heights of a prepared real DEM):

``YT`` degraded real terrain
    Gaussian smoothing (σ 2-6 cells), quantisation to 5-25 levels of its relief, added
    white noise (2-15 % of its relief) or upsampling from 4-8x coarser cells.
``YI`` inverted real terrain
    ``max - z``: ridges become valleys and peaks pits.

Example
-------
>>> z = make("YS", 128, 200.0, seed=1)
>>> z.shape, z.dtype, bool(np.isfinite(z).all())
((128, 128), dtype('float32'), True)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

#: relief (m, top minus bottom) the families cycle through by seed
RELIEFS: tuple[float, ...] = (150.0, 600.0, 1500.0, 3000.0)


def _rng(kind: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), 104729, sum(map(ord, kind))])


def _scaled(z: np.ndarray, relief: float) -> np.ndarray:
    z = np.asarray(z, dtype=np.float64)
    span = float(np.nanmax(z) - np.nanmin(z))
    z = (z - np.nanmin(z)) / (span if span > 0 else 1.0) * relief
    return (z + 200.0).astype(np.float32)


def _relief(seed: int) -> float:
    return RELIEFS[int(seed) % len(RELIEFS)]


def _spectral(rng: np.random.Generator, n: int, beta: float, stretch: float = 1.0,
              angle: float = 0.0) -> np.ndarray:
    """Gaussian noise with power spectrum ~ k^-beta (periodic, zero mean, unit sd)."""
    ky = np.fft.fftfreq(n)[:, None]
    kx = np.fft.rfftfreq(n)[None, :]
    c, s = np.cos(angle), np.sin(angle)
    ku, kv = kx * c + ky * s, -kx * s + ky * c
    k = np.sqrt((ku * stretch) ** 2 + (kv / stretch) ** 2)
    k[0, 0] = 1.0
    amp = k ** (-beta / 2.0)
    amp[0, 0] = 0.0
    amp[k < 1.0 / n] = 0.0
    spec = (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape)) * amp
    z = np.fft.irfft2(spec, s=(n, n))
    return (z - z.mean()) / (z.std() or 1.0)


def spectral(n: int, cell: float, seed: int) -> np.ndarray:
    """``YS``: spectral synthesis (module docstring)."""
    rng = _rng("YS", seed)
    beta = rng.uniform(1.6, 3.6)
    stretch = 1.0 if rng.random() < 0.5 else rng.uniform(1.5, 3.0)
    return _scaled(_spectral(rng, n, beta, stretch, rng.uniform(0, np.pi)), _relief(seed))


def cellular(n: int, cell: float, seed: int) -> np.ndarray:
    """``YC``: Worley (cellular) noise (module docstring)."""
    from scipy.spatial import cKDTree

    rng = _rng("YC", seed)
    yy, xx = np.mgrid[0:n, 0:n].astype(float)
    pts = np.c_[yy.ravel(), xx.ravel()]
    z = np.zeros(n * n)
    octaves = int(rng.integers(1, 5))
    cells = rng.uniform(8.0, 64.0)
    mode = rng.choice(["f1", "f2-f1"])
    sign = 1.0 if rng.random() < 0.5 else -1.0
    for o in range(octaves):
        m = max(4, int((n / cells) ** 2 * 4**o))
        feat = rng.uniform(0, n, (m, 2))
        d, _ = cKDTree(feat, boxsize=None).query(pts, k=2)
        v = d[:, 0] if mode == "f1" else d[:, 1] - d[:, 0]
        z += sign * v / (2.0**o)
    return _scaled(z.reshape(n, n), _relief(seed))


def warped(n: int, cell: float, seed: int) -> np.ndarray:
    """``YW``: domain-warped spectral noise (module docstring)."""
    rng = _rng("YW", seed)
    base = _spectral(rng, n, rng.uniform(2.0, 3.2))
    amp = rng.uniform(10.0, 60.0)
    wy = _spectral(rng, n, rng.uniform(2.5, 3.5)) * amp
    wx = _spectral(rng, n, rng.uniform(2.5, 3.5)) * amp
    yy, xx = np.mgrid[0:n, 0:n].astype(float)
    z = ndimage.map_coordinates(base, [yy + wy, xx + wx], order=1, mode="wrap")
    return _scaled(z, _relief(seed))


def diamond_square(n: int, cell: float, seed: int) -> np.ndarray:
    """``YD``: diamond-square midpoint displacement (module docstring)."""
    rng = _rng("YD", seed)
    h = rng.uniform(0.3, 0.9)
    size = 1
    while size < n - 1:
        size *= 2
    m = size + 1
    z = np.zeros((m, m))
    z[:: size, :: size] = rng.standard_normal((2, 2))
    step, scale = size, 1.0
    while step > 1:
        half = step // 2
        # diamond: centres of squares
        c = (z[:-step:step, :-step:step] + z[step::step, :-step:step]
             + z[:-step:step, step::step] + z[step::step, step::step]) / 4.0
        z[half::step, half::step] = c + scale * rng.standard_normal(c.shape)
        # square: edge midpoints (average of the available neighbours)
        for r0, c0 in ((0, half), (half, 0)):
            rr, cc = np.mgrid[r0:m:step, c0:m:step]
            acc = np.zeros(rr.shape)
            cnt = np.zeros(rr.shape)
            for dr, dc in ((-half, 0), (half, 0), (0, -half), (0, half)):
                r2, c2 = rr + dr, cc + dc
                ok = (r2 >= 0) & (r2 < m) & (c2 >= 0) & (c2 < m)
                acc[ok] += z[r2[ok], c2[ok]]
                cnt[ok] += 1
            z[rr, cc] = acc / cnt + scale * rng.standard_normal(rr.shape)
        step, scale = half, scale * 0.5**h
    return _scaled(z[:n, :n], _relief(seed))


def geometric(n: int, cell: float, seed: int) -> np.ndarray:
    """``YG``: sums of simple shapes (module docstring)."""
    rng = _rng("YG", seed)
    yy, xx = np.mgrid[0:n, 0:n].astype(float)
    z = np.zeros((n, n))
    for _ in range(int(rng.integers(3, 25))):
        cy, cx = rng.uniform(0, n, 2)
        r = rng.uniform(n / 20, n / 3)
        hgt = rng.uniform(0.2, 1.0) * (1 if rng.random() < 0.8 else -1)
        d = np.hypot(yy - cy, xx - cx)
        shape = rng.integers(0, 5)
        if shape == 0:  # cone
            z += hgt * np.clip(1 - d / r, 0, None)
        elif shape == 1:  # pyramid
            z += hgt * np.clip(1 - np.maximum(abs(yy - cy), abs(xx - cx)) / r, 0, None)
        elif shape == 2:  # Gaussian hill
            z += hgt * np.exp(-(d / r) ** 2)
        elif shape == 3:  # terraced ramp
            a = rng.uniform(0, 2 * np.pi)
            ramp = ((xx - cx) * np.cos(a) + (yy - cy) * np.sin(a)) / n
            z += hgt * np.floor(ramp * rng.integers(3, 12)) / 6.0
        else:  # sinusoidal ridges
            a = rng.uniform(0, 2 * np.pi)
            z += 0.3 * hgt * np.sin(((xx * np.cos(a) + yy * np.sin(a)) / r) * 2 * np.pi)
    return _scaled(z, _relief(seed))


def near_flat(n: int, cell: float, seed: int) -> np.ndarray:
    """``YF``: a plain, a tilted plane or low bumps with white noise (module docstring)."""
    rng = _rng("YF", seed)
    yy, xx = (np.mgrid[0:n, 0:n] - (n - 1) / 2.0) * cell
    variant = int(seed) % 3
    if variant == 0:
        z = np.zeros((n, n))
    elif variant == 1:
        a = rng.uniform(0, 2 * np.pi)
        z = np.tan(np.radians(rng.uniform(0.05, 1.5))) * (xx * np.cos(a) + yy * np.sin(a))
    else:
        z = rng.uniform(2.0, 30.0) * _spectral(rng, n, rng.uniform(3.0, 4.0))
    z = z + rng.uniform(0.2, 6.0) * rng.standard_normal((n, n)) + 50.0
    return z.astype(np.float32)


def landscape_evolution(n: int, cell: float, seed: int) -> np.ndarray:
    """``YL``: fastscapelib runs unlike ``SF``'s set-up (module docstring)."""
    import fastscapelib as fs

    rng = _rng("YL", seed)
    bounds = [fs.NodeStatus.FIXED_VALUE] * 4  # left, right, top, bottom
    setup = int(seed) % 3
    if setup == 0:  # one open side, the others closed
        bounds = [fs.NodeStatus.FIXED_VALUE, fs.NodeStatus.CORE, fs.NodeStatus.CORE,
                  fs.NodeStatus.CORE]
    elif setup == 1:  # two opposite open sides, looped east-west
        bounds = fs.RasterBoundaryStatus([fs.NodeStatus.LOOPED, fs.NodeStatus.LOOPED,
                                          fs.NodeStatus.FIXED_VALUE, fs.NodeStatus.FIXED_VALUE])
    if isinstance(bounds, list):
        bounds = fs.RasterBoundaryStatus(bounds)
    grid = fs.RasterGrid([n, n], [cell, cell], bounds)
    graph = fs.FlowGraph(grid, [fs.SingleFlowRouter(), fs.MSTSinkResolver()])
    k = float(np.exp(rng.uniform(np.log(1e-5), np.log(2e-4))))
    slope_exp = rng.uniform(0.7, 2.0)
    area_exp = slope_exp * rng.uniform(0.3, 0.6)
    spl = fs.SPLEroder(graph, k, area_exp, slope_exp, 1e-5)
    kd = rng.choice([0.0, rng.uniform(0.01, 0.5), rng.uniform(1.0, 5.0)])
    diffusion = fs.DiffusionADIEroder(grid, float(kd)) if kd > 0 else None
    patches = ndimage.gaussian_filter(rng.random((n, n)), rng.uniform(3, 20), mode="wrap")
    patches = (patches - patches.min()) / (np.ptp(patches) or 1.0)
    uplift = 1e-3 * (0.2 + rng.uniform(0.3, 1.0) * patches)
    z = rng.random((n, n)) * 5.0
    steps = int(rng.integers(15, 50))
    dt = rng.uniform(6e4, 3e5)
    for _ in range(steps):
        z = z + uplift * dt
        if diffusion is not None:
            z = z - diffusion.erode(z, dt)
        z = graph.update_routes(z)
        area = graph.accumulate(1.0)
        z = z - spl.erode(z, area, dt)
    del grid
    return _scaled(z, _relief(seed))


def degraded(z: np.ndarray, seed: int) -> np.ndarray:
    """``YT``: a real DEM smoothed, quantised, noised or upsampled (module docstring)."""
    rng = _rng("YT", seed)
    z = np.asarray(z, dtype=np.float64)
    valid = np.isfinite(z)
    fill = np.where(valid, z, np.nanmedian(z))
    span = float(np.nanpercentile(z, 99) - np.nanpercentile(z, 1)) or 1.0
    how = int(seed) % 4
    if how == 0:
        out = ndimage.gaussian_filter(fill, rng.uniform(2.0, 6.0), mode="nearest")
    elif how == 1:
        step = span / rng.uniform(5.0, 25.0)
        out = np.round(fill / step) * step
    elif how == 2:
        out = fill + rng.uniform(0.02, 0.15) * span * rng.standard_normal(z.shape)
    else:
        f = int(rng.integers(4, 9))
        ny, nx = z.shape
        coarse = ndimage.zoom(fill, 1.0 / f, order=1)
        out = ndimage.zoom(coarse, (ny / coarse.shape[0], nx / coarse.shape[1]), order=3)
        out = out[:ny, :nx]
    return np.where(valid, out, np.nan).astype(np.float32)


def inverted(z: np.ndarray, seed: int) -> np.ndarray:
    """``YI``: a real DEM upside down, ``max - z`` (module docstring)."""
    z = np.asarray(z, dtype=np.float64)
    return (np.nanmax(z) - z + np.nanmin(z)).astype(np.float32)


#: generated families: kind -> (n, cell, seed) -> heights
FAMILIES: dict[str, Callable[[int, float, int], np.ndarray]] = {
    "YS": spectral, "YC": cellular, "YW": warped, "YD": diamond_square, "YG": geometric,
    "YF": near_flat, "YL": landscape_evolution}
#: transforms of real DEMs: kind -> (heights, seed) -> heights
TRANSFORMS: dict[str, Callable[[np.ndarray, int], np.ndarray]] = {
    "YT": degraded, "YI": inverted}


def make(kind: str, n: int, cell: float, seed: int) -> np.ndarray:
    """Heights of generated family ``kind`` (:data:`FAMILIES`)."""
    if kind not in FAMILIES:
        raise KeyError(f"unknown family {kind!r}; known: {sorted(FAMILIES)}")
    return FAMILIES[kind](int(n), float(cell), int(seed))
