"""Figures: forms map (GRASS colours), class histogram, PTRM map, refit diagnostics.

Uses matplotlib's object API with the Agg canvas (no pyplot, no global backend
switch), so it works headless and inside threads.  Every function writes a PNG of
exactly ``figsize * dpi`` pixels and returns its path.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_CODE, FORMS, PAPER_ORDER

log = logging.getLogger(__name__)


def figure(figsize: tuple[float, float], dpi: int):
    """A matplotlib Figure on its own Agg canvas (no pyplot state; safe in threads)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save(fig, out: str | Path) -> Path:
    """Write ``fig`` as PNG (folders made; no software stamp, so same figure -> same bytes)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=fig.dpi, format="png", metadata={"Software": None})
    log.info("wrote %s", out)
    return out


def _values(arr: Any) -> np.ndarray:
    values = getattr(arr, "values", arr)
    return np.asarray(values)


def _extent(arr: Any) -> list[float] | None:
    if hasattr(arr, "x") and hasattr(arr, "y") and arr.x.size > 1 and arr.y.size > 1:
        x, y = np.asarray(arr.x, float), np.asarray(arr.y, float)
        dx, dy = x[1] - x[0], y[1] - y[0]
        return [x[0] - dx / 2, x[-1] + dx / 2, y[-1] + dy / 2, y[0] - dy / 2]
    return None


def forms_colormap():
    """(ListedColormap, BoundaryNorm) mapping codes 0..10 to GRASS colours (0 = white)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    colours = [(1.0, 1.0, 1.0, 0.0)] + [tuple(c / 255 for c in f.rgb) + (1.0,) for f in FORMS]
    cmap = ListedColormap(colours, name="geomorphons")
    return cmap, BoundaryNorm(np.arange(-0.5, 11.5, 1.0), cmap.N)


def plot_forms(
    forms: Any,
    out: str | Path,
    *,
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 6.0),
    dpi: int = 100,
) -> Path:
    """Forms raster in GRASS colours with a legend of the ten classes."""
    from matplotlib.patches import Patch

    data = _values(forms)
    if data.ndim != 2:
        raise InputError(f"forms must be 2-D, got shape {data.shape}")
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.05, 0.08, 0.68, 0.84))
    cmap, norm = forms_colormap()
    ax.imshow(data, cmap=cmap, norm=norm, interpolation="nearest", extent=_extent(forms))
    ax.set_title(title or str(getattr(forms, "attrs", {}).get("source", "geomorphon forms")),
                 fontsize=9)
    ax.tick_params(labelsize=7)
    counts = np.bincount(data[(data >= 1) & (data <= 10)].astype(np.int64).ravel(), minlength=11)
    total = max(int(counts[1:].sum()), 1)
    handles = [
        Patch(facecolor=tuple(c / 255 for c in f.rgb), edgecolor="0.4",
              label=f"{f.name} ({100 * counts[f.code] / total:.1f}%)")
        for f in FORMS
    ]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.75, 0.5), fontsize=8,
               frameon=False, title="forms (GRASS)", title_fontsize=9)
    return save(fig, out)


def _fractions(hist: Any) -> pd.Series:
    """Fractions by paper name from a histogram DataFrame, a Series/dict or a forms raster."""
    from ptrmgeo.ptrm.model import fractions_matrix

    if isinstance(hist, pd.DataFrame | pd.Series | dict):
        mat, _, _ = fractions_matrix(hist)
        return pd.Series(mat[0], index=list(PAPER_ORDER))
    from ptrmgeo.ptrm.histogram import form_histogram

    return form_histogram(hist)["fraction"]


def plot_histogram(
    hist: Any,
    out: str | Path,
    *,
    reference: Any = None,
    label: str = "DEM",
    reference_label: str = "reference",
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 4.5),
    dpi: int = 100,
) -> Path:
    """Bar chart of the ten class fractions (paper order), optionally beside a reference."""
    frac = _fractions(hist)
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.09, 0.22, 0.88, 0.68))
    x = np.arange(len(PAPER_ORDER))
    colours = [tuple(c / 255 for c in BY_CODE[_code(n)].rgb) for n in PAPER_ORDER]
    width = 0.4 if reference is not None else 0.8
    ax.bar(x - (width / 2 if reference is not None else 0), frac.to_numpy() * 100, width,
           color=colours, edgecolor="0.3", label=label)
    if reference is not None:
        ref = _fractions(reference)
        ax.bar(x + width / 2, ref.to_numpy() * 100, width, color="none", edgecolor="0.1",
               hatch="//", label=reference_label)
        ax.legend(fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels(PAPER_ORDER, rotation=35, ha="right", fontsize=8)
    ax.set_ylabel("coverage (%)")
    ax.set_title(title or "geomorphon class distribution (paper order)", fontsize=10)
    return save(fig, out)


def _code(paper_name: str) -> int:
    from ptrmgeo.forms import BY_NAME

    return BY_NAME[paper_name].code


def plot_ptrm_map(
    ptrm_map: Any,
    out: str | Path,
    *,
    title: str | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    figsize: tuple[float, float] = (7.0, 6.0),
    dpi: int = 100,
) -> Path:
    """PTRM map with a colour bar (NaN cells blank)."""
    data = _values(ptrm_map).astype(float)
    if data.ndim != 2:
        raise InputError(f"PTRM map must be 2-D, got shape {data.shape}")
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.08, 0.08, 0.74, 0.84))
    cax = fig.add_axes((0.85, 0.15, 0.03, 0.7))
    im = ax.imshow(np.ma.masked_invalid(data), cmap="viridis", vmin=vmin, vmax=vmax,
                   interpolation="nearest", extent=_extent(ptrm_map))
    fig.colorbar(im, cax=cax, label="PTRM")
    attrs = getattr(ptrm_map, "attrs", {})
    ax.set_title(title or f"PTRM ({attrs.get('model', '')}, window {attrs.get('window', '?')})",
                 fontsize=10)
    ax.tick_params(labelsize=7)
    return save(fig, out)


