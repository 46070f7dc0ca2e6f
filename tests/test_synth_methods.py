"""Statistics that identify each generator: spectra, talus slopes, mass, drainage."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from ptrmgeo.errors import InputError
from ptrmgeo.synth import diagnostics as dg
from ptrmgeo.synth.api import synth
from ptrmgeo.synth.hydraulic import hydraulic_erode
from ptrmgeo.synth.thermal import thermal_erode


@pytest.mark.parametrize(("persistence", "beta"), [(0.5, 4.0), (0.7, 3.03)])
def test_perlin_fbm_spectrum_follows_its_fractal_increment(persistence, beta):
    """fBm of Perlin octaves with amplitude ratio r per octave (lacunarity 2) has
    H = -log2(r) and a radially averaged power spectrum P(k) ~ k^-(2H+2)."""
    fitted = [dg.spectral_slope(synth("SP", size=256, seed=s, persistence=persistence,
                                      wavelength=12800.0).values, kmin=0.02, kmax=0.2)
              for s in (1, 2)]
    assert np.mean(fitted) == pytest.approx(beta, abs=0.4)


def test_ridged_noise_has_sharp_crests_perlin_does_not():
    """Ridged multifractal: crests are creases (strongly convex) and valleys are rounded, so
    the Laplacian is skewed to negative values; Perlin fBm is symmetric."""

    def laplacian_skew(z):
        z = z.astype(float)
        lap = (np.roll(z, 1, 0) + np.roll(z, -1, 0) + np.roll(z, 1, 1) + np.roll(z, -1, 1)
               - 4 * z)[1:-1, 1:-1].ravel()
        return float(((lap - lap.mean()) ** 3).mean() / lap.std() ** 3)

    for seed in (2, 4):
        assert laplacian_skew(synth("SR", size=128, seed=seed).values) < -0.3
        assert abs(laplacian_skew(synth("SP", size=128, seed=seed).values)) < 0.15


def test_thermal_conserves_mass_and_brings_slopes_to_talus():
    base = synth("SP", size=128, seed=7)
    z0 = base.values.astype(float)
    out = thermal_erode(base, talus_quantile=0.5, iterations=800)
    talus = math.tan(math.radians(out.attrs["talus_deg"]))
    z1 = out.values.astype(float)
    assert abs(z1.sum() - z0.sum()) / z0.sum() < 1e-6
    s0, s1 = dg.slope_tan(z0, 200.0), dg.slope_tan(z1, 200.0)
    assert (s0 > 1.1 * talus).mean() > 0.3
    assert (s1 > 1.1 * talus).mean() < 0.03
    assert s1.max() < s0.max()


def test_thermal_talus_is_relative_to_cell_and_relief():
    """thermal_erode's default talus follows the terrain's own slopes."""
    flat = thermal_erode(synth("SP", size=64, seed=1, relief=500.0), iterations=10)
    steep = thermal_erode(synth("SP", size=64, seed=1, relief=4000.0), iterations=10)
    assert steep.attrs["talus_deg"] > 3 * flat.attrs["talus_deg"]


def test_fixed_steep_talus_warns_and_moves_nothing(caplog):
    base = synth("SP", size=256, seed=1, relief=2000.0)  # 51 km, 2000 m: steepest cell < 30°
    with caplog.at_level(logging.WARNING, logger="ptrmgeo.synth.thermal"):
        out = thermal_erode(base, talus=35.0, iterations=20)
    assert "nothing will move" in caplog.text
    np.testing.assert_array_equal(out.values, base.values)


def _fluvial(seed=3, size=128):
    base = synth("SP", size=size, seed=seed, relief=2000.0)
    return base, hydraulic_erode(base, seed=seed)


def test_hydraulic_conserves_mass_with_exported_sediment():
    base, out = _fluvial()
    cell = 200.0
    before = base.values.astype(float).sum()
    after = out.values.astype(float).sum() + out.attrs["sediment_exported_m3"] / cell**2
    assert out.attrs["sediment_exported_m3"] >= 0
    assert abs(after - before) / before < 1e-6
    change = np.abs(out.values - base.values)
    assert change.mean() > 5.0  # metres: it really erodes


def test_hydraulic_concentrates_flow():
    base, out = _fluvial()
    a0, a1 = dg.flow_accumulation(base.values), dg.flow_accumulation(out.values)
    assert a1.max() > a0.max()  # larger drainage areas ...
    assert a1.mean() > 1.5 * a0.mean()  # ... and longer connected flow paths (≈ 2-3x)
    assert dg.gini(a1) > dg.gini(a0) + 0.05  # flow concentrated into channels


def test_coastal_erosion_stays_near_sea_level():
    import json

    from ptrmgeo.synth.api import erode

    sp = synth("SP", size=128, seed=9, relief=2000.0)
    sc = erode("SC", sp, seed=9, band=0.05)
    p = json.loads(sc.attrs["params"])
    sea, band = p["sea_level_m"], 0.05 * 2000.0
    z0 = sp.values.astype(float)
    d = np.abs(sc.values.astype(float) - z0)
    near = np.abs(z0 - sea) < band
    high = z0 > sea + 4 * band
    assert d[near].mean() > 1.0
    assert d[high].mean() < 0.05 * d[near].mean()


@pytest.mark.parametrize("kind", ["SP", "SR", "SM", "ST", "SF", "SC"])
def test_no_nan_or_inf_and_no_flat_noise(kind):
    z = synth(kind, size=64, seed=21).values
    assert np.isfinite(z).all() if kind != "SC" else not np.isinf(z).any()
    if kind in ("SP", "SR", "SM"):
        assert (dg.slope_tan(z, 200.0) > 0).mean() > 0.8


def test_diagnostics_on_known_surfaces():
    y, x = np.mgrid[0:32, 0:32].astype(float)
    plane = 10.0 * x  # 10 m per 100 m cell, falls towards x = 0
    s = dg.slope_tan(plane, 100.0)
    assert np.allclose(s[:, 1:], 0.1)
    acc = dg.flow_accumulation(plane)
    assert np.allclose(acc[:, 0], 32) and np.allclose(acc[:, -1], 1)
    assert dg.gini(np.ones(10)) == 0.0 and dg.gini(np.r_[np.zeros(99), 1.0]) > 0.9


def test_flow_accumulation_ties_flats_border_and_nan():
    """Equally steep neighbours: the first in row-major order; flats, pits and NaN stop
    flow; nothing drains across the border (border cells drain inwards)."""
    z = np.array([
        [5.0, 4.0, 5.0, 9.0],
        [4.0, 9.0, 4.0, 9.0],
        [5.0, 3.0, 5.0, 9.0],
        [7.0, 7.0, np.nan, 1.0],
    ])
    acc = dg.flow_accumulation(z)
    # (0, 0) and (0, 2) drop 1 m to two neighbours each: the one in their row wins, so
    # (0, 1) collects 4; the border pit (0, 1) and the pit (2, 1) keep their water; the
    # NaN cell takes none and sends none, so (2, 2) and (2, 3) pass it by to (3, 3)
    expect = np.array([
        [1.0, 4.0, 2.0, 1.0],
        [1.0, 1.0, 2.0, 1.0],
        [1.0, 8.0, 1.0, 1.0],
        [1.0, 1.0, 1.0, 3.0],
    ])
    np.testing.assert_array_equal(acc, expect)
    np.testing.assert_array_equal(dg.flow_accumulation(np.zeros((5, 6))), np.ones((5, 6)))
    with pytest.raises(InputError, match="2 x 2"):
        dg.flow_accumulation(np.arange(5.0)[None, :])


def test_fluvial_erosion_adds_valleys_and_footslopes():
    """Drainage channels and alluvial fills show up as geomorphon valleys + footslopes."""
    api = pytest.importorskip("ptrmgeo.geomorphon.api")
    base, out = _fluvial(seed=4, size=160)

    def share(dem):
        forms = np.asarray(api.geomorphons(dem).values)
        valid = forms > 0
        return np.isin(forms[valid], (8, 9)).mean()

    assert share(out) > share(base) + 0.02


@pytest.mark.grass
def test_fluvial_erosion_adds_valleys_and_footslopes_grass(grass_oracle, tmp_path):
    """Same claim, checked with real GRASS r.geomorphon (search 3, flat 1°)."""
    from ptrmgeo.synth.grid import write_geotiff

    base, out = _fluvial(seed=4, size=160)

    def share(dem, name):
        tif = tmp_path / f"{name}.tif"
        write_geotiff(dem, tif)
        forms = grass_oracle(tif, tmp_path / name)["forms"]
        valid = forms > 0
        return np.isin(forms[valid], (8, 9)).mean()

    assert share(out, "sf") > share(base, "sp") + 0.02


def test_erosion_functions_validate_their_parameters():
    from ptrmgeo.errors import InputError, ParameterError

    base = synth("SP", size=32, relief=2000.0)
    with pytest.raises(ParameterError, match=r"capacity.*\(0, 100\]"):
        hydraulic_erode(base, capacity=-1.0)
    with pytest.raises(ParameterError, match="lifetim"):
        hydraulic_erode(base, lifetim=10)
    with pytest.raises(ParameterError, match="talus_quantile"):
        thermal_erode(base, talus_quantile=1.5)
    holes = base.where(base > 500.0)
    with pytest.raises(InputError, match="NaN"):
        thermal_erode(holes)
    latlon = base.rio.write_crs("EPSG:4326")
    with pytest.raises(InputError, match="projected"):
        hydraulic_erode(latlon)


def test_erode_real_dem_needs_projected_metres(dems):
    from ptrmgeo.errors import InputError, ParameterError
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.synth.api import erode

    utm = open_dem(str(dems / "srtm30m_bigtujunga_utm11.tif"))[:96, :96]
    out = erode("ST", utm, iterations=20)
    assert out.shape == utm.shape and out.attrs["kind"] == "ST"
    assert "srtm30m_bigtujunga_utm11" in out.attrs["source"]
    z0, z1 = utm.values.astype(float), out.values.astype(float)
    assert abs(z1.sum() - z0.sum()) / z0.sum() < 1e-6 and np.abs(z1 - z0).max() > 0
    with pytest.raises(InputError, match="projected"):
        erode("SF", open_dem(str(dems / "srtm3_jacksboro_fault_tennessee.tif")))
    with pytest.raises(ParameterError, match="wavelength"):
        erode("ST", utm, wavelength=1000.0)  # noise parameters do not apply here


def test_noise_octaves_stop_at_two_cells_and_persistence_sets_roughness():
    import json

    dem = synth("SP", size=64, wavelength=25600.0, octaves=16)  # 128, 64, ..., 2 cells
    assert json.loads(dem.attrs["params"])["octaves_used"] == 7
    same = synth("SP", size=64, wavelength=25600.0, octaves=7)
    assert dem.values.tobytes() == same.values.tobytes()
    rough = dg.spectral_slope(synth("SP", size=128, seed=3, persistence=0.8).values)
    smooth = dg.spectral_slope(synth("SP", size=128, seed=3, persistence=0.3).values)
    assert smooth > rough + 0.3  # more power kept in fine octaves = flatter spectrum
