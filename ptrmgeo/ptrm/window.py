"""Sliding-window PTRM maps: the one window-map path for every model.

:func:`ptrm_map` takes a forms raster (single-setting models) or a DEM on the model's
grid (any model: linear presets, logistic, models stacking several geomorphon settings,
whose forms are computed here, one raster per setting, lazily for dask input).

The output grid has one cell per ``step x step`` block of input cells (a coarse
grid that tiles the input, same CRS, transform scaled by the step).  The value of
an output cell is the PTRM of the ``window x window`` input cells centred on its
block (to half a cell when ``window - step`` is odd); cells outside the raster
count as NULL.  Windows whose valid (non-NULL) share of the window area is below
``min_valid`` are NaN.

Models with ``arrangement`` features also get each window's adjacent same-class pair
counts (:func:`window_pair_counts`, the pairs inside the window as
:func:`ptrmgeo.ptrm.adjacency.pair_counts` counts them).

Cost does not depend on the window size (integral images, see
:mod:`ptrmgeo.ptrm.integral`).  Dask input stays lazy: the forms are rechunked to
multiples of the step, given a halo of ``ceil((window - step) / 2)`` cells and
reduced block by block, which gives exactly the numpy result for any chunking.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np
import rioxarray  # noqa: F401 - registers the .rio accessor
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER_CODES
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.adjacency import N_PAIR_LAYERS, adjacency_shares
from ptrmgeo.ptrm.api import compute_forms, geomorphon_params
from ptrmgeo.ptrm.defaults import DEFAULT_MAP_MODEL
from ptrmgeo.ptrm.integral import N_FORMS, lattice, window_counts
from ptrmgeo.ptrm.lattice import Lattice, parse_length, to_cells
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.ptrm.prepare import ScaleWarning, cell_scale_note

__all__ = ["Lattice", "check_mappable", "parse_length", "ptrm_map", "to_cells",
           "window_class_counts", "window_pair_counts", "window_scores"]

log = logging.getLogger(__name__)

def _block_counts(
    block: np.ndarray,
    *,
    window: tuple[int, int],
    step: tuple[int, int],
    depth: tuple[int, int],
    starts: tuple[np.ndarray, np.ndarray],
    n_out: tuple[int, int],
    kernel: Any,
    block_info: dict | None = None,
) -> np.ndarray:
    out_chunks = block_info[None]["chunk-shape"]
    if not block.any():  # all NULL (sea, void, outside the data): no window has a cell
        return np.zeros(out_chunks, dtype=np.int32)
    loc = block_info[None]["chunk-location"]
    ky0 = int(starts[0][loc[1]]) // step[0]
    kx0 = int(starts[1][loc[2]]) // step[1]
    origin = (int(starts[0][loc[1]]) - depth[0], int(starts[1][loc[2]]) - depth[1])
    return kernel(
        block, window=window, step=step, k0=(ky0, kx0), n_out=out_chunks[1:], origin=origin
    )


def _window_layers(forms: xr.DataArray, window: int | str | None, step: int | str | None,
                   lat: Lattice | None, *, kernel: Any, layers: int, dim: str,
                   labels: np.ndarray, name: str) -> xr.DataArray:
    """Per-window sums of ``kernel``'s layers on the step grid (lazy for dask forms)."""
    if forms.ndim != 2 or tuple(forms.dims) != ("y", "x"):
        raise InputError(f"forms must be a 2-D (y, x) DataArray, got dims {forms.dims}")
    if not np.issubdtype(forms.dtype, np.integer):
        raise InputError(f"forms must be an integer raster (0 = NULL), got dtype {forms.dtype}")
    if lat is None:
        if window is None or step is None:
            raise ParameterError("give window and step, or a lattice")
        lat = Lattice.resolve(window, step, like=forms)
    win, stp = lat.window, lat.step
    n_out = lat.out_shape(forms.shape)
    data = forms.data
    if hasattr(data, "dask"):
        counts = _dask_counts(data, win, stp, n_out, kernel, layers)
    else:
        counts = kernel(np.asarray(data), window=win, step=stp)
    coords = _step_coords(forms, stp, n_out)
    out = xr.DataArray(
        counts,
        dims=(dim, "y", "x"),
        coords={dim: labels, **coords},
        name=name,
        attrs=lat.attrs(),
    )
    return _georef(out, forms, stp)


