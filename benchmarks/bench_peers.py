"""Geomorphons side by side with every peer: speed, memory and agreement with GRASS, one run.

The same DEMs and parameters go to GRASS GIS ``r.geomorphon`` (Debian's, through the
oracle wrapper ``../shared/tools/grass_geomorphon``), whitebox-workflows
(``geomorphons``), SAGA (Debian's ``saga_cmd``, ``ta_lighting`` tool 8, Geomorphons,
line tracing) and ptrmgeo.  DEMs: crops of a real int16 SRTM 3" lat-lon tile
(Kangchenjunga) and of the same crop warped to UTM, a 30 m projected SRTM DEM (Big
Tujunga), a 30 m projected ASTER DEM (Mongón) and a fractal on a 30 m projected grid.

Each peer runs in a subprocess of its own (peak resident memory from ``/usr/bin/time``);
its time is the best of ``--repeats`` runs of the classification alone (GRASS: the
wrapper's wall time of the r.geomorphon call; whitebox-workflows and ptrmgeo: the call in
process, after a warm-up run; SAGA: ``Execute()`` of the tool through Debian's
``python3-saga`` bindings, after loading the DEM; the forms are identical to
``saga_cmd``'s).
Agreement: confusion matrix against GRASS over the cells both classify, the share of
cells equal per GRASS class, and the cells one classifies and the other leaves NULL.
A peer that is not installed is skipped with the reason.  Writes
``benchmarks/results/peers.{json,md}``.

    python benchmarks/bench_peers.py                    # size 400, search 3 and 10, best of 3
    python benchmarks/bench_peers.py --size 200 --repeats 2 --searches 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
DEMS = ROOT / "catalogs" / "dems"
ORACLE = ROOT.parent / "shared" / "tools" / "grass_geomorphon"
if not ORACLE.exists():  # a worktree beside the main checkout
    ORACLE = Path("/work/shared/tools/grass_geomorphon")
sys.path.insert(0, str(HERE))
from bench_geomorphons import fractal  # noqa: E402  (one definition of the fractal)

NAMES = ("flat", "peak", "ridge", "shoulder", "spur", "slope", "hollow", "footslope",
         "valley", "pit")


# --- DEMs ----------------------------------------------------------------------------------

def _crop(src: Path, dst: Path, row: int, col: int, n: int) -> Path:
    import rasterio
    from rasterio.windows import Window

    with rasterio.open(src) as s:
        n_r, n_c = min(n, s.height - row), min(n, s.width - col)
        w = Window(col, row, n_c, n_r)
        data = s.read(1, window=w)
        prof = {"driver": "GTiff", "width": n_c, "height": n_r, "count": 1,
                "dtype": data.dtype, "crs": s.crs, "transform": s.window_transform(w),
                "nodata": s.nodata}
    with rasterio.open(dst, "w", **prof) as o:
        o.write(data, 1)
    return dst


def _to_utm(src: Path, dst: Path, epsg: int, res: float) -> Path:
    """``src`` warped (bilinear) to UTM at ``res`` metres, rounded back to int16."""
    import rasterio
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    with rasterio.open(src) as s:
        tr, w, h = calculate_default_transform(s.crs, f"EPSG:{epsg}", s.width, s.height,
                                               *s.bounds, resolution=res)
        out = np.full((h, w), np.nan, np.float32)
        reproject(s.read(1).astype(np.float32), out, src_transform=s.transform,
                  src_crs=s.crs, dst_transform=tr, dst_crs=f"EPSG:{epsg}",
                  resampling=Resampling.bilinear, src_nodata=s.nodata, dst_nodata=np.nan)
    nodata = -32768
    z = np.where(np.isfinite(out), np.round(out), nodata).astype(np.int16)
    with rasterio.open(dst, "w", driver="GTiff", width=w, height=h, count=1, dtype="int16",
                       crs=f"EPSG:{epsg}", transform=tr, nodata=nodata) as o:
        o.write(z, 1)
    return dst


def _fractal_tif(dst: Path, n: int) -> Path:
    import rasterio
    from rasterio.transform import from_origin

    z = fractal(n, seed=3)
    with rasterio.open(dst, "w", driver="GTiff", width=n, height=n, count=1,
                       dtype="float32", crs="EPSG:32633",
                       transform=from_origin(400000.0, 5200000.0, 30.0, 30.0)) as o:
        o.write(z, 1)
    return dst


def _untagged(src: Path, dst: Path) -> Path:
    """``src`` rewritten without a nodata value (it must have no nodata cells)."""
    import rasterio

    with rasterio.open(src) as s:
        z = s.read(1)
        prof = {"driver": "GTiff", "width": s.width, "height": s.height, "count": 1,
                "dtype": z.dtype, "crs": s.crs, "transform": s.transform}
        assert not (z == s.nodata).any()
    with rasterio.open(dst, "w", **prof) as o:
        o.write(z, 1)
    return dst


def make_dems(d: Path, n: int) -> list[dict]:
    """The benchmark DEMs (crops of ``n`` x ``n`` cells where the source is larger)."""
    kang = _crop(DEMS / "srtm3_N27E088_kangchenjunga.tif", d / "kang_ll.tif", 400, 400, n)
    return [
        {"id": "kang_ll", "path": kang, "what": 'Kangchenjunga SRTM 3" int16', "crs": "lat-lon"},
        {"id": "kang_utm", "path": _to_utm(kang, d / "kang_utm.tif", 32645, 90.0),
         "what": "the same crop warped to UTM 45N, 90 m, int16", "crs": "projected"},
        {"id": "bigtujunga", "path": _crop(DEMS / "srtm30m_bigtujunga_utm11.tif",
                                           d / "bt.tif", 100, 300, n),
         "what": "Big Tujunga SRTM 30 m int16", "crs": "projected (UTM 11N)"},
        {"id": "mongon", "path": DEMS / "aster30m_mongon_peru.tif",
         "what": "Mongón ASTER 30.85 m float32, 117²", "crs": "projected (UTM 17S)"},
        {"id": "mongon_untagged", "path": _untagged(DEMS / "aster30m_mongon_peru.tif",
                                                    d / "mongon_untagged.tif"),
         "what": "the same heights without the nodata tag (-3.4e38; no cell has it)",
         "crs": "projected (UTM 17S)"},
        {"id": "fractal", "path": _fractal_tif(d / "fractal.tif", n),
         "what": "fractal (beta 3) float32, 30 m", "crs": "projected (UTM 33N)"},
    ]


def grid_of(path: Path) -> dict:
    import rasterio

    with rasterio.open(path) as s:
        return {"rows": s.height, "cols": s.width, "geographic": bool(s.crs.is_geographic),
                "res": abs(s.transform.a), "res_y": abs(s.transform.e)}


def load() -> str:
    """The 1-minute load average (other jobs share this machine's cores)."""
    return f"{os.getloadavg()[0]:.1f}"


# --- peers ---------------------------------------------------------------------------------

def _timed(cmd: list[str], **kw) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run ``cmd`` under /usr/bin/time: (process, wall s, peak RSS MiB of its tree)."""
    t0 = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "MAXRSS_KB=%M", *cmd], capture_output=True,
                          text=True, **kw)
    wall = time.perf_counter() - t0
    m = re.findall(r"MAXRSS_KB=(\d+)", proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed ({proc.returncode}): {proc.stderr[-800:]}")
    return proc, wall, (int(m[-1]) / 1024.0 if m else float("nan"))


def _read_forms(path: Path) -> np.ndarray:
    """Forms 1..10, 0 = NULL (whatever nodata value the peer wrote)."""
    import rasterio

    with rasterio.open(path) as s:
        a = s.read(1).astype(np.int32)
        nod = s.nodata
    if nod is not None:
        a[a == int(nod)] = 0
    a[(a < 1) | (a > 10)] = 0
    return a.astype(np.uint8)


class Peer:
    name = ""
    threads: tuple[int, ...] = (1,)

    def available(self) -> str | None:
        """None when installed, else the reason it is skipped."""
        return None

    def version(self) -> str:
        return ""

    def run(self, dem: dict, search: int, threads: int, repeats: int, out: Path
            ) -> tuple[float, float, np.ndarray]:
        """(best seconds, peak RSS MiB, forms)."""
        raise NotImplementedError


class Grass(Peer):
    name = "GRASS r.geomorphon"

    def available(self):
        if shutil.which("grass") is None:
            return "'grass' not on PATH (Debian grass-core not installed)"
        if not ORACLE.exists():
            return f"oracle wrapper {ORACLE} not found"
        return None

    def version(self):
        proc = subprocess.run(["grass", "--version"], capture_output=True, text=True)
        first = (proc.stdout + proc.stderr).strip().splitlines()
        return (first[0].strip() if first else "GRASS ?") + \
            " (Debian grass-core; r.geomorphon has no threads option in 8.2)"

    def run(self, dem, search, threads, repeats, out):
        best, rss = float("inf"), 0.0
        for _ in range(repeats):
            proc, _, r = _timed([str(ORACLE), str(dem["path"]), str(out), f"search={search}"])
            best = min(best, float(re.search(r"wall_s=([0-9.]+)", proc.stderr).group(1)))
            rss = max(rss, r)
        return best, rss, _read_forms(out)


_INPROC = r"""
import json, resource, sys, time
kind, tif, search, threads, repeats, out = sys.argv[1:7]
search, threads, repeats = int(search), int(threads), int(repeats)
times = []
if kind == "ptrmgeo":
    import numpy as np, rasterio
    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.io.dem import open_dem
    dem = open_dem(tif)
    geomorphons(dem, search=search, threads=threads)  # warm-up: numba compile / cache load
    for _ in range(repeats):
        t0 = time.perf_counter(); f = geomorphons(dem, search=search, threads=threads)
        times.append(time.perf_counter() - t0)
    with rasterio.open(tif) as s:
        prof = dict(driver="GTiff", width=s.width, height=s.height, count=1, dtype="uint8",
                    crs=s.crs, transform=s.transform, nodata=0)
    with rasterio.open(out, "w", **prof) as o:
        o.write(f.values, 1)
else:
    import whitebox_workflows as wbw
    wbe = wbw.WbEnvironment()
    wbe.max_procs = threads
    wbe.verbose = False
    r = wbe.read_raster(tif)
    kw = dict(search_distance=search, flatness_threshold=1.0, flatness_distance=0,
              skip_distance=0, output_forms=True)
    wbe.geomorphons(r, **kw)  # warm-up
    for _ in range(repeats):
        t0 = time.perf_counter(); g = wbe.geomorphons(r, **kw)
        times.append(time.perf_counter() - t0)
    wbe.write_raster(g, out)
print("RESULT", json.dumps({"times": times}))
"""


class InProcess(Peer):
    kind = ""

    def run(self, dem, search, threads, repeats, out):
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        proc, _, rss = _timed([sys.executable, "-c", _INPROC, self.kind, str(dem["path"]),
                               str(search), str(threads), str(repeats), str(out)], env=env)
        res = json.loads(proc.stdout.split("RESULT", 1)[1])
        return min(res["times"]), rss, _read_forms(out)


class Ptrmgeo(InProcess):
    name, kind, threads = "ptrmgeo", "ptrmgeo", (1, 2)

    def version(self):
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                             capture_output=True, text=True).stdout.strip()
        import numba
        return f"ptrmgeo at {sha} (numba {numba.__version__})"


class Whitebox(InProcess):
    name, kind, threads = "whitebox-workflows", "wbw", (1, 2)

    def available(self):
        try:
            import whitebox_workflows as wbw
        except ImportError as exc:
            return f"whitebox-workflows not installed ({exc})"
        info = json.loads(wbw.get_tool_info_json("geomorphons"))
        if not info.get("available", False):
            return f"its geomorphons tool is locked: {info.get('locked_reason')}"
        return None

    def version(self):
        from importlib.metadata import version

        import whitebox_workflows as wbw
        tier = json.loads(wbw.get_tool_info_json("geomorphons")).get("license_tier", "?")
        return (f"whitebox-workflows {version('whitebox-workflows')} (tool tier '{tier}', "
                "run without a licence)")


_SAGA = r"""
import json, resource, sys, time
import saga_api
tif, radius, threads, repeats, out = sys.argv[1:6]
saga_api.SG_Get_Tool_Library_Manager().Add_Directory(sys.argv[6], False)
tool = saga_api.SG_Get_Tool_Library_Manager().Create_Tool("ta_lighting", 8)
tool.Set_Manager(None)
dem = saga_api.SG_Create_Grid(saga_api.CSG_String(tif))
forms = saga_api.SG_Create_Grid(dem.Get_System(), saga_api.SG_DATATYPE_Byte)
tool.Set_Parameter("DEM", dem); tool.Set_Parameter("GEOMORPHONS", forms)
tool.Set_Parameter("THRESHOLD", 1.0); tool.Set_Parameter("RADIUS", float(radius))
tool.Set_Parameter("METHOD", 1)
saga_api.SG_OMP_Set_Max_Num_Threads(int(threads))
times = []
for _ in range(int(repeats)):
    t0 = time.perf_counter(); ok = tool.Execute(); times.append(time.perf_counter() - t0)
    assert ok, "SAGA Geomorphons failed"
forms.Save(saga_api.CSG_String(out))
print("RESULT", json.dumps({"times": times}))
"""
SAGA_PYTHON = "/usr/bin/python3"  # Debian's python3-saga bindings live with Debian's Python
SAGA_LIBS = "/usr/lib/x86_64-linux-gnu/saga"


class Saga(Peer):
    name, kind, threads = "SAGA Geomorphons", "saga", (1, 2)

    def available(self):
        if shutil.which("saga_cmd") is None:
            return "'saga_cmd' not on PATH (Debian saga not installed)"
        probe = subprocess.run([SAGA_PYTHON, "-c", "import saga_api"], capture_output=True)
        if probe.returncode != 0:
            return ("Debian python3-saga not installed (its bindings time the tool alone, "
                    "without saga_cmd's start-up)")
        return None

    def version(self):
        out = subprocess.run(["saga_cmd", "--version"], capture_output=True, text=True).stdout
        v = re.search(r"SAGA Version: (\S+)", out)
        return (f"SAGA {v.group(1) if v else '?'} (Debian saga + python3-saga; ta_lighting 8, "
                "line tracing)")

    def run(self, dem, search, threads, repeats, out):
        g = grid_of(dem["path"])
        # SAGA's radius is in map units: the search distance GRASS uses (search cells of
        # the N-S resolution), in the DEM's own units (degrees on lat-lon grids)
        radius = search * g["res_y"]
        proc, _, rss = _timed([SAGA_PYTHON, "-c", _SAGA, str(dem["path"]), repr(radius),
                               str(threads), str(repeats), str(out), SAGA_LIBS],
                              env=dict(os.environ, PYTHONPATH=""))
        res = json.loads(proc.stdout.split("RESULT", 1)[1])
        return min(res["times"]), rss, _read_forms(out)


PEERS: tuple[Peer, ...] = (Grass(), Ptrmgeo(), Whitebox(), Saga())


# --- agreement -----------------------------------------------------------------------------

def confusion(ref: np.ndarray, other: np.ndarray) -> dict:
    """Confusion matrix (rows: GRASS class 1..10, columns: peer class 1..10) over the
    cells both classify, plus the cells only one of them classifies."""
    both = (ref > 0) & (other > 0)
    m = np.zeros((10, 10), np.int64)
    np.add.at(m, (ref[both].astype(int) - 1, other[both].astype(int) - 1), 1)
    return {"matrix": m.tolist(), "both": int(both.sum()),
            "equal": int(np.trace(m)),
            "only_grass": int(((ref > 0) & (other == 0)).sum()),
            "only_peer": int(((ref == 0) & (other > 0)).sum())}


def per_class_equal(m: np.ndarray) -> list[float | None]:
    """Share of each GRASS class's cells the peer gives the same class (None: no cells)."""
    rows = m.sum(axis=1)
    return [float(m[i, i] / rows[i]) if rows[i] else None for i in range(10)]


# --- report --------------------------------------------------------------------------------

def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()
    return (f"{platform.machine()} {os.cpu_count()} cores ({cpu}), Linux "
            f"{platform.release()}, Python {platform.python_version()}; load average at "
            f"the start {load[0]:.1f}")


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def write_md(res: dict, path: Path) -> None:
    L = ["# Geomorphon peers side by side: speed, memory, agreement with GRASS", "",
         f"Run {res['date']} on {res['machine']}. Written by `benchmarks/bench_peers.py` "
         f"(best of {res['repeats']} runs per case; thread counts in the table).", "",
         "Versions:", ""]
    L += [f"* {name}: {v}" for name, v in res["versions"].items()]
    L += [f"* skipped: {name}: {why}" for name, why in res["skipped"].items()]
    L += ["", "Parameters for every peer: search = S cells (SAGA: radius S × the N-S cell "
          "size in the DEM's map units), skip 0, flat 1°, flatness distance 0; GRASS "
          "anglev1, no -e. Time is the classification alone (see the script's docstring "
          "for how each peer's is taken). Peak RSS is the whole process's "
          "(the Python peers include their interpreter and libraries: about 100-200 MiB).",
          "", "## DEMs", "", "| id | DEM | CRS | rows × cols |", "|---|---|---|---|"]
    for d in res["dems"]:
        L.append(f"| {d['id']} | {d['what']} | {d['crs']} | {d['rows']} × {d['cols']} |")
    L += ["", "## Speed and overall agreement", "",
          "Agreement: cells equal / cells both classify; 'NULL differs': cells that one "
          "classifies and the other leaves NULL (peer-only + GRASS-only).", "",
          "| DEM | search | peer | threads | time s | Mcells/s | vs GRASS | peak RSS MiB "
          "| cells equal % | NULL differs (peer-only + GRASS-only) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for c in res["cases"]:
        a = c.get("agreement")
        eq = _pct(a["equal"] / a["both"]) if a and a["both"] else "–"
        nd = f"{a['only_peer']} + {a['only_grass']}" if a else "–"
        L.append(f"| {c['dem']} | {c['search']} | {c['peer']} | {c['threads']} | "
                 f"{c['seconds']:.3f} | {c['mcells_s']:.3g} | "
                 f"{c['speedup']:.3g}x | {c['rss_mib']:.0f} | {eq} | {nd} |")
    L += ["", "## Cells equal per GRASS class (%)", "",
          "Share of the cells GRASS gives a class that the peer gives the same class "
          "(cells both classify; threads do not change the forms, so one row per peer).", "",
          "| DEM | search | peer | " + " | ".join(NAMES) + " |",
          "|---|---|---|" + "---|" * 10]
    seen = set()
    for c in res["cases"]:
        key = (c["dem"], c["search"], c["peer"])
        if c.get("agreement") is None or key in seen:
            continue
        seen.add(key)
        pc = per_class_equal(np.array(c["agreement"]["matrix"]))
        L.append(f"| {c['dem']} | {c['search']} | {c['peer']} | "
                 + " | ".join(_pct(x) for x in pc) + " |")
    L += ["", "## Confusion matrices against GRASS, all DEMs together", "",
          "Rows: GRASS's class; columns: the peer's; cells both classify, summed over the "
          "DEMs of one search radius.", ""]
    for key, m in res["pooled"].items():
        L += [f"### {key}", "", "| GRASS \\ peer | " + " | ".join(NAMES) + " |",
              "|---|" + "---|" * 10]
        for i, row in enumerate(m):
            L.append(f"| {NAMES[i]} | " + " | ".join(str(v) for v in row) + " |")
        L.append("")
    if res.get("memory"):
        mem = res["memory"]
        L += ["## Memory as the DEM grows", "",
              f"{mem['date']}: a {mem['n']} × {mem['n']} fractal (30 m, float32, "
              f"{mem['n'] ** 2 / 1e6:.2f} Mcells), search 3, one thread, one run each, against "
              f"the {mem['small_n']} × {mem['small_n']} fractal row above; load average "
              f"{mem['load']}. MiB per Mcell: the growth of peak RSS over the growth in "
              "cells.", "",
              "| peer | time s | Mcells/s | peak RSS MiB | peak RSS at the small DEM | "
              "MiB per Mcell | identical to GRASS |", "|---|---|---|---|---|---|---|"]
        for r in mem["rows"]:
            L.append(f"| {r['peer']} | {r['seconds']:.2f} | {r['mcells_s']:.3g} | "
                     f"{r['rss_mib']:.0f} | {r['rss_small']:.0f} | {r['mib_per_mcell']:.1f} | "
                     f"{r['identical']} |")
        L.append("")
    if res.get("latlon"):
        L += ["## Lat-lon grids: geodesic distances or degrees taken as metres", "",
              "Each peer on the 300 × 300 Kangchenjunga lat-lon crop (search 3, SAGA radius "
              "3 × 3\" in degrees) and on the same cells labelled as a projected grid with "
              "cells of 0.000833 m (the degrees read as metres). Identical forms mean the "
              "peer measures distances in degrees as if they were metres: every height "
              "difference then makes an angle near ±90°, and the 1° flatness threshold "
              "only catches exactly equal heights.", "",
              "| peer | identical | cells equal % | flat cells on the lat-lon crop |",
              "|---|---|---|---|"]
        for r in res["latlon"]:
            L.append(f"| {r['peer']} | {'yes' if r['identical'] else 'no'} | "
                     f"{100 * r['equal_share']:.1f} | {r['flat_cells']} of {r['cells']} |")
        L.append("")
    if res.get("notes"):
        L += ["## Notes", ""] + [f"* {n}" for n in res["notes"]]
    path.write_text("\n".join(L) + "\n")


def latlon_check(d: Path) -> list[dict]:
    """Each peer on the lat-lon crop and on the same cells labelled as a projected grid
    whose cells measure the degrees as metres: identical forms mean the peer takes
    degrees for metres."""
    import rasterio
    from rasterio.transform import from_origin

    ll = _crop(DEMS / "srtm3_N27E088_kangchenjunga.tif", d / "ll.tif", 400, 400, 300)
    with rasterio.open(ll) as s:
        z, t, nod = s.read(1), s.transform, s.nodata
    planar = d / "planar.tif"
    with rasterio.open(planar, "w", driver="GTiff", width=z.shape[1], height=z.shape[0],
                       count=1, dtype=z.dtype, crs="EPSG:32645", nodata=nod,
                       transform=from_origin(500000.0, 3000000.0, t.a, -t.e)) as o:
        o.write(z, 1)
    rows = []
    for p in PEERS:
        if p.available():
            continue
        tag = getattr(p, "kind", "grass")
        a = p.run({"path": ll}, 3, 1, 1, d / f"{tag}_ll.tif")[2]
        b = p.run({"path": planar}, 3, 1, 1, d / f"{tag}_pl.tif")[2]
        rows.append({"peer": p.name, "identical": bool(np.array_equal(a, b)),
                     "equal_share": float((a == b).mean()),
                     "flat_cells": int((a == 1).sum()), "cells": int(a.size)})
        print(f"{p.name:<20} lat-lon == planar degrees: {rows[-1]['identical']}", flush=True)
    return rows


def extras(out: Path, n: int) -> int:
    """Add to the results in ``out``: every peer once on an n x n fractal (search 3, one
    thread), its peak RSS growth over the fractal rows; and :func:`latlon_check`."""
    res = json.loads(out.with_suffix(".json").read_text())
    small = {c["peer"]: c for c in res["cases"]
             if c["dem"] == "fractal" and c["search"] == 3 and c["threads"] == 1}
    small_n = next(d["rows"] for d in res["dems"] if d["id"] == "fractal")
    rows, ref = [], None
    with tempfile.TemporaryDirectory() as td:
        d = Path(td)
        dem = {"id": "fractal_big", "path": _fractal_tif(d / "big.tif", n)}
        for p in PEERS:
            if p.available() or p.name not in small:
                continue
            sec, rss, forms = p.run(dem, 3, 1, 1, d / f"{getattr(p, 'kind', 'grass')}.tif")
            if isinstance(p, Grass):
                ref = forms
            same = "reference" if isinstance(p, Grass) else (
                "–" if ref is None else ("yes" if np.array_equal(ref, forms) else "no"))
            grow = (n * n - small_n * small_n) / 1e6
            rows.append({"peer": p.name, "seconds": sec, "mcells_s": n * n / sec / 1e6,
                         "rss_mib": rss, "rss_small": small[p.name]["rss_mib"],
                         "mib_per_mcell": (rss - small[p.name]["rss_mib"]) / grow,
                         "identical": same})
            print(f"{p.name:<20} {sec:8.2f}s {rss:7.0f}MiB", flush=True)
        res["latlon"] = latlon_check(d)
    res["memory"] = {"date": datetime.now(UTC).isoformat(timespec="seconds"), "n": n,
                     "small_n": small_n, "load": load(), "rows": rows}
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    write_md(res, out.with_suffix(".md"))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=400, help="crop side in cells (default 400)")
    ap.add_argument("--searches", type=int, nargs="+", default=[3, 10])
    ap.add_argument("--repeats", type=int, default=3, help="best of N (default 3)")
    ap.add_argument("--note", action="append", default=[], help="a note for the results")
    ap.add_argument("--out", type=Path, default=RESULTS / "peers")
    ap.add_argument("--extras", type=int, default=None, metavar="N",
                    help="only add the memory section (an N x N fractal, each peer once) "
                         "and the lat-lon check to the results in --out and rewrite them")
    args = ap.parse_args(argv)
    if args.extras:
        return extras(args.out, args.extras)

    res: dict = {"date": datetime.now(UTC).isoformat(timespec="seconds"), "machine": machine(),
                 "repeats": args.repeats, "versions": {}, "skipped": {}, "cases": [],
                 "dems": [], "pooled": {}, "notes": list(args.note)}
    peers = []
    for p in PEERS:
        why = p.available()
        if why:
            res["skipped"][p.name] = why
            print(f"skip {p.name}: {why}", flush=True)
        else:
            peers.append(p)
            res["versions"][p.name] = p.version()
    if not any(isinstance(p, Grass) for p in peers):
        print("GRASS is the reference and is not available: nothing to compare", flush=True)
        return 1
    with tempfile.TemporaryDirectory() as td:
        d = Path(td)
        dems = make_dems(d, args.size)
        for dem in dems:
            res["dems"].append({k: (str(v) if k == "path" else v) for k, v in dem.items()}
                               | grid_of(dem["path"]))
        pooled: dict[str, np.ndarray] = {}
        for search in args.searches:
            for dem in dems:
                g = grid_of(dem["path"])
                ncell = g["rows"] * g["cols"]
                ref, t_grass = None, None
                for p in peers:
                    for th in p.threads:
                        out = d / f"{dem['id']}_{search}_{getattr(p, 'kind', 'grass')}_{th}.tif"
                        try:
                            sec, rss, forms = p.run(dem, search, th, args.repeats, out)
                        except Exception as exc:  # noqa: BLE001 - a peer's failure is a result
                            print(f"  {p.name} failed on {dem['id']}: {exc}", flush=True)
                            res["cases"].append({"dem": dem["id"], "search": search,
                                                 "peer": p.name, "threads": th,
                                                 "error": str(exc)[-300:]})
                            continue
                        if isinstance(p, Grass):
                            ref, t_grass = forms, sec
                        agr = None if ref is None or isinstance(p, Grass) else confusion(ref, forms)
                        if agr:
                            key = f"{p.name}, search {search}"
                            pooled[key] = pooled.get(key, 0) + np.array(agr["matrix"])
                        case = {"dem": dem["id"], "search": search, "peer": p.name,
                                "threads": th, "seconds": sec, "mcells_s": ncell / sec / 1e6,
                                "speedup": (t_grass / sec) if t_grass else float("nan"),
                                "rss_mib": rss, "agreement": agr}
                        res["cases"].append(case)
                        eq = f"{100 * agr['equal'] / max(agr['both'], 1):.1f}%" if agr else "ref"
                        print(f"{dem['id']:>10} s={search:<2} {p.name:<20} {th}t "
                              f"{sec:8.3f}s {rss:6.0f}MiB equal {eq}", flush=True)
        res["pooled"] = {k: v.tolist() for k, v in pooled.items()}
    res["cases"] = [c for c in res["cases"] if "error" not in c] + \
        [c for c in res["cases"] if "error" in c]
    for c in res["cases"]:
        if "error" in c:
            res["notes"].append(f"{c['peer']} failed on {c['dem']} search {c['search']}: "
                                f"{c['error']}")
    res["cases"] = [c for c in res["cases"] if "error" not in c]
    res["machine"] += f"; at the end {load()}"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    write_md(res, args.out.with_suffix(".md"))
    print(f"wrote {args.out.with_suffix('.md')}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
