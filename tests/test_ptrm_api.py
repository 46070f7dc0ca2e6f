"""ptrm(): forms in, score and fractions out; DEMs through prepare + geomorphons."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.api import ptrm
from ptrmgeo.ptrm.model import PTRMModel

HAVE_GEOMORPHONS = importlib.util.find_spec("ptrmgeo.geomorphon.api") is not None
DEMS = Path(__file__).resolve().parents[1] / "catalogs" / "dems"


def _forms(values, res=200.0):
    ny, nx = values.shape
    f = xr.DataArray(np.asarray(values, dtype=np.uint8), dims=("y", "x"),
                     coords={"y": 1e6 - res * (np.arange(ny) + 0.5),
                             "x": res * (np.arange(nx) + 0.5)})
    return f.rio.write_crs("EPSG:32633").rio.write_transform(Affine(res, 0, 0, 0, -res, 1e6))


def test_ptrm_of_forms_matches_model_on_fractions(rng):
    values = rng.integers(0, 11, size=(512, 512))
    res = ptrm(_forms(values), model="paper-eq1")
    counts = np.bincount(values.ravel(), minlength=11)[1:]
    assert res.parameters["n_valid"] == counts.sum()
    assert res.fractions["slope"] == pytest.approx(counts[5] / counts.sum())
    model = PTRMModel.preset("paper-eq1")
    assert res.score == pytest.approx(model.score(res.fractions))
    assert list(res.fractions.index) == list(PAPER_ORDER)
    row = res.to_row()
    assert row["ptrm"] == res.score and row["frac_valley"] == res.fractions["valley"]
    assert res.notes == []  # 512 x 512 at 200 m: the calibrated setting


def test_ptrm_warns_in_notes_off_scale_and_rejects_bad_input(rng):
    res = ptrm(_forms(rng.integers(1, 11, size=(50, 50)), res=30.0), model="paper-eq1")
    assert any("calibrated at 200 m" in n for n in res.notes)
    assert any("far from the calibrated" in n for n in res.notes)
    with pytest.raises(ParameterError, match="sea_level"):
        ptrm(_forms(np.ones((20, 20))), sea_level=0.0, model="paper-eq1")
    with pytest.raises(InputError, match="no valid"):
        ptrm(_forms(np.zeros((20, 20))), model="paper-eq1")
    # the default model needs geomorphons at two radii: a forms raster has one
    with pytest.raises(ParameterError, match="paper-eq1"):
        ptrm(_forms(np.ones((20, 20))))
    with pytest.raises(InputError):
        ptrm(np.zeros((3, 3)))


@pytest.mark.skipif(not HAVE_GEOMORPHONS, reason="ptrmgeo.geomorphons not available yet")
def test_ptrm_of_a_real_dem_end_to_end():
    res = ptrm(DEMS / "srtm3_jacksboro_fault_tennessee.tif")
    assert res.parameters["input"] == "dem" and res.parameters["search"] == 3
    assert "azimuthal equidistant" in res.parameters["prepare"]
    assert res.fractions.sum() == pytest.approx(1.0)
    # same forms -> same fractions as the frozen reference member built from this DEM
    from ptrmgeo.ptrm.model import load_reference

    member = next(m for m in load_reference()["members"]
                  if m["id"] == "srtm3_jacksboro_fault_tennessee")
    np.testing.assert_allclose(res.fractions.to_numpy(),
                               pd.Series(member["fractions"])[list(PAPER_ORDER)].to_numpy(),
                               atol=1e-12)


def test_one_geomorphon_value_from_the_cli_options_to_the_rows(tmp_path, caplog):
    """A GeomorphonParams, a mapping of overrides and keywords give the same forms; a
    results table stores the difference from the model's setting (``{}`` at its own)."""
    import json

    from ptrmgeo.params import GeomorphonParams
    from ptrmgeo.pipeline.score import score_catalog

    dem = DEMS / "srtm3_jacksboro_fault_tennessee.tif"
    p = GeomorphonParams(search=10, flat=2)
    one = ptrm(dem, model="paper-eq1", geomorphon=p)
    assert one.geomorphon == p and one.parameters["search"] == 10
    for other in (ptrm(dem, model="paper-eq1", search=10, flat=2),
                  ptrm(dem, model="paper-eq1", geomorphon={"search": 10, "flat": 2})):
        assert other.geomorphon == p
        pd.testing.assert_series_equal(other.fractions, one.fractions)
    with pytest.raises(ParameterError, match="unknown geomorphon parameter.*radius"):
        ptrm(dem, model="paper-eq1", radius=3)
    own = PTRMModel.load("paper-eq1").geomorphon
    for geomorphon, stored in ((p, {"search": 10, "flat": 2.0}), (None, {}), (own, {})):
        out = tmp_path / f"s{len(stored)}.csv"
        score_catalog([dem], out, model="paper-eq1", realism=None, geomorphon=geomorphon)
        row = pd.read_csv(out).iloc[0]
        assert json.loads(row["settings"])["geomorphon"] == stored
        assert row["search"] == (10 if stored else 3) and row["status"] == "ok"
