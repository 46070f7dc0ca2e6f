"""The kernel's compilation: the dispatch table."""

from __future__ import annotations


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
