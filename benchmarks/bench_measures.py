"""Time every physical terrain measure (ptrmgeo.measures) beside ptrm() of the same DEM.

    python benchmarks/bench_measures.py [--sizes 128 512 1024] [--repeat 3]
                                        [--out benchmarks/results]

Per size an SP and an SF terrain at 200 m (SF: drained, SP: full of closed depressions).
Each call runs once to compile, then ``--repeat`` times; best wall and CPU seconds are kept.
``ptrm()`` (the default realism model: geomorphons at three radii and their counts) is timed
in the same run, so the ratio "all measures / ptrm()" is measured side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _best(fn, repeat: int) -> tuple[float, float]:
    fn()
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def run(sizes: list[int], repeat: int) -> list[dict]:
    import ptrmgeo
    from ptrmgeo import measures as m

    calls = {
        "valley_share": m.valley_share, "closed_depression_share": m.closed_depression_share,
        "concavity": m.concavity, "drainage_density": m.drainage_density,
        "slope_stats": m.slope_stats, "slope_at_matched_relief": m.slope_at_matched_relief,
        "hypsometric_integral": m.hypsometric_integral, "spectral_slope": m.spectral_slope,
        "terrain_measures (all)": m.terrain_measures,
    }
    rows = []
    for n in sizes:
        for kind in ("SP", "SF"):
            dem = ptrmgeo.synth(kind, size=n, seed=1)
            z = dem.values
            for name, fn in calls.items():
                w, c = _best(lambda fn=fn, z=z: fn(z, cell=200.0), repeat)
                rows.append({"size": n, "kind": kind, "call": name, "wall_s": w, "cpu_s": c})
            w, c = _best(lambda dem=dem: ptrmgeo.ptrm(dem, resample=False), repeat)
            rows.append({"size": n, "kind": kind, "call": "ptrm() (realism-v2)", "wall_s": w,
                         "cpu_s": c})
            print(n, kind, flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[128, 512, 1024])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results")
    a = ap.parse_args()
    rows = run(a.sizes, a.repeat)
    load = os.getloadavg()
    meta = {"python": platform.python_version(), "cpus": os.cpu_count(),
            "load": [round(x, 1) for x in load]}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "measures.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    lines = ["# Physical terrain measures: seconds per DEM at 200 m", "",
             f"Python {meta['python']}, {meta['cpus']} CPUs shared with other jobs (load "
             f"average {' / '.join(map(str, meta['load']))} at the end); best of "
             f"{a.repeat}. ptrm() timed in the same run. On a loaded machine CPU time "
             "(process_time, all threads) is the fair number; wall time is inflated by the "
             "load.", "",
             "| cells | kind | call | best wall s | best CPU s | wall / ptrm() |",
             "|---|---|---|---|---|---|"]
    for n in a.sizes:
        for kind in ("SP", "SF"):
            sub = [r for r in rows if r["size"] == n and r["kind"] == kind]
            ref = next(r for r in sub if r["call"].startswith("ptrm"))["wall_s"]
            for r in sub:
                lines.append(f"| {n}² | {kind} | {r['call']} | {r['wall_s']:.3f} | "
                             f"{r['cpu_s']:.3f} | {r['wall_s'] / ref:.2f} |")
    (a.out / "measures.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
