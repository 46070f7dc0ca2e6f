"""Study stimulus rendering: size, determinism, colour classes, NaN handling, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import rioxarray  # noqa: F401 - registers .rio
import xarray as xr
from PIL import Image
from scipy.ndimage import binary_erosion

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.reports.render import GRASS, SAND, STONE, RenderSettings, render, write_png

SMALL = RenderSettings(width=160, height=120, supersample=2, sky_radius=16)


def make_dem(z: np.ndarray, cell: float = 200.0) -> xr.DataArray:
    """A north-up float32 DEM in a metric CRS with the ptrmgeo DEM contract's shape."""
    rows, cols = z.shape
    x = (np.arange(cols) + 0.5) * cell + 500_000.0
    y = 4_000_000.0 - (np.arange(rows) + 0.5) * cell
    da = xr.DataArray(z.astype("float32"), dims=("y", "x"), coords={"y": y, "x": x},
                      name="elevation", attrs={"source": "synthetic"})
    return da.rio.write_crs("EPSG:32633")


def classify(img: np.ndarray) -> np.ndarray:
    """Per pixel: 0 sand, 1 grass, 2 stone (nearest albedo chromaticity), -1 background/white."""
    px = img.reshape(-1, 3).astype(float)
    chroma = px / np.maximum(px.sum(axis=1, keepdims=True), 1)
    refs = np.array([SAND, GRASS, STONE])
    refs = refs / refs.sum(axis=1, keepdims=True)
    d = ((chroma[:, None, :] - refs[None]) ** 2).sum(axis=2)
    cls = d.argmin(axis=1)
    # background: the sky gradient (blue > red) or white
    sky = (px[:, 2] > px[:, 0] + 4) | (px.min(axis=1) > 250)
    cls[sky] = -1
    return cls.reshape(img.shape[:2])


def pyramid(n: int = 64, height: float = 20_000.0) -> np.ndarray:
    r = np.abs(np.arange(n) - (n - 1) / 2)
    d = np.maximum(r[:, None], r[None, :])
    return height * (1 - d / d.max())


def test_size_and_dtype():
    img = render(make_dem(pyramid()), SMALL)
    assert img.shape == (120, 160, 3)
    assert img.dtype == np.uint8


def test_deterministic_pixels_and_png_bytes(tmp_path):
    rng = np.random.default_rng(0)
    z = np.cumsum(np.cumsum(rng.normal(size=(48, 48)), 0), 1) * 20
    a = render(make_dem(z), SMALL)
    b = render(make_dem(z), SMALL)
    np.testing.assert_array_equal(a, b)
    pa, pb = write_png(a, tmp_path / "a.png"), write_png(b, tmp_path / "b.png")
    assert pa.read_bytes() == pb.read_bytes()


def test_flat_low_plane_is_sand():
    img = render(make_dem(np.full((40, 40), 100.0)), SMALL)
    cls = classify(img)
    terrain = binary_erosion(cls >= 0, iterations=2)  # leave out edge pixels mixed with sky
    assert terrain.mean() > 0.2
    assert (cls[terrain] == 0).mean() > 0.99
    # open flat plane under the full sky dome: exactly the sand albedo
    centre = img[60, 80].astype(int)
    assert np.abs(centre - np.rint(np.array(SAND) * 255)).max() <= 2


def test_steep_pyramid_shows_stone():
    img = render(make_dem(pyramid()), SMALL)  # faces at ~72 degrees (80 km relief over 6.4 km)
    cls = classify(img)
    terrain = cls >= 0
    assert (cls[terrain] == 2).mean() > 0.8


def test_gentle_ramp_has_all_three_classes():
    ramp = np.tile(np.linspace(0, 1000, 64), (64, 1))  # 1 km over 12.8 km: flat-ish
    cls = classify(render(make_dem(ramp), SMALL))
    frac = [(cls == k).sum() / (cls >= 0).sum() for k in range(3)]
    assert min(frac) > 0.1, frac


