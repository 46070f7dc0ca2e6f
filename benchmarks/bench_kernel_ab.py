"""The geomorphon kernel now against an earlier commit, side by side in one run.

Checks the earlier commit out into a temporary git worktree and times the same cases in
both trees on real int16 SRTM tiles (``../shared/data/real``): forms, forms with
``dist=3``, single outputs and all twelve, search 10, one thread, each case the best of
``--repeats`` runs by thread CPU time (the kernel runs in the calling thread, so other
load on the machine counts less than in wall time).  The two trees run in alternating
subprocesses, ``--rounds`` times (the order swapped every round), and the best of all
rounds counts, so both see the same machine.  Writes
``benchmarks/results/kernel_ab.{json,md}``.

    python benchmarks/bench_kernel_ab.py --base f00d6b3
    python benchmarks/bench_kernel_ab.py --base HEAD~3 --rounds 3 --repeats 7
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from datetime import UTC, datetime
from pathlib import Path

from _worktree import base_worktree, short_rev, tree_is_dirty

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
#: the real tiles (``PTRMGEO_REAL_DIR`` where the checkout has no ``../shared``, e.g. a
#: git worktree elsewhere)
REAL = Path(os.environ.get("PTRMGEO_REAL_DIR", ROOT.parent / "shared" / "data" / "real"))
TILES = ("srtm30m_bigtujunga_utm11.tif", "N42E001.hgt", "srtm3_N27E088_kangchenjunga.tif")
ALL12 = ("forms", "ternary", "positive", "negative", "intensity", "exposition", "range",
         "variance", "elongation", "azimuth", "extend", "width")
#: (label, outputs, extra parameters)
CASES = (
    ("forms", ("forms",), {}),
    ("forms, dist=3", ("forms",), {"dist": 3}),
    ("ternary", ("ternary",), {}),
    ("intensity", ("intensity",), {}),
    ("extend", ("extend",), {}),
    ("azimuth", ("azimuth",), {}),
    ("width", ("width",), {}),
    ("all 12 outputs", ALL12, {}),
)

#: the timing loop, run in a subprocess with the tree under test first on sys.path
CHILD = r"""
import json, sys, time
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
tiles, cases, repeats = json.loads(sys.argv[1])
out = {}
for tile in tiles:
    dem = open_dem(tile).load()
    for label, outs, extra in cases:  # compile / warm the caches
        geomorphons(dem, search=10, outputs=tuple(outs), threads=1, **extra)
    best = {}
    for _ in range(repeats):
        for label, outs, extra in cases:
            t0 = time.thread_time()
            geomorphons(dem, search=10, outputs=tuple(outs), threads=1, **extra)
            best[label] = min(best.get(label, 1e9), time.thread_time() - t0)
    out[tile] = best
print(json.dumps(out))
"""


def run_tree(tree: Path, tiles: list[str], repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    arg = json.dumps([tiles, [list(c) for c in CASES], repeats])
    proc = subprocess.run([sys.executable, "-c", CHILD, arg], env=env, cwd=tempfile.gettempdir(),
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", required=True, help="the earlier commit (any git revision)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--load-note", default="", help="what else ran on the machine")
    args = ap.parse_args()
    tiles = [str(REAL / t) for t in TILES if (REAL / t).is_file()]
    if not tiles:
        print(f"no real tiles under {REAL}", file=sys.stderr)
        return 2
    base_rev = short_rev(args.base)
    head_rev = short_rev("HEAD")
    dirty = tree_is_dirty()
    best: dict[str, dict] = {"base": {}, "now": {}}
    per_round: list[dict[str, dict]] = []
    with base_worktree(base_rev) as wt:
        for r in range(args.rounds):
            per_round.append({})
            trees = (("base", wt), ("now", ROOT))
            # the order swapped every round: neither tree always runs first
            for key, tree in trees if r % 2 == 0 else trees[::-1]:
                res = run_tree(tree, tiles, args.repeats)
                per_round[-1][key] = res
                for tile, cases in res.items():
                    for label, t in cases.items():
                        cur = best[key].setdefault(tile, {})
                        cur[label] = min(cur.get(label, 1e9), t)
                print(f"round {r + 1} {key} done", file=sys.stderr, flush=True)
    sys.path.insert(0, str(HERE))
    from bench_geomorphons import cpu_info

    run = {"date": datetime.now(UTC).isoformat(timespec="seconds"), "base": base_rev,
           "now": head_rev + (" + uncommitted changes" if dirty else ""), "cpu": cpu_info(),
           "rounds": args.rounds, "repeats": args.repeats, "load_note": args.load_note,
           "best_s": best, "rounds_s": per_round}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "kernel_ab.json").write_text(json.dumps(run, indent=1))
    write_markdown(run)
    return 0


def write_markdown(run: dict) -> None:
    cpu = run["cpu"]
    lines = [
        "# Geomorphon kernel: now against an earlier commit, side by side",
        "",
        f"Run {run['date']}: commit {run['now']} against {run['base']}, alternating "
        f"subprocesses, {run['rounds']} rounds x best of {run['repeats']}, search 10, 1 thread, "
        f"thread CPU time. CPU: {cpu['model']} (SIMD: {', '.join(cpu['simd'])}"
        f"{'' if cpu['avx512'] else '; no AVX-512'}). {run['load_note']} "
        "Written by `benchmarks/bench_kernel_ab.py`.",
        "",
        "The speed-up is that of the best times over all rounds; its range is that of the "
        "rounds' own speed-ups (each round's best of the repeats, the two trees run one after "
        "the other), a measure of the noise.",
        "",
        "| DEM | case | before ms | now ms | speed-up | range over rounds | before / forms "
        "| now / forms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    rounds = run.get("rounds_s", [])
    for tile, cases in run["best_s"]["now"].items():
        base = run["best_s"]["base"][tile]
        for label, t in cases.items():
            b = base[label]
            each = [r["base"][tile][label] / r["now"][tile][label] for r in rounds]
            spread = f"{min(each):.2f}-{max(each):.2f}x" if each else "-"
            lines.append(
                f"| {Path(tile).name} | {label} | {b * 1e3:.1f} | {t * 1e3:.1f} | {b / t:.2f}x "
                f"| {spread} | {b / base['forms']:.2f}x | {t / cases['forms']:.2f}x |")
    (RESULTS / "kernel_ab.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
