"""The lazy map's fast resampler (ptrmgeo.ptrm.boxavg) computes GDAL's average."""

from __future__ import annotations

import numpy as np
import rasterio
from affine import Affine
from rasterio.enums import Resampling
from rasterio.vrt import WarpedVRT
from rasterio.windows import Window

from ptrmgeo.io.dem import open_dem
from ptrmgeo.pipeline.grid import target_grid
from ptrmgeo.pipeline.warp import _source_window
from ptrmgeo.ptrm.boxavg import box_average


def test_whole_cell_factors_give_block_means_without_voids():
    z = np.arange(36, dtype=np.float32).reshape(6, 6)
    z[0, 0] = np.nan
    out = box_average(z, src_transform=Affine(1, 0, 0, 0, -1, 6), src_crs=None,
                      dst_transform=Affine(3, 0, 0, 0, -3, 6), dst_crs=None, shape=(2, 2))
    blocks = z.reshape(2, 3, 2, 3)
    np.testing.assert_allclose(out, np.nanmean(blocks, axis=(1, 3)), rtol=1e-6)
    half = box_average(z, src_transform=Affine(1, 0, 0, 0, -1, 6), src_crs=None,
                       dst_transform=Affine(1.5, 0, 0, 0, -1.5, 6), dst_crs=None, shape=(1, 1))
    # a 1.5-cell box: cell 0 whole and cell 1 half along each axis; the void left out
    expected = (0.5 * z[0, 1] + 0.5 * z[1, 0] + 0.25 * z[1, 1]) / 1.25
    assert np.isclose(half[0, 0], expected, rtol=1e-6)


def test_equals_gdal_average_with_an_exact_transformer_on_real_relief(dems):
    """SRTM 3" Kangchenjunga (lat-lon) -> 200 m azimuthal equidistant: the same kernel as
    GDAL's, so equal to GDAL run with a (nearly) exact transformer, to centimetres."""
    path = str(dems / "srtm3_N27E088_kangchenjunga.tif")
    dem = open_dem(path)
    grid = target_grid(dem, target_res=200.0)
    r, c = (100, 400), (150, 450)
    with rasterio.open(path) as src, WarpedVRT(
            src, crs=grid.crs, transform=grid.transform, width=grid.shape[1],
            height=grid.shape[0], resampling=Resampling.average, dtype="float32",
            nodata=np.nan, src_nodata=src.nodata, tolerance=1e-6) as vrt:
        gdal = vrt.read(1, window=Window(c[0], r[0], c[1] - c[0], r[1] - r[0]))
        r0, r1, c0, c1 = _source_window(grid.transform, grid.crs, src.crs, src.transform,
                                        src.shape, r, c)
        z = src.read(1, window=Window(c0, r0, c1 - c0, r1 - r0), out_dtype="float32")
        transform = src.transform @ Affine.translation(c0, r0)
    out = box_average(z, src_transform=transform, src_crs=dem.rio.crs,
                      dst_transform=grid.transform @ Affine.translation(c[0], r[0]),
                      dst_crs=grid.crs, shape=gdal.shape)
    np.testing.assert_array_equal(np.isfinite(out), np.isfinite(gdal))
    d = np.abs(out - gdal)[np.isfinite(gdal)]
    assert d.size > 80_000 and float(np.std(z)) > 500  # steep, high relief
    assert np.sqrt(np.mean(d ** 2)) < 0.2 and np.quantile(d, 0.999) < 2.0
