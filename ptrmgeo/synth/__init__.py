"""Synthetic terrain generators of the six procedural PTRM categories (SP SR SM ST SF SC).

``ptrmgeo.synth.synth(kind, ...)`` (see :mod:`ptrmgeo.synth.api`) is the entry point;
:data:`KINDS` documents every kind's parameters.  The package itself is callable, so
``ptrmgeo.synth("SF", seed=1)`` works whether or not this subpackage has already been
imported (importing it makes ``ptrmgeo.synth`` this module instead of the function).
"""

from __future__ import annotations

import sys
import types
from typing import Any

from ptrmgeo.synth.api import KINDS, erode, estimate_seconds, synth
from ptrmgeo.synth.hydraulic import hydraulic_erode
from ptrmgeo.synth.thermal import thermal_erode

__all__ = ["KINDS", "erode", "estimate_seconds", "hydraulic_erode", "synth", "thermal_erode"]


class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return synth(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
