"""Diagnosis: where a DEM's class distribution falls among the real reference windows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.realism.diagnose import diagnose, real_reference


def _typical() -> pd.Series:
    ref = real_reference(PTRMModel.load("realism-v1"))
    f = np.median(ref, axis=0)
    return pd.Series(f / f.sum(), index=list(PAPER_ORDER))


def test_typical_real_distribution_is_ok_everywhere():
    df = diagnose(_typical())
    assert (df["verdict"] == "ok").all()
    assert df["percentile"].between(25, 75).all()
    assert "every class within" in df.attrs["text"]


def test_too_much_slope_too_few_valleys_and_ridges_is_named():
    f = _typical()
    moved = 0.6 * (f["valley"] + f["ridge"])
    f["valley"] *= 0.4
    f["ridge"] *= 0.4
    f["slope"] += moved + 0.25  # far above every real window
    f = f / f.sum()
    df = diagnose(f)
    assert df.loc["slope", "verdict"] == "too much"
    assert df.loc["valley", "verdict"] == "too little"
    assert df.loc["ridge", "verdict"] == "too little"
    assert df.loc["slope", "percentile"] > 95 and df.loc["slope", "z"] > 0
    assert df.loc["valley", "z"] < 0
    text = df.attrs["text"]
    assert text.startswith("too much slope")
    few = text.split("too few", 1)[1]
    assert "valleys" in few and "ridges" in few and "slope" not in few
    # a less real-looking distribution scores lower than the typical one
    assert df.attrs["score"] < diagnose(_typical()).attrs["score"]


def test_percentile_bounds_and_one_dem_only():
    f = _typical()
    df = diagnose(f, lo=0.0, hi=100.0)
    assert (df["verdict"] == "ok").all()
    with pytest.raises(InputError, match="one DEM"):
        diagnose(pd.DataFrame([f, f]))


def test_model_without_reference_is_refused():
    with pytest.raises(InputError, match="real reference"):
        diagnose(_typical(), PTRMModel.preset("paper-eq1"))


def test_diagnose_cli_text_table_and_figure(dems, tmp_path, capsys):
    fig, table = tmp_path / "d.png", tmp_path / "d.csv"
    code = main(["-q", "diagnose", str(dems / "hydrosheds3_dfw_texas.tif"), "--out", str(fig),
                 "--table", str(table)])
    assert code == 0
    out = capsys.readouterr().out
    # a plain: far more flat than the (mostly mountainous) real reference, too few valleys
    assert "realism" in out and "too many" in out and "flats" in out
    assert "valleys" in out.split("too few", 1)[1]
    df = pd.read_csv(table, index_col=0)
    assert df.loc["flat", "verdict"] == "too much"
    assert fig.stat().st_size > 5000
