"""A resume keeps the work done: ``ptrmgeo map`` / ``geomorphons`` to Zarr killed (SIGKILL)
at fractions of a full run, then rerun; what the rerun recomputes, beside a full run.

Regions are started in order, a few at a time (``ptrmgeo.ordered``), so a kill at x % of
the run should leave about x % of the regions marked and the rerun should recompute about
(1 - x) of the regions, plus the few that were in flight. The same is measured, side by
side in one run, for an earlier commit (``--base``, default the commit before
``ptrmgeo/ordered.py`` landed: every region in one graph), checked out beside the working
tree, on dask's threaded scheduler (``--cluster none``) and on a LocalCluster of threads
(``--cluster local``, the default deployment).

The kills land on CPU time, not wall time: after the process has used its start-up's CPU
seconds (a run with nothing to do) plus x of the CPU seconds of the full run's work. On a
machine shared with other work, wall time stretches with the load and CPU time much less,
so the kill lands at about the same point of the work however loaded the machine is.
What the rerun recomputed is counted in the store, not timed: the region markers and
output chunk files it wrote (their mtimes are after its start). Times (wall and CPU) are
a second column. Every rerun's chunk files are compared with the full run's, byte for
byte.

Every command runs in its own process, as a user's would; each tree is run once on a
small input first (numba compiles into a fresh worktree's ``__pycache__``).

    python benchmarks/bench_resume.py --out benchmarks/results/resume.md

``--large``: this tree only, on mosaics big enough that the start-up is a small share of a
run (2.6 G cells for the map, 1.7 G for geomorphons; a full run is minutes), killed at 50
and 85 % of the full run's CPU seconds; the rerun's CPU and wall against 1 - x, the
difference split in start-up, work in flight and the rest:

    python benchmarks/bench_resume.py --large --out benchmarks/results/resume_large.md
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shutil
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
SCHEDULERS = {"threaded": ["--cluster", "none"], "LocalCluster": ["--cluster", "local"]}
MARKERS = Path("_ptrmgeo") / "regions_done" / "c"
COORDS = ("x", "y", "spatial_ref")  #: written with the template, never by a region
KANG = ROOT / "catalogs" / "dems" / "srtm3_N27E088_kangchenjunga.tif"


def before_ordered() -> str:
    """The commit before ``ptrmgeo/ordered.py`` was added."""
    first = subprocess.run(["git", "log", "--diff-filter=A", "--format=%H", "--",
                            "ptrmgeo/ordered.py"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()[-1]
    return f"{first}~1"


def _files(store: Path, since_ns: int = 0) -> dict[str, Path]:
    """Chunk files of the outputs and region markers (relative path -> path), those
    modified at or after ``since_ns`` only when given."""
    out = {}
    for root, _, names in os.walk(store):
        rel = Path(root).relative_to(store).parts
        if "c" not in rel or rel[0] in COORDS:
            continue
        for n in names:
            p = Path(root, n)
            if not n.endswith(".partial") and p.stat().st_mtime_ns >= since_ns:
                out[p.relative_to(store).as_posix()] = p
    return out


def _split(files: dict[str, Path]) -> tuple[int, int]:
    """(region markers, output chunk files) among ``files``."""
    marks = sum(1 for k in files if k.startswith(MARKERS.as_posix()))
    return marks, len(files) - marks


def _digests(store: Path) -> dict[str, str]:
    return {k: hashlib.sha1(p.read_bytes()).hexdigest() for k, p in _files(store).items()}


def _total(store: Path) -> int:
    """Regions of the store (the length of its marker array)."""
    meta = json.loads((store / MARKERS.parent / "zarr.json").read_text())
    return int(meta["shape"][0])


def _marks(store: Path) -> int:
    """Region markers written in ``store`` (one chunk file each; a listing, not a walk)."""
    try:
        return sum(1 for e in os.scandir(store / MARKERS) if not e.name.endswith(".partial"))
    except FileNotFoundError:
        return 0


def _run(cmd: list[str], env: dict, store: Path | None = None,
         kill_after_cpu: float | None = None, *, from_start: bool = False,
         poll: float = 0.02) -> dict:
    """Run ``cmd`` in its own process group: wall and CPU seconds, and, watching
    ``store``, the CPU seconds used when its template appeared (the start of the compute
    phase: ``write_zarr`` makes it just before computing) and when its markers were all
    set. With ``kill_after_cpu``: SIGKILL to the process group once the process has used
    that many CPU seconds beyond the template's appearance (the start-up, however long,
    is not counted), or since it started (``from_start``); the CPU and wall seconds at
    the kill are returned."""
    import psutil

    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, text=True,
                                start_new_session=True)
        ps = psutil.Process(proc.pid)
        at_template = at_last = killed = None
        regions = 0
        timeline: list[tuple[float, float, int]] = []  # (wall, CPU, markers) at each change
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        while pid == 0:
            c = ps.cpu_times()  # a zombie's too, until it is reaped
            cpu = c.user + c.system
            if store is not None and at_template is None and (store / "zarr.json").exists():
                at_template = cpu
                regions = _total(store)
            if regions and at_last is None:
                marks = _marks(store)
                if not timeline or marks != timeline[-1][2]:
                    timeline.append((round(time.perf_counter() - t0, 2), round(cpu, 2), marks))
                if marks >= regions:
                    at_last = cpu
            start = 0.0 if from_start else at_template
            if kill_after_cpu is not None and killed is None and start is not None \
                    and cpu >= start + kill_after_cpu:
                os.killpg(proc.pid, signal.SIGKILL)  # not Popen.send_signal: it reaps
                killed = (cpu, time.perf_counter() - t0)
            time.sleep(poll)
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        wall = time.perf_counter() - t0
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        if kill_after_cpu is not None and code != -signal.SIGKILL:
            print(f"  ended ({code}) before the kill", flush=True)
        elif kill_after_cpu is None and code:
            err.seek(0)
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{err.read()[-2000:]}")
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "at_template": at_template,
            "at_last": at_last, "kill_cpu": killed and killed[0],
            "kill_wall": killed and killed[1], "timeline": timeline}


def _load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


def measure(name: str, cmd: list[str], store: Path, env: dict,
            fractions: tuple[float, ...] = FRACTIONS, *, of_run: bool = False,
            poll: float = 0.02) -> dict:
    """A full run (watched: the CPU seconds of its compute phase, from the template's
    appearance to the last region's marker) and a run with nothing to do; then for each
    fraction x, a fresh run killed once it has used x of that compute phase's CPU
    seconds beyond its own template's appearance (``of_run``: x of the full run's CPU
    seconds since its start), and its rerun.

    The rerun's cost beside the ideal ``1 - x`` (x: the killed run's CPU at the kill over
    the full run's) is split in full-run CPU shares: *start-up* (the run with nothing to
    do), *in flight* (the killed run's CPU seconds since its last marker: work lost) and
    the rest. Each run's markers are followed (``timeline``: wall, CPU, markers)."""
    load = _load()
    shutil.rmtree(store, ignore_errors=True)
    full = _run(cmd, env, store, poll=poll)
    reference = _digests(store)
    regions, chunks = _split(_files(store))
    work = full["at_last"] - full["at_template"]
    # the fixed cost of a run: start-up, imports, graph, finding every region done
    idle = _run(cmd, env, poll=poll)
    rows = []
    for x in fractions:
        shutil.rmtree(store, ignore_errors=True)
        load_kill = _load()
        kill = _run(cmd, env, store, kill_after_cpu=x * (full["cpu"] if of_run else work),
                    from_start=of_run, poll=poll)
        marked, written = _split(_files(store))
        start = time.time_ns()
        rerun = _run(cmd, env, store, poll=poll)
        redone, rechunks = _split(_files(store, start))
        same = _digests(store) == reference
        row = {
            "killed_at": x, "regions_marked": marked, "chunks_at_kill": written,
            "regions_rerun": redone, "chunks_rerun": rechunks, "identical": same,
            "rerun_s": round(rerun["wall"], 2), "rerun_cpu_s": round(rerun["cpu"], 2),
            "rerun_over_full": round(rerun["wall"] / full["wall"], 3),
            "cpu_over_full": round(rerun["cpu"] / full["cpu"], 3),
            "cpu_work_over_full": round((rerun["cpu"] - idle["cpu"]) / work, 3),
            "load_at_kill": load_kill, "timeline": kill["timeline"],
            "rerun_timeline": rerun["timeline"]}
        if kill["kill_cpu"] is not None:
            x_cpu = kill["kill_cpu"] / full["cpu"]
            # share of the compute done at the kill (its template's CPU: its start-up)
            # the killed run's CPU since its last marker (or its template): work lost
            last = kill["timeline"][-1][1] if kill["timeline"] and kill["timeline"][-1][2] \
                else kill["at_template"]
            lost = 0.0 if last is None else kill["kill_cpu"] - last
            row.update({
                "x_regions": round(marked / regions, 3), "x_cpu": round(x_cpu, 3),
                "x_wall": round(kill["kill_wall"] / full["wall"], 3),
                "ideal": round(1 - x_cpu, 3),
                "startup_share": round(idle["cpu"] / full["cpu"], 3),
                "in_flight_share": round(lost / full["cpu"], 3)})
            row["rest_share"] = round(row["cpu_over_full"] - row["ideal"]
                                      - row["startup_share"] - row["in_flight_share"], 3)
        rows.append(row)
        print(f"{name}: killed at {x:.0%}: {marked}/{regions} regions marked "
              f"({written}/{chunks} chunk files; CPU {row.get('x_cpu', 0):.0%}, wall "
              f"{row.get('x_wall', 0):.0%} of the full run's); the rerun recomputed "
              f"{redone}/{regions} regions ({rechunks} chunk files), {rerun['wall']:.1f} s = "
              f"{row['rerun_over_full']:.0%} of {full['wall']:.1f} s, CPU "
              f"{row['cpu_over_full']:.0%} (ideal {row.get('ideal', 0):.0%}; beyond a run "
              f"with nothing to do: {row['cpu_work_over_full']:.0%} of the compute); "
              f"identical: {same}", flush=True)
    return {"name": name, "full_s": round(full["wall"], 2), "full_cpu_s": round(full["cpu"], 2),
            "compute_cpu_s": round(work, 2), "startup_cpu_s": round(full["at_template"], 2),
            "idle_s": round(idle["wall"], 2), "idle_cpu_s": round(idle["cpu"], 2),
            "regions": regions, "chunks": chunks, "load": load, "kills": rows,
            "timeline": full["timeline"]}


def _warm(tree: Path, tmp: Path) -> None:
    """Compile the numba kernels into ``tree`` (a small map and geomorphons)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    base = [sys.executable, "-m", "ptrmgeo", "-q"]
    _run([*base, "geomorphons", str(KANG), str(tmp / "warm.tif"), "--search", "5",
          "--overwrite"], env)
    _run([*base, "map", str(KANG), str(tmp / "warm_map.tif"), "--window", "40km", "--step",
          "10km", "--overwrite"], env)


def _table(results: dict, args: argparse.Namespace) -> list[str]:
    lines = ["# Resume after a kill: what the rerun recomputes", "",
             f"`python benchmarks/bench_resume.py --map-rows {args.map_rows} --forms-rows "
             f"{args.forms_rows}` ({os.cpu_count()} cores; each command its own process; "
             "SIGKILL once the process has used the given fraction of the full run's compute "
             "CPU seconds beyond the moment its store's template appeared).", "",
             "*compute*: the full run's CPU seconds from its template's appearance to its last "
             "region's marker. *regions rerun*: regions whose markers the rerun set, counted "
             "in the store (the ideal: the regions not marked at the kill, i.e. about (1 - x) "
             "plus those in flight). *rerun CPU*: the rerun's CPU seconds over the full "
             "run's; *beyond idle*: its CPU seconds beyond a run with nothing to do, over "
             "the compute's. *identical*: the rerun's chunk files equal the full run's byte "
             "for byte. *load*: 1/5/15-minute load averages before the row's full run.", "",
             "| command | scheduler | code | full run wall (CPU; compute) | nothing to do "
             "wall (CPU) | load | killed at | regions marked | regions rerun | chunk files "
             "rerun | rerun CPU / full | beyond idle / compute | rerun wall / full | "
             "identical |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
             "| --- |"]
    for r in results["runs"]:
        for k in r["kills"]:
            lines.append(
                f"| {r['command']} ({r['cells'] / 1e6:.0f} M cells) | {r['scheduler']} | "
                f"{r['code']} | {r['full_s']:.0f} s ({r['full_cpu_s']:.0f} s; "
                f"{r['compute_cpu_s']:.0f} s) | {r['idle_s']:.0f} s ({r['idle_cpu_s']:.0f} s) "
                f"| {r['load']} | {k['killed_at']:.0%} | {k['regions_marked']}/{r['regions']} "
                f"| {k['regions_rerun']}/{r['regions']} | {k['chunks_rerun']}/{r['chunks']} | "
                f"{k['cpu_over_full']:.0%} | {k['cpu_work_over_full']:.0%} | "
                f"{k['rerun_over_full']:.0%} | {'yes' if k['identical'] else 'NO'} |")
    return lines


def _imports_cpu(env: dict) -> float:
    """CPU seconds of a process that only imports what ``map`` / ``geomorphons`` load."""
    mods = ("ptrmgeo.cli, ptrmgeo.pipeline.maps, ptrmgeo.io.forms, ptrmgeo.io.zarr_store, "
            "ptrmgeo.ordered, distributed.system")
    return _run([sys.executable, "-c", f"import {mods}"], env)["cpu"]


def _large_table(results: dict, args: argparse.Namespace) -> list[str]:
    lines = ["# Resume after a kill on large mosaics: rerun time against 1 - x", "",
             f"`python benchmarks/bench_resume.py --large --map-rows {args.map_rows} "
             f"--map-cols {args.map_cols} --forms-rows {args.forms_rows} --forms-cols "
             f"{args.forms_cols}` ({os.cpu_count()} cores; each command its own process, "
             "under `nice`; SIGKILL to its process group once it has used x of the full "
             "run's CPU seconds).", "",
             "*x*: the killed run's share of the full run at the kill, in regions marked, "
             "CPU seconds and wall seconds. *ideal*: 1 - x (CPU). *rerun CPU / full*: the "
             "rerun's CPU seconds (process and children) over the full run's; the "
             "difference from the ideal split into *start-up* (a run with nothing to do, "
             "over the full run: imports, sea overview, store open, graph), *in flight* "
             "(the killed run's CPU seconds since its last region marker: work lost) and "
             "*rest* (what is left: the rerun's first regions recompute the halo input "
             "they share with the regions before them; speed changes with the load). "
             "*left, in the full run*: the full run's CPU seconds after it had set as many "
             "markers as the killed run (to its end), over its total: what the regions "
             "left cost there; *beyond*: the rerun's CPU share less that (start-up, the "
             "first regions' halo input, speed). "
             "*identical*: every output chunk file and region marker of the rerun's store "
             "equals the full run's byte for byte.", "",
             "| command | full run wall (CPU; start-up before the compute; compute) | "
             "nothing to do wall (CPU; of which imports) | load at the full run / the kill "
             "| killed at | x: regions marked | x: CPU | x: wall | regions rerun | "
             "rerun wall / full | rerun CPU / full | ideal 1 - x | start-up | in flight | "
             "rest | left, in the full run | beyond | identical |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
             "| --- | --- | --- | --- | --- |"]
    for r in results["runs"]:
        for k in r["kills"]:
            if "x_cpu" not in k:
                continue
            at = {m: c for _, c, m in r["timeline"]}
            left = (r["full_cpu_s"] - at[k["regions_marked"]]) / r["full_cpu_s"]
            lines.append(
                f"| {r['command']} ({r['cells'] / 1e6:.0f} M cells) | {r['full_s']:.0f} s "
                f"({r['full_cpu_s']:.0f} s; {r['startup_cpu_s']:.1f} s; "
                f"{r['compute_cpu_s']:.0f} s) | {r['idle_s']:.0f} s ({r['idle_cpu_s']:.1f} "
                f"s; {r['imports_cpu_s']:.1f} s) | {r['load']} / {k['load_at_kill']} | "
                f"{k['killed_at']:.0%} | {k['regions_marked']}/{r['regions']} = "
                f"{k['x_regions']:.0%} | {k['x_cpu']:.0%} | {k['x_wall']:.0%} | "
                f"{k['regions_rerun']}/{r['regions']} | {k['rerun_over_full']:.0%} | "
                f"{k['cpu_over_full']:.0%} | {k['ideal']:.0%} | {k['startup_share']:.1%} | "
                f"{k['in_flight_share']:.1%} | {k['rest_share']:+.1%} | {left:.1%} | "
                f"{k['cpu_over_full'] - left:+.1%} | {'yes' if k['identical'] else 'NO'} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None, help="earlier commit to compare with (default: "
                    "the one before ptrmgeo/ordered.py)")
    ap.add_argument("--base-tree", type=Path, default=None,
                    help="a checkout of --base to use (its numba cache kept) instead of a "
                         "temporary worktree")
    ap.add_argument("--out", type=Path, default=None, help="results .md (and .json beside)")
    ap.add_argument("--large", action="store_true",
                    help="large mosaics, this tree only, the threaded scheduler, kills at 50 "
                         "and 85 %% of the full run's CPU seconds: rerun time against 1 - x")
    ap.add_argument("--map-rows", type=int, default=None,
                    help="tile rows of the map's mosaic (default 45; --large: 60)")
    ap.add_argument("--map-cols", type=int, default=None,
                    help="tile columns of the map's mosaic (default 5: 324 M cells with 45 "
                         "rows; --large: 30, 2.6 G cells)")
    ap.add_argument("--forms-rows", type=int, default=None,
                    help="tile rows of the geomorphons mosaic (default 36; --large: 60)")
    ap.add_argument("--forms-cols", type=int, default=None,
                    help="tile columns of the geomorphons mosaic (default 2: 104 M cells "
                         "with 36 rows; --large: 20, 1.7 G cells)")
    ap.add_argument("--commands", default="map,geomorphons")
    ap.add_argument("--schedulers", default=None,
                    help=f"default {','.join(SCHEDULERS)}; --large: threaded")
    ap.add_argument("--fractions", default=None,
                    help=f"default {','.join(str(f) for f in FRACTIONS)}; --large: 0.5,0.85")
    args = ap.parse_args(argv)
    for name, small, large in (("map_rows", 45, 60), ("map_cols", 5, 30), ("forms_rows", 36, 60),
                               ("forms_cols", 2, 20),
                               ("schedulers", ",".join(SCHEDULERS), "threaded"),
                               ("fractions", ",".join(str(f) for f in FRACTIONS), "0.5,0.85")):
        if getattr(args, name) is None:
            setattr(args, name, large if args.large else small)
    base_rev = args.base or before_ordered()
    fractions = tuple(float(f) for f in args.fractions.split(","))
    results = {"fractions": fractions, "cores": os.cpu_count(), "runs": []}
    given = contextlib.nullcontext(args.base_tree) if args.base_tree or args.large else None
    with tempfile.TemporaryDirectory() as tmp, given or base_worktree(base_rev) as base:
        tmp = Path(tmp)
        big, big_cells = mosaic_vrt(args.map_rows, tmp, cols=args.map_cols)
        small, small_cells = mosaic_vrt(args.forms_rows, tmp, cols=args.forms_cols)
        commands = {
            "map": (["map", str(big), "{store}", "--window", "40km", "--step", "10km",
                     "--no-progress"], big_cells),
            "geomorphons": (["geomorphons", str(small), "{store}", "--search", "5",
                             "--no-progress"], small_cells),
        }
        now = short_rev("HEAD") + ("+changes" if tree_is_dirty() else "")
        trees = ((f"now ({now})", ROOT),) if args.large else (
            (f"before ({short_rev(base_rev)})", base), (f"now ({now})", ROOT))
        for _, tree in trees:
            _warm(tree, tmp)
        table = _large_table if args.large else _table
        for what in args.commands.split(","):
            words, cells = commands[what]
            for sched in args.schedulers.split(","):
                for label, tree in trees:
                    env = dict(os.environ, PYTHONPATH=str(tree))
                    store = tmp / f"{what}.zarr"
                    cmd = [sys.executable, "-m", "ptrmgeo", "-q",
                           *[w.replace("{store}", str(store)) for w in words],
                           *SCHEDULERS[sched]]
                    if args.large:
                        cmd = ["nice", *cmd]
                    row = measure(f"{what} {sched} {label}", cmd, store, env, fractions,
                                  of_run=args.large, poll=0.1 if args.large else 0.02)
                    row.update({"command": what, "code": label, "cells": cells,
                                "scheduler": sched, "imports_cpu_s": _imports_cpu(env)})
                    results["runs"].append(row)
                    if args.out:  # as it goes: a long run keeps what it measured
                        args.out.with_suffix(".json").write_text(
                            json.dumps(results, indent=2) + "\n")
                        args.out.write_text("\n".join(table(results, args)) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
