"""The presets' min-max reference: aggregation, recipe, packaged file consistent with the code."""

from __future__ import annotations

import hashlib
import importlib.util

import numpy as np
import pytest
import xarray as xr

from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.ptrm.model import PTRMModel, load_reference
from ptrmgeo.ptrm.reference import (
    CorpusMember,
    build_reference,
    default_corpus,
    write_reference,
)
from tests.conftest import DEMS as BUNDLED_DEMS
from tests.conftest import REPO

HAVE_GEOMORPHONS = importlib.util.find_spec("ptrmgeo.geomorphon.api") is not None


def _quantile_forms(dem: xr.DataArray, params: dict) -> xr.DataArray:
    """Stand-in classifier (elevation deciles -> codes 1..10) to test the aggregation only."""
    z = dem.values
    valid = np.isfinite(z)
    edges = np.nanquantile(z, np.linspace(0, 1, 11)[1:-1])
    codes = np.where(valid, np.digitize(np.nan_to_num(z), edges) + 1, 0).astype(np.uint8)
    if "SP" in str(dem.attrs.get("source")):
        codes[valid & (codes == 10)] = 6  # make the members differ
    return xr.DataArray(codes, dims=("y", "x"))


def test_build_reference_min_max_and_recipe(tmp_path):
    corpus = [
        CorpusMember("boulder", "real", "RG", path=str(BUNDLED_DEMS /
                                                      "srtmgl3_boulder_creek_colorado.tif")),
        CorpusMember("sp", "synthetic", "SP",
                     synth={"kind": "SP", "size": 64, "cell": 200.0, "seed": 0}),
    ]
    ref = build_reference(corpus, forms_fn=_quantile_forms, engine="test")
    fr = np.array([[m["fractions"][n] for n in PAPER_ORDER] for m in ref["members"]])
    assert [ref["lo"][n] for n in PAPER_ORDER] == pytest.approx(fr.min(axis=0).tolist())
    assert [ref["hi"][n] for n in PAPER_ORDER] == pytest.approx(fr.max(axis=0).tolist())
    real = ref["members"][0]
    digest = hashlib.sha256((BUNDLED_DEMS / "srtmgl3_boulder_creek_colorado.tif")
                            .read_bytes()).hexdigest()
    assert real["sha256"] == digest and real["cells"] == [67, 86]
    assert len(ref["members"][1]["sha256"]) == 64  # hash of the generated heights
    assert ref["recipe"]["engine"] == "test" and ref["recipe"]["geomorphon"]["search"] == 3
    path = write_reference(ref, tmp_path / "ref.json")
    model = PTRMModel.preset("paper-eq2", reference=path)
    assert model.normalization.lo == ref["lo"]
    g = model.features(real["fractions"])
    assert ((g >= 0) & (g <= 1)).all() and ((g == 0) | (g == 1)).all()  # two members


def test_packaged_reference_matches_the_default_corpus():
    ref = load_reference()
    corpus = default_corpus(BUNDLED_DEMS)
    assert [m["id"] for m in ref["members"]] == [m.id for m in corpus]
    for member, spec in zip(ref["members"], corpus, strict=True):
        if spec.path:
            digest = hashlib.sha256(open(spec.path, "rb").read()).hexdigest()
            assert member["sha256"] == digest, member["id"]
        else:  # the recipe the member was generated with (LEM parameters given, issue 28)
            assert member["synth"] == spec.synth, member["id"]
        fr = np.array([member["fractions"][n] for n in PAPER_ORDER])
        assert fr.sum() == pytest.approx(1.0)
        assert all(ref["lo"][n] <= member["fractions"][n] <= ref["hi"][n] for n in PAPER_ORDER)
    assert {m["group"] for m in ref["members"]} == {"real", "synthetic"}
    assert ref["recipe"]["target_res"] == 200.0


@pytest.mark.skipif(not HAVE_GEOMORPHONS, reason="ptrmgeo.geomorphons not available yet")
def test_packaged_reference_reproduces_for_real_members():
    """ptrmgeo.geomorphons gives the packaged (GRASS-built) fractions for the small real DEMs."""
    small = ("srtmgl3_boulder_creek_colorado", "srtm30m_bigtujunga_utm11")
    corpus = [m for m in default_corpus(BUNDLED_DEMS) if m.id in small]
    ref = build_reference(corpus)
    packaged = {m["id"]: m for m in load_reference()["members"]}
    for member in ref["members"]:
        for n in PAPER_ORDER:
            assert member["fractions"][n] == pytest.approx(
                packaged[member["id"]]["fractions"][n], abs=1e-12)


def test_packaged_reference_has_relative_paths_and_hashes_only():
    """No path of the machine that built it: repository-relative paths, checked by hash."""
    ref = load_reference()
    real = [m for m in ref["members"] if m["group"] == "real"]
    assert len(real) == 8
    for m in real:
        assert m["path"].startswith("catalogs/dems/") and not m["path"].startswith("/")
        digest = hashlib.sha256((REPO / m["path"]).read_bytes()).hexdigest()
        assert m["sha256"] == digest, m["id"]
    for m in ref["members"]:
        assert "path" in m or "synth" in m
        assert len(m["sha256"]) == 64


def test_member_paths_are_recorded_relative_to_root_and_checked(tmp_path, monkeypatch):
    from ptrmgeo.cli import main

    corpus = [CorpusMember("boulder", "real", "RG", path=str(BUNDLED_DEMS /
                                                          "srtmgl3_boulder_creek_colorado.tif")),
              CorpusMember("tn", "real", "RF", path=str(BUNDLED_DEMS /
                                                       "srtm3_jacksboro_fault_tennessee.tif"))]
    ref = build_reference(corpus, forms_fn=_quantile_forms, engine="test", root=REPO)
    assert [m["path"] for m in ref["members"]] == [
        "catalogs/dems/srtmgl3_boulder_creek_colorado.tif",
        "catalogs/dems/srtm3_jacksboro_fault_tennessee.tif"]
    path = write_reference(ref, tmp_path / "ref.json")
    monkeypatch.chdir(REPO)
    assert main(["reference", "--check", "--out", str(path)]) == 0
    ref["members"][1]["sha256"] = "0" * 64
    write_reference(ref, path)
    assert main(["reference", "--check", "--out", str(path)]) == 1


def test_reference_library_has_no_cli_and_does_not_import_the_model():
    import ast
    import inspect

    import ptrmgeo.ptrm.reference as reference

    tree = ast.parse(inspect.getsource(reference))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "argparse" not in imported and "ptrmgeo.ptrm.model" not in imported
    assert not hasattr(reference, "main")
