"""Figures: PNGs of the requested pixel size, GRASS colours on the forms map, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
import rioxarray  # noqa: F401  (registers .rio)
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
    h, w = _png(tmp_path / "f.png").shape[:2]
    assert h == 275 and w > h  # 5.5 in high, as wide as the map's shape and legend need
    assert main(["plot", "histogram", str(tif), str(tmp_path / "h.png"),
                 "--reference", str(tif)]) == 0
    out = tmp_path / "ptrm.tif"
    assert main(["map", str(tif), str(out), "--window", "4km", "--step", "1km",
                 "--model", "paper-eq1"]) == 0
    assert "PTRM map 12 x 16 cells (rows x cols; windows of 20 x 20 cells, step 5 x 5)" in \
        capsys.readouterr().out
    assert main(["plot", "ptrm-map", str(out), str(tmp_path / "m.png")]) == 0
    h, w = _png(tmp_path / "m.png").shape[:2]
    assert h == 550 and w > h
    with pytest.raises(SystemExit):
        main(["plot", "nothing"])


def test_uint8_dem_is_not_taken_for_forms(tmp_path, capsys, dems):
    volcano = dems / "r_volcano_maungawhau.tif"  # a uint8 DEM with heights 94..195
    assert main(["plot", "forms", str(volcano), str(tmp_path / "v.png")]) == 2
    assert "not a forms raster (values up to 195" in capsys.readouterr().err
    from ptrmgeo.io.forms import is_forms_file

    assert not is_forms_file(volcano)


def test_scores_plot(tmp_path):
    import pandas as pd

    from ptrmgeo.reports.plot import plot_scores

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


# ------------------------------------------------------------------ what a reader sees


def _georef_forms(rng, shape=(60, 80), crs="EPSG:32633", res=200.0):
    f = _forms(rng, shape)
    f = f.assign_coords(y=12000 - res * (np.arange(shape[0]) + 0.5),
                        x=res * (np.arange(shape[1]) + 0.5))
    f.attrs["source"] = "/some/long/path/forms_of_the_alps.tif"
    return f.rio.write_crs(crs)


def _inside_figure(fig) -> None:
    """Every tick label, axis label, title and legend lies wholly on the canvas."""
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    w, h = fig.bbox.width, fig.bbox.height
    for ax in [*fig.axes, *(c for a in fig.axes for c in a.child_axes)]:
        texts = [*ax.get_xticklabels(), *ax.get_yticklabels(), ax.xaxis.label, ax.yaxis.label,
                 ax.title]
        for t in texts:
            if not t.get_text() or not t.get_visible():
                continue
            bb = t.get_window_extent(renderer)
            assert bb.x0 >= -1 and bb.y0 >= -1 and bb.x1 <= w + 1 and bb.y1 <= h + 1, \
                f"{t.get_text()!r} is cut off: {bb} outside {w} x {h}"
        if ax.get_legend() is not None:
            bb = ax.get_legend().get_window_extent(renderer)
            assert bb.x0 >= -1 and bb.x1 <= w + 1, "the legend is cut off"


def _fills_canvas(fig) -> None:
    """Map, labels and legend (or colour bar) span the canvas: no wide empty margins."""
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    bb = fig.axes[0].get_tightbbox(renderer)
    assert bb.width > 0.85 * fig.bbox.width and bb.height > 0.85 * fig.bbox.height, \
        f"content {bb.width:.0f} x {bb.height:.0f} px on a {fig.bbox.width:.0f} x " \
        f"{fig.bbox.height:.0f} px canvas"


def test_forms_figure_labels_units_crs_and_layout(rng):
    from ptrmgeo.reports.plot import forms_figure

    fig = forms_figure(_georef_forms(rng, (400, 300), res=30.0), dpi=60)  # 12 x 9 km
    ax = fig.axes[0]
    title = ax.get_title()
    assert "forms_of_the_alps.tif" in title and "/some/long/path" not in title
    assert "400 x 300 cells (rows x cols)" in title
    assert ax.get_xlabel().startswith("easting (m)") and "EPSG:32633" in ax.get_xlabel()
    assert "UTM zone 33N" in ax.get_xlabel() and ax.get_ylabel() == "northing (m)"
    _inside_figure(fig)
    _fills_canvas(fig)
    # lat-lon: degrees, and a degree of longitude drawn shorter than one of latitude
    ll = _forms(rng, (120, 120)).assign_coords(y=43 - (np.arange(120) + 0.5) / 120,
                                              x=1 + (np.arange(120) + 0.5) / 120)
    fig = forms_figure(ll.rio.write_crs("EPSG:4326"), dpi=60)
    ax = fig.axes[0]
    assert ax.get_xlabel().startswith("longitude (°)") and "EPSG:4326" in ax.get_xlabel()
    assert ax.get_ylabel() == "latitude (°)"
    assert ax.get_aspect() == pytest.approx(1 / np.cos(np.radians(42.5)), rel=1e-3)
    _inside_figure(fig)
    _fills_canvas(fig)
    # big projected extents in km; no coordinates at all: cells
    fig = forms_figure(_georef_forms(rng, (200, 300), res=1000.0), dpi=60)
    assert fig.axes[0].get_xlabel().startswith("easting (km)")
    fig = forms_figure(_forms(rng), dpi=60)
    assert (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()) == ("column (cells)",
                                                                    "row (cells)")


def _ptrm(values, model="realism-v2"):
    values = np.asarray(values, dtype=float)
    ny, nx = values.shape
    m = xr.DataArray(values, dims=("y", "x"),
                     coords={"y": 5e4 - 2000 * (np.arange(ny) + 0.5),
                             "x": -4e4 + 2000 * (np.arange(nx) + 0.5)},
                     attrs={"model": model, "window": "20km", "window_cells": "100 x 100",
                            "source": "DEM.tif",
                            "projection": "azimuthal equidistant at 27.5000,88.5000; ..."})
    return m.rio.write_crs("+proj=aeqd +lat_0=27.5 +lon_0=88.5 +datum=WGS84 +units=m")


def test_ptrm_map_figure_scale_colour_bar_and_labels(rng):
    from ptrmgeo.reports.plot import ptrm_map_figure

    uniform = _ptrm(0.981 + 0.017 * rng.random((40, 30)))  # uniformly realistic terrain
    fig = ptrm_map_figure(uniform, dpi=60)
    ax = fig.axes[0]
    im = ax.get_images()[-1]
    assert (im.norm.vmin, im.norm.vmax) == (0.0, 1.0)  # PTRM's own scale, not 0.981..0.998
    assert "model realism-v2" in ax.get_title() and "20km (100 x 100 cells)" in ax.get_title()
    assert "PTRM of DEM.tif" in ax.get_title()
    assert ax.get_xlabel().startswith("easting (km)")
    assert "azimuthal equidistant at 27.5000,88.5000" in ax.get_xlabel()
    (cax,) = ax.child_axes
    assert "0 = like synthetic, 1 = like real" in cax.get_ylabel()
    _inside_figure(fig)
    _fills_canvas(fig)
    # the colour bar is exactly the height of the drawn map
    box, bar = ax.get_window_extent(), cax.get_window_extent()
    assert bar.y0 == pytest.approx(box.y0, abs=1) and bar.y1 == pytest.approx(box.y1, abs=1)
    # a tall map: still the map's height
    fig = ptrm_map_figure(_ptrm(rng.random((80, 20))), dpi=60)
    fig.draw(fig.canvas.get_renderer())
    box, bar = fig.axes[0].get_window_extent(), fig.axes[0].child_axes[0].get_window_extent()
    assert bar.height == pytest.approx(box.height, abs=1)
    # --stretch spreads the colours over the values; vmin/vmax set the ends
    im = ptrm_map_figure(uniform, stretch=True, dpi=60).axes[0].get_images()[-1]
    lo, hi = float(np.nanmin(uniform)), float(np.nanmax(uniform))
    assert (im.norm.vmin, im.norm.vmax) == pytest.approx((lo, hi))
    im = ptrm_map_figure(uniform, vmin=0.5, dpi=60).axes[0].get_images()[-1]
    assert (im.norm.vmin, im.norm.vmax) == (0.5, 1.0)


def test_ptrm_map_outside_the_scale_gets_arrows(rng, caplog):
    from ptrmgeo.reports.plot import ptrm_map_figure

    values = rng.random((10, 10)) * 1.2 - 0.1  # a paper preset: not bounded to 0..1
    fig = ptrm_map_figure(_ptrm(values, model="paper-eq1"), dpi=60)
    cb = fig.axes[0].child_axes[0]
    assert cb.get_ylabel() == "PTRM"  # no 0/1 meaning claimed for the preset
    assert fig.axes[0].get_images()[-1].colorbar.extend == "both"
    assert "outside the colour scale 0..1" in caplog.text


def test_ptrm_map_hillshade_under_the_map(tmp_path, dems):
    """The hillshade comes from the DEM, reprojected to the map's grid, drawn underneath."""
    from ptrmgeo.cli import main as cli
    from ptrmgeo.io.zarr_store import open_result
    from ptrmgeo.reports.plot import hillshade_for, ptrm_map_figure

    dem = dems / "srtm3_jacksboro_fault_tennessee.tif"
    store = tmp_path / "m.zarr"
    assert cli(["-q", "map", str(dem), str(store), "--window", "64", "--step", "8"]) == 0
    m = open_result(store)["ptrm"].load()
    hs = hillshade_for(m, dem, max_side=200)
    assert hs.rio.crs == m.rio.crs and max(hs.shape) == 200
    v = hs.values[np.isfinite(hs.values)]
    assert v.size > 0.8 * hs.size and 0 <= v.min() and v.max() <= 1 and v.std() > 0.05
    fig = ptrm_map_figure(m, hillshade=dem, dpi=60)
    shade, colours = fig.axes[0].get_images()
    assert shade.get_cmap().name == "gray" and colours.get_alpha() < 1
    assert shade.get_extent() == pytest.approx(colours.get_extent())
    # the CLI finds the map's own DEM (its 'source'); 'none' draws the map alone
    png = tmp_path / "m.png"
    assert cli(["-q", "plot", "ptrm-map", str(store), str(png), "--hillshade", str(dem)]) == 0
    assert cli(["-q", "plot", "ptrm-map", str(store), str(png), "--hillshade", "none"]) == 0
    assert cli(["-q", "plot", "ptrm-map", str(store), str(png), "--hillshade", "nope.tif"]) == 2


