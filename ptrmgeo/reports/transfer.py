"""Before/after report of a feature transfer: heights, geomorphon class histograms, PTRM.

Histograms and PTRM come from :func:`ptrmgeo.ptrm.api.ptrm` (the DEM is prepared at the
model's 200 m scale and its geomorphons computed with :func:`ptrmgeo.geomorphons` at the
model's parameters).  Where those are not installed, or a DEM is too small to score, the
report keeps the height statistics and says why the rest is missing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import PtrmgeoError
from ptrmgeo.forms import BY_NAME, PAPER_ORDER
from ptrmgeo.geo import cell_size_m
from ptrmgeo.ptrm.api import ptrm

log = logging.getLogger(__name__)


def height_stats(dem: xr.DataArray) -> dict[str, float]:
    """min, max, mean, std (m) and mean slope (degrees) over valid cells."""
    v = np.asarray(dem.values, dtype=np.float64)
    ok = np.isfinite(v)
    if not ok.any():
        return {k: math.nan for k in ("min_m", "max_m", "mean_m", "std_m", "mean_slope_deg")}
    cx, cy = cell_size_m(dem)
    gy, gx = np.gradient(v, cy, cx)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    return {
        "min_m": float(v[ok].min()),
        "max_m": float(v[ok].max()),
        "mean_m": float(v[ok].mean()),
        "std_m": float(v[ok].std()),
        "mean_slope_deg": float(np.nanmean(slope[ok])),
    }


@dataclass
class Side:
    """What is known about one DEM of the comparison."""

    heights: dict[str, float]
    fractions: dict[str, float] | None = None  #: paper name -> coverage fraction
    ptrm: float | None = None
    notes: list[str] = field(default_factory=list)


def _score(dem: xr.DataArray, model: str) -> tuple[Side, str | None]:
    """Side for one DEM; second value: why histograms/PTRM are missing (None if present)."""
    side = Side(height_stats(dem))
    try:
        res = ptrm(dem, model=model)
    except ImportError as exc:
        return side, f"geomorphons are not available in this installation ({exc})"
    except PtrmgeoError as exc:
        return side, f"could not score: {exc}"
    side.fractions = {n: float(res.fractions[n]) for n in PAPER_ORDER}
    side.ptrm = float(res.score)
    side.notes = list(res.notes)
    return side, None


def compare(before: xr.DataArray, after: xr.DataArray, *, model: str = "paper-eq1"
            ) -> dict[str, Any]:
    """Score both DEMs; returns ``{"before": Side, "after": Side, "missing": str | None}``."""
    b, why_b = _score(before, model)
    a, why_a = _score(after, model)
    return {"before": b, "after": a, "missing": why_b or why_a, "model": model}


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def render_markdown(result: dict[str, Any], *, title: str, meta: dict[str, str]) -> str:
    """The report as Markdown (meta: label -> value lines at the top)."""
    b: Side = result["before"]
    a: Side = result["after"]
    lines = [f"# {title}", ""]
    lines += [f"- **{k}:** {v}" for k, v in meta.items()]
    lines += ["", "## Heights", "", "| statistic | before | after | change |", "|---|---|---|---|"]
    for key in b.heights:
        lines.append(f"| {key} | {_fmt(b.heights[key], 2)} | {_fmt(a.heights[key], 2)} | "
                     f"{_fmt(a.heights[key] - b.heights[key], 2)} |")
    lines += ["", "## Geomorphon classes and PTRM", ""]
    if result["missing"] or b.fractions is None or a.fractions is None:
        lines.append(f"Not computed: {result['missing']}. Only height statistics are reported.")
    else:
        lines += [f"Coverage fractions (paper order) of the ten forms, PTRM model "
                  f"`{result['model']}`; both DEMs prepared at the model's scale.", "",
                  "| form (GRASS name) | before | after | change |", "|---|---|---|---|"]
        for n in PAPER_ORDER:
            fb, fa = b.fractions[n], a.fractions[n]
            lines.append(f"| {n} ({BY_NAME[n].name}) | {_fmt(fb, 4)} | {_fmt(fa, 4)} | "
                         f"{fa - fb:+.4f} |")
        lines += ["", f"**PTRM:** before {_fmt(b.ptrm)}, after {_fmt(a.ptrm)}, "
                      f"change {(a.ptrm or 0) - (b.ptrm or 0):+.3f}"]
        notes = [f"before: {n}" for n in b.notes] + [f"after: {n}" for n in a.notes]
        if notes:
            lines += ["", "Notes:", *[f"- {n}" for n in notes]]
    return "\n".join(lines) + "\n"


def write_report(path: str | Path, before: xr.DataArray, after: xr.DataArray, *,
                 meta: dict[str, str], model: str = "paper-eq1") -> dict[str, Any]:
    """Compare, write the Markdown report to ``path`` and return the comparison."""
    result = compare(before, after, model=model)
    if result["missing"]:
        log.warning("report: %s", result["missing"])
    text = render_markdown(result, title="Feature transfer: before / after", meta=meta)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return result
