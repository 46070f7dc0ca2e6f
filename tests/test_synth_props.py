"""Property tests: every in-range parameter set gives a finite DEM about its relief."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth.api import KINDS, synth
from ptrmgeo.synth.relief import median_local_relief


def _value(p):
    if p.integer:
        return st.integers(int(p.lo), int(min(p.hi, 16 if p.name == "steps" else 64)))
    lo = np.nextafter(p.lo, np.inf) if p.lo_open else p.lo
    hi = np.nextafter(p.hi, -np.inf) if p.hi_open else p.hi
    return st.floats(float(lo), float(hi), allow_nan=False)


def _params(kind):
    spec = [p for p in KINDS[kind].params if p.name not in ("wavelength", "uplift_wavelength")]
    return st.fixed_dictionaries({}, optional={p.name: _value(p) for p in spec})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(list(KINDS)), data=st.data(), seed=st.integers(0, 2**40))
def test_any_valid_parameters_give_finite_dem(kind, data, seed):
    params = data.draw(_params(kind))
    params["wavelength"] = data.draw(st.floats(400.0, 1e6))
    if KINDS[kind].lem:
        params.setdefault("steps", 8)
    try:
        dem = synth(kind, size=32, seed=seed, **params)
    except ParameterError as exc:
        # parameters that erode everything away (e.g. SF with k = 1, 1 m of initial relief
        # and 1000 years) cannot reach a relief preset: one clear message saying so and how
        # to get relief back, never a NaN or flat DEM scaled by 1e10
        assert KINDS[kind].lem and "generated terrain is flat" in str(exc)
        assert "raise the uplift, run time or initial relief" in str(exc)
        return
    z = dem.values
    land = np.isfinite(z)
    assert land.all() if kind != "SC" else not np.isinf(z).any()
    assert z[land].min() >= 0.0
    if kind != "ST":  # ST's talus transport moves mass after the relief scaling
        if land.sum() > 9 * 25 and kind != "SC":
            assert median_local_relief(z, 200.0) == pytest.approx(700.0, rel=1e-3)
