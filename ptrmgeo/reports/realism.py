"""Validation report of a realism model: Markdown plus PNG figures (ROC, calibration, ...)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.realism.corpus import ERODED, NOISE_BASED, real_entries
from ptrmgeo.realism.train import TrainResult


def _figures(res: TrainResult, outdir: Path, stem: str) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sub = res.windows
    y, p = sub["real"].to_numpy(), sub["p_oof"].to_numpy()
    ok = np.isfinite(p)
    figs: dict[str, str] = {}

    chosen = res.model.provenance["cv"]["chosen"]
    figs["roc"] = _roc(y[ok], [(p[ok], f"{chosen}, AUC {res.candidates[chosen]['auc_all']:.3f}")],
                       outdir / f"{stem}_roc.png", size=4.5, fake="synthetic",
                       title="out-of-fold ROC (grouped nested CV)")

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
    ax.set_xticks(np.arange(1, len(cats) + 1), cats, rotation=40, ha="right", fontsize=8)
    ax.set_ylabel("out-of-fold realism")
    ax.set_title("per category (windows; real left, synthetic right)", fontsize=9)
    fig.tight_layout()
    figs["categories"] = _save(fig, outdir / f"{stem}_categories.png")
    return figs


def _roc(y: np.ndarray, curves: list[tuple[np.ndarray, str]], path: Path, *, size: float,
         fake: str, title: str) -> str:
    """An ROC figure of the scores ``curves`` ((score, label) pairs) against labels ``y``."""
    import matplotlib.pyplot as plt
    from sklearn.metrics import roc_curve

    fig, ax = plt.subplots(figsize=(size, size))
    for q, lab in curves:
        fpr, tpr, _ = roc_curve(y, q)
        ax.plot(fpr, tpr, label=lab)
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel(f"false positive rate ({fake} called real)")
    ax.set_ylabel("true positive rate (real called real)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _f(v: float, nd: int = 3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def _md(rows: list[list[str]], columns: list[str]) -> list[str]:
    """Lines of a Markdown table (``DataFrame.to_markdown``) of pre-formatted cells."""
    table = pd.DataFrame(rows, columns=columns).to_markdown(index=False,
                                                             disable_numparse=True)
    return table.splitlines()


def write_report(res: TrainResult, path: str | Path) -> Path:
    """Write ``path`` (.md, the model card's validation page) and its figures beside it."""
    path = Path(path)
    figs = _figures(res, path.parent, path.stem)
    m, prov = res.model, res.model.provenance
    cv = prov["cv"]
    chosen = cv["chosen"]
    best = res.candidates[chosen]
    win, dem = res.windows, res.dems
    spec = res.spec
    lines = [f"# Realism model `{m.name}`: validation", "",
             "Written by `ptrmgeo realism train --out ptrmgeo/data/realism-v2.json --report "
             "docs/realism/validation.md` (seeded; a rerun gives identical bytes). The machine "
             "was shared and loaded while it ran; no timing here depends on it.", "",
             "## What it is", "",
             f"- Score: {prov['meaning']}.",
             f"- Estimator: {prov['estimator']}; C = {prov['C']:g} (grouped-CV log loss).",
             f"- Features: {m.normalization.reference.get('description', '')} for the nine "
             f"classes other than {m.normalization.reference_class}, per geomorphon setting "
             "(sum-to-one removed)"
             + ("; and per class how clumped it is, ln((share of adjacent same-class pairs "
                f"+ {m.normalization.eps:g}) / (share of cells + {m.normalization.eps:g})), at "
                + ", ".join(f"search {m.settings[i].search}" for i in m.arrangement)
                if m.arrangement else "") + ".",
             f"- Geomorphons: skip {m.geomorphon.skip}, flat {m.geomorphon.flat}°, "
             f"at {m.resolution:g} m per cell; settings: "
             + ", ".join(f"search {p.search}" for p in m.settings) + ".",
             f"- Windows of {spec.window} x {spec.window} cells "
             f"({spec.window * spec.target_res / 1000:g} km), real step {spec.step}, fake step "
             f"{spec.synth_step}; at least {spec.min_valid:.0%} valid cells. Whole DEMs are "
             "scored too (what `ptrmgeo score` reports).",
             f"- Training windows: {prov['windows']['real']} real from "
             f"{len(prov['real_dems'])} DEMs in {len({d['region'] for d in prov['real_dems']})} "
             f"region groups, {prov['windows']['fake']} fake from {len(spec.kinds)} kinds x "
             f"{len(spec.seeds)} seeds.",
             "- Weights: real and fake half the total each; every terrain type (and fake "
             "kind) an equal share of its class; every DEM an equal share of its type. The "
             "calibration prior is therefore 50/50 real/fake, per terrain type equal.", "",
             "## Corpus", "",
             "Real: every usable DEM of `../shared/data/real` and `real2` "
             "(`ptrmgeo/realism/corpus_real.csv`: file, region group, terrain type, sha256; "
             "checked when read). Sea masked by default (flat edge region at 0 m).", "",
             ]
    nwin = win[win.real == 1].groupby("dem").size()
    lines += _md([[r.dem, r.terrain, r.group, f"{r.sea_fraction:.0%}",
                   str(int(nwin.get(r.dem, 0))), _f(r.p_oof), _f(r.p_fit)]
                  for r in dem[dem.real == 1].sort_values(["terrain", "dem"]).itertuples()],
                 ["DEM", "terrain", "region group", "sea masked", "windows",
                  "whole DEM, out-of-fold", "whole DEM, final fit"])
    lines += ["", "Not used (6 of the 46):", ""]
    for e in real_entries(used_only=False):
        if not e.use:
            lines.append(f"- `{e.folder}/{e.file}`: {e.reason}")
    lines += ["", "Fake: " + ", ".join(spec.kinds) + " (XN i.i.d. Gaussian white noise, XB "
              "Gaussian-smoothed white noise, XP a tilted plane with one broad dome or basin "
              "and faint noise; the others `ptrmgeo.synth`), "
              f"{spec.synth_size}² cells, seeds {', '.join(map(str, spec.seeds))}; parameters "
              "drawn per seed over their ranges and relief cycled through "
              "150/600/1500/3000 m (`ptrmgeo.realism.corpus.synth_recipe`; every recipe and "
              "the sha256 of its heights are in the model's provenance).", "",
              "## Feature selection (nested grouped CV)", "", cv["scheme"] + ".", "",
              "AUC on windows; *DEMs*: on whole DEMs (40 real, 6 per fake kind).", ""]
    lines += _md([[k, str(v["n_features"]), _f(v["auc_all"]), _f(v["auc_noise_based"]),
                   _f(v["auc_eroded"]), _f(v["auc_noise_based_dems"]),
                   _f(v["auc_eroded_dems"]), f"{v['real_dems_ge_0.5']:.0%}",
                   f"{v['real_windows_ge_0.5']:.0%}", _f(v["log_loss"]),
                   "yes" if v["shipped"] else ""] for k, v in res.candidates.items()],
                 ["features", "n", "AUC real vs all fakes", "vs noise-based", "vs eroded",
                  "vs noise-based, DEMs", "vs eroded, DEMs", "real DEMs >= 0.5",
                  "real windows >= 0.5", "log loss", "shipped"])
    wins = [k for k, v in res.candidates.items() if v.get("arrangement_wins")]
    plain = [k for k, v in res.candidates.items() if not v["arrangement"]]
    best_plain = max(plain, key=lambda k: (round(res.candidates[k]["auc_all"], 3),
                                           -res.candidates[k]["n_features"]))
    lines += ["", f"Shipped: **{chosen}**. Rule: the geomorphon-only candidate with the best "
              "held-out AUC (real vs all fakes, to 3 decimals; ties to fewer features), "
              f"here {best_plain} ({res.candidates[best_plain]['auc_all']:.3f}), unless "
              "arrangement candidates (`arrangement@S`: per class ln((share of adjacent "
              "same-class pairs + eps) / (share of cells + eps)) at search S) beat it by more "
              "than 0.01; then the best of those. "
              + (("**" + ", ".join(wins) + " did** (held-out AUC "
                  + ", ".join(f"{res.candidates[k]['auc_all']:.3f}" for k in wins)
                  + ").") if wins else "None did.")
              + " The choice among the candidates is itself made on this CV, so the "
              "shipped figures are slightly optimistic.", ""]
    noise = [k for k in NOISE_BASED if k in best["mean_by_kind"]]
    share = best["real_dems_ge_0.5"]
    worst_noise = max(best["mean_by_kind"][k] for k in noise)
    def met(ok: bool) -> str:
        return "yes" if ok else "no"

    lines += ["## Targets (issue 14), held-out", ""]
    lines += _md([["AUC real vs noise-based fakes >= 0.98 (windows)",
                   _f(best["auc_noise_based"]), met(best["auc_noise_based"] >= 0.98)],
                  ["the same on whole DEMs", _f(best["auc_noise_based_dems"]),
                   met(best["auc_noise_based_dems"] >= 0.98)],
                  [">= 90 % of real DEMs score >= 0.5 (whole DEMs)", f"{share:.0%}",
                   met(share >= 0.9)],
                  ["every noise-based generator's mean <= 0.25 (windows)",
                   f"max {worst_noise:.3f}", met(worst_noise <= 0.25)]],
                 ["target", "measured", "met"])
    lines += ["", "## Per generator", "",
              "Region CV: the out-of-fold windows above. Leave-one-generator-out: the kind "
              "was never seen in training (nor the fold's real windows).", ""]
    lines += _md([[k, "yes" if k in ERODED else "", _f(best["mean_by_kind"].get(k)),
                   _f(best["dem_mean_by_kind"].get(k)), _f(best["auc_by_kind"].get(k)),
                   _f(cv["logo"].get(k, {}).get("mean")),
                   f"{cv['logo'].get(k, {}).get('share_ge_0.5', float('nan')):.0%}",
                   _f(cv["logo"].get(k, {}).get("auc_real_vs_kind"))] for k in spec.kinds],
                 ["kind", "eroded", "region CV mean (windows)", "mean (whole DEMs)",
                  "AUC real vs kind", "held-out kind: mean", "share >= 0.5",
                  "held-out kind: AUC real vs kind"])
    lines += ["", "## Per terrain type", "",
              "Region CV (out-of-fold) and leave-one-terrain-type-out (the whole type unseen "
              "in training, plus one fake seed, whose windows give the AUC).", ""]
    rows = []
    for t, lt in cv["lotto"].items():
        wt = win[(win.real == 1) & (win.terrain == t)]
        dt = dem[(dem.real == 1) & (dem.terrain == t)]
        rows.append([t, str(len(dt)), str(len(wt)), _f(wt.p_oof.mean()),
                     f"{np.mean(dt.p_oof >= 0.5):.0%}", _f(lt["mean_window"]),
                     f"{lt['dems_ge_0.5']:.0%}", _f(lt["auc_vs_heldout_fakes"])])
    lines += _md(rows, ["terrain", "DEMs", "windows", "region CV mean (windows)",
                        "DEMs >= 0.5", "held-out type: mean (windows)",
                        "held-out type: DEMs >= 0.5", "AUC vs held-out fakes"])
    low = dem[(dem.real == 1)].sort_values("p_oof")
    fails = low[low.p_oof < 0.5]
    lines += ["", "## Failure cases", "",
              f"Real DEMs whose whole-DEM out-of-fold score is below 0.5: {len(fails)} of "
              f"{len(low)}" + (": " + ", ".join(f"{r.dem} ({r.terrain}, {r.p_oof:.2f})"
                                                  for r in fails.itertuples()) if len(fails)
                               else "") + ". The five lowest: "
              + ", ".join(f"{r.dem} {r.p_oof:.2f}" for r in low.head(5).itertuples()) + ".",
              "Held out as a whole type, the lowest DEMs: "
              + "; ".join(f"{t}: " + ", ".join(f"{d} {v:.2f}" for d, v in sorted(
                  lt["dem_scores"].items(), key=lambda kv: kv[1])[:3])
                  for t, lt in cv["lotto"].items()) + ".", ""]
    cal = cv["calibration"]
    lines += ["## Calibration", "",
              f"Out-of-fold windows, weighted as in training ({cal['prior']}); weighted "
              f"Brier score {cal['brier_weighted']:.3f}.", ""]
    lines += _md([[f"{b['lo']:.1f}-{b['hi']:.1f}", str(b["n"]), f"{b['mean_p']:.3f}",
                   f"{b['real_share']:.3f}"] for b in cal["bins"]],
                 ["p bin", "windows", "mean p", "share real (weighted)"])
    sens = cv.get("eps_sensitivity", {})
    lines += ["", f"![ROC]({figs['roc']})", f"![calibration]({figs['calibration']})",
              f"![categories]({figs['categories']})", "",
              f"Pseudo-count sensitivity (held-out AUC of {chosen} at C = {prov['C']:g}; "
              f"{m.normalization.eps:g} was fixed beforehand): "
              + ", ".join(f"eps {k}: {_f(v)}" for k, v in sens.items()) + ".", "",
              "## Coefficients (raw features, logit scale)", "",
              "`<class>[@searchS]`: log-ratio of the class's coverage against slope; "
              "`clump_<class>`: how clumped the class is at the primary setting.", ""]
    lines += _md([["intercept", f"{m.intercept:.3f}"]]
                 + [[k, f"{v:.3f}"] for k, v in m.coefficients.items()],
                 ["feature", "coefficient"])
    lines += ["", "## Limits", "",
              "- 24 of the 40 real DEMs come from one California/Nevada block; the region "
              "groups keep adjacent tiles together, but terrain far from every training "
              "region (sand seas, karst, tundra, Tibet) is extrapolation.",
              "- The fakes are this package's generators over the sampled ranges plus two "
              "noises; other generators may fool it. Eroded fakes (ST, SF, SC) are the hard "
              "case; their separability above is reported as measured, not as a target.",
              "- Calibrated at 200 m cells and 25.6 km windows (whole DEMs are scored the "
              "same way); a DEM more than 1.5x coarser is refused (out_of_scale).",
              "- P(real) with equal priors; not a perceptual score, not comparable with the "
              "paper's PTRM.", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
