"""Responses -> scores: win score, Bradley-Terry (vs statsmodels GLM), rejects never silent."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from ptrmgeo.errors import ParameterError
from ptrmgeo.study.design import design_study
from ptrmgeo.study.scoring import bradley_terry, clean_responses, score_responses
from ptrmgeo.study.simulate import simulate_responses

PAIRS = pd.DataFrame({
    "pair_id": ["p1", "p2", "p3"],
    "left_id": ["a", "b", "c"],
    "right_id": ["b", "c", "a"],
    "left_role": ["R", "S", "S"], "right_role": ["S", "S", "R"],
    "left_category": ["RF", "SP", "SR"], "right_category": ["SP", "SR", "RF"],
})


def test_win_score_top_image_is_one():
    resp = pd.DataFrame({
        "pair_id": ["p1", "p1", "p2", "p3", "p3", "p2"],
        "participant": ["u1", "u2", "u1", "u1", "u2", "u3"],
        "choice": ["left", "left", "right", "a", "right", "left"],
    })
    scores, rejects = score_responses(resp, PAIRS)
    assert rejects.empty
    s = scores.set_index("id")
    assert s.loc["a", "wins"] == 4 and s.loc["a", "score"] == 1.0  # chosen 4 of 4 times
    assert s.loc["b", "wins"] == 1 and s.loc["b", "score"] == 0.25
    assert s.loc["c", "wins"] == 1 and s.loc["c", "shown"] == 4
    assert s.loc["a", "category"] == "RF" and s.loc["a", "role"] == "R"
    assert list(scores["id"])[0] == "a"
    assert s.loc["a", "bt_strength"] > s.loc["b", "bt_strength"]
    assert (s["bt_ci_low"] < s["bt_strength"]).all() and (s["bt_strength"] < s["bt_ci_high"]).all()


def test_malformed_rows_are_rejected_with_reasons(caplog):
    resp = pd.DataFrame({
        "pair_id": ["p1", "p9", "p2", "p1", "p3", "p2"],
        "participant": ["u1", "u1", "u1", "u1", "", "u2"],
        "choice": ["left", "left", "up", "right", "left", "c"],
    })
    with caplog.at_level(logging.WARNING):
        valid, rejects = clean_responses(resp, PAIRS)
    assert len(valid) == 2 and len(rejects) == 4
    assert list(rejects["row"]) == [2, 3, 4, 5]
    reasons = " | ".join(rejects["reason"])
    assert "unknown pair_id 'p9'" in reasons
    assert "bad choice 'up'" in reasons
    assert "duplicate response of u1 to p1" in reasons
    assert "missing participant" in reasons
    assert valid.iloc[1]["winner"] == "c"  # choice by image id
    assert "rejected 4 of 6" in caplog.text


def test_unassigned_responses_are_rejected():
    assign = pd.DataFrame({"participant": ["u1"], "pair_id": ["p1"], "trial": [1]})
    resp = pd.DataFrame({"pair_id": ["p1", "p2"], "participant": ["u1", "u1"],
                         "choice": ["left", "left"]})
    valid, rejects = clean_responses(resp, PAIRS, assign)
    assert len(valid) == 1 and "not assigned" in rejects.iloc[0]["reason"]


def test_no_valid_response_is_an_error():
    resp = pd.DataFrame({"pair_id": ["zz"], "participant": ["u"], "choice": ["left"]})
    with pytest.raises(ParameterError, match="no valid responses"):
        score_responses(resp, PAIRS)


def _simulated(n: int = 16, scale: float = 1.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    cat = pd.DataFrame({"id": [f"r{i}" for i in range(n)] + [f"s{i}" for i in range(n)],
                        "path": "x", "group": ["real"] * n + ["synthetic"] * n,
                        "category": ["RF"] * n + ["SP"] * n})
    cat["role"] = ["R"] * n + ["S"] * n
    d = design_study(cat, k=6, viewers=8, participants=20, seed=seed)
    latent = pd.Series(rng.normal(0, 1, 2 * n), index=cat["id"])
    resp = simulate_responses(d.pairs, d.assignments, latent, scale=scale, seed=seed)
    return d, latent, resp


def test_bradley_terry_matches_statsmodels_glm():
    d, _, resp = _simulated(scale=2.0)
    valid, _ = clean_responses(resp, d.pairs)
    glm = bradley_terry(valid, method="glm")
    pen = bradley_terry(valid, method="penalised", prior_sd=1e4)
    np.testing.assert_allclose(pen["bt_strength"], glm["bt_strength"], atol=1e-5)
    np.testing.assert_allclose(pen["bt_se"], glm["bt_se"], rtol=1e-4)


def test_glm_refuses_perfect_separation():
    valid = pd.DataFrame({"winner": ["a", "a", "b"], "loser": ["b", "c", "c"]})
    with pytest.raises(ParameterError, match="perfect separation"):
        bradley_terry(valid, method="glm")
    pen = bradley_terry(valid)  # penalised: finite, ordered
    assert np.isfinite(pen["bt_strength"]).all()
    assert pen.loc["a", "bt_strength"] > pen.loc["b", "bt_strength"] > pen.loc["c", "bt_strength"]


def test_scores_recover_latent_order():
    d, latent, resp = _simulated(scale=0.5, seed=2)
    scores, _ = score_responses(resp, d.pairs)
    s = scores.set_index("id").loc[latent.index]
    assert spearmanr(s["bt_strength"], latent).statistic > 0.85
    # 95 % intervals cover the truth (up to a shift and the BT scale 1/0.5) for most images
    truth = (latent - latent.mean()) / 0.5
    covered = ((s["bt_ci_low"] <= truth) & (truth <= s["bt_ci_high"])).mean()
    assert covered > 0.8


@pytest.mark.parametrize("method", ["penalised", "glm"])
def test_bradley_terry_equals_the_hand_written_newton_fit(method):
    """The scipy MAP fit gives the strengths and errors of the Newton solver it replaced.

    ``bt_<method>_86d77e6.csv`` was written at 86d77e6 (hand-written Newton iterations for
    the penalised fit) from the seeded responses in tests/fixtures/study.
    """
    fixtures = Path(__file__).parent / "fixtures" / "study"
    pairs = pd.read_csv(fixtures / "pairs.csv", dtype=str, keep_default_na=False)
    responses = pd.read_csv(fixtures / "responses.csv", dtype=str, keep_default_na=False)
    valid, rejects = clean_responses(responses, pairs)
    assert rejects.empty and len(valid) == 384
    old = pd.read_csv(fixtures / f"bt_{method}_86d77e6.csv", index_col="id")
    new = bradley_terry(valid, method=method)
    assert list(new.index) == list(old.index)
    np.testing.assert_allclose(new.to_numpy(float), old.to_numpy(), rtol=0, atol=1e-7)
