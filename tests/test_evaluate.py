"""``ptrmgeo evaluate``: inputs (GeoTIFF, 16-bit PNG, .npy), bad input, report, statistics."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.evaluate import stats
from ptrmgeo.evaluate.inputs import load_height_map, parse_length

DEMS = Path(__file__).resolve().parents[1] / "catalogs" / "dems"
REAL = ("srtm30m_bigtujunga_utm11.tif", "srtm3_jacksboro_fault_tennessee.tif",
        "srtmgl3_boulder_creek_colorado.tif")


@pytest.fixture(scope="module")
def real_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("real")
    rows = ["file,terrain_type_guess"]
    for name in REAL:
        shutil.copy(DEMS / name, d / name)
    rows += [f"{REAL[0]},fluvial (mountains)", f"{REAL[1]},fluvial (ridges)",
             f"{REAL[2]},glacial (valleys)"]
    (d / "MANIFEST.csv").write_text("\n".join(rows) + "\n")
    return d


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))


def _sp(seed: int, n: int = 96) -> np.ndarray:
    import ptrmgeo

    return ptrmgeo.synth("SP", size=n, seed=seed, relief="mountains").values


@pytest.fixture(scope="module")
def gen_dirs(tmp_path_factory):
    """Two generator versions: 'noise' (SP .npy in 0.5 m units) and 'eroded' (SF 16-bit PNG)."""
    from PIL import Image

    import ptrmgeo

    root = tmp_path_factory.mktemp("gen")
    noise, eroded = root / "noise", root / "eroded"
    noise.mkdir()
    eroded.mkdir()
    for s in (1, 2, 3):
        np.save(noise / f"sp{s}.npy", _sp(s) * 2.0)  # 0.5 m per unit
        z = ptrmgeo.synth("SF", size=96, seed=s, relief="mountains").values
        Image.fromarray(np.round(z * 2.0).astype(np.uint16)).save(eroded / f"sf{s}.png")
    return noise, eroded


def test_parse_length():
    assert parse_length("30m") == 30.0
    assert parse_length("0.2km") == 200.0
    with pytest.raises(ParameterError, match="cell size"):
        parse_length("thirty")
    with pytest.raises(ParameterError, match="positive"):
        parse_length("-5m")


def test_png_and_npy_read_with_cell_size_and_z_scale(tmp_path):
    from PIL import Image

    z = np.arange(64 * 80, dtype=np.uint16).reshape(64, 80)
    Image.fromarray(z).save(tmp_path / "h.png")
    np.save(tmp_path / "h.npy", z.astype(np.float32))
    for name in ("h.png", "h.npy"):
        dem = load_height_map(tmp_path / name, cell_size="30m", z_scale=0.1)
        assert dem.shape == (64, 80)
        assert float(dem.values[1, 0]) == pytest.approx(8.0)  # 80 units x 0.1 m
        assert abs(float(dem.rio.transform().a)) == pytest.approx(30.0)
    with pytest.raises(InputError, match="--cell-size"):
        load_height_map(tmp_path / "h.png")
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "c.png")
    with pytest.raises(InputError, match="colour image"):
        load_height_map(tmp_path / "c.png", cell_size=30)


def test_energy_distance_and_comparison_logic():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(40, 4))
    same1, same2 = rng.normal(size=(15, 4)), rng.normal(size=(15, 4))
    far = rng.normal(1.5, 1.0, size=(15, 4))
    # E(X, X) = 2 mean over all pairs - 2 mean over distinct pairs = -2/(n-1) x that mean
    d = stats._dist(ref, ref)
    assert stats.energy_distance(ref, ref) == pytest.approx(2 * d.mean() - 2 * d.sum() / (40 * 39))
    # scipy (1-D) is the square root of the same statistic with all-pairs (V) within means
    from scipy.stats import energy_distance as scipy_1d
    x, y = rng.normal(size=300), rng.normal(0.5, 1, size=200)
    v = stats.energy_distance(x[:, None], y[:, None])
    wx = np.abs(x[:, None] - x[None]).sum() / (300 * 299)
    wy = np.abs(y[:, None] - y[None]).sum() / (200 * 199)
    assert v == pytest.approx(scipy_1d(x, y) ** 2 - wx / 300 - wy / 200, rel=1e-9)
    iv = stats.bootstrap_distance(far, ref, n_boot=200)
    assert iv.lo < iv.value < iv.hi and iv.lo > 0
    c = stats.compare(same1, far, ref, n_boot=300, seed=2)
    assert c.significant and c.better == "A" and c.diff.hi < 0
    c = stats.compare(far, same1, ref, n_boot=300, seed=2)
    assert c.significant and c.better == "B"
    c = stats.compare(same1, same2, ref, n_boot=300, seed=2)
    assert not c.significant and c.better == "neither" and c.diff.lo < 0 < c.diff.hi
    with pytest.raises(ParameterError, match="2 DEMs"):
        stats.compare(same1[:1], same2, ref)


def test_cli_report_on_png_and_npy_sets(tmp_path, real_dir, gen_dirs, capsys):
    noise, eroded = gen_dirs
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "junk.tif").write_bytes(b"not a tiff")
    np.save(bad / "flat.npy", np.full((96, 96), 5.0))
    np.save(bad / "ok.npy", _sp(4))
    out = tmp_path / "report"
    rc = main(["evaluate", str(noise), str(eroded), str(bad), "--out", str(out),
               "--reference", str(real_dir), "--cell-size", "200m", "--z-scale", "0.5",
               "--compare", "noise,eroded", "--renders", "1", "--bootstrap", "50"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "noise vs eroded:" in text and "report ->" in text
    for f in ("index.html", "summary.md", "dems.parquet", "sets.parquet", "sets.png",
              "measures.png", "comparisons.parquet"):
        assert (out / f).is_file(), f
    dems = pd.read_parquet(out / "dems.parquet")
    assert len(dems) == 9
    st = dict(zip(dems["name"], dems["status"], strict=True))
    assert st["junk.tif"] == "error" and st["flat.npy"] == "constant"
    assert st["sp1.npy"] == st["sf1.png"] == st["ok.npy"] == "ok"
    ok = dems[dems["status"] == "ok"]
    assert ok["nearest_terrain"].isin(["fluvial", "glacial"]).all()
    assert ok["realism"].between(0, 1).all()
    # the eroded PNGs drain: no closed depressions; the noise has them
    assert (ok[ok["set"] == "eroded"]["closed_depression_share"] < 0.02).all()
    assert (ok[ok["set"] == "noise"]["closed_depression_share"] > 0.05).all()
    sets = pd.read_parquet(out / "sets.parquet").set_index("set")
    assert sets.loc["broken", "failed"] == 2
    assert (sets["energy_lo"] <= sets["energy"]).all() and (sets["energy"] <=
                                                           sets["energy_hi"]).all()
    md = (out / "summary.md").read_text()
    assert "constant height map" in md and "## Comparisons" in md
    renders = sorted((out / "renders").glob("*.png"))
    assert len(renders) == 3  # one per set
    from PIL import Image

    with Image.open(renders[0]) as im:
        assert im.width == 4 * 300  # generated and real, hillshade and rendered


def test_cli_errors(tmp_path, real_dir, capsys):
    np.save(tmp_path / "a.npy", _sp(1))
    assert main(["evaluate", str(tmp_path / "nothing.tif"), "--out", str(tmp_path / "o")]) != 0
    assert "no such files" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path / "a.npy"), "--out", str(tmp_path / "o"),
                 "--reference", str(real_dir), "--compare", "x", "--renders", "0"]) != 0
    assert "two set names" in capsys.readouterr().err