def plot_observed_predicted(
    observed: np.ndarray,
    fitted: np.ndarray,
    out: str | Path,
    *,
    cv: pd.DataFrame | None = None,
    target: str = "score",
    figsize: tuple[float, float] = (5.5, 5.0),
    dpi: int = 100,
) -> Path:
    """Observed target vs fitted values (and held-out CV predictions)."""
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.14, 0.12, 0.8, 0.8))
    ax.scatter(fitted, observed, s=12, alpha=0.7, label="fit on all rows")
    if cv is not None and len(cv):
        ax.scatter(cv["predicted"], cv["observed"], s=10, alpha=0.5, marker="x",
                   label="held out (CV)")
    lo = float(np.nanmin(np.concatenate([observed, fitted])))
    hi = float(np.nanmax(np.concatenate([observed, fitted])))
    ax.plot([lo, hi], [lo, hi], color="0.5", lw=1)
    ax.set_xlabel("predicted PTRM")
    ax.set_ylabel(f"observed {target}")
    ax.legend(fontsize=8)
    return save(fig, out)


def plot_coefficients(
    coef: pd.DataFrame, out: str | Path, *, figsize: tuple[float, float] = (6.5, 4.5),
    dpi: int = 100,
) -> Path:
    """Coefficients with 95 % CIs (where there are any), intercept left out."""
    c = coef.drop(index="const", errors="ignore")
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.22, 0.12, 0.72, 0.8))
    y = np.arange(len(c))
    if "ci_low" in c.columns:
        err = np.vstack([c["coef"] - c["ci_low"], c["ci_high"] - c["coef"]])
        ax.errorbar(c["coef"], y, xerr=err, fmt="o", capsize=3)
    else:
        ax.plot(c["coef"], y, "o")
    ax.axvline(0, color="0.6", lw=1)
    ax.set_yticks(y)
    ax.set_yticklabels([str(i) for i in c.index], fontsize=8)
    ax.set_xlabel("coefficient (95% CI)")
    return save(fig, out)


def plot_scores(
    table: pd.DataFrame,
    out: str | Path,
    *,
    column: str = "ptrm",
    title: str | None = None,
    figsize: tuple[float, float] = (9.0, 4.5),
    dpi: int = 100,
) -> Path:
    """``column`` of a scores table per category (points and mean), coloured by group."""
    if column not in table.columns:
        raise InputError(f"scores table has no column {column!r}")
    df = table
    if "status" in df.columns:
        df = df[df["status"] == "ok"]
    df = df[pd.to_numeric(df[column], errors="coerce").notna()]
    if df.empty:
        raise InputError(f"no rows with a value in {column!r} to plot")
    cats = df["category"].fillna("").astype(str) if "category" in df.columns else \
        pd.Series("", index=df.index)
    groups = df["group"].fillna("").astype(str) if "group" in df.columns else \
        pd.Series("", index=df.index)
    order = sorted(cats.unique(), key=lambda c: (groups[cats == c].iloc[0], c))
    palette = {"real": "tab:green", "synthetic": "tab:orange", "transfer": "tab:purple"}
    fig = figure(figsize, dpi)
    ax = fig.add_axes((0.08, 0.16, 0.9, 0.74))
    rng = np.random.default_rng(0)  # jitter only
    seen: set[str] = set()
    for x, cat in enumerate(order):
        sel = cats == cat
        vals = pd.to_numeric(df.loc[sel, column]).to_numpy(dtype=float)
        group = groups[sel].iloc[0]
        label = group or "other"
        ax.scatter(x + rng.uniform(-0.15, 0.15, vals.size), vals, s=18, alpha=0.8,
                   color=palette.get(group, "tab:blue"),
                   label=None if label in seen else label)
        seen.add(label)
        ax.hlines(vals.mean(), x - 0.3, x + 0.3, color="k", lw=1.5)
    ax.set_xticks(range(len(order)))
    ax.set_xticklabels([c or "(none)" for c in order], fontsize=8)
    ax.set_ylabel(column)
    ax.legend(fontsize=8)
    ax.set_title(title or f"{column} per category (bar: mean)", fontsize=10)
    return save(fig, out)
