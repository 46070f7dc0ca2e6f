"""Per-DEM scoring time of realism-v3 against realism-v2, side by side in one run.

``ptrmgeo score`` per DEM is ``ptrm()``: prepare to 200 m, forms at search 3, 10, 20,
class and pair counts, and for realism-v3 also the height-based terrain features
(fastscapelib routing and filling, on at most four 128-cell windows of the DEM) and the
typicality (distances to the real windows).  Each bundled real DEM is timed with both
models, alternating, after one warm-up call each (numba and fastscapelib set-up excluded),
best of ``--repeats``; and with realism-v2 at ``--base`` (default: the commit before
realism-v3 became the default, i.e. "today's time" when the v3 issue was filed), in a
subprocess on a git worktree of that commit, in the same run.

    python benchmarks/bench_score_models.py [--repeats 3] [--base REV]

Writes ``benchmarks/results/score_models.md`` (earlier runs kept below the new one).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
import warnings
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the commit before realism-v3 became the default (73bea99 added it)
BASE = "73bea99^"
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


def _base_times(rev: str, repeats: int) -> dict[str, float]:
    """realism-v2's best time per DEM with the code of ``rev`` (a subprocess on a worktree)."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _worktree import base_worktree

    code = (
        "import json, sys, time, warnings; warnings.simplefilter('ignore')\n"
        "import ptrmgeo\nfrom ptrmgeo.io.dem import open_dem\nout = {}\n"
        f"for name in {list(DEMS)!r}:\n"
        f"    dem = open_dem({str(ROOT / 'catalogs' / 'dems')!r} + '/' + name).load()\n"
        "    ptrmgeo.ptrm(dem, model='realism-v2')\n    best = 1e9\n"
        f"    for _ in range({int(repeats)}):\n"
        "        t0 = time.perf_counter(); ptrmgeo.ptrm(dem, model='realism-v2')\n"
        "        best = min(best, time.perf_counter() - t0)\n    out[name] = best\n"
        "print(json.dumps(out))\n")
    with base_worktree(rev) as wt:
        env = {**os.environ, "PYTHONPATH": str(wt)}
        r = subprocess.run([sys.executable, "-c", code], cwd=wt, env=env, capture_output=True,
                           text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--base", default=BASE, help="commit of 'today's time' (realism-v2 there)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import ptrmgeo
    from ptrmgeo.io.dem import open_dem

    load0 = os.getloadavg()[0]
    base = _base_times(args.base, args.repeats)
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
        rows.append((name, res.parameters["rows"], res.parameters["cols"], base[name],
                     times["realism-v2"], times["realism-v3"], res.score, res.typicality))
        print(f"{name}: v2 at {args.base} {base[name]:.3f} s, v2 {times['realism-v2']:.3f} s, "
              f"v3 {times['realism-v3']:.3f} s ({times['realism-v3'] / base[name]:.2f}x base)")
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                         text=True).stdout.strip()
    lines = [f"## {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, code {rev}", "",
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
             f"best of {args.repeats}, both models timed in turn in one process (warm); "
             f"realism-v2 at {_short(args.base)} (before realism-v3) in a subprocess of the "
             f"same run; load average before the run {load0:.1f}.", "",
             "| DEM | cells at 200 m | v2 at base s | realism-v2 s | realism-v3 s | "
             "v3 / v2 at base | v3 / v2 | v3 score | typicality |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r, c, tb, t2, t3, s, t in rows:
        lines.append(f"| {name} | {r} x {c} | {tb:.3f} | {t2:.3f} | {t3:.3f} | "
                     f"{t3 / tb:.2f}x | {t3 / t2:.2f}x | {s:.3f} | {t:.3f} |")
    old = RESULTS.read_text().split("\n", 2)[2] if RESULTS.exists() else ""
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# Per-DEM score time: realism-v3 against realism-v2\n\n"
                       + "\n".join(lines) + "\n\n" + old)
    print(f"-> {RESULTS}")


def _short(rev: str) -> str:
    return subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()


if __name__ == "__main__":
    main()
