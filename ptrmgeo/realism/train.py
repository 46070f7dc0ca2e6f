"""The reproducible recipe behind the shipped realism model (``ptrmgeo realism train``).

1. :func:`ptrmgeo.realism.corpus.build_corpus`: windows (and whole DEMs) of the 40 real
   DEMs of ``corpus_real.csv`` and of every fake kind over its parameter ranges, class
   and same-class pair counts at every search radius.
2. Sample weights (:func:`ptrmgeo.realism.fit.balanced_weights`): real and fake half the
   weight each, every terrain type / fake kind equal within its class, every DEM equal
   within its type.
3. Every candidate feature set (:data:`CANDIDATES`) is scored by **nested grouped
   cross-validation**: ``K`` folds, whole region groups of real DEMs (adjacent tiles in
   one group) and whole fake seeds per fold; C chosen inside each training part by the
   same folds.  Out-of-fold predictions of windows and of whole DEMs.
4. The shipped features: the geomorphon-only candidate with the best held-out AUC (real
   vs every fake), unless spatial-arrangement candidates beat it by more than
   :data:`ARRANGEMENT_MARGIN` (flagged ``arrangement_wins``): then the best of those
   (``arrangement`` settings of the model, clumping features
   :func:`ptrmgeo.ptrm.adjacency.clumping`).
5. For the chosen features: leave-one-terrain-type-out and leave-one-generator-out CV,
   calibration, per type / kind / DEM figures (C fixed at the final model's).
6. The final fit on all windows, C by the same grouped CV, saved as a logistic-link
   :class:`PTRMModel` (search radii stacked) whose provenance holds the corpus recipe,
   the sha256 of every real file, all CV results and the real windows' fractions (the
   reference :mod:`ptrmgeo.realism.diagnose` compares with).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.adjacency import clumping
from ptrmgeo.ptrm.model import DEFAULT_GEOMORPHON, PTRMModel
from ptrmgeo.realism import fit as rfit
from ptrmgeo.realism.corpus import (
    ERODED,
    NOISE_BASED,
    CorpusSpec,
    adjacency,
    build_corpus,
    fractions,
    label,
    synth_recipe,
)

log = logging.getLogger(__name__)

MODEL_NAME = "realism-v2"
#: outer folds of the grouped CV
N_FOLDS = 6
#: a spatial-arrangement candidate must beat the best geomorphon-only one by this AUC
ARRANGEMENT_MARGIN = 0.01
#: (label, search radii of the class fractions, search radii of the arrangement features)
CANDIDATES: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...] = (
    ("search 3", (3,), ()),
    ("search 3 + 10", (3, 10), ()),
    ("search 3 + 20", (3, 20), ()),
    ("search 3 + 10 + 20", (3, 10, 20), ()),
    ("search 3 + 10 + 20 + arrangement@3", (3, 10, 20), (3,)),
    ("search 3 + 10 + 20 + arrangement@all", (3, 10, 20), (3, 10, 20)),
)


@dataclass
class TrainResult:
    """The model plus everything the report shows."""

    model: PTRMModel
    windows: pd.DataFrame  #: window rows with ``p_oof`` (chosen features) and ``weight``
    dems: pd.DataFrame  #: whole-DEM rows with ``p_oof`` and ``p_fit``
    candidates: dict[str, dict[str, Any]]
    spec: CorpusSpec
    extra: dict[str, Any] = field(default_factory=dict)  #: LOTTO, LOGO, calibration


def arrangement(corpus: pd.DataFrame, search: int, eps: float) -> np.ndarray:
    """ln((P(pair of class c) + eps) / (f_c + eps)) per class: how clumped each form is
    (the share of adjacent pairs that are c-c against the share of c cells)."""
    return clumping(adjacency(corpus, (search,)), fractions(corpus, (search,)), eps)


def features(corpus: pd.DataFrame, searches: tuple[int, ...], arr: tuple[int, ...],
             eps: float = rfit.DEFAULT_EPS) -> np.ndarray:
    """Model features: log-ratios per search radius, then arrangement features."""
    norm = rfit.normalization(eps)
    k = len(PAPER_ORDER)
    f = fractions(corpus, searches)
    blocks = [norm.apply(f[:, i * k:(i + 1) * k]) for i in range(len(searches))]
    blocks += [arrangement(corpus, s, eps) for s in arr]
    return np.hstack(blocks)


def _metrics(win: pd.DataFrame, p: np.ndarray, dem: pd.DataFrame, pd_: np.ndarray
             ) -> dict[str, Any]:
    y = win["real"].to_numpy()
    cat = win["category"].to_numpy()

    def auc_vs(kinds) -> float:
        m = (y == 1) | np.isin(cat, kinds)
        return rfit.auc(y[m], p[m])

    real_dem = dem["real"].to_numpy() == 1
    dcat = dem["category"].to_numpy()

    def auc_dems(kinds) -> float:
        m = real_dem | np.isin(dcat, kinds)
        return rfit.auc(real_dem[m].astype(int), pd_[m])

    return {
        "auc_all": rfit.auc(y, p),
        "auc_noise_based": auc_vs(NOISE_BASED),
        "auc_eroded": auc_vs(ERODED),
        "auc_noise_based_dems": auc_dems(NOISE_BASED),
        "auc_eroded_dems": auc_dems(ERODED),
        "log_loss": rfit.weighted_log_loss(y, p, win["weight"].to_numpy()),
        "real_dems_ge_0.5": float(np.mean(pd_[real_dem] >= 0.5)),
        "real_windows_ge_0.5": float(np.mean(p[y == 1] >= 0.5)),
        "mean_by_kind": {k: float(np.mean(p[cat == k])) for k in sorted(set(cat[y == 0]))},
        "dem_mean_by_kind": {k: float(np.mean(pd_[dem["category"].to_numpy() == k]))
                             for k in sorted(set(dem["category"][~real_dem]))},
        "auc_by_kind": {k: auc_vs([k]) for k in sorted(set(cat[y == 0]))},
    }


def _fold_order(win: pd.DataFrame) -> list[str]:
    """Real region groups sorted by (main terrain type, name): round-robin dealing then
    spreads every type over the folds."""
    real = win[win.real == 1]
    main = real.groupby("group")["terrain"].agg(lambda s: s.value_counts().index[0])
    return sorted(main.index, key=lambda g: (main[g], g))


def train(spec: CorpusSpec | None = None, *, eps: float = rfit.DEFAULT_EPS,
          name: str = MODEL_NAME, corpus: pd.DataFrame | None = None,
          n_folds: int = N_FOLDS,
          candidates: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...] = CANDIDATES,
          ) -> TrainResult:
    """Build the corpus (unless given), validate the candidates, fit and return the model."""
    spec = spec or CorpusSpec()
    corpus = build_corpus(spec) if corpus is None else corpus
    win = corpus[corpus["scope"] == "window"].reset_index(drop=True)
    dem = corpus[corpus["scope"] == "dem"].reset_index(drop=True)
    y = win["real"].to_numpy()
    w = rfit.balanced_weights(y, win["terrain"].to_numpy(), win["dem"].to_numpy())
    win = win.assign(weight=w)
    order = _fold_order(win)
    folds = rfit.fold_ids(win["group"], y, n_folds, order=order)
    # whole DEMs of real groups without any window still need a fold
    dem_order = order + sorted(set(dem.loc[dem.real == 1, "group"]) - set(order))
    dfolds = rfit.fold_ids(dem["group"], dem["real"].to_numpy(), n_folds, order=dem_order)
    cands = [c for c in candidates if set(c[1]) | set(c[2]) <= set(spec.searches)]
    results: dict[str, dict[str, Any]] = {}
    oof: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for lab, searches, arr in cands:
        g, gd = features(win, searches, arr, eps), features(dem, searches, arr, eps)
        p, pd_, cs = rfit.fold_predict(g, y, folds, weight=w, C=None, extra=gd,
                                       extra_folds=dfolds)
        oof[lab] = (p, pd_)
        results[lab] = {"searches": list(searches), "arrangement": list(arr),
                        "n_features": int(g.shape[1]), "fold_C": cs, "shipped": False,
                        **_metrics(win, p, dem, pd_)}
        log.info("%s: held-out AUC %.4f (noise-based %.4f), real DEMs >= 0.5: %.0f%%", lab,
                 results[lab]["auc_all"], results[lab]["auc_noise_based"],
                 100 * results[lab]["real_dems_ge_0.5"])
    best = choose_candidate(results)
    results[best]["shipped"] = True
    searches = tuple(results[best]["searches"])
    arr = tuple(results[best]["arrangement"])
    g, gd = features(win, searches, arr, eps), features(dem, searches, arr, eps)
    C, losses = rfit.choose_C_folds(g, y, folds, w)
    final = rfit.fit_logit(g, y, C=C, weight=w)
    p_oof, pd_oof = oof[best]
    win = win.assign(p_oof=p_oof, p_fit=final.predict(g), fold=folds)
    dem = dem.assign(p_oof=pd_oof, p_fit=final.predict(gd), fold=dfolds)
    extra = {"lotto": _lotto(win, dem, g, gd, C, n_folds),
             "logo": _logo(win, g, folds, C),
             "calibration": _calibration(win),
             "eps_sensitivity": _eps_sensitivity(win, searches, arr, folds, w, C, eps)}
    model = _model(final, spec, name, searches, arr, results, best, C, losses, win, dem,
                   extra, n_folds, eps)
    return TrainResult(model=model, windows=win, dems=dem, candidates=results, spec=spec,
                       extra=extra)


def choose_candidate(results: dict[str, dict[str, Any]]) -> str:
    """The shipped candidate: the geomorphon-only feature set with the best held-out AUC
    (real vs all fakes, to 3 decimals; ties to fewer features), replaced by the best
    spatial-arrangement set where any beats it by more than :data:`ARRANGEMENT_MARGIN`
    (those are flagged ``arrangement_wins``)."""
    def key(k: str) -> tuple[float, int]:
        return round(results[k]["auc_all"], 3), -results[k]["n_features"]

    plain = [k for k in results if not results[k]["arrangement"]]
    best = max(plain, key=key)
    wins = [k for k in results if results[k]["arrangement"]
            and results[k]["auc_all"] > results[best]["auc_all"] + ARRANGEMENT_MARGIN]
    for k in results:
        results[k]["arrangement_wins"] = k in wins
    return max(wins, key=key) if wins else best


def _lotto(win, dem, g, gd, C, n_folds) -> dict[str, Any]:
    """Leave one terrain type out: train without every real window of that type (and
    without one fake seed), predict the held-out type's windows and whole DEMs."""
    y = win["real"].to_numpy()
    w = win["weight"].to_numpy()
    out = {}
    types = sorted(set(win.loc[win.real == 1, "terrain"]))
    seed = win["group"].str.extract(r"seed-(\d+)")[0].astype(float).to_numpy()
    for i, t in enumerate(types):
        s_out = i % n_folds
        held_real = (y == 1) & (win["terrain"].to_numpy() == t)
        held_fake = (y == 0) & (seed % n_folds == s_out)
        train = ~(held_real | held_fake)
        m = rfit.fit_logit(g[train], y[train], C=C, weight=w[train])
        pr, pf = m.predict(g[held_real]), m.predict(g[held_fake])
        dsel = (dem["real"].to_numpy() == 1) & (dem["terrain"].to_numpy() == t)
        pdm = m.predict(gd[dsel])
        out[t] = {"windows": int(held_real.sum()), "dems": int(dsel.sum()),
                  "mean_window": float(pr.mean()) if pr.size else float("nan"),
                  "dems_ge_0.5": float(np.mean(pdm >= 0.5)) if pdm.size else float("nan"),
                  "auc_vs_heldout_fakes": rfit.auc(np.r_[np.ones(len(pr)), np.zeros(len(pf))],
                                                   np.r_[pr, pf]),
                  "dem_scores": {d: round(float(v), 4) for d, v in
                                 zip(dem.loc[dsel, "dem"], pdm, strict=True)}}
    return out


