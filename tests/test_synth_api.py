"""synth(): DEM contract, determinism, parameter validation."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth.api import KINDS, estimate_seconds, synth
from ptrmgeo.synth.relief import median_local_relief

FAST = {  # small, quick settings per kind (128² grids)
    "SP": {}, "SR": {}, "SM": {}, "ST": {"iterations": 50, "steps": 10}, "SF": {"steps": 10},
    "SC": {"steps": 10},
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_dem_contract(kind):
    dem = synth(kind, size=(96, 128), cell=150.0, seed=3, **FAST[kind])
    assert dem.name == "elevation" and dem.dtype == np.float32
    assert dem.dims == ("y", "x") and dem.shape == (96, 128)
    if kind == "SC":  # the sea is nodata (NaN) at sea level 0 m
        assert np.isnan(dem.values).any() and dem.attrs["sea_level"] == 0.0
        assert dem.rio.nodata is not None and np.isnan(dem.rio.nodata)
    else:
        assert np.isfinite(dem.values).all() and "sea_level" not in dem.attrs
    assert dem.rio.crs.to_epsg() == 3857 and dem.rio.crs.is_projected
    t = dem.rio.transform()
    assert (t.a, t.e) == (150.0, -150.0)
    # coords at cell centres, y descending, consistent with the transform
    assert np.all(np.diff(dem.y) < 0) and np.allclose(np.diff(dem.x), 150.0)
    assert np.isclose(dem.x[0], t.c + 75.0) and np.isclose(dem.y[0], t.f - 75.0)
    assert dem.attrs["kind"] == kind and dem.attrs["seed"] == 3
    params = json.loads(dem.attrs["params"])
    assert {p.name for p in KINDS[kind].params} <= set(params)
    # default relief: the "mountains" preset (ST: "alpine"), heights from 0 m up
    assert dem.attrs["relief"] == ("alpine" if kind == "ST" else "mountains")
    assert float(dem.min()) >= 0.0
    if kind in ("SP", "SR", "SM", "SF"):  # scaled exactly onto the preset's local relief
        assert median_local_relief(dem.values, 150.0) == pytest.approx(700.0, rel=1e-3)


@pytest.mark.parametrize("kind", list(KINDS))
def test_same_seed_same_bits_other_seed_differs(kind):
    a = synth(kind, size=64, seed=11, **FAST[kind]).values
    b = synth(kind, size=64, seed=11, **FAST[kind]).values
    c = synth(kind, size=64, seed=12, **FAST[kind]).values
    assert a.tobytes() == b.tobytes()
    assert np.nanmean(np.abs(a - c)) > 10.0  # metres, on a 700 m local relief


@pytest.mark.parametrize("kind", ["SF", "SM"])
def test_seed_bits_stable_across_threads(kind):
    """numba kernels and fastscapelib are serial and draw nothing: the thread count cannot
    change a bit."""
    import numba

    n = numba.config.NUMBA_NUM_THREADS
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = synth(kind, size=64, seed=5).values
        numba.set_num_threads(min(2, n))
        two = synth(kind, size=64, seed=5).values
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == two.tobytes()


def test_relief_range_and_cell():
    dem = synth("SM", size=64, cell=30.0, relief=(-100.0, 400.0), seed=1)
    assert float(dem.min()) == pytest.approx(-100.0) and float(dem.max()) == pytest.approx(400.0)
    assert dem.attrs["relief"] == "-100,400" and dem.attrs["cell_size"] == 30.0
    assert float(synth("SF", size=64, relief=(0, 1500), steps=10).max()) == pytest.approx(1500.0)
    assert float(synth("SP", size=32, relief=500.0).max()) == pytest.approx(500.0)


def test_kind_codes_case_insensitive_and_listed():
    assert list(KINDS) == ["SP", "SR", "SM", "ST", "SF", "SC"]
    assert synth("sm", size=32).attrs["kind"] == "SM"
    text = KINDS["ST"].describe()
    assert "talus" in text and "default 27" in text and "m/yr" in text  # ST: 27° since issue 28


@pytest.mark.parametrize(
    ("kind", "kwargs", "words"),
    [
        ("XX", {}, ["kind", "SP"]),
        ("SM", {"h": 2.5}, ["'h'", "[0, 2]"]),
        ("SM", {"offset": "abc"}, ["offset", "not a number"]),
        ("SP", {"octaves": 2.5}, ["octaves", "integer"]),
        ("SP", {"octaves": 40}, ["octaves", "[1, 16]"]),
        ("SP", {"bogus": 1}, ["bogus", "wavelength"]),
        ("SP", {"wavelength": 100.0}, ["wavelength", "2 cells"]),
        ("ST", {"talus": 95}, ["talus", "(0, 90)"]),
        ("ST", {"rate": 0.9}, ["rate", "(0, 0.5]"]),
        ("SF", {"uplift": 0}, ["uplift", "[1e-06, 0.1]"]),
        ("SF", {"rain": 0.5}, ["rain", "unknown"]),
        ("SC", {"sea_share": float("nan")}, ["sea_share", "finite"]),
    ],
)
def test_bad_parameters_rejected_clearly(kind, kwargs, words):
    with pytest.raises(ParameterError) as err:
        synth(kind, size=32, **kwargs)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"size": 4}, "size"), ({"size": 100000}, "size"), ({"size": (32, 32, 3)}, "size"),
        ({"cell": 0.0}, "cell"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
        ({"relief": (10.0, 5.0)}, "relief"), ({"relief": "high"}, "relief"),
    ],
)
def test_bad_grid_arguments_rejected(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        synth("SP", **kwargs)


def test_hours_long_runs_refused_with_estimate(caplog):
    est = estimate_seconds("SF", size=8192, steps=2000)
    assert est > 3600
    with pytest.raises(ParameterError, match=r"about \d+ min"):
        synth("SF", size=8192, steps=2000)
    # the default 512² landscape evolution is estimated at seconds, not minutes
    assert estimate_seconds("SF") < 30 and estimate_seconds("ST") < 60
    with caplog.at_level(logging.WARNING):
        with pytest.raises(ParameterError):
            synth("ST", size=4096, iterations=100000, max_seconds=10.0)


def test_public_name_callable_repeatedly():
    import ptrmgeo

    first = ptrmgeo.synth("SP", size=32, seed=2)
    second = ptrmgeo.synth("SP", size=32, seed=2)  # after the subpackage has been imported
    assert first.values.tobytes() == second.values.tobytes()
