"""The reproducible recipe behind ``realism-v3`` (``ptrmgeo realism train``, the default).

1. :func:`ptrmgeo.realism.corpus.build_corpus` with :data:`V3_KINDS` and terrain features:
   windows of the 40 real DEMs and of 18 fake families (the paper's six categories, three
   simple noises and nine families of :mod:`ptrmgeo.synth.constructions`), class and pair
   counts at search 3, 10 and 20 and the height-based terrain features.
2. Candidate feature sets (:data:`CANDIDATES`): ``realism-v2``'s geomorphon features, then
   each group of terrain features added.  Every candidate is scored by the *open-set*
   held-out protocol of :mod:`ptrmgeo.realism.open_set`: real rows by parts that never saw
   their region fold, fake rows by parts that never saw their family.  A group of terrain
   features is kept only if it raises the pooled leave-one-family-out AUC by more than
   :data:`GROUP_MARGIN`; among the kept, the best (to 3 decimals, ties to fewer features)
   is shipped.
3. For the shipped set: leave-one-terrain-type-out, calibration (reliability, ECE), per
   family / type / DEM tables.
4. The stacker's form (:data:`ptrmgeo.ptrm.typicality.STACK_FORMS`: the plain gate, or the
   gate with the discriminator tempered by typicality) for the shipped feature set: the one
   with the lowest highest held-out family mean among those that keep at least
   :data:`REAL_DEM_FLOOR` of the real DEMs at 0.5 or more (ties: the plain gate).  Checked
   nested: each family's mean under the form chosen without looking at that family.
5. The final parts on everything: discriminator (C by grouped CV), typicality on every
   real window, the stacker on the held-out (eta, log t) of step 2.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.model import DEFAULT_GEOMORPHON, PTRMModel
from ptrmgeo.ptrm.terrain import NAMES as TERRAIN_NAMES
from ptrmgeo.ptrm.terrain import col as terrain_col
from ptrmgeo.ptrm.typicality import STACK_FORMS, Typicality, sigmoid
from ptrmgeo.realism import fit as rfit
from ptrmgeo.realism import open_set
from ptrmgeo.realism.corpus import (
    FAMILY_KINDS,
    NOISE_KINDS,
    SYNTH_KINDS,
    TRANSFORM_KINDS,
    CorpusSpec,
    adjacency,
    build_corpus,
    fractions,
    label,
)
from ptrmgeo.realism.train import _fold_order, corpus_provenance, features

log = logging.getLogger(__name__)

MODEL_NAME = "realism-v3"
N_FOLDS = 6
#: every fake family of the v3 corpus
V3_KINDS: tuple[str, ...] = (*SYNTH_KINDS, *NOISE_KINDS, *FAMILY_KINDS, *TRANSFORM_KINDS)
#: geomorphon part (as realism-v2: search 3, 10, 20 and arrangement at 3)
SEARCHES: tuple[int, ...] = (3, 10, 20)
ARRANGEMENT: tuple[int, ...] = (3,)
#: terrain feature groups
DRAINAGE = ("pits", "theta", "hack")
TEXTURE = ("rough", "hurst_s", "hurst_l", "aniso", "curv_skew", "curv_skew4", "hypso")
CANDIDATES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("geomorphons (realism-v2 features)", ()),
    ("+ drainage", DRAINAGE),
    ("+ scale and texture", TEXTURE),
    ("+ drainage + scale and texture", DRAINAGE + TEXTURE),
)
#: a terrain group must raise the pooled leave-one-family-out AUC by this much
GROUP_MARGIN = 0.005
#: a stacker form must keep this share of the real DEMs (region held out) at P >= 0.5
REAL_DEM_FLOOR = 0.95


def v3_spec(**kw: Any) -> CorpusSpec:
    """The v3 corpus recipe (keyword arguments override fields of :class:`CorpusSpec`)."""
    return CorpusSpec(**{"kinds": V3_KINDS, "terrain": True, **kw})


@dataclass
class TrainResultV3:
    """The model plus everything the report shows."""

    model: PTRMModel
    windows: pd.DataFrame
    dems: pd.DataFrame
    candidates: dict[str, dict[str, Any]]
    spec: CorpusSpec
    extra: dict[str, Any] = field(default_factory=dict)


def design(corpus: pd.DataFrame, terrain: tuple[str, ...], eps: float = rfit.DEFAULT_EPS
           ) -> np.ndarray:
    """Feature matrix: realism-v2's geomorphon features, then the terrain features."""
    g = features(corpus, SEARCHES, ARRANGEMENT, eps)
    if not terrain:
        return g
    return np.hstack([g, corpus[[terrain_col(k) for k in terrain]].to_numpy(dtype=float)])


def _usable(df: pd.DataFrame) -> pd.Series:
    return df[[terrain_col(k) for k in TERRAIN_NAMES]].notna().all(axis=1)