def _logo(win, g, folds, C) -> dict[str, Any]:
    """Leave one generator out: for every fold, train without that fold and without every
    window of one fake kind; predict the fold's real windows and the kind's windows of
    that fold's seed."""
    y = win["real"].to_numpy()
    w = win["weight"].to_numpy()
    cat = win["category"].to_numpy()
    out = {}
    for kind in sorted(set(cat[y == 0])):
        pr, pk = [], []
        for f in sorted(set(folds.tolist())):
            train = (folds != f) & (cat != kind)
            m = rfit.fit_logit(g[train], y[train], C=C, weight=w[train])
            pr.append(m.predict(g[(folds == f) & (y == 1)]))
            pk.append(m.predict(g[(folds == f) & (cat == kind)]))
        pr, pk = np.concatenate(pr), np.concatenate(pk)
        out[kind] = {"mean": float(pk.mean()), "share_ge_0.5": float(np.mean(pk >= 0.5)),
                     "auc_real_vs_kind": rfit.auc(np.r_[np.ones(len(pr)), np.zeros(len(pk))],
                                                  np.r_[pr, pk])}
    return out


def _calibration(win, bins: int = 10) -> dict[str, Any]:
    """Reliability of the out-of-fold windows: per bin of p the weighted share of real."""
    p, y, w = win["p_oof"].to_numpy(), win["real"].to_numpy(), win["weight"].to_numpy()
    edges = np.linspace(0, 1, bins + 1)
    idx = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
    rows = []
    for k in range(bins):
        m = idx == k
        if m.any():
            rows.append({"lo": float(edges[k]), "hi": float(edges[k + 1]), "n": int(m.sum()),
                         "mean_p": float(np.average(p[m], weights=w[m])),
                         "real_share": float(np.average(y[m], weights=w[m]))})
    brier = float(np.average((p - y) ** 2, weights=w))
    return {"bins": rows, "brier_weighted": brier,
            "prior": "equal: real and fake carry half the weight each"}


