"""Realism model: corpus, grouped CV, training, the shipped model and its commands."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.api import ptrm
from ptrmgeo.ptrm.model import DEFAULT_MODEL, PTRMModel
from ptrmgeo.realism import fit as rfit
from ptrmgeo.realism.corpus import (
    CorpusSpec,
    build_corpus,
    check_entry,
    real_entries,
    window_fractions,
)
from ptrmgeo.synth.grid import to_dataarray

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "catalogs" / "dems"
BOULDER = "srtmgl3_boulder_creek_colorado.tif"
JACKSBORO = "srtm3_jacksboro_fault_tennessee.tif"
#: real DEMs of the corpus that are also bundled in the repository (same bytes)
TINY_DEMS = ("boulder_creek", "jacksboro_fault", "dallas_fort_worth")
FIXTURE = Path(__file__).with_name("data") / "realism_windows_small.csv.gz"


def _dem(z: np.ndarray):
    return to_dataarray(np.asarray(z, dtype=np.float32), 200.0, kind="test", seed=0, params={},
                        relief=(0.0, 1.0))


def _score(dem, model=DEFAULT_MODEL) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ptrm(dem, model=model, resample=False).score


@pytest.fixture(scope="module")
def data_root(tmp_path_factory) -> Path:
    """A data root whose real/ holds the bundled copies of the tiny corpus's DEMs."""
    root = tmp_path_factory.mktemp("data")
    (root / "real").mkdir()
    for e in real_entries():
        if e.dem in TINY_DEMS:
            (root / "real" / e.file).symlink_to(BUNDLED / e.file)
    return root


@pytest.fixture(scope="module")
def tiny_spec(data_root) -> CorpusSpec:
    """Three small real DEMs, every fake kind at 2 seeds of 128 cells, 64-cell windows."""
    return CorpusSpec(window=64, step=32, synth_step=64, min_side=32, synth_size=128,
                      seeds=(0, 1), searches=(3, 10), dems=TINY_DEMS, data_root=str(data_root))


@pytest.fixture(scope="module")
def tiny_corpus(tiny_spec) -> pd.DataFrame:
    return build_corpus(tiny_spec)


def test_fit_recovers_a_known_decision_rule():
    rng = np.random.default_rng(0)
    g = rng.normal(size=(400, 3))
    y = (g[:, 0] - 2 * g[:, 1] + 0.3 * rng.normal(size=400) > 0).astype(int)
    fit = rfit.fit_logit(g, y, C=100.0)
    assert fit.coef[0] > 0 > fit.coef[1] and abs(fit.coef[2]) < 0.3 * abs(fit.coef[1])
    assert rfit.auc(y, fit.predict(g)) > 0.97
    w = rfit.balanced_weights(y, np.zeros(400), np.arange(400))
    assert rfit.auc(y, rfit.fit_logit(g, y, C=100.0, weight=w).predict(g)) > 0.97


def test_fit_needs_both_classes():
    with pytest.raises(ParameterError, match="both"):
        rfit.fit_logit(np.zeros((5, 2)), np.ones(5))


def test_folds_keep_groups_whole_and_weights_balance_types_and_dems():
    groups = np.array(["a", "a", "b", "c", "c", "seed-0", "seed-1", "seed-2", "seed-1"])
    real = np.array([1, 1, 1, 1, 1, 0, 0, 0, 0])
    folds = rfit.fold_ids(groups, real, 2)
    for g in set(groups):
        assert len(set(folds[groups == g])) == 1
    assert folds[groups == "seed-2"][0] == 0 and folds[groups == "seed-1"][0] == 1
    for train, test in rfit.group_folds(groups):
        assert set(groups[train]).isdisjoint(groups[test])
    # type T1: DEM d1 (3 windows) and d2 (1 window); type T2: d3 (1 window)
    y = np.array([1, 1, 1, 1, 1, 0, 0])
    stratum = np.array(["T1", "T1", "T1", "T1", "T2", "SP", "SR"])
    unit = np.array(["d1", "d1", "d1", "d2", "d3", "f1", "f2"])
    w = rfit.balanced_weights(y, stratum, unit)
    assert w.mean() == pytest.approx(1.0)
    assert w[y == 1].sum() == pytest.approx(w[y == 0].sum())
    assert w[:4].sum() == pytest.approx(w[4])  # types equal
    assert w[:3].sum() == pytest.approx(w[3])  # DEMs equal within their type


