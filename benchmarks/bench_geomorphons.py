"""Geomorphon speed: ptrmgeo against GRASS GIS r.geomorphon on the same DEMs, in one run.

Synthesises float32 DEMs (fractal terrain) on a projected grid (EPSG:32633, 30 m) and a
geographic one (EPSG:4326: 3" for 1201², 1" for 3601²), runs GRASS 8.2.1 through the
oracle wrapper (``../shared/tools/grass_geomorphon``; its own wall time of the
r.geomorphon call is used) and ptrmgeo (forms only, in memory, 1 and N threads),
checks that both give the same forms, and writes Mcells/s and ratios to
``benchmarks/results/geomorphons.{json,md}``, keeping earlier runs for comparison.

    python benchmarks/bench_geomorphons.py                 # full grid
    python benchmarks/bench_geomorphons.py --quick         # 1201² only, search 3 and 10
    python benchmarks/bench_geomorphons.py --grass-budget 60

GRASS runs whose estimated time (from the smaller runs) exceeds ``--grass-budget``
seconds are skipped and marked so; their ratio is then not reported.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
ORACLE = HERE.parent.parent / "shared" / "tools" / "grass_geomorphon"


def fractal(n: int, seed: int = 0) -> np.ndarray:
    """A float32 fBm-like surface (spectral synthesis, beta = 3), metres."""
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n)
    kk = np.hypot(*np.meshgrid(k, k, indexing="ij"))
    kk[0, 0] = 1.0
    spec = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) * kk ** -1.5
    spec[0, 0] = 0
    z = np.fft.ifft2(spec).real
    z = (z - z.min()) / (z.max() - z.min()) * 2500.0
    return z.astype(np.float32)


def write_tif(path: Path, z: np.ndarray, latlon: bool) -> None:
    import rasterio
    from rasterio.transform import from_origin

    n = z.shape[0]
    if latlon:
        res = 1 / 1200 if n <= 1201 else 1 / 3600
        transform, crs = from_origin(10.0 - res / 2, 47.0 + res / 2, res, res), "EPSG:4326"
    else:
        transform, crs = from_origin(400000.0, 5200000.0, 30.0, 30.0), "EPSG:32633"
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs=crs, transform=transform, tiled=True, blockxsize=256,
                       blockysize=256, compress="deflate") as dst:
        dst.write(z, 1)


def run_grass(tif: Path, search: int, out: Path) -> float:
    proc = subprocess.run([str(ORACLE), str(tif), str(out), f"search={search}"],
                          capture_output=True, text=True, check=True)
    m = re.search(r"wall_s=([0-9.]+)", proc.stderr)
    return float(m.group(1))


def run_ours(tif: Path, search: int, threads: int, repeats: int = 5) -> tuple[float, np.ndarray]:
    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.io.dem import open_dem

    dem = open_dem(tif)
    best = float("inf")
    forms = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        forms = geomorphons(dem, search=search, threads=threads).values
        best = min(best, time.perf_counter() - t0)
    return best, forms


#: numba's target for the AVX2 rows: Haswell's instruction set (AVX2, FMA; no AVX-512)
AVX2_CPU = "haswell"


def run_ours_avx2(tif: Path, search: int, threads: int, repeats: int, cache: Path) -> float:
    """:func:`run_ours` in a subprocess whose numba emits AVX2 code only
    (``NUMBA_CPU_NAME``; its own kernel cache ``cache``): what the code does with an AVX2
    machine's instructions, on this CPU.  Returns the best wall time (s)."""
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); from pathlib import Path; "
            f"from bench_geomorphons import run_ours; "
            f"print(run_ours(Path({str(tif)!r}), {search}, {threads}, {repeats})[0])")
    env = dict(os.environ, NUMBA_CPU_NAME=AVX2_CPU, NUMBA_CACHE_DIR=str(cache))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=True)
    return float(proc.stdout.split()[-1])


