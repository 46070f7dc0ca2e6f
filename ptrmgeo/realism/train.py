"""The reproducible recipe behind the shipped realism model (``ptrmgeo realism train``).

1. :func:`ptrmgeo.realism.corpus.build_corpus`: windows of the bundled real DEMs and of
   every synthetic generator (seeded), geomorphons at every candidate search radius.
2. For each candidate feature set (search 3, search 10, both stacked) the nested grouped
   cross-validation AUC (leave one real DEM / one synthetic seed out; C chosen inside).
3. The shipped model uses the candidate with the best nested AUC (ties: fewer radii, then
   the smaller radius); a stacked candidate becomes a model with ``stack`` settings.
   The pseudo-count is fixed beforehand (:data:`ptrmgeo.realism.fit.DEFAULT_EPS`); the
   nested AUC of the chosen features at other pseudo-counts is recorded as sensitivity.
4. The final fit on all windows, with C chosen by grouped CV, saved as a logistic-link
   :class:`PTRMModel` whose provenance holds the corpus recipe, the CV results and the
   real windows' fractions (the reference :mod:`ptrmgeo.realism.diagnose` compares with).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.model import DEFAULT_GEOMORPHON, PTRMModel
from ptrmgeo.realism import fit as rfit
from ptrmgeo.realism.corpus import CorpusSpec, build_corpus, fractions_of

log = logging.getLogger(__name__)

MODEL_NAME = "realism-v1"


@dataclass
class TrainResult:
    """The model plus everything the report shows."""

    model: PTRMModel
    corpus: pd.DataFrame  #: windows of the chosen search radius, with out-of-fold ``p_oof``
    candidates: dict[str, dict[str, Any]]  #: per feature set: nested AUC, log loss, ...
    spec: CorpusSpec


def _features(corpus: pd.DataFrame, searches: tuple[int, ...], norm) -> tuple:
    blocks, sub = [], None
    for s in searches:
        f, rows = fractions_of(corpus, s)
        blocks.append(norm.apply(f))
        if sub is None:
            sub = rows
        elif not (sub[["dem", "row0", "col0"]].to_numpy() == rows[["dem", "row0", "col0"]]
                  .to_numpy()).all():
            raise RuntimeError("windows differ between search radii")
    return np.hstack(blocks), sub


def train(spec: CorpusSpec | None = None, *, eps: float = rfit.DEFAULT_EPS,
          reference_class: str = rfit.DEFAULT_REFERENCE, name: str = MODEL_NAME,
          corpus: pd.DataFrame | None = None,
          sensitivity_eps: tuple[float, ...] = (1e-3, 1e-2)) -> TrainResult:
    """Build the corpus (unless given), validate the candidates, fit and return the model."""
    spec = spec or CorpusSpec()
    corpus = build_corpus(spec) if corpus is None else corpus
    norm = rfit.normalization(eps, reference_class)
    candidates: dict[str, dict[str, Any]] = {}
    oof: dict[str, np.ndarray] = {}
    sets = [(f"search {s}", (s,)) for s in spec.searches]
    if len(spec.searches) > 1:
        sets.append(("search " + " + ".join(map(str, spec.searches)), tuple(spec.searches)))
    for label, searches in sets:
        g, sub = _features(corpus, searches, norm)
        y, groups = sub["real"].to_numpy(), sub["group"].to_numpy()
        p = rfit.oof_predict(g, y, groups, C=None)
        oof[label] = p
        candidates[label] = {
            "searches": list(searches), "nested_auc": rfit.auc(y, p),
            "nested_log_loss": rfit.log_loss(y, p), "shipped": False,
            "auc_by_kind": {k: rfit.auc(np.r_[y[y == 1], y[sub.category == k]],
                                        np.r_[p[y == 1], p[sub.category == k]])
                            for k in spec.kinds},
        }
        log.info("%s: nested grouped-CV AUC %.3f", label, candidates[label]["nested_auc"])
    best = max(candidates, key=lambda k: (round(candidates[k]["nested_auc"], 3),
                                          -len(candidates[k]["searches"]),
                                          -candidates[k]["searches"][0]))
    candidates[best]["shipped"] = True
    searches = tuple(candidates[best]["searches"])
    g, sub = _features(corpus, searches, norm)
    y, groups = sub["real"].to_numpy(), sub["group"].to_numpy()
    sensitivity = {}
    for e in sensitivity_eps:
        ge, _ = _features(corpus, searches, rfit.normalization(e, reference_class))
        sensitivity[f"{e:g}"] = rfit.auc(y, rfit.oof_predict(ge, y, groups, C=None))
    sensitivity[f"{eps:g}"] = candidates[best]["nested_auc"]
    C, losses = rfit.choose_C(g, y, groups)
    final = rfit.fit_logit(g, y, C=C)
    sub = sub.assign(p_oof=oof[best], p_fit=final.predict(g))
    frac = np.hstack([fractions_of(corpus, s)[0] for s in searches])
    real = frac[y == 1]
    provenance = {
        "source": "ptrmgeo.realism.train (ptrmgeo realism train)",
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "estimator": ("scikit-learn LogisticRegression, L2 penalty on standardized log-ratio "
                      "features (folded back into the coefficients), class_weight=balanced"),
        "meaning": ("P(real | geomorphon class distribution) with equal prior for real and "
                    "synthetic, learned from the bundled real DEMs vs every ptrmgeo.synth "
                    "generator; 0 = like synthetic terrain, 1 = like real terrain"),
        "C": C, "C_grid_log_loss": {str(k): v for k, v in losses.items()},
        "corpus": spec.to_dict(),
        "windows": {"real": int(y.sum()), "synthetic": int((y == 0).sum()),
                    "real_groups": sorted(set(groups[y == 1].tolist())),
                    "synthetic_groups": sorted(set(groups[y == 0].tolist()))},
        "cv": {"scheme": "nested leave-one-group-out (group = real source DEM or synthetic "
                         "seed); C chosen inside each training fold by the same grouped CV",
               "candidates": candidates, "chosen": best,
               "eps_sensitivity_nested_auc": dict(sorted(sensitivity.items(),
                                                         key=lambda kv: float(kv[0]))),
               "per_category_oof": sub.groupby("category")["p_oof"].mean().round(4).to_dict()},
        "real_reference": {
            "note": "coverage fractions of every real training window (paper order, 10 per "
                    "geomorphon setting, primary first), used by ptrmgeo diagnose",
            "classes": list(PAPER_ORDER),
            "settings": [f"search{s}" for s in searches],
            "fractions": [[round(float(v), 6) for v in row] for row in real],
        },
    }
    model = rfit.to_model(final, norm, name=name,
                          geomorphon={**DEFAULT_GEOMORPHON, "search": int(searches[0])},
                          resolution=spec.target_res, provenance=provenance,
                          stack=[{"search": int(s)} for s in searches[1:]])
    return TrainResult(model=model, corpus=sub, candidates=candidates, spec=spec)
