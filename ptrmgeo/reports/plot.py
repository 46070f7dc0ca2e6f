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
import xarray as xr

from ptrmgeo.errors import InputError
from ptrmgeo.forms import BY_CODE, BY_NAME, FORMS, PAPER_ORDER
from ptrmgeo.io.dem import open_dem
from ptrmgeo.ptrm.histogram import form_histogram
from ptrmgeo.ptrm.model import PTRMModel, fractions_matrix

log = logging.getLogger(__name__)


def figure(figsize: tuple[float, float], dpi: int, *, layout: str | None = None):
    """A matplotlib Figure on its own Agg canvas (no pyplot state; safe in threads).

    ``layout="constrained"`` lets matplotlib place axes, labels, legends and colour bars
    so that nothing is cut off (the pixel size stays ``figsize * dpi``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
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


def _crs(arr: Any) -> Any:
    """The raster's CRS (a rasterio CRS) or None."""
    try:
        return arr.rio.crs
    except Exception:  # noqa: BLE001 - not a georeferenced DataArray
        return None


def crs_label(arr: Any) -> str:
    """A short name of the raster's CRS: ``EPSG:32611 (WGS 84 / UTM zone 11N)``, or for
    the projection a PTRM map chooses, ``azimuthal equidistant at 27.5000,88.5000``."""
    attrs = getattr(arr, "attrs", {}) or {}
    if attrs.get("projection"):
        return str(attrs["projection"]).split(";")[0]
    crs = _crs(arr)
    if crs is None:
        return "no CRS"
    from pyproj import CRS

    pc = CRS.from_wkt(crs.to_wkt())
    epsg = pc.to_epsg()
    name = pc.name if pc.name and pc.name != "unknown" else ""
    if not name and pc.coordinate_operation is not None:
        name = pc.coordinate_operation.method_name
    return f"EPSG:{epsg} ({name})" if epsg else (name or "custom CRS")


def map_axes(ax, arr: Any) -> tuple[list[float] | None, float | str]:
    """Axis labels with units and CRS for a raster shown with ``imshow``.

    Returns ``(extent, aspect)`` for ``imshow``: projected grids in km (metres for
    extents under 20 km), lat-lon grids in degrees with the aspect of a degree at the
    mid latitude, grids without coordinates in cells.
    """
    extent = _extent(arr)
    crs = _crs(arr)
    if crs is None and extent is not None and not _index_coords(arr):
        ax.set_xlabel("x (no CRS)")
        ax.set_ylabel("y")
        return extent, "equal"
    if extent is None or crs is None:
        ax.set_xlabel("column (cells)")
        ax.set_ylabel("row (cells)")
        return None, "equal"
    label = crs_label(arr)
    if crs is not None and crs.is_geographic:
        ax.set_xlabel(f"longitude (°)  ·  {label}")
        ax.set_ylabel("latitude (°)")
        mid = np.radians((extent[2] + extent[3]) / 2)
        return extent, float(1.0 / max(np.cos(mid), 1e-6))
    span = max(abs(extent[1] - extent[0]), abs(extent[3] - extent[2]))
    unit, scale = ("km", 1000.0) if span >= 20_000 else ("m", 1.0)
    ax.set_xlabel(f"easting ({unit})  ·  {label}")
    ax.set_ylabel(f"northing ({unit})")
    return [v / scale for v in extent], "equal"


def _index_coords(arr: Any) -> bool:
    """True when the raster has no coordinates of its own (xarray's default 0..n-1)."""
    coords = getattr(arr, "coords", {})
    return all(d not in coords or np.array_equal(np.asarray(coords[d]), np.arange(arr.sizes[d]))
               for d in ("x", "y"))


def _source_name(arr: Any) -> str:
    src = str((getattr(arr, "attrs", {}) or {}).get("source", "")).strip()
    return Path(src.rstrip("/")).name if src and " " not in src else src


def _map_figsize(shape: tuple[int, int], aspect: float | str, extra_width: float,
                 height: float = 5.5) -> tuple[float, float]:
    """A figure size whose map area has the map's shape (so little canvas stays empty)."""
    a = 1.0 if aspect == "equal" else float(aspect)
    ratio = shape[1] / max(shape[0] * a, 1e-9)  # width / height as drawn
    width = float(np.clip((height - 0.9) * ratio, 2.5, 9.0))  # title and x label: 0.9 in
    return (round(width + extra_width + 0.75, 2), height)  # y label and ticks: 0.75 in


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
    figsize: tuple[float, float] | None = None,
    dpi: int = 100,
) -> Path:
    """Forms raster in GRASS colours with a legend of the ten classes, as a PNG.

    The axes carry their units and the CRS (:func:`map_axes`); the title names the
    source file and the grid (rows x cols). ``figsize`` (inches) defaults to one that
    fits the map's shape.

    Examples
    --------
    >>> import numpy as np, xarray as xr, tempfile, pathlib
    >>> forms = xr.DataArray(np.full((20, 30), 6, np.uint8), dims=("y", "x"))
    >>> out = plot_forms(forms, pathlib.Path(tempfile.mkdtemp()) / "f.png", dpi=40)
    >>> out.suffix
    '.png'
    """
    return save(forms_figure(forms, title=title, figsize=figsize, dpi=dpi), out)


