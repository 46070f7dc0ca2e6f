"""Set distances: energy distance to the real reference, bootstrap intervals, two-set tests.

Energy distance (Székely & Rizzo 2013) between samples X (n) and Y (m) of vectors:
``E = 2 mean|x - y| - mean|x - x'| - mean|y - y'|`` with Euclidean norms and the
within-sample means over distinct pairs (U-statistics), so ``E`` is near 0 (and can be
slightly negative) when X and Y come from one distribution, and grows as they differ.
Intervals are percentile bootstraps that resample X and Y (with replacement) together.
Two sets A and B are compared against one reference R by the bootstrap distribution of
``E(A, R) - E(B, R)`` (A, B and R resampled in each round, R the same for both): the
difference is **significant** when its ``1 - alpha`` interval excludes 0.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> r, a, b = rng.normal(size=(40, 3)), rng.normal(size=(20, 3)), rng.normal(2, 1, (20, 3))
>>> energy_distance(a, r) < 0.3 < energy_distance(b, r)
True
>>> c = compare(a, b, r, n_boot=200, seed=1)
>>> c.significant, c.better
(True, 'A')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ptrmgeo.errors import ParameterError


def _dist(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.sqrt(((x[:, None, :] - y[None, :, :]) ** 2).sum(-1))


def _within(d: np.ndarray, idx: np.ndarray) -> float:
    """Mean distance over pairs of the resample ``idx`` whose original rows differ
    (a row drawn twice is no pair: resampling then leaves the statistic unbiased)."""
    sub = d[np.ix_(idx, idx)]
    distinct = idx[:, None] != idx[None, :]
    n = int(distinct.sum())
    return float(sub[distinct].sum() / n) if n else 0.0


def _energy(dxy: np.ndarray, dxx: np.ndarray, dyy: np.ndarray, ix: np.ndarray,
            iy: np.ndarray) -> float:
    return 2 * float(dxy[np.ix_(ix, iy)].mean()) - _within(dxx, ix) - _within(dyy, iy)


def _prepare(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(y, float))
    if x.shape[0] == 0 or y.shape[0] == 0:
        raise ParameterError("energy distance needs at least one vector in each set")
    if x.shape[1] != y.shape[1]:
        raise ParameterError(f"energy distance: {x.shape[1]} vs {y.shape[1]} columns")
    return x, y


def energy_distance(x: np.ndarray, y: np.ndarray) -> float:
    """Energy distance between the rows of ``x`` and of ``y`` (same number of columns)."""
    x, y = _prepare(x, y)
    return _energy(_dist(x, y), _dist(x, x), _dist(y, y), np.arange(len(x)),
                   np.arange(len(y)))


@dataclass(frozen=True)
class Interval:
    """A statistic with its bootstrap interval."""

    value: float
    lo: float
    hi: float
    level: float  #: e.g. 0.95


def _boot_index(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(0, n, size=n)


def bootstrap_distance(x: np.ndarray, y: np.ndarray, *, n_boot: int = 1000,
                       alpha: float = 0.05, seed: int = 0) -> Interval:
    """Energy distance of ``x`` to ``y`` with a percentile bootstrap interval."""
    x, y = _prepare(x, y)
    dxy, dxx, dyy = _dist(x, y), _dist(x, x), _dist(y, y)
    rng = np.random.default_rng(seed)
    boots = [_energy(dxy, dxx, dyy, _boot_index(rng, len(x)), _boot_index(rng, len(y)))
             for _ in range(n_boot)]
    lo, hi = np.percentile(boots, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return Interval(energy_distance(x, y), float(lo), float(hi), 1 - alpha)


@dataclass(frozen=True)
class Comparison:
    """``E(A, R) - E(B, R)`` with its bootstrap interval and verdict."""

    diff: Interval  #: distance of A minus distance of B
    p_value: float  #: two-sided bootstrap p-value of diff = 0
    significant: bool
    better: str  #: "A", "B" (the closer to the reference, when significant) or "neither"


def compare(a: np.ndarray, b: np.ndarray, ref: np.ndarray, *, n_boot: int = 1000,
            alpha: float = 0.05, seed: int = 0) -> Comparison:
    """Is set A or set B closer to the reference (see the module docstring)?"""
    a, ref = _prepare(a, ref)
    b, _ = _prepare(b, ref)
    if min(len(a), len(b)) < 2:
        raise ParameterError("comparing two sets needs at least 2 DEMs in each")
    dar, dbr, daa, dbb, drr = (_dist(a, ref), _dist(b, ref), _dist(a, a), _dist(b, b),
                               _dist(ref, ref))
    rng = np.random.default_rng(seed)
    diffs = np.empty(n_boot)
    for i in range(n_boot):
        ir = _boot_index(rng, len(ref))
        diffs[i] = (_energy(dar, daa, drr, _boot_index(rng, len(a)), ir)
                    - _energy(dbr, dbb, drr, _boot_index(rng, len(b)), ir))
    lo, hi = np.percentile(diffs, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    value = energy_distance(a, ref) - energy_distance(b, ref)
    p = float(min(1.0, 2 * min((diffs <= 0).mean(), (diffs >= 0).mean())))
    sig = bool(lo > 0 or hi < 0)
    better = ("B" if value > 0 else "A") if sig else "neither"
    return Comparison(Interval(value, float(lo), float(hi), 1 - alpha), p, sig, better)
