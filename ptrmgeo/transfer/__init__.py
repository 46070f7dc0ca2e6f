"""Optional CycleGAN feature transfer between real and synthetic terrain (spec ptrm.md §9).

Needs PyTorch (``pip install 'ptrmgeo[transfer]'``).  This package's ``__init__`` does not
import torch; the submodules ``model``, ``data``, ``train`` and ``apply`` do.  Call
:func:`require_torch` first to get a clear error where torch is missing.

Domains: ``R`` = real terrain, ``S`` = synthetic terrain.  ``G_R: S -> R`` puts real
features on synthetic terrain (direction ``s2r``), ``G_S: R -> S`` puts synthetic features
on real terrain (direction ``r2s``).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ptrmgeo.errors import PtrmgeoError

INSTALL_HINT = "pip install 'ptrmgeo[transfer]'"


def require_torch() -> ModuleType:
    """Import and return torch, or raise PtrmgeoError telling the user how to install it."""
    try:
        return importlib.import_module("torch")
    except ImportError as exc:
        raise PtrmgeoError(
            f"feature transfer needs PyTorch, which is not installed ({exc}); "
            f"install it with: {INSTALL_HINT}"
        ) from None


__all__ = ["INSTALL_HINT", "require_torch"]