def forms_figure(forms: Any, *, title: str | None = None,
                 figsize: tuple[float, float] | None = None, dpi: int = 100):
    """The Figure of :func:`plot_forms` (the map is ``fig.axes[0]``)."""
    from matplotlib.patches import Patch

    data = _values(forms)
    if data.ndim != 2:
        raise InputError(f"forms must be 2-D, got shape {data.shape}")
    probe = figure((1, 1), dpi)
    _, aspect = map_axes(probe.add_subplot(), forms)
    fig = figure(figsize or _map_figsize(data.shape, aspect, 1.9), dpi, layout="constrained")
    ax = fig.add_subplot()
    extent, aspect = map_axes(ax, forms)
    cmap, norm = forms_colormap()
    ax.imshow(data, cmap=cmap, norm=norm, interpolation="nearest", extent=extent,
              aspect=aspect)
    name = _source_name(forms)
    ax.set_title(title or (f"geomorphon forms{' of ' + name if name else ''}\n"
                           f"{data.shape[0]} x {data.shape[1]} cells (rows x cols)"),
                 fontsize=10)
    ax.tick_params(labelsize=8)
    ax.xaxis.label.set_size(9)
    ax.yaxis.label.set_size(9)
    counts = np.bincount(data[(data >= 1) & (data <= 10)].astype(np.int64).ravel(), minlength=11)
    total = max(int(counts[1:].sum()), 1)
    handles = [
        Patch(facecolor=tuple(c / 255 for c in f.rgb), edgecolor="0.4",
              label=f"{f.name} ({100 * counts[f.code] / total:.1f}%)")
        for f in FORMS
    ]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8,
              frameon=False, title="forms (GRASS)", title_fontsize=9)
    return fig


def _fractions(hist: Any) -> pd.Series:
    """Fractions by paper name from a histogram DataFrame, a Series/dict or a forms raster."""
    if isinstance(hist, pd.DataFrame | pd.Series | dict):
        mat, _, _ = fractions_matrix(hist)
        return pd.Series(mat[0], index=list(PAPER_ORDER))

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
    return BY_NAME[paper_name].code


def hillshade_for(ptrm_map: Any, dem: Any, *, max_side: int = 800) -> xr.DataArray:
    """Hillshade (0..1) of ``dem`` on the extent and CRS of ``ptrm_map``.

    ``dem``: a DEM path or DataArray (:func:`ptrmgeo.open_dem`). It is decimated to about
    ``max_side`` cells per side before it is reprojected (GDAL average), so that a large
    mosaic costs a small read; the shading is matplotlib's ``LightSource`` (sun at 315°,
    45° high) with the map grid's cell size in metres.
    """
    from matplotlib.colors import LightSource
    from rasterio.enums import Resampling
    from rasterio.transform import from_bounds

    crs = _crs(ptrm_map)
    extent = _extent(ptrm_map)
    if crs is None or extent is None:
        raise InputError("a hillshade needs a PTRM map with coordinates and a CRS")
    src = dem if isinstance(dem, xr.DataArray) else open_dem(dem)
    step = max(1, int(np.ceil(max(src.sizes["y"], src.sizes["x"]) / (2 * max_side))))
    src = src.isel(y=slice(None, None, step), x=slice(None, None, step))
    if step > 1:
        src = src.rio.write_transform(src.rio.transform(recalc=True))
    w, e, s, n = extent
    aspect = (n - s) / max(e - w, 1e-9)
    nx = max_side if aspect <= 1 else max(2, int(round(max_side / aspect)))
    ny = max(2, int(round(nx * aspect)))
    shade = src.load().rio.reproject(crs, shape=(ny, nx), transform=from_bounds(w, s, e, n, nx, ny),
                                     resampling=Resampling.average, nodata=np.nan)
    z = np.asarray(shade.values, dtype=float)
    if not np.isfinite(z).any():
        raise InputError("the DEM does not cover the PTRM map")
    filled = np.where(np.isfinite(z), z, np.nanmin(z))
    hs = LightSource(azdeg=315, altdeg=45).hillshade(filled, dx=(e - w) / nx, dy=(n - s) / ny)
    return shade.copy(data=np.where(np.isfinite(z), hs, np.nan))


def _bounded(model: str) -> bool:
    """Whether the model's score means 0 = like synthetic, 1 = like real (logistic models)."""
    try:
        return bool(model) and PTRMModel.load(model).link == "logistic"
    except Exception:  # noqa: BLE001 - a model file no longer there: claim nothing
        return False


