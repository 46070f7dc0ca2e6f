"""End-to-end pipeline benchmark: SRTM tiles on disk -> lazy mosaic -> forms -> Zarr.

Synthesises 1" SRTM ``.hgt`` tiles (3601² each, int16 big-endian, shared edge rows and
columns like real SRTM) for a grid of tiles, then runs ``ptrmgeo geomorphons TILES...
OUT.zarr`` in a fresh process per configuration and records wall time, Mcells/s and
the peak resident memory of that process (``ru_maxrss``).

    python benchmarks/bench_pipeline.py                       # 2x2 tiles, search 3/10, 1-2 threads
    python benchmarks/bench_pipeline.py --tiles 6 --searches 10 --threads 2 --memory
    python benchmarks/bench_pipeline.py --memory --clusters none,local --repeats 3 --base HEAD~1

``--memory`` runs the 6 x 6-tile mosaic (21601², 467 M cells: 1.9 GB as float32, 3.7 GB
twice over) with the CLI's default chunks (1024 x 8192, Zarr chunks 1024²) and checks the
peak RSS against the stated bound: the
interpreter and its libraries, GDAL's block cache (GDAL_CACHEMAX, 256 MB from the CLI) and
the Zarr region being written (one band of chunk rows across the mosaic) — it grows with
the mosaic's width, never with its height.
``--base REV`` also runs that earlier commit (a temporary git worktree) end to end,
alternating with this tree, for a speed-up measured in the same run.
Results go to ``benchmarks/results/pipeline.{json,md}`` (earlier runs kept).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from _worktree import base_worktree, short_rev

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
N1 = 3601  # 1" SRTM tile


def tile_name(lat: int, lon: int) -> str:
    return f"{'N' if lat >= 0 else 'S'}{abs(lat):02d}{'E' if lon >= 0 else 'W'}{abs(lon):03d}.hgt"


def _vs_previous(runs: list[dict], row: dict) -> float | None:
    """This row's run rate over the last earlier run's rate for the same mosaic, cluster,
    search, threads and chunks (None when there is none)."""
    same = ("tiles", "cluster", "search", "threads", "chunks")
    for run_rec in reversed(runs):
        for old in run_rec.get("rows", []):
            if all(old.get(k, "local" if k == "cluster" else None) == row[k] for k in same) \
                    and old.get("mcells_per_s_run"):
                return round(row["mcells_per_s_run"] / old["mcells_per_s_run"], 2)
    return None


def synth_tiles(out: Path, n: int, lat0: int = 45, lon0: int = 7) -> list[Path]:
    """n x n SRTM 1" tiles of one continuous fractal surface (shared edges equal)."""
    size = (N1 - 1) * n + 1
    rng = np.random.default_rng(42)
    # cheap smooth terrain: sum of random sinusoids, evaluated per tile
    k = rng.uniform(0.0005, 0.03, size=(10, 2))
    ph = rng.uniform(0, 2 * np.pi, size=10)
    amp = 1500.0 / np.arange(1, 11) ** 0.8
    paths = []
    for ti in range(n):
        for tj in range(n):
            r0, c0 = ti * (N1 - 1), tj * (N1 - 1)
            rr = np.arange(r0, r0 + N1, dtype=np.float64)[:, None]
            cc = np.arange(c0, c0 + N1, dtype=np.float64)[None, :]
            z = np.zeros((N1, N1))
            for a, (ky, kx), p in zip(amp, k, ph, strict=True):
                z += a * np.sin(ky * rr + kx * cc + p)
            z = (z + 3000).clip(0, 9000).astype(">i2")
            lat = lat0 + (n - 1 - ti)
            path = out / tile_name(lat, lon0 + tj)
            z.tofile(path)
            paths.append(path)
    assert size == (N1 - 1) * n + 1
    return paths


def run(tiles: list[Path], store: Path, search: int, threads: int, chunks: str | None,
        cluster: str, tree: Path | None = None) -> dict:
    """One end-to-end CLI run in a fresh process (``tree``: an earlier commit's checkout to
    import ``ptrmgeo`` from, default this one)."""
    wrapper = ("import resource, sys; from ptrmgeo.cli import main; rc = main(sys.argv[1:]); "
               "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); "
               "sys.exit(rc)")
    cmd = [sys.executable, "-c", wrapper, "-q", "geomorphons", *map(str, tiles), str(store),
           "--search", str(search), "--overwrite", "--threads-per-worker", str(threads),
           "--no-progress", "--cluster", cluster]
    if chunks:
        cmd += ["--chunks", chunks]
    env = None if tree is None else dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env,
                          cwd=None if tree is None else tempfile.gettempdir())
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    lines = proc.stdout.strip().splitlines()
    peak_kib = int(next(line.split()[1] for line in lines if line.startswith("MAXRSS")))
    summary = " ".join(line for line in lines if not line.startswith("MAXRSS"))
    # "ptrmgeo geomorphons: N cells in S s (...)": the run itself, without the Python start
    run_s = float(re.search(r"cells in ([0-9.]+) s", summary).group(1))
    return {"seconds": round(dt, 2), "run_seconds": run_s,
            "peak_rss_mb": round(peak_kib / 1024, 1), "summary": summary}


