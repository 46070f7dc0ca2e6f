"""Regularized logistic regression "real vs synthetic" on log-ratio features, grouped CV.

Features: additive log-ratios ``ln((f_c + eps) / (f_ref + eps))`` of the class coverage
fractions against a reference class (default slope, present in every DEM), which removes
the exact sum-to-one collinearity of the fractions (docs/ptrm.md, spec section 11).  The
estimator is scikit-learn's L2-penalized ``LogisticRegression`` on standardized features
with balanced class weights (equal prior for real and synthetic); the standardization is
folded back into the coefficients so the result is a plain :class:`PTRMModel` with
``link="logistic"``.  The penalty ``C`` is chosen by an inner grouped cross-validation.

Grouped cross-validation never puts windows of one group (a real region group, or one
synthetic seed) in both train and test: :func:`fold_ids` deals whole groups to folds and
scikit-learn's ``PredefinedSplit`` splits by them (:func:`group_folds`:
``LeaveOneGroupOut``).  The penalty is chosen by the weighted log loss
(``sklearn.metrics.log_loss``) of the pooled out-of-fold predictions, not by
``GridSearchCV``'s mean of per-fold scores: folds hold very different numbers of windows.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ptrmgeo.errors import ParameterError
from ptrmgeo.ptrm.model import Normalization, PTRMModel, fitted_model

log = logging.getLogger(__name__)

#: pseudo-count added to every fraction before the log-ratio (0.2 % of the cells)
DEFAULT_EPS = 2e-3
DEFAULT_REFERENCE = "slope"
C_GRID: tuple[float, ...] = (0.1, 1.0, 10.0)


def normalization(eps: float = DEFAULT_EPS, reference_class: str = DEFAULT_REFERENCE
                  ) -> Normalization:
    """The log-ratio normalization of the realism models."""
    return Normalization(kind="logratio", reference_class=reference_class, eps=eps,
                         reference={"name": "additive log-ratio",
                                    "description": f"ln((f + {eps:g}) / (f_{reference_class} "
                                                   f"+ {eps:g})), pseudo-count {eps:g}"})


def group_folds(groups: Sequence[Any]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Leave-one-group-out (train index, test index) pairs, one per distinct group
    (sorted), by scikit-learn's ``LeaveOneGroupOut``."""
    from sklearn.model_selection import LeaveOneGroupOut

    g = np.asarray(groups)
    return list(LeaveOneGroupOut().split(np.zeros((len(g), 1)), groups=g))


@dataclass
class LogitFit:
    """Coefficients on raw features, plus what produced them."""

    intercept: float
    coef: np.ndarray
    C: float
    n: int
    n_real: int
    extra: dict[str, Any] = field(default_factory=dict)

    def decision(self, g: np.ndarray) -> np.ndarray:
        """Linear predictor for raw features ``g`` (n, k)."""
        return self.intercept + np.asarray(g, dtype=float) @ self.coef

    def predict(self, g: np.ndarray) -> np.ndarray:
        """P(real) for raw features ``g``."""
        return 1.0 / (1.0 + np.exp(-self.decision(g)))


def fit_logit(g: np.ndarray, y: np.ndarray, *, C: float = 1.0,
              weight: np.ndarray | None = None) -> LogitFit:
    """L2 logistic regression of ``y`` (1 real, 0 synthetic) on standardized ``g``.

    ``weight``: per-sample weights (e.g. :func:`balanced_weights`); without them the
    classes are balanced (``class_weight="balanced"``).
    """
    from sklearn.linear_model import LogisticRegression

    g = np.asarray(g, dtype=float)
    y = np.asarray(y, dtype=int)
    if len(set(y.tolist())) < 2:
        raise ParameterError("logistic fit needs both real (1) and synthetic (0) samples")
    mu = g.mean(axis=0)
    sd = g.std(axis=0)
    sd[sd == 0] = 1.0
    clf = LogisticRegression(C=C, class_weight=None if weight is not None else "balanced",
                             max_iter=5000)
    clf.fit((g - mu) / sd, y, sample_weight=None if weight is None
            else np.asarray(weight, dtype=float))
    coef = clf.coef_[0] / sd
    intercept = float(clf.intercept_[0] - np.sum(clf.coef_[0] * mu / sd))
    return LogitFit(intercept=intercept, coef=coef, C=float(C), n=int(len(y)),
                    n_real=int(y.sum()))


