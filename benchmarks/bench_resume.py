"""A resume keeps the work done: ``ptrmgeo map`` / ``geomorphons`` to Zarr killed (SIGKILL)
at measured fractions of a full run, then rerun; the rerun's time over the full run's.

Regions are started in order, a few at a time (``ptrmgeo.ordered``), so a kill at x % of
the run should leave about x % of the regions marked and the rerun should take about
(1 - x) of a full run plus the start-up (imports, the template check). The same is
measured, side by side in one run, for an earlier commit (``--base``, default ``main``
before this change: every region in one graph), checked out beside the working tree.

Sized to run in a few minutes on 2 shared cores: the map of a VRT of the bundled
Kangchenjunga SRTM 3" tile repeated 20 rows x 5 columns (24 001 x 6 001 = 144 M cells;
its 200 m grid is ~11 regions of 1050 rows), 40 km windows, 10 km steps; the forms of a
12 x 2 mosaic (14 401 x 2 401 = 35 M cells, 1024-row regions: 15) at search 5. Every
command runs in its own process, as a user's would.

    python benchmarks/bench_resume.py --out benchmarks/results/resume.md
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _worktree import ROOT, base_worktree, short_rev, tree_is_dirty  # noqa: E402
from bench_continental import mosaic_vrt  # noqa: E402

FRACTIONS = (0.3, 0.55, 0.85)


def _marked(store: Path) -> int:
    folder = store / "_ptrmgeo" / "regions_done" / "c"
    return sum(1 for p in folder.iterdir() if p.is_file() and p.name.isdigit()) \
        if folder.is_dir() else 0


def _total(store: Path) -> int:
    meta = json.loads((store / "_ptrmgeo" / "regions_done" / "zarr.json").read_text())
    return int(meta["shape"][0])


def _run(cmd: list[str], env: dict, kill_after: float | None = None) -> float:
    """Seconds ``cmd`` ran (to its end, or to the SIGKILL after ``kill_after`` s)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    if kill_after is None:
        _, err = proc.communicate()
        if proc.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{err[-2000:]}")
        return time.perf_counter() - t0
    try:
        proc.wait(kill_after)
        raise RuntimeError(f"{' '.join(cmd)} ended before the kill at {kill_after:.1f} s")
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return time.perf_counter() - t0


def measure(name: str, cmd: list[str], store: Path, env: dict) -> dict:
    """A full run, then for each fraction x: a fresh run killed after its start-up plus x of
    its work (a full run's time beyond a run with nothing to do), and its rerun."""
    import shutil

    shutil.rmtree(store, ignore_errors=True)
    full = _run(cmd, env)
    total = _total(store)
    # the fixed cost of a run: start-up, imports, graph, finding every region done
    overhead = _run(cmd, env)
    rows = []
    for x in FRACTIONS:
        shutil.rmtree(store, ignore_errors=True)
        _run(cmd, env, kill_after=overhead + x * (full - overhead))
        marked = _marked(store)
        rerun = _run(cmd, env)
        work = (rerun - overhead) / max(1e-9, full - overhead)
        rows.append({"killed_at": x, "regions_marked": marked, "regions": total,
                     "rerun_s": round(rerun, 2), "rerun_over_full": round(rerun / full, 3),
                     "work_over_full": round(work, 3)})
        print(f"{name}: killed at {x:.0%}: {marked}/{total} regions marked, rerun "
              f"{rerun:.1f} s = {rerun / full:.0%} of {full:.1f} s (beyond the {overhead:.1f} s "
              f"of a run with nothing to do: {work:.0%})", flush=True)
    return {"name": name, "full_s": round(full, 2), "overhead_s": round(overhead, 2),
            "kills": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="main", help="earlier commit to compare with")
    ap.add_argument("--out", type=Path, default=None, help="results .md (and .json beside)")
    ap.add_argument("--map-rows", type=int, default=20,
                    help="tile rows of the map's mosaic (5 columns; 20: 144 M cells)")
    ap.add_argument("--forms-rows", type=int, default=12,
                    help="tile rows of the geomorphons mosaic (2 columns; 12: 35 M cells)")
    args = ap.parse_args(argv)
    results = {"fractions": FRACTIONS, "cores": os.cpu_count(), "runs": []}
    with tempfile.TemporaryDirectory() as tmp, base_worktree(args.base) as base:
        tmp = Path(tmp)
        big, big_cells = mosaic_vrt(args.map_rows, tmp, cols=5)
        small, small_cells = mosaic_vrt(args.forms_rows, tmp, cols=2)
        commands = {
            "map": (["map", str(big), "{store}", "--window", "40km", "--step", "10km",
                     "--no-progress"], big_cells),
            "geomorphons": (["geomorphons", str(small), "{store}", "--search", "5",
                             "--no-progress"], small_cells),
        }
        now = short_rev("HEAD") + ("+changes" if tree_is_dirty() else "")
        for what, (words, cells) in commands.items():
            for label, tree in ((f"{args.base} ({short_rev(args.base)})", base),
                                (f"this change ({now})", ROOT)):
                env = dict(os.environ, PYTHONPATH=str(tree))
                store = tmp / f"{what}.zarr"
                cmd = [sys.executable, "-m", "ptrmgeo", "-q",
                       *[w.replace("{store}", str(store)) for w in words]]
                row = measure(f"{what} {label}", cmd, store, env)
                row.update({"command": what, "code": label, "cells": cells})
                results["runs"].append(row)
    if args.out:
        args.out.with_suffix(".json").write_text(json.dumps(results, indent=2) + "\n")
        lines = ["# Resume after a kill: rerun time over a full run", "",
                 f"`python benchmarks/bench_resume.py --map-rows {args.map_rows} --forms-rows "
                 f"{args.forms_rows}` ({os.cpu_count()} cores; each command its own process; "
                 "SIGKILL after the start-up plus the given fraction of the full run's work).",
                 "",
                 "*nothing to do* is a rerun of a finished store (start-up, imports, graph); "
                 "*work* is a run's time beyond it.", "",
                 "| command | code | full run | nothing to do | killed at | regions marked | "
                 "rerun | rerun / full | work: rerun / full |",
                 "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in results["runs"]:
            for k in r["kills"]:
                lines.append(f"| {r['command']} ({r['cells'] / 1e6:.0f} M cells) | {r['code']} "
                             f"| {r['full_s']:.1f} s | {r['overhead_s']:.1f} s | "
                             f"{k['killed_at']:.0%} | {k['regions_marked']}/{k['regions']} | "
                             f"{k['rerun_s']:.1f} s | {k['rerun_over_full']:.0%} | "
                             f"{k['work_over_full']:.0%} |")
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
