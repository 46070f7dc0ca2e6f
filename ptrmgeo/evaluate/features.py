"""What ``evaluate`` knows about one DEM: realism, typicality, diagnosis, physical measures
and the feature vector that set distances and nearest real terrain are computed on.

The feature vector has two blocks: the realism model's own features (its standardized
geomorphon log-ratios and clumping, :meth:`PTRMModel.features_array`, columns ``f:<name>``)
and the physical measures of :data:`DISTANCE_MEASURES` (columns ``m:<name>``; the 5-km
relief as log10).  Distances standardize every column by the real reference (mean, sd) and
weight each block by 1/sqrt(its columns), so the two blocks count equally.
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo import measures
from ptrmgeo.ptrm.api import ptrm
from ptrmgeo.ptrm.model import DEFAULT_MODEL, PTRMModel
from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem
from ptrmgeo.realism.diagnose import diagnose

log = logging.getLogger(__name__)

#: physical measures (ptrmgeo.measures) that enter the feature vector
DISTANCE_MEASURES: tuple[str, ...] = (
    "valley_share", "closed_depression_share", "concavity", "drainage_density",
    "slope_at_matched_relief", "hypsometric_integral", "spectral_slope", "relief_5km",
)
FEATURE_PREFIX = "f:"
MEASURE_PREFIX = "m:"


def describe(dem: xr.DataArray, *, model: Any = None) -> dict[str, Any]:
    """One row: ``realism``, ``typicality``, ``diagnosis``, ``n_valid``, ``sea_fraction``,
    ``notes``, the measures of :mod:`ptrmgeo.measures` (with ``measure_reasons``), the
    vector columns ``f:*`` / ``m:*``.

    Raises what :func:`ptrmgeo.ptrm` raises (OutOfScaleError, InputError) for a DEM that
    cannot be scored; :func:`ptrmgeo.evaluate.api.evaluate` records those as the row's
    status and reason.
    """
    mdl = PTRMModel.load(model) if model is not None else PTRMModel.load(_default_model())
    z = np.asarray(dem.values, dtype=np.float64)
    finite = z[np.isfinite(z)]
    if finite.size and float(finite.max() - finite.min()) <= 0.0:
        raise ConstantInput(f"{dem.attrs.get('source', 'DEM')}: constant height map "
                            f"({float(finite[0]):g} m everywhere): no relief to judge")
    res = ptrm(dem, model=mdl)
    typicality = getattr(res, "typicality", None)
    try:
        diag = diagnose(res.model_inputs(), mdl).attrs["text"]
    except Exception as exc:  # noqa: BLE001 - a model without a real reference
        log.debug("no diagnosis: %s", exc)
        diag = ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        prepared = prepare_dem(dem, target_res=mdl.resolution, min_cells=mdl.min_side)
    tm = measures.terrain_measures(prepared)
    mat, _, _ = mdl.fractions_matrix(res.model_inputs())
    feats = mdl.features_array(mat)[0]
    row: dict[str, Any] = {
        "realism": float(res.score),
        "typicality": None if typicality is None else float(typicality),
        "model": mdl.name, "diagnosis": diag,
        "n_valid": int(res.parameters.get("n_valid", 0)),
        "sea_fraction": float(res.parameters.get("sea_fraction", 0.0)),
        "rows_200m": int(prepared.shape[0]), "cols_200m": int(prepared.shape[1]),
        "notes": " | ".join(res.notes),
        **tm.values, "measure_reasons": tm.to_row()["reasons"],
    }
    for name, v in zip(mdl.feature_names, feats, strict=True):
        row[FEATURE_PREFIX + name] = float(v)
    for name in DISTANCE_MEASURES:
        v = tm.values[name]
        row[MEASURE_PREFIX + name] = math.log10(v) if name == "relief_5km" and v > 0 else (
            math.nan if name == "relief_5km" else v)
    return row


class ConstantInput(ValueError):
    """A height map with one value everywhere (recorded as a row, not scored)."""


def _default_model() -> str:
    return DEFAULT_MODEL


def vector_columns(columns: Any) -> list[str]:
    """The ``f:`` and ``m:`` columns, in order."""
    return [c for c in columns if str(c).startswith((FEATURE_PREFIX, MEASURE_PREFIX))]


def standardizer(ref: Any, cols: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, sd, block weight) per column from the reference table ``ref``."""
    x = ref[cols].to_numpy(dtype=float)
    mean = np.nanmean(x, axis=0)
    sd = np.nanstd(x, axis=0)
    sd[~(sd > 0)] = 1.0
    nf = sum(c.startswith(FEATURE_PREFIX) for c in cols)
    nm = len(cols) - nf
    w = np.array([1 / math.sqrt(nf) if c.startswith(FEATURE_PREFIX) else 1 / math.sqrt(max(nm, 1))
                  for c in cols])
    return np.nan_to_num(mean), sd, w


def standardize(table: Any, cols: list[str], scaler: tuple[np.ndarray, ...]) -> np.ndarray:
    """Rows of ``table`` as weighted standardized vectors (NaN -> the reference mean)."""
    mean, sd, w = scaler
    x = table[cols].to_numpy(dtype=float)
    x = np.where(np.isfinite(x), x, mean)
    return (x - mean) / sd * w
