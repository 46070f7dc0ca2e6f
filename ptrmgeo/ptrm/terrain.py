"""Height-based features of a window of terrain: what geomorphon class fractions cannot see.

A plain with rivers and a plain of random speckle have nearly the same class fractions;
their heights do not.  Each feature is a number per window of a prepared DEM (``z`` in
metres, square cells of ``cell`` metres, NaN = void or masked sea):

``rough``
    ``log10`` of the root-mean-square height difference of adjacent cells (m): relief at
    the cell scale.
``hurst_s``, ``hurst_l``
    scale dependence of relief: half the slope of ``log γ(h)`` against ``log h`` for the
    semivariogram ``γ`` between lags 1 and 4 cells and between 4 and 16 cells (the Hurst
    exponent of a fractal surface; white noise gives 0, a plane 1).
``aniso``
    ``log`` of the largest over the smallest of ``γ(4)`` along the rows, the columns and
    the two diagonals: how directional the relief is.
``curv_skew``, ``curv_skew4``
    skewness of the Laplacian (cell scale) and of the Laplacian of the heights smoothed by
    a Gaussian of 2 cells: are the valleys sharper than the ridges (> 0) or the ridges
    sharper (< 0)?  Symmetric noise gives about 0; an inverted DEM flips the sign.
``hypso``
    hypsometric integral ``(mean - p1) / (p99 - p1)`` of the heights.
``pits``, ``theta``, ``hack``
    drainage organisation (:func:`ptrmgeo.synth.drainage.drainage_metrics`: fastscapelib's
    routing across closed depressions, which it fills to their spill points, outlets on the
    edge and beside voids): ``logit`` of the closed-depression share (clipped to [0.001,
    0.999]), the slope-area concavity θ (``S ~ A^-θ``) and Hack's exponent (``L ~ A^h``) of
    the channel cells; θ and h are 0 where fewer than 30 cells drain 2 km² (no organised
    drainage to scale).

A window whose features cannot be computed (all flat, all void, fewer than
:data:`MIN_CELLS` valid cells) raises :class:`TerrainFeatureError` with the reason.

A model is trained on windows of one size; a whole DEM larger than that gets its features
from a few such windows spread over it (:class:`TerrainSample`,
:func:`dem_terrain_features`): the per-feature median over them.  Its features then mean
what they meant in training (Hack's exponent and the hypsometric integral depend on the
extent), and the cost per DEM is bounded whatever its size (routing a whole 1° tile at
200 m costs more than everything else ``score`` does).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from ptrmgeo.errors import InputError
from ptrmgeo.synth.drainage import drainage_metrics

#: the features, in the order models store them
NAMES: tuple[str, ...] = ("rough", "hurst_s", "hurst_l", "aniso", "curv_skew", "curv_skew4",
                          "hypso", "pits", "theta", "hack")
#: prefix of the features' names in model inputs and score tables
PREFIX = "tf_"
#: least valid cells of a window whose features are computed
MIN_CELLS = 32 * 32
#: semivariogram lags (cells)
LAGS: tuple[int, ...] = (1, 4, 16)


class TerrainFeatureError(InputError):
    """The terrain features of a window cannot be computed (the message says why)."""


def col(name: str) -> str:
    """Column / input name of a terrain feature: ``tf_<name>``."""
    return PREFIX + name


def _gamma(z: np.ndarray, dy: int, dx: int) -> float:
    """Semivariogram of ``z`` at offset (dy, dx) cells over valid pairs (NaN: none)."""
    ny, nx = z.shape
    a = z[max(0, -dy):ny - max(0, dy), max(0, -dx):nx - max(0, dx)]
    b = z[max(0, dy):ny + min(0, dy) or None, max(0, dx):nx + min(0, dx) or None]
    d = (a - b).ravel()
    d = d[np.isfinite(d)]
    return float(0.5 * np.mean(d * d)) if d.size else float("nan")


def _skew(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    if v.size < 3:
        return float("nan")
    s = v.std()
    return float(np.mean((v - v.mean()) ** 3) / s**3) if s > 0 else 0.0


def _laplacian(z: np.ndarray) -> np.ndarray:
    """5-point Laplacian (NaN where a neighbour is NaN; the border is NaN)."""
    out = np.full(z.shape, np.nan)
    out[1:-1, 1:-1] = (z[:-2, 1:-1] + z[2:, 1:-1] + z[1:-1, :-2] + z[1:-1, 2:]
                       - 4.0 * z[1:-1, 1:-1])
    return out


def _smoothed(z: np.ndarray, sigma: float) -> np.ndarray:
    """Normalized Gaussian smoothing that ignores NaN (NaN stays NaN)."""
    valid = np.isfinite(z)
    num = ndimage.gaussian_filter(np.where(valid, z, 0.0), sigma, mode="nearest")
    den = ndimage.gaussian_filter(valid.astype(float), sigma, mode="nearest")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(valid, num / den, np.nan)


def terrain_features(z: np.ndarray, cell: float, *, source: str = "window"
                     ) -> dict[str, float]:
    """The terrain features (module docstring) of one window.

    Parameters
    ----------
    z : 2-D array
        Heights (m) on square cells, NaN for voids and masked sea.
    cell : float
        Cell size (m).
    source : str
        Named in the error message.

    Returns
    -------
    dict
        ``{name: value}`` for every name of :data:`NAMES`.

    Raises
    ------
    TerrainFeatureError
        Fewer than :data:`MIN_CELLS` valid cells, or no relief.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> noise = terrain_features(rng.normal(0, 5, (128, 128)), 200.0)
    >>> share = 1 / (1 + np.exp(-noise["pits"]))   # closed-depression share from its logit
    >>> round(noise["hurst_s"], 1), bool(share > 0.2)   # white noise: no scale, many pits
    (0.0, True)
    >>> yy, xx = np.mgrid[0:128, 0:128]
    >>> plane = terrain_features(0.05 * 200 * xx + 0.02 * 200 * yy, 200.0)
    >>> round(plane["hurst_s"], 2), round(plane["hurst_l"], 2)   # a plane: 1
    (1.0, 1.0)
    """
    z = np.asarray(z, dtype=np.float64)
    valid = np.isfinite(z)
    n = int(valid.sum())
    if n < MIN_CELLS:
        raise TerrainFeatureError(
            f"{source}: {n} valid cells, the terrain features need at least {MIN_CELLS}")
    g = {h: _gamma(z, 0, h) + _gamma(z, h, 0) for h in LAGS}
    if not all(np.isfinite(v) for v in g.values()) or min(g.values()) <= 0:
        raise TerrainFeatureError(f"{source}: no relief (every cell at the same height), "
                                  "the terrain features are undefined")
    diag4 = [_gamma(z, 0, 4), _gamma(z, 4, 0), _gamma(z, 3, 3), _gamma(z, 3, -3)]
    diag4 = [v for v in diag4 if np.isfinite(v)]
    lap = _laplacian(z)
    lap4 = _laplacian(_smoothed(z, 2.0))
    p1, p99 = np.percentile(z[valid], [1, 99])
    hypso = float((z[valid].mean() - p1) / (p99 - p1)) if p99 > p1 else 0.5
    dm = drainage_metrics(z, float(cell))
    pitc = min(max(dm.closed_depression_share, 1e-3), 1 - 1e-3)
    out = {
        "rough": float(np.log10(np.sqrt(g[1]))),
        "hurst_s": float(0.5 * np.log(g[4] / g[1]) / np.log(4.0)),
        "hurst_l": float(0.5 * np.log(g[16] / g[4]) / np.log(4.0)),
        "aniso": float(np.log(max(diag4) / min(diag4))) if min(diag4) > 0 else 0.0,
        "curv_skew": _skew(lap),
        "curv_skew4": _skew(lap4),
        "hypso": hypso,
        "pits": float(np.log(pitc / (1 - pitc))),
        # fewer than 30 channel cells: no organised drainage to scale (0)
        "theta": float(np.clip(dm.concavity, -2.0, 3.0)) if np.isfinite(dm.concavity) else 0.0,
        "hack": float(np.clip(dm.hack_exponent, 0.0, 2.0))
        if np.isfinite(dm.hack_exponent) else 0.0,
    }
    bad = [k for k, v in out.items() if not np.isfinite(v)]
    if bad:
        raise TerrainFeatureError(
            f"{source}: terrain features {bad} cannot be computed (too few draining cells or "
            "too little relief for a slope-area fit)")
    return out


@dataclass(frozen=True)
class TerrainSample:
    """How a whole DEM gets its terrain features from windows of the training size.

    Each axis of ``n`` cells is cut into ``max(1, n // window)`` windows of ``min(n,
    window)`` cells, centred (the remainder split between both ends); the windows with at
    least ``min_valid`` valid cells are candidates, in row-major order.  ``windows`` of them,
    spread over the DEM (:meth:`boxes`), are used; one whose features cannot be computed is
    replaced by the next candidate.  A DEM no larger than one window is its own
    one window.
    """

    window: int = 128  #: window side in cells (the training windows')
    windows: int = 4  #: windows whose median gives the DEM's features
    min_valid: float = 0.5  #: least valid share of a candidate window's cells

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (model files)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TerrainSample:
        """Inverse of :meth:`to_dict`."""
        return cls(window=int(d["window"]), windows=int(d["windows"]),
                   min_valid=float(d["min_valid"]))

    def boxes(self, valid: np.ndarray) -> Iterator[tuple[int, int, int, int]]:
        """``(row0, col0, rows, cols)`` of the candidate windows, in the order they are tried:
        the one nearest the DEM's centre first, then each time the one farthest from those
        already given (ties: row-major order), so that any first few are spread out.

        Examples
        --------
        >>> import numpy as np
        >>> list(TerrainSample(window=128).boxes(np.ones((300, 520), bool)))[:4]
        [(22, 132, 128, 128), (150, 388, 128, 128), (150, 4, 128, 128), (22, 4, 128, 128)]
        >>> list(TerrainSample(window=128).boxes(np.ones((90, 100), bool)))   # itself
        [(0, 0, 90, 100)]
        """
        def cuts(n: int) -> list[tuple[int, int]]:
            size = min(n, self.window)
            k = max(1, n // self.window)
            off = (n - k * size) // 2
            return [(off + i * size, size) for i in range(k)]

        cand = [(r, c, wy, wx) for r, wy in cuts(valid.shape[0]) for c, wx in cuts(valid.shape[1])
                if valid[r:r + wy, c:c + wx].mean() >= self.min_valid]
        if not cand:
            return
        centre = np.array([[r + wy / 2, c + wx / 2] for r, c, wy, wx in cand])
        dist = np.hypot(*(centre - np.array(valid.shape) / 2).T)
        left = np.ones(len(cand), bool)
        nearest = np.full(len(cand), np.inf)
        i = int(np.argmin(dist))
        while True:
            yield cand[i]
            left[i] = False
            if not left.any():
                return
            nearest = np.minimum(nearest, np.hypot(*(centre - centre[i]).T))
            i = int(np.argmax(np.where(left, nearest, -1.0)))


def dem_terrain_features(z: np.ndarray, cell: float, *, sample: TerrainSample | None = None,
                         source: str = "DEM") -> dict[str, float]:
    """The terrain features of a whole DEM: the median over the windows ``sample`` picks.

    ``sample=None``, or no window with enough valid cells: the features of the whole DEM
    (:func:`terrain_features`).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> z = rng.normal(0, 5, (300, 300))
    >>> f = dem_terrain_features(z, 200.0, sample=TerrainSample())
    >>> abs(round(f["hurst_s"], 1))   # white noise everywhere: no scale dependence
    0.0
    """
    z = np.asarray(z, dtype=np.float64)
    if sample is None:
        return terrain_features(z, cell, source=source)
    got: list[dict[str, float]] = []
    for r, c, wy, wx in sample.boxes(np.isfinite(z)):
        if len(got) == sample.windows:
            break
        try:
            got.append(terrain_features(z[r:r + wy, c:c + wx], cell,
                                        source=f"{source} window {r},{c}"))
        except TerrainFeatureError:
            continue
    if not got:
        return terrain_features(z, cell, source=source)
    return {k: float(np.median([g[k] for g in got])) for k in NAMES}
