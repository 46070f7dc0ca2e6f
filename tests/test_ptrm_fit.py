"""Refit: known coefficients come back, collinearity is handled, errors are clear, CLI works."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.fit import fit_ptrm, parse_collinearity
from ptrmgeo.ptrm.model import PTRMModel

TRUE_INTERCEPT = 0.3
#: true coefficients on raw fractions; slope's is 0, so dropping slope identifies the rest
TRUE = {"depression": 2.0, "summit": 1.5, "flat": -0.4, "valley": 1.2, "ridge": 0.9,
        "hollow": 0.2, "spur": 0.1, "shoulder": -0.8, "slope": 0.0, "footslope": -0.5}


def _table(n=150, noise=1e-3, seed=7) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frac = rng.dirichlet(np.full(10, 2.0), size=n)
    y = TRUE_INTERCEPT + frac @ np.array([TRUE[c] for c in PAPER_ORDER])
    y = y + rng.normal(0, noise, n)
    df = pd.DataFrame(frac, columns=[f"frac_{c}" for c in PAPER_ORDER])
    df["perceived"] = y
    df["id"] = [f"d{i}" for i in range(n)]
    df["status"] = "ok"
    return df


def test_fit_recovers_known_coefficients():
    res = fit_ptrm(_table(), "perceived", normalization="fraction", splits=5, seed=0)
    m = res.model
    assert "slope" not in m.coefficients  # the dropped reference class
    assert m.intercept == pytest.approx(TRUE_INTERCEPT, abs=0.01)
    for c in PAPER_ORDER:
        if c != "slope":
            assert m.coefficients[c] == pytest.approx(TRUE[c], abs=0.05), c
    assert res.stats["r2"] > 0.99 and res.stats["se"] == pytest.approx(1e-3, rel=0.3)
    assert res.stats["df_model"] == 9 and np.isfinite(res.coefficients["vif"].iloc[1:]).all()
    assert len(res.cv) == 5 and (res.cv["n_test"] == 30).all()
    assert res.cv["r2_test"].mean() > 0.99
    assert res.cv_model.coefficients["valley"] == pytest.approx(TRUE["valley"], abs=0.05)
    assert any("dropped" in n for n in res.notes)
    assert any("rank 10 of 11" in n for n in res.notes)
    expected_r = np.corrcoef(_table()["frac_depression"], _table()["perceived"])[0, 1]
    assert res.correlations["depression"] == pytest.approx(expected_r)


def test_cv_splits_are_the_seeds_permutations_and_hold_out_disjoint_rows():
    """A seed's splits stay those it always gave (numpy default_rng(seed) permutations,
    first 20 % held out), each test set disjoint from its training rows."""
    t = _table(n=60)
    res = fit_ptrm(t, "perceived", normalization="fraction", splits=3, seed=11)
    rng = np.random.default_rng(11)
    for s in range(3):
        held = res.cv_pred.loc[res.cv_pred["split"] == s, "row"].to_numpy()
        np.testing.assert_array_equal(held, rng.permutation(60)[:12])
    again = fit_ptrm(t, "perceived", normalization="fraction", splits=3, seed=11)
    pd.testing.assert_frame_equal(res.cv, again.cv)
    assert (res.cv["n_train"] + res.cv["n_test"] == 60).all()


def test_dropping_another_class_gives_the_same_predictions():
    t = _table()
    a = fit_ptrm(t, "perceived", normalization="fraction", splits=0)
    b = fit_ptrm(t, "perceived", normalization="fraction", splits=0,
                 collinearity="drop:valley")
    np.testing.assert_allclose(a.fitted, b.fitted, atol=1e-9)
    # relative to valley: coef_c = true_c - true_valley
    assert b.model.coefficients["ridge"] == pytest.approx(TRUE["ridge"] - TRUE["valley"], abs=0.05)


def test_minmax_data_logratio_and_ridge_run():
    t = _table()
    mm = fit_ptrm(t, "perceived", splits=2)  # default: min-max over the rows, drop:slope
    assert mm.model.normalization.kind == "minmax"
    np.testing.assert_allclose(mm.model.score(t).to_numpy(), mm.fitted, atol=1e-9)
    lr = fit_ptrm(t, "perceived", collinearity="logratio", splits=2)
    assert lr.model.normalization.kind == "logratio" and len(lr.model.coefficients) == 9
    rd = fit_ptrm(t, "perceived", normalization="fraction", collinearity="ridge:1e-6", splits=0)
    assert len(rd.model.coefficients) == 10 and rd.stats["r2"] > 0.99
    with pytest.raises(ParameterError):
        parse_collinearity("drop:mountain")


def test_fit_errors():
    t = _table(n=8)
    with pytest.raises(InputError, match="too few rows"):
        fit_ptrm(t, "perceived", normalization="fraction")
    with pytest.raises(InputError, match="target column 'nope'"):
        fit_ptrm(_table(), "nope")
    const = _table()
    const["perceived"] = 0.5
    with pytest.raises(InputError, match="constant"):
        fit_ptrm(const, "perceived", normalization="fraction")
    empty = _table()
    empty["perceived"] = np.nan  # what 'ptrmgeo score' writes for a catalog without scores
    with pytest.raises(InputError, match=r"scores.csv: target column 'perceived' has no "
                                         r"values .* perception score"):
        fit_ptrm(empty, "perceived", source="scores.csv")
    missing = _table().drop(columns=["frac_ridge"])
    with pytest.raises(InputError, match="ridge"):
        fit_ptrm(missing, "perceived")


def test_failed_rows_are_left_out():
    t = _table()
    t.loc[:9, "status"] = "error"
    t.loc[:9, "perceived"] = 99.0  # would wreck the fit if used
    res = fit_ptrm(t, "perceived", normalization="fraction", splits=0)
    assert res.stats["n"] == len(t) - 10 and res.stats["r2"] > 0.99


def test_fit_cli_writes_model_and_report(tmp_path, capsys):
    scores = tmp_path / "scores.csv"
    _table().to_csv(scores, index=False)
    out = tmp_path / "model.json"
    report = tmp_path / "report.md"
    rc = main(["fit", str(scores), "--target", "perceived", "--out", str(out),
               "--report", str(report), "--splits", "3", "--seed", "1"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "R2=" in text and "held-out R2" in text
    model = PTRMModel.from_json(out)
    assert model.provenance["collinearity"] == "drop:slope"
    assert json.loads(out.read_text())["format"] == "ptrmgeo.PTRMModel"
    md = report.read_text()
    header = [[c.strip() for c in line.strip("|").split("|")]
              for line in md.splitlines() if line.startswith("|")]
    assert "Cross-validation" in md and "condition number" in md
    assert any("vif" in cells for cells in header)  # the coefficient table's VIF column
    assert (tmp_path / "report_observed_vs_predicted.png").stat().st_size > 1000
    assert (tmp_path / "report_coefficients.png").stat().st_size > 1000
    rc = main(["fit", str(scores), "--target", "missing", "--out", str(out)])
    assert rc == 2
    assert "target column 'missing'" in capsys.readouterr().err


def test_model_records_the_tables_geomorphon_setting():
    t = _table()
    t["search"], t["skip"], t["target_res"] = 10, 2, 100.0
    res = fit_ptrm(t, "perceived", normalization="fraction", splits=2)
    assert res.model.geomorphon["search"] == 10 and res.model.geomorphon["skip"] == 2
    assert res.model.resolution == 100.0 and res.cv_model.geomorphon["search"] == 10
    t.loc[3, "search"] = 3
    with pytest.raises(InputError, match="different geomorphon 'search'"):
        fit_ptrm(t, "perceived", normalization="fraction")
