"""ptrmgeo against frozen GRASS r.geomorphon outputs: exactness checked where GRASS is absent.

``tests/fixtures/grass`` holds three 60 x 60 windows of bundled DEMs (projected UTM,
lat-lon, lat-lon with SRTM voids) and, for four parameter sets, all 12 outputs exported
by real GRASS GIS 8.2.1 (``make_fixtures.py`` rebuilds them with the oracle).  Every cell
must be identical: NULLs included, floats bit for bit.  The live comparisons in
test_geomorphon_grass.py stay; these run everywhere.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
from ptrmgeo.params import GeomorphonParams

FIXTURES = Path(__file__).parent / "fixtures" / "grass"
RECORD = json.loads((FIXTURES / "cases.json").read_text())
OUTPUTS = ("forms", "ternary", "positive", "negative", "intensity", "exposition", "range",
           "variance", "elongation", "azimuth", "extend", "width")


def differing(ours: np.ndarray, ref: np.ndarray) -> int:
    """Cells that differ (NaN equals NaN; integers compared as integers)."""
    assert ours.shape == ref.shape
    if ref.dtype.kind == "f":
        return int((~((ours == ref) | (np.isnan(ours) & np.isnan(ref)))).sum())
    return int((ours.astype(np.int64) != ref.astype(np.int64)).sum())


def run(case: str, **override) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    spec = RECORD["cases"][case]
    params = GeomorphonParams.from_dict(spec["params"]).replace(**override)
    ds = geomorphons(open_dem(FIXTURES / f"{spec['window']}.tif"), outputs=OUTPUTS,
                     **params.to_dict())
    with np.load(FIXTURES / f"{case}.npz") as ref:
        return {o: ds[o].values for o in OUTPUTS}, {o: ref[o] for o in OUTPUTS}


@pytest.mark.parametrize("case", sorted(RECORD["cases"]))
def test_all_outputs_identical_to_frozen_grass(case):
    ours, ref = run(case)
    assert sorted(ref) == sorted(OUTPUTS)
    bad = {o: differing(ours[o], ref[o]) for o in OUTPUTS}
    assert all(v == 0 for v in bad.values()), f"cells differing from GRASS: {bad}"
    valid = ref["forms"] > 0
    assert valid.sum() >= 400 and len(np.unique(ref["forms"][valid])) >= 5  # a real test


def test_fixture_options_are_the_parameters():
    for spec in RECORD["cases"].values():
        p = GeomorphonParams.from_dict(spec["params"])
        assert p.grass_options() == spec["grass_options"]
    kinds = {RECORD["windows"][c["window"]]["dem"] for c in RECORD["cases"].values()}
    assert len(kinds) == 3


def test_frozen_comparison_can_fail():
    ours, ref = run("utm-defaults", flat=2.0)
    assert differing(ours["forms"], ref["forms"]) > 0
