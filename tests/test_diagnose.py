"""Diagnosis: where a DEM's class distribution falls among the real reference windows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.defaults import DEFAULT_MODEL
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.realism.diagnose import diagnose, real_reference


def _keys(m: PTRMModel) -> list[str]:
    return [n + (f"@{lab}" if lab else "") for lab in m.labels for n in PAPER_ORDER]


def _typical() -> pd.Series:
    """The median real window's fractions at every setting of realism-v1."""
    m = PTRMModel.load("realism-v1")
    ref = real_reference(m)
    parts = []
    for k in range(len(m.labels)):
        f = np.median(ref[:, 10 * k:10 * (k + 1)], axis=0)
        parts.append(f / f.sum())
    return pd.Series(np.concatenate(parts), index=_keys(m))


def _move(f: pd.Series, suffix: str) -> pd.Series:
    """Too much slope, too few valleys and ridges at one setting."""
    f = f.copy()
    v, r, s = "valley" + suffix, "ridge" + suffix, "slope" + suffix
    moved = 0.6 * (f[v] + f[r])
    f[v] *= 0.4
    f[r] *= 0.4
    f[s] += moved + 0.25  # far above every real window
    keys = [k for k in f.index if k.endswith(suffix) and ("@" in k) == bool(suffix)]
    f[keys] /= f[keys].sum()
    return f


def test_typical_real_distribution_is_ok_everywhere():
    df = diagnose(_typical())
    assert (df["verdict"] == "ok").all()
    assert df["percentile"].between(25, 75).all()
    assert "every class within" in df.attrs["text"]


def test_too_much_slope_too_few_valleys_and_ridges_is_named():
    m = PTRMModel.load("realism-v1")
    f = _typical()
    for lab in m.labels:
        f = _move(f, f"@{lab}" if lab else "")
    df = diagnose(f)
    assert df.loc["slope", "verdict"] == "too much"
    assert df.loc["valley", "verdict"] == "too little"
    assert df.loc["ridge", "verdict"] == "too little"
    others = df[~df["class"].isin(["slope", "valley", "ridge"])]
    assert (others["verdict"] == "ok").all()
    assert df.loc["slope", "percentile"] > 95 and df.loc["slope", "z"] > 0
    assert df.loc["valley", "z"] < 0
    text = df.attrs["text"]
    assert text.startswith("too much slope")
    few = text.split("too few", 1)[1]
    assert "valleys" in few and "ridges" in few and "slope" not in few
    # a less real-looking distribution scores lower than the typical one
    assert df.attrs["score"] < diagnose(_typical()).attrs["score"]


def test_a_departure_at_one_setting_says_which():
    m = PTRMModel.load("realism-v1")
    if not m.stack:
        pytest.skip("realism-v1 has a single geomorphon setting")
    lab = m.labels[1]
    df = diagnose(_move(_typical(), f"@{lab}"))
    assert df.loc[f"slope@{lab}", "verdict"] == "too much"
    assert df.loc["slope", "verdict"] == "ok"
    name = df.loc[f"slope@{lab}", "setting"]
    assert f"slope at {name}" in df.attrs["text"]


def test_percentile_bounds_and_one_dem_only():
    f = _typical()
    df = diagnose(f, lo=0.0, hi=100.0)
    assert (df["verdict"] == "ok").all()
    with pytest.raises(InputError, match="one DEM"):
        diagnose(pd.DataFrame([f, f]))
    with pytest.raises(InputError, match="lack"):
        diagnose(f.iloc[:10])


def test_model_without_reference_is_refused():
    with pytest.raises(InputError, match="real reference"):
        diagnose(_typical(), PTRMModel.preset("paper-eq1"))


def test_diagnose_cli_text_table_and_figure(dems, tmp_path, capsys):
    fig, table = tmp_path / "d.png", tmp_path / "d.csv"
    code = main(["-q", "diagnose", str(dems / "hydrosheds3_dfw_texas.tif"), "--out", str(fig),
                 "--table", str(table)])
    assert code == 0
    out = capsys.readouterr().out
    # a prairie: flat is within real terrain (the corpus has plains now), but its
    # shoulders and footslopes (the breaks between flats and slopes) are not
    assert DEFAULT_MODEL in out and "too many shoulders and footslopes" in out
    df = pd.read_csv(table)
    cover = df[df["measure"] == "coverage"]
    shoulder, flat = cover[cover["class"] == "shoulder"], cover[cover["class"] == "flat"]
    assert len(shoulder) == 3 and (shoulder["verdict"] == "too much").all()  # every radius
    assert (flat["verdict"] == "ok").all()
    # and its valleys are scattered specks, not the connected lines of real valleys
    clump = df[df["measure"] == "clumping"].set_index("class")
    assert clump.loc["valley", "verdict"] == "too scattered"
    assert "valleys and ridges more scattered" in out
    assert fig.stat().st_size > 5000
