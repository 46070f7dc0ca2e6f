"""ptrmgeo: GRASS-exact geomorphons at scale and the Perceived Terrain Realism Metric.

Public names are imported lazily, so ``import ptrmgeo`` (and the CLI's ``--help``)
does not pay for numba, dask or matplotlib until they are used.
"""

from __future__ import annotations

from ptrmgeo._lazy import lazy_attributes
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


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__, packages=_CALLABLE_PACKAGES)
