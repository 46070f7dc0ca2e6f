"""Property tests: every in-range parameter set gives a finite DEM about its relief."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ptrmgeo.synth.api import KINDS, synth


def _value(p):
    if p.integer:
        return st.integers(int(p.lo), int(min(p.hi, 64)))  # keep runs short
    lo = np.nextafter(p.lo, np.inf) if p.lo_open else p.lo
    return st.floats(float(lo), float(p.hi), allow_nan=False)


def _params(kind):
    spec = [p for p in KINDS[kind].params if p.name not in ("wavelength", "rain")]
    return st.fixed_dictionaries({}, optional={p.name: _value(p) for p in spec})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(list(KINDS)), data=st.data(), seed=st.integers(0, 2**40))
def test_any_valid_parameters_give_finite_dem(kind, data, seed):
    params = data.draw(_params(kind))
    params["wavelength"] = data.draw(st.floats(400.0, 1e6)) if kind != "SM" else None
    if params["wavelength"] is None:
        del params["wavelength"]
    if kind in ("SF", "SC"):
        params["rain"] = data.draw(st.floats(0.05, 2.0))
    dem = synth(kind, size=32, seed=seed, **params)
    z = dem.values
    assert np.isfinite(z).all()
    # noise kinds are rescaled exactly; erosion moves mass and may overshoot a little
    slack = 1e-3 if kind in ("SP", "SR", "SM") else 0.05 * 2000.0
    assert z.min() >= -slack and z.max() <= 2000.0 + slack
