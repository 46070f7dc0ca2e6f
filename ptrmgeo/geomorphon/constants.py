"""The geomorphon kernel's shared constants: directions, tolerances, output slots, the
lookup tables and the fast path's accumulator fields and ray markers; and the named
tuples of a block's state that the row functions take (no code).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ptrmgeo import outputs as _outputs
from ptrmgeo.forms import FORM_TABLE

PI2 = 2.0 * math.atan(1.0)
DEG_PER_RAD = 180.0 / (4.0 * math.atan(1.0))

#: direction i -> (dr, dc); i = 0 is NE, counter-clockwise (spec section 4.2)
DR = np.array([-1, -1, -1, 0, 1, 1, 1, 0], dtype=np.int64)
DC = np.array([1, 0, -1, -1, -1, 0, 1, 1], dtype=np.int64)
SINS = np.array(
    [0.7071067812, 0, -0.7071067812, -1, -0.7071067812, 0, 0.7071067812, 1], dtype=np.float64
)
COSS = np.array(
    [0.7071067812, 1, 0.7071067812, 0, -0.7071067812, -1, -0.7071067812, 0], dtype=np.float64
)

# Stale stack slots GRASS 8.2.1 reads for rays without a sample (spec section 5.4).
_STALE = np.array(
    [0x0000000600000005, 0x0000000B00000007, 0x0000000B00000006, 0x0000000400000004],
    dtype=np.uint64,
).view(np.float64)
STALE_ZH, STALE_ZD, STALE_NH, STALE_ND = (float(v) for v in _STALE)

FL, PK, RI, SH, FS = 1, 2, 3, 4, 8

#: output slots of the float stack (from the registry)
F_INTENSITY, F_EXPOSITION, F_RANGE, F_VARIANCE, F_ELONGATION, F_AZIMUTH, F_EXTEND, F_WIDTH = (
    _outputs.by_name(n).slot for n in ("intensity", "exposition", "range", "variance",
                                      "elongation", "azimuth", "extend", "width"))
#: per float slot, whether it holds a height output (else an octagon one)
_FLOAT_GROUP_E = np.zeros(8, dtype=np.bool_)
for _o in _outputs.OUTPUTS:
    if _o.group == "height":
        _FLOAT_GROUP_E[_o.slot] = True
#: the octagon trigonometry a run needs (RunParams.trig, bit flags): none (extend), atan
#: (azimuth), a rotation by it (elongation, width)
TRIG_NONE, TRIG_ATAN, TRIG_ROTATE = 0, 1, 2
#: output slots of the integer stack
I_TERNARY, I_POSITIVE, I_NEGATIVE = (_outputs.by_name(n).slot
                                     for n in ("ternary", "positive", "negative"))

TOL = 1e-12
#: relative error bound of a float32 slope (z - zc) * inv of the fast path: three roundings
TOL32 = 3.0 * 2.0**-24
#: columns per tile of the fast path (the plain walk's state stays in L1; the step walk's
#: eight rows, 64 KB, do not, but on a 1201-column SRTM row one tile beats two of 1024 by
#: 3-8 %, and two of 2048 beat four of 1024 on 3591 columns: AVX-512 EPYC, 1 thread)
TILE = 2048
#: entries of the atan2 memo of the exact ray resolution (a power of 2)
MEMO_SIZE = 1 << 14


def _ternary_table() -> np.ndarray:
    """Canonical (rotation/mirror-minimal) ternary code for each of the 3^8 raw codes."""
    powers = 3 ** np.arange(8, dtype=np.int64)
    digits = (np.arange(6561, dtype=np.int64)[:, None] // powers) % 3  # digit i: 3**i
    # every rotation of the digits and of their mirror, as codes; the least of the 16
    codes = [np.roll(seq, j, axis=1) @ powers for seq in (digits, digits[:, ::-1])
             for j in range(8)]
    return np.min(codes, axis=0).astype(np.uint16)


def _rotate8_table() -> np.ndarray:
    """Minimum over the 8 cyclic 8-bit left rotations (GRASS ``rotate``)."""
    table = np.empty(256, dtype=np.uint16)
    for b in range(256):
        table[b] = min(((b << i) | (b >> (8 - i))) & 0xFF if i else b for i in range(8))
    return table


TERNARY_TABLE = _ternary_table()
ROTATE8_TABLE = _rotate8_table()
#: FORM_TABLE[minus, plus], padded to any two 4-bit counts (the fast path reads the counts
#: straight from its bit fields, also for cells the exact path overwrites afterwards)
FORM_LUT = np.zeros((16, 16), dtype=np.uint8)
FORM_LUT[: FORM_TABLE.shape[0], : FORM_TABLE.shape[1]] = FORM_TABLE

_U = np.uint64

#: bit offsets of the fields of the fast path's per-cell accumulators (int32).  ``acc``:
#: counts of +1 / -1 digits and 8-bit masks of the rays left undecided (bit i: direction
#: i), for the first pass and ("2") the second pass of -e; ``acci``: the ternary code and
#: the sums of direction indices for positive / negative.
A_PLUS, A_MINUS, A_FLAG, A_PLUS2, A_MINUS2, A_FLAG2 = 0, 4, 8, 16, 20, 24
A_CODE, A_POS, A_NEG = 0, 16, 24
#: the ternary code of eight "absent" (ternary 0) directions, sum of 3**i
CODE_ZERO = 3280
#: ``jsel`` values: the ray's (e, d) is (0, S) / an anglev1 tie (0, 0) / absent (0, 0)
J_SEARCH, J_TIE, J_ABSENT = -1.0, -2.0, -3.0
#: ``jsel`` of a ray whose digit is certain but not its zenith (nadir) step:
#: :func:`_resolve_steps` finds it
J_STEP_Z, J_STEP_N = -4.0, -5.0


# --- the kernel's state: named tuples of a block's arrays ----------------------------------
#
# Allocated once per block by :func:`.kernels.geomorphon_block` and passed whole instead of
# array by array.  Numba passes a tuple as its members, so a call costs what it did with
# the arrays one by one; each function takes the fields it uses once, at its start (a
# field read in a loop would be a reference count per read where NRT is on).


class RowTables(NamedTuple):
    """A block row's ray tables, rewritten per row (pass 0: the search distance; 1: -e's
    second pass); ``j``: steps 0 .. jmax, ``k``: the distinct easting differences."""

    row_ok: np.ndarray  #: (8,) bool: direction i's step-j0 target lies in the row window
    jrow: np.ndarray  #: (8,) int64: direction i's last step inside the row window
    jany: np.ndarray  #: (2, 8) int64: its last step with a distance below the pass's s
    jlast: np.ndarray  #: (2, 8) int64: min(jrow, jany), the last step the walks take
    dist: np.ndarray  #: (8, j, k) float64: GRASS's distances
    invs: np.ndarray  #: (2, 8, j, k) float64: 1 / dist below the pass's s, NaN beyond
    kinds: np.ndarray  #: (2, 8, j) int8: the fast path's step kinds (``classify.K_*``)
    invu: np.ndarray  #: (2, 8, j) float32: a uniform step's inverse distance
    invs32: np.ndarray  #: (2, 8, j, k) float32: a coded step's inverse distances
    codes: np.ndarray  #: ``BlockGeometry.codes``: each column's easting code per step


class Lookup(NamedTuple):
    """The output lookup tables, read as globals by :func:`.kernels.geomorphon_block` only
    and passed on from there."""

    ternary_table: np.ndarray  #: TERNARY_TABLE
    rotate_table: np.ndarray  #: ROTATE8_TABLE
    form_lut: np.ndarray  #: FORM_LUT


class Outputs(NamedTuple):
    """The block's core-sized outputs (slots of :mod:`ptrmgeo.outputs`)."""

    forms: np.ndarray  #: (h, w) uint8
    iout: np.ndarray  #: (3, h, w) uint16
    fout: np.ndarray  #: (8, h, w) float32


