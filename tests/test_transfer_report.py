"""The transfer report's tables (no torch needed: the report only reads DEMs and scores)."""

from __future__ import annotations

import numpy as np
import pytest
import rioxarray  # noqa: F401
import xarray as xr


def test_report_tables_forms_in_paper_order_and_ptrm_change():
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.reports.transfer import Side, render_markdown

    heights = {"min_m": 0.0, "max_m": 10.0, "mean_m": 5.0, "std_m": 1.0, "mean_slope_deg": 3.0}
    fb = {n: 0.1 for n in PAPER_ORDER}
    fa = dict(fb, valley=0.15, slope=0.05)
    res = {"before": Side(heights, fb, 0.42), "after": Side(dict(heights, max_m=12.0), fa, 0.61),
           "missing": None, "model": "paper-eq1"}
    text = render_markdown(res, title="T", meta={"input": "a.tif"})
    rows = [ln for ln in text.splitlines()
            if ln.startswith("| ") and ") |" in ln and not ln.startswith("| form")]
    assert [r.split()[1] for r in rows] == list(PAPER_ORDER)
    assert "| valley (valley) | 0.1000 | 0.1500 | +0.0500 |" in text
    assert "| max_m | 10.00 | 12.00 | 2.00 |" in text
    assert "before 0.420, after 0.610, change +0.190" in text


def test_height_stats_use_ground_metres_on_latlon_grids():
    from ptrmgeo.reports.transfer import height_stats

    # a plane rising 1 m per cell eastwards on a 3" lat-lon grid at 60 N: cells are ~46 m
    res = 3 / 3600
    x = 10 + res * (np.arange(40) + 0.5)
    y = 60 - res * (np.arange(30) + 0.5)
    dem = xr.DataArray(np.tile(np.arange(40, dtype=np.float32), (30, 1)), dims=("y", "x"),
                       coords={"y": y, "x": x}).rio.write_crs("EPSG:4326")
    from ptrmgeo.geo import cell_size_m

    cx = cell_size_m(dem).x
    assert 45 < cx < 47
    assert height_stats(dem)["mean_slope_deg"] == pytest.approx(np.degrees(np.arctan(1 / cx)))
