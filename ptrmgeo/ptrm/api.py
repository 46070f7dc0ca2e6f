"""``ptrm()``: the PTRM score of one DEM (or forms raster), with everything behind it."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.io.dem import open_dem
from ptrmgeo.io.forms import is_forms_file, open_forms
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.adjacency import adj_col, adjacency_shares, pair_counts
from ptrmgeo.ptrm.edges import forms_with_edges
from ptrmgeo.ptrm.histogram import form_counts, histogram_from_counts
from ptrmgeo.ptrm.model import DEFAULT_MODEL, PTRMModel, feat_col, frac_col
from ptrmgeo.ptrm.prepare import ScaleWarning, cell_scale_note, extent_note, mask_sea, prepare_dem
from ptrmgeo.ptrm.terrain import col, dem_terrain_features

log = logging.getLogger(__name__)

#: geomorphon keyword arguments ptrm() passes on
GEOMORPHON_KEYS = GeomorphonParams.names()


@dataclass
class PTRMResult:
    """Score of one DEM: PTRM, the 10 fractions and features, and how they were made."""

    score: float
    fractions: pd.Series  #: coverage fraction per class (paper names, paper order)
    counts: pd.Series  #: valid cells per class
    features: pd.Series  #: normalized G per feature class (``G_<class>``)
    model: str
    parameters: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  #: scale warnings and the like
    #: models with stacked geomorphon settings: fractions per setting label (e.g. "search10")
    stack_fractions: dict[str, pd.Series] = field(default_factory=dict)
    #: adjacency share per class (paper order) at the model's arrangement settings, by
    #: setting label ("" = primary): the share of adjacent valid cell pairs whose two cells
    #: are that class
    adjacency: dict[str, pd.Series] = field(default_factory=dict)
    #: height-based terrain features (``tf_<name>``) of models that use them
    terrain: pd.Series = field(default_factory=lambda: pd.Series(dtype=float))
    #: open-set models: how typical of real terrain the DEM is, in (0, 1]
    #: (:mod:`ptrmgeo.ptrm.typicality`); None for other models
    typicality: float | None = None
    #: the primary geomorphon setting the forms were computed at (None for forms input)
    geomorphon: GeomorphonParams | None = None

    def all_fractions(self) -> pd.Series:
        """Fractions of every setting: ``<class>`` then ``<class>@<label>`` (stacked models)."""
        parts = [self.fractions] + [f.rename(lambda n, lab=lab: f"{n}@{lab}")
                                    for lab, f in self.stack_fractions.items()]
        return pd.concat(parts).rename("fraction")

    def model_inputs(self) -> pd.Series:
        """Everything a model scores: :meth:`all_fractions`, then the adjacency shares
        ``adj_<class>[@<label>]`` of the model's arrangement settings (what
        :meth:`PTRMModel.score` and :func:`ptrmgeo.realism.diagnose.diagnose` take)."""
        adj = [a.rename(lambda n, lab=lab: adj_col(n) + (f"@{lab}" if lab else ""))
               for lab, a in self.adjacency.items()]
        return pd.concat([self.all_fractions(), *adj, self.terrain]).rename("input")

    def to_row(self) -> dict[str, Any]:
        """Flat dict for a results table (``frac_<class>``, ``G_<class>``, ``ptrm``, ...)."""
        row: dict[str, Any] = {frac_col(n): float(self.fractions[n]) for n in PAPER_ORDER}
        for n in PAPER_ORDER:
            key = feat_col(n)
            row[key] = float(self.features[key]) if key in self.features.index else np.nan
        row["ptrm"] = self.score
        row["typicality"] = np.nan if self.typicality is None else float(self.typicality)
        row.update({k: float(v) for k, v in self.terrain.items()})
        row["model"] = self.model
        row.update({k: v for k, v in self.parameters.items() if not isinstance(v, dict)})
        row["notes"] = " | ".join(self.notes)
        return row

    def __repr__(self) -> str:
        n_valid = self.parameters.get("n_valid")
        return f"PTRMResult(score={self.score:.4f}, model={self.model!r}, n_valid={n_valid})"


def _is_forms(arr: xr.DataArray) -> bool:
    return np.issubdtype(arr.dtype, np.integer)


def _open(dem_or_forms: Any) -> xr.DataArray:
    if isinstance(dem_or_forms, xr.DataArray):
        return dem_or_forms
    if isinstance(dem_or_forms, str | Path):
        if is_forms_file(dem_or_forms):
            return open_forms(dem_or_forms)

        return open_dem(str(dem_or_forms))
    raise InputError(
        f"ptrm() needs a DEM or forms DataArray or a DEM path, got {type(dem_or_forms).__name__}"
    )


_WARNED: set[tuple] = set()


def geomorphon_params(model: PTRMModel,
                      geomorphon: GeomorphonParams | Mapping[str, Any] | None = None,
                      **overrides: Any) -> GeomorphonParams:
    """The primary geomorphon setting to run ``model`` at; a difference from the one it is
    calibrated at is logged (once per model and setting).

    ``geomorphon``: a :class:`~ptrmgeo.params.GeomorphonParams` (the setting itself), a
    mapping of some of the names (overrides of the model's), or None (the model's);
    keyword ``overrides`` not None go on top.

    Examples
    --------
    >>> m = PTRMModel.load("paper-eq1")
    >>> geomorphon_params(m) == m.geomorphon
    True
    >>> geomorphon_params(m, {"search": 10}) == geomorphon_params(m, search=10)
    True
    """
    if isinstance(geomorphon, GeomorphonParams):
        params = GeomorphonParams.of(geomorphon, **overrides)
    else:
        given = {k: v for k, v in {**(geomorphon or {}), **overrides}.items() if v is not None}
        params = GeomorphonParams.of(model.geomorphon, **given)
    changed = params.changes(model.geomorphon)
    key = (model.name, tuple(sorted(changed.items())))
    if changed and key not in _WARNED:  # once per model and setting, not once per DEM
        _WARNED.add(key)
        log.warning(
            "geomorphon parameters %s differ from those model %r is calibrated at (%s)",
            changed, model.name, {k: model.geomorphon[k] for k in changed},
        )
    return params


def compute_forms(dem: xr.DataArray, params: GeomorphonParams, *,
                  edges: str = "grass") -> xr.DataArray:
    """Forms of a (prepared) DEM with :func:`ptrmgeo.geomorphons`; ``edges="pad"``
    classifies the outer ring too (:func:`ptrmgeo.ptrm.edges.forms_with_edges`)."""
    return forms_with_edges(dem, params, edges=edges)


def ptrm(
    dem_or_forms: xr.DataArray | str | Path,
    *,
    model: PTRMModel | str = DEFAULT_MODEL,
    resample: bool = True,
    target_res: float | None = None,
    sea_level: float | None = None,
    keep_sea: bool = False,
    edges: str = "grass",
    geomorphon: GeomorphonParams | Mapping[str, Any] | None = None,
    **geomorphon_overrides: Any,
) -> PTRMResult:
    """PTRM of one DEM or forms raster.

    ``dem_or_forms``: a float DEM DataArray (or a DEM path), or an integer forms raster
    (codes 1..10, 0 = NULL; used as is; a path to a uint8 GeoTIFF is read as forms).
    A DEM is resampled to ``target_res`` metres (default: the model's calibrated
    resolution) with :func:`prepare_dem` unless ``resample=False``.  Sea is masked
    first by default (a large flat region at exactly 0 m touching the edge, see
    :func:`ptrmgeo.ptrm.sea.sea_mask`; its share is ``parameters["sea_fraction"]`` and
    a note says so); ``sea_level=z`` masks the large edge regions at or below z instead,
    ``keep_sea=True`` masks nothing.  Forms are computed at the model's geomorphon
    parameters, or at ``geomorphon`` (a :class:`~ptrmgeo.params.GeomorphonParams`, or a
    mapping of names overriding the model's); keyword arguments (``search``, ``skip``,
    ``flat``, ``dist``, ...) override them (a difference from the model's is logged, see
    :func:`geomorphon_params`).  ``edges="pad"`` pads the DEM with nodata
    before classifying, so the outer ring of cells is counted too (rgeomorphon's
    convention; with ``model="paper-eq1-raw"`` its PTRM); the default ``"grass"`` keeps
    r.geomorphon's NULL frame (:mod:`ptrmgeo.ptrm.edges`).

    Raises :class:`ptrmgeo.errors.OutOfScaleError` for a DEM whose cells are more than
    1.5x coarser than the model's resolution, or one (or its valid part) smaller than
    the model's smallest calibrated window (:attr:`PTRMModel.min_side` cells a side).

    Examples
    --------
    The default model (the validated realism model) on a synthetic noise terrain:

    >>> from ptrmgeo.synth.api import synth
    >>> r = ptrm(synth("SP", size=128, cell=200, seed=0))
    >>> 0.0 <= r.score <= 1.0, r.model
    (True, 'realism-v3')

    A bundled 3" SRTM DEM with the paper's equation 1, prepared to the model's 200 m cells
    (it is smaller than the calibrated extent, which the result's notes say):

    >>> import ptrmgeo
    >>> res = ptrmgeo.ptrm("catalogs/dems/srtm3_jacksboro_fault_tennessee.tif",
    ...                    model="paper-eq1")
    >>> res.model, res.parameters["search"], res.parameters["n_valid"], len(res.notes)
    ('paper-eq1', 3, 23393, 1)
    >>> round(float(res.fractions["slope"]), 3), round(float(res.fractions.sum()), 9)
    (0.27, 1.0)
    >>> res.score == ptrmgeo.PTRMModel.load("paper-eq1").score(res.fractions)
    True
    """
    mdl = PTRMModel.load(model)
    arr = _open(dem_or_forms)
    source = str(arr.attrs.get("source", getattr(dem_or_forms, "name", None) or "array"))
    notes: list[str] = []
    params: dict[str, Any] = {"source": source}
    gparams: GeomorphonParams | None = None
    terrain = pd.Series(dtype=float)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScaleWarning)
        if _is_forms(arr):
            if mdl.stack or mdl.terrain:
                raise ParameterError(
                    f"{source}: model {mdl.name!r} stacks geomorphons at several settings "
                    f"({', '.join(mdl.labels[1:])}); give it the DEM, not a forms raster, or "
                    "name a single-setting model (e.g. paper-eq1) for forms")
            if sea_level is not None or keep_sea:
                raise ParameterError("sea_level/keep_sea apply to DEMs; forms rasters have "
                                     "no heights")
            if edges != "grass":
                raise ParameterError(f"{source}: edges={edges!r} applies to DEMs; a forms "
                                     "raster's edges are already decided")
            forms = arr
            params["input"] = "forms"
            _check_forms_scale(forms, mdl, source)
        else:
            res = float(target_res if target_res is not None else mdl.resolution)
            dem = arr
            if resample:
                dem = prepare_dem(arr, target_res=res, sea_level=sea_level, keep_sea=keep_sea,
                                  min_cells=mdl.min_side)
                params["prepare"] = dem.attrs.get("ptrm_prepare", "")
            else:
                dem = arr if keep_sea else mask_sea(
                    arr, 0.0 if sea_level is None else sea_level, auto=sea_level is None)
                _check_forms_scale(dem, mdl, source)
            sea_share = float(dem.attrs.get("sea_fraction", 0.0))
            if sea_share > 0:
                notes.append(f"sea masked: {sea_share:.1%} of the DEM "
                             f"({'--keep-sea' if sea_level is None else '--sea-level'} "
                             "changes this)")
            gparams = geomorphon_params(mdl, geomorphon, **geomorphon_overrides)
            primary, *others = mdl.settings_at(gparams)
            forms = compute_forms(dem, primary, edges=edges)
            stacked = {lab: compute_forms(dem, o, edges=edges)
                       for lab, o in zip(mdl.labels[1:], others, strict=True)}
            terrain = _terrain(dem, mdl, res, source)
            params.update({"input": "dem", **gparams.to_dict()})
            if edges != "grass":
                params["edges"] = edges
                notes.append("DEM padded with nodata: the outer ring of cells is classified "
                             "(rgeomorphon's edge convention, not r.geomorphon's)")
            params["target_res"] = res if resample else np.nan
            params["sea_level"] = np.nan if sea_level is None else float(sea_level)
            params["sea_fraction"] = sea_share
    for w in caught:
        if issubclass(w.category, ScaleWarning):
            notes.append(str(w.message))
            log.warning("%s", w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    rasters = {"": forms, **(stacked if mdl.stack else {})}
    counts, pairs = _measure(rasters, {mdl.labels[i] for i in mdl.arrangement})
    hist = histogram_from_counts(counts[""])
    n_valid = int(hist.attrs["n_valid"])
    if n_valid == 0:
        raise InputError(f"{source}: no valid geomorphon cells (all NULL)")
    need = 0.5 * mdl.min_side**2
    if n_valid < need:
        raise OutOfScaleError(
            f"{source}: only {n_valid} valid cells (model {mdl.name!r} is calibrated on "
            f"windows of at least {mdl.min_side} x {mdl.min_side} cells, half of them valid: "
            f"{need:.0f})")
    fractions = hist["fraction"].astype(float)
    stack_fractions: dict[str, pd.Series] = {}
    for lab in mdl.labels[1:]:
        shist = histogram_from_counts(counts[lab])
        if int(shist.attrs["n_valid"]) == 0:
            raise InputError(f"{source}: no valid geomorphon cells at setting {lab}")
        stack_fractions[lab] = shist["fraction"].astype(float).rename("fraction")
    adjacency = {lab: pd.Series(adjacency_shares(p), index=list(PAPER_ORDER), name="adjacency")
                 for lab, p in pairs.items()}
    result = PTRMResult(score=np.nan, fractions=fractions.rename("fraction"),
                        counts=hist["count"].rename("count"), features=pd.Series(dtype=float),
                        model=mdl.name, parameters=params, notes=notes,
                        stack_fractions=stack_fractions, adjacency=adjacency,
                        terrain=terrain, geomorphon=gparams)
    inputs = mdl.fractions_matrix(result.model_inputs())[0][0]  # in the model's order, once
    if mdl.arrangement and not np.isfinite(inputs).all():
        raise OutOfScaleError(f"{source}: no two adjacent valid cells; model {mdl.name!r} "
                              "scores the arrangement of the forms")
    result.features = mdl.features(inputs)
    result.score = float(mdl.score(inputs))
    if mdl.open_set:
        result.typicality = float(mdl.typicality(inputs))
        notes.extend(typicality_notes(result.score, result.typicality))
    params.update(
        {
            "rows": int(forms.shape[0]),
            "cols": int(forms.shape[1]),
            "n_valid": n_valid,
            "valid_fraction": n_valid / float(forms.size),
        }
    )
    return result


def _terrain(dem: xr.DataArray, mdl: PTRMModel, cell: float, source: str) -> pd.Series:
    """The model's terrain features of a prepared DEM (empty for models without)."""
    if not mdl.terrain:
        return pd.Series(dtype=float)

    tf = dem_terrain_features(np.asarray(dem.values, dtype=np.float64), float(cell),
                              sample=mdl.sample, source=source)
    return pd.Series({col(k): tf[k] for k in mdl.terrain}, dtype=float)


#: typicality below this: the DEM lies outside what the model knows
ATYPICAL = 0.01
#: a typical DEM (typicality at least this) scored below :data:`CONFIDENT_FAKE`
TYPICAL = 0.1
CONFIDENT_FAKE = 0.05


def typicality_notes(score: float, typicality: float) -> list[str]:
    """What a score table's ``notes`` say about an open-set model's typicality."""
    if typicality < ATYPICAL:
        return [f"outside what the model knows: typicality {typicality:.2g} (fewer than "
                f"{ATYPICAL:.0%} of real training regions lie as far from the others); the "
                "score is low because the terrain is unlike every real window"]
    if typicality >= TYPICAL and score < CONFIDENT_FAKE:
        return [f"typical of real terrain (typicality {typicality:.2f}) yet scored fake: "
                "the discriminator's evidence, not novelty; see 'ptrmgeo diagnose'"]
    return []


def _measure(rasters: dict[str, Any], pairs_of: set[str]
             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Class counts of every setting's forms and pair counts of the settings in
    ``pairs_of``, by setting label; lazy (dask) forms are computed once for both."""
    counts = {lab: form_counts(f) for lab, f in rasters.items()}
    pairs = {lab: pair_counts(f) for lab, f in rasters.items() if lab in pairs_of}
    if any(hasattr(v, "dask") for v in (*counts.values(), *pairs.values())):
        import dask

        counts, pairs = dask.compute(counts, pairs)
    return counts, pairs


def _check_forms_scale(arr: xr.DataArray, model: PTRMModel, source: str) -> None:
    res, note = cell_scale_note(arr, model)
    if res is None:
        return
    if note:
        warnings.warn(f"{source}: {note} (not resampled)", ScaleWarning, stacklevel=3)
    note = extent_note(int(arr.shape[1]), int(arr.shape[0]), res)
    if note:
        warnings.warn(f"{source}: {note}", ScaleWarning, stacklevel=3)