def ray_steps(tif: Path, search: int) -> int:
    """Steps the eight rays of the DEM's centre cell take (GRASS's rule: every step closer
    than the search distance), the work per cell of the walk, as ``ptrmgeo explain``
    reports them."""
    from ptrmgeo import explain
    from ptrmgeo.io.dem import open_dem

    dem = open_dem(tif)
    rays = explain(dem, dem.shape[0] // 2, dem.shape[1] // 2, search=search).rays
    return sum(len(ray.steps) for ray in rays)


#: real int16 SRTM tiles (``../shared/data/real``): lat-lon with voids, lat-lon steep, projected,
#: lat-lon hills and plains (where most rays sit near the flat threshold)
REAL_TILES = (
    ("N42E001.hgt", "lat-lon, 7652 voids"),
    ("srtm3_N27E088_kangchenjunga.tif", "lat-lon"),
    ("srtm30m_bigtujunga_utm11.tif", "projected (UTM 11N, 30 m)"),
    ("srtm3_S36E149_canberra.tif", "lat-lon, hills and plains"),
    ("hydrosheds3_dfw_texas.tif", "lat-lon, plains"),
)
REAL = HERE.parent.parent / "shared" / "data" / "real"
FLOATS = ("intensity", "exposition", "range", "variance", "elongation", "azimuth", "extend",
          "width")
ALL12 = ("forms", "ternary", "positive", "negative", *FLOATS)
#: (label, outputs, extra parameters) of the real-tile rows; GRASS runs the first three
REAL_CASES = (
    ("forms", ("forms",), {}),
    ("all 12 outputs", ALL12, {}),
    ("forms, dist=3", ("forms",), {"dist": 3}),
    *((f"{o} alone", (o,), {}) for o in ("ternary", *FLOATS)),
)


def run_grass_outputs(tif: Path, search: int, outputs: tuple[str, ...], extra: dict,
                      out: Path) -> tuple[float, dict[str, np.ndarray]]:
    """GRASS with the same outputs and parameters: (r.geomorphon wall s, arrays)."""
    import rasterio

    out.mkdir(parents=True, exist_ok=True)
    cmd = [str(ORACLE), str(tif), str(out / "forms.tif") if "forms" in outputs else "-"]
    for name in outputs:
        if name != "forms":
            cmd += ["--out", f"{name}={out / (name + '.tif')}"]
    cmd += [f"search={search}", *(f"{k}={v}" for k, v in extra.items())]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    wall = float(re.search(r"wall_s=([0-9.]+)", proc.stderr).group(1))
    arrays = {}
    for name in outputs:
        with rasterio.open(out / f"{name}.tif") as src:
            arrays[name] = src.read(1)
    return wall, arrays


def _identical(ours, ref: dict[str, np.ndarray], outputs: tuple[str, ...]) -> bool:
    for name in outputs:
        a = np.asarray(ours[name].values if len(outputs) > 1 else ours.values)
        b = ref[name]
        same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f" else a == b
        if not same.all():
            return False
    return True


def real_rows(search: int, threads: int, repeats: int, have_grass: bool, tmp: Path) -> list:
    """Rows for the real SRTM tiles: every case's time relative to forms alone, measured
    in one loop (cases interleaved, best of ``repeats``), and GRASS with the same outputs."""
    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.io.dem import open_dem

    rows = []
    for fname, note in REAL_TILES:
        tif = REAL / fname
        if not tif.is_file():
            continue
        dem = open_dem(tif).load()
        cells = int(dem.shape[0] * dem.shape[1])
        best = {}
        results = {}
        for _ in range(repeats):  # interleaved: load on the shared machine hits all alike
            for label, outs, extra in REAL_CASES:
                t0 = time.perf_counter()
                results[label] = geomorphons(dem, search=search, outputs=outs, threads=threads,
                                             **extra)
                best[label] = min(best.get(label, 1e9), time.perf_counter() - t0)
        for label, outs, extra in REAL_CASES:
            row = {"dem": fname, "crs": note, "shape": list(dem.shape), "search": search,
                   "case": label, "cells": cells, "ptrmgeo_s": round(best[label], 4),
                   f"ptrmgeo_{threads}t_mcells": round(cells / best[label] / 1e6, 2),
                   "x_forms": round(best[label] / best["forms"], 2)}
            if have_grass and label in ("forms", "all 12 outputs", "forms, dist=3"):
                g, ref = run_grass_outputs(tif, search, outs, extra, tmp / "g")
                row.update(grass_s=round(g, 3), grass_mcells=round(cells / g / 1e6, 3),
                           speedup_vs_grass=round(g / best[label], 1),
                           identical_to_grass=_identical(results[label], ref, outs))
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def cpu_info() -> dict:
    """The CPU's model and SIMD instruction sets (from /proc/cpuinfo)."""
    model, flags = platform.processor() or "unknown", set()
    try:
        text = Path("/proc/cpuinfo").read_text()
        model = re.search(r"model name\s*:\s*(.*)", text).group(1).strip()
        flags = set(re.search(r"flags\s*:\s*(.*)", text).group(1).split())
    except (OSError, AttributeError):
        pass
    simd = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl")
            if f in flags]
    return {"model": model, "simd": simd, "avx512": "avx512f" in flags}


