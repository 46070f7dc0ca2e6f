"""Open-set validation and fitting of ``realism-v3``: a discriminator, typicality against
real terrain only, and the stacker that combines them, every figure held out.

Three parts (``docs/realism.md``):

1. **Discriminator** ``eta_d``: the logistic regression of real against fake windows
   (:mod:`ptrmgeo.realism.fit`) on geomorphon features plus height-based terrain features
   (:mod:`ptrmgeo.ptrm.terrain`).
2. **Typicality** ``t``: a p-value of the distance to the real windows alone
   (:class:`ptrmgeo.ptrm.typicality.Typicality`).
3. **Stacker** (a gate): ``P(real) = sigmoid(a0 + a1 * eta_d) * sigmoid(b0 + b1 * log t)``,
   fitted by weighted maximum likelihood on *held-out* values: ``eta_d`` of real windows
   from models that never saw their region, ``eta_d`` of fake windows from models that
   never saw their *family* (leave one family out), ``t`` of real windows from a
   reference without their region.  So the stacker learns how far a discriminator can be
   trusted on a generator it has never seen, and lets typicality pull terrain that is
   unlike every real window down.

:func:`held_out` computes every held-out score: a real window or DEM is scored by parts
fitted without its region fold (or, for :func:`held_out` with ``by="terrain"``, without its
terrain type), a fake one by parts fitted without its family.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.ptrm.typicality import Stacker, Typicality, sigmoid
from ptrmgeo.realism import fit as rfit

log = logging.getLogger(__name__)

@dataclass
class HeldOut:
    """Held-out parts of every window and whole DEM (row order of ``win`` and ``dem``)."""

    eta: np.ndarray
    log_t: np.ndarray
    p: np.ndarray
    eta_dem: np.ndarray
    log_t_dem: np.ndarray
    p_dem: np.ndarray


@dataclass(frozen=True)
class _Split:
    """One held-out unit: fit on ``train``, score the windows ``sel`` and whole DEMs ``dsel``."""

    train: np.ndarray
    sel: np.ndarray
    dsel: np.ndarray
    real: bool  #: a real unit (region fold or terrain type) rather than a fake family


def _splits(win: pd.DataFrame, dem: pd.DataFrame, by: str) -> list[_Split]:
    """Real rows by their region fold (``by="region"``) or terrain type, then fake rows by
    their family (module docstring)."""
    y, cat = win["real"].to_numpy(), win["category"].to_numpy()
    dy, dcat = dem["real"].to_numpy(), dem["category"].to_numpy()
    key = "fold" if by == "region" else "terrain"
    unit, dunit = win[key].to_numpy(), dem[key].to_numpy()
    out = [_Split(~((y == 1) & (unit == u)), (y == 1) & (unit == u), (dy == 1) & (dunit == u),
                  True) for u in sorted(set(unit[y == 1].tolist()))]
    out += [_Split(cat != f, cat == f, (dy == 0) & (dcat == f), False)
            for f in sorted(set(cat[y == 0].tolist()))]
    return out


def _fit_d(g, y, w, train, C) -> rfit.LogitFit:
    return rfit.fit_logit(g[train], y[train], C=C, weight=w[train])


def held_out(win: pd.DataFrame, dem: pd.DataFrame, g: np.ndarray, gd: np.ndarray, *,
             C: float, by: str = "region", k: int = 5, form: str = "gate") -> HeldOut:
    """Held-out eta, log t and P(real) of every window and whole DEM.

    ``by="region"``: real rows are held out by their CV fold (``win["fold"]``, region
    groups); ``by="terrain"``: by their terrain type.  Fake rows are always held out by
    their family (``category``): the discriminator, the typicality's calibration and the
    stacker that score them never saw that family.  ``form``: the stacker's
    (:data:`ptrmgeo.ptrm.typicality.STACK_FORMS`).
    """
    y = win["real"].to_numpy()
    w = win["weight"].to_numpy()
    eta, logt = np.full(len(win), np.nan), np.full(len(win), np.nan)
    eta_d, logt_d = np.full(len(dem), np.nan), np.full(len(dem), np.nan)
    groups = win["group"].to_numpy()
    typ_all = Typicality.fit(g[y == 1], groups[y == 1], k=k)
    for sp in _splits(win, dem, by):
        m = _fit_d(g, y, w, sp.train, C)
        if sp.real:  # typicality against the real windows of the other units
            ref = (y == 1) & sp.train
            typ = Typicality.fit(g[ref], groups[ref], k=k)
        else:  # a fake family: every real window is the reference
            typ = typ_all
        eta[sp.sel], logt[sp.sel] = m.decision(g[sp.sel]), typ.log_p(g[sp.sel])
        if sp.dsel.any():
            eta_d[sp.dsel], logt_d[sp.dsel] = m.decision(gd[sp.dsel]), typ.log_p(gd[sp.dsel])
    ho = HeldOut(eta=eta, log_t=logt, p=np.full(len(win), np.nan), eta_dem=eta_d,
                 log_t_dem=logt_d, p_dem=np.full(len(dem), np.nan))
    return restack(win, dem, ho, by=by, form=form)


def restack(win: pd.DataFrame, dem: pd.DataFrame, ho: HeldOut, *, by: str = "region",
            form: str = "gate") -> HeldOut:
    """``ho`` with its P(real) from held-out stackers of ``form``: each fitted without the
    row's unit (real rows, as in :func:`held_out`) or family (fake rows)."""
    y = win["real"].to_numpy()
    w = win["weight"].to_numpy()
    eta, logt, eta_d, logt_d = ho.eta, ho.log_t, ho.eta_dem, ho.log_t_dem
    p, pdm = np.full(len(win), np.nan), np.full(len(dem), np.nan)
    for sp in _splits(win, dem, by):
        t = sp.train
        st = Stacker.fit(eta[t], logt[t], y[t], w[t], form=form)
        p[sp.sel] = st(eta[sp.sel], logt[sp.sel])
        pdm[sp.dsel] = st(eta_d[sp.dsel], logt_d[sp.dsel])
    return HeldOut(eta=eta, log_t=logt, p=p, eta_dem=eta_d, log_t_dem=logt_d, p_dem=pdm)


