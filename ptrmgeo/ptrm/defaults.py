"""Defaults the command line needs without importing the heavy PTRM modules."""

from __future__ import annotations

#: the model `score`, `map` and `ptrm()` use when none is named (one place for it)
DEFAULT_MODEL = "paper-eq1"