def train_v3(spec: CorpusSpec | None = None, *, corpus: pd.DataFrame | None = None,
             name: str = MODEL_NAME, n_folds: int = N_FOLDS,
             candidates: tuple[tuple[str, tuple[str, ...]], ...] = CANDIDATES
             ) -> TrainResultV3:
    """Build the corpus (unless given), validate the candidates, fit the parts."""
    spec = spec or v3_spec()
    corpus = build_corpus(spec) if corpus is None else corpus
    ok = _usable(corpus)
    dropped = corpus.loc[~ok, ["dem", "scope", "row0", "col0"]]
    corpus = corpus[ok]
    win = corpus[corpus["scope"] == "window"].reset_index(drop=True)
    dem = corpus[corpus["scope"] == "dem"].reset_index(drop=True)
    y = win["real"].to_numpy()
    w = rfit.balanced_weights(y, win["terrain"].to_numpy(), win["dem"].to_numpy())
    order = _fold_order(win.assign(weight=w))
    folds = rfit.fold_ids(win["group"], y, n_folds, order=order)
    dem_order = order + sorted(set(dem.loc[dem.real == 1, "group"]) - set(order))
    dfolds = rfit.fold_ids(dem["group"], dem["real"].to_numpy(), n_folds, order=dem_order)
    win = win.assign(weight=w, fold=folds)
    dem = dem.assign(fold=dfolds)
    results: dict[str, dict[str, Any]] = {}
    held: dict[str, open_set.HeldOut] = {}
    for lab, terr in candidates:
        g, gd = design(win, terr), design(dem, terr)
        C, _ = rfit.choose_C_folds(g, y, folds, w)
        ho = open_set.held_out(win, dem, g, gd, C=C)
        held[lab] = ho
        results[lab] = {"terrain": list(terr), "n_features": int(g.shape[1]), "C": C,
                        "shipped": False, **open_set.metrics(win, dem, ho)}
        log.info("%s: pooled LOFO AUC %.4f, max family mean %.3f, real DEMs >= 0.5 %.0f%%",
                 lab, results[lab]["auc_pooled_lofo"], results[lab]["max_family_mean"],
                 100 * results[lab]["real_dems_ge_0.5"])
    best = choose(results)
    results[best]["shipped"] = True
    terr = tuple(results[best]["terrain"])
    g, gd = design(win, terr), design(dem, terr)
    C = results[best]["C"]
    stacked = {f: open_set.restack(win, dem, held[best], form=f) for f in STACK_FORMS}
    by_form = {f: open_set.metrics(win, dem, h) for f, h in stacked.items()}
    form = choose_form(by_form)
    ho = stacked[form]
    log.info("stacker: %s (highest family mean %s)", form,
             {f: round(m["max_family_mean"], 3) for f, m in by_form.items()})
    final = rfit.fit_logit(g, y, C=C, weight=w)
    typ = Typicality.fit(g[y == 1], win.loc[y == 1, "group"].to_numpy())
    stacker = open_set.Stacker.fit(ho.eta, ho.log_t, y, w, form=form)
    win = win.assign(eta_oof=ho.eta, log_t_oof=ho.log_t, p_oof=ho.p,
                     p_fit=stacker(final.decision(g), typ.log_p(g)))
    dem = dem.assign(eta_oof=ho.eta_dem, log_t_oof=ho.log_t_dem, p_oof=ho.p_dem,
                     p_fit=stacker(final.decision(gd), typ.log_p(gd)))
    lotto = open_set.held_out(win, dem, g, gd, C=C, by="terrain", form=form)
    extra = {"lotto": _lotto(win, dem, lotto),
             "stacker_forms": _forms_record(by_form, form),
             "shipped": by_form[form],
             "calibration": open_set.calibration(y, ho.p, w),
             "calibration_discriminator_only": open_set.calibration(
                 y, sigmoid(ho.eta), w),
             "dropped_rows": dropped.astype(str).to_dict(orient="records")}
    model = _model(final, typ, stacker, spec, name, terr, results, best, C, win, dem, extra,
                   n_folds)
    return TrainResultV3(model=model, windows=win, dems=dem, candidates=results, spec=spec,
                         extra=extra)


def choose(results: dict[str, dict[str, Any]]) -> str:
    """The shipped candidate (module docstring, step 2)."""
    base = next(k for k in results if not results[k]["terrain"])
    floor = results[base]["auc_pooled_lofo"] + GROUP_MARGIN
    kept = [k for k in results if not results[k]["terrain"]
            or results[k]["auc_pooled_lofo"] > floor]
    for k in results:
        results[k]["beats_geomorphons"] = k in kept and bool(results[k]["terrain"])
    return max(kept, key=lambda k: (round(results[k]["auc_pooled_lofo"], 3),
                                    -results[k]["n_features"]))


def choose_form(by_form: dict[str, dict[str, Any]], *, without: str | None = None) -> str:
    """The stacker form (module docstring, step 4); ``without``: judged without that
    family's figures (the nested check)."""
    def worst(m: dict[str, Any]) -> float:
        return max(v for f, v in m["family_mean"].items() if f != without)

    ok = [f for f in STACK_FORMS if by_form[f]["real_dems_ge_0.5"] >= REAL_DEM_FLOOR]
    return min(ok or ["gate"], key=lambda f: (round(worst(by_form[f]), 3),
                                              STACK_FORMS.index(f)))