def window_class_counts(
    forms: xr.DataArray,
    *,
    window: int | str | None = None,
    step: int | str | None = None,
    lattice: Lattice | None = None,
) -> xr.DataArray:
    """Counts of the ten forms per window: int32 DataArray (form, y, x) on the step grid.

    ``form`` holds GRASS codes 1..10.  Lazy when ``forms`` is dask-backed.  The windows:
    ``window`` and ``step`` (cells or metres), or a :class:`~ptrmgeo.ptrm.lattice.Lattice`
    already resolved on the grid of ``forms``.
    """
    return _window_layers(forms, window, step, lattice, kernel=window_counts, layers=N_FORMS,
                          dim="form", labels=np.arange(1, N_FORMS + 1), name="counts")


def window_pair_counts(
    forms: xr.DataArray,
    *,
    window: int | str | None = None,
    step: int | str | None = None,
    lattice: Lattice | None = None,
) -> xr.DataArray:
    """Adjacent-pair counts per window: int32 DataArray (pair, y, x) on the step grid.

    ``pair`` 1..10: pairs (a cell and its right or lower neighbour, both in the window and
    valid) whose two cells are that GRASS code; ``pair`` 0 (last): every valid pair.
    Lazy when ``forms`` is dask-backed; equal to
    :func:`ptrmgeo.ptrm.adjacency.pair_counts` of each window's cells.  The windows as
    :func:`window_class_counts`.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> forms = xr.DataArray(np.full((8, 8), 6, dtype="u1"), dims=("y", "x"))
    >>> p = window_pair_counts(forms, window=4, step=4)
    >>> int(p.sel(pair=6)[0, 0]), int(p.sel(pair=0)[0, 0])  # 2 * 4 * 3 pairs, all slope
    (24, 24)
    """
    return _window_layers(forms, window, step, lattice,
                          kernel=partial(window_counts, what="pairs"),
                          layers=N_PAIR_LAYERS,
                          dim="pair", labels=np.r_[np.arange(1, N_FORMS + 1), 0],
                          name="pair_counts")