_COMPUTE_ONLY = """
import sys, time
import dask
from ptrmgeo.pipeline.chunking import DEFAULT_CHUNKS
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
what, search, threads, tiles = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
t0 = time.perf_counter()
dem = open_dem(tiles, chunks=DEFAULT_CHUNKS)
x = dem.data if what == "read" else geomorphons(dem, search=search).data
with dask.config.set(scheduler="threads", num_workers=threads):
    (x == 0).sum().compute()  # a reduction: nothing kept, nothing written
print("SECONDS", time.perf_counter() - t0)
"""


def run_without_write(tiles: list[Path], what: str, search: int, threads: int) -> float:
    """Seconds to read the mosaic (``what="read"``) or read it and compute the forms
    (``"compute"``), the CLI's chunks, threaded scheduler, reduced to one number so that
    nothing is written: the rates the end-to-end run is compared with."""
    proc = subprocess.run([sys.executable, "-c", _COMPUTE_ONLY, what, str(search), str(threads),
                           *map(str, tiles)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return float(proc.stdout.split("SECONDS")[-1])


def _configurations(args, tiles, work, cells, chunk_text, base_tree, base_rev, rows,
                    without_write) -> None:
    """Each configuration's best end-to-end run (and, with ``base_tree``, the earlier
    commit's, alternating), with the runs without writing right after each."""
    if base_tree is not None:  # a fresh checkout compiles its kernels (numba's cache) first
        run(tiles, work / "warm.zarr", 3, 1, args.chunks, "none", tree=base_tree)
        shutil.rmtree(work / "warm.zarr", ignore_errors=True)
    for cluster in args.clusters.split(","):
        for search in (int(s) for s in args.searches.split(",")):
            for threads in (int(t) for t in args.threads.split(",")):
                store = work / f"forms_s{search}_t{threads}.zarr"
                r = None
                base_s = None
                peak = 0.0
                for _ in range(max(1, args.repeats)):
                    rk = run(tiles, store, search, threads, args.chunks, cluster)
                    if base_tree is not None:
                        rb = run(tiles, store, search, threads, args.chunks, cluster,
                                 tree=base_tree)["run_seconds"]
                        base_s = rb if base_s is None else min(base_s, rb)
                    peak = max(peak, rk["peak_rss_mb"])
                    if r is None or rk["run_seconds"] < r["run_seconds"]:
                        r = rk
                    if not args.no_compute_only:
                        # right after each end-to-end run, so that both see the same load
                        for what, s_ in (("read", 0), ("compute", search)):
                            key = (what, s_, threads)
                            t = run_without_write(tiles, what, s_, threads)
                            without_write[key] = min(without_write.get(key, t), t)
                r.update(peak_rss_mb=peak, search=search, threads=threads, cluster=cluster,
                         tiles=f"{args.tiles}x{args.tiles}", cells=cells, chunks=chunk_text,
                         mcells_per_s=round(cells / r["seconds"] / 1e6, 2),
                         mcells_per_s_run=round(cells / r["run_seconds"] / 1e6, 2))
                if base_s is not None:
                    r.update(base=base_rev, base_run_seconds=base_s,
                             vs_base=round(base_s / r["run_seconds"], 2))
                rows.append(r)
                print(json.dumps(r), flush=True)
                shutil.rmtree(store, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tiles", type=int, default=2, help="tiles per side (default 2)")
    ap.add_argument("--searches", default="3,10")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--chunks", default=None,
                    help="dask chunks ROWS,COLS (default: the CLI's, 1024 x 8192)")
    ap.add_argument("--clusters", default="local",
                    help="comma-separated --cluster values to run (default local)")
    ap.add_argument("--memory", action="store_true",
                    help="the 6x6-tile memory run (21601², default chunks, 2 threads, search 10)")
    ap.add_argument("--workdir", default=None, help="where tiles and stores go (default tmp)")
    ap.add_argument("--no-compute-only", action="store_true",
                    help="skip the read-only and read + compute (no write) runs")
    ap.add_argument("--load-note", default="", help="what else ran on the machine")
    ap.add_argument("--base", default=None,
                    help="also run this earlier commit (any git revision) end to end, "
                         "alternating with this tree, for the speed-up against it")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs of each configuration, end-to-end and without writing "
                         "interleaved; the best of each counts (default 1)")
    args = ap.parse_args()
    if args.memory:
        args.tiles, args.searches, args.threads = 6, "10", "2"
    work = Path(args.workdir or tempfile.mkdtemp(prefix="ptrmgeo-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    tiles = synth_tiles(work, args.tiles)
    size = (N1 - 1) * args.tiles + 1
    cells = size * size
    rows = []
    chunk_rows = int(args.chunks.replace("x", ",").split(",")[0]) if args.chunks else 1024
    chunk_text = args.chunks or "1024,8192 (CLI default; Zarr chunks 1024,1024)"
    without_write: dict[tuple[str, int, int], float] = {}  # (what, search, threads) -> s
    base_rev = short_rev(args.base) if args.base else None
    with base_worktree(base_rev) if base_rev else contextlib.nullcontext() as base_tree:
        _configurations(args, tiles, work, cells, chunk_text, base_tree, base_rev, rows,
                        without_write)
    if not args.no_compute_only:
        # the best run without writing of the whole run for every row (they do not depend
        # on the cluster option)
        for r in rows:
            rd = without_write[("read", 0, r["threads"])]
            cp = without_write[("compute", r["search"], r["threads"])]
            r.update(read_s=round(rd, 2), compute_s=round(cp, 2),
                     mcells_per_s_read=round(cells / rd / 1e6, 2),
                     mcells_per_s_compute=round(cells / cp / 1e6, 2),
                     run_over_compute=round(cp / r["run_seconds"], 2))
    # interpreter + numba/dask/distributed/xarray/rasterio/zarr (750 MB), GDAL's block cache
    # (the CLI sets GDAL_CACHEMAX=256 MB) and the Zarr region being written: one band of
    # chunk rows across the mosaic, about 12 float32 copies (input with halo, overlap
    # copies, outputs, encode buffers). It grows with the mosaic's width, not its height.
    band_mb = 12 * chunk_rows * size * 4 / 2**20
    bound_mb = 750 + 256 + band_mb
    float32_twice_mb = cells * 4 * 2 / 2**20
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / "pipeline.json"
    history = json.loads(path.read_text()) if path.exists() else {"runs": []}
    run_rec = {"date": datetime.now(UTC).isoformat(timespec="seconds"),
               "machine": f"{os.cpu_count()} cores", "load_note": args.load_note,
               "repeats": max(1, args.repeats),
               "size": size, "rows": rows,
               "memory_bound_mb": round(bound_mb), "mosaic_float32_x2_mb": round(float32_twice_mb)}
    for r in rows:  # against the last earlier run of the same configuration
        r["vs_previous_run"] = _vs_previous(history["runs"], r)
    history["runs"].append(run_rec)
    path.write_text(json.dumps(history, indent=1))
    md = RESULTS / "pipeline.md"
    lines = ([] if not md.exists() else md.read_text().rstrip().split("\n") + [""])
    if not lines:
        lines = ["# End-to-end pipeline benchmark (SRTM tiles -> mosaic -> forms -> Zarr)", "",
                 "Written by `benchmarks/bench_pipeline.py`; wall time includes the Python start "
                 "(~1.5 s); the summary line in pipeline.json is the run itself.", ""]
    lines += [
        f"## {run_rec['date']}: {args.tiles}x{args.tiles} SRTM 1\" tiles = {size}² "
        f"({cells / 1e6:.0f} M cells), chunks {chunk_text}",
        "",
        *([args.load_note, ""] if args.load_note else []),
        *([f"Best of {run_rec['repeats']} runs each (end-to-end and without writing "
           "interleaved); peak RSS the largest of them.", ""]
          if run_rec["repeats"] > 1 else []),
        "| cluster | search | threads | wall s (with Python start) | run s (summary line) | "
        "Mcells/s wall | Mcells/s run (read → forms → Zarr) | Mcells/s read + forms, no "
        "write | Mcells/s read only | end-to-end / (read + forms) | peak RSS MB | "
        "run vs previous run |" + (" run s at " + rows[0]["base"] + " (same run, alternating) "
                                   "| speed-up against it |" if "base" in rows[0] else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if "base" in rows[0]
                                                              else ""),
    ]
    for r in rows:
        prev = r["vs_previous_run"]
        share = f"{r['run_over_compute'] * 100:.0f} %" if r.get("run_over_compute") else "–"
        lines.append(f"| {r['cluster']} | {r['search']} | {r['threads']} | {r['seconds']} | "
                     f"{r['run_seconds']} | {r['mcells_per_s']} | {r['mcells_per_s_run']} | "
                     f"{r.get('mcells_per_s_compute', '–')} | "
                     f"{r.get('mcells_per_s_read', '–')} | {share} | {r['peak_rss_mb']} | "
                     f"{'–' if prev is None else f'{prev:.2f}x'} |"
                     + (f" {r['base_run_seconds']} | {r['vs_base']:.2f}x |" if "base" in r
                        else ""))
    worst = max(r["peak_rss_mb"] for r in rows)
    verdict = "holds" if worst <= bound_mb else "EXCEEDED"
    lines += ["", f"Memory bound stated: 750 MB + 256 MB GDAL cache + 12 float32 copies of one "
                  f"region band ({chunk_rows} x {size} cells) = {bound_mb:.0f} MB "
                  f"({verdict}: worst peak {worst:.0f} MB); "
                  f"the mosaic as float32 twice over is {float32_twice_mb:.0f} MB.", ""]
    md.write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
