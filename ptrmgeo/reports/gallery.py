"""A gallery of every synthetic kind beside real tiles, and the statistics table of the docs.

``ptrmgeo synth-gallery OUT.png [--table OUT.md]`` renders every kind at three seeds (rows)
with the study renderer (:func:`ptrmgeo.reports.render.render`) above a row of three real
tiles (alpine, fluvial hills, coast) from the shared real corpus resampled to 200 m, and
can write the Markdown table of ``docs/synth.md``: per kind and relief preset the slope
mean and 90th percentile, 5-km relief, closed-depression share, concavity θ, Hack exponent
(:func:`ptrmgeo.synth.stats.terrain_stats`) and the ten geomorphon fractions (search 3,
flat 1°, the realism model's settings), next to the bands of the real corpus.

Example
-------
>>> from ptrmgeo.reports.gallery import KIND_ORDER
>>> KIND_ORDER
('SP', 'SR', 'SM', 'ST', 'SF', 'SC')
"""

from __future__ import annotations

import csv
import logging
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_CODE, CODES, PAPER_ORDER
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
from ptrmgeo.ptrm.prepare import prepare_dem
from ptrmgeo.realdata import bundled_dems, data_root
from ptrmgeo.reports.render import WATER, RenderSettings, render, write_png
from ptrmgeo.synth.api import synth
from ptrmgeo.synth.stats import terrain_stats

log = logging.getLogger(__name__)

KIND_ORDER = ("SP", "SR", "SM", "ST", "SF", "SC")
#: the three real tiles of the gallery: (folder under the real-data root, file, label, sea);
#: a tile missing there is read from the bundled catalog (catalogs/dems) if it ships, else
#: replaced by the bundled fallback below
GALLERY_REAL = (
    ("real", "srtm3_N27E088_kangchenjunga.tif", "real: Kangchenjunga (alpine)", None),
    ("real", "N49E011.hgt.zip", "real: Franconia (fluvial hills)", None),
    ("real2", "vfp3_N36W122_monterey_big_sur.tif", "real: Big Sur (coast)", 0.0),
)
#: bundled stand-in for a real tile that does not ship: (file, label, sea)
GALLERY_FALLBACK = ("srtm30m_bigtujunga_utm11.tif", "real: Big Tujunga (fluvial mountains)",
                    None)

#: real-corpus groups of the table, by words of MANIFEST.csv's terrain guess
REAL_GROUPS = (
    ("alpine / glacial", ("glacial", "alpine", "himalaya")),
    ("coastal", ("coast",)),
    ("fluvial", ("fluvial",)),
    ("basin and range", ("basin-and-range", "basin and range")),
)
_SEARCH, _FLAT = 3, 1.0


def _prepared(path: Path, sea: float | None) -> xr.DataArray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return prepare_dem(open_dem(str(path)), target_res=200.0, sea_level=sea)


