"""The output registry drives results, attributes, encodings and the CLI's choices."""

from __future__ import annotations

import numpy as np
import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
from ptrmgeo.io.write import output_encoding
from ptrmgeo.outputs import NAMES, OUTPUTS, by_name, normalise


def test_every_output_has_its_registry_dtype_nodata_and_units(dems):
    dem = open_dem(dems / "srtm3_jacksboro_fault_tennessee.tif")[:60, :70]
    ds = geomorphons(dem, search=5, outputs=NAMES)
    assert tuple(ds.data_vars) == NAMES
    for o in OUTPUTS:
        var = ds[o.name]
        assert var.dtype == o.dtype, o.name
        dtype, nodata = output_encoding(o.name)  # the GeoTIFF / Zarr encoding
        assert dtype == o.dtype and (nodata == o.nodata or np.isnan(nodata) and np.isnan(o.nodata))
        null = var.values[0, 0]  # the frame is NULL
        assert (np.isnan(null) if np.isnan(o.nodata) else null == o.nodata), o.name
        if o.name != "forms":
            assert var.attrs["units"] == o.units
        assert var.attrs["long_name"] == o.long_name


def test_slots_are_distinct_per_stack():
    ints = [o.slot for o in OUTPUTS if o.group == "pattern"]
    floats = [o.slot for o in OUTPUTS if o.is_float]
    assert sorted(ints) == list(range(3)) and sorted(floats) == list(range(8))


def test_unknown_outputs_are_refused_with_the_choices():
    assert normalise("forms, width,forms") == ("forms", "width")
    with pytest.raises(ParameterError, match="choose from forms, ternary"):
        normalise("forms,slope")
    with pytest.raises(ParameterError):
        by_name("slope")


def test_cli_refuses_unknown_outputs(tmp_path, dems, capsys):
    from ptrmgeo.cli import main

    with pytest.raises(SystemExit):
        main(["geomorphons", str(dems / "srtm3_jacksboro_fault_tennessee.tif"),
              str(tmp_path / "o.tif"), "--outputs", "forms,slope"])
    assert "unknown output(s) slope" in capsys.readouterr().err


def test_geotiff_of_several_lazy_outputs_runs_the_kernel_once(tmp_path, dems, monkeypatch):
    """Writing a lazy Dataset of several outputs computes each chunk once for all files."""
    import dask
    import rasterio

    import ptrmgeo.geomorphon.api as api
    from ptrmgeo.io.write import write_geotiff

    calls = []
    real = api.run_block

    def counting(*args, **kw):
        calls.append(args[2])  # the block's origin
        return real(*args, **kw)

    monkeypatch.setattr(api, "run_block", counting)
    dem = open_dem(dems / "srtm3_jacksboro_fault_tennessee.tif", chunks=(100, 200))
    outs = ("forms", "ternary", "intensity", "width")
    ds = geomorphons(dem, search=5, outputs=outs)
    with dask.config.set(scheduler="synchronous"):
        paths = write_geotiff(ds, tmp_path / "o.tif")
    n_chunks = len(ds.forms.chunks[0]) * len(ds.forms.chunks[1])
    assert n_chunks > 1 and len(calls) == n_chunks  # not once per output file
    ref = geomorphons(dem.compute(), search=5, outputs=outs)
    for name, p in zip(outs, paths, strict=True):
        with rasterio.open(p) as src:
            got = src.read(1)
        want = ref[name].values
        assert np.array_equal(got, want, equal_nan=want.dtype.kind == "f"), name
