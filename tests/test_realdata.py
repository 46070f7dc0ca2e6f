"""Where the shared real corpus is read: argument, $PTRMGEO_REAL_DATA, ../shared/data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ptrmgeo.realdata import ENV_VAR, data_root


def test_argument_then_environment_then_shared_beside_the_checkout(monkeypatch, tmp_path):
    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.chdir(tmp_path)
    assert data_root() == tmp_path.parent / "shared" / "data"
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "env"))
    assert data_root() == tmp_path / "env"
    assert data_root(tmp_path / "given") == tmp_path / "given"


def test_gallery_and_realism_read_the_same_root(monkeypatch, tmp_path):
    import rasterio
    from rasterio.transform import from_origin

    from ptrmgeo.realism import corpus
    from ptrmgeo.reports import gallery

    real = tmp_path / "real"
    real.mkdir()
    z = np.add.outer(np.arange(48.0), np.arange(48.0)) * 5 + 100
    z += 30 * np.sin(np.arange(48.0) / 3)[None, :]
    with rasterio.open(real / "hill.tif", "w", driver="GTiff", width=48, height=48, count=1,
                       dtype="float32", crs="EPSG:32633",
                       transform=from_origin(500_000, 5_000_000, 200, 200)) as dst:
        dst.write(z.astype(np.float32), 1)
    (real / "MANIFEST.csv").write_text("file,terrain_type_guess\nhill.tif,fluvial hills\n")
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    assert corpus.data_root() == Path(tmp_path)
    rows = gallery.real_rows()  # no --real: the environment's corpus
    assert [(r["file"], r["group"]) for r in rows] == [("hill.tif", "fluvial")]
