"""The default model's name, importable without numpy or pandas (``ptrmgeo --help`` stays light).

:data:`DEFAULT_MODEL` is the model ``ptrmgeo score``, ``ptrmgeo map``, ``ptrmgeo diagnose``
and :func:`ptrmgeo.ptrm.api.ptrm` use when none is named: the validated realism model
(docs/realism.md).  The paper presets (``paper-eq1``, ``paper-eq2``) are one option away.
"""

from __future__ import annotations

#: the model `score`, `map` and `ptrm()` use when none is named (one place for it)
DEFAULT_MODEL = "realism-v2"