def plot_ptrm_map(
    ptrm_map: Any,
    out: str | Path,
    *,
    title: str | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    stretch: bool = False,
    hillshade: Any = None,
    figsize: tuple[float, float] | None = None,
    dpi: int = 100,
) -> Path:
    """PTRM map with a colour bar the height of the map (NaN cells blank).

    The colour scale is PTRM's own, 0 (like synthetic terrain) to 1 (like real terrain),
    so that maps compare with each other; ``stretch=True`` spreads it over the map's
    values instead (``vmin``/``vmax`` set either end). Values outside the scale (the
    paper presets are not bounded to 0..1) show in the end colours and the colour bar
    gets arrows. ``hillshade``: a DEM (path or DataArray, see :func:`hillshade_for`)
    whose hillshade is drawn in grey under the PTRM colours, for context.

    Examples
    --------
    >>> import numpy as np, xarray as xr, tempfile, pathlib
    >>> m = xr.DataArray(np.linspace(0.9, 1.0, 12).reshape(3, 4), dims=("y", "x"))
    >>> out = plot_ptrm_map(m, pathlib.Path(tempfile.mkdtemp()) / "m.png", dpi=40)
    >>> out.suffix
    '.png'
    """
    return save(ptrm_map_figure(ptrm_map, title=title, vmin=vmin, vmax=vmax, stretch=stretch,
                                hillshade=hillshade, figsize=figsize, dpi=dpi), out)


def ptrm_map_figure(ptrm_map: Any, *, title: str | None = None, vmin: float | None = None,
                    vmax: float | None = None, stretch: bool = False, hillshade: Any = None,
                    figsize: tuple[float, float] | None = None, dpi: int = 100):
    """The Figure of :func:`plot_ptrm_map` (the map is ``fig.axes[0]``, its colour bar
    ``fig.axes[0].child_axes[0]``)."""
    data = _values(ptrm_map).astype(float)
    if data.ndim != 2:
        raise InputError(f"PTRM map must be 2-D, got shape {data.shape}")
    finite = data[np.isfinite(data)]
    if stretch and finite.size:
        lo, hi = float(finite.min()), float(finite.max())
    else:
        lo, hi = 0.0, 1.0
    lo = lo if vmin is None else float(vmin)
    hi = hi if vmax is None else float(vmax)
    if not hi > lo:
        hi = lo + 1e-6
    below = bool(finite.size and finite.min() < lo)
    above = bool(finite.size and finite.max() > hi)
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max",
              (True, True): "both"}[(below, above)]
    probe = figure((1, 1), dpi)
    _, aspect = map_axes(probe.add_subplot(), ptrm_map)
    fig = figure(figsize or _map_figsize(data.shape, aspect, 1.3), dpi, layout="constrained")
    ax = fig.add_subplot()
    extent, aspect = map_axes(ax, ptrm_map)
    alpha = 1.0
    if hillshade is not None:
        hs = hillshade_for(ptrm_map, hillshade)
        ax.imshow(np.ma.masked_invalid(_values(hs)), cmap="gray", vmin=0, vmax=1,
                  extent=extent, aspect=aspect, interpolation="bilinear")
        alpha = 0.65
    im = ax.imshow(np.ma.masked_invalid(data), cmap="viridis", vmin=lo, vmax=hi,
                   interpolation="nearest", extent=extent, aspect=aspect, alpha=alpha)
    # the colour bar in axes coordinates of the map: exactly its height, whatever its aspect
    cax = ax.inset_axes((1.03, 0.0, 0.045, 1.0))
    attrs = getattr(ptrm_map, "attrs", {}) or {}
    model = str(attrs.get("model", ""))
    bounded = _bounded(model)
    label = ("PTRM (0 = like synthetic, 1 = like real terrain)" if bounded and not stretch
             else "PTRM" + (" (stretched to the map's values)" if stretch else ""))
    cb = fig.colorbar(im, cax=cax, extend=extend)
    cb.solids.set_alpha(1.0)
    cb.set_label(label, fontsize=9)
    cb.ax.tick_params(labelsize=8)
    window = attrs.get("window", "")
    window_cells = attrs.get("window_cells", "")
    if window and window_cells:
        window = f"{window} ({window_cells} cells)"
    what = ", ".join(p for p in (f"model {model}" if model else "",
                                 f"window {window}" if window else "") if p)
    name = _source_name(ptrm_map)
    ax.set_title(title or f"PTRM{' of ' + name if name else ''}\n{what}".rstrip(), fontsize=10)
    ax.tick_params(labelsize=8)
    ax.xaxis.label.set_size(9)
    ax.yaxis.label.set_size(9)
    if below or above:
        log.warning("PTRM map: %s of the values lie outside the colour scale %g..%g (shown "
                    "in its end colours; stretch the scale to see them)",
                    f"{np.mean((finite < lo) | (finite > hi)):.0%}", lo, hi)
    return fig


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
