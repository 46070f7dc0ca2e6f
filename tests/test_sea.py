"""Sea masking by default: open water at sea level goes, land below sea level stays."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import OutOfScaleError
from ptrmgeo.ptrm.prepare import prepare_dem
from ptrmgeo.ptrm.sea import sea_mask

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
COAST = SHARED / "real2" / "vfp3_N37W123_san_francisco_point_reyes.tif"
DELTA = SHARED / "real2" / "vfp3_N38W122_sacramento_delta.tif"


def _island(n: int = 120) -> np.ndarray:
    """A hill in the east, sea (exactly 0 m) in the west, a polder and a pond inside."""
    rng = np.random.default_rng(0)
    z = 50.0 + 400.0 * rng.random((n, n))
    z[:, : n // 3] = 0.0  # sea along the west edge
    z[60:70, 80:90] = -4.0  # enclosed polder below sea level
    z[0:3, 100:103] = 0.0  # a tiny edge pond (below the size limit)
    z[90:95, 90:95] = np.nan  # a void
    return z


def _dem(z: np.ndarray, res: float = 200.0) -> xr.DataArray:
    ny, nx = z.shape
    da = xr.DataArray(z.astype(np.float32), dims=("y", "x"),
                      coords={"y": 1e6 - res * (np.arange(ny) + 0.5),
                              "x": res * (np.arange(nx) + 0.5)})
    return da.rio.write_crs("EPSG:32633").rio.write_transform(Affine(res, 0, 0, 0, -res, 1e6))


def test_sea_is_the_large_flat_edge_region_only():
    z = _island()
    m = sea_mask(z)
    assert m[:, :40].all()  # the sea
    assert not m[60:70, 80:90].any()  # polder below sea level stays
    assert not m[0:3, 100:103].any()  # tiny pond stays
    assert not m[90:95, 90:95].any()  # voids are not sea
    assert m.sum() == 120 * 40
    # a DataArray in, a DataArray out on the same grid
    da = sea_mask(_dem(z))
    assert isinstance(da, xr.DataArray) and da.dims == ("y", "x")
    np.testing.assert_array_equal(da.values, m)


def test_a_basin_below_sea_level_reaching_the_edge_is_not_sea_by_default():
    z = _island()
    ramp = np.linspace(-80.0, -1.0, 40)  # Dead-Sea-like shore: below 0 but not flat
    z[:, :40] = ramp[None, :]
    assert not sea_mask(z).any()
    # a sea level given by the user means every large edge region at or below it
    assert sea_mask(z, sea_level=0.0, require_flat=False)[:, :40].all()


def test_prepare_masks_sea_by_default_and_keep_sea_keeps_it():
    dem = _dem(_island())
    out = prepare_dem(dem, min_cells=16)
    assert out.attrs["sea_fraction"] == pytest.approx(40 / 120)
    assert np.isnan(out.values[:, :40]).all()
    assert np.isfinite(out.values[60:70, 80:90]).all()  # polder kept
    assert np.isnan(out.values[90:95, 90:95]).all()  # void stays a void
    assert "masked as sea" in out.attrs["ptrm_prepare"]
    kept = prepare_dem(dem, keep_sea=True, min_cells=16)
    assert kept.attrs["sea_fraction"] == 0.0 and np.isfinite(kept.values[:, :40]).all()


def test_ptrm_reports_the_sea_share_in_row_and_notes():
    from ptrmgeo.ptrm.api import ptrm

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = ptrm(_dem(_island()), model="paper-eq1")
        k = ptrm(_dem(_island()), model="paper-eq1", keep_sea=True)
    assert r.to_row()["sea_fraction"] == pytest.approx(1 / 3)
    assert any("sea masked: 33.3%" in n for n in r.notes)
    assert k.to_row()["sea_fraction"] == 0.0 and r.parameters["n_valid"] < k.parameters["n_valid"]


def test_coarse_dem_is_out_of_scale_not_upsampled():
    with pytest.raises(OutOfScaleError, match=r"5\.0x coarser"):
        prepare_dem(_dem(_island(), res=1000.0))
    with pytest.raises(OutOfScaleError, match="need at least 64"):
        prepare_dem(_dem(_island(40)), min_cells=64)


def _read(path: Path) -> np.ndarray:
    import rasterio

    with rasterio.open(path) as src:
        return src.read(1).astype(np.float64)


@pytest.mark.skipif(not COAST.exists(), reason="../shared/data/real2 not present")
def test_real_coast_tile_loses_its_sea():
    z = _read(COAST)  # San Francisco / Point Reyes: ~60 % sea stored as 0 m
    m = sea_mask(z)
    assert 0.55 < m.mean() < 0.65
    assert (z[m] == 0).all() and (z[~m] > 0).mean() > 0.99


@pytest.mark.skipif(not DELTA.exists(), reason="../shared/data/real2 not present")
def test_real_delta_keeps_its_land_below_sea_level():
    z = _read(DELTA)  # Sacramento delta: Suisun Bay at 0 m, a few cells of land below 0 m
    m = sea_mask(z)
    assert 0.005 < m.mean() < 0.02  # only the bay (1.2 %) is water
    assert (z[m] == 0).mean() > 0.99
    below = z < 0
    assert (below & ~m).sum() >= 8  # the inland cells below sea level stay
    # everything masked reaches the edge through water
    from scipy import ndimage

    lab, _ = ndimage.label(m, structure=np.ones((3, 3)))
    edge = set(np.r_[lab[0], lab[-1], lab[:, 0], lab[:, -1]].tolist()) - {0}
    assert set(np.unique(lab[m]).tolist()) <= edge
