"""The ``evaluate`` report: ``index.html`` with figures, ``summary.md``, ``dems.parquet``,
``sets.parquet`` (and ``comparisons.parquet``) in one folder.

Figures: the energy distance of every set to real terrain with its bootstrap interval
(``sets.png``); the physical measures of every DEM over the real DEMs (``measures.png``);
per DEM (the first ``renders`` of each set) a row of four images: a hillshade as GIS users
know it (sun from the north-west at 45°, sea blue) and the study-stimulus rendering
(:func:`ptrmgeo.reports.render.render`) of the DEM, then the same of the nearest real DEM
cut to the same extent at 200 m (``renders/<set>_<name>.png``).
"""

from __future__ import annotations

import html
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ptrmgeo.evaluate.api import Evaluation
from ptrmgeo.evaluate.features import FEATURE_PREFIX, MEASURE_PREFIX
from ptrmgeo.evaluate.inputs import load_height_map
from ptrmgeo.evaluate.reference import dem_path
from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem
from ptrmgeo.reports.render import WATER, RenderSettings, render

log = logging.getLogger(__name__)

#: sea / void colour of the hillshades (sRGB 0..255)
SEA_RGB = (92, 130, 190)
TILE = (300, 225)


def hillshade_rgb(z: np.ndarray, cell: float, *, azimuth: float = 315.0,
                  altitude: float = 45.0,
                  nan_rgb: tuple[int, int, int] = SEA_RGB) -> np.ndarray:
    """Grey hillshade (uint8 RGB) of heights ``z`` (m); NaN cells in ``nan_rgb``."""
    from matplotlib.colors import LightSource

    z = np.asarray(z, dtype=np.float64)
    wet = ~np.isfinite(z)
    filled = np.where(wet, np.nanmin(z) if (~wet).any() else 0.0, z)
    hs = LightSource(azdeg=azimuth, altdeg=altitude).hillshade(filled, vert_exag=1.0,
                                                              dx=cell, dy=cell)
    rgb = np.repeat((np.clip(hs, 0, 1) * 255).astype(np.uint8)[..., None], 3, axis=2)
    rgb[wet] = nan_rgb
    return rgb


