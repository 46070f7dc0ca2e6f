"""examples/synthetic_vs_real.py: the default model, and a last line that says what it shows."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def example():
    sys.path.insert(0, str(EXAMPLES))
    try:
        import synthetic_vs_real
    finally:
        sys.path.pop(0)
    return synthetic_vs_real


def test_synthetic_vs_real_scores_with_the_default_model(example):
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    assert inspect.signature(example.score_all).parameters["model"].default == DEFAULT_MODEL
    assert "paper-eq1" not in inspect.getsource(example.score_all)


def test_synthetic_vs_real_verdict_is_plain(example):
    rows = [{"group": "real", "category": "RG", "ptrm": 0.97},
            {"group": "real", "category": "RF", "ptrm": 0.99},
            {"group": "synthetic", "category": "SC", "ptrm": 0.2},
            {"group": "synthetic", "category": "SC", "ptrm": 0.6},
            {"group": "synthetic", "category": "SP", "ptrm": 0.1}]
    assert example.verdict(rows).startswith(
        "every real DEM above every synthetic category mean: yes (lowest real PTRM 0.970 vs "
        "highest synthetic category mean 0.400, SC)")
    rows[0]["ptrm"] = -0.076  # what the paper-eq1 preset gave (issue 32)
    assert "mean: NO (lowest real PTRM -0.076" in example.verdict(rows)