def _dask_counts(data: Any, win: tuple[int, int], stp: tuple[int, int], n_out: tuple[int, int],
                 kernel: Any = window_counts, layers: int = N_FORMS):
    import dask.array as da

    # halo: the windows' reach beyond a chunk, rounded up to the lattice of window edges
    # (so each padded block keeps the coarse histogram of ptrmgeo.ptrm.integral)
    want = []
    for w, s in zip(win, stp, strict=True):
        g = lattice(s, w)
        want.append(-(-max(0, math.ceil((w - s) / 2)) // g) * g)
    chunks = []
    depth_l = []
    for axis in range(2):
        size, s, d = data.shape[axis], stp[axis], want[axis]
        target = max(np.median(data.chunks[axis]), d, 1)
        m = max(1, int(round(target / s)))
        if m * s < d:
            m = -(-d // s)
        c = [m * s] * (size // (m * s))
        if size % (m * s):
            c.append(size % (m * s))
        if len(c) > 1 and c[-1] < d:  # fold a too-short edge chunk into its neighbour
            last = c.pop()
            c[-1] += last
        chunks.append(tuple(c))
        depth_l.append(d if len(c) > 1 else 0)  # one chunk: no neighbours, edges are NULL
    depth = (depth_l[0], depth_l[1])
    data = data.rechunk(tuple(chunks))
    starts = tuple(np.cumsum((0,) + c[:-1]) for c in chunks)
    out_chunks = tuple(tuple(-(-c // s) for c in ch) for ch, s in zip(chunks, stp, strict=True))
    padded = da.overlap.overlap(
        data, depth={0: depth[0], 1: depth[1]}, boundary={0: 0, 1: 0}, allow_rechunk=False
    )
    return da.map_blocks(
        _block_counts,
        padded,
        window=win,
        step=stp,
        depth=depth,
        starts=starts,
        n_out=n_out,
        kernel=kernel,
        dtype=np.int32,
        chunks=((layers,), *out_chunks),
        new_axis=0,
        meta=np.empty((0, 0, 0), dtype=np.int32),
    )


def _step_coords(forms: xr.DataArray, stp: tuple[int, int], n_out: tuple[int, int]) -> dict:
    coords = {}
    for axis, dim in enumerate(("y", "x")):
        c = np.asarray(forms[dim].values, dtype=np.float64)
        d = (c[1] - c[0]) if c.size > 1 else 1.0
        edge0 = c[0] - d / 2
        k = np.arange(n_out[axis])
        coords[dim] = edge0 + (k * stp[axis] + stp[axis] / 2) * d
    return coords


def _georef(out: xr.DataArray, forms: xr.DataArray, stp: tuple[int, int]) -> xr.DataArray:
    crs = forms.rio.crs if hasattr(forms, "rio") else None
    if crs is not None:
        out = out.rio.write_crs(crs)
    try:
        t = forms.rio.transform()
        from affine import Affine

        out = out.rio.write_transform(Affine(t.a * stp[1], t.b, t.c, t.d, t.e * stp[0], t.f))
    except Exception:  # noqa: BLE001 - grids without a usable transform keep their coords only
        pass
    return out


def _score_block(*counts: np.ndarray, model: PTRMModel, min_valid: float, area: int
                 ) -> np.ndarray:
    """PTRM of each window from the class counts of every setting (primary first), then
    the pair counts of every arrangement setting."""
    n_set = 1 + len(model.stack)
    ok = None
    inputs = []
    for c in counts[:n_set]:
        c = np.asarray(c, dtype=np.float64)
        n = c.sum(axis=0)
        good = (n >= min_valid * area) & (n > 0)
        ok = good if ok is None else ok & good
        with np.errstate(invalid="ignore", divide="ignore"):
            inputs.append(np.moveaxis((c / n)[[k - 1 for k in PAPER_ORDER_CODES]], 0, -1))
    for p in counts[n_set:]:
        p = np.moveaxis(np.asarray(p, dtype=np.float64), 0, -1)
        ok = ok & (p[..., -1] > 0)
        inputs.append(adjacency_shares(p))
    score = np.full(ok.shape, np.nan, dtype=np.float32)
    if ok.any():  # windows of sea or void only are skipped
        score[ok] = model.score_array(np.concatenate(inputs, axis=-1)[ok])
    return score


def window_scores(counts: list[xr.DataArray], model: PTRMModel, *,
                  min_valid: float = 0.5, pairs: list[xr.DataArray] = ()) -> xr.DataArray:
    """PTRM per window from :func:`window_class_counts` of each of ``model``'s settings
    (primary first; one array for a single-setting model) and, for a model with
    ``arrangement``, :func:`window_pair_counts` of each arrangement setting: float32 on
    the step grid, NaN where a setting has less than ``min_valid`` of the window valid."""
    if len(counts) != 1 + len(model.stack):
        raise ParameterError(f"model {model.name!r} needs the window counts of "
                             f"{1 + len(model.stack)} geomorphon setting(s), got {len(counts)}")
    if len(pairs) != len(model.arrangement):
        raise ParameterError(f"model {model.name!r} needs the window pair counts of "
                             f"{len(model.arrangement)} setting(s), got {len(pairs)}")
    kwargs = {"model": model, "min_valid": float(min_valid),
              "area": Lattice.from_attrs(counts[0].attrs).area}
    datas = [c.data for c in [*counts, *pairs]]
    if any(hasattr(d, "dask") for d in datas):
        import dask.array as da

        score = da.map_blocks(_score_block, *[da.asarray(d) for d in datas], drop_axis=0,
                              dtype=np.float32, meta=np.empty((0, 0), dtype=np.float32),
                              **kwargs)
    else:
        score = _score_block(*datas, **kwargs)
    first = counts[0]
    out = xr.DataArray(score, dims=("y", "x"), coords={"y": first.y.values, "x": first.x.values},
                       name="ptrm", attrs={**first.attrs})
    return out


def _warn_scale(forms: xr.DataArray, model: PTRMModel) -> None:
    import warnings

    _, note = cell_scale_note(forms, model)
    if note:
        msg = f"{forms.attrs.get('source', 'forms')}: {note}"
        log.warning("%s", msg)
        warnings.warn(msg, ScaleWarning, stacklevel=3)


def check_mappable(model: PTRMModel) -> None:
    """Raise :class:`ParameterError` for a model a sliding-window map cannot evaluate."""
    if model.terrain:
        raise ParameterError(
            f"model {model.name!r} scores height-based terrain features "
            f"({', '.join(model.terrain)}), which need every window's heights and are not "
            f"additive over cells: maps use {DEFAULT_MAP_MODEL!r} (the map default) or "
            "another model without them; score DEMs one by one with 'ptrmgeo score'")


def _warn_window(src: str, lat: Lattice, model: PTRMModel) -> None:
    """A ScaleWarning (and a log warning) for windows under the model's valid size."""
    import warnings

    window, win = lat.window_length, lat.window
    side = model.min_side
    if min(win) >= side:
        return
    msg = (f"{src}: the window ({window}: {win[0]} x {win[1]} cells, rows x cols) is smaller "
           f"than model {model.name!r} is valid for ({side} x {side} cells, "
           f"{side * model.resolution / 1000:g} km at {model.resolution:g} m, the smallest it "
           f"was calibrated on; 'ptrmgeo score' calls such DEMs out_of_scale): its values are "
           f"unvalidated; use --window {side * model.resolution / 1000:g}km or more")
    log.warning("%s", msg)
    warnings.warn(msg, ScaleWarning, stacklevel=3)


def ptrm_map(
    dem_or_forms: xr.DataArray,
    *,
    window: int | str = "100km",
    step: int | str = "10km",
    model: PTRMModel | str = DEFAULT_MAP_MODEL,
    min_valid: float = 0.5,
    geomorphon: GeomorphonParams | Mapping[str, Any] | None = None,
    lattice: Lattice | None = None,
) -> xr.DataArray:
    """Sliding-window PTRM on the step grid (float32, NaN where too little is valid).

    Parameters
    ----------
    dem_or_forms
        A forms raster (integer codes 1..10, 0 = NULL) for a single-setting model, or a
        DEM (float, NaN = nodata) already on the model's grid (see
        :func:`ptrmgeo.ptrm.prepare.prepare_dem`, or :func:`ptrmgeo.pipeline.maps.map_dem`
        for whole mosaics): forms are then computed at each of the model's settings.
        Dask input stays lazy.
    window, step
        Cells (``25``) or metres (``"5000m"``, ``"100km"``), resolved on the grid of
        ``dem_or_forms`` (:class:`~ptrmgeo.ptrm.lattice.Lattice`).
    model
        A :class:`PTRMModel` or its name (default
        :data:`ptrmgeo.ptrm.defaults.DEFAULT_MAP_MODEL`); models with height-based terrain
        features (realism-v3) are refused: they are not additive over cells.
    min_valid
        Least share of the window area (0..1) that must be valid cells (every setting).
    geomorphon
        DEM input: the primary setting (a :class:`~ptrmgeo.params.GeomorphonParams`, or a
        mapping of names overriding the model's; default the model's own), see
        :func:`ptrmgeo.ptrm.api.geomorphon_params`.
    lattice
        The windows already resolved on the grid of ``dem_or_forms`` (instead of
        ``window`` and ``step``).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> forms = xr.DataArray(np.random.default_rng(0).integers(1, 11, (60, 60)).astype("u1"),
    ...                      dims=("y", "x"))
    >>> ptrm_map(forms, window=20, step=10, model="paper-eq1").shape
    (6, 6)
    """
    if not 0.0 <= float(min_valid) <= 1.0:
        raise ParameterError(f"min_valid must be within 0..1, got {min_valid!r}")
    mdl = PTRMModel.load(model)
    src = dem_or_forms.attrs.get("source", "raster")
    check_mappable(mdl)

    if np.issubdtype(dem_or_forms.dtype, np.integer):
        if mdl.stack:
            raise ParameterError(f"{src}: model {mdl.name!r} stacks geomorphons at several "
                                 "settings; give it the DEM, not a forms raster")
        if geomorphon is not None and geomorphon_params(mdl, geomorphon) != mdl.geomorphon:
            raise ParameterError(f"{src}: geomorphon parameters apply to a DEM, not to forms")
        rasters = [dem_or_forms]
    else:
        rasters = [compute_forms(dem_or_forms, p)
                   for p in mdl.settings_at(geomorphon_params(mdl, geomorphon))]
    _warn_scale(rasters[0], mdl)
    lat = lattice if lattice is not None else Lattice.resolve(window, step, like=rasters[0])
    win = lat.window
    ny, nx = rasters[0].shape
    if win[0] > ny and win[1] > nx:
        raise ParameterError(
            f"{src}: the window ({lat.window_length}: {win[0]} x {win[1]} cells, rows x "
            f"cols) is larger than the extent ({ny} x {nx} cells); every window would be the "
            "whole raster: use a smaller --window, or 'ptrmgeo score' for one value")
    _warn_window(src, lat, mdl)
    counts = [window_class_counts(f, lattice=lat) for f in rasters]
    pairs = [window_pair_counts(rasters[i], lattice=lat) for i in mdl.arrangement]
    out = window_scores(counts, mdl, min_valid=min_valid, pairs=pairs)
    out.attrs.update({
        "long_name": "Perceived Terrain Realism Metric (sliding window)",
        "model": mdl.name,
        "min_valid": float(min_valid),
    })
    if mdl.stack:
        out.attrs["settings"] = ", ".join(mdl.labels[1:])
    out = _georef(out, rasters[0], lat.step)
    return out.rio.write_nodata(np.nan, encoded=False)
