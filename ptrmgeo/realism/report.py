"""Validation report of a realism model: Markdown plus PNG figures (ROC, calibration, ...)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.realism.train import TrainResult


def _figures(res: TrainResult, outdir: Path, stem: str) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.metrics import roc_curve

    sub = res.corpus
    y, p = sub["real"].to_numpy(), sub["p_oof"].to_numpy()
    ok = np.isfinite(p)
    figs: dict[str, str] = {}

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    fpr, tpr, _ = roc_curve(y[ok], p[ok])
    chosen = res.model.provenance["cv"]["chosen"]
    ax.plot(fpr, tpr, label=f"{chosen}, AUC {res.candidates[chosen]['nested_auc']:.3f}")
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("false positive rate (synthetic called real)")
    ax.set_ylabel("true positive rate (real called real)")
    ax.set_title("out-of-fold ROC (grouped nested CV)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    figs["roc"] = _save(fig, outdir / f"{stem}_roc.png")

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    bins = np.linspace(0, 1, 6)
    idx = np.clip(np.digitize(p[ok], bins) - 1, 0, len(bins) - 2)
    mp = [p[ok][idx == k].mean() for k in range(len(bins) - 1) if (idx == k).any()]
    fr = [y[ok][idx == k].mean() for k in range(len(bins) - 1) if (idx == k).any()]
    nn = [(idx == k).sum() for k in range(len(bins) - 1) if (idx == k).any()]
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.plot(mp, fr, "o-")
    for a, b, n in zip(mp, fr, nn, strict=True):
        ax.annotate(str(n), (a, b), fontsize=7, xytext=(3, -8), textcoords="offset points")
    ax.set_xlabel("mean predicted realism (out-of-fold)")
    ax.set_ylabel("share of real windows")
    ax.set_title("calibration (5 bins, labels = windows)", fontsize=9)
    fig.tight_layout()
    figs["calibration"] = _save(fig, outdir / f"{stem}_calibration.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    cats = list(dict.fromkeys(sub.sort_values("real", ascending=False)["category"]))
    ax.boxplot([sub.loc[sub.category == c, "p_oof"].dropna() for c in cats], widths=0.6)
    ax.set_xticks(np.arange(1, len(cats) + 1), cats)
    ax.set_ylabel("out-of-fold realism")
    ax.set_title("per category (windows; real left, synthetic right)", fontsize=9)
    fig.tight_layout()
    figs["categories"] = _save(fig, outdir / f"{stem}_categories.png")
    return figs


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def write_report(res: TrainResult, path: str | Path,
                 extra: pd.DataFrame | None = None) -> Path:
    """Write ``path`` (.md) and its figures beside it; ``extra``: scores of held-out DEMs."""
    path = Path(path)
    figs = _figures(res, path.parent, path.stem)
    m, prov = res.model, res.model.provenance
    sub = res.corpus
    lines = [f"# Realism model `{m.name}`: validation", "",
             f"Created {prov.get('created', '')} by `ptrmgeo realism train`.", "",
             "## What it is", "",
             f"- Score: {prov['meaning']}.",
             f"- Estimator: {prov['estimator']}; C = {prov['C']:g} (grouped CV log loss).",
             f"- Features: {m.normalization.reference.get('description', '')} for the nine "
             f"classes other than {m.normalization.reference_class} (sum-to-one removed).",
             f"- Geomorphons: skip {m.geomorphon['skip']}, flat {m.geomorphon['flat']}°, "
             f"at {m.resolution:g} m per cell.",
             "- Geomorphon settings: " + ", ".join(
                 f"search {p['search']}" for p in m.settings) + " (features of each).",
             f"- Training windows: {prov['windows']['real']} real from "
             f"{len(prov['windows']['real_groups'])} DEMs, {prov['windows']['synthetic']} "
             f"synthetic from {len(res.spec.kinds)} generators x {len(res.spec.seeds)} seeds; "
             f"windows of {res.spec.window} x {res.spec.window} cells "
             f"({res.spec.window * res.spec.target_res / 1000:g} km), real step "
             f"{res.spec.step}, synthetic step {res.spec.synth_step}.", "",
             "## Cross-validation", "", prov["cv"]["scheme"] + ".", "",
             "| features | nested AUC | log loss | shipped |", "|---|---|---|---|"]
    for k, v in res.candidates.items():
        lines.append(f"| {k} | {v['nested_auc']:.3f} | {v['nested_log_loss']:.3f} | "
                     f"{'yes' if v['shipped'] else ''} |")
    chosen = prov["cv"]["chosen"]
    sens = prov["cv"].get("eps_sensitivity_nested_auc", {})
    lines += ["", f"Shipped: **{chosen}** (best nested AUC; ties would go to fewer radii). "
              "The AUCs of the three candidates are themselves a selection on the same CV "
              "(3 options), so the shipped AUC is slightly optimistic.", ""]
    if sens:
        lines += [f"Pseudo-count sensitivity (nested AUC of {chosen}; {m.normalization.eps:g} "
                  "was fixed beforehand): "
                  + ", ".join(f"eps {k}: {v:.3f}" for k, v in sens.items()), ""]
    lines += ["Coefficients (raw log-ratio features, logit scale):", "",
              "| feature | coefficient |", "|---|---|",
              f"| intercept | {m.intercept:.3f} |"]
    lines += [f"| {k} | {v:.3f} |" for k, v in m.coefficients.items()]
    lines += ["",
              f"AUC of real vs each generator ({chosen}, out-of-fold):", "",
              "| generator | AUC |", "|---|---|"]
    for k, v in res.candidates[chosen]["auc_by_kind"].items():
        lines.append(f"| {k} | {v:.3f} |")
    lines += ["", f"![ROC]({figs['roc']})", f"![calibration]({figs['calibration']})", "",
              "## Per category and per source DEM (out-of-fold)", "",
              "| category | windows | mean | min | max |", "|---|---|---|---|---|"]
    for c, g in sub.groupby("category", sort=False):
        lines.append(f"| {c} | {len(g)} | {g.p_oof.mean():.3f} | {g.p_oof.min():.3f} | "
                     f"{g.p_oof.max():.3f} |")
    lines += ["", "| real DEM | category | windows | mean out-of-fold realism |",
              "|---|---|---|---|"]
    for d, g in sub[sub.real == 1].groupby("dem", sort=False):
        lines.append(f"| {d} | {g.category.iloc[0]} | {len(g)} | {g.p_oof.mean():.3f} |")
    syn = sub[sub.real == 0]
    piv = syn.pivot_table(index="group", columns="category", values="p_oof", aggfunc="mean")
    piv = piv[[k for k in res.spec.kinds if k in piv.columns]]
    lines += ["", "Synthetic, mean out-of-fold realism per held-out seed group (XN white-noise "
              "sd by seed: 5, 20, 50, 200, 500 m):", "",
              "| group | " + " | ".join(piv.columns) + " |",
              "|---|" + "---|" * len(piv.columns)]
    for grp, r in piv.iterrows():
        lines.append(f"| {grp} | " + " | ".join(f"{v:.3f}" for v in r.to_numpy()) + " |")
    n_real, n = int(sub.real.sum()), len(sub)
    lines += ["", f"Calibration: with balanced class weights the probabilities assume a 50/50 "
              f"prior, while the corpus is {n_real / n:.0%} real ({n_real} of {n} windows); "
              "a bin's share of real windows is read against that.", "",
              f"![categories]({figs['categories']})", ""]
    if extra is not None and len(extra):
        lines += ["## Bundled DEMs not used for training (whole DEM, final model)", "",
                  "| DEM | realism | note |", "|---|---|---|"]
        for _, r in extra.iterrows():
            lines.append(f"| {r['dem']} | {r['realism']:.3f} | {r['note']} |")
        lines.append("")
    lines += ["## Limits", "",
              "- It has seen only the real terrain of the bundled DEMs: "
              + ", ".join(prov["windows"]["real_groups"]) + " (glacial, fluvial, one plain; no "
              "aeolian, coastal, volcanic, karst or desert terrain). Scores on other terrain "
              "types are extrapolation.",
              "- The real windows are dominated by three 1° SRTM tiles (Pyrenees, Franconia, "
              "Kangchenjunga); the small DEMs give one window each. Leave-one-DEM-out is a "
              "harsh test with so few DEMs (a held-out terrain type may be unseen).",
              "- Synthetic terrain is only what ptrmgeo.synth generates with default "
              "parameters (plus i.i.d. white noise, XN, as the simplest fake); other "
              "generators or tuned parameters may fool it. A linear logit extrapolates: a "
              "class distribution far outside everything seen can still score high, so "
              "read the score together with `ptrmgeo diagnose`.",
              "- Calibrated at 200 m cells and 25.6 km windows; other scales give other "
              "geomorphon distributions. Geomorphons are local: spatial arrangement "
              "(drainage networks) is not seen.",
              "- The score is P(real) with equal priors, not a perceptual score; it is not "
              "comparable with the paper's PTRM.", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
