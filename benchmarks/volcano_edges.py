"""How rgeomorphon's edge handling changes class fractions against GRASS's, on R's volcano.

R's ``datasets::volcano`` (87 x 61 cells, 10 m; bundled as
``catalogs/dems/r_volcano_maungawhau.tif``) classified at its own cells with GRASS's
edges (``edges="grass"``: r.geomorphon's NULL frame of skip + 1 cells and its row window)
and with rgeomorphon's (``edges="pad"``: the DEM padded with nodata, classified, cropped
back), at GRASS's defaults (search 3) and at rgeomorphon's volcano example (search 7,
skip 1).  Where the GRASS oracle is installed, GRASS's own forms are compared with
ptrmgeo's first.  Writes ``benchmarks/results/volcano_edges.md``.

    python benchmarks/volcano_edges.py
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEM = ROOT / "catalogs" / "dems" / "r_volcano_maungawhau.tif"
ORACLE = Path(os.environ.get("PTRMGEO_GRASS_ORACLE",
                             ROOT.parent / "shared" / "tools" / "grass_geomorphon"))
SETTINGS = ({"search": 3}, {"search": 7, "skip": 1})


def georeferenced(dst: Path) -> Path:
    """The volcano on rgeomorphon's example grid: EPSG:2193 (NZTM), west 1756968, north
    5917870, 10 m cells (GRASS needs a CRS to make its location from the file)."""
    import rasterio
    from rasterio.transform import from_origin

    with rasterio.open(DEM) as s:
        z = s.read(1)
    with rasterio.open(dst, "w", driver="GTiff", width=z.shape[1], height=z.shape[0],
                       count=1, dtype=z.dtype, crs="EPSG:2193",
                       transform=from_origin(1756968.0, 5917870.0, 10.0, 10.0)) as o:
        o.write(z, 1)
    return dst


def grass_forms(tif: Path, params: dict) -> np.ndarray | None:
    """GRASS r.geomorphon's forms (None without GRASS)."""
    import rasterio

    if not ORACLE.is_file() or shutil.which("grass") is None:
        return None
    out = tif.with_name("grass_forms.tif")
    opts = [f"{k}={v}" for k, v in params.items()]
    subprocess.run([str(ORACLE), str(tif), str(out), *opts], check=True, capture_output=True)
    with rasterio.open(out) as s:
        return s.read(1)


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from ptrmgeo.forms import BY_CODE, CODES
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.ptrm.edges import forms_with_edges, pad_width
    from ptrmgeo.ptrm.model import PTRMModel

    tmp = Path(tempfile.mkdtemp())
    tif = georeferenced(tmp / "volcano.tif")
    dem = open_dem(tif)
    raw = PTRMModel.load("paper-eq1-raw")
    rows, cols = dem.shape
    L = ["# Edge handling on R's volcano: GRASS's NULL frame against rgeomorphon's padding",
         "", f"Run {datetime.now(UTC).isoformat(timespec='seconds')} by "
         "`benchmarks/volcano_edges.py`. DEM: R `datasets::volcano` "
         f"({rows} × {cols} cells of 10 m), `{DEM.relative_to(ROOT)}`, placed on "
         "rgeomorphon's example grid (EPSG:2193, 10 m; the bundled file has no CRS) and "
         "classified at its own cells (no resampling). `grass`: `ptrmgeo.geomorphons` "
         "(= r.geomorphon); "
         "`pad`: `ptrm(..., edges=\"pad\")`'s forms (the DEM padded with nodata by the "
         "rays' reach, classified by the same engine, cropped back), which is how "
         "rgeomorphon 0.4 treats a SpatRaster (`terra::extend` by search + skip + 1 "
         "cells of NA). rgeomorphon's own engine is a port, not r.geomorphon: this "
         "measures the edge convention, not rgeomorphon's output.", ""]
    for params in SETTINGS:
        g = forms_with_edges(dem, params).values
        p = forms_with_edges(dem, params, edges="pad").values
        ref = grass_forms(tif, params)
        label = ", ".join(f"{k} {v}" for k, v in params.items())
        L += [f"## {label}", ""]
        if ref is not None:
            L.append(f"GRASS r.geomorphon (oracle) against ptrmgeo `edges=\"grass\"`: "
                     f"{int((ref != g).sum())} cells differ of {g.size}.")
        else:
            L.append("GRASS oracle not installed: GRASS's forms not rerun here.")
        ring = (g == 0) & (p > 0)
        both = (g > 0) & (p > 0)
        changed = both & (g != p)
        from_bottom = sorted({int(rows - 1 - r) for r in np.nonzero(changed)[0]})
        pr, pc = pad_width(dem, params)
        L += ["", f"Pad: {pr} rows and {pc} columns of nodata on each side. Cells "
              f"classified: grass {int((g > 0).sum())}, pad {int((p > 0).sum())} (the ring "
              f"GRASS leaves NULL: {int(ring.sum())} cells, "
              f"{100 * ring.sum() / g.size:.1f} % of the DEM). Cells both classify whose "
              f"form differs: {int(changed.sum())}, all in the rows {from_bottom} above the "
              "last one (GRASS's row window: its lowest classified rows lack the rays "
              "to the south that the padded DEM gives them).", "",
              "| class | grass count | grass fraction | pad count | pad fraction | "
              "change (points) | the ring's forms |", "|---|---|---|---|---|---|---|"]
        fg, fp = {}, {}
        for code in CODES:
            name = BY_CODE[code].name
            cg, cp = int((g == code).sum()), int((p == code).sum())
            fg[name], fp[name] = cg / max((g > 0).sum(), 1), cp / max((p > 0).sum(), 1)
            L.append(f"| {name} | {cg} | {fg[name]:.4f} | {cp} | {fp[name]:.4f} | "
                     f"{100 * (fp[name] - fg[name]):+.2f} | {int((p[ring] == code).sum())} |")
        sg, sp = raw.score(fg), raw.score(fp)
        L += ["", f"PTRM `paper-eq1-raw`: grass {sg:.4f}, pad {sp:.4f} "
              f"(change {sp - sg:+.4f}).", ""]
    shutil.rmtree(tmp, ignore_errors=True)
    out = HERE / "results" / "volcano_edges.md"
    out.write_text("\n".join(L) + "\n")
    print(out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
