"""Continental-scale benchmark: ``ptrmgeo map`` and ``ptrmgeo geomorphons`` on mosaics of
0.1, 0.4 and >= 1 G input cells, and ``ptrmgeo score`` on a 10 000-row catalog.

Mosaics are VRT grids of one bundled SRTM 3" tile (Kangchenjunga, 1201 x 1201 cells)
repeated n x n times on its 1-degree grid (shared edge rows read once: (1200 n + 1)^2
cells). Each command runs in its own process; peak RSS is that process tree's maximum
resident set (sampled every 0.1 s with psutil). The eager path (open the mosaic in
memory, ``prepare_dem``, ``ptrm_map``) runs beside where memory allows.

    python benchmarks/bench_continental.py --sizes 8 16 27 --catalog 10000 \
        --out benchmarks/results/continental.md
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TILE = REPO / "catalogs" / "dems" / "srtm3_N27E088_kangchenjunga.tif"


def mosaic_vrt(n: int, folder: Path, cols: int | None = None) -> tuple[Path, int]:
    """A VRT of ``TILE`` repeated n x n (1-degree steps; n x ``cols`` when given);
    returns (path, cells)."""
    import rasterio

    with rasterio.open(TILE) as src:
        crs, nodata = src.crs.to_wkt(), src.nodata
        t = src.transform
    cols = n if cols is None else cols
    height, width = 1200 * n + 1, 1200 * cols + 1
    parts = [f'<VRTDataset rasterXSize="{width}" rasterYSize="{height}">',
             f"<SRS>{crs.replace('&', '&amp;').replace('<', '&lt;')}</SRS>",
             f"<GeoTransform>{t.c!r}, {t.a!r}, 0.0, {t.f + (n - 1)!r}, 0.0, {t.e!r}"
             "</GeoTransform>",
             '<VRTRasterBand dataType="Float32" band="1"><NoDataValue>nan</NoDataValue>']
    for i in range(n):
        for j in range(cols):
            parts.append(
                f'<ComplexSource><SourceFilename relativeToVRT="0">{TILE}</SourceFilename>'
                '<SourceBand>1</SourceBand><SrcRect xOff="0" yOff="0" xSize="1201" '
                f'ySize="1201"/><DstRect xOff="{1200 * j}" yOff="{1200 * i}" xSize="1201" '
                f'ySize="1201"/><NODATA>{nodata!r}</NODATA></ComplexSource>')
    parts.append("</VRTRasterBand></VRTDataset>")
    path = folder / f"mosaic{n}x{cols}.vrt"
    path.write_text("\n".join(parts))
    return path, height * width


def run_measured(cmd: list[str], env: dict | None = None) -> tuple[float, float, str]:
    """(seconds, peak RSS in GB of the process tree, last output line) of ``cmd``."""
    import psutil

    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    peak = 0
    stop = False

    def sample() -> None:
        nonlocal peak
        p = psutil.Process(proc.pid)
        while not stop:
            try:
                rss = p.memory_info().rss + sum(c.memory_info().rss
                                                for c in p.children(recursive=True))
                peak = max(peak, rss)
            except psutil.Error:
                pass
            time.sleep(0.1)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    out, _ = proc.communicate()
    stop = True
    th.join()
    seconds = time.perf_counter() - t0
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{out[-3000:]}")
    last = [line for line in out.splitlines() if line.strip()]
    return seconds, peak / 1e9, last[-1] if last else ""


EAGER = """
import sys, warnings
warnings.simplefilter("ignore")
from ptrmgeo.io.dem import open_dem
from ptrmgeo.ptrm.prepare import prepare_dem
from ptrmgeo.ptrm.window import ptrm_map
dem = open_dem(sys.argv[1]).compute()
m = ptrm_map(prepare_dem(dem), window="100km", step="10km")
print(float(m.mean()))
"""


def catalog_csv(n: int, folder: Path) -> Path:
    """A CSV catalog of ``n`` rows cycling through small bundled DEMs (SRTM 3" and 1")."""
    tiles = ["srtm3_jacksboro_fault_tennessee.tif", "srtmgl3_boulder_creek_colorado.tif",
             "srtm30m_bigtujunga_utm11.tif"]
    path = folder / f"catalog{n}.csv"
    with open(path, "w") as fh:
        fh.write("id,path\n")
        for i in range(n):
            fh.write(f"dem{i:06d},{REPO / 'catalogs' / 'dems' / tiles[i % len(tiles)]}\n")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[8, 16, 27],
                    help="mosaics of n x n tiles (8: 0.09 G, 16: 0.37 G, 27: 1.05 G cells)")
    ap.add_argument("--eager-max", type=int, default=16, help="largest n run eagerly too")
    ap.add_argument("--geomorphons", action="store_true", help="also time geomorphons")
    ap.add_argument("--warps", nargs="+", default=["box"], choices=["box", "gdal"],
                    help="map --warp resamplers to time, side by side (default: box)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each map this many times, alternating the warps; best kept")
    ap.add_argument("--real", default=None, metavar="GLOB",
                    help="also time map --warp (each of --warps, --repeat times) on this "
                         "mosaic of real tiles, e.g. '../shared/data/real2/vfp3_*.tif'")
    ap.add_argument("--catalog", type=int, default=0, help="rows of the score benchmark")
    ap.add_argument("--jobs", type=int, nargs="+", default=[0],
                    help="score --jobs values to time side by side (0: the default)")
    ap.add_argument("--strip", type=int, default=0, metavar="TILES",
                    help="also time geomorphons on a strip of 1 x TILES tiles (400: the "
                         "480001-column strip)")
    ap.add_argument("--strip-rows", type=int, default=1, metavar="TILES",
                    help="tiles of the strip north-south (default 1)")
    ap.add_argument("--out", default=None, help="append a Markdown table here")
    args = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    py = [sys.executable, "-m", "ptrmgeo", "-q"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-cont-") as tmp:
        folder = Path(tmp)
        for n in args.sizes:
            vrt, cells = mosaic_vrt(n, folder)
            best: dict[str, tuple] = {}
            for _ in range(args.repeat):
                for warp in args.warps:
                    load = os.getloadavg()[0]
                    out = folder / f"m{n}-{warp}.zarr"
                    s, gb, line = run_measured([*py, "map", str(vrt), str(out), "--no-progress",
                                                "--overwrite", "--warp", warp], env)
                    print((warp, n, s, gb, load), flush=True)
                    if warp not in best or s < best[warp][3]:
                        best[warp] = (f"map (lazy, --warp {warp})", n, cells, s, gb, load, line)
            rows.extend(best.values())
            if args.geomorphons:
                s, gb, line = run_measured([*py, "geomorphons", str(vrt),
                                            str(folder / f"g{n}.zarr"), "--no-progress"], env)
                rows.append(("geomorphons", n, cells, s, gb, os.getloadavg()[0], line))
                print(rows[-1], flush=True)
            if n <= args.eager_max:
                s, gb, line = run_measured([sys.executable, "-c", EAGER, str(vrt)], env)
                rows.append(("map (eager, in memory)", n, cells, s, gb, os.getloadavg()[0],
                             line))
                print(rows[-1], flush=True)
            for p in folder.glob("*.zarr"):
                import shutil

                shutil.rmtree(p)
        if args.real:
            import glob

            import rasterio

            tiles = sorted(glob.glob(args.real))
            with rasterio.open(tiles[0]) as src:
                tile_cells = src.width * src.height
            best = {}
            for _ in range(args.repeat):
                for warp in args.warps:
                    load = os.getloadavg()[0]
                    out = folder / f"real-{warp}.zarr"
                    s, gb, line = run_measured([*py, "map", args.real, str(out), "--overwrite",
                                                "--no-progress", "--warp", warp], env)
                    print((warp, "real", s, gb, load), flush=True)
                    if warp not in best or s < best[warp][3]:
                        best[warp] = (f"map (lazy, --warp {warp}), real tiles",
                                      f"{len(tiles)} tiles", len(tiles) * tile_cells, s, gb,
                                      load, line)
            rows.extend(best.values())
        if args.strip:
            vrt, cells = mosaic_vrt(args.strip_rows, folder, cols=args.strip)
            load = os.getloadavg()[0]
            s, gb, line = run_measured([*py, "geomorphons", str(vrt),
                                        str(folder / "strip.zarr"), "--no-progress"], env)
            rows.append(("geomorphons (strip)", f"{args.strip_rows} x {args.strip}", cells, s,
                         gb, load, line))
            print(rows[-1], flush=True)
        if args.catalog:
            cat = catalog_csv(args.catalog, folder)
            for k, jobs in enumerate(args.jobs):
                out = folder / f"scores-{k}-{jobs}.parquet"  # a new table each run
                load = os.getloadavg()[0]
                s, gb, line = run_measured([*py, "score", str(cat), "--out", str(out),
                                            "--realism-model", "none",
                                            *(["--jobs", str(jobs)] if jobs else [])], env)
                label = f"--jobs {jobs}" if jobs else "default jobs"
                rows.append((f"score {args.catalog} DEMs, {label}", 0, 0, s, gb, load, line))
                print(rows[-1], flush=True)
    table = ["| command | tiles | input cells | seconds | Mcells/s | peak RSS (GB) | "
             "load (1 min) | output |", "|---|---|---|---|---|---|---|---|"]
    for what, n, cells, s, gb, load, line in rows:
        rate = f"{cells / s / 1e6:.1f}" if cells else "-"
        tiles = n if isinstance(n, str) else (f"{n} x {n}" if n else "-")
        table.append(f"| {what} | {tiles} | {cells / 1e9:.3f} G | {s:.1f} | {rate} | "
                     f"{gb:.2f} | {load:.1f} | {line[:90]} |")
    text = "\n".join(table) + "\n"
    print(text)
    if args.out:
        with open(args.out, "a") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
