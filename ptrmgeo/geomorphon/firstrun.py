"""The first-run notice: say, before the geomorphon kernels compile, that they do.

numba compiles the kernels (:mod:`.kernels`) on their first call after an install or an
upgrade and caches them on disk (``cache=True`` in :mod:`.jit`); until then a command
would sit silent for a minute or two.  The commands that run kernels call
:func:`announce_compile` before they start.
"""

from __future__ import annotations

import logging

from ptrmgeo.geomorphon import kernels

#: the first-run compile time of the kernels: about 100 s for 'ptrmgeo score' of the sample
#: catalog on 2 idle cores (112.7 s cold vs 10.9 s warm; 438 s cold on 2 cores shared with a
#: load of 8; numba 0.68)
FIRST_COMPILE = "about 1-2 minutes on 2 idle cores, longer on a busy machine"
_announced = False


def kernels_cached() -> bool | None:
    """Whether numba's on-disk cache holds the compiled geomorphon kernels.

    False on the first run after an install or an upgrade (the kernels compile on their
    first call); None where it cannot be told (numba's cache layout changed).
    """
    try:
        return bool(kernels.geomorphon_block._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - private numba API: no answer rather than a failure
        return None


def announce_compile(logger: logging.Logger | None = None) -> bool:
    """Say once per process, before any kernel runs, that numba compiles them now.

    Logs at INFO only when :func:`kernels_cached` is False, so a first run does not sit
    silent for a minute or two; returns whether it said so.
    """
    global _announced
    if _announced or kernels_cached() is not False:
        return False
    _announced = True
    (logger or logging.getLogger("ptrmgeo")).info(
        "compiling the geomorphon kernels with numba: first run only, %s; later runs "
        "load them from numba's cache", FIRST_COMPILE)
    return True
