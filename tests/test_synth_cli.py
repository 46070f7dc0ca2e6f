"""ptrmgeo synth / synth-set / synth-kinds, called in-process."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import rasterio

from ptrmgeo.cli import main
from ptrmgeo.synth.api import synth


def test_synth_writes_tiled_deflate_float32_geotiff(tmp_path, capsys):
    out = tmp_path / "sm.tif"
    rc = main(["synth", "SM", str(out), "--size", "64", "--cell", "100", "--seed", "4",
               "--param", "h=0.5", "--relief", "10", "510"])
    assert rc == 0 and "SM 64x64" in capsys.readouterr().out
    with rasterio.open(out) as src:
        assert src.dtypes == ("float32",) and src.crs.to_epsg() == 3857
        assert src.compression.name.lower() == "deflate"
        assert src.block_shapes == [(32, 32)]  # tiled
        assert src.res == (100.0, 100.0)
        z = src.read(1)
    expect = synth("SM", size=64, cell=100.0, seed=4, h=0.5, relief=(10, 510)).values
    np.testing.assert_array_equal(z, expect)


def test_synth_bad_param_is_one_line_error(tmp_path, capsys):
    rc = main(["synth", "ST", str(tmp_path / "x.tif"), "--size", "32", "--param", "talus=120"])
    err = capsys.readouterr().err
    assert rc == 2 and "talus" in err and "(0, 90)" in err and "Traceback" not in err
    rc = main(["synth", "ST", str(tmp_path / "x.tif"), "--param", "talus"])
    assert rc == 2 and "NAME=VALUE" in capsys.readouterr().err
    assert not (tmp_path / "x.tif").exists()


def test_synth_set_writes_catalog_score_can_read(tmp_path):
    out = tmp_path / "set"
    rc = main(["synth-set", str(out), "--per-category", "2", "--seed", "9", "--size", "32",
               "--kinds", "SP,SM,SF"])
    assert rc == 0
    with open(out / "catalog.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["id", "path", "group", "category", "score"]
    assert [r["category"] for r in rows] == ["SP", "SP", "SM", "SM", "SF", "SF"]
    assert {r["group"] for r in rows} == {"synthetic"} and {r["score"] for r in rows} == {""}
    for r in rows:
        with rasterio.open(out / r["path"]) as src:  # relative to the catalog
            assert src.shape == (32, 32)
    meta = json.loads((out / "synth-set.json").read_text())
    seeds = [d["seed"] for d in meta["dems"]]
    assert len(set(seeds)) == len(seeds)
    # the set is reproducible from its master seed
    rc = main(["synth-set", str(tmp_path / "again"), "--per-category", "2", "--seed", "9",
               "--size", "32", "--kinds", "SP,SM,SF"])
    with rasterio.open(out / rows[4]["path"]) as a, \
            rasterio.open(tmp_path / "again" / rows[4]["path"]) as b:
        assert a.read().tobytes() == b.read().tobytes()


def test_synth_set_catalog_reads_with_project_reader(tmp_path):
    catalog = pytest.importorskip("ptrmgeo.io.catalog")
    out = tmp_path / "set"
    assert main(["synth-set", str(out), "--per-category", "1", "--size", "32",
                 "--kinds", "SR,SC"]) == 0
    items = catalog.read_csv_catalog(out / "catalog.csv")
    assert [(i.id, i.group, i.category) for i in items] == [
        ("SR_000", "synthetic", "SR"), ("SC_000", "synthetic", "SC")]
    assert all(Path(i.path).is_file() for i in items)


def test_synth_set_rejects_unknown_kind(tmp_path, capsys):
    assert main(["synth-set", str(tmp_path), "--kinds", "SP,RF", "--size", "32"]) == 2
    assert "RF" in capsys.readouterr().err


def test_synth_kinds_lists_every_parameter(capsys):
    assert main(["synth-kinds"]) == 0
    text = capsys.readouterr().out
    words = ("SP:", "SR:", "SM:", "ST:", "SF:", "SC:", "uplift", "diffusivity", "talus",
             "sea_share")
    for word in words:
        assert word in text


@pytest.mark.parametrize("kind", ["sp", "SC"])
def test_synth_kind_case_insensitive(tmp_path, kind):
    assert main(["synth", kind, str(tmp_path / "a.tif"), "--size", "32"]) == 0


def test_unwritable_output_names_the_file(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rc = main(["synth", "SP", str(blocker / "x.tif"), "--size", "32"])
    err = capsys.readouterr().err
    assert rc == 2 and "x.tif" in err and "Traceback" not in err


def test_synth_base_erodes_an_existing_dem(tmp_path, capsys):
    sp = tmp_path / "sp.tif"
    assert main(["synth", "SP", str(sp), "--size", "64", "--seed", "2"]) == 0
    out = tmp_path / "sf.tif"
    assert main(["synth", "SF", str(out), "--base", str(sp), "--param", "rain=0.5"]) == 0
    with rasterio.open(sp) as a, rasterio.open(out) as b:
        z0, z1 = a.read(1).astype(float), b.read(1).astype(float)
        assert b.crs == a.crs and b.transform == a.transform
        tags = b.tags()
    assert np.abs(z1 - z0).mean() > 1.0  # eroded
    assert "sediment_exported_m3" in tags and tags["kind"] == "SF"
    exported = float(tags["sediment_exported_m3"]) / 200.0**2
    assert abs(z1.sum() + exported - z0.sum()) / z0.sum() < 1e-5
    assert main(["synth", "SP", str(tmp_path / "x.tif"), "--base", str(sp)]) == 2
    assert "ST, SF or SC" in capsys.readouterr().err


def test_synth_relief_preset_and_sea_nodata(tmp_path, capsys):
    out = tmp_path / "sc.tif"
    assert main(["synth", "SC", str(out), "--size", "64", "--relief", "hills",
                 "--param", "steps=10"]) == 0
    assert "sea (NaN)" in capsys.readouterr().out
    with rasterio.open(out) as src:
        z = src.read(1, masked=True)
        assert np.isnan(src.nodata) and z.mask.any() and float(z.min()) > 0.0
        assert src.tags()["relief"] == "hills"
    rc = main(["synth", "SP", str(tmp_path / "x.tif"), "--size", "32", "--relief", "everest"])
    err = capsys.readouterr().err
    assert rc == 2 and "everest" in err and "hills, mountains, alpine" in err


def test_synth_gallery_renders_every_kind(tmp_path, capsys):
    from PIL import Image

    from ptrmgeo.reports.gallery import KIND_ORDER, geomorphon_fractions

    out = tmp_path / "g.png"
    # no shared corpus in this folder: the real row comes from catalogs/dems
    assert main(["synth-gallery", str(out), "--seeds", "1", "--size", "32",
                 "--real", str(tmp_path / "none")]) == 0
    with Image.open(out) as im:
        w, h = im.size
        px = np.asarray(im.convert("RGB"))
    assert (w, h) == (360, (len(KIND_ORDER) + 1) * 270)
    for row in range(len(KIND_ORDER) + 1):  # every tile shows terrain, not only sky
        tile = px[row * 270:(row + 1) * 270, :360].astype(int)
        assert (np.abs(tile - tile[0, 0]).sum(axis=2) > 60).mean() > 0.1
    f = geomorphon_fractions(synth("SF", size=64, seed=1))
    assert len(f) == 10 and abs(sum(f.values()) - 1.0) < 1e-9
    assert f["valley"] > 0.1 and f["ridge"] > 0.1  # a valley network between ridges


def test_synth_gallery_table_has_a_row_per_kind_and_preset(tmp_path):
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.reports.gallery import KIND_ORDER, table

    md = table(seeds=(1,), size=32, presets=("hills",), real_root=tmp_path / "none")
    lines = md.splitlines()
    cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    assert cells[0][:3] == ["kind / real group", "relief", "slope mean °"]
    assert cells[0][-10:] == [f"{n} %" for n in PAPER_ORDER]
    assert set(lines[1]) <= set("|:-")  # the Markdown separator row
    assert [r[:2] for r in cells[2:]] == [[k, "hills"] for k in KIND_ORDER]
    for row in cells[2:]:  # geomorphon percentages of one DEM add up to 100
        assert len(row) == len(cells[0]) and abs(sum(map(float, row[-10:])) - 100) < 0.6


def test_gallery_labels_keep_their_spaces_and_real_tiles_fall_back(tmp_path):
    from ptrmgeo.realdata import bundled_dems
    from ptrmgeo.reports.gallery import _label, real_tiles

    blank = np.full((270, 360, 3), 128, np.uint8)

    def ink(text):  # columns with dark label pixels
        return np.flatnonzero((_label(blank, text).min(axis=2) < 60).any(axis=0))

    spaced, joined = ink("SP seed 1"), ink("SPseed 1")
    assert spaced.max() - joined.max() >= 3  # the space takes room
    tiles = real_tiles(tmp_path / "none")
    assert len(tiles) == 3 and all(p.is_file() and p.parent == bundled_dems() for p, _, _ in tiles)
    assert [lab.split(" (")[0] for _, lab, _ in tiles] == [
        "real: Kangchenjunga", "real: Franconia", "real: Big Tujunga"]


def test_sea_renders_as_water_not_holes():
    from ptrmgeo.reports.render import WATER, RenderSettings, render

    dem = synth("SC", size=64, seed=1)
    assert np.isnan(dem.values).any()
    s = RenderSettings(width=120, height=90, supersample=1)
    holes, wet = render(dem, s), render(dem, s, water=WATER)
    water = np.asarray(WATER) * 255
    # blue-dominant pixels (water, lit by the sky) appear only with water=...
    def blue(img):
        return ((img[..., 2].astype(int) - img[..., 0]) > 40).mean()
    assert blue(wet) > blue(holes) + 0.05
    assert water[2] > water[0]
    # land pixels are the same colours either way where there is no sea nearby
    assert (render(synth("SF", size=64, seed=1), s, water=WATER)
            == render(synth("SF", size=64, seed=1), s)).all()
