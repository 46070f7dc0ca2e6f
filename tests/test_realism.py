"""Realism model: fitting, grouped CV, the shipped model, model files, score/map/train CLIs."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.api import ptrm
from ptrmgeo.ptrm.model import PTRMModel
from ptrmgeo.realism import fit as rfit
from ptrmgeo.realism.corpus import CorpusSpec, build_corpus, prepared_real, window_fractions
from ptrmgeo.synth.grid import to_dataarray

BOULDER = "srtmgl3_boulder_creek_colorado.tif"
JACKSBORO = "srtm3_jacksboro_fault_tennessee.tif"


def _dem(z: np.ndarray):
    return to_dataarray(np.asarray(z, dtype=np.float32), 200.0, kind="test", seed=0, params={},
                        relief=(0.0, 1.0))


def _score(dem, model="realism-v1") -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ptrm(dem, model=model, resample=False).score


@pytest.fixture(scope="module")
def tiny_spec() -> CorpusSpec:
    """Two small real DEMs, every generator at 2 seeds of 128 cells, 64-cell windows."""
    real = {n: v for n, v in CorpusSpec().real.items() if n in (BOULDER, JACKSBORO)}
    return CorpusSpec(window=64, step=32, synth_step=64, min_side=32, synth_size=128,
                      seeds=(0, 1), searches=(3, 10), real=real)


@pytest.fixture(scope="module")
def tiny_corpus(tiny_spec) -> pd.DataFrame:
    return build_corpus(tiny_spec)


def test_fit_recovers_a_known_decision_rule():
    rng = np.random.default_rng(1)
    g = rng.normal(size=(4000, 3)) * [1.0, 2.0, 0.5]
    true = np.array([2.0, -1.0, 0.0])
    y = (rng.random(4000) < 1 / (1 + np.exp(-(g @ true)))).astype(int)
    fit = rfit.fit_logit(g, y, C=100.0)
    np.testing.assert_allclose(fit.coef, true, atol=0.25)
    assert abs(fit.intercept) < 0.25
    p = fit.predict(g)
    assert rfit.auc(y, p) > 0.85
    assert rfit.auc(y, p) == pytest.approx(rfit.auc(y, g @ true), abs=0.01)


def test_fit_needs_both_classes():
    with pytest.raises(ParameterError, match="both"):
        rfit.fit_logit(np.zeros((5, 2)), np.ones(5))


def test_group_folds_never_leak():
    groups = np.array(["a", "a", "b", "seed-0", "seed-0", "seed-1", "c", "b"])
    folds = rfit.group_folds(groups)
    assert len(folds) == 5
    tested = []
    for train, test in folds:
        assert set(groups[train]).isdisjoint(set(groups[test]))
        assert len(set(groups[test])) == 1
        assert len(train) + len(test) == len(groups)
        tested += list(test)
    assert sorted(tested) == list(range(len(groups)))


def test_corpus_groups_dems_and_seeds(tiny_corpus, tiny_spec):
    c = tiny_corpus
    assert set(c["category"]) == {"RG", "RF", *tiny_spec.kinds}
    assert {"SP", "SR", "SM", "ST", "SF", "SC", "XN"} <= set(tiny_spec.kinds)
    real = c[c.real == 1]
    assert set(real["group"]) == {"boulder_creek", "jacksboro_fault"}
    synth = c[c.real == 0]
    # every kind of one seed (the eroded ones start from that seed's SP terrain) is one group
    assert synth.groupby("group")["category"].nunique().eq(len(tiny_spec.kinds)).all()
    assert set(synth["group"]) == {"seed-0", "seed-1"}
    fr = c[[f"frac_{n}" for n in PAPER_ORDER]].to_numpy()
    np.testing.assert_allclose(fr.sum(axis=1), 1.0)
    # out-of-fold predictions come from models that never saw the window's group
    f, sub = c[c.search == 3], None
    sub = f.reset_index(drop=True)
    g = rfit.normalization().apply(sub[[f"frac_{n}" for n in PAPER_ORDER]].to_numpy())
    for train, test in rfit.group_folds(sub["group"]):
        assert set(sub.group[train]).isdisjoint(set(sub.group[test]))
    p = rfit.oof_predict(g, sub.real.to_numpy(), sub.group.to_numpy(), C=1.0)
    assert np.isfinite(p).all() and ((p >= 0) & (p <= 1)).all()


def test_window_fractions_skip_mostly_null_windows():
    forms = np.full((64, 64), 6, dtype=np.uint8)
    forms[:32, :32] = 0  # a NULL quadrant
    forms[40:, 40:] = 9
    wins = window_fractions(forms, 32, 32, min_valid=0.5, min_side=16)
    assert {(r, c) for r, c, _, _ in wins} == {(0, 32), (32, 0), (32, 32)}
    frac = dict(((r, c), f) for r, c, _, f in wins)[(32, 32)]
    assert frac[PAPER_ORDER.index("valley")] == pytest.approx(24 * 24 / 32**2)
    assert window_fractions(forms, 128, 64, min_valid=0.5, min_side=80) == []


def test_train_end_to_end_writes_model_and_report(tiny_corpus, tiny_spec, tmp_path):
    from ptrmgeo.realism.report import write_report
    from ptrmgeo.realism.train import train

    res = train(tiny_spec, corpus=tiny_corpus, name="realism-tiny")
    m = res.model
    assert m.link == "logistic" and m.normalization.kind == "logratio"
    prov = m.provenance
    assert prov["windows"]["real_groups"] == ["boulder_creek", "jacksboro_fault"]
    assert {"search 3", "search 10", "search 3 + 10"} == set(prov["cv"]["candidates"])
    assert sum(v["shipped"] for v in prov["cv"]["candidates"].values()) == 1
    assert m.geomorphon["search"] in (3, 10)
    assert len(prov["real_reference"]["fractions"]) == prov["windows"]["real"]
    rep = write_report(res, tmp_path / "rep.md")
    text = rep.read_text()
    assert "nested AUC" in text and "Limits" in text
    for fig in ("rep_roc.png", "rep_calibration.png", "rep_categories.png"):
        assert (tmp_path / fig).stat().st_size > 1000


def test_shipped_model_loads_and_documents_itself():
    m = PTRMModel.load("realism-v1")
    assert m.link == "logistic"
    assert m.resolution == 200.0
    assert m.normalization.kind == "logratio" and m.normalization.eps > 0
    prov = m.provenance
    assert prov["cv"]["candidates"][prov["cv"]["chosen"]]["nested_auc"] > 0.8
    assert prov["windows"]["real"] >= 50 and prov["windows"]["synthetic"] >= 100
    assert set(prov["corpus"]["kinds"]) == {"SP", "SR", "SM", "ST", "SF", "SC", "XN"}
    # stacked settings: features of every setting, a reference window has 10 per setting
    assert len(m.feature_names) == 9 * (1 + len(m.stack))
    assert len(prov["real_reference"]["fractions"][0]) == m.n_fractions


def test_real_training_window_scores_high_plane_and_noise_low():
    dem = prepared_real(CorpusSpec(), "N42E001.hgt")
    window = dem.isel(y=slice(0, 128), x=slice(64, 192))
    assert _score(window) > 0.8
    yy, xx = np.mgrid[0:128, 0:128]
    assert _score(_dem(xx * 20.0)) < 0.05  # tilted plane
    assert _score(_dem(np.full((128, 128), 300.0))) < 0.05  # level plane
    # white noise at a seed and amplitude not in the training corpus (XN: sd 5..500 m)
    noise = np.random.default_rng(12345).normal(0.0, 80.0, (128, 128)) + 500.0
    assert _score(_dem(noise)) < 0.5
    # Perlin noise (SP) at an unseen seed
    from ptrmgeo.synth.api import synth

    assert _score(synth("SP", size=256, cell=200.0, seed=987)) < 0.5


def test_model_file_round_trips_and_old_files_load(tmp_path):
    m = PTRMModel.load("realism-v1")
    path = m.to_json(tmp_path / "m.json")
    back = PTRMModel.load(path)
    assert back.to_dict() == m.to_dict()
    f = np.hstack([np.random.default_rng(k).dirichlet(np.ones(10), size=20)
                   for k in range(1 + len(m.stack))])
    np.testing.assert_allclose(back.score_array(f), m.score_array(f))
    s = m.score_array(f)
    assert ((s > 0) & (s < 1)).all()
    np.testing.assert_allclose(s, 1 / (1 + np.exp(-m.linear_predictor(f))))
    # a file written before the link field existed is an identity-link model
    d = PTRMModel.preset("paper-eq1").to_dict()
    d.pop("link")
    d.pop("stack")
    f = f[:, :10]
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = PTRMModel.load(tmp_path / "old.json")
    assert old.link == "identity"
    np.testing.assert_allclose(old.score_array(f), PTRMModel.preset("paper-eq1").score_array(f))
    d["link"] = "probit"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(InputError, match="link"):
        PTRMModel.load(tmp_path / "bad.json")


def test_score_cli_writes_realism_and_diagnosis_columns(dems, tmp_path):
    out = tmp_path / "s.csv"
    code = main(["-q", "score", str(dems / BOULDER), str(dems / JACKSBORO), "--out", str(out),
                 "--diagnose"])
    assert code == 0
    df = pd.read_csv(out)
    assert df["realism"].between(0, 1).all() and (df["realism_model"] == "realism-v1").all()
    assert df["diagnosis"].str.len().gt(10).all()
    # the paper column is still the paper preset's
    assert (df["model"] == "paper-eq1").all()
    # the realism column equals scoring with the realism model directly
    direct = ptrm(str(dems / BOULDER), model="realism-v1").score
    assert df.loc[0, "realism"] == pytest.approx(direct, rel=1e-9)
    out2 = tmp_path / "s2.csv"
    assert main(["-q", "score", str(dems / BOULDER), "--out", str(out2), "--model",
                 "realism-v1", "--realism-model", "none"]) == 0
    d2 = pd.read_csv(out2)
    assert d2.loc[0, "ptrm"] == pytest.approx(direct, rel=1e-6) and d2["realism"].isna().all()
    # a DEM too small for the realism model's search 10 keeps its paper score and says why
    out3 = tmp_path / "s3.csv"
    assert main(["-q", "score", str(dems / "aster30m_mongon_peru.tif"), "--out", str(out3)]) == 0
    d3 = pd.read_csv(out3)
    assert d3.loc[0, "status"] == "ok" and np.isfinite(d3.loc[0, "ptrm"])
    assert np.isnan(d3.loc[0, "realism"]) and "realism not computed" in d3.loc[0, "notes"]


def test_map_cli_accepts_the_realism_model(dems, tmp_path):
    import rasterio

    out = tmp_path / "m.tif"
    assert main(["-q", "map", str(dems / JACKSBORO), str(out), "--model", "realism-v1",
                 "--window", "64", "--step", "32"]) == 0
    with rasterio.open(out) as f:
        v = f.read(1)
    v = v[np.isfinite(v)]
    assert v.size and ((v >= 0) & (v <= 1)).all()


def test_single_setting_realism_file_reuses_the_paper_run(tiny_corpus, tiny_spec, dems,
                                                          tmp_path):
    from dataclasses import replace

    from ptrmgeo.realism.train import train

    spec = replace(tiny_spec, searches=(3,))
    model = train(spec, corpus=tiny_corpus, name="realism-s3", sensitivity_eps=()).model
    assert model.stack == [] and model.geomorphon["search"] == 3
    path = model.to_json(tmp_path / "r3.json")
    out = tmp_path / "s.csv"
    assert main(["-q", "score", str(dems / JACKSBORO), "--out", str(out), "--realism-model",
                 str(path), "--diagnose"]) == 0
    row = pd.read_csv(out).iloc[0]
    direct = ptrm(str(dems / JACKSBORO), model=path)
    assert row["realism"] == pytest.approx(direct.score, rel=1e-9)
    assert row["realism_model"] == "realism-s3" and isinstance(row["diagnosis"], str)


def test_stacked_model_needs_a_dem_not_forms(tmp_path):
    import rioxarray  # noqa: F401

    forms = (_dem(np.zeros((64, 64))).astype(np.uint8) + 6).rio.write_nodata(0)
    forms.attrs.pop("_FillValue", None)
    path = tmp_path / "forms.tif"
    forms.rio.to_raster(path)
    with pytest.raises(ParameterError, match="not a forms raster"):
        ptrm(str(path), model="realism-v1")
    assert main(["-q", "map", str(path), str(tmp_path / "m.tif"), "--model", "realism-v1"]) != 0
