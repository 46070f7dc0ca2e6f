"""Window and step resolved once (Lattice), stored as JSON, read back from old maps too."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr
from affine import Affine

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.io.zarr_store import open_result
from ptrmgeo.pipeline.maps import map_dem, write_map
from ptrmgeo.ptrm.lattice import ATTR, Lattice
from ptrmgeo.ptrm.window import ptrm_map, window_class_counts

DEMS = Path(__file__).resolve().parents[1] / "catalogs" / "dems"
#: the attributes a map written before the lattice attribute carries (ptrmgeo 2d73809)
OLD_ATTRS = ("long_name", "model", "min_valid", "window_cells", "step_cells", "window",
             "step")


def _forms(rng, shape=(90, 70), res=200.0) -> xr.DataArray:
    ny, nx = shape
    x0, y0 = 300000.0, 4000000.0
    f = xr.DataArray(rng.integers(1, 11, shape).astype(np.uint8), dims=("y", "x"),
                     coords={"y": y0 - res * (np.arange(ny) + 0.5),
                             "x": x0 + res * (np.arange(nx) + 0.5)}, name="forms")
    return f.rio.write_crs("EPSG:32611").rio.write_transform(Affine(res, 0, x0, 0, -res, y0))


def test_resolved_on_the_grid_with_its_derived_values(rng):
    forms = _forms(rng)
    lat = Lattice.resolve("3km", "1000m", like=forms)
    assert lat == Lattice((15, 15), (5, 5), "3km", "1000m")
    assert lat.area == 225 and lat.out_shape(forms.shape) == (18, 14)
    assert Lattice.resolve(7, "3", like=forms) == Lattice((7, 7), (3, 3), "7", "3")
    with pytest.raises(ParameterError, match="window must be positive"):
        Lattice.resolve("0m", 3, like=forms)
    with pytest.raises(ParameterError, match="step must be two whole numbers"):
        Lattice((5, 5), (0, 2))


def test_map_stores_the_lattice_it_was_computed_on(rng, tmp_path):
    forms = _forms(rng)
    m = ptrm_map(forms, window="3km", step="1km", model="paper-eq1")
    lat = Lattice.resolve("3km", "1km", like=forms)
    # one JSON attribute, next to the readable strings maps have always had
    assert json.loads(m.attrs[ATTR]) == {"window_cells": [15, 15], "step_cells": [5, 5],
                                         "window": "3km", "step": "1km"}
    assert (m.attrs["window_cells"], m.attrs["step_cells"]) == ("15 x 15", "5 x 5")
    assert Lattice.from_attrs(m.attrs) == lat
    # the same map from a lattice given instead of the lengths
    given = ptrm_map(forms, lattice=lat, model="paper-eq1")
    np.testing.assert_array_equal(given.values, m.values)
    assert window_class_counts(forms, lattice=lat).attrs == \
        window_class_counts(forms, window="3km", step="1km").attrs
    write_map(m, tmp_path / "m.zarr", params={"test": 1}, progress=False)
    back = open_result(tmp_path / "m.zarr")["ptrm"]
    assert Lattice.from_attrs(back.attrs) == lat


def test_store_written_before_the_lattice_attribute_still_reads(rng, tmp_path):
    """A map store as the code before the lattice wrote it: only the attribute strings."""
    forms = _forms(rng)
    m = ptrm_map(forms, window="3km", step="1km", model="paper-eq1")
    old = m.copy()
    old.attrs = {k: v for k, v in m.attrs.items() if k in OLD_ATTRS}
    write_map(old, tmp_path / "old.zarr", params={"test": 1}, progress=False)
    back = open_result(tmp_path / "old.zarr")["ptrm"]
    assert ATTR not in back.attrs
    assert Lattice.from_attrs(back.attrs) == Lattice((15, 15), (5, 5), "3km", "1km")
    np.testing.assert_array_equal(back.values, m.values)
    with pytest.raises(InputError, match="no window lattice"):
        Lattice.from_attrs({"window": "3km"})


def test_map_dem_resolves_once_on_the_maps_grid():
    m = map_dem(DEMS / "srtm3_jacksboro_fault_tennessee.tif", window="12km",
                step="4km", model="paper-eq1")
    lat = Lattice.from_attrs(m.attrs)
    assert lat.window == (60, 60) and lat.step == (20, 20)  # 200 m cells
    t = m.rio.transform()
    assert (t.a, -t.e) == (200.0 * 20, 200.0 * 20)
