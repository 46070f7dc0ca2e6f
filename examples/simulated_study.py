"""A complete simulated perceptual study, from stimuli to a fitted PTRM model.

1. DEMs: real windows cut from the bundled SRTM tiles (categories RG glacial, RF fluvial)
   and synthetic DEMs from ``ptrmgeo.synth`` (ST, SP, SM, SR), as many of each group;
2. stimuli: ``ptrmgeo render-catalog`` (small images, to keep the run short);
3. design: ``ptrmgeo study design`` (E1: every real image paired with k synthetic ones);
4. responses: ``ptrmgeo study simulate`` — participants choosing by a Bradley–Terry
   model from latent realism = the paper's per-category perception scores + image noise;
5. scores: ``ptrmgeo study score`` (win score and Bradley–Terry with 95 % CIs);
6. statistics: ``ptrmgeo study stats`` (table, tests, Tukey matrix, box plot);
7. geomorphon fractions: ``ptrmgeo score`` over the catalog;
8. PTRM refit: ``ptrmgeo fit`` of the simulated perception score on the fractions;
9. analysis plots: ``ptrmgeo study analyse`` (t-SNE, per-class distributions).

Run: ``python examples/simulated_study.py --out /tmp/simstudy`` (a few minutes on 2 cores).
Everything is seeded: a rerun gives the same tables.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.cli import main as ptrmgeo

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"
#: real sources: (file, category) — windows are cut from these 3-arc-second tiles
REAL_SOURCES = [
    ("N42E001.hgt", "RG"),
    ("srtm3_N27E088_kangchenjunga.tif", "RG"),
    ("N49E011.hgt.zip", "RF"),
    ("srtm3_jacksboro_fault_tennessee.tif", "RF"),
]
SYNTH_KINDS = ("ST", "SP", "SM", "SR")


def run(*argv: str) -> None:
    """One ptrmgeo command, in-process; stop the example if it fails."""
    print("$ ptrmgeo " + " ".join(argv), flush=True)
    rc = ptrmgeo(list(argv))
    if rc != 0:
        sys.exit(f"ptrmgeo {argv[0]} failed with exit code {rc}")


def real_windows(out: Path, per_category: int, window: int) -> list[dict]:
    """Cut ``per_category`` non-overlapping windows per real category from the bundled tiles."""
    import ptrmgeo

    rows = []
    by_cat: dict[str, list[str]] = {}
    for name, cat in REAL_SOURCES:
        by_cat.setdefault(cat, []).append(name)
    for cat, names in by_cat.items():
        need = per_category
        for j, name in enumerate(names):
            dem = ptrmgeo.open_dem(DEMS / name)
            ny, nx = dem.sizes["y"] // window, dem.sizes["x"] // window
            take = min(ny * nx, -(-need // (len(names) - j)))  # spread over the sources
            for t in range(take):
                r, c = divmod(t, nx)
                sub = dem.isel(y=slice(r * window, (r + 1) * window),
                               x=slice(c * window, (c + 1) * window))
                if float(np.isnan(sub.values).mean()) > 0.05:  # skip void-ridden windows
                    continue
                path = out / "dems" / f"{cat}_{Path(name).stem.split('.')[0]}_{t}.tif"
                path.parent.mkdir(parents=True, exist_ok=True)
                sub.rio.to_raster(path)
                rows.append({"id": path.stem, "path": f"dems/{path.name}", "group": "real",
                             "category": cat})
                need -= 1
                if need == 0:
                    break
            if need == 0:
                break
    return rows


def synthetic(out: Path, n: int, size: int) -> list[dict]:
    """``n`` synthetic DEMs spread over the kinds in SYNTH_KINDS (200 m cells)."""
    from ptrmgeo.synth.api import synth

    rows = []
    for i in range(n):
        kind = SYNTH_KINDS[i % len(SYNTH_KINDS)]
        dem = synth(kind, size=size, cell=200.0, seed=100 + i)
        path = out / "dems" / f"{kind}_{i:03d}.tif"
        dem.rio.to_raster(path)
        rows.append({"id": path.stem, "path": f"dems/{path.name}", "group": "synthetic",
                     "category": kind})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("simulated_study_out"))
    ap.add_argument("--per-category", type=int, default=6, help="real DEMs per real category")
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--viewers", type=int, default=5)
    ap.add_argument("--image-size", default="320x240")
    ap.add_argument("--no-render", action="store_true", help="skip the stimuli images")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    # 1. catalog of real and synthetic DEMs (equal group sizes: the design needs it)
    # windows of 480 x 3" (~45 km, ~220 cells of 200 m) and synthetic DEMs of 240 x 200 m:
    # smaller than the paper's 512 x 512 to keep the run short (ptrmgeo score warns about it)
    real = real_windows(out, args.per_category, window=480)
    synth_rows = synthetic(out, len(real), size=240)
    catalog = out / "catalog.csv"
    pd.DataFrame(real + synth_rows).assign(score="").to_csv(catalog, index=False)
    print(f"catalog: {len(real)} real + {len(synth_rows)} synthetic DEMs -> {catalog}")

    # 2. stimuli
    if not args.no_render:
        run("render-catalog", str(catalog), str(out / "stimuli"), "--size", args.image_size,
            "--supersample", "2")
    # 3. design, 4. simulated responses, 5. scores, 6. statistics
    pairs = out / "pairs.csv"
    run("study", "design", str(catalog), "--out", str(pairs), "--k", str(args.k),
        "--viewers", str(args.viewers), "--images", "stimuli", "--seed", "0")
    run("study", "simulate", str(pairs), "--catalog", str(catalog), "--out",
        str(out / "responses.csv"), "--latent-out", str(out / "latent.csv"), "--scale", "0.1",
        "--seed", "0")
    run("study", "score", str(out / "responses.csv"), "--pairs", str(pairs), "--assignments",
        str(out / "pairs_assignments.csv"), "--out", str(out / "image_scores.csv"))
    run("study", "stats", str(out / "image_scores.csv"), "--catalog", str(catalog), "--out",
        str(out / "stats"))

    # 7. geomorphon fractions of every DEM (PTRM scores table)
    run("score", str(catalog), "--out", str(out / "ptrm_scores.csv"))
    # 8. refit PTRM on the simulated perception scores
    fr = pd.read_csv(out / "ptrm_scores.csv", dtype={"id": str})
    perceived = pd.read_csv(out / "image_scores.csv", dtype={"id": str})[["id", "score"]]
    table = fr.drop(columns=["score"]).merge(perceived, on="id", how="left")
    table.to_csv(out / "fit_table.csv", index=False)
    run("fit", str(out / "fit_table.csv"), "--target", "score", "--out", str(out / "model.json"),
        "--report", str(out / "fit_report.md"))
    # 9. analysis plots
    run("study", "analyse", str(out / "ptrm_scores.csv"), "--out", str(out / "analysis"))

    latent = pd.read_csv(out / "latent.csv", dtype={"id": str}).merge(perceived, on="id")
    r = np.corrcoef(latent["latent"], latent["score"])[0, 1]
    print(f"correlation of recovered win score with the latent realism: r = {r:.3f}")
    print(f"done: results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