def _eps_sensitivity(win, searches, arr, folds, w, C, eps) -> dict[str, float]:
    y = win["real"].to_numpy()
    out = {}
    for e in sorted({1e-3, eps, 1e-2}):
        p, _, _ = rfit.fold_predict(features(win, searches, arr, e), y, folds, weight=w, C=C)
        out[f"{e:g}"] = rfit.auc(y, p)
    return out


def corpus_provenance(spec: CorpusSpec, dem: pd.DataFrame) -> dict[str, Any]:
    """What a model file records of its corpus: the recipe, every real DEM (file, region,
    type, sha256) and every fake (recipe and the sha256 of its heights), from the corpus's
    whole-DEM rows ``dem``."""
    return {
        "corpus": spec.to_dict(),
        "real_dems": [{"dem": e.dem, "file": f"{e.folder}/{e.file}", "region": e.region,
                       "terrain": e.terrain, "sha256": e.sha256} for e in spec.entries()],
        "fakes": [{**synth_recipe(k, s), "sha256_heights": h} for k, s, h in
                  dem.loc[dem.real == 0, ["category", "dem", "sha256"]].assign(
                      dem=lambda d: d["dem"].str.rsplit("-", n=1).str[1].astype(int))
                  .itertuples(index=False)],
    }


def _model(final, spec, name, searches, arr, results, best, C, losses, win, dem, extra,
           n_folds, eps) -> PTRMModel:
    real = win[win.real == 1]
    frac = np.hstack([fractions(real, searches), adjacency(real, arr)]) if arr \
        else fractions(real, searches)
    provenance = {
        "source": "ptrmgeo.realism.train (ptrmgeo realism train)",
        "created": "no timestamp, so that reruns give identical bytes (see the git log)",
        "estimator": ("scikit-learn LogisticRegression, L2 penalty on standardized log-ratio "
                      "features (folded back into the coefficients), sample weights: real and "
                      "fake half each, terrain types / fake kinds equal, DEMs equal within "
                      "their type"),
        "meaning": ("P(real | geomorphon class distributions at several search radii"
                    + (" and how clumped each class is" if arr else "")
                    + ") with equal prior for real and fake terrain; 0 = like fake terrain, "
                    "1 = like real terrain; not a perceptual score"),
        "C": C, "C_grid_log_loss": {str(k): v for k, v in losses.items()},
        **corpus_provenance(spec, dem),
        "windows": {"real": int(len(real)), "fake": int((win.real == 0).sum()),
                    "real_by_terrain": real.groupby("terrain").size().to_dict(),
                    "real_groups": sorted(set(real["group"])),
                    "fake_groups": sorted(set(win.loc[win.real == 0, "group"]))},
        "cv": {"scheme": (f"nested grouped {n_folds}-fold CV: whole region groups of real DEMs "
                          "(adjacent tiles together) and whole fake seeds per fold; C chosen "
                          "inside each training part by the same folds"),
               "candidates": results, "chosen": best, **extra},
        "real_dem_scores": {r.dem: {"terrain": r.terrain, "oof": round(float(r.p_oof), 4),
                                    "fit": round(float(r.p_fit), 4)}
                            for r in dem[dem.real == 1].itertuples()},
        "real_reference": {
            "note": "coverage fractions of every real training window (paper order, 10 per "
                    "geomorphon setting, primary first), then its adjacency shares (10 per "
                    "arrangement setting), used by ptrmgeo diagnose",
            "classes": list(PAPER_ORDER),
            "settings": [label(s) for s in searches],
            "arrangement": [label(s) for s in arr],
            "fractions": [[round(float(v), 6) for v in row] for row in frac],
        },
    }
    return rfit.to_model(final, rfit.normalization(eps), name=name,
                         geomorphon={**DEFAULT_GEOMORPHON, "search": int(searches[0])},
                         resolution=spec.target_res, provenance=provenance,
                         stack=[{"search": int(s)} for s in searches[1:]],
                         arrangement=[searches.index(s) for s in arr])