class Scratch(NamedTuple):
    """The exact paths' scratch: the ``atan2`` memo (MEMO_SIZE entries), one ray's heights,
    slopes and distances (jmax + 1), one cell's e, d and octagon vertices (8)."""

    memo_h: np.ndarray
    memo_d: np.ndarray
    memo_v: np.ndarray
    hb: np.ndarray
    tb: np.ndarray
    db: np.ndarray
    e8: np.ndarray
    d8: np.ndarray
    x8: np.ndarray
    y8: np.ndarray


class FastRow(NamedTuple):
    """The fast path's per-row buffers over the block's columns (size 1 where unused)."""

    zc: np.ndarray  #: (w,) float32: the row's centres
    m1: np.ndarray  #: (w,) float32: the plain walk's largest slopes (the list path's scratch)
    n1: np.ndarray  #: (w,) float32: its smallest slopes
    accf: np.ndarray  #: (4, w) float32: digits of the 2 passes, ternary code, pos / neg
    acc: np.ndarray  #: (w,) int32: the fields A_PLUS .. A_FLAG2
    acci: np.ndarray  #: (w,) int32: the fields A_CODE, A_POS, A_NEG
    flagged: np.ndarray  #: (w,) int64: columns for the exact paths
    st: np.ndarray  #: (8 SW,) float32: the step walk's state (``steps.O_*``)
    esel: np.ndarray  #: (8, w) float32: each ray's float32 height (the step walk)
    jsel: np.ndarray  #: (8, w) float32: its step or J_*
    jflat: np.ndarray  #: (8, 2) float32: the flat distance's steps (``steps._flat_steps``)
    bands: np.ndarray  #: (8, tiles) float64: the previous row's share of listed rays
    bq: np.ndarray  #: (w + 1,) int64: the list path's columns
    bf: np.ndarray  #: (w,) float32: its flags
    li: np.ndarray  #: (w,) int32: its integer terms
    rq: np.ndarray  #: (2, w) int64: ``steps._resolve_steps``'s columns and last steps
    tq: np.ndarray  #: (5, w) float64: its per-ray values
    gbuf: np.ndarray  #: (jmax + 1, w) float64: its slopes
    mk: np.ndarray  #: (w,) uint8: ``steps._mark_lists``'s marks
    ml: np.ndarray  #: (8, w) int64: its lists
    mc: np.ndarray  #: (8,) int64: their lengths
    dbuf: np.ndarray  #: (8, w) float64: the octagon rows' distances
    bbuf: np.ndarray  #: (w,) float64: their slopes
    bad: np.ndarray  #: (w,) float64: their cells not certified


