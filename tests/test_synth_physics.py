"""Physics of the generators: drainage of SF/SC, talus of ST, relief presets, multifractals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth.api import synth
from ptrmgeo.synth.drainage import closed_depression_share, drainage_metrics
from ptrmgeo.synth.relief import PRESETS, median_local_relief
from ptrmgeo.synth.stats import slope_degrees


@pytest.mark.parametrize("seed", [1, 2])
def test_fluvial_landscape_is_drainage_organised(seed):
    """SF meets the issue's fluvial thresholds on its own 200 m grid; noise does not."""
    sf = drainage_metrics(synth("SF", size=128, seed=seed).values, 200.0)
    assert sf.closed_depression_share <= 0.06
    assert 0.25 <= sf.concavity <= 0.7
    assert 0.4 <= sf.hack_exponent <= 0.7
    sp = drainage_metrics(synth("SP", size=128, seed=seed).values, 200.0)
    assert sp.closed_depression_share > 0.1  # noise is full of pits


def test_coast_has_sea_as_nodata_and_drained_land():
    dem = synth("SC", size=128, seed=3)
    z = dem.values.astype(float)
    sea = np.isnan(z)
    assert 0.2 < sea.mean() < 0.8
    assert dem.attrs["sea_level"] == 0.0 == json.loads(dem.attrs["params"])["sea_level_m"]
    assert np.nanmin(z) > 0.0  # land is above sea level
    m = drainage_metrics(z, 200.0)
    assert m.closed_depression_share <= 0.06 and 0.25 <= m.concavity <= 0.7
    # the coast is not a straight line: it has embayments (far longer than the box side;
    # 409 cells here, 646 with the D8 routing before issue 28, whose coast was serrated
    # cell by cell by its rills)
    coast = sea & ~np.all([np.roll(sea, s, a) for s in (1, -1) for a in (0, 1)], axis=0)
    assert coast[1:-1, 1:-1].sum() > 3 * 128


def test_coast_exact_range_puts_sea_level_at_lo():
    dem = synth("SC", size=64, seed=1, relief=(10.0, 900.0), steps=10)
    assert dem.attrs["sea_level"] == 10.0
    assert 10.0 < float(dem.min()) and float(dem.max()) <= 900.0


def test_thermal_weathering_builds_talus_at_angle_of_repose():
    """ST: slopes steeper than the talus angle are worn back to it, so the slope histogram
    piles up just below the angle (the talus peak) instead of running on to 50°+."""
    sf = slope_degrees(synth("SF", size=128, seed=4, relief="alpine").values, 200.0)
    for talus in (33.0, 26.0):
        st = slope_degrees(synth("ST", size=128, seed=4, talus=talus).values, 200.0)
        hist, edges = np.histogram(st, bins=np.arange(0, 91, 2.0))
        mode = edges[np.argmax(hist)] + 1.0
        assert abs(mode - talus) <= 3.0
        assert (st > talus + 3).mean() < 0.05 < (sf > talus + 3).mean()


@pytest.mark.parametrize("kind", ["SP", "SF"])
def test_relief_presets_set_local_relief(kind):
    slopes = []
    for name in ("hills", "mountains", "alpine"):
        z = synth(kind, size=96, seed=2, relief=name, **({"steps": 20} if kind == "SF" else {}))
        assert median_local_relief(z.values, 200.0) == pytest.approx(PRESETS[name], rel=1e-3)
        assert z.attrs["relief"] == name and float(z.min()) >= 0.0
        slopes.append(float(np.mean(slope_degrees(z.values, 200.0))))
    assert slopes[0] < slopes[1] < slopes[2]


def test_hybrid_multifractal_is_smooth_low_and_rough_high():
    """Musgrave's hybrid multifractal: roughness grows with height; fBm is homogeneous."""

    def rough_ratio(z):
        lap = np.abs(np.roll(z, 1, 0) + np.roll(z, -1, 0) + np.roll(z, 1, 1)
                     + np.roll(z, -1, 1) - 4 * z)[1:-1, 1:-1]
        inner = z[1:-1, 1:-1]
        lo, hi = np.quantile(inner, [0.25, 0.75])
        return lap[inner > hi].mean() / lap[inner < lo].mean()

    for seed in (1, 2):
        assert rough_ratio(synth("SM", size=128, seed=seed).values.astype(float)) > 1.5
        assert rough_ratio(synth("SP", size=128, seed=seed).values.astype(float)) < 1.3