def _forms_record(by_form: dict[str, dict[str, Any]], chosen: str) -> dict[str, Any]:
    """Every form's headline figures, the choice, and the nested check."""
    keys = ("auc_pooled_lofo", "max_family_mean", "real_dems_ge_0.5", "real_windows_ge_0.5",
            "log_loss")
    fams = sorted(by_form[chosen]["family_mean"])
    nested = {f: by_form[choose_form(by_form, without=f)]["family_mean"][f] for f in fams}
    return {"chosen": chosen,
            "forms": {f: {k: m[k] for k in keys} for f, m in by_form.items()},
            "nested_family_mean": nested,
            "nested_forms": {f: choose_form(by_form, without=f) for f in fams}}


def _lotto(win: pd.DataFrame, dem: pd.DataFrame, ho: open_set.HeldOut) -> dict[str, Any]:
    """Leave one terrain type out: the held-out figures of each real terrain type."""
    out = {}
    y = win["real"].to_numpy()
    for t in sorted(set(win.loc[win.real == 1, "terrain"])):
        sel = (y == 1) & (win["terrain"].to_numpy() == t)
        dsel = (dem["real"].to_numpy() == 1) & (dem["terrain"].to_numpy() == t)
        pd_ = ho.p_dem[dsel]
        out[t] = {"windows": int(sel.sum()), "dems": int(dsel.sum()),
                  "mean_window": float(ho.p[sel].mean()),
                  "dems_ge_0.5": float(np.mean(pd_ >= 0.5)) if pd_.size else float("nan"),
                  "dem_scores": {d: round(float(v), 4) for d, v in
                                 zip(dem.loc[dsel, "dem"], pd_, strict=True)}}
    return out


def _model(final, typ, stacker, spec, name, terr, results, best, C, win, dem, extra,
           n_folds) -> PTRMModel:
    real = win[win.real == 1]
    frac = np.hstack([fractions(real, SEARCHES), adjacency(real, ARRANGEMENT),
                      real[[terrain_col(t) for t in terr]].to_numpy(dtype=float)])
    provenance = {
        "source": "ptrmgeo.realism.train_v3 (ptrmgeo realism train)",
        "created": "no timestamp, so that reruns give identical bytes (see the git log)",
        "estimator": ("discriminator: scikit-learn LogisticRegression, L2, standardized "
                      "features folded back into the coefficients, weights: real and fake half "
                      "each, terrain types / fake families equal, DEMs equal within their "
                      "type; typicality: k-th-nearest-real-window distance as a leave-region-"
                      "out p-value; stacker: logistic regression on the held-out (eta, log t)"),
        "meaning": ("P(real | geomorphon class distributions at three search radii, how "
                    "clumped each class is"
                    + (", and the height-based terrain features " + ", ".join(terr)
                       if terr else "")
                    + ", and how typical of real terrain it is) with equal prior for real "
                    "and fake terrain; 0 = like fake terrain, 1 = like real terrain"),
        "C": C,
        **corpus_provenance(spec, dem),
        "windows": {"real": int(len(real)), "fake": int((win.real == 0).sum()),
                    "real_by_terrain": real.groupby("terrain").size().to_dict(),
                    "fake_by_family": win[win.real == 0].groupby("category").size().to_dict()},
        "cv": {"scheme": (f"open-set held out: real rows by parts fitted without their region "
                          f"fold ({n_folds} folds of whole region groups), fake rows by parts "
                          "fitted without their family (discriminator, typicality calibration "
                          "and stacker alike)"),
               "candidates": results, "chosen": best, **extra},
        "real_dem_scores": {r.dem: {"terrain": r.terrain, "oof": round(float(r.p_oof), 4),
                                    "fit": round(float(r.p_fit), 4),
                                    "typicality_oof": round(float(np.exp(r.log_t_oof)), 4)}
                            for r in dem[dem.real == 1].itertuples()},
        "real_reference": {
            "note": "coverage fractions of every real training window (paper order, 10 per "
                    "geomorphon setting, primary first), then its adjacency shares (10 per "
                    "arrangement setting), then its terrain features, used by ptrmgeo "
                    "diagnose",
            "classes": list(PAPER_ORDER),
            "settings": [label(s) for s in SEARCHES],
            "arrangement": [label(s) for s in ARRANGEMENT],
            "fractions": [[round(float(v), 6) for v in row] for row in frac],
        },
    }
    model = rfit.to_model(final, rfit.normalization(), name=name,
                          geomorphon={**DEFAULT_GEOMORPHON, "search": int(SEARCHES[0])},
                          resolution=spec.target_res, provenance=provenance,
                          stack=[{"search": int(s)} for s in SEARCHES[1:]],
                          arrangement=[SEARCHES.index(s) for s in ARRANGEMENT], terrain=terr)
    sample = spec.terrain_sample() if terr else None
    return PTRMModel.from_dict({**model.to_dict(),
                                "terrain_sample": sample.to_dict() if sample else {},
                                "open_set": {"typicality": typ.to_dict(),
                                             "stacker": stacker.to_dict()}}, source=name)

