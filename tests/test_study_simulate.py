"""Simulated participants choose with the model's probabilities."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.special import expit, ndtr

from ptrmgeo.errors import ParameterError
from ptrmgeo.study.simulate import PAPER_CATEGORY_SCORES, latent_by_category, simulate_responses

N = 20000
PAIRS = pd.DataFrame({"pair_id": ["p"], "left_id": ["a"], "right_id": ["b"]})
ASSIGN = pd.DataFrame({"participant": [f"u{i}" for i in range(N)], "pair_id": ["p"] * N})


@pytest.mark.parametrize(("model", "prob"), [
    ("bradley-terry", lambda d, s: expit(d / s)),
    ("thurstone", lambda d, s: ndtr(d / (s * np.sqrt(2)))),
])
def test_choice_probability(model, prob):
    latent = {"a": 0.6, "b": 0.45}
    r = simulate_responses(PAIRS, ASSIGN, latent, model=model, scale=0.1, seed=5)
    p_left = (r["choice"] == "left").mean()
    expected = prob(0.15, 0.1)
    assert abs(p_left - expected) < 4 * np.sqrt(expected * (1 - expected) / N)
    again = simulate_responses(PAIRS, ASSIGN, latent, model=model, scale=0.1, seed=5)
    pd.testing.assert_frame_equal(r, again)


def test_latent_by_category_and_errors():
    cat = pd.DataFrame({"id": ["x", "y", "z"], "category": ["RF", "SR", "RF"]})
    lat = latent_by_category(cat, PAPER_CATEGORY_SCORES, sd=0.0)
    assert lat.to_dict() == {"x": 0.78, "y": 0.02, "z": 0.78}
    with pytest.raises(ParameterError, match="XX"):
        latent_by_category(pd.DataFrame({"id": ["q"], "category": ["XX"]}), PAPER_CATEGORY_SCORES)
    with pytest.raises(ParameterError, match="no latent value"):
        simulate_responses(PAIRS, ASSIGN.head(2), {"a": 1.0})
    with pytest.raises(ParameterError, match="model"):
        simulate_responses(PAIRS, ASSIGN.head(2), {"a": 1.0, "b": 0.0}, model="coin")
