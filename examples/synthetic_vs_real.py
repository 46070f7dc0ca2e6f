"""PTRM of synthetic terrains (six procedural categories) versus the bundled real DEMs.

    python examples/synthetic_vs_real.py [--per-category 3] [--size 512] [--seed 0]
                                         [--model realism-v2] [--out examples/output]

Generates ``--per-category`` DEMs of each synthetic category (SP SR SM ST SF SC) with
:func:`ptrmgeo.synth`, scores them and the real DEMs of ``catalogs/dems`` with
:func:`ptrmgeo.ptrm.api.ptrm` (default: the package's validated default model; real
DEMs are resampled to 200 m by ptrm), and writes ``synthetic_vs_real.csv`` (PTRM and the ten
class shares per DEM) and ``synthetic_vs_real.png`` (PTRM per category, real vs
synthetic; slope vs valley+ridge).
Real categories come from MANIFEST.csv's terrain guess (glacial → RG, fluvial → RF,
coastal → RC; others are skipped).  Sea is excluded from the geomorphon histogram: cells
at or below 0 m for real coastal DEMs; SC's sea is already NaN (its ``sea_level``, 0 m,
is passed too).
Several bundled DEMs are far smaller or larger than the calibrated 512 x 512 cells at
200 m once resampled; ptrm() logs a note for each.

The claim to compare against is the paper's: every real DEM scores above every synthetic
category.  The last line says whether it holds here, in numbers.  With the default model
(or realism-v2) it should: the realism models learned real against these generators
(in-sample for the kinds, not for these seeds; the held-out figures are in
docs/realism/validation.md).  With
``--model paper-eq1`` it does not: the paper's coefficients on this package's own min-max
reference (its normalization is unpublished, docs/ptrm.md) put some bundled real DEMs
below the best synthetic categories, which is what that preset shows, not a bug here.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ptrmgeo.errors import PtrmgeoError  # noqa: E402
from ptrmgeo.forms import PAPER_ORDER  # noqa: E402
from ptrmgeo.ptrm.defaults import DEFAULT_MODEL  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"
SYNTH = ("SR", "SC", "SF", "SM", "SP", "ST")  # paper order, least to most realistic
REAL = ("RC", "RF", "RG")
_GUESS = (("coastal", "RC"), ("glacial", "RG"), ("fluvial", "RF"))
log = logging.getLogger("synthetic_vs_real")


def real_items() -> list[tuple[str, Path, str]]:
    """(id, path, category) of the bundled real DEMs with a usable category guess."""
    out = []
    with open(DEMS / "MANIFEST.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            guess = row["terrain_type_guess"].lower()
            cat = next((c for word, c in _GUESS if guess.startswith(word)), None)
            if cat:
                out.append((Path(row["file"]).name.split(".")[0], DEMS / row["file"], cat))
    return out


def _fractions(res) -> dict[str, float]:
    """Coverage fraction per geomorphon class (paper names), from a PTRMResult."""
    return {name: float(res.fractions[name]) for name in PAPER_ORDER}


def score_all(per_category: int, size: int, seed: int, model: str = DEFAULT_MODEL) -> list[dict]:
    """PTRM rows (id, group, category, ptrm, seconds) for synthetic and real DEMs."""
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.ptrm.api import ptrm
    from ptrmgeo.synth import synth
    from ptrmgeo.synth.rng import derive_seed

    rows = []
    for ci, kind in enumerate(SYNTH):
        for i in range(per_category):
            t0 = time.perf_counter()
            dem = synth(kind, size=size, seed=derive_seed(seed, ci, i))
            sea = json.loads(dem.attrs["params"]).get("sea_level_m")
            res = ptrm(dem, model=model, sea_level=sea)
            rows.append({"id": f"{kind}_{i:03d}", "group": "synthetic", "category": kind,
                         "ptrm": res.score, "seconds": time.perf_counter() - t0,
                         **_fractions(res)})
            log.info("%s_%03d: PTRM %.3f", kind, i, res.score)
    for ident, path, cat in real_items():
        t0 = time.perf_counter()
        try:
            res = ptrm(open_dem(str(path)), model=model,
                       sea_level=0.0 if cat == "RC" else None)
        except PtrmgeoError as exc:  # e.g. too small once resampled to 200 m
            log.warning("skipped %s: %s", ident, exc)
            continue
        rows.append({"id": ident, "group": "real", "category": cat, "ptrm": res.score,
                     "seconds": time.perf_counter() - t0, **_fractions(res)})
        log.info("%s (%s): PTRM %.3f", ident, cat, res.score)
    return rows


def plot(rows: list[dict], path: Path, model: str = DEFAULT_MODEL) -> None:
    """Left: PTRM per category (synthetic in paper order, then real) with category means.
    Right: the class shares that separate real from synthetic terrain (spec §11)."""
    cats = [c for c in (*SYNTH, *REAL) if any(r["category"] == c for r in rows)]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 4.8), width_ratios=(3, 2))
    rng = np.random.default_rng(0)  # jitter only
    colour = {"real": "tab:green", "synthetic": "tab:orange"}
    for x, cat in enumerate(cats):
        vals = np.array([r["ptrm"] for r in rows if r["category"] == cat])
        group = "real" if cat in REAL else "synthetic"
        ax.scatter(x + rng.uniform(-0.12, 0.12, vals.size), vals, s=22, color=colour[group],
                   alpha=0.8, label=group)
        ax.hlines(vals.mean(), x - 0.3, x + 0.3, color="k", lw=1.5)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=False))
    ax.legend(uniq.values(), uniq.keys(), loc="best")
    ax.set_xticks(range(len(cats)), cats)
    ax.set_ylabel(f"PTRM ({model})")
    ax.set_title("PTRM per category (bars: mean; sea excluded)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    for r in rows:
        bx.scatter(r["slope"], r["valley"] + r["ridge"], s=22, color=colour[r["group"]],
                   alpha=0.8)
        bx.annotate(r["category"], (r["slope"], r["valley"] + r["ridge"]), fontsize=6,
                    xytext=(2, 2), textcoords="offset points")
    bx.set_xlabel("slope share")
    bx.set_ylabel("valley + ridge share")
    bx.set_title("geomorphon shares per DEM", fontsize=10)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def verdict(rows: list[dict]) -> str:
    """Whether every real DEM scores above every synthetic category's mean, in numbers."""
    real = [r["ptrm"] for r in rows if r["group"] == "real"]
    means = {c: float(np.mean([r["ptrm"] for r in rows if r["category"] == c]))
             for c in SYNTH if any(r["category"] == c for r in rows)}
    if not real or not means:
        return "no real or no synthetic DEM scored: nothing to compare"
    best = max(means, key=means.get)
    holds = min(real) > means[best]
    return (f"every real DEM above every synthetic category mean: {'yes' if holds else 'NO'} "
            f"(lowest real PTRM {min(real):.3f} vs highest synthetic category mean "
            f"{means[best]:.3f}, {best})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=3)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default=DEFAULT_MODEL,
                    help=f"model (default {DEFAULT_MODEL}; paper-eq1: see the module notes)")
    ap.add_argument("--out", type=Path, default=REPO / "examples" / "output")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = score_all(args.per_category, args.size, args.seed, args.model)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "synthetic_vs_real.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["id", "group", "category", "ptrm", "seconds",
                                           *PAPER_ORDER])
        w.writeheader()
        w.writerows(rows)
    plot(rows, args.out / "synthetic_vs_real.png", args.model)
    print(f"{'category':<9} {'n':>3} {'mean PTRM':>10}")
    for cat in (*SYNTH, *REAL):
        vals = [r["ptrm"] for r in rows if r["category"] == cat]
        if vals:
            print(f"{cat:<9} {len(vals):>3} {np.mean(vals):>10.3f}")
    print(f"model {args.model}: {verdict(rows)}")
    print(f"wrote {args.out / 'synthetic_vs_real.csv'} and {args.out / 'synthetic_vs_real.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
