"""Validation page of ``realism-v3`` (``ptrmgeo realism train --report``): per-family and
per-terrain-type tables, calibration, and the failures named plainly."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ptrmgeo.ptrm.typicality import Stacker, sigmoid
from ptrmgeo.realism.train_v3 import GROUP_MARGIN, TrainResultV3
from ptrmgeo.reports.realism import _f, _md, _roc, _save

#: held-out targets (issue 27)
FAMILY_TARGET = 0.25
AUC_TARGET = 0.97
REAL_TARGET = 0.95

#: what each fake family is, for the tables
FAMILY_TEXT = {
    "SP": "Perlin fBm (paper category)", "SR": "ridged multifractal (paper)",
    "SM": "hybrid multifractal (paper)", "SF": "landscape evolution, fastscapelib (paper)",
    "SC": "coastal landscape evolution (paper)", "ST": "talus on SF (paper)",
    "XN": "white noise", "XB": "smoothed white noise", "XP": "tilted plane with a dome",
    "YS": "spectral synthesis", "YC": "cellular (Worley)", "YW": "domain-warped noise",
    "YD": "diamond-square", "YG": "geometric constructions", "YF": "near-flat surfaces",
    "YL": "landscape evolution, other set-ups", "YT": "degraded real DEMs",
    "YI": "inverted real DEMs",
}


def _figures(res: TrainResultV3, outdir: Path, stem: str) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    win = res.windows
    y, p = win["real"].to_numpy(), win["p_oof"].to_numpy()
    disc = sigmoid(win["eta_oof"].to_numpy())
    figs: dict[str, str] = {}
    c = res.extra["shipped"]

    figs["roc"] = _roc(y, [(p, f"realism-v3, AUC {c['auc_pooled_lofo']:.3f}"),
                           (disc, f"discriminator alone, AUC {c['auc_discriminator_only']:.3f}")],
                       outdir / f"{stem}_roc.png", size=4.6, fake="fake",
                       title="held out: real by region, fake by family")

    fig, ax = plt.subplots(figsize=(4.6, 4.6))
    ax.plot([0, 1], [0, 1], "k:", lw=0.8, label="perfect calibration")
    for key, lab in (("calibration", "realism-v3"),
                     ("calibration_discriminator_only", "discriminator alone")):
        cal = res.extra[key]
        xs = [b["mean_p"] for b in cal["bins"]]
        ys = [b["real_share"] for b in cal["bins"]]
        ax.plot(xs, ys, "o-", label=f"{lab} (ECE {cal['ece']:.3f})")
    ax.set_xlabel("mean held-out P(real) in the bin")
    ax.set_ylabel("weighted share of real windows")
    ax.set_title("reliability (10 bins, equal real/fake weight)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    figs["calibration"] = _save(fig, outdir / f"{stem}_calibration.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    real_types = sorted(set(win.loc[win.real == 1, "terrain"]))
    fams = sorted(set(win.loc[win.real == 0, "category"]))
    cats = real_types + fams
    data = [win.loc[(win.real == 1) & (win.terrain == t), "p_oof"] for t in real_types]
    data += [win.loc[(win.real == 0) & (win.category == f), "p_oof"] for f in fams]
    bp = ax.boxplot(data, widths=0.6, patch_artist=True)
    for k, box in enumerate(bp["boxes"]):
        box.set_facecolor("#9ecae1" if k < len(real_types) else "#fdae6b")
    ax.axhline(0.5, color="k", lw=0.6, ls=":")
    ax.axhline(FAMILY_TARGET, color="#d95f02", lw=0.6, ls="--")
    ax.set_xticks(np.arange(1, len(cats) + 1), cats, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("held-out P(real)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("windows: real terrain types (blue, region held out) and fake families "
                 "(orange, family held out)", fontsize=9)
    fig.tight_layout()
    figs["categories"] = _save(fig, outdir / f"{stem}_categories.png")
    return figs


def _group(chosen: dict[str, str]) -> dict[str, str]:
    """{form: "F1, F2, ..."} from {family: form}."""
    out: dict[str, list[str]] = {}
    for fam, form in sorted(chosen.items()):
        out.setdefault(form, []).append(fam)
    return {k: ", ".join(v) for k, v in out.items()}


def write_report_v3(res: TrainResultV3, path: str | Path) -> Path:
    """Write the Markdown page (and its PNG figures beside it)."""
    path = Path(path)
    stem = path.stem
    figs = _figures(res, path.parent, stem)
    prov = res.model.provenance
    cv = prov["cv"]
    chosen = cv["chosen"]
    c = res.extra["shipped"]
    forms = res.extra["stacker_forms"]
    win, dem = res.windows, res.dems
    real_dem = dem[dem.real == 1]
    n_real = len(real_dem)
    ok = lambda b: "yes" if b else "**no**"  # noqa: E731
    fam_ok = c["max_family_mean"] <= FAMILY_TARGET
    lines = [
        f"# Validation of `{res.model.name}`",
        "",
        "Written by `ptrmgeo realism train --out ptrmgeo/data/realism-v3.json --report "
        "docs/realism/validation.md` (deterministic: a rerun gives identical bytes; "
        f"{prov['windows']['real']} real windows "
        f"of {n_real} DEMs, {prov['windows']['fake']} fake windows of "
        f"{len(c['family_mean'])} families). Every figure is **held out**: a real window or "
        "DEM is scored by a discriminator, typicality reference and stacker fitted without "
        "its region fold; a fake one by parts fitted without its whole family "
        "(leave-one-family-out). The model card is `docs/realism.md`.",
        "",
        "## Targets",
        "",
        *_md([
            ["every family's held-out mean P(real) <= 0.25",
             f"max {_f(c['max_family_mean'])} "
             f"({max(c['family_mean'], key=c['family_mean'].get)})", ok(fam_ok)],
            ["pooled leave-one-family-out AUC >= 0.97 (windows)",
             _f(c["auc_pooled_lofo"]), ok(c["auc_pooled_lofo"] >= AUC_TARGET)],
            ["pooled AUC on whole DEMs", _f(c["auc_pooled_lofo_dems"]),
             ok(c["auc_pooled_lofo_dems"] >= AUC_TARGET)],
            [">= 95 % of real DEMs >= 0.5 (region held out)",
             f"{_f(100 * c['real_dems_ge_0.5'], 1)} % of {n_real}",
             ok(c["real_dems_ge_0.5"] >= REAL_TARGET)],
            ["expected calibration error (windows)", _f(cv["calibration"]["ece"]), "-"],
        ], ["target", "held out", "met"]),
        "",
        f"![ROC]({figs['roc']}) ![calibration]({figs['calibration']})",
        "",
        f"![per category]({figs['categories']})",
        "",
        "## Feature sets (chosen by the held-out protocol)",
        "",
        f"A group of terrain features is kept only if it raises the pooled "
        f"leave-one-family-out AUC by more than {GROUP_MARGIN}; shipped: **{chosen}**.",
        "",
        *_md([[k, str(v["n_features"]), _f(v["auc_pooled_lofo"]),
               _f(v["auc_discriminator_only"]), _f(v["max_family_mean"]),
               f"{_f(100 * v['real_dems_ge_0.5'], 1)} %", "yes" if v["shipped"] else ""]
              for k, v in res.candidates.items()],
             ["features", "n", "AUC (LOFO)", "AUC, discriminator alone", "max family mean",
              "real DEMs >= 0.5", "shipped"]),
        "",
        "The feature sets are compared with the plain gate as the stacker; the figures "
        "elsewhere on this page are the shipped stacker's.",
        "",
        "## Stacker form",
        "",
        "`gate`: P = sigmoid(a0 + a1 eta) sigmoid(b0 + b1 log t); `tempered`: P = "
        "sigmoid(a0 + a1 t^c eta) sigmoid(b0 + b1 log t), the discriminator's evidence "
        "weighed by how typical the terrain is (c fitted). Chosen: the lowest highest "
        f"family mean among the forms that keep >= {REAL_TARGET:.0%} of the real DEMs at "
        f"0.5 or more; shipped: **{forms['chosen']}** "
        f"(c = {res.model.open_set['stacker'].get('c', 0.0):.3f}).",
        "",
        *_md([[f, _f(v["auc_pooled_lofo"]), _f(v["max_family_mean"]),
               f"{_f(100 * v['real_dems_ge_0.5'], 1)} %",
               f"{_f(100 * v['real_windows_ge_0.5'], 1)} %", _f(v["log_loss"]),
               "yes" if f == forms["chosen"] else ""]
              for f, v in forms["forms"].items()],
             ["stacker", "AUC (LOFO)", "max family mean", "real DEMs >= 0.5",
              "real windows >= 0.5", "log loss (weighted)", "shipped"]),
        "",
        "Nested check (the choice made without looking at the family it then scores): "
        "highest family mean "
        f"{_f(max(forms['nested_family_mean'].values()))} "
        f"({max(forms['nested_family_mean'], key=forms['nested_family_mean'].get)}); "
        "forms chosen: " + ", ".join(f"{k} for {v}" for k, v in sorted(
            _group(forms["nested_forms"]).items())) + ".",
        "",
        "## Fake families, each held out",
        "",
        *_md([[f, FAMILY_TEXT.get(f, ""), str(int((win.category == f).sum())),
               _f(c["family_mean"][f]), _f(c["family_dem_mean"].get(f, np.nan)),
               f"{_f(100 * c['family_share_ge_0.5'][f], 1)} %", _f(c["family_auc"][f]),
               _f(c["family_mean_discriminator_only"][f]),
               "yes" if c["family_mean"][f] <= FAMILY_TARGET else "**no**"]
              for f in sorted(c["family_mean"])],
             ["family", "what", "windows", "mean P (windows)", "mean P (DEMs)",
              "windows >= 0.5", "AUC real vs family", "mean, discriminator alone",
              "<= 0.25"]),
        "",
        "## Real terrain",
        "",
        "Leave-one-terrain-type-out (the type never seen by any part):",
        "",
        *_md([[t, str(v["dems"]), str(v["windows"]), _f(v["mean_window"]),
               f"{_f(100 * v['dems_ge_0.5'], 0)} %"]
              for t, v in cv["lotto"].items()],
             ["terrain type", "DEMs", "windows", "mean P (windows)", "DEMs >= 0.5"]),
        "",
        "Every real DEM, whole, region held out (lowest first):",
        "",
        *_md([[r.dem, r.terrain, _f(r.p_oof), _f(float(np.exp(r.log_t_oof))),
               _f(float(sigmoid(r.eta_oof)))]
              for r in real_dem.sort_values("p_oof").itertuples()],
             ["DEM", "terrain", "P(real)", "typicality", "discriminator alone"]),
        "",
        "## Failures, plainly",
        "",
    ]
    fails = [f"- fake family **{f}** ({FAMILY_TEXT.get(f, '')}) held out: mean "
             f"{c['family_mean'][f]:.3f}, {100 * c['family_share_ge_0.5'][f]:.0f} % of its "
             "windows >= 0.5" for f in sorted(c["family_mean"])
             if c["family_mean"][f] > FAMILY_TARGET]
    fails += [f"- real DEM **{r.dem}** ({r.terrain}) held out: {r.p_oof:.3f}"
              for r in real_dem.itertuples() if r.p_oof < 0.5]
    extreme = [r.dem for r in real_dem.itertuples() if r.p_oof <= 0.0 or r.p_oof >= 1.0]
    if extreme:
        fails.append(f"- real DEMs held out at P(real) of exactly 0 or 1: {extreme}")
    lines += fails or ["- none against the targets above"]
    stacker = Stacker.from_dict(res.model.open_set["stacker"])
    ceiling = float(stacker(np.array([30.0]), np.array([0.0]))[0])
    lines += ["", f"Held-out P(real) of the real DEMs lies in [{real_dem.p_oof.min():.3g}, "
              f"1 - {1 - real_dem.p_oof.max():.2g}], none exactly 0 or 1; the shipped "
              f"stacker's ceiling (a typical DEM the discriminator is sure of) is "
              f"1 - {1 - ceiling:.2g}."]
    if prov["cv"].get("dropped_rows"):
        lines += ["", f"{len(prov['cv']['dropped_rows'])} corpus rows had undefined terrain "
                  "features (no relief or too few valid cells) and were left out."]
    lines += [""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