def _centre(dem: xr.DataArray, size: int) -> xr.DataArray:
    ny, nx = dem.shape
    r0, c0 = max(0, (ny - size) // 2), max(0, (nx - size) // 2)
    return dem[r0:r0 + size, c0:c0 + size]


def _label(img: np.ndarray, text: str) -> np.ndarray:
    """``text`` in a scalable font on a white box at the top left (PIL's tiny bitmap font
    drew "SP seed 1" as "SPseed 1")."""
    from PIL import Image, ImageDraw, ImageFont

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    font = ImageFont.load_default(size=max(12, img.shape[0] // 18))
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255))
    draw.text((8, 6), text, fill=(20, 20, 20), font=font)
    return np.asarray(im)


def real_tiles(real_root: str | Path | None = None) -> list[tuple[Path, str, float | None]]:
    """(path, label, sea level) of the gallery's real tiles: from the shared corpus
    (``real_root``, $PTRMGEO_REAL_DATA or ../shared/data), else from catalogs/dems, else the
    bundled stand-in (logged)."""
    root = data_root(real_root)
    out = []
    for folder, name, label, sea in GALLERY_REAL:
        for path in (root / folder / name, bundled_dems() / name):
            if path.is_file():
                out.append((path, label, sea))
                break
        else:
            fb, fb_label, fb_sea = GALLERY_FALLBACK
            log.warning("gallery: real tile %s is not in %s (the shared corpus) nor bundled; "
                        "showing %s instead", name, root / folder, fb_label)
            out.append((bundled_dems() / fb, fb_label, fb_sea))
    return out


def gallery(
    out_png: str | Path,
    *,
    seeds: tuple[int, ...] = (1, 2, 3),
    size: int = 512,
    tile: tuple[int, int] = (360, 270),
    real_root: str | Path | None = None,
) -> Path:
    """Render every kind at ``seeds`` (one row per kind) and three real tiles (last row).

    Returns the PNG path.  Real tiles missing from ``real_root`` come from the bundled
    catalog (:func:`real_tiles`).  Sea (SC's, and the real coast's) is drawn as water.
    """
    settings = RenderSettings(width=tile[0], height=tile[1], supersample=2)
    rows = []
    for kind in KIND_ORDER:
        row = []
        for seed in seeds:
            dem = synth(kind, size=size, seed=seed)
            row.append(_label(render(dem, settings, water=WATER if kind == "SC" else None),
                              f"{kind} seed {seed} ({dem.attrs['relief']})"))
            log.info("gallery: %s seed %d", kind, seed)
        rows.append(np.concatenate(row, axis=1))
    # water only where there is sea: the NaN corners of a reprojected tile are no sea
    real = [_label(render(_centre(_prepared(path, sea), size), settings,
                          water=None if sea is None else WATER), label)
            for path, label, sea in real_tiles(real_root)]
    if real:
        blank = np.full_like(real[0], 255)
        real += [blank] * (len(seeds) - len(real))
        rows.append(np.concatenate(real[:len(seeds)], axis=1))
    return write_png(np.concatenate(rows, axis=0), out_png)


def geomorphon_fractions(dem: xr.DataArray) -> dict[str, float]:
    """Share of each of the ten geomorphons (paper names) over the valid cells."""
    forms = np.asarray(geomorphons(dem, search=_SEARCH, flat=_FLAT).values)
    valid = forms[forms > 0]
    if valid.size == 0:
        raise InputError(f"{dem.attrs.get('source', 'DEM')}: no valid geomorphon cell")
    counts = np.bincount(valid, minlength=11)
    return {BY_CODE[c].paper_name: float(counts[c] / valid.size) for c in CODES}


def dem_row(dem: xr.DataArray) -> dict[str, float]:
    """terrain_stats plus the ten geomorphon fractions of one DEM (200 m cells assumed)."""
    cell = abs(float(dem.rio.transform().a))
    return {**terrain_stats(np.asarray(dem.values, dtype=np.float64), cell),
            **geomorphon_fractions(dem)}


def real_rows(real_root: str | Path | None = None) -> list[dict]:
    """dem_row of every real tile (both MANIFEST.csv folders), with file and group."""
    root = data_root(real_root)
    out = []
    for folder in ("real", "real2"):
        manifest = root / folder / "MANIFEST.csv"
        if not manifest.exists():
            continue
        with open(manifest, newline="") as fh:
            for rec in csv.DictReader(fh):
                guess = rec["terrain_type_guess"].lower()
                group = next((g for g, words in REAL_GROUPS if any(w in guess for w in words)),
                             "other")
                sea = 0.0 if "coast" in guess or "sea" in guess else None
                try:
                    dem = _prepared(root / folder / rec["file"], sea)
                    row = dem_row(dem)
                except InputError as exc:  # too small at 200 m
                    log.info("real tile %s left out: %s", rec["file"], exc)
                    continue
                out.append({"file": rec["file"], "group": group, **row})
    return out


_STAT_COLS = (("slope_mean", "slope mean °", 1), ("slope_p90", "slope p90 °", 1),
              ("relief5_m", "5-km relief m", 0),
              ("closed_depression_share", "closed depr.", 3), ("concavity", "θ", 2),
              ("hack_exponent", "Hack h", 2))


def _fmt(v: float, nd: int) -> str:
    return "–" if not np.isfinite(v) else f"{v:.{nd}f}"


def table(
    *,
    seeds: tuple[int, ...] = (1, 2, 3),
    size: int = 512,
    presets: tuple[str, ...] = ("hills", "mountains", "alpine"),
    real_root: str | Path | None = None,
) -> str:
    """Markdown: per kind and preset the means over ``seeds``; per real group min–max."""
    import pandas as pd

    head = (["kind / real group", "relief"] + [c[1] for c in _STAT_COLS]
            + [f"{n} %" for n in PAPER_ORDER])
    body: list[list[str]] = []
    for kind in KIND_ORDER:
        for preset in presets:
            rows = [dem_row(synth(kind, size=size, seed=s, relief=preset)) for s in seeds]
            mean = {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}
            cells = [_fmt(mean[k], nd) for k, _, nd in _STAT_COLS]
            cells += [f"{100 * mean[n]:.1f}" for n in PAPER_ORDER]
            body.append([kind, preset, *cells])
            log.info("table: %s %s", kind, preset)
    real = real_rows(real_root)
    for group, _ in (*REAL_GROUPS, ("other", ())):
        rows = [r for r in real if r["group"] == group]
        if not rows:
            continue

        def band(key, nd, scale=1.0, rows=rows):
            v = np.array([r[key] for r in rows], dtype=float) * scale
            v = v[np.isfinite(v)]
            return "–" if v.size == 0 else f"{_fmt(v.min(), nd)}–{_fmt(v.max(), nd)}"

        cells = [band(k, nd) for k, _, nd in _STAT_COLS]
        cells += [band(n, 1, 100.0) for n in PAPER_ORDER]
        body.append([f"real: {group} ({len(rows)} tiles)", "–", *cells])
    return pd.DataFrame(body, columns=head).to_markdown(index=False, disable_numparse=True) + "\n"