def _fit(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    from PIL import Image

    im = Image.fromarray(img)
    im.thumbnail(size)
    canvas = Image.new("RGB", size, (255, 255, 255))
    canvas.paste(im, ((size[0] - im.width) // 2, (size[1] - im.height) // 2))
    return np.asarray(canvas)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    font = ImageFont.load_default(size=13)
    box = draw.textbbox((6, 4), text, font=font)
    draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
    draw.text((6, 4), text, fill=(20, 20, 20), font=font)
    return np.asarray(im)


def _prepared(dem: xr.DataArray) -> xr.DataArray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        return prepare_dem(dem, target_res=200.0, min_cells=16)


def _centre_crop(dem: xr.DataArray, shape: tuple[int, int]) -> xr.DataArray:
    ny, nx = dem.shape
    r0, c0 = max(0, (ny - shape[0]) // 2), max(0, (nx - shape[1]) // 2)
    return dem[r0:r0 + shape[0], c0:c0 + shape[1]]


def render_pair(dem: xr.DataArray, title: str) -> list[np.ndarray]:
    """[hillshade, stimulus] of a prepared (200 m) DEM, labelled."""
    settings = RenderSettings(width=TILE[0], height=TILE[1], supersample=1, sky_directions=8)
    # water where there is sea (masked, or a generator's NaN sea), not for the few NaN
    # corners a reprojected tile has
    wet = (float(dem.attrs.get("sea_fraction", 0.0)) > 0
           or float(np.isnan(dem.values).mean()) > 0.05)
    hs = _fit(hillshade_rgb(dem.values, 200.0,
                            nan_rgb=SEA_RGB if wet else (255, 255, 255)), TILE)
    st = render(dem, settings, water=WATER if wet else None)
    return [_label(hs, f"{title}: hillshade"), _label(st, f"{title}: rendered")]


def write_png(img: np.ndarray, path: Path) -> Path:
    """PNG with a 256-colour palette (small files for the docs)."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
        path, optimize=True)
    return path


def _real_dem(row: pd.Series, cache: dict[str, Any]) -> xr.DataArray | None:
    key = str(row["id"])
    if key not in cache:
        path = dem_path(row)
        cache[key] = None if path is None else _prepared(load_height_map(path))
    return cache[key]


def render_rows(ev: Evaluation, out: Path, *, per_set: int = 3,
                cell_size: Any = None, z_scale: float = 1.0) -> dict[str, str]:
    """Write the side-by-side renders; {file: relative PNG path}."""
    ref = ev.reference.set_index("id", drop=False)
    cache: dict[str, Any] = {}
    done: dict[str, str] = {}
    ok = ev.dems[ev.dems["status"] == "ok"]
    for set_name, group in ok.groupby("set", sort=False):
        for _, r in group.head(per_set).iterrows():
            dem = _prepared(load_height_map(r["file"], cell_size=cell_size, z_scale=z_scale))
            tiles = render_pair(dem, f"{set_name}/{r['name']}")
            # the nearest real DEM that is readable here, cut to the same extent
            real_ids = [s.split(" (")[0] for s in str(r["nearest_real"]).split(", ")
                        if " (" in s]
            for rid in real_ids:
                if rid in ref.index and (real := _real_dem(ref.loc[rid], cache)) is not None:
                    tiles += render_pair(_centre_crop(real, dem.shape),
                                         f"real {rid} ({ref.loc[rid, 'terrain']})")
                    break
            else:
                blank = np.full((TILE[1], TILE[0], 3), 255, np.uint8)
                tiles += [_label(blank, "nearest real DEM not readable here")] * 2
            rel = f"renders/{set_name}_{Path(r['name']).stem}.png"
            write_png(np.concatenate(tiles, axis=1), out / rel)
            done[r["file"]] = rel
            log.info("report: rendered %s", rel)
    return done


def plot_sets(ev: Evaluation, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = ev.sets.dropna(subset=["energy"]) if "energy" in ev.sets else ev.sets.iloc[:0]
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.45 * max(len(s), 3) + 1.6))
    y = np.arange(len(s))
    for ax, key, label in ((axes[0], "energy", "energy distance to real DEMs of the "
                            "matched type"), (axes[1], "energy_all", "energy distance to "
                            "all real DEMs")):
        if len(s):
            v = s[key].to_numpy()
            ax.errorbar(v, y, xerr=[v - s[f"{key}_lo"].to_numpy(), s[f"{key}_hi"].to_numpy() - v],
                        fmt="o", capsize=3)
        ax.set_yticks(y, [f"{a} ({b})" for a, b in zip(s.get("set", []),
                                                       s.get("matched_terrain", []),
                                                       strict=False)])
        ax.axvline(0, color="0.6", lw=0.8)
        ax.set_xlabel(f"{label}\n(0 = like real; bars: 95 % bootstrap interval)", fontsize=9)
        ax.invert_yaxis()
    axes[1].set_yticklabels([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_measures(ev: Evaluation, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = (("valley_share", "slope_at_matched_relief"),
             ("closed_depression_share", "concavity"),
             ("hypsometric_integral", "spectral_slope"))
    ok = ev.dems[ev.dems["status"] == "ok"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    ref = ev.reference
    for ax, (a, b) in zip(axes, pairs, strict=True):
        for t, g in ref.groupby("terrain"):
            ax.scatter(g[a], g[b], s=22, marker="s", alpha=0.45, label=f"real {t}")
        for i, (name, g) in enumerate(ok.groupby("set", sort=False)):
            ax.scatter(g[a], g[b], s=34, marker="o", edgecolor="k", lw=0.6, label=name,
                       color=plt.get_cmap("Dark2")(i % 8) if i < 8 else
                       plt.get_cmap("Set1")(i % 9))
        ax.set_xlabel(a.replace("_", " "))
        ax.set_ylabel(b.replace("_", " ") + (" (°)" if "slope_at" in b else ""))
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle("physical measures at 200 m: generated (circles) over real DEMs (squares)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}" if isinstance(v, float | np.floating) else str(v)


#: per-DEM columns of the summary tables
DEM_COLS = (("set", "set"), ("name", "DEM"), ("status", "status"), ("realism", "realism"),
            ("typicality", "typicality"), ("nearest_terrain", "nearest type"),
            ("valley_share", "valley"), ("closed_depression_share", "closed depr."),
            ("concavity", "θ"), ("slope_at_matched_relief", "slope@700 m °"),
            ("hypsometric_integral", "HI"), ("spectral_slope", "β"))


def _dem_table(ev: Evaluation) -> pd.DataFrame:
    d = ev.dems
    cols = {k: lab for k, lab in DEM_COLS if k in d}
    t = d[list(cols)].rename(columns=cols).copy()
    for c in t.columns:
        t[c] = [_fmt(v, 1 if "°" in c else 3) for v in t[c]]
    return t


def _set_table(ev: Evaluation) -> pd.DataFrame:
    s = ev.sets
    rows = []
    for _, r in s.iterrows():
        rows.append({
            "set": r["set"], "DEMs (scored)": f"{r['dems']} ({r['scored']})",
            "matched real type (DEMs)": f"{r.get('matched_terrain', '–')} "
                                        f"({_fmt(r.get('reference_dems'), 0)})",
            "realism mean": _fmt(r.get("realism_mean")),
            "typicality mean": _fmt(r.get("typicality_mean")),
            "energy to type [95 % CI]": f"{_fmt(r.get('energy'), 2)} "
                                        f"[{_fmt(r.get('energy_lo'), 2)}, "
                                        f"{_fmt(r.get('energy_hi'), 2)}]",
            "energy to all real": f"{_fmt(r.get('energy_all'), 2)} "
                                  f"[{_fmt(r.get('energy_all_lo'), 2)}, "
                                  f"{_fmt(r.get('energy_all_hi'), 2)}]",
        })
    return pd.DataFrame(rows)


def _for_parquet(df: pd.DataFrame) -> pd.DataFrame:
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object:
            out[c] = out[c].map(lambda v: v if v is None or isinstance(v, str) else str(v)
                                if not isinstance(v, float) else v)
            if out[c].map(lambda v: isinstance(v, float)).any() and out[c].map(
                    lambda v: isinstance(v, str)).any():
                out[c] = out[c].astype(str)
    return out


def write_report(ev: Evaluation, out: str | Path, *, renders: int = 3, cell_size: Any = None,
                 z_scale: float = 1.0, title: str = "Terrain generator evaluation") -> Path:
    """Write the report folder; returns the path of ``index.html``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    keep = [c for c in ev.dems.columns if not str(c).startswith((FEATURE_PREFIX,
                                                                   MEASURE_PREFIX))]
    _for_parquet(ev.dems[keep]).to_parquet(out / "dems.parquet", index=False)
    _for_parquet(ev.sets).to_parquet(out / "sets.parquet", index=False)
    if len(ev.comparisons):
        _for_parquet(ev.comparisons).to_parquet(out / "comparisons.parquet", index=False)
    figs = {"sets": plot_sets(ev, out / "sets.png").name,
            "measures": plot_measures(ev, out / "measures.png").name}
    rendered = render_rows(ev, out, per_set=renders, cell_size=cell_size,
                           z_scale=z_scale) if renders > 0 else {}
    md = [f"# {title}", "",
          f"Real reference: {len(ev.reference)} real DEMs at 200 m "
          f"({', '.join(f'{t} {n}' for t, n in ev.reference['terrain'].value_counts().items())}"
          f"); model {', '.join(sorted(set(ev.reference['model'])))}. Energy distance on "
          "standardized feature vectors (realism-model features and physical measures, each "
          "block weighted equally); 0 = indistinguishable from the real DEMs, intervals are "
          "95 % bootstrap intervals.", "", "## Sets", "",
          _set_table(ev).to_markdown(index=False), ""]
    if len(ev.comparisons):
        md += ["## Comparisons", ""]
        for _, c in ev.comparisons.iterrows():
            if "energy_diff" in c and isinstance(c.get("energy_diff"), float) and math.isfinite(
                    c["energy_diff"]):
                md.append(f"- **{c['a']} vs {c['b']}** (against real {c['terrain']}): energy "
                          f"difference {c['energy_diff']:+.2f} [{c['diff_lo']:+.2f}, "
                          f"{c['diff_hi']:+.2f}]: {c['verdict']}")
            else:
                md.append(f"- **{c['a']} vs {c['b']}**: {c['verdict']}")
        md.append("")
    md += ["## DEMs", "", _dem_table(ev).to_markdown(index=False), "",
           "## Diagnosis per DEM", ""]
    for _, r in ev.dems.iterrows():
        if r["status"] == "ok":
            typ = r.get("typicality")
            typ_s = "" if typ is None or (isinstance(typ, float) and math.isnan(typ)) else \
                f", typicality {typ:.2f}"
            md.append(f"- **{r['set']}/{r['name']}**: realism {r['realism']:.2f}{typ_s}; "
                      f"nearest real: {r['nearest_real']}. Landforms: {r['diagnosis']}. "
                      f"Physical: {r['physical']}.")
        else:
            md.append(f"- **{r['set']}/{r['name']}**: {r['status']}: {r['reason']}")
    md += ["", f"![set distances]({figs['sets']})", "", f"![measures]({figs['measures']})",
           ""]
    for f, rel in rendered.items():
        md.append(f"![{Path(f).name}]({rel})")
    (out / "summary.md").write_text("\n".join(md) + "\n")
    page = _html(ev, figs, rendered, title)
    (out / "index.html").write_text(page)
    return out / "index.html"


def _html(ev: Evaluation, figs: dict[str, str], rendered: dict[str, str], title: str) -> str:
    esc = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1300px;margin:auto}"
             "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;"
             "padding:2px 6px}img{max-width:100%}</style></head><body>",
             f"<h1>{esc(title)}</h1><h2>Sets</h2>", _set_table(ev).to_html(index=False),
             f"<p><img src='{figs['sets']}'></p>"]
    if len(ev.comparisons):
        parts.append("<h2>Comparisons</h2>" + ev.comparisons.to_html(index=False,
                                                                     float_format="%.3f"))
    parts += ["<h2>Physical measures</h2>", f"<p><img src='{figs['measures']}'></p>",
              "<h2>DEMs</h2>", _dem_table(ev).to_html(index=False), "<h2>Per DEM</h2>"]
    for _, r in ev.dems.iterrows():
        head = f"<h3>{esc(str(r['set']))}/{esc(str(r['name']))}</h3>"
        if r["status"] != "ok":
            parts.append(head + f"<p>{esc(r['status'])}: {esc(str(r['reason']))}</p>")
            continue
        parts.append(head + f"<p>realism {r['realism']:.2f}; nearest real: "
                     f"{esc(str(r['nearest_real']))}<br>landforms: {esc(str(r['diagnosis']))}"
                     f"<br>physical: {esc(str(r['physical']))}</p>")
        if r["file"] in rendered:
            parts.append(f"<img src='{rendered[r['file']]}'>")
    parts.append("</body></html>")
    return "\n".join(parts)
