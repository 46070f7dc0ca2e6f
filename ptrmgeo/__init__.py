"""ptrmgeo: GRASS-exact geomorphons at scale and the Perceived Terrain Realism Metric.

Public names are imported lazily, so ``import ptrmgeo`` (and the CLI's ``--help``)
does not pay for numba, dask or matplotlib until they are used.
"""

from __future__ import annotations

import importlib
from typing import Any

from ptrmgeo.errors import InputError, ParameterError, PtrmgeoError

__version__ = "0.1.0"

#: public name -> module that defines it
_LAZY: dict[str, str] = {
    "open_dem": "ptrmgeo.io.dem",
    "geomorphons": "ptrmgeo.geomorphon.api",
    "explain": "ptrmgeo.geomorphon.explain",
    "ptrm_map": "ptrmgeo.ptrm.window",
    "form_histogram": "ptrmgeo.ptrm.histogram",
    "PTRMModel": "ptrmgeo.ptrm.model",
    "GeomorphonParams": "ptrmgeo.params",
    "score_catalog": "ptrmgeo.pipeline.score",
    "map_dem": "ptrmgeo.pipeline.maps",
}
#: public names that are also subpackages: the packages are callable
#: (``ptrmgeo.ptrm(dem)``, ``ptrmgeo.synth("SF")``), so the name means one object
_CALLABLE_PACKAGES = ("ptrm", "synth")

__all__ = ["__version__", "PtrmgeoError", "InputError", "ParameterError", *_LAZY,
           *_CALLABLE_PACKAGES]


def __getattr__(name: str) -> Any:
    if name in _CALLABLE_PACKAGES:
        return importlib.import_module(f"ptrmgeo.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ptrmgeo' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(__all__)
