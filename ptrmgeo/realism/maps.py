"""Sliding-window maps for models that stack several geomorphon settings.

:func:`ptrmgeo.ptrm.window.ptrm_map` scores one forms raster; a stacked model (e.g. the
realism model at search 3 and 10) needs the window fractions of each setting.  Here the
window counts of every setting come from :func:`ptrmgeo.ptrm.window.window_class_counts`
on the same step grid, are turned into fractions and scored together.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import PAPER_ORDER_CODES
from ptrmgeo.ptrm.model import PTRMModel


def stacked_map(dem: xr.DataArray, model: PTRMModel, *, window: int | str, step: int | str,
                min_valid: float = 0.5, overrides: dict | None = None) -> xr.DataArray:
    """Sliding-window score of a (prepared) DEM under a stacked model (float32, NaN = too
    little valid).  Same grid, coordinates and attributes as ``ptrm_map`` gives.

    ``overrides``: geomorphon parameters replacing the primary setting's (stacked settings
    keep their own overrides on top).
    """
    from ptrmgeo.ptrm.api import compute_forms, geomorphon_params
    from ptrmgeo.ptrm.window import ptrm_map, window_class_counts

    if not 0.0 <= float(min_valid) <= 1.0:
        raise ParameterError(f"min_valid must be within 0..1, got {min_valid!r}")
    primary = geomorphon_params(model, overrides or {})
    fracs, valid_ok = [], None
    base = None
    for params in [primary, *({**primary, **o} for o in model.stack)]:
        forms = compute_forms(dem, params)
        counts = window_class_counts(forms, window=window, step=step)
        if base is None:  # grid, coordinates, georeference and attributes of the map
            single = PTRMModel(name=model.name, normalization=model.normalization,
                               intercept=0.0, coefficients={}, geomorphon=model.geomorphon,
                               resolution=model.resolution, link=model.link)
            base = ptrm_map(forms, window=window, step=step, model=single, min_valid=min_valid)
        c = np.asarray(counts.values, dtype=np.float64)
        wy, wx = (int(v) for v in counts.attrs["window_cells"].split(" x "))
        n = c.sum(axis=0)
        ok = (n >= float(min_valid) * wy * wx) & (n > 0)
        valid_ok = ok if valid_ok is None else valid_ok & ok
        with np.errstate(invalid="ignore", divide="ignore"):
            f = c / n
        fracs.append(np.moveaxis(f[[k - 1 for k in PAPER_ORDER_CODES]], 0, -1))
    score = model.score_array(np.concatenate(fracs, axis=-1))
    score[~valid_ok] = np.nan
    out = base.copy(data=score.astype(np.float32))
    out.attrs["model"] = model.name
    out.attrs["settings"] = ", ".join(model.labels[1:])
    return out
