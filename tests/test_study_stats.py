"""Statistics: summaries by hand, Welch t, and a simulated study whose truth is known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from ptrmgeo.errors import ParameterError
from ptrmgeo.study.catalog import role_of
from ptrmgeo.study.design import design_study
from ptrmgeo.study.scoring import score_responses
from ptrmgeo.study.simulate import latent_by_category, simulate_responses
from ptrmgeo.study.stats import category_summary, study_stats, to_markdown, welch_t

FIXTURES = Path(__file__).parent / "fixtures" / "study"


def md_tables(text: str) -> list[list[list[str]]]:
    """The Markdown tables in ``text``: per table its rows of stripped cells (no rule line)."""
    tables, rows = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set(":-") and c for c in cells):
                rows.append(cells)
        elif rows:
            tables.append(rows)
            rows = []
    return tables


#: truth: RA > RB > SA > SB = SC (SB and SC equally realistic)
TRUTH = {"RA": 0.80, "RB": 0.60, "SA": 0.40, "SB": 0.20, "SC": 0.20}
SIZES = {"RA": 30, "RB": 30, "SA": 20, "SB": 20, "SC": 20}


def test_category_summary_by_hand():
    df = pd.DataFrame({"id": list("abcdef"), "score": [1, 2, 2, 3, 5, 7.0],
                       "category": ["X"] * 4 + ["Y"] * 2, "role": ["R"] * 4 + ["S"] * 2})
    s = category_summary(df).set_index("category")
    x = s.loc["X"]
    assert (x["n"], x["mean"], x["median"], x["mode"], x["range"]) == (4, 2.0, 2.0, 2.0, 2.0)
    assert x["std"] == pytest.approx(np.std([1, 2, 2, 3], ddof=1))
    assert x["sem"] == pytest.approx(x["std"] / 2)
    half = sps.t.ppf(0.975, 3) * x["sem"]
    assert (x["ci95_low"], x["ci95_high"]) == pytest.approx((2 - half, 2 + half))
    assert list(s.index) == ["X", "Y"]  # sorted by mean
    assert md_tables(to_markdown(s.reset_index()))[0][0][0] == "category"


def test_welch_matches_scipy():
    rng = np.random.default_rng(1)
    a, b = rng.normal(0, 1, 40), rng.normal(0.5, 2, 25)
    t, dof, p = welch_t(a, b)
    ref = sps.ttest_ind(a, b, equal_var=False)
    assert (t, p) == pytest.approx((ref.statistic, ref.pvalue))
    assert 25 < dof < 63


@pytest.fixture(scope="module")
def simulated_study(tmp_path_factory):
    rows = []
    for cat, n in SIZES.items():
        group = "real" if cat.startswith("R") else "synthetic"
        rows += [{"id": f"{cat}{i:02d}", "path": "x.tif", "group": group, "category": cat}
                 for i in range(n)]
    catalog = pd.DataFrame(rows)
    catalog["role"] = [role_of(g, c) for g, c in zip(catalog["group"], catalog["category"],
                                                     strict=True)]
    d = design_study(catalog, k=5, viewers=5, seed=11)
    latent = latent_by_category(catalog, TRUTH, sd=0.03, seed=11)
    resp = simulate_responses(d.pairs, d.assignments, latent, scale=0.15, seed=11)
    scores, rejects = score_responses(resp, d.pairs)
    assert rejects.empty
    out = tmp_path_factory.mktemp("stats")
    return catalog, scores, out


@pytest.mark.parametrize("column", ["score", "bt_strength"])
def test_simulated_study_recovers_order_and_significance(simulated_study, column):
    catalog, scores, out = simulated_study
    res = study_stats(scores, catalog, out / column, column=column)
    order = list(res["summary"]["category"])
    # truth order, with the tied SB/SC in either order
    assert order[2:] == ["SA", "RB", "RA"] and set(order[:2]) == {"SB", "SC"}
    sig = res["significance"]
    for a in TRUTH:
        for b in TRUTH:
            if a != b:
                assert (sig.loc[a, b] < 0.05) == (TRUTH[a] != TRUTH[b]), (a, b, sig.loc[a, b])
    tt = res["ttests"].set_index(["a", "b"]).loc[("R", "S")]
    assert tt["t"] > 5 and tt["p"] < 1e-6
    assert res["anova"]["p"] < 1e-10 and res["anova"]["df_between"] == 4
    for name in ("category_stats.csv", "ttests.csv", "anova.csv", "tukey_categories.csv",
                 "significance_matrix.csv", "report.md", "boxplot.png"):
        assert (out / column / name).stat().st_size > 0
    report = (out / column / "report.md").read_text()
    assert "SA < RB < RA" in report


def test_missing_column_is_a_clear_error(simulated_study, tmp_path):
    catalog, scores, _ = simulated_study
    with pytest.raises(ParameterError, match="lacks column"):
        study_stats(scores, catalog, tmp_path, column="nope")


def test_e2_roles_order_and_tukey(tmp_path):
    """E2 (R, S, R2S, S2R): role means and role-level Tukey HSD follow the latent truth."""
    truth = {"RF": 0.78, "SP": 0.35, "R2S": 0.67, "S2R": 0.38}
    group = {"RF": "real", "SP": "synthetic", "R2S": "transfer", "S2R": "transfer"}
    rows = [{"id": f"{c}{i:02d}", "path": "x", "group": group[c], "category": c}
            for c in truth for i in range(16)]
    catalog = pd.DataFrame(rows)
    catalog["role"] = [role_of(g, c) for g, c in zip(catalog["group"], catalog["category"],
                                                     strict=True)]
    d = design_study(catalog, experiment="E2", k=4, viewers=3, seed=2)
    latent = latent_by_category(catalog, truth, sd=0.02, seed=2)
    resp = simulate_responses(d.pairs, d.assignments, latent, scale=0.1, seed=2)
    scores, _ = score_responses(resp, d.pairs)
    res = study_stats(scores, catalog, tmp_path, column="bt_strength")
    assert list(res["summary"]["category"]) == ["SP", "S2R", "R2S", "RF"]
    tk = res["tukey_roles"].set_index(["a", "b"])["reject"]
    assert tk[("R", "S")] and tk[("R", "S2R")] and tk[("R2S", "S")] and tk[("R", "R2S")]
    assert set(res["ttests"]["a"] + "-" + res["ttests"]["b"]) >= {"R-S", "R-R2S", "R2S-S2R"}


def test_report_and_ttests_equal_the_hand_written_versions(tmp_path):
    """scipy's Welch t and DataFrame.to_markdown give what the hand-written code gave.

    The fixtures were written at 86d77e6 (hand-written Welch t and Markdown writer) from
    the seeded simulated study in tests/fixtures/study: same numbers (t, df, p to 1e-12
    relative) and the same table cells; only the column padding differs.
    """
    scores = pd.read_csv(FIXTURES / "scores.csv", dtype={"id": str})
    catalog = pd.read_csv(FIXTURES / "catalog.csv", dtype={"id": str})
    catalog["role"] = [role_of(g, c) for g, c in zip(catalog["group"], catalog["category"],
                                                     strict=True)]
    res = study_stats(scores, catalog, tmp_path)
    old = pd.read_csv(FIXTURES / "ttests_86d77e6.csv")
    pd.testing.assert_frame_equal(res["ttests"], old, check_exact=False, rtol=1e-12,
                                  check_dtype=False)
    new_md = (tmp_path / "report.md").read_text()
    old_md = (FIXTURES / "report_86d77e6.md").read_text()
    assert md_tables(new_md) == md_tables(old_md) and len(md_tables(new_md)) == 4
    strip = [ln for ln in new_md.splitlines() if not ln.startswith("|")]
    assert strip == [ln for ln in old_md.splitlines() if not ln.startswith("|")]
