"""synth(): DEM contract, determinism, parameter validation."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth.api import KINDS, estimate_seconds, synth

FAST = {  # small, quick settings per kind (128² grids)
    "SP": {}, "SR": {}, "SM": {}, "ST": {"iterations": 50}, "SF": {"rain": 0.3},
    "SC": {"rain": 0.3},
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_dem_contract(kind):
    dem = synth(kind, size=(96, 128), cell=150.0, seed=3, **FAST[kind])
    assert dem.name == "elevation" and dem.dtype == np.float32
    assert dem.dims == ("y", "x") and dem.shape == (96, 128)
    assert np.isfinite(dem.values).all()
    assert dem.rio.crs.to_epsg() == 3857 and dem.rio.crs.is_projected
    t = dem.rio.transform()
    assert (t.a, t.e) == (150.0, -150.0)
    # coords at cell centres, y descending, consistent with the transform
    assert np.all(np.diff(dem.y) < 0) and np.allclose(np.diff(dem.x), 150.0)
    assert np.isclose(dem.x[0], t.c + 75.0) and np.isclose(dem.y[0], t.f - 75.0)
    assert dem.attrs["kind"] == kind and dem.attrs["seed"] == 3
    params = json.loads(dem.attrs["params"])
    assert {p.name for p in KINDS[kind].params} <= set(params)
    lo, hi = float(dem.min()), float(dem.max())
    assert 0.0 <= lo < hi <= 2000.0 + 1e-3
    if kind in ("SP", "SR", "SM"):  # noise kinds are rescaled exactly
        assert lo == 0.0 and hi == pytest.approx(2000.0)


@pytest.mark.parametrize("kind", list(KINDS))
def test_same_seed_same_bits_other_seed_differs(kind):
    a = synth(kind, size=64, seed=11, **FAST[kind]).values
    b = synth(kind, size=64, seed=11, **FAST[kind]).values
    c = synth(kind, size=64, seed=12, **FAST[kind]).values
    assert a.tobytes() == b.tobytes()
    assert np.abs(a - c).mean() > 10.0  # metres, on a 2000 m relief


def test_seed_bits_stable_across_numba_threads():
    """Kernels are serial and draw nothing: thread count cannot change a bit."""
    import numba

    n = numba.config.NUMBA_NUM_THREADS
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = synth("SF", size=64, seed=5, rain=0.3).values
        numba.set_num_threads(min(2, n))
        two = synth("SF", size=64, seed=5, rain=0.3).values
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == two.tobytes()


def test_relief_range_and_cell():
    dem = synth("SM", size=64, cell=30.0, relief=(-100.0, 400.0), seed=1)
    assert float(dem.min()) == pytest.approx(-100.0) and float(dem.max()) == pytest.approx(400.0)
    assert dem.attrs["relief"] == "-100,400" and dem.attrs["cell_size"] == 30.0
    assert float(synth("SP", size=32, relief=500.0).max()) == pytest.approx(500.0)


def test_kind_codes_case_insensitive_and_listed():
    assert list(KINDS) == ["SP", "SR", "SM", "ST", "SF", "SC"]
    assert synth("sm", size=32).attrs["kind"] == "SM"
    text = KINDS["ST"].describe()
    assert "talus_quantile" in text and "default 0.5" in text


@pytest.mark.parametrize(
    ("kind", "kwargs", "words"),
    [
        ("XX", {}, ["kind", "SP"]),
        ("SM", {"hurst": 1.5}, ["hurst", "[0, 1]"]),
        ("SM", {"hurst": "abc"}, ["hurst", "not a number"]),
        ("SP", {"octaves": 2.5}, ["octaves", "integer"]),
        ("SP", {"octaves": 40}, ["octaves", "[1, 16]"]),
        ("SP", {"bogus": 1}, ["bogus", "wavelength"]),
        ("SP", {"wavelength": 100.0}, ["wavelength", "2 cells"]),
        ("ST", {"talus": 95}, ["talus", "89"]),
        ("ST", {"rate": 0.9}, ["rate", "(0, 0.5]"]),
        ("SF", {"rain": 0}, ["rain", "(0, 50]"]),
        ("SC", {"band": float("nan")}, ["band", "finite"]),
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
    est = estimate_seconds("SF", size=8192, rain=50.0, lifetime=1024)
    assert est > 3600
    with pytest.raises(ParameterError, match=r"about \d+ min"):
        synth("SF", size=8192, rain=50.0, lifetime=1024)
    # the default 512² erosion is estimated at seconds, not minutes
    assert estimate_seconds("SF") < 30 and estimate_seconds("ST") < 30
    with caplog.at_level(logging.WARNING):
        with pytest.raises(ParameterError):
            synth("ST", size=4096, iterations=100000, max_seconds=10.0)


def test_public_name_callable_repeatedly():
    import ptrmgeo

    first = ptrmgeo.synth("SP", size=32, seed=2)
    second = ptrmgeo.synth("SP", size=32, seed=2)  # after the subpackage has been imported
    assert first.values.tobytes() == second.values.tobytes()
