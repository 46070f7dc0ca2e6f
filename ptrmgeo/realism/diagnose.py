"""Where a DEM's geomorphon class distribution falls among real terrain, and what to change.

The reference is the set of real training windows stored in a realism model's provenance
(``real_reference``; same scale and geomorphon setting as the model).  Per class:
the percentile of the DEM's coverage among the real windows, a z-score of its log
coverage (``ln(f + eps)``, ``eps`` the model's pseudo-count) and a verdict: ``too much``
above the ``hi`` percentile, ``too little`` below the ``lo`` one, else ``ok``.  Each
class's push on the realism logit (coefficient x (feature - real mean feature)) says
which departures cost most.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_NAME, PAPER_ORDER
from ptrmgeo.ptrm.model import PTRMModel, fractions_matrix

#: plural words for the diagnosis text
_PLURAL = {"depression": "depressions", "summit": "summits", "flat": "flats",
           "valley": "valleys", "ridge": "ridges", "hollow": "hollows", "spur": "spurs",
           "shoulder": "shoulders", "slope": "slope", "footslope": "footslopes"}


#: classes named as a mass ("too much slope"), the others are counted ("too many ridges")
_MASS = {"slope"}


def real_reference(model: PTRMModel) -> np.ndarray:
    """(n, 10) fractions (paper order) of the model's real training windows."""
    ref = model.provenance.get("real_reference") or {}
    rows = ref.get("fractions")
    if not rows:
        raise InputError(f"model {model.name!r} carries no real reference windows "
                         "(train one with 'ptrmgeo realism train')")
    if list(ref.get("classes", PAPER_ORDER)) != list(PAPER_ORDER):
        raise InputError(f"model {model.name!r}: real reference classes are not in paper order")
    return np.asarray(rows, dtype=float)


def diagnose(fractions: Any, model: PTRMModel | str = "realism-v1", *, lo: float = 5.0,
             hi: float = 95.0) -> pd.DataFrame:
    """Per-class table for one DEM's fractions (Series/dict/array as ``PTRMModel.score``).

    Index: paper names.  Columns: ``fraction``, ``real_median``, ``real_p05``,
    ``real_p95`` (the ``lo``/``hi`` percentiles), ``percentile`` (share of real windows
    with less coverage, ties half, 0..100), ``z`` (log coverage), ``verdict``
    (too much / too little / ok), ``logit_push`` (effect on the realism logit relative
    to the mean real window).  ``attrs``: ``score``, ``text``, ``n_real``, ``lo``, ``hi``.
    """
    mdl = PTRMModel.load(model)
    ref = real_reference(mdl)
    mat, _, single = fractions_matrix(fractions)
    if not single:
        raise InputError("diagnose() takes the fractions of one DEM")
    f = mat[0]
    eps = float(getattr(mdl.normalization, "eps", 1e-3) or 1e-3)
    below = (ref < f).sum(axis=0)
    equal = (ref == f).sum(axis=0)
    pct = 100.0 * (below + 0.5 * equal) / ref.shape[0]
    logs = np.log(ref + eps)
    sd = logs.std(axis=0)
    sd[sd == 0] = 1.0
    z = (np.log(f + eps) - logs.mean(axis=0)) / sd
    verdict = np.where(pct > hi, "too much", np.where(pct < lo, "too little", "ok"))
    push = _logit_push(mdl, f, ref)
    df = pd.DataFrame({
        "fraction": f, "real_median": np.median(ref, axis=0),
        "real_p05": np.percentile(ref, lo, axis=0), "real_p95": np.percentile(ref, hi, axis=0),
        "percentile": pct, "z": z, "verdict": verdict, "logit_push": push,
    }, index=pd.Index(PAPER_ORDER, name="form"))
    score = float(mdl.score_array(mat)[0])
    df.attrs.update({"score": score, "n_real": int(ref.shape[0]), "lo": lo, "hi": hi,
                     "model": mdl.name, "text": summary_text(df, lo=lo, hi=hi)})
    return df


def _logit_push(model: PTRMModel, f: np.ndarray, ref: np.ndarray) -> np.ndarray:
    names = model.normalization.feature_names
    g = model.features_array(f[None, :])[0]
    gm = model.features_array(ref).mean(axis=0)
    out = np.zeros(len(PAPER_ORDER))
    for k, n in enumerate(names):
        out[PAPER_ORDER.index(n)] = model.coefficients.get(n, 0.0) * (g[k] - gm[k])
    return out


def _join(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def summary_text(df: pd.DataFrame, *, lo: float = 5.0, hi: float = 95.0) -> str:
    """One sentence: which classes are outside the real range, in which direction.

    Classes are listed most costly first (by their push on the realism logit).
    """
    order = df.sort_values("logit_push").index
    much = [n for n in order if df.loc[n, "verdict"] == "too much"]
    little = [n for n in order if df.loc[n, "verdict"] == "too little"]
    if not much and not little:
        return (f"every class within the {lo:g}-{hi:g} percentile range of real terrain "
                "windows at this scale")
    parts = []
    if much:
        mass = [n for n in much if n in _MASS]
        many = [n for n in much if n not in _MASS]
        words = ([f"too much {_join(mass)}"] if mass else []) + (
            [f"too many {_join([_PLURAL[n] for n in many])}"] if many else [])
        parts.append(f"{', '.join(words)} (more than {hi:g} % of real terrain windows)")
    if little:
        parts.append(f"too few {_join([_PLURAL[n] for n in little])} (fewer than "
                     f"{100 - lo:g} % of real terrain windows)")
    return "; ".join(parts) + " at this scale"


def plot_diagnosis(df: pd.DataFrame, model: PTRMModel | str, path: str | Path, *,
                   title: str = "") -> Path:
    """Figure: the DEM's coverage per class over the real windows' distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mdl = PTRMModel.load(model)
    ref = real_reference(mdl)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    pos = np.arange(len(PAPER_ORDER))
    ax.boxplot([ref[:, k] for k in pos], positions=pos, widths=0.6, whis=(5, 95),
               showfliers=False)
    colours = {"too much": "tab:red", "too little": "tab:blue", "ok": "tab:green"}
    for k, n in enumerate(PAPER_ORDER):
        v = df.loc[n, "verdict"]
        ax.scatter([k], [df.loc[n, "fraction"]], color=colours[v], zorder=3, s=40,
                   label=v if v not in ax.get_legend_handles_labels()[1] else None)
    ax.set_xticks(pos, [BY_NAME[n].paper_name for n in PAPER_ORDER], rotation=30)
    ax.set_ylabel("coverage fraction")
    ax.set_title(title or f"realism {df.attrs.get('score', float('nan')):.2f}: "
                 f"{df.attrs.get('text', '')}", fontsize=9, wrap=True)
    ax.legend(title=f"whiskers: 5-95 % of {ref.shape[0]} real windows", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