def test_drainage_metrics_on_known_surfaces():
    y, x = np.mgrid[0:64, 0:64].astype(float)
    assert closed_depression_share(5.0 * x + 0.1 * y, 100.0) == 0.0  # a tilted plane drains
    pit = 5.0 * x + 0.1 * y
    pit[32, 32] -= 50.0  # one closed depression of one cell
    assert closed_depression_share(pit, 100.0) == pytest.approx(1 / 64**2)
    sea = np.where(x < 10, np.nan, 3.0 * (x - 10) + 0.01 * y)  # sea on the west is base level
    assert closed_depression_share(sea, 100.0) == 0.0
    m = drainage_metrics(sea, 100.0)
    assert m.land_cells == (x >= 10).sum()


@pytest.mark.parametrize(
    ("kind", "kwargs", "words"),
    [
        ("SP", {"relief": -500.0}, ["relief", "positive"]),
        ("SP", {"relief": "himalaya"}, ["relief", "himalaya", "hills, mountains, alpine"]),
        ("ST", {"talus": 90.0}, ["talus", "(0, 90)"]),
        ("ST", {"talus": 0.0}, ["talus", "(0, 90)"]),
        ("SF", {"size": 24}, ["landscape-evolution", "32"]),
        ("SF", {"k": -1e-5}, ["'k'", "(0, 1]"]),
    ],
)
def test_bad_physics_parameters_rejected_with_one_message(kind, kwargs, words):
    with pytest.raises(ParameterError) as err:
        synth(kind, **{"size": 64, **kwargs})
    assert "\n" not in str(err.value)
    for w in words:
        assert w in str(err.value)



@pytest.fixture(scope="module")
def real_fluvial_valley_share():
    """Largest valley share of the real fluvial DEMs of ``ptrmgeo evaluate``'s shipped
    reference (8 DEMs at 200 m: 0.128-0.197)."""
    import pandas as pd

    from ptrmgeo.evaluate.reference import SHIPPED

    ref = pd.read_csv(SHIPPED)
    fluvial = ref.loc[ref["terrain"] == "fluvial", "valley_share"]
    assert len(fluvial) == 8
    return float(fluvial.max())


@pytest.mark.parametrize(("kind", "size"), [("SF", 128), ("ST", 128), ("SC", 256)])
def test_landscape_evolution_defaults_lie_in_real_fluvial_ranges(kind, size,
                                                                 real_fluvial_valley_share):
    """Issue 28: at their defaults (seed 1; SC on 256² so that its land, 65 % of the tile,
    has rivers long enough for θ) the landscape-evolution kinds have a valley share inside
    the real 2-20 % (before: 0.31-0.34, valleys a cell or two apart), closed depressions
    <= 6 % and a slope-area concavity θ >= 0.25, measured by the code of ``ptrmgeo
    evaluate``."""
    from ptrmgeo.measures import terrain_measures

    m = terrain_measures(synth(kind, size=size, seed=1)).values
    assert 0.02 <= m["valley_share"] <= real_fluvial_valley_share, m
    assert m["closed_depression_share"] <= 0.06, m
    assert m["concavity"] >= 0.25, m


def test_st_defaults_lie_in_real_glacial_ranges():
    """ST (glaciated high mountains, its own defaults since issue 28: m 0.4, k 2e-4, uplift
    contrast 0.6, talus 27° for 600 iterations) has its slope at matched relief, valley
    share and concavity inside the range of the real glacial DEMs of the evaluate
    reference, measured by the code of ``ptrmgeo evaluate`` (seeds 1-2, 128²).  With the
    parameters it had before (SF's, talus 33° for 300 iterations) the slope at 700 m
    relief is 14.2-14.8° here, above the glacial maximum 13.8°, and θ 0.47-0.48."""
    import pandas as pd

    from ptrmgeo.evaluate.api import real_ranges
    from ptrmgeo.evaluate.reference import SHIPPED
    from ptrmgeo.measures import terrain_measures

    ranges = real_ranges(pd.read_csv(SHIPPED), "glacial")
    for seed in (1, 2):
        m = terrain_measures(synth("ST", size=128, seed=seed)).values
        for name in ("slope_at_matched_relief", "valley_share", "concavity"):
            lo, hi = ranges[name]
            assert lo <= m[name] <= hi, (seed, name, m[name], ranges[name])
        assert m["closed_depression_share"] <= 0.06, m