def test_real_table_lists_all_46_dems_with_hashes():
    every = real_entries(used_only=False)
    assert len(every) == 46 and sum(e.use for e in every) == 40
    used = real_entries()
    assert {e.terrain for e in used} == {"glacial", "fluvial", "coastal", "basin_range",
                                         "plain", "coast_ranges"}
    assert all(len(e.sha256) == 64 for e in every)
    assert all(e.reason for e in every if not e.use)
    # adjacent California/Nevada tiles share region groups (grouped CV keeps them together)
    regions = {e.dem: e.region for e in used}
    assert regions["south_tahoe"] == regions["north_tahoe_reno"]
    assert regions["rocky_mountain_np"] == regions["boulder_creek"]


def test_missing_or_corrupt_corpus_entry_gives_one_clear_message(tmp_path):
    e = next(e for e in real_entries() if e.dem == "jacksboro_fault")
    with pytest.raises(InputError, match=r"entry 'jacksboro_fault': .* not found"):
        check_entry(e, tmp_path)
    (tmp_path / "real").mkdir()
    bad = bytearray((BUNDLED / e.file).read_bytes())
    bad[len(bad) // 2] ^= 0xFF
    (tmp_path / "real" / e.file).write_bytes(bytes(bad))
    with pytest.raises(InputError, match=r"entry 'jacksboro_fault': .* sha256 .*corrupt"):
        check_entry(e, tmp_path)
    # a table without the needed columns is named too
    table = tmp_path / "t.csv"
    table.write_text("file,folder\nx.tif,real\n")
    with pytest.raises(InputError, match="lacks columns"):
        real_entries(table)


def test_corpus_windows_groups_counts(tiny_corpus, tiny_spec):
    c = tiny_corpus
    win = c[c.scope == "window"]
    assert set(win.loc[win.real == 1, "group"]) == {"colorado_front_range", "tennessee", "texas"}
    fake = win[win.real == 0]
    assert set(fake["category"]) == set(tiny_spec.kinds)
    assert set(fake["group"]) == {"seed-0", "seed-1"}
    for s in tiny_spec.searches:
        n = c[[f"n_{k}@search{s}" for k in PAPER_ORDER]].sum(axis=1)
        assert (n >= tiny_spec.min_valid * tiny_spec.min_side ** 2).all()
        # same-class pairs never exceed valid pairs, valid pairs never exceed 2 per cell
        pairs = c[[f"pair_{k}@search{s}" for k in PAPER_ORDER]].sum(axis=1)
        assert (pairs <= c[f"pairs@search{s}"]).all() and (c[f"pairs@search{s}"] <= 2 * n).all()
    # one whole-DEM row per DEM
    assert c[c.scope == "dem"].groupby("dem").size().eq(1).all()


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
    from ptrmgeo.realism.train import train
    from ptrmgeo.reports.realism import write_report

    cands = (("search 3", (3,), ()), ("search 3 + 10", (3, 10), ()),
             ("search 3 + 10 + arrangement@3", (3, 10), (3,)))
    res = train(tiny_spec, corpus=tiny_corpus, name="realism-tiny", n_folds=2,
                candidates=cands)
    m = res.model
    assert m.link == "logistic" and m.normalization.kind == "logratio"
    prov = m.provenance
    assert {d["dem"] for d in prov["real_dems"]} == set(TINY_DEMS)
    assert all(len(d["sha256"]) == 64 for d in prov["real_dems"])
    assert set(prov["cv"]["candidates"]) == {c[0] for c in cands}
    assert sum(v["shipped"] for v in prov["cv"]["candidates"].values()) == 1
    cands_ = prov["cv"]["candidates"]
    # arrangement sets must beat the best geomorphon-only set by 0.01 held-out AUC to be
    # chosen; the chosen set is what the model scores
    arr = cands_["search 3 + 10 + arrangement@3"]
    plain = max(cands_["search 3"]["auc_all"], cands_["search 3 + 10"]["auc_all"])
    assert arr["arrangement_wins"] == (arr["auc_all"] > plain + 0.01)
    chosen = cands_[prov["cv"]["chosen"]]
    assert bool(chosen["arrangement"]) == arr["arrangement_wins"]
    assert m.arrangement == [chosen["searches"].index(s) for s in chosen["arrangement"]]
    assert len(prov["real_reference"]["fractions"][0]) == m.n_inputs
    assert set(prov["cv"]["logo"]) == set(tiny_spec.kinds)
    assert set(prov["cv"]["lotto"]) == {"glacial", "fluvial", "plain"}
    assert len(prov["real_reference"]["fractions"]) == prov["windows"]["real"]
    assert m.min_side == tiny_spec.min_side
    # the file is deterministic: a second run gives the same bytes
    again = train(tiny_spec, corpus=tiny_corpus, name="realism-tiny", n_folds=2,
                  candidates=cands).model
    assert json.dumps(again.to_dict()) == json.dumps(m.to_dict())
    rep = write_report(res, tmp_path / "rep.md")
    text = rep.read_text()
    assert "leave-one-terrain-type-out" in text and "Failure cases" in text
    # every placeholder is filled in (an f-prefix once went missing: issue 32)
    assert "{" not in text and "}" not in text
    assert f"{prov['windows']['fake']} fake from {len(tiny_spec.kinds)} kinds" in text
    for fig in ("rep_roc.png", "rep_calibration.png", "rep_categories.png"):
        assert (tmp_path / fig).stat().st_size > 1000


def test_realism_v2_still_loads_and_documents_itself():
    m = PTRMModel.load("realism-v2")
    assert m.name == "realism-v2" and not m.terrain and not m.open_set
    assert m.link == "logistic" and m.resolution == 200.0 and m.min_side == 64
    prov = m.provenance
    best = prov["cv"]["candidates"][prov["cv"]["chosen"]]
    assert best["real_dems_ge_0.5"] >= 0.9  # issue 14 target, held out
    assert len(prov["real_dems"]) == 40
    assert len(m.feature_names) == 9 * (1 + len(m.stack)) + 10 * len(m.arrangement)
    assert len(prov["real_reference"]["fractions"][0]) == m.n_inputs
    # the predecessor still loads
    assert PTRMModel.load("realism-v1").link == "logistic"


def test_shipped_model_held_out_figures_on_a_small_fixture():
    """Windows of 12 corpus DEMs (2 per terrain type) and of every fake at every seed, as
    counted by the shipped recipe (tests/data): the shipped features and C, refitted by the
    same grouped CV (whole regions and fake seeds held out), separate them as the model
    card says - on a fixture a tenth of the corpus, so with some margin."""
    from ptrmgeo.realism.corpus import NOISE_BASED, adjacency, fractions
    from ptrmgeo.realism.train import N_FOLDS, features

    m = PTRMModel.load("realism-v2")
    c = pd.read_csv(FIXTURE)
    searches = tuple(p["search"] for p in m.settings)
    arr = tuple(searches[i] for i in m.arrangement)
    g = features(c, searches, arr)
    y = c["real"].to_numpy()
    w = rfit.balanced_weights(y, c["terrain"].to_numpy(), c["dem"].to_numpy())
    folds = rfit.fold_ids(c["group"], y, N_FOLDS)
    p, _, _ = rfit.fold_predict(g, y, folds, weight=w, C=m.provenance["C"])
    noise = c["category"].isin(NOISE_BASED).to_numpy()
    assert rfit.auc(y, p) > 0.9
    assert rfit.auc(y[(y == 1) | noise], p[(y == 1) | noise]) > 0.93
    assert np.mean(p[y == 1] >= 0.5) > 0.8 and p[noise].mean() < 0.3
    # the shipped model itself scores the fixture's real windows real, the noise fake
    s = m.score_array(np.hstack([fractions(c, searches), adjacency(c, arr)]))
    assert np.mean(s[y == 1] >= 0.5) > 0.8 and s[noise].mean() < 0.25


def test_score_of_a_bundled_dem_reproduces_the_training_record(dems):
    m = PTRMModel.load("realism-v2")
    r = ptrm(dems / JACKSBORO, model=m)
    assert r.score == pytest.approx(m.provenance["real_dem_scores"]["jacksboro_fault"]["fit"],
                                    abs=1e-4)


def test_planes_and_noise_score_low():
    yy, xx = np.mgrid[0:128, 0:128]
    rough = np.random.default_rng(0).normal(0.0, 1.0, (128, 128))
    assert _score(_dem(xx * 20.0 + rough)) < 0.05  # a tilted plane (slope everywhere)
    noise = np.random.default_rng(12345).normal(0.0, 80.0, (128, 128)) + 500.0
    assert _score(_dem(noise)) < 0.5  # white noise at an amplitude and seed not trained on
    from ptrmgeo.synth.api import synth

    assert _score(synth("SP", size=256, cell=200.0, seed=987)) < 0.5  # Perlin, unseen seed


def test_model_file_round_trips_and_old_files_load(tmp_path):
    m = PTRMModel.load("realism-v2")
    path = m.to_json(tmp_path / "m.json")
    back = PTRMModel.load(path)
    assert back.to_dict() == m.to_dict()
    f = np.hstack([np.random.default_rng(k).dirichlet(np.ones(10), size=20)
                   for k in range(1 + len(m.stack))])
    # adjacency shares of the arrangement settings: at most each class's coverage
    f = np.hstack([f] + [f[:, 10 * i:10 * (i + 1)] * np.random.default_rng(9).uniform(
        0.2, 1.0, (20, 10)) for i in m.arrangement])
    assert f.shape[1] == m.n_inputs
    np.testing.assert_allclose(back.score_array(f), m.score_array(f))
    s = m.score_array(f)
    assert ((s > 0) & (s < 1)).all()
    # a file written before the link field existed is an identity-link model
    d = PTRMModel.preset("paper-eq1").to_dict()
    d.pop("link")
    d.pop("stack")
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = PTRMModel.load(tmp_path / "old.json")
    assert old.link == "identity"
    d["link"] = "probit"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(InputError, match="link"):
        PTRMModel.load(tmp_path / "bad.json")
    # bad model files: one message naming the file each
    (tmp_path / "trunc.json").write_text(json.dumps(m.to_dict())[:200])
    with pytest.raises(InputError, match=r"trunc\.json: cannot read model JSON"):
        PTRMModel.load(tmp_path / "trunc.json")
    with pytest.raises(InputError, match=r"nope\.json: model file not found"):
        PTRMModel.load(tmp_path / "nope.json")
    e = m.to_dict()
    e["stack"] = [{"radius": 10}]
    (tmp_path / "stack.json").write_text(json.dumps(e))
    with pytest.raises(InputError, match=r"stack\.json: .*stacked setting"):
        PTRMModel.load(tmp_path / "stack.json")


def test_score_cli_default_is_realism_and_paper_is_one_option_away(dems, tmp_path):
    out = tmp_path / "s.csv"
    code = main(["-q", "score", str(dems / BOULDER), str(dems / JACKSBORO), "--out", str(out),
                 "--diagnose"])
    assert code == 0
    df = pd.read_csv(out)
    assert (df["model"] == DEFAULT_MODEL).all() and df["ptrm"].between(0, 1).all()
    np.testing.assert_allclose(df["realism"], df["ptrm"])
    assert df["diagnosis"].str.len().gt(10).all()
    direct = ptrm(str(dems / BOULDER)).score
    assert df.loc[0, "ptrm"] == pytest.approx(direct, rel=1e-9)
    out2 = tmp_path / "s2.csv"
    assert main(["-q", "score", str(dems / BOULDER), "--out", str(out2), "--model",
                 "paper-eq1"]) == 0
    d2 = pd.read_csv(out2)
    assert d2.loc[0, "model"] == "paper-eq1" and d2.loc[0, "realism"] == pytest.approx(direct)


def test_out_of_scale_rows(dems, tmp_path):
    out = tmp_path / "s.csv"
    code = main(["-q", "score", str(dems / "srtm30s_luxembourg.tif"),
                 str(dems / "aster30m_mongon_peru.tif"), str(dems / JACKSBORO), "--out", str(out)])
    assert code == 0  # out of scale is a result with its reason, not a failed run
    df = pd.read_csv(out)
    assert list(df["status"]) == ["out_of_scale", "out_of_scale", "ok"]
    assert "4.6x coarser" in df.loc[0, "error"] and "need at least 64" in df.loc[1, "error"]
    with pytest.raises(OutOfScaleError):
        ptrm(dems / "srtm30s_luxembourg.tif")


def test_map_cli_accepts_the_realism_model(dems, tmp_path):
    import rasterio

    out = tmp_path / "m.tif"
    assert main(["-q", "map", str(dems / JACKSBORO), str(out), "--window", "64",
                 "--step", "32"]) == 0
    with rasterio.open(out) as f:
        v = f.read(1)
    v = v[np.isfinite(v)]
    assert v.size and ((v >= 0) & (v <= 1)).all()


def test_stacked_model_needs_a_dem_not_forms(tmp_path):
    import rioxarray  # noqa: F401

    forms = (_dem(np.zeros((64, 64))).astype(np.uint8) + 6).rio.write_nodata(0)
    forms.attrs.pop("_FillValue", None)
    path = tmp_path / "forms.tif"
    forms.rio.to_raster(path)
    with pytest.raises(ParameterError, match="not a forms raster"):
        ptrm(str(path), model="realism-v2")
    assert main(["-q", "map", str(path), str(tmp_path / "m.tif")]) != 0