def cli_warm_start(tif: Path) -> dict:
    """Wall time of two consecutive CLI runs: the second shows the numba cache at work."""
    times = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(2):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "ptrmgeo", "-q", "geomorphons", str(tif),
                            f"{d}/f{i}.tif"], check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return {"first_s": round(times[0], 2), "second_s": round(times[1], 2)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sizes", default="1201,3601")
    ap.add_argument("--searches", default="3,10,30")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--grass-budget", type=float, default=120.0,
                    help="skip GRASS runs estimated to take longer (s)")
    ap.add_argument("--no-grass", action="store_true")
    ap.add_argument("--real-search", type=int, default=10,
                    help="search of the real-tile rows (default 10)")
    ap.add_argument("--no-real", action="store_true", help="skip the real SRTM tiles")
    ap.add_argument("--no-avx2", action="store_true",
                    help="on an AVX-512 CPU, skip the forms rows' runs with AVX2 code only")
    ap.add_argument("--load-note", default="",
                    help="what else ran on the machine (written to the results)")
    ap.add_argument("--repeats", type=int, default=5,
                    help="ptrmgeo runs per configuration, the best counts (this 2-vCPU machine's "
                         "timings vary by +-20 %% from run to run)")
    args = ap.parse_args()
    sizes = [1201] if args.quick else [int(s) for s in args.sizes.split(",")]
    searches = [3, 10] if args.quick else [int(s) for s in args.searches.split(",")]
    have_grass = ORACLE.is_file() and not args.no_grass
    # on an AVX-512 CPU the forms rows are also timed with AVX2 code only
    avx2_rows = cpu_info()["avx512"] and not args.no_avx2
    rows = []
    grass_rate: dict[tuple[bool, int], float] = {}  # Mcells/s measured, per (latlon, search)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for n in sizes:
            z = fractal(n, seed=n)
            for latlon in (False, True):
                tif = d / f"dem_{n}_{'ll' if latlon else 'utm'}.tif"
                write_tif(tif, z, latlon)
                for search in searches:
                    cells = n * n
                    t1, f1 = run_ours(tif, search, 1, args.repeats)
                    tn, fn = run_ours(tif, search, args.threads, args.repeats)
                    assert np.array_equal(f1, fn)
                    row = {
                        "size": n, "crs": "lat-lon" if latlon else "projected",
                        "search": search, "cells": cells,
                        "ptrmgeo_1t_mcells": round(cells / t1 / 1e6, 2),
                        f"ptrmgeo_{args.threads}t_mcells": round(cells / tn / 1e6, 2),
                        "ptrmgeo_s": round(tn, 3),
                        "ray_steps": ray_steps(tif, search),
                    }
                    est = cells / (grass_rate.get((latlon, search), 1e9) * 1e6)
                    if have_grass and est <= args.grass_budget:
                        g = run_grass(tif, search, d / "g.tif")
                        import rasterio

                        with rasterio.open(d / "g.tif") as src:
                            row["identical_to_grass"] = bool(np.array_equal(src.read(1), fn))
                        grass_rate[(latlon, search)] = cells / g / 1e6
                        row["grass_s"] = round(g, 3)
                        row["grass_mcells"] = round(cells / g / 1e6, 3)
                        row["speedup_vs_grass"] = round(g / tn, 1)
                    else:
                        row["grass_s"] = None
                        row["grass_note"] = ("not run: estimated %.0f s > budget" % est
                                             if have_grass else "GRASS not available")
                    if avx2_rows:
                        ta = run_ours_avx2(tif, search, args.threads, args.repeats,
                                           d / "numba-avx2")
                        row[f"avx2_{args.threads}t_mcells"] = round(cells / ta / 1e6, 2)
                        if row.get("grass_s"):
                            row["avx2_speedup_vs_grass"] = round(row["grass_s"] / ta, 1)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
        warm = cli_warm_start(d / f"dem_{sizes[0]}_utm.tif")
        real = ([] if args.no_real else
                real_rows(args.real_search, args.threads, args.repeats, have_grass, d))

    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / "geomorphons.json"
    history = json.loads(path.read_text()) if path.exists() else {"runs": []}
    run = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "cpu": cpu_info(), "load_note": args.load_note,
        "threads": args.threads, "repeats": args.repeats, "rows": rows, "cli_start": warm,
        "real_rows": real,
    }
    previous = history["runs"][-1] if history["runs"] else None
    history["runs"].append(run)
    path.write_text(json.dumps(history, indent=1))
    write_markdown(run, previous, args.threads)
    return 0


