"""realism-v3: terrain features, typicality, the new fake families, the open-set model."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.errors import InputError
from ptrmgeo.ptrm.model import DEFAULT_MODEL, PTRMModel
from ptrmgeo.ptrm.terrain import (
    NAMES,
    TerrainFeatureError,
    TerrainSample,
    col,
    dem_terrain_features,
    terrain_features,
)
from ptrmgeo.ptrm.typicality import Stacker, Typicality
from ptrmgeo.synth import constructions

CELL = 200.0


def _fbm(n: int, seed: int, beta: float = 3.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return constructions._spectral(rng, n, beta) * 300.0 + 1000.0


# -- terrain features ---------------------------------------------------------------------

def test_scale_dependence_of_noise_fractal_and_plane():
    rng = np.random.default_rng(1)
    noise = terrain_features(rng.normal(0, 20, (128, 128)), CELL)
    frac = terrain_features(_fbm(128, 2, beta=3.0), CELL)  # Hurst 0.5
    yy, xx = np.mgrid[0:128, 0:128]
    plane = terrain_features(3.0 * xx + 1.0 * yy, CELL)
    assert abs(noise["hurst_s"]) < 0.05 and abs(noise["hurst_l"]) < 0.05
    assert 0.3 < frac["hurst_s"] < 0.7
    assert plane["hurst_s"] == pytest.approx(1.0, abs=1e-6)
    assert noise["pits"] > frac["pits"]  # white noise is full of closed depressions


def test_inverting_terrain_flips_the_curvature_asymmetry():
    from ptrmgeo.synth.api import synth

    z = synth("SF", size=128, cell=CELL, seed=1).values.astype(float)
    up, down = terrain_features(z, CELL), terrain_features(z.max() - z, CELL)
    assert np.sign(up["curv_skew4"]) == -np.sign(down["curv_skew4"])
    assert up["curv_skew4"] == pytest.approx(-down["curv_skew4"], rel=1e-6)
    assert up["pits"] < down["pits"]  # an eroded landscape drains; upside down it ponds


def test_voids_are_outlets_not_pits():
    z = _fbm(128, 3)
    holed = z.copy()
    holed[40:60, 40:60] = np.nan
    f = terrain_features(holed, CELL)
    assert set(f) == set(NAMES) and all(np.isfinite(list(f.values())))


@pytest.mark.parametrize("z, why", [
    (np.full((128, 128), 5.0), "no relief"),
    (np.full((128, 128), np.nan), "valid cells"),
    (np.ones((20, 20)), "valid cells"),
])
def test_undefined_terrain_features_say_why(z, why):
    with pytest.raises(TerrainFeatureError, match=why):
        terrain_features(z, CELL, source="x.tif")
    assert issubclass(TerrainFeatureError, InputError)


# -- typicality -----------------------------------------------------------------------------

def test_typicality_is_calibrated_on_held_out_regions_and_round_trips():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(10), 60)
    centres = rng.normal(0, 1, (10, 4))
    g = centres[groups] + rng.normal(0, 1, (600, 4))
    typ = Typicality.fit(g, groups)
    # new points drawn like a new region: about uniform p-values
    new = rng.normal(0, 1, (1, 4)) + rng.normal(0, 1, (400, 4))
    t = typ(new)
    assert 0.3 < float(np.mean(t)) < 0.7
    assert float(np.mean(t < 0.05)) < 0.15
    far = typ(np.full((1, 4), 12.0))
    assert far[0] < 1e-4  # the tail keeps falling beyond the calibration
    again = Typicality.from_dict(typ.to_dict(digits=10))
    np.testing.assert_allclose(again(new), t, rtol=1e-6)


def test_stacker_pulls_atypical_terrain_down():
    st = Stacker(a0=0.0, a1=1.0, b0=10.0, b1=2.0)
    assert st(np.array([8.0]), np.array([-20.0]))[0] < 0.01
    assert st(np.array([8.0]), np.array([-0.5]))[0] > 0.99


def test_the_tempered_stacker_trusts_the_discriminator_less_on_atypical_terrain():
    st = Stacker(a0=0.5, a1=1.5, b0=12.0, b1=3.0, c=0.4)
    eta = np.linspace(-30, 30, 121)
    for lt in (0.0, -1.0, -3.0, -8.0):  # P grows with eta at every typicality
        assert np.all(np.diff(st(eta, np.full_like(eta, lt))) >= 0)
    typical, atypical = st(np.array([-4.0, -4.0]), np.log([1.0, 0.05]))
    assert typical < atypical < 1 / (1 + np.exp(-0.5))  # shrunk towards the prior
    again = Stacker.from_dict(st.to_dict())
    assert again == st and again.form == "tempered"
    old = {k: v for k, v in Stacker(0.1, 0.8, 12.0, 3.0).to_dict().items()}
    assert "c" not in old and Stacker.from_dict(old).form == "gate"


def test_the_stacker_fit_recovers_a_tempered_gate():
    rng = np.random.default_rng(3)
    truth = Stacker(a0=0.5, a1=1.2, b0=10.0, b1=2.5, c=0.5)
    eta = rng.normal(0, 3, 6000)
    lt = -rng.exponential(1.5, 6000)
    y = (rng.random(6000) < truth(eta, lt)).astype(float)
    fit = Stacker.fit(eta, lt, y, np.ones(6000), form="tempered")
    assert fit.c == pytest.approx(0.5, abs=0.2) and fit.a1 == pytest.approx(1.2, abs=0.3)
    assert Stacker.fit(eta, lt, y, np.ones(6000)).c == 0.0  # the plain gate by default


# -- fake families --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", sorted(constructions.FAMILIES))
def test_every_family_is_deterministic_and_finite(kind):
    a = constructions.make(kind, 64, CELL, 3)
    b = constructions.make(kind, 64, CELL, 3)
    assert a.shape == (64, 64) and a.dtype == np.float32
    assert np.isfinite(a).all() and np.ptp(a) > 0
    np.testing.assert_array_equal(a, b)


def test_transforms_of_real_terrain_keep_voids():
    z = _fbm(96, 4)
    z[:10] = np.nan
    for kind, fn in constructions.TRANSFORMS.items():
        for seed in range(4):
            out = fn(z, seed)
            assert np.isnan(out[:10]).all() and np.isfinite(out[10:]).all(), (kind, seed)


# -- a whole DEM's terrain features: windows of the training size -------------------------

def test_a_large_dem_takes_its_terrain_features_from_spread_training_size_windows():
    z = _fbm(400, 5)
    z[:, :150] = np.nan  # a third of it sea: windows mostly at sea are not candidates
    sample = TerrainSample(window=128, windows=4)
    boxes = list(sample.boxes(np.isfinite(z)))
    assert all(wy == wx == 128 for _, _, wy, wx in boxes)
    assert all(np.isfinite(z[r:r + 128, c:c + 128]).mean() >= 0.5 for r, c, _, _ in boxes)
    assert len({(r, c) for r, c, _, _ in boxes}) == len(boxes) >= 4
    got = dem_terrain_features(z, CELL, sample=sample)
    per = [terrain_features(z[r:r + 128, c:c + 128], CELL) for r, c, _, _ in boxes[:4]]
    assert got == {k: float(np.median([f[k] for f in per])) for k in NAMES}
    # the first windows are spread out: the first two do not share a side
    (r0, c0, _, _), (r1, c1, _, _) = boxes[:2]
    assert np.hypot(r0 - r1, c0 - c1) > 128


def test_a_dem_no_larger_than_a_window_is_its_own_window():
    z = _fbm(128, 6)[:100, :120]
    assert dem_terrain_features(z, CELL, sample=TerrainSample()) == terrain_features(z, CELL)


def test_a_window_that_cannot_be_measured_is_replaced_and_a_flat_dem_still_says_why():
    z = _fbm(256, 7)
    z[:128, :128] = 500.0  # one flat quadrant: no relief there
    f = dem_terrain_features(z, CELL, sample=TerrainSample(windows=4))
    assert all(np.isfinite(list(f.values())))
    with pytest.raises(TerrainFeatureError, match="no relief"):
        dem_terrain_features(np.full((300, 300), 5.0), CELL, sample=TerrainSample())


def test_v3_scores_a_dem_with_the_sample_it_was_trained_with(dems):
    import ptrmgeo
    from ptrmgeo.ptrm.prepare import prepare_dem

    m = PTRMModel.load("realism-v3")
    assert m.sample == TerrainSample(window=m.provenance["corpus"]["window"],
                                     windows=m.provenance["corpus"]["terrain_windows"],
                                     min_valid=m.provenance["corpus"]["min_valid"])
    path = dems / "srtm3_N27E088_kangchenjunga.tif"
    res = ptrmgeo.ptrm(path)
    from ptrmgeo.io.dem import open_dem

    z = prepare_dem(open_dem(str(path)).load()).values
    want = dem_terrain_features(z, m.resolution, sample=m.sample)
    assert res.terrain.to_dict() == {col(k): want[k] for k in m.terrain}


def test_packaged_models_are_read_once_but_each_load_is_its_own_model():
    a, b = PTRMModel.load("realism-v3"), PTRMModel.load("realism-v3")
    a.coefficients["tf_pits"] = 99.0
    assert b.coefficients["tf_pits"] != 99.0
    assert PTRMModel.load("realism-v3").coefficients == b.coefficients


# -- the shipped model ------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["realism-v2", "realism-v3"])
def test_shipped_models_record_the_corpus_recipe_of_every_fake(name):
    """The recipe of every fake in the model file is what the corpus builds today, and the
    landscape-evolution fakes give every generator parameter: a new generator default
    (issue 28) cannot change the training fakes."""
    from ptrmgeo.realism.corpus import synth_recipe
    from ptrmgeo.synth.api import KINDS

    for fake in PTRMModel.load(name).provenance["fakes"]:
        rec = synth_recipe(fake["kind"], fake["seed"])
        assert {k: v for k, v in fake.items() if k != "sha256_heights"} == rec
        if fake["kind"] in ("ST", "SF", "SC"):
            assert set(rec["params"]) == {p.name for p in KINDS[fake["kind"]].params}


def test_a_landscape_evolution_fake_regenerates_to_its_recorded_heights():
    """SF seed 1 of the corpus (512² cells) hashes as recorded in realism-v3 (about 10 s)."""
    from ptrmgeo.realism.corpus import CorpusSpec, _hash, prepared_synth

    fake = next(f for f in PTRMModel.load("realism-v3").provenance["fakes"]
                if (f["kind"], f["seed"]) == ("SF", 1))
    assert _hash(prepared_synth(CorpusSpec(), "SF", 1)) == fake["sha256_heights"]


def test_v3_is_the_default_and_carries_its_parts():
    m = PTRMModel.load(DEFAULT_MODEL)
    assert DEFAULT_MODEL == "realism-v3" and m.open_set and m.link == "logistic"
    cv = m.provenance["cv"]
    assert cv["chosen"] in cv["candidates"]
    fams = cv["candidates"][cv["chosen"]]["family_mean"]
    assert len(fams) >= 17  # the six categories, three noises, nine new families
    assert PTRMModel.load("realism-v2").provenance["cv"]["chosen"]  # v2 stays selectable


def test_v3_scores_real_terrain_real_and_says_how_typical(dems):
    import ptrmgeo

    res = ptrmgeo.ptrm(dems / "srtm3_N27E088_kangchenjunga.tif")
    assert res.model == "realism-v3"
    assert 0.0 < res.score < 1.0 and res.score >= 0.5
    assert res.typicality is not None and 0.0 < res.typicality <= 1.0
    row = res.to_row()
    assert row["typicality"] == res.typicality
    assert all(col(k) in row for k in PTRMModel.load("realism-v3").terrain)


def test_v3_calls_constructions_it_never_saw_fake():
    """Constructions unlike every training family: a terraced cone field, speckle on a
    plain at 2 m, a checkerboard of plateaus."""
    import ptrmgeo
    from ptrmgeo.synth.grid import to_dataarray

    n = 160
    yy, xx = np.mgrid[0:n, 0:n].astype(float)
    rng = np.random.default_rng(11)
    cases = {
        "terraced cones": np.floor(np.maximum(0, 80 - np.hypot((yy % 80) - 40,
                                                               (xx % 80) - 40)) / 8) * 40.0,
        "speckled plain": 120.0 + rng.normal(0, 2.0, (n, n)),
        "plateau checkerboard": 300.0 * ((yy // 32 + xx // 32) % 2)
        + rng.normal(0, 3.0, (n, n)),
    }
    for name, z in cases.items():
        dem = to_dataarray(z.astype(np.float32), CELL, kind="test", seed=0, params={},
                           relief=(float(z.min()), float(z.max())))
        res = ptrmgeo.ptrm(dem)
        assert res.score < 0.5, (name, res.score, res.typicality)


def test_flat_dem_is_a_row_with_the_reason(tmp_path):
    import rasterio
    from rasterio.transform import from_origin

    from ptrmgeo.cli import main

    path = tmp_path / "flat.tif"
    with rasterio.open(path, "w", driver="GTiff", width=128, height=128, count=1,
                       dtype="float32", crs="EPSG:32633",
                       transform=from_origin(500000, 5000000, 200, 200)) as ds:
        ds.write(np.full((1, 128, 128), 7.0, dtype=np.float32))
    out = tmp_path / "scores.csv"
    # the batch goes on and writes the row; the exit status says a DEM failed
    assert main(["-q", "score", str(path), "--out", str(out)]) == 1
    row = pd.read_csv(out).iloc[0]
    assert row["status"] != "ok"
    assert "relief" in row["error"] or "flat" in row["error"]


def test_a_plain_with_rivers_is_told_from_a_plain_of_speckle(dems):
    """Dallas-Fort Worth (a prairie with rivers) against white noise of 3 m on a plain: nearly
    the same flat, shoulder and footslope shares, but only one of them drains."""
    import warnings

    import ptrmgeo
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.ptrm.prepare import prepare_dem
    from ptrmgeo.synth.grid import to_dataarray

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = prepare_dem(open_dem(str(dems / "hydrosheds3_dfw_texas.tif")), target_res=CELL)
        rivers = ptrmgeo.ptrm(plain, resample=False)
        z = plain.values.astype(float)
        speckle = np.nanmean(z) + np.random.default_rng(5).normal(0.0, 3.0, z.shape)
        noise = ptrmgeo.ptrm(to_dataarray(speckle.astype(np.float32), CELL, kind="test", seed=0,
                                          params={}, relief=(0.0, 1.0)), resample=False)
    for cls in ("flat", "shoulder", "footslope"):
        assert abs(rivers.fractions[cls] - noise.fractions[cls]) < 0.08, cls
    assert noise.terrain[col("pits")] > rivers.terrain[col("pits")] + 2.0  # logit of share
    assert noise.score < 0.01 < 0.3 < rivers.score
    assert noise.typicality < 0.01 and any("outside what the model knows" in n
                                           for n in noise.notes)


def _as_dem(z: np.ndarray):
    from ptrmgeo.synth.grid import to_dataarray

    z = np.asarray(z, np.float32)
    return to_dataarray(z, CELL, kind="X", seed=0, params={},
                        relief=(float(np.nanmin(z)), float(np.nanmax(z))))


def test_v3_keeps_real_terrain_real_when_it_is_turned_or_mirrored(dems):
    import ptrmgeo
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.ptrm.prepare import prepare_dem

    z = prepare_dem(open_dem(str(dems / "srtm3_jacksboro_fault_tennessee.tif")).load()).values
    base = ptrmgeo.ptrm(_as_dem(z)).score
    for turned in (z[:, ::-1], z[::-1, :], np.rot90(z)):
        s = ptrmgeo.ptrm(_as_dem(turned)).score
        assert s >= 0.5 and abs(s - base) < 0.05


def test_v3_calls_constructions_of_no_training_family_fake():
    import ptrmgeo

    n = 256
    yy, xx = np.mgrid[0:n, 0:n] * 1.0
    rng = np.random.default_rng(11)
    eggbox = 300 * np.sin(xx / 40) * np.sin(yy / 55) + 1000 + rng.normal(0, 3, (n, n))
    hills = np.full((n, n), 500.0)
    for _ in range(80):
        cy, cx = rng.uniform(0, n, 2)
        s, h = rng.uniform(5, 30), rng.uniform(50, 400)
        hills += h * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * s * s))
    for z in (eggbox, hills):
        assert ptrmgeo.ptrm(_as_dem(z)).score < 0.05