def test_plot_forms_of_a_zarr_store_and_histogram_of_a_dem(tmp_path, dems, capsys):
    """The README's 'plot forms mosaic.zarr' and 'plot histogram DEM.tif' (issue 32)."""
    from ptrmgeo.io.forms import open_forms

    dem = dems / "srtm3_jacksboro_fault_tennessee.tif"
    store = tmp_path / "g.zarr"
    assert main(["-q", "geomorphons", str(dem), str(store), "--search", "5",
                 "--outputs", "forms,intensity"]) == 0
    forms = open_forms(store)
    assert forms.dtype == np.uint8 and forms.rio.crs.to_epsg() == 4326
    tif = tmp_path / "g.tif"
    assert main(["-q", "geomorphons", str(dem), str(tif), "--search", "5"]) == 0
    np.testing.assert_array_equal(forms.values, open_forms(tif).values)
    assert main(["plot", "forms", str(store), str(tmp_path / "z.png")]) == 0
    only = tmp_path / "i.zarr"
    assert main(["-q", "geomorphons", str(dem), str(only), "--outputs", "intensity"]) == 0
    capsys.readouterr()
    assert main(["plot", "forms", str(only), str(tmp_path / "z.png")]) == 2
    assert "has no 'forms' output" in capsys.readouterr().err
    # a DEM's histogram: its forms at the options given, the same as the forms raster's
    from ptrmgeo.cli import build_parser
    from ptrmgeo.cli.plot import _forms_of
    from ptrmgeo.ptrm.histogram import form_histogram

    args = build_parser().parse_args(["plot", "histogram", str(dem), "x.png", "--search", "5"])
    np.testing.assert_array_equal(form_histogram(_forms_of(str(dem), args))["count"],
                                  form_histogram(open_forms(tif))["count"])
    assert main(["plot", "histogram", str(dem), str(tmp_path / "h.png"), "--search", "5"]) == 0
    assert _png(tmp_path / "h.png").shape[:2] == (450, 800)