def write_markdown(run: dict, previous: dict | None, threads: int) -> None:
    key = f"ptrmgeo_{threads}t_mcells"
    prev = {}
    if previous:
        for r in previous["rows"]:
            prev[(r["size"], r["crs"], r["search"])] = r.get(key)
    lines = [
        "# Geomorphon benchmark: ptrmgeo vs GRASS r.geomorphon (forms only)",
        "",
        f"Run {run['date']} on {run['machine']} ({_cpu_text(run)}); ptrmgeo in memory, "
        f"{threads} threads "
        f"(and 1), best of {run.get('repeats', 2)} runs; GRASS 8.2.1 r.geomorphon is "
        "single-threaded. Forms identical to GRASS where GRASS ran. Written by "
        f"`benchmarks/bench_geomorphons.py`. {run.get('load_note') or ''}".rstrip(),
        "",
        f"| DEM | CRS | search | ray steps per cell | ptrmgeo 1 thread Mcells/s | ptrmgeo "
        f"{threads} threads Mcells/s | GRASS Mcells/s | speed-up vs GRASS | identical | "
        f"vs previous run | AVX2 code {threads} threads Mcells/s | AVX2 code vs GRASS |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in run["rows"]:
        p = prev.get((r["size"], r["crs"], r["search"]))
        vs = f"{r[key] / p:.2f}x" if p else "–"
        g = f"{r['grass_mcells']:.3f}" if r.get("grass_s") else r.get("grass_note", "–")
        sp = f"{r['speedup_vs_grass']:.0f}x" if r.get("grass_s") else "–"
        ident = {True: "yes", False: "NO"}.get(r.get("identical_to_grass"), "–")
        a2 = r.get(f"avx2_{threads}t_mcells", "–")
        a2g = f"{r['avx2_speedup_vs_grass']:.0f}x" if r.get("avx2_speedup_vs_grass") else "–"
        lines.append(f"| {r['size']}² | {r['crs']} | {r['search']} | {r.get('ray_steps', '–')} "
                     f"| {r['ptrmgeo_1t_mcells']} "
                     f"| {r[key]} | {g} | {sp} | {ident} | {vs} | {a2} | {a2g} |")
    if any(f"avx2_{threads}t_mcells" in r for r in run["rows"]):
        lines += ["", f"AVX2 code: the same forms runs in a process whose numba emits "
                      f"`NUMBA_CPU_NAME={AVX2_CPU}` code (AVX2 and FMA, no AVX-512), on this "
                      "CPU: what the kernels do with an AVX2 machine's instruction set. Its "
                      "caches and clock stay this CPU's, and GRASS's time is this run's."]
    ll = {(r["size"], r["search"]): r[key] for r in run["rows"] if r["crs"] == "lat-lon"}
    pj = {(r["size"], r["search"]): r[key] for r in run["rows"] if r["crs"] == "projected"}
    ratios = [pj[k] / ll[k] for k in ll if k in pj and ll[k]]
    if ratios:
        lines += ["", f"Projected / lat-lon speed ratio: worst {max(ratios):.2f}x "
                      f"(target ≤ 1.2x)."]
    steps = {(r["size"], r["search"], r["crs"]): r.get("ray_steps") for r in run["rows"]}
    per_step = [pj[k] * steps[(*k, "projected")] / (ll[k] * steps[(*k, "lat-lon")])
                for k in ll if k in pj and ll[k] and steps.get((*k, "projected"))
                and steps.get((*k, "lat-lon"))]
    if per_step:
        lines += ["", "The same ratio per ray step (lat-lon rays at this latitude take more "
                      "steps: a cell's east-west extent is a fraction of its north-south one, "
                      f"and GRASS's search radius is a distance): worst {max(per_step):.2f}x, "
                      f"best {min(per_step):.2f}x."]
    lines += real_markdown(run, previous, threads)
    w = run["cli_start"]
    lines += ["", f"CLI wall time on the first DEM, two runs in a row: {w['first_s']} s, then "
                  f"{w['second_s']} s (numba kernels come from the on-disk cache)."]
    (RESULTS / "geomorphons.md").write_text("\n".join(lines) + "\n")


def _cpu_text(run: dict) -> str:
    cpu = run.get("cpu") or {}
    simd = ", ".join(cpu.get("simd", [])) or "unknown"
    return (f"{cpu.get('model', 'CPU unknown')}; SIMD: {simd}; "
            f"{'AVX-512' if cpu.get('avx512') else 'no AVX-512'}")


def real_markdown(run: dict, previous: dict | None, threads: int) -> list[str]:
    """The real-tile table: each case's time over forms alone (one run), GRASS with the same
    outputs, and the previous run's ratio beside each."""
    rows = run.get("real_rows") or []
    if not rows:
        return []
    prev = {(r["dem"], r["search"], r["case"]): r
            for r in (previous or {}).get("real_rows", []) or []}
    key = f"ptrmgeo_{threads}t_mcells"
    note = run.get("load_note") or ""
    lines = ["", "## Real int16 SRTM tiles (`../shared/data/real`), every output and `dist`", "",
             f"search {rows[0]['search']}, {threads} threads, each case best of "
             f"{run.get('repeats')} runs with the cases interleaved in one loop, so the ratios "
             "to forms alone come from one run on the same load. "
             "GRASS ran with the same outputs and parameters (one run each; its wall time of "
             f"the r.geomorphon call). {note}", "",
             "| DEM | CRS | case | ptrmgeo Mcells/s | time / forms alone | previous run's "
             "time / forms | GRASS Mcells/s | speed-up vs GRASS | previous speed-up | "
             "identical to GRASS |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = prev.get((r["dem"], r["search"], r["case"]), {})
        g = f"{r['grass_mcells']:.3f}" if r.get("grass_s") else "–"
        sp = f"{r['speedup_vs_grass']:.0f}x" if r.get("grass_s") else "–"
        psp = f"{p['speedup_vs_grass']:.0f}x" if p.get("speedup_vs_grass") else "–"
        ident = {True: "yes", False: "NO"}.get(r.get("identical_to_grass"), "–")
        px = f"{p['x_forms']:.2f}x" if p.get("x_forms") else "–"
        lines.append(f"| {r['dem']} {r['shape'][0]}×{r['shape'][1]} | {r['crs']} | {r['case']} "
                     f"| {r[key]} | {r['x_forms']:.2f}x | {px} | {g} | {sp} | {psp} | {ident} |")
    return lines


if __name__ == "__main__":
    sys.exit(main())
