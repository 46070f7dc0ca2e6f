"""The numba compilation settings of the geomorphon kernels (:mod:`.kernels` and the modules
it is built from, :data:`KERNEL_FILES`).

All release the GIL, cache to disk and follow numpy's error model (a division by zero
gives inf or NaN, as in C, rather than an exception).

Numba keys a function's cache on its own file only, yet a compiled kernel holds the code
of every jitted function it calls or inlines and the values of the globals it reads, from
whichever module.  Since the kernel is split into modules, a cache entry here is stale as
soon as *any* of :data:`KERNEL_FILES` changes (:class:`_KernelFilesLocator`), so that an
edit or an upgrade of one module never runs with another's old code.
"""

from __future__ import annotations

import os

import numba
from numba.core import caching

_HERE = os.path.dirname(os.path.abspath(__file__))
_PKG = os.path.dirname(_HERE)
#: the files whose functions or constants the compiled kernels hold
KERNEL_FILES = tuple(
    [os.path.join(_HERE, f"{m}.py") for m in (
        "jit", "trig", "constants", "geodesy", "rays", "octagon", "classify", "steps",
        "dispatch", "emission", "kernels")]
    + [os.path.join(_PKG, "outputs.py"), os.path.join(_PKG, "forms.py")])


def kernel_stamp() -> tuple:
    """(name, mtime, size) of each of :data:`KERNEL_FILES` (missing: None): the source stamp
    of every kernel's cache entry."""
    out = []
    for path in KERNEL_FILES:
        try:
            st = os.stat(path)
        except OSError:
            out.append((os.path.basename(path), None, None))
            continue
        out.append((os.path.basename(path), st.st_mtime, st.st_size))
    return tuple(out)


class _KernelFilesLocator:
    """Numba's own cache locator (the first that accepts the function, as numba picks it:
    ``NUMBA_CACHE_DIR``, ``__pycache__``, the user-wide directory ...) with
    :func:`kernel_stamp` as the source stamp, for functions of :data:`KERNEL_FILES`."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.abspath(py_file) not in KERNEL_FILES:
            return None
        for other in caching.CacheImpl._locator_classes:
            if other is cls:
                continue
            loc = other.from_function(py_func, py_file)
            if loc is not None:
                loc.get_source_stamp = kernel_stamp
                return loc
        return None


if _KernelFilesLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, _KernelFilesLocator)

jit = numba.njit(nogil=True, cache=True, error_model="numpy")
#: for small helpers called per ray from scalar loops: numba passes each array as several
#: scalars, so a call with many arrays costs more than the work
jit_inline = numba.njit(nogil=True, cache=True, error_model="numpy", inline="always")
#: for loops over rows and rays that take views (``z[r]``) or inline helpers with arrays:
#: without the runtime's reference counts (numba's ``_nrt`` flag) a view or an inlined call
#: costs no atomic increment and decrement.  Only for functions that allocate nothing and
#: whose arrays their caller owns.
jit_noref = numba.njit(nogil=True, cache=True, error_model="numpy", _nrt=False)
