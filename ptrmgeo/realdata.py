"""Where the shared real-DEM corpus (``real/`` and ``real2/``) is read from.

One rule for every command that reads it (``ptrmgeo realism train``, ``ptrmgeo
synth-gallery``): the folder given (``--data`` / ``--real``), else ``$PTRMGEO_REAL_DATA``,
else ``../shared/data`` from the working directory - the shared corpus beside a checkout,
when run from the repository root.
"""

from __future__ import annotations

import os
from pathlib import Path

#: environment variable naming the folder that holds ``real/`` and ``real2/``
ENV_VAR = "PTRMGEO_REAL_DATA"


def data_root(root: str | Path | None = None) -> Path:
    """The folder holding ``real/`` and ``real2/``: ``root``, else $PTRMGEO_REAL_DATA, else
    ``../shared/data`` from the working directory.

    Examples
    --------
    >>> str(data_root("/srv/dems"))
    '/srv/dems'
    >>> import os
    >>> data_root() == (Path(os.environ[ENV_VAR]) if os.environ.get(ENV_VAR)
    ...                 else Path.cwd().parent / "shared" / "data")
    True
    """
    return Path(root or os.environ.get(ENV_VAR) or Path.cwd().parent / "shared" / "data")


def bundled_dems(root: str | Path | None = None) -> Path:
    """The real DEMs bundled with the repository: ``root``, else ``catalogs/dems`` from the
    working directory (the repository root, as ``../shared/data`` above).

    >>> bundled_dems() == Path.cwd() / "catalogs" / "dems"
    True
    """
    return Path(root) if root else Path.cwd() / "catalogs" / "dems"
