"""A mosaic of overlapping SRTM-style tiles, chunked, equals GRASS on the whole raster."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.windows import Window

from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem

pytestmark = pytest.mark.grass


def _tiles(src_path, out_dir, rows, cols, size):
    """Cut the top-left rows x cols of ``src_path`` into 2 x 2 tiles that share one
    row/column at their edges, as SRTM tiles do."""
    paths = []
    with rasterio.open(src_path) as src:
        prof = src.profile.copy()
        for i, r0 in enumerate((0, size - 1)):
            for j, c0 in enumerate((0, size - 1)):
                w = Window(c0, r0, min(size, cols - c0), min(size, rows - r0))
                p = out_dir / f"tile_{i}{j}.tif"
                prof.update(driver="GTiff", width=w.width, height=w.height,
                            transform=src.window_transform(w))
                for k in ("blockxsize", "blockysize", "tiled"):
                    prof.pop(k, None)
                with rasterio.open(p, "w", **prof) as dst:
                    dst.write(src.read(1, window=w), 1)
                paths.append(p)
        whole = out_dir / "whole.tif"
        w = Window(0, 0, cols, rows)
        prof.update(width=cols, height=rows, transform=src.window_transform(w))
        with rasterio.open(whole, "w", **prof) as dst:
            dst.write(src.read(1, window=w), 1)
    return paths, whole


@pytest.mark.parametrize("kw", [dict(search=10), dict(search=6, skip=1, comparison="anglev2")])
def test_latlon_mosaic_equals_grass(dems, tmp_path, grass_oracle, kw):
    tiles, whole = _tiles(dems / "srtm3_N27E088_kangchenjunga.tif", tmp_path, 161, 171, 90)
    mosaic = open_dem([str(p) for p in tiles], chunks=(45, 64))
    assert mosaic.shape == (161, 171) and hasattr(mosaic.data, "dask")
    got = geomorphons(mosaic, **kw).compute().values
    args = [f"{k}={v}" for k, v in kw.items()]
    ref = grass_oracle(whole, tmp_path / "g", *args)["forms"]
    assert int((got != ref).sum()) == 0
    np.testing.assert_array_equal(got, geomorphons(open_dem(whole), **kw).values)
