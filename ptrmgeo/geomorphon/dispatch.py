"""The flag-specialised dispatchers of the fast path, generated from one table (:data:`TABLE`).

LLVM does not unswitch a loop on a flag that decides its body (flat distance, integer
outputs, float outputs, anglev1), and the paths not taken cost more than half a loop's
time.  So each such loop is an inlined function (``jit_inline``) that takes the flags as
arguments, and a small dispatcher tests them at run time and calls the loop with them as
constants, once per combination of their values.  :data:`TABLE` lists the dispatchers;
:func:`source` writes each one's nested tests and calls, which are compiled under this
module's file name so that numba caches them as any function of the file
(``python -m ptrmgeo.geomorphon.dispatch`` prints them).  The dispatchers compile
without NRT reference counts (``jit_noref``; the loops allocate nothing): their loops
take the :class:`.Ray` named tuple, six arrays, and read its fields and a row view of
its block, and with reference counts each of those cost an atomic increment and a
decrement call per dispatcher call, eight calls per row (the compiled ``_classify_fd``
held 51 call instructions with them, 4 without).

Every combination is one more inlined copy of its loop to compile (numba's first call):
a combination that cannot occur is left out, and a flag left with one value under the
tests above it is not tested.  ``comparison`` is a constant only for ``_classify_fd``:
for ``_classify`` it was neutral, and for ``_classify_steps`` (12 inlined copies) it
tripled the first-call compile time.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import product
from typing import NamedTuple

from ptrmgeo.geomorphon.classify import _classify_cols
from ptrmgeo.geomorphon.jit import jit_noref as _jit_noref
from ptrmgeo.geomorphon.steps import _classify_fd_cols, _classify_steps_cols

__all__ = ["TABLE", "_classify", "_classify_fd", "_classify_steps", "source"]


class Flag(NamedTuple):
    """An argument passed to the loop as a constant: per value, the run-time test that picks
    it and the constant; the last value is the ``else`` (its test is not written)."""

    arg: str
    values: tuple[tuple[str, str], ...]


class Specialised(NamedTuple):
    """A dispatcher ``name(args)`` calling ``loop(args)`` with ``flags`` constant."""

    name: str
    loop: Callable  #: the inlined loop (a global of this module, as the source names it)
    args: str  #: the dispatcher's (and the loop's) arguments, in order
    flags: tuple[Flag, ...]
    #: the combinations that cannot occur (by the constants, as a dict arg -> constant)
    never: Callable[[dict[str, str]], bool]
    doc: str


def _bool(arg: str) -> Flag:
    return Flag(arg, ((arg, "True"), ("", "False")))


#: the dispatchers' docstrings
DOC_CLASSIFY = """\
Add the digits of direction i for columns [ca, cb) to the float32 accumulator
``accf``: +1 digits count 1, -1 digits 16, an undecided ray adds 256 * 2**i (exact
integers in float32, so the loop runs 8 columns to a vector; numba widens integer
arithmetic to 64 bits).  ``ray``: a :class:`.Ray` (its row of the immediate
neighbours, NaN: the ray is not counted); ``dg``: a :class:`.Digits`; ``m1``/``n1``:
largest / smallest slopes.

With ``want_ints``, from the same digits and in float32 too, the rays decided add
digit x ``pw`` to ``accc`` (the ternary code less CODE_ZERO) and the direction index
i to ``accp`` for ``positive`` and 32 i for ``negative`` (sums of at most 28 each);
:func:`_pattern_fields` packs them.  One loop of two, ``want_ints`` a constant in
each (LLVM does not unswitch on it)."""
DOC_CLASSIFY_STEPS = """\
:func:`_classify_steps_cols` with ``use_fd``, ``want_ints`` and ``want_sel`` (the
float outputs need ``esel``/``jsel``; without them only the flat distance needs the
step walk) as constants: LLVM does not unswitch the loop on them, and the paths not
taken cost more than half its time.  Returns the count of rays :func:`_classify_fd`
would have listed (flat distance without ``want_sel``; else 0)."""
DOC_CLASSIFY_FD = """\
:func:`_classify_fd_cols` with ``want_ints`` and whether ``comparison`` is anglev1 (the
only test of it the digits make) constants."""


#: the dispatchers: three loops, twelve specialisations
TABLE = (
    Specialised(
        "_classify", _classify_cols,
        "ray, dg, m1, n1, accf, accc, accp, ca, cb, comparison, want_ints",
        (_bool("want_ints"),), lambda c: False,
        DOC_CLASSIFY),
    Specialised(
        "_classify_steps", _classify_steps_cols,
        "ray, dg, st, accf, acci, esel, jsel, ca, cb, comparison, use_fd, want_ints, want_sel, "
        "sb",
        (Flag("want_sel", (("not want_sel", "False"), ("", "True"))), _bool("use_fd"),
         _bool("want_ints")),
        # the step walk runs without the float outputs only for the flat distance
        lambda c: c["want_sel"] == "False" and c["use_fd"] == "False",
        DOC_CLASSIFY_STEPS),
    Specialised(
        "_classify_fd", _classify_fd_cols,
        "ray, dg, m1, n1, accf, acci, bf, ca, cb, comparison, want_ints",
        # the digits test the comparison only for anglev1 (0)
        (Flag("comparison", (("comparison == 0", "0"), ("", "1"))), _bool("want_ints")),
        lambda c: False,
        DOC_CLASSIFY_FD),
)


def source(sp: Specialised) -> str:
    """The Python source of dispatcher ``sp``: nested tests of its flags, one call of its
    loop with constants per combination that can occur."""
    args = [a.strip() for a in sp.args.split(",")]
    names = [f.arg for f in sp.flags]
    combos = [dict(zip(names, c, strict=True))
              for c in product(*([v for _, v in f.values] for f in sp.flags))]
    combos = [c for c in combos if not sp.never(c)]
    lines = [f"def {sp.name}({sp.args}):"]

    def emit(level: int, fixed: dict[str, str], pad: str) -> None:
        if level == len(sp.flags):
            call = ", ".join(fixed.get(a, a) for a in args)
            lines.append(f"{pad}return {sp.loop.__name__}({call})")
            return
        flag = sp.flags[level]
        live = [(t, v) for t, v in flag.values
                if any(all(c[k] == x for k, x in {**fixed, flag.arg: v}.items()) for c in combos)]
        if len(live) == 1:
            emit(level + 1, {**fixed, flag.arg: live[0][1]}, pad)
            return
        for n, (test, v) in enumerate(live):
            head = "else:" if n == len(live) - 1 else f"{'if' if n == 0 else 'elif'} {test}:"
            lines.append(pad + head)
            emit(level + 1, {**fixed, flag.arg: v}, pad + "    ")

    emit(0, {}, "    ")
    return "\n".join(lines) + "\n"


def _build(sp: Specialised):
    ns = globals()
    exec(compile(source(sp), __file__, "exec"), ns)  # noqa: S102  (our own table)
    fn = ns[sp.name]
    fn.__doc__ = sp.doc
    return _jit_noref(fn)


_classify = _build(TABLE[0])
_classify_steps = _build(TABLE[1])
_classify_fd = _build(TABLE[2])

if __name__ == "__main__":
    for sp in TABLE:
        print(source(sp))