def test_valleys_are_darker_than_open_plain():
    """Sky visibility: the floor of a narrow trench receives less light than the open plain."""
    z = np.full((64, 64), 1000.0)
    z[:, 30:34] = 0.0  # deep trench along y
    s = RenderSettings(width=160, height=120, supersample=2, low=0.0001, high=0.9999, steep=89)
    img = render(make_dem(z, cell=100.0), s)
    from ptrmgeo.reports import _raster
    from ptrmgeo.reports.render import normals_and_slope

    ze = z * s.exaggeration
    nx, ny, nz, _ = normals_and_slope(ze, 100.0, 100.0)
    light = _raster.sky_irradiance(ze, nx, ny, nz, 100.0, 100.0, 16, 48.0, 8)
    assert light[32, 5] == pytest.approx(1.0, abs=1e-6)
    assert light[32, 31] < 0.5
    assert img.shape == (120, 160, 3)


def test_nan_cells_are_skipped():
    z = pyramid(48, 3000.0)
    full = classify(render(make_dem(z), SMALL)) >= 0
    z2 = z.copy()
    z2[:, :24] = np.nan
    half = classify(render(make_dem(z2), SMALL)) >= 0
    assert 0.2 * full.sum() < half.sum() < 0.8 * full.sum()
    with pytest.raises(InputError):
        render(make_dem(np.full((10, 10), np.nan)), SMALL)


def test_bad_settings():
    with pytest.raises(ParameterError):
        render(make_dem(pyramid()), RenderSettings(width=4, height=4))


def test_cli_render_bundled_dem(tmp_path, dems):
    out = tmp_path / "mongon.png"
    rc = main(["render", str(dems / "aster30m_mongon_peru.tif"), str(out), "--size", "200x150",
               "--supersample", "2"])
    assert rc == 0
    img = np.asarray(Image.open(out))
    assert img.shape == (150, 200, 3)
    cls = classify(img)
    assert (cls >= 0).mean() > 0.3  # the terrain fills a good part of the frame
    assert len(np.unique(cls[cls >= 0])) >= 2  # a coastal hill: not one flat colour


def test_cli_render_errors(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.tif"), str(tmp_path / "x.png")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "none.tif"), str(tmp_path / "x.png"),
                 "--size", "big"]) == 2
    assert main(["render", str(tmp_path / "none.tif"), str(tmp_path / "x.png"),
                 "--low", "0.8", "--high", "0.5"]) == 2
    assert "low < high" in capsys.readouterr().err


def test_cli_render_catalog(tmp_path, dems):
    import pandas as pd

    cat = tmp_path / "cat.csv"
    pd.DataFrame({
        "id": ["volcano", "lux"],
        "path": [str(dems / "r_volcano_maungawhau.tif"), str(dems / "srtm30s_luxembourg.tif")],
        "group": ["real", "real"], "category": ["RV", "RF"], "score": [0.5, 0.6],
    }).to_csv(cat, index=False)
    out = tmp_path / "stim"
    rc = main(["render-catalog", str(cat), str(out), "--size", "96x64", "--supersample", "1"])
    assert rc == 0
    assert Image.open(out / "volcano.png").size == (96, 64)
    assert Image.open(out / "lux.png").size == (96, 64)
    index = pd.read_csv(out / "stimuli.csv")
    assert list(index["image"]) == ["volcano.png", "lux.png"]
    assert list(index["status"]) == ["ok", "ok"]
    # a missing DEM is reported in the index and the exit code, the others still render
    pd.DataFrame({"id": ["gone", "volcano2"],
                  "path": ["nowhere.tif", str(dems / "r_volcano_maungawhau.tif")]}).to_csv(
        cat, index=False)
    rc = main(["render-catalog", str(cat), str(out), "--size", "96x64", "--supersample", "1"])
    assert rc == 1
    index = pd.read_csv(out / "stimuli.csv", keep_default_na=False)
    assert "not found" in index.loc[0, "status"] and index.loc[1, "status"] == "ok"
    assert (out / "volcano2.png").exists()
