"""The numba compilation settings of the geomorphon kernels (:mod:`.kernels`, :mod:`.trig`).

All release the GIL, cache to disk and follow numpy's error model (a division by zero
gives inf or NaN, as in C, rather than an exception).
"""

from __future__ import annotations

import numba

jit = numba.njit(nogil=True, cache=True, error_model="numpy")
#: for small helpers called per ray from scalar loops: numba passes each array as several
#: scalars, so a call with many arrays costs more than the work
jit_inline = numba.njit(nogil=True, cache=True, error_model="numpy", inline="always")
#: for loops over rows and rays that take views (``z[r]``) or inline helpers with arrays:
#: without the runtime's reference counts (numba's ``_nrt`` flag) a view or an inlined call
#: costs no atomic increment and decrement.  Only for functions that allocate nothing and
#: whose arrays their caller owns.
jit_noref = numba.njit(nogil=True, cache=True, error_model="numpy", _nrt=False)
