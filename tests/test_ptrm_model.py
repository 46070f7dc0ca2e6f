"""PTRMModel: features, scores, JSON round trip, presets."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.model import Normalization, PTRMModel, load_reference

EQ1 = {
    "depression": 3.55, "summit": 1.75, "flat": 25.12, "valley": 9.61, "ridge": 7.59,
    "hollow": 6.71, "spur": 9.02, "shoulder": 7.31, "slope": 28.95, "footslope": 7.63,
}


def _uniform_minmax() -> Normalization:
    return Normalization(kind="minmax", lo={n: 0.0 for n in PAPER_ORDER},
                         hi={n: 0.5 for n in PAPER_ORDER}, clip=True)


def test_hand_computed_ptrm_eq1():
    """G = 2*f (lo 0, hi 0.5), so f = G/2; eq. 1 by hand."""
    model = PTRMModel("eq1-test", _uniform_minmax(), -38.02, EQ1, scale=69.96)
    g = {"depression": 0.1, "summit": 0.2, "flat": 0.0, "valley": 0.6, "ridge": 0.5,
         "hollow": 0.3, "spur": 0.4, "shoulder": 0.1, "slope": 0.9, "footslope": 0.2}
    frac = pd.Series({n: v / 2 for n, v in g.items()})
    by_hand = (-38.02 + 3.55 * 0.1 + 1.75 * 0.2 + 25.12 * 0.0 + 9.61 * 0.6 + 7.59 * 0.5
               + 6.71 * 0.3 + 9.02 * 0.4 + 7.31 * 0.1 + 28.95 * 0.9 + 7.63 * 0.2) / 69.96
    assert model.score(frac) == pytest.approx(by_hand, abs=1e-12)
    feats = model.features(frac)
    assert feats["G_valley"] == pytest.approx(0.6)
    # every G = 1 gives (intercept + sum of coefficients) / scale
    ones = pd.Series({n: 0.5 for n in PAPER_ORDER})
    assert model.score(ones) == pytest.approx((-38.02 + sum(EQ1.values())) / 69.96)


def test_minmax_clip_and_grass_names_accepted():
    model = PTRMModel("t", _uniform_minmax(), 0.0, {"slope": 1.0})
    frac = {"pit": 0, "peak": 0, "flat": 0, "valley": 0, "ridge": 0, "hollow": 0,
            "spur": 0, "shoulder": 0, "slope": 0.9, "footslope": 0.1}
    assert model.score(frac) == 1.0  # 0.9 / 0.5 clipped to 1
    unclipped = PTRMModel("t", Normalization(kind="minmax", lo=model.normalization.lo,
                                             hi=model.normalization.hi, clip=False),
                          0.0, {"slope": 1.0})
    assert unclipped.score(frac) == pytest.approx(1.8)


def test_table_scoring_and_logratio():
    rng = np.random.default_rng(3)
    frac = rng.dirichlet(np.ones(10), size=5)
    table = pd.DataFrame(frac, columns=[f"frac_{n}" for n in PAPER_ORDER])
    norm = Normalization(kind="logratio", reference_class="slope", eps=1e-4)
    coefs = {n: 0.1 * i for i, n in enumerate(norm.feature_names)}
    model = PTRMModel("lr", norm, 0.5, coefs)
    s = model.score(table)
    assert isinstance(s, pd.Series) and len(s) == 5
    i_slope = PAPER_ORDER.index("slope")
    manual = 0.5 + sum(
        coefs[n] * np.log((frac[0, PAPER_ORDER.index(n)] + 1e-4) / (frac[0, i_slope] + 1e-4))
        for n in norm.feature_names
    )
    assert s.iloc[0] == pytest.approx(manual)
    assert list(model.features(table).columns) == [f"G_{n}" for n in norm.feature_names]


def test_json_round_trip(tmp_path):
    model = PTRMModel("eq1-test", _uniform_minmax(), -38.02, EQ1, scale=69.96,
                      geomorphon={"search": 10, "skip": 2}, resolution=100.0,
                      provenance={"source": "test"})
    path = model.to_json(tmp_path / "m.json")
    back = PTRMModel.from_json(path)
    assert back == model
    assert back.geomorphon["search"] == 10 and back.resolution == 100.0
    frac = np.random.default_rng(0).dirichlet(np.ones(10))
    assert back.score(frac) == model.score(frac)
    assert PTRMModel.load(path) == model


def test_bad_model_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        PTRMModel.from_json(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="bad.json"):
        PTRMModel.from_json(bad)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(InputError, match="not a ptrmgeo PTRM model"):
        PTRMModel.from_json(other)
    with pytest.raises(ParameterError, match="unknown PTRM preset|model must be"):
        PTRMModel.load("paper-eq3")
    with pytest.raises(ParameterError, match="hi .* must exceed lo"):
        Normalization(kind="minmax", lo={n: 0.1 for n in PAPER_ORDER},
                      hi={n: 0.1 for n in PAPER_ORDER})


def test_presets_use_frozen_reference_and_paper_coefficients():
    ref = load_reference()
    eq1 = PTRMModel.preset("paper-eq1")
    eq2 = PTRMModel.preset("paper-eq2")
    assert eq1.coefficients == EQ1 and eq1.intercept == -38.02 and eq1.scale == 69.96
    assert eq2.coefficients["slope"] == 29.26 and eq2.scale == 69.22
    assert eq1.normalization.lo == ref["lo"] and eq1.normalization.hi == ref["hi"]
    assert eq1.geomorphon["search"] == 3 and eq1.resolution == 200.0
    assert "not" in eq1.provenance["note"].lower()
    # a reference member's G are in [0, 1] and its score is within the model's range
    member = ref["members"][0]["fractions"]
    g = eq1.features(pd.Series(member))
    assert ((g >= 0) & (g <= 1)).all()
    lo = (-38.02) / 69.96
    hi = (-38.02 + sum(EQ1.values())) / 69.96
    assert lo <= eq1.score(pd.Series(member)) <= hi


def test_preset_with_swapped_reference(tmp_path):
    ref = {"lo": {n: 0.0 for n in PAPER_ORDER}, "hi": {n: 1.0 for n in PAPER_ORDER},
           "description": "identity range"}
    path = tmp_path / "ref.json"
    path.write_text(json.dumps(ref))
    model = PTRMModel.preset("paper-eq1", reference=path)
    frac = pd.Series({n: 0.1 for n in PAPER_ORDER})
    expected = (-38.02 + 0.1 * sum(EQ1.values())) / 69.96
    assert model.score(frac) == pytest.approx(expected)