def balanced_weights(real: np.ndarray, stratum: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """Sample weights giving real and fake half the total weight each, every stratum
    (terrain type / fake kind) of a class an equal share of it, and every unit (source
    DEM) of a stratum an equal share of that; mean weight 1.

    So glacial relief, with many windows from many tiles, does not dominate, and a DEM
    with 40 windows weighs as much as one with a single window.
    """
    real = np.asarray(real).astype(int)
    stratum = np.asarray(stratum).astype(str)
    unit = np.asarray(unit).astype(str)
    w = np.zeros(len(real))
    for cls in (0, 1):
        m = real == cls
        strata = sorted(set(stratum[m].tolist()))
        for st in strata:
            ms = m & (stratum == st)
            units = sorted(set(unit[ms].tolist()))
            for u in units:
                mu = ms & (unit == u)
                w[mu] = 1.0 / (len(strata) * len(units) * mu.sum())
    return w * len(w) / w.sum() if w.sum() else w


def fold_ids(groups: Sequence[Any], real: np.ndarray, k: int, *,
             order: Sequence[Any] | None = None) -> np.ndarray:
    """Fold number (0..k-1) per sample: whole groups go to one fold.

    Real groups are dealt round-robin in ``order`` (default sorted); fake groups named
    ``seed-<s>`` go to fold ``s mod k`` (so each fold holds out one seed of every fake).
    """
    groups = np.asarray(groups).astype(str)
    real = np.asarray(real).astype(int)
    out = np.full(len(groups), -1, dtype=int)
    rgroups = list(order) if order is not None else sorted(set(groups[real == 1].tolist()))
    for i, name in enumerate(rgroups):
        out[(groups == name) & (real == 1)] = i % k
    for name in sorted(set(groups[real == 0].tolist())):
        m = (groups == name) & (real == 0)
        try:
            seed = int(str(name).rsplit("-", 1)[1])
        except (IndexError, ValueError):
            seed = sorted(set(groups[real == 0].tolist())).index(name)
        out[m] = seed % k
    if (out < 0).any():
        raise ParameterError("fold_ids: every real group must be in 'order'")
    return out


def weighted_log_loss(y: np.ndarray, p: np.ndarray, w: np.ndarray | None = None) -> float:
    """Weighted mean negative log-likelihood of P(real) ``p`` (``sklearn.metrics.log_loss``;
    probabilities clipped to 1e-12 first, so that a window scored 1e-30 costs as much as
    one scored 1e-12 whatever the float type)."""
    from sklearn.metrics import log_loss

    p = np.clip(np.asarray(p, dtype=float), 1e-12, 1 - 1e-12)
    if p.size == 0:  # e.g. no fold could be fitted: nothing predicted
        return float("nan")
    return float(log_loss(np.asarray(y, dtype=int), p, sample_weight=w, labels=[0, 1]))


def fold_predict(g: np.ndarray, y: np.ndarray, folds: np.ndarray, *, weight: np.ndarray,
                 C: float | None = None, grid: Sequence[float] = C_GRID,
                 extra: np.ndarray | None = None, extra_folds: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None, list[float]]:
    """Out-of-fold P(real) with precomputed folds and sample weights.

    ``C=None`` chooses C inside each training part by the same folds (nested CV, least
    weighted log loss).  ``extra`` (rows to predict, e.g. whole DEMs) with their
    ``extra_folds`` are predicted by the model of their fold.  Returns (window
    predictions, extra predictions, C of each outer fold).
    """
    from sklearn.model_selection import PredefinedSplit

    g = np.asarray(g, dtype=float)
    y = np.asarray(y, dtype=int)
    folds = np.asarray(folds)
    out = np.full(len(y), np.nan)
    ex = None if extra is None else np.full(len(extra), np.nan)
    chosen = []
    split = PredefinedSplit(folds)
    for f, (train, test) in zip(split.unique_folds, split.split(), strict=True):
        if len(set(y[train].tolist())) < 2:
            continue
        c = C if C is not None else choose_C_folds(g[train], y[train], folds[train],
                                                   weight[train], grid)[0]
        chosen.append(float(c))
        m = fit_logit(g[train], y[train], C=c, weight=weight[train])
        out[test] = m.predict(g[test])
        if extra is not None:
            sel = np.asarray(extra_folds) == f
            if sel.any():
                ex[sel] = m.predict(np.asarray(extra)[sel])
    return out, ex, chosen


def choose_C_folds(g: np.ndarray, y: np.ndarray, folds: np.ndarray, weight: np.ndarray,
                   grid: Sequence[float] = C_GRID) -> tuple[float, dict[float, float]]:
    """The C of ``grid`` with the least weighted out-of-fold log loss (ties: smallest C)."""
    losses = {}
    for C in grid:
        p, _, _ = fold_predict(g, y, folds, weight=weight, C=C)
        ok = np.isfinite(p)
        losses[float(C)] = weighted_log_loss(y[ok], p[ok], weight[ok])
    best = min(losses, key=lambda c: (round(losses[c], 6), c))
    return best, losses


def auc(y: np.ndarray, p: np.ndarray) -> float:
    """Area under the ROC curve (NaN when only one class is present)."""
    from sklearn.metrics import roc_auc_score

    y = np.asarray(y)
    if len(set(y.tolist())) < 2:
        return float("nan")
    return float(roc_auc_score(y, p))


def to_model(fit: LogitFit, norm: Normalization, *, name: str, geomorphon: dict[str, Any],
             resolution: float, provenance: dict[str, Any],
             stack: Sequence[dict[str, Any]] = (), arrangement: Sequence[int] = (),
             terrain: Sequence[str] = ()) -> PTRMModel:
    """A logistic-link :class:`PTRMModel` from a fit on ``norm``'s features.

    With ``stack`` the fit's features are those of the primary setting followed by those
    of each stacked setting, then the clumping features of each ``arrangement`` setting
    (the model's ``feature_names`` order).
    """
    return fitted_model(name=name, link="logistic", normalization=norm,
                        intercept=fit.intercept, coef=list(fit.coef), provenance=provenance,
                        geomorphon=geomorphon, resolution=resolution, stack=stack,
                        arrangement=arrangement, terrain=terrain)
