"""PTRM: geomorphon histograms, realism models, sliding-window maps, refits.

Modules: ``histogram`` (class counts/fractions), ``prepare`` (DEM to 200 m), ``model``
(PTRMModel, presets), ``reference`` (the presets' frozen min-max reference), ``api``
(``ptrm()``), ``integral`` + ``window`` (sliding-window maps), ``fit`` (OLS refits).
See docs/ptrm.md.
"""

from __future__ import annotations

import sys
import types
from typing import Any


class _CallableModule(types.ModuleType):
    """``ptrmgeo.ptrm(dem_or_forms, model=...)`` calls :func:`ptrmgeo.ptrm.api.ptrm`; the
    package stays importable without loading the heavy modules."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from ptrmgeo.ptrm.api import ptrm

        return ptrm(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
