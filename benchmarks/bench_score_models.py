"""Per-DEM scoring time of realism-v3 against realism-v2, side by side in one run.

``ptrmgeo score`` per DEM is ``ptrm()``: prepare to 200 m, forms at search 3, 10, 20,
class and pair counts, and for realism-v3 also the height-based terrain features
(fastscapelib routing and filling) and the typicality (distances to the real windows).
Each bundled real DEM that both models can score is timed with both models, alternating,
after one warm-up call each (numba and fastscapelib set-up excluded), best of ``--repeats``.

    python benchmarks/bench_score_models.py [--repeats 3]

Writes ``benchmarks/results/score_models.md`` (earlier runs kept below the new one).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time
import warnings
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "score_models.md"
DEMS = ("srtm3_N27E088_kangchenjunga.tif", "N42E001.hgt", "srtm30m_bigtujunga_utm11.tif",
        "hydrosheds3_dfw_texas.tif", "srtm3_jacksboro_fault_tennessee.tif",
        "mapzen_rmnp_colorado.tif")


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import ptrmgeo
    from ptrmgeo.io.dem import open_dem

    rows = []
    for name in DEMS:
        path = ROOT / "catalogs" / "dems" / name
        dem = open_dem(str(path)).load()
        times = {}
        for model in ("realism-v2", "realism-v3"):
            ptrmgeo.ptrm(dem, model=model)  # warm-up
        for model in ("realism-v2", "realism-v3"):
            times[model] = _best(lambda m=model, d=dem: ptrmgeo.ptrm(d, model=m), args.repeats)
        res = ptrmgeo.ptrm(dem, model="realism-v3")
        rows.append((name, res.parameters["rows"], res.parameters["cols"], times["realism-v2"],
                     times["realism-v3"], res.score, res.typicality))
        print(f"{name}: v2 {times['realism-v2']:.3f} s, v3 {times['realism-v3']:.3f} s "
              f"({times['realism-v3'] / times['realism-v2']:.2f}x)")
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                         text=True).stdout.strip()
    lines = [f"## {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, code {rev}", "",
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
             f"best of {args.repeats}, both models timed in turn in one process (warm).", "",
             "| DEM | cells at 200 m | realism-v2 s | realism-v3 s | v3 / v2 | v3 score | "
             "typicality |", "|---|---|---|---|---|---|---|"]
    for name, r, c, t2, t3, s, t in rows:
        lines.append(f"| {name} | {r} x {c} | {t2:.3f} | {t3:.3f} | {t3 / t2:.2f}x | "
                     f"{s:.3f} | {t:.3f} |")
    old = RESULTS.read_text().split("\n", 2)[2] if RESULTS.exists() else ""
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# Per-DEM score time: realism-v3 against realism-v2\n\n"
                       + "\n".join(lines) + "\n\n" + old)
    print(f"-> {RESULTS}")


if __name__ == "__main__":
    main()