def metrics(win: pd.DataFrame, dem: pd.DataFrame, ho: HeldOut) -> dict[str, Any]:
    """The headline held-out figures of one feature set."""
    y = win["real"].to_numpy()
    cat = win["category"].to_numpy()
    real_dem = dem["real"].to_numpy() == 1
    dcat = dem["category"].to_numpy()
    w = win["weight"].to_numpy()
    fams = sorted(set(cat[y == 0].tolist()))
    disc = sigmoid(ho.eta)
    return {
        "auc_pooled_lofo": rfit.auc(y, ho.p),
        "auc_pooled_lofo_dems": rfit.auc(real_dem.astype(int), ho.p_dem),
        "auc_discriminator_only": rfit.auc(y, disc),
        "real_dems_ge_0.5": float(np.mean(ho.p_dem[real_dem] >= 0.5)),
        "real_windows_ge_0.5": float(np.mean(ho.p[y == 1] >= 0.5)),
        "max_family_mean": float(max(np.mean(ho.p[cat == f]) for f in fams)),
        "family_mean": {f: float(np.mean(ho.p[cat == f])) for f in fams},
        "family_dem_mean": {f: float(np.mean(ho.p_dem[dcat == f])) for f in fams
                            if (dcat == f).any()},
        "family_share_ge_0.5": {f: float(np.mean(ho.p[cat == f] >= 0.5)) for f in fams},
        "family_auc": {f: rfit.auc(y[(y == 1) | (cat == f)], ho.p[(y == 1) | (cat == f)])
                       for f in fams},
        "family_mean_discriminator_only": {f: float(np.mean(disc[cat == f])) for f in fams},
        "log_loss": rfit.weighted_log_loss(y, ho.p, w),
    }


def calibration(y: np.ndarray, p: np.ndarray, w: np.ndarray, bins: int = 10
                ) -> dict[str, Any]:
    """Reliability diagram rows and the expected calibration error (weighted)."""
    edges = np.linspace(0, 1, bins + 1)
    idx = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
    rows, ece = [], 0.0
    for b in range(bins):
        m = idx == b
        if not m.any():
            continue
        mp = float(np.average(p[m], weights=w[m]))
        share = float(np.average(y[m], weights=w[m]))
        ece += float(w[m].sum() / w.sum()) * abs(mp - share)
        rows.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": int(m.sum()),
                     "mean_p": mp, "real_share": share})
    return {"bins": rows, "ece": ece,
            "brier_weighted": float(np.average((p - y) ** 2, weights=w)),
            "prior": "equal: real and fake carry half the weight each"}
