"""The kernel's compilation: a numba cache entry goes stale when any module the kernels are
built from changes; the dispatch table."""

from __future__ import annotations

import ast
from pathlib import Path

import ptrmgeo
from ptrmgeo.geomorphon import jit, kernels

PKG = Path(ptrmgeo.__file__).resolve().parent


def _imports_jit(path: Path) -> bool:
    tree = ast.parse(path.read_text())
    return any(isinstance(n, ast.ImportFrom) and n.module == "ptrmgeo.geomorphon.jit"
               for n in ast.walk(tree))


def test_every_module_with_kernels_is_in_the_stamp():
    """A new kernel module left out of KERNEL_FILES would keep stale code in its callers."""
    with_kernels = {p for p in (PKG / "geomorphon").glob("*.py") if _imports_jit(p)}
    assert with_kernels, "no module imports the jit settings"
    assert with_kernels <= {Path(f) for f in jit.KERNEL_FILES}
    assert all(Path(f).is_file() for f in jit.KERNEL_FILES)


def test_a_kernel_cache_entry_is_stamped_with_every_kernel_file():
    """The cache index of a kernel holds the stamp of all the files, so that an edit of one
    (here: a later mtime of rays.py, whose code geomorphon_block calls) invalidates it."""
    stamp = kernels.geomorphon_block._cache._cache_file._source_stamp  # what numba compares
    assert stamp == jit.kernel_stamp()
    names = [name for name, _, _ in stamp]
    assert "rays.py" in names and "kernels.py" in names and "outputs.py" in names
    # numba's own stamp would be that of kernels.py alone
    assert len(stamp) == len(jit.KERNEL_FILES) > 1


def test_the_dispatch_table_compiles_one_loop_copy_per_combination_that_occurs():
    """_classify: want_ints (2); _classify_steps: want_sel, use_fd, want_ints less the two
    without the float outputs nor the flat distance (6); _classify_fd: anglev1 or not,
    want_ints (4). One more copy is one more inlined loop in the first-call compile."""
    from ptrmgeo.geomorphon import dispatch

    calls = {sp.name: dispatch.source(sp).count(f"return {sp.loop.__name__}(")
             for sp in dispatch.TABLE}
    assert calls == {"_classify": 2, "_classify_steps": 6, "_classify_fd": 4}
    steps = dispatch.source(dispatch.TABLE[1])
    # without the float outputs the flat distance is on: use_fd is tested only with them
    assert steps.count("if use_fd:") == 1 and steps.index("if not want_sel:") < steps.index(
        "if use_fd:")
    assert all(hasattr(getattr(dispatch, sp.name), "py_func") for sp in dispatch.TABLE)


def test_the_dispatchers_compile_without_reference_counts():
    """Their loops read the arrays of a Ray and a row view of its block: with NRT each is an
    atomic increment and a decrement call per dispatcher call (8 per row)."""
    from ptrmgeo.geomorphon import dispatch

    for sp in dispatch.TABLE:
        opts = getattr(dispatch, sp.name).targetoptions
        assert opts.get("_nrt") is False and opts.get("nogil") is True, sp.name