class Ray(NamedTuple):
    """Direction i's walk over block row ``lr`` in one pass: what the per-direction loops
    (``classify._walk``, the dispatchers of :mod:`.dispatch`, ``steps._walk_steps``,
    ``steps._walk_list``) read; built per row and direction by ``kernels._fast_row`` from
    the block and its :class:`RowTables` (``kinds``, ``invu``, ``invs32`` at the pass and
    direction, ``codes`` at the direction's easting sign)."""

    i: int  #: direction (0 = NE, counter-clockwise)
    pw: int  #: 3 ** i: its weight in the ternary code
    dr: int  #: row step
    dc: int  #: column step
    z: np.ndarray  #: (h, w) float32: the block, halo included
    lr: int  #: the block row
    gc0: int  #: global column of block column 0
    ncols: int  #: columns of the raster
    j0: int  #: first step (skip + 1)
    jl: int  #: last step (``RowTables.jlast`` of the pass)
    kinds: np.ndarray  #: (j,) int8: each step's kind (``classify.K_*``)
    invu: np.ndarray  #: (j,) float32: a uniform step's inverse distance
    invs32: np.ndarray  #: (j, k) float32: a coded step's inverse distances
    codes: np.ndarray  #: (j, w) int8: each column's easting code per step
    zc: np.ndarray  #: (w,) float32: the row's centres


class Digits(NamedTuple):
    """The float32 constants of a direction's digit rules (``steps._fd_consts``)."""

    tt: np.float32  #: tan(flatness threshold)
    w: np.float32  #: a slope more than w from tt is surely on its side (2.5 rt tt)
    q: np.float32  #: two slopes surely differ when one exceeds the other times q (1 + 2 rt)
    rt: np.float32  #: relative slope tolerance
    fh: np.float32  #: flat height (flat distance)
    wf: np.float32  #: a height more than wf from fh is surely on its side (2.5 rt fh)
    jflo: np.float32  #: ``steps._flat_steps``: steps <= jflo are within the flat distance
    jfhi: np.float32  #: steps > jfhi are beyond it
    tlo: np.float32  #: a slope below it is below both thresholds wherever its step lies
