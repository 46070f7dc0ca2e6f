"""rgeomorphon 0.4's PTRM convention: the ``paper-eq1-raw`` preset and ``edges="pad"``."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.ptrm.api import ptrm
from ptrmgeo.ptrm.edges import forms_with_edges, pad_nodata, pad_width
from ptrmgeo.ptrm.model import PTRMModel
from tests.gm_helpers import crop, write_dem

#: rgeomorphon's article "Terrain Realism (PTRM) and Structural Concordance": the
#: scorpion DEM's class proportions (search 7, flat 2) as printed to 4 decimals, and the
#: PTRM it reports for them, -0.2635349
SCORPION = {"flat": 0.3572, "peak": 0.0024, "ridge": 0.0422, "shoulder": 0.0992,
            "spur": 0.0524, "slope": 0.2650, "hollow": 0.0366, "footslope": 0.1102,
            "valley": 0.0341, "pit": 0.0008}


def test_raw_preset_reproduces_rgeomorphon_scorpion():
    model = PTRMModel.load("paper-eq1-raw")
    score = model.score(SCORPION)
    # the proportions are printed rounded (they sum to 1.0001): 4 decimals is what they hold
    assert round(score, 4) == -0.2635
    assert score == pytest.approx(-0.2635349, abs=5e-5)
    # the min-max preset with the same coefficients is on another scale entirely
    assert abs(PTRMModel.load("paper-eq1").score(SCORPION) - score) > 0.1


def test_raw_preset_is_eq1_on_plain_fractions(tmp_path):
    model = PTRMModel.load("paper-eq1-raw")
    eq1 = PTRMModel.load("paper-eq1")
    assert model.normalization.kind == "fraction"
    assert model.coefficients == eq1.coefficients
    assert (model.intercept, model.scale) == (-38.02, 69.96) == (eq1.intercept, eq1.scale)
    # all slope: the highest raw score there is, and negative
    assert model.score({**dict.fromkeys(SCORPION, 0.0), "slope": 1.0}) == pytest.approx(
        (-38.02 + 28.95) / 69.96)
    again = PTRMModel.from_json(model.to_json(tmp_path / "raw.json"))
    assert again.score(SCORPION) == model.score(SCORPION)
    with pytest.raises(ParameterError, match="raw fractions"):
        PTRMModel.preset("paper-eq1-raw", reference={"lo": {}, "hi": {}})


def test_raw_preset_scores_a_forms_raster():
    rng = np.random.default_rng(3)
    codes = rng.integers(1, 11, size=(40, 40)).astype(np.uint8)
    forms = xr.DataArray(codes, dims=("y", "x"))
    res = ptrm(forms, model="paper-eq1-raw")
    counts = np.bincount(codes.ravel(), minlength=11)[1:] / codes.size
    by_grass = dict(zip(SCORPION, counts, strict=True))  # SCORPION's keys are GRASS order
    assert res.score == pytest.approx(PTRMModel.load("paper-eq1-raw").score(by_grass))
    with pytest.raises(ParameterError, match="edges"):
        ptrm(forms, model="paper-eq1-raw", edges="pad")


@pytest.fixture(scope="module")
def volcano(dems):
    from ptrmgeo.io.dem import open_dem

    return open_dem(dems / "r_volcano_maungawhau.tif")


def test_pad_classifies_the_outer_ring_and_leaves_grass_mode_alone(volcano):
    from ptrmgeo.geomorphon.api import geomorphons

    grass = forms_with_edges(volcano, {"search": 3})
    assert np.array_equal(grass.values, geomorphons(volcano, search=3).values)
    assert (grass.values[0] == 0).all() and (grass.values[:, -1] == 0).all()
    padded = forms_with_edges(volcano, {"search": 3}, edges="pad")
    assert padded.shape == volcano.shape
    assert np.array_equal(padded["x"].values, volcano["x"].values)
    assert (padded.values > 0).all()  # no nodata in the volcano: every cell has a form
    # away from the edges (the reach of the rays and the row window) nothing changes
    r = 2 * 3 + 2
    assert np.array_equal(padded.values[r:-r, r:-r], grass.values[r:-r, r:-r])
    with pytest.raises(ParameterError, match="edges"):
        forms_with_edges(volcano, {"search": 3}, edges="reflect")


def test_pad_keeps_dask_lazy_and_identical(volcano):
    eager = forms_with_edges(volcano, {"search": 4}, edges="pad")
    lazy = forms_with_edges(volcano.chunk({"y": 40, "x": 30}), {"search": 4}, edges="pad")
    assert hasattr(lazy.data, "dask")
    assert np.array_equal(lazy.values, eager.values)


def test_ptrm_with_pad_counts_the_ring(volcano):
    grass = ptrm(volcano, model="paper-eq1-raw", resample=False)
    padded = ptrm(volcano, model="paper-eq1-raw", resample=False, edges="pad")
    n = volcano.size
    assert grass.parameters["n_valid"] == n - 2 * (87 + 61 - 2)
    assert padded.parameters["n_valid"] == n
    assert padded.parameters["edges"] == "pad" and "edges" not in grass.parameters
    assert any("padded" in note for note in padded.notes)
    assert padded.score != grass.score


def test_pad_equals_grass_on_the_nodata_padded_file(grass_oracle, dems, tmp_path):
    """edges="pad" is r.geomorphon itself on the DEM padded with nodata, then cropped."""
    src = crop(dems / "srtm30m_bigtujunga_utm11.tif", tmp_path / "bt.tif", 300, 200, 70, 60)
    from ptrmgeo.io.dem import open_dem

    dem = open_dem(src)
    params = {"search": 5, "skip": 1}
    rows, cols = pad_width(dem, params)
    padded = pad_nodata(dem, rows, cols)
    with rasterio.open(src) as s:
        t = s.transform
    path = write_dem(tmp_path / "padded.tif", padded.values.astype(np.float32),
                     crs="EPSG:32611", x0=t.c - cols * t.a, y0=t.f - rows * t.e,
                     dx=t.a, dy=-t.e, nodata=float("nan"))
    ref = grass_oracle(path, tmp_path / "g", "search=5", "skip=1")["forms"]
    ref = ref[rows:rows + dem.shape[0], cols:cols + dem.shape[1]]
    got = forms_with_edges(dem, params, edges="pad").values
    assert np.array_equal(got, ref)
    # and it is not GRASS on the unpadded DEM: the frame of skip + 1 = 2 cells is classified
    plain = forms_with_edges(dem, params).values
    assert (plain[:2] == 0).all() and (got[:2] > 0).all()
