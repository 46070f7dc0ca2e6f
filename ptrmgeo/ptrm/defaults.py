"""The default models' names, importable without numpy or pandas (``ptrmgeo --help`` stays light).

:data:`DEFAULT_MODEL` is the model ``ptrmgeo score``, ``ptrmgeo diagnose`` and
:func:`ptrmgeo.ptrm.api.ptrm` use when none is named: the validated realism model
(docs/realism.md).  :data:`DEFAULT_MAP_MODEL` is the one of ``ptrmgeo map``.  The paper
presets (``paper-eq1``, ``paper-eq2``) are one option away.
"""

from __future__ import annotations

from pathlib import Path

#: the model `score`, `diagnose` and `ptrm()` use when none is named (one place for it)
DEFAULT_MODEL = "realism-v3"
#: the model `map` uses when none is named: sliding-window maps count classes and pairs
#: from integral images, and realism-v3's height-based terrain features are not additive
#: over cells (they need each window's heights), so maps keep realism-v2
DEFAULT_MAP_MODEL = "realism-v2"

# the presets' min-max reference (ptrmgeo.ptrm.reference builds it; `ptrmgeo reference`'s
# options read these without loading it)
#: package data file holding the presets' frozen min-max reference
REFERENCE_FILE = "ptrm_reference.json"
#: folder of the bundled real DEMs, relative to the repository root (not package data)
BUNDLED_DEMS = Path("catalogs") / "dems"
#: synthetic categories and seeds in the reference's default corpus (512 x 512 cells of 200 m)
SYNTH_KINDS: tuple[str, ...] = ("SP", "SR", "SM", "ST", "SF", "SC")
SYNTH_SEEDS: tuple[int, ...] = (0, 1, 2)
