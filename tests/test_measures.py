"""Physical terrain measures on surfaces with known answers, real DEMs, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptrmgeo import measures as m

CELL = 200.0


def _grid(n: int = 64):
    return np.mgrid[0:n, 0:n].astype(float)


def test_v_valley_is_its_axis_and_drains_along_it():
    y, x = _grid(64)
    rough = np.random.default_rng(0).uniform(0, 0.5, size=x.shape)
    v = 20.0 * np.abs(x - 31.5) + 5.0 * y + rough
    # the two axis columns are valley cells, the flanks are not
    assert m.valley_share(v, cell=CELL) == pytest.approx(2 / 64, abs=0.005)
    assert m.closed_depression_share(v, cell=CELL) < 0.01
    # flank slope atan(20/200) = 5.7 degrees
    assert m.slope_stats(v, cell=CELL)["slope_p50"] == pytest.approx(5.9, abs=0.3)


def test_inclined_plane():
    y, x = _grid(128)
    plane = 0.05 * x * CELL
    s = m.slope_stats(plane, cell=CELL)
    assert s["slope_p50"] == pytest.approx(math.degrees(math.atan(0.05)), abs=0.01)
    assert m.hypsometric_integral(plane, cell=CELL) == pytest.approx(0.5)
    assert m.closed_depression_share(plane, cell=CELL) == 0.0
    # a plane is all removed by the detrending: no spectrum to fit
    with pytest.raises(m.UndefinedMeasure, match="plane"):
        m.spectral_slope(plane, cell=CELL)


def test_bowl_closed_depression_share_is_its_area():
    y, x = _grid(64)
    r = np.hypot(x - 31.5, y - 31.5)
    bowl = np.where(r < 20, 0.5 * r**2, 300.0 - r)
    assert m.closed_depression_share(bowl, cell=CELL) == pytest.approx((r < 20).mean(), abs=0.01)
    # sea (NaN) around the dome: still only the bowl, and NaN cells are not counted as land
    bowl[:, :8] = np.nan
    land = np.isfinite(bowl)
    assert m.closed_depression_share(bowl, cell=CELL) == pytest.approx(
        (r < 20)[land].mean(), abs=0.01)


def test_concavity_of_known_profiles():
    y, x = np.mgrid[0:32, 0:256].astype(float)
    d = 256.0 - x
    for theta in (0.3, 0.5, 0.7):
        z = 5000.0 - 50.0 * d ** (1 - theta)
        assert m.concavity(z, cell=CELL, min_area=1e5) == pytest.approx(theta, abs=0.05)


def test_white_noise_has_depressions_flat_spectrum_and_low_concavity():
    z = np.random.default_rng(3).normal(0, 50.0, size=(256, 256))
    out = m.terrain_measures(z, cell=CELL)
    assert out.values["closed_depression_share"] > 0.3
    assert abs(out.values["spectral_slope"]) < 0.5
    assert out.values["hypsometric_integral"] == pytest.approx(0.5, abs=0.05)


def test_spectral_slope_of_a_synthesized_power_law():
    n = 256
    rng = np.random.default_rng(1)
    k = np.hypot(np.fft.fftfreq(n)[:, None], np.fft.fftfreq(n)[None, :])
    k[0, 0] = 1.0
    amp = k ** (-3.0 / 2)  # power k^-3
    z = np.real(np.fft.ifft2(amp * np.exp(2j * np.pi * rng.uniform(size=(n, n)))))
    assert m.spectral_slope(z, cell=CELL) == pytest.approx(3.0, abs=0.35)


def test_matched_relief_slope_is_independent_of_vertical_scale():
    y, x = _grid(128)
    z = 100.0 * np.sin(x / 9.0) * np.cos(y / 13.0) + 20.0 * np.sin(x / 2.0)
    a = m.slope_at_matched_relief(z, cell=CELL)
    assert a == pytest.approx(m.slope_at_matched_relief(7.5 * z, cell=CELL), rel=1e-9)
    # at relief 700 m exactly, it is the mean slope
    scaled = z * (700.0 / m.relief_5km(z, cell=CELL))
    assert a == pytest.approx(m.slope_stats(scaled, cell=CELL)["slope_mean"], rel=1e-9)


@pytest.mark.parametrize("z", [np.zeros((64, 64)), np.full((64, 64), 123.0)])
def test_constant_input_gives_nan_with_reasons(z):
    out = m.terrain_measures(z, cell=CELL)
    assert set(out.values) == set(m.UNITS)
    for name in ("concavity", "drainage_density", "hypsometric_integral", "spectral_slope",
                 "slope_at_matched_relief"):
        assert math.isnan(out.values[name])
        assert "constant" in out.reasons[name]
    assert out.values["slope_mean"] == 0.0
    assert out.values["closed_depression_share"] == 0.0
    assert "reasons" in out.to_row()


def test_all_nan_and_tiny_input_never_raise():
    out = m.terrain_measures(np.full((40, 40), np.nan), cell=CELL)
    assert all(math.isnan(v) for v in out.values.values())
    assert all("valid cells" in out.reasons[k] for k in m.UNITS)
    out = m.terrain_measures(np.random.default_rng(0).normal(size=(8, 8)), cell=CELL)
    assert math.isnan(out.values["valley_share"])


def test_bad_input_is_an_error():
    with pytest.raises(m.InputError, match="cell="):
        m.terrain_measures(np.zeros((64, 64)))
    with pytest.raises(m.InputError, match="2-D"):
        m.terrain_measures(np.zeros(64), cell=CELL)
    with pytest.raises(m.InputError, match="positive"):
        m.terrain_measures(np.zeros((64, 64)), cell=-1.0)


def test_dataarray_and_ndarray_agree_and_are_deterministic():
    import ptrmgeo

    dem = ptrmgeo.synth("SF", size=96, seed=2)
    a = m.terrain_measures(dem)
    b = m.terrain_measures(dem.values, cell=200.0)
    c = m.terrain_measures(dem.values, cell=200.0)
    assert a.values == pytest.approx(b.values, nan_ok=True)
    assert b.values == c.values


def test_real_dem_in_the_real_ranges():
    """Big Tujunga (San Gabriel Mountains, bundled) at 200 m: real-terrain values."""
    import ptrmgeo
    from ptrmgeo.ptrm.prepare import prepare_dem

    dem = prepare_dem(ptrmgeo.open_dem("catalogs/dems/srtm30m_bigtujunga_utm11.tif"),
                      target_res=200.0)
    out = m.terrain_measures(dem).values
    assert 0.02 <= out["valley_share"] <= 0.20
    assert 0.0 <= out["closed_depression_share"] <= 0.11
    assert 0.15 <= out["concavity"] <= 0.6
    assert 10 < out["slope_mean"] < 30
    assert 0.0 < out["hypsometric_integral"] < 1.0
