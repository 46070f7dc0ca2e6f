"""Time each synthetic-terrain generator on 512² at 200 m; write results JSON + Markdown.

    python benchmarks/synth_bench.py [--size 512] [--repeat 3] [--out benchmarks/results]

Each kind is run once to compile (numba caches to disk), then ``--repeat`` times with
different seeds; the table gives the best and median seconds per DEM, the cost-model
estimate used by ``synth()`` to refuse hours-long runs, and numba's thread count (the
kernels are serial).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from ptrmgeo.synth.api import KINDS, estimate_seconds, synth


def bench(size: int, repeat: int) -> list[dict]:
    """Seconds per DEM for every kind."""
    rows = []
    for kind in KINDS:
        synth(kind, size=32, seed=0)  # compile / load the numba cache
        times = []
        for r in range(repeat):
            t0 = time.perf_counter()
            dem = synth(kind, size=size, seed=100 + r)
            times.append(time.perf_counter() - t0)
            assert np.isfinite(dem.values).all()
        rows.append({
            "kind": kind, "title": KINDS[kind].title, "size": size,
            "best_s": round(min(times), 4), "median_s": round(statistics.median(times), 4),
            "estimate_s": round(estimate_seconds(kind, size=size), 4), "runs": repeat,
        })
        print(f"{kind}: best {min(times):.3f} s, median {statistics.median(times):.3f} s")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    rows = bench(args.size, args.repeat)
    env = {
        "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
        "machine": platform.machine(), "cpu_count": os.cpu_count(),
        "numba_threads": numba.get_num_threads(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "synth.json").write_text(json.dumps({"env": env, "results": rows}, indent=1))
    lines = [
        f"# Synthetic terrain generators, {args.size}² cells at 200 m (seconds per DEM)",
        "",
        f"{env['date_utc']}, Python {env['python']}, numpy {env['numpy']}, numba "
        f"{env['numba']}, {env['cpu_count']} CPUs (shared machine; kernels are serial).",
        "",
        "| kind | generator | best s | median s | cost-model estimate s |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {r['kind']} | {r['title']} | {r['best_s']:.3f} | {r['median_s']:.3f} | "
              f"{r['estimate_s']:.3f} |" for r in rows]
    (args.out / "synth.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'synth.json'} and {args.out / 'synth.md'}")


if __name__ == "__main__":
    main()
