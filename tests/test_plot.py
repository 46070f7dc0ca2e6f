"""Figures: PNGs of the requested pixel size, GRASS colours on the forms map, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
import xarray as xr
from rasterio.transform import from_origin

from ptrmgeo.cli import main
from ptrmgeo.forms import FORMS
from ptrmgeo.plot import plot_forms, plot_histogram, plot_ptrm_map


def _png(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)


def _forms(rng, shape=(60, 80)):
    return xr.DataArray(rng.integers(0, 11, size=shape).astype(np.uint8), dims=("y", "x"))


def test_forms_map_size_and_grass_colours(tmp_path, rng):
    forms = np.zeros((40, 100), dtype=np.uint8)
    forms[:, :50] = 9  # valley: pure blue in GRASS
    forms[:, 50:] = 6  # slope: yellow
    out = plot_forms(xr.DataArray(forms, dims=("y", "x")), tmp_path / "f.png",
                     figsize=(6, 4), dpi=50)
    img = _png(out)
    assert img.shape[:2] == (200, 300)
    rgb = (img[..., :3] * 255).round().astype(int).reshape(-1, 3)
    colours = {tuple(c) for c in rgb}
    assert tuple(next(f.rgb for f in FORMS if f.name == "valley")) in colours
    assert tuple(next(f.rgb for f in FORMS if f.name == "slope")) in colours


def test_histogram_with_reference_and_ptrm_map(tmp_path, rng):
    a, b = _forms(rng), _forms(rng)
    out = plot_histogram(a, tmp_path / "h.png", reference=b, figsize=(8, 4.5), dpi=100)
    assert _png(out).shape[:2] == (450, 800)
    m = xr.DataArray(rng.random((12, 15)), dims=("y", "x"), attrs={"model": "x"})
    m[0, 0] = np.nan
    out = plot_ptrm_map(m, tmp_path / "m.png", figsize=(5, 4), dpi=80)
    assert _png(out).shape[:2] == (320, 400)


def test_plot_cli(tmp_path, rng, capsys):
    tif = tmp_path / "forms.tif"
    with rasterio.open(tif, "w", driver="GTiff", width=80, height=60, count=1, dtype="uint8",
                       crs="EPSG:32633", nodata=0, transform=from_origin(0, 12000, 200, 200)) as d:
        d.write(_forms(rng).values, 1)
    assert main(["plot", "forms", str(tif), str(tmp_path / "f.png"), "--dpi", "50"]) == 0
    assert _png(tmp_path / "f.png").shape[:2] == (300, 400)
    assert main(["plot", "histogram", str(tif), str(tmp_path / "h.png"),
                 "--reference", str(tif)]) == 0
    out = tmp_path / "ptrm.tif"
    assert main(["map", str(tif), str(out), "--window", "2km", "--step", "1km",
                 "--model", "paper-eq1"]) == 0
    assert "PTRM map 16x12" in capsys.readouterr().out
    assert main(["plot", "ptrm-map", str(out), str(tmp_path / "m.png")]) == 0
    assert _png(tmp_path / "m.png").shape[:2] == (600, 700)
    with pytest.raises(SystemExit):
        main(["plot", "nothing"])


def test_uint8_dem_is_not_taken_for_forms(tmp_path, capsys, dems):
    volcano = dems / "r_volcano_maungawhau.tif"  # a uint8 DEM with heights 94..195
    assert main(["plot", "forms", str(volcano), str(tmp_path / "v.png")]) == 2
    assert "not a forms raster (values up to 195" in capsys.readouterr().err
    from ptrmgeo.ptrm.api import is_forms_file

    assert not is_forms_file(volcano)


def test_scores_plot(tmp_path):
    import pandas as pd

    from ptrmgeo.plot import plot_scores

    table = pd.DataFrame({"id": list("abcdef"), "group": ["real"] * 3 + ["synthetic"] * 3,
                          "category": ["RF", "RF", "RG", "SR", "SR", "ST"],
                          "ptrm": [0.6, 0.7, 0.5, 0.1, np.nan, 0.3],
                          "status": ["ok"] * 4 + ["error", "ok"]})
    out = plot_scores(table, tmp_path / "s.png", figsize=(6, 3), dpi=50)
    assert _png(out).shape[:2] == (150, 300)
    csv = tmp_path / "scores.csv"
    table.to_csv(csv, index=False)
    assert main(["plot", "scores", str(csv), str(tmp_path / "c.png")]) == 0
    assert main(["plot", "scores", str(csv), str(tmp_path / "c.png"), "--column", "nope"]) == 2
