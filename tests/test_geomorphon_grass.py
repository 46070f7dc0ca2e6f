"""Cell-for-cell parity with real GRASS GIS r.geomorphon (the oracle).

Each case runs GRASS 8.2.1 through ``../shared/tools/grass_geomorphon`` and ptrmgeo on
the same GeoTIFF and requires every cell of every requested output to be identical
(NULLs included, floats bit for bit).  Skipped where GRASS is not installed.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.gm_helpers import FLOAT_OUTPUTS, crop, grass_args, mismatches, ours, write_dem

pytestmark = pytest.mark.grass

ALL = ("forms", "ternary", "positive", "negative", *FLOAT_OUTPUTS)


@pytest.fixture(scope="module")
def files(tmp_path_factory, dems):
    d = tmp_path_factory.mktemp("gm_grass")
    rng = np.random.default_rng(7)
    out = {
        # projected UTM, Int16 (nodata 32767 in the source)
        "utm": crop(dems / "srtm30m_bigtujunga_utm11.tif", d / "utm.tif", 400, 150, 150, 130),
        # lat-lon SRTM 3", Int16, steep Himalaya
        "ll": crop(dems / "srtm3_N27E088_kangchenjunga.tif", d / "ll.tif", 450, 450, 120, 110),
        # raw SRTM .hgt crop with voids (-32768), lat-lon 42-43N
        "voids": crop(dems / "N42E001.hgt", d / "voids.tif", 60, 60, 110, 100),
        # Float32 basin-masked 30" lat-lon with ~half nodata
        "rhine": crop(dems / "merit30s_rhine_basin.tif", d / "rhine.tif", 300, 200, 120, 120),
    }
    # rectangular cells (20 m x 30 m), float with noise and null holes
    with __import__("rasterio").open(out["utm"]) as s:
        base = s.read(1).astype(np.float32)
    rect = base + rng.normal(0, 0.3, base.shape).astype(np.float32)
    rect[30:34, 40:47] = np.nan
    rect[90, 10:20] = np.nan
    out["rect"] = write_dem(d / "rect.tif", rect, crs="EPSG:32611", x0=380000.0, y0=3800000.0,
                            dx=20.0, dy=30.0, nodata=float("nan"))
    # southern hemisphere lat-lon 1", integer heights with plateaus (many exact ties)
    yy, xx = np.mgrid[0:90, 0:100]
    south = (40 * np.sin(xx / 9.0) * np.cos(yy / 7.0) + 0.02 * xx * yy).round().astype(np.int16)
    south[40:50, 40:55] = south[45, 47]
    out["south"] = write_dem(d / "south.tif", south, crs="EPSG:4326", x0=149.1, y0=-33.2,
                             dx=1 / 3600, dy=1 / 3600)
    # an odd origin and 0.3 m cells: GRASS's coordinate rounding decides steps at S
    ugly = (base[:60, :70] * 0.01).astype(np.float32)
    out["ugly"] = write_dem(d / "ugly.tif", ugly, crs="EPSG:32633", x0=500000.123456789,
                            y0=4123456.987654321, dx=0.3, dy=0.3)
    return out


CASES = [
    ("utm", dict(search=3), ALL),
    ("utm", dict(search=10), ALL),
    ("utm", dict(search=1), ("forms", "ternary")),
    ("utm", dict(search=10, skip=2, dist=5), ALL),
    ("utm", dict(search=10, skip=2, flat=0.5, dist=5, comparison="anglev2"), ALL),
    # the flat distance without the float outputs (the plain walk, the step walk for the
    # rays whose digit depends on their zenith's / nadir's step)
    ("utm", dict(search=10, skip=2, dist=5), ("forms", "ternary", "positive", "negative")),
    ("utm", dict(search=300, skip=60, dist=150, units="meters"), ("forms", "ternary")),
    ("utm", dict(search=15, extended=True, comparison="anglev2"), ("forms", "ternary")),
    ("utm", dict(search=300, skip=60, dist=150, units="meters"), ALL),
    ("utm", dict(search=3, skip=2), ("forms",)),
    ("ll", dict(search=3), ALL),
    ("ll", dict(search=10, comparison="anglev2_distance"), ALL),
    ("ll", dict(search=20, extended=True), ("forms", "ternary")),
    ("ll", dict(search=10, dist=3), ("forms",)),
    ("ll", dict(search=2000, skip=300, dist=800, units="meters"), ("forms", "intensity")),
    ("voids", dict(search=3), ALL),
    ("voids", dict(search=10, skip=1, comparison="anglev2"), ("forms", "ternary", "width")),
    ("voids", dict(search=10, dist=3, comparison="anglev2"), ("forms", "ternary")),
    ("rhine", dict(search=10, skip=3, dist=5, comparison="anglev2_distance"), ALL),
    ("rect", dict(search=3), ALL),
    ("rect", dict(search=10, skip=2, comparison="anglev2"), ALL),
    ("rect", dict(search=10, dist=4), ("forms", "positive", "negative")),
    ("south", dict(search=3), ALL),
    ("south", dict(search=10, comparison="anglev2"), ("forms", "ternary", "extend")),
    ("south", dict(search=10, dist=3), ("forms", "ternary")),
    ("ugly", dict(search=10), ("forms", "ternary")),
    ("ugly", dict(search=7, comparison="anglev2"), ("forms",)),
]


@pytest.mark.parametrize("name,kw,outputs", CASES,
                         ids=[f"{c[0]}-{'-'.join(f'{k}{v}' for k, v in c[1].items())}"
                              for c in CASES])
def test_identical_to_grass(files, grass_oracle, tmp_path, name, kw, outputs):
    path = files[name]
    ref = grass_oracle(path, tmp_path, *grass_args(kw), outputs=outputs)
    got = ours(path, outputs, **kw)
    bad = {o: mismatches(o, got[o], ref[o]) for o in outputs}
    assert all(v == 0 for v in bad.values()), f"cells differing from GRASS: {bad}"
    # the test must be able to fail: there is something to compare
    assert (got["forms"] if "forms" in got else got[outputs[0]]).size > 0


def test_just_large_enough(grass_oracle, tmp_path, dems):
    """2R + 2 rows is the smallest raster GRASS accepts; ours agrees on it."""
    path = crop(dems / "srtm30m_bigtujunga_utm11.tif", tmp_path / "thin.tif", 500, 200, 40, 16)
    ref = grass_oracle(path, tmp_path / "g", "search=7", outputs=("forms", "ternary"))
    got = ours(path, ("forms", "ternary"), search=7)
    assert mismatches("forms", got["forms"], ref["forms"]) == 0
    assert mismatches("ternary", got["ternary"], ref["ternary"]) == 0
    # the last row is never read by any ray: the row above it has no S rays
    assert (got["forms"][-1] == 0).all()


def test_degenerate_rays_anglev2_distance(files, grass_oracle, tmp_path):
    """search=3 skip=2: every ray is counted but samples nothing (spec 5.4).

    GRASS reads stale stack slots there; outside the first computed column of each row
    the 8.2.1 binary's values are reproduced."""
    kw = dict(search=3, skip=2, comparison="anglev2_distance")
    path = files["utm"]
    ref = grass_oracle(path, tmp_path, *grass_args(kw), outputs=("forms", "ternary"))
    got = ours(path, ("forms", "ternary"), **kw)
    first = 3  # skip + 1: the first computed column
    for o in ("forms", "ternary"):
        a, b = got[o][:, first + 1:], ref[o][:, first + 1:]
        assert mismatches(o, a, b) == 0
