"""Where a DEM's geomorphon class distribution falls among real terrain, and what to change.

The reference is the set of real training windows stored in a realism model's provenance
(``real_reference``; same scale and geomorphon setting as the model).  Per class:
the percentile of the DEM's coverage among the real windows, a z-score of its log
coverage (``ln(f + eps)``, ``eps`` the model's pseudo-count) and a verdict: ``too much``
above the ``hi`` percentile, ``too little`` below the ``lo`` one, else ``ok``.  A model
with arrangement features also gets one row per class and arrangement setting for how
clumped the class is (:func:`ptrmgeo.ptrm.adjacency.clumping`): ``too clumped`` above the
real range (the class in fewer, more compact patches), ``too scattered`` below it.  Each
row's push on the realism logit (coefficient x (feature - real mean feature)) says which
departures cost most.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_NAME, PAPER_ORDER
from ptrmgeo.ptrm.adjacency import CLUMP_PREFIX, clumping
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.ptrm.terrain import col as terrain_col

#: plural words for the diagnosis text
_PLURAL = {"depression": "depressions", "summit": "summits", "flat": "flats",
           "valley": "valleys", "ridge": "ridges", "hollow": "hollows", "spur": "spurs",
           "shoulder": "shoulders", "slope": "slope", "footslope": "footslopes"}


#: what the terrain features' rows are called in the summary sentence
TERRAIN_WORDS = {"rough": "cell-scale relief", "hurst_s": "short-range scale dependence",
                 "hurst_l": "long-range scale dependence", "aniso": "anisotropy",
                 "curv_skew": "valley-ridge curvature asymmetry",
                 "curv_skew4": "valley-ridge curvature asymmetry (smoothed)",
                 "hypso": "hypsometric integral", "pits": "closed-depression share",
                 "theta": "slope-area concavity", "hack": "Hack exponent"}
#: classes named as a mass ("too much slope"), the others are counted ("too many ridges")
_MASS = {"slope"}


def real_reference(model: PTRMModel) -> np.ndarray:
    """(n, model inputs) of the model's real training windows: fractions (paper order,
    10 per setting), then adjacency shares (10 per arrangement setting)."""
    ref = model.provenance.get("real_reference") or {}
    rows = ref.get("fractions")
    if not rows:
        raise InputError(f"model {model.name!r} carries no real reference windows "
                         "(train one with 'ptrmgeo realism train')")
    if list(ref.get("classes", PAPER_ORDER)) != list(PAPER_ORDER):
        raise InputError(f"model {model.name!r}: real reference classes are not in paper order")
    arr = np.asarray(rows, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != model.n_inputs:
        raise InputError(f"model {model.name!r}: real reference has {arr.shape[-1]} values per "
                         f"window, the model needs {model.n_inputs}")
    return arr


def _measures(model: PTRMModel, inputs: np.ndarray) -> np.ndarray:
    """What the table compares, per row: the coverage fractions, then the clumping of
    every class at every arrangement setting (last axis)."""
    k, nf = len(PAPER_ORDER), model.n_fractions
    eps = float(model.normalization.eps)
    parts = [inputs[..., :nf]]
    for j, i in enumerate(model.arrangement):
        parts.append(clumping(inputs[..., nf + j * k:nf + (j + 1) * k],
                              inputs[..., i * k:(i + 1) * k], eps))
    if model.terrain:  # height-based terrain features, as they are
        parts.append(inputs[..., model.n_inputs - len(model.terrain):])
    return np.concatenate(parts, axis=-1)


def _rows(model: PTRMModel) -> tuple[list[str], list[str], list[str], list[str]]:
    """(index, class, setting name, measure) of every row of the table."""
    names = setting_names(model)
    index = [n + (f"@{lab}" if lab else "") for lab in model.labels for n in PAPER_ORDER]
    classes = [n for _ in model.labels for n in PAPER_ORDER]
    settings = [s for s in names for _ in PAPER_ORDER]
    measure = ["coverage"] * len(index)
    for i in model.arrangement:
        lab = model.labels[i]
        index += [CLUMP_PREFIX + n + (f"@{lab}" if lab else "") for n in PAPER_ORDER]
        classes += list(PAPER_ORDER)
        settings += [f"clumping, {names[i]}"] * len(PAPER_ORDER)
        measure += ["clumping"] * len(PAPER_ORDER)
    index += [terrain_col(t) for t in model.terrain]
    classes += list(model.terrain)
    settings += ["terrain"] * len(model.terrain)
    measure += ["terrain"] * len(model.terrain)
    return index, classes, settings, measure


def setting_names(model: PTRMModel) -> list[str]:
    """Readable name of every geomorphon setting of a model ("search 3", "search 10")."""
    names = []
    for params, lab in zip(model.settings, model.labels, strict=True):
        names.append(f"search {params.search}" if not lab or lab.startswith("search")
                     and lab[6:].isdigit() else lab)
    return names


def diagnose(fractions: Any, model: PTRMModel | str = "realism-v1", *, lo: float = 5.0,
             hi: float = 95.0) -> pd.DataFrame:
    """Per-class (and per-setting) table for one DEM's fractions.

    ``fractions``: as :meth:`PTRMModel.score` takes them (for a stacked model also the
    ``<class>@<label>`` keys, for a model with arrangement features the ``adj_`` keys:
    :meth:`PTRMResult.model_inputs`).  Index: class names, ``<class>@<label>`` for stacked
    settings, ``clump_<class>[@<label>]`` for arrangement rows.  Columns: ``class``,
    ``setting``, ``measure`` (``coverage`` or ``clumping``), ``value`` (the coverage
    fraction or the clumping), ``fraction`` (coverage rows; NaN on clumping rows),
    ``real_median``, ``real_p05``/``real_p95`` (the ``lo``/``hi`` percentiles of the
    measure), ``percentile`` (share of real windows with less, ties half, 0..100), ``z``
    (of log coverage; of the clumping), ``verdict`` (too much / too little / ok; too
    clumped / too scattered / ok), ``logit_push`` (effect on the realism logit relative
    to the mean real window).  ``attrs``: ``score``, ``text``, ``n_real``, ``lo``,
    ``hi``, ``model``.
    """
    mdl = PTRMModel.load(model)
    ref = real_reference(mdl)
    mat, _, single = mdl.fractions_matrix(fractions)
    if not single:
        raise InputError("diagnose() takes the fractions of one DEM")
    index, classes, settings, measure = _rows(mdl)
    ref_m = _measures(mdl, ref)
    f = _measures(mdl, mat[0])
    coverage = np.asarray(measure) == "coverage"
    eps = float(getattr(mdl.normalization, "eps", 1e-3) or 1e-3)
    below = (ref_m < f).sum(axis=0)
    equal = (ref_m == f).sum(axis=0)
    pct = 100.0 * (below + 0.5 * equal) / ref_m.shape[0]
    logs = np.where(coverage, np.log(np.where(coverage, ref_m, 1.0) + eps), ref_m)
    sd = logs.std(axis=0)
    sd[sd == 0] = 1.0
    z = (np.where(coverage, np.log(np.where(coverage, f, 1.0) + eps), f)
         - logs.mean(axis=0)) / sd
    kind = np.asarray(measure)
    much = np.where(coverage, "too much", np.where(kind == "clumping", "too clumped",
                                                    "too high"))
    little = np.where(coverage, "too little", np.where(kind == "clumping", "too scattered",
                                                        "too low"))
    verdict = np.where(pct > hi, much, np.where(pct < lo, little, "ok"))
    df = pd.DataFrame({
        "class": classes, "setting": settings, "measure": measure, "value": f,
        "fraction": np.where(coverage, f, np.nan), "real_median": np.median(ref_m, axis=0),
        "real_p05": np.percentile(ref_m, lo, axis=0),
        "real_p95": np.percentile(ref_m, hi, axis=0),
        "percentile": pct, "z": z, "verdict": verdict,
        "logit_push": _logit_push(mdl, mat[0], ref, index),
    }, index=pd.Index(index, name="form"))
    score = float(mdl.score_array(mat)[0])
    df.attrs.update({"score": score, "n_real": int(ref.shape[0]), "lo": lo, "hi": hi,
                     "model": mdl.name, "text": summary_text(df, lo=lo, hi=hi)})
    return df


def _logit_push(model: PTRMModel, f: np.ndarray, ref: np.ndarray,
                index: list[str]) -> np.ndarray:
    g = model.features_array(f[None, :])[0]
    gm = model.features_array(ref).mean(axis=0)
    out = np.zeros(len(index))
    for k, n in enumerate(model.feature_names):
        out[index.index(n)] = model.coefficients.get(n, 0.0) * (g[k] - gm[k])
    return out


def reference_measures(model: PTRMModel | str) -> np.ndarray:
    """(real windows, rows of :func:`diagnose`) the real windows' value of every row."""
    mdl = PTRMModel.load(model)
    return _measures(mdl, real_reference(mdl))


def _join(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _words(df: pd.DataFrame, which: str, n_settings: int) -> tuple[list[str], list[str]]:
    """(mass classes, counted classes) with the given verdict, most costly first."""
    sub = df[df["verdict"] == which].sort_values("logit_push", kind="stable")
    by_class: dict[str, list[str]] = {}
    for _, r in sub.iterrows():
        by_class.setdefault(r["class"], []).append(r["setting"])
    mass, many = [], []
    for cls, sets in by_class.items():
        word = cls if cls in _MASS else _PLURAL[cls]
        if n_settings > 1 and len(sets) < n_settings:
            word += " at " + _join(sets)
        (mass if cls in _MASS else many).append(word)
    return mass, many


def summary_text(df: pd.DataFrame, *, lo: float = 5.0, hi: float = 95.0) -> str:
    """One sentence: which classes are outside the real range, in which direction.

    Classes are listed most costly first (by their push on the realism logit); with
    several geomorphon settings a class outside the range at only some of them says where.
    """
    df_all = df
    arrangement = df[df["measure"] == "clumping"] if "measure" in df else df.iloc[:0]
    df = df[df["measure"] == "coverage"] if "measure" in df else df
    n_settings = df["setting"].nunique() if "setting" in df else 1
    much_mass, much_many = _words(df, "too much", n_settings)
    little = _words(df, "too little", n_settings)
    little = little[0] + little[1]
    clumped, scattered = (
        [w for part in _words(arrangement.assign(setting=arrangement["setting"].str.replace(
            "clumping, ", "", regex=False)), which, arrangement["setting"].nunique())
         for w in part] for which in ("too clumped", "too scattered"))
    terrain = df_all[df_all["measure"] == "terrain"] if "measure" in df_all else df.iloc[:0]
    high = [TERRAIN_WORDS.get(c, c) for c in terrain.loc[terrain.verdict == "too high", "class"]]
    low = [TERRAIN_WORDS.get(c, c) for c in terrain.loc[terrain.verdict == "too low", "class"]]
    if not (much_mass or much_many or little or clumped or scattered or high or low):
        return (f"every class within the {lo:g}-{hi:g} percentile range of real terrain "
                "windows at this scale")
    parts = []
    if much_mass or much_many:
        words = ([f"too much {_join(much_mass)}"] if much_mass else []) + (
            [f"too many {_join(much_many)}"] if much_many else [])
        parts.append(f"{', '.join(words)} (more than {hi:g} % of real terrain windows)")
    if little:
        parts.append(f"too few {_join(little)} (fewer than {100 - lo:g} % of real terrain "
                     "windows)")
    if clumped:
        parts.append(f"{_join(clumped)} in more compact patches than in {hi:g} % of real "
                     "terrain windows")
    if scattered:
        parts.append(f"{_join(scattered)} more scattered than in {100 - lo:g} % of real "
                     "terrain windows")
    if high:
        parts.append(f"{_join(high)} higher than in {hi:g} % of real terrain windows")
    if low:
        parts.append(f"{_join(low)} lower than in {100 - lo:g} % of real terrain windows")
    return "; ".join(parts) + " at this scale"


def plot_diagnosis(df: pd.DataFrame, model: PTRMModel | str, path: str | Path, *,
                   title: str = "") -> Path:
    """Figure: the DEM's coverage per class over the real windows' distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = reference_measures(model)
    settings = list(dict.fromkeys(df["setting"])) if "setting" in df else [""]
    fig, axes = plt.subplots(len(settings), 1, figsize=(9, 3.2 * len(settings) + 1.0),
                             squeeze=False)
    colours = {"too much": "tab:red", "too little": "tab:blue", "ok": "tab:green",
               "too clumped": "tab:red", "too scattered": "tab:blue",
               "too high": "tab:red", "too low": "tab:blue"}
    start = 0
    for ax, setting in zip(axes[:, 0], settings, strict=True):
        n = int((df["setting"] == setting).sum()) if "setting" in df else len(PAPER_ORDER)
        cols = slice(start, start + n)
        start += n
        part = df.iloc[cols]
        pos = np.arange(n)
        terrain = setting == "terrain"
        vals = ref[:, cols]
        if terrain:  # features on their own scales: show each as its real percentile
            below = np.array([[np.mean(vals[:, k] < v) for k, v in enumerate(row)]
                              for row in vals])
            mine = part["percentile"].to_numpy() / 100.0
            vals = below
        ax.boxplot([vals[:, k] for k in pos], positions=pos, widths=0.6,
                   whis=(df.attrs.get("lo", 5.0), df.attrs.get("hi", 95.0)), showfliers=False)
        for k, (_, r) in enumerate(part.iterrows()):
            v = r["verdict"]
            y = mine[k] if terrain else r.get("value", r["fraction"])
            ax.scatter([k], [y], color=colours[v], zorder=3, s=40,
                       label=v if v not in ax.get_legend_handles_labels()[1] else None)
        names = (list(part["class"]) if terrain
                 else [BY_NAME[c].paper_name for c in part["class"]])
        ax.set_xticks(pos, names, rotation=30)
        clump = str(setting).startswith("clumping")
        ax.set_ylabel("terrain feature, percentile\nof real windows" if terrain else
                      f"{setting}" if clump else
                      f"coverage ({setting})" if setting else "coverage fraction")
        ax.legend(title=f"whiskers: {df.attrs.get('lo', 5.0):g}-{df.attrs.get('hi', 95.0):g} "
                        f"% of {ref.shape[0]} real windows", fontsize=8, title_fontsize=8,
                  loc="best")
    axes[0, 0].set_title(title or f"realism {df.attrs.get('score', float('nan')):.2f}: "
                         f"{df.attrs.get('text', '')}", fontsize=9, wrap=True)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
