"""ptrmgeo.halo: one task per chunk, the block dask.array.overlap builds, cell for cell."""

from __future__ import annotations

import dask
import dask.array as da
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ptrmgeo.halo import map_halo, with_halo


@st.composite
def halo_cases(draw):
    """An array, chunk sizes along both axes (each chunk at least as deep as the halo,
    cf. flox's chunking strategies) and a halo depth."""
    dr, dc = draw(st.integers(0, 4)), draw(st.integers(0, 4))

    def axis(d):
        sizes = [draw(st.integers(max(1, d), max(1, d) + 6))
                 for _ in range(draw(st.integers(1, 4)))]
        return tuple(sizes)

    return axis(dr), axis(dc), (dr, dc), draw(st.integers(0, 2**31 - 1))


@settings(max_examples=60, deadline=None)
@given(case=halo_cases())
def test_map_halo_sees_the_blocks_of_overlap(case):
    ch_r, ch_c, (dr, dc), seed = case
    x = da.from_array(np.random.default_rng(seed).integers(-999, 999, (sum(ch_r), sum(ch_c)))
                      .astype(np.int16), chunks=(ch_r, ch_c))
    depth = (dr if len(ch_r) > 1 else 0, dc if len(ch_c) > 1 else 0)
    ref = da.overlap.overlap(x, depth={0: depth[0], 1: depth[1]}, boundary="none",
                             allow_rechunk=False)
    seen = {}

    def keep(block, bi, bj):
        seen[bi, bj] = block
        return np.zeros((ch_r[bi], ch_c[bj]), dtype=np.uint8)

    out = map_halo(keep, x, depth, name="test-halo", chunks=(ch_r, ch_c),
                   meta=np.empty((0, 0), dtype=np.uint8))
    with dask.config.set(scheduler="sync"):
        out.compute()
        blocks = ref.blocks
        for (bi, bj), block in seen.items():
            np.testing.assert_array_equal(block, blocks[bi, bj].compute().astype(np.float32))
            assert block.dtype == np.float32 and block.flags.c_contiguous
    assert len(seen) == len(ch_r) * len(ch_c)


def test_one_task_per_chunk():
    x = da.zeros((40, 30), chunks=(10, 10), dtype=np.float32)
    out = map_halo(lambda b, i, j: np.zeros((10, 10), np.float32), x, (1, 1), name="count",
                   chunks=x.chunks, meta=np.empty((0, 0), dtype=np.float32))
    # the inputs' 12 tasks and one for each chunk (overlap adds 8 slices a chunk)
    assert len(dict(out.__dask_graph__())) == 2 * 12
    assert out.compute().shape == (40, 30)


def test_leading_axis_keys():
    x = da.ones((8, 8), chunks=4)
    out = map_halo(lambda b, i, j: np.stack([b[:4, :4]] * 2), x, (0, 0), name="lead",
                   chunks=((2,), (4, 4), (4, 4)), meta=np.empty((0, 0, 0)), leading=True)
    assert out.compute().shape == (2, 8, 8)


def test_with_halo_corners_and_edges():
    a = np.arange(36, dtype=np.int64).reshape(6, 6)
    parts = [[a[r:r + 2, c:c + 2] if 0 <= r < 6 and 0 <= c < 6 else None
              for c in (0, 2, 4)] for r in (0, 2, 4)]
    np.testing.assert_array_equal(with_halo(parts, (1, 1), dtype=np.int64), a[1:5, 1:5])
    parts[0] = [None, None, None]  # the raster's top edge: no rows above
    np.testing.assert_array_equal(with_halo(parts, (1, 1), dtype=np.int64), a[2:5, 1:5])


def test_worker_processes_keep_overlaps_strips():
    """A cluster of worker processes gets dask.array.overlap's graph (only the strips
    travel), and the same forms; in this process the graph has one task per chunk."""
    from distributed import Client, LocalCluster

    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.halo import shares_memory
    from ptrmgeo.io.dem import dem_from_array

    z = (np.random.default_rng(5).normal(size=(90, 80)).cumsum(0).cumsum(1)).astype(np.float32)
    dem = dem_from_array(z, transform=(500000.0, 4600000.0, 30.0), crs="EPSG:32633")
    ref = geomorphons(dem, search=5).values
    lazy = geomorphons(dem.chunk({"y": 30, "x": 40}), search=5)
    assert shares_memory()
    assert len(dict(lazy.data.__dask_graph__())) <= 2 * 6 + 6  # no overlap slices
    np.testing.assert_array_equal(lazy.values, ref)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster):
        assert not shares_memory()
        spread = geomorphons(dem.chunk({"y": 30, "x": 40}), search=5)
        assert any("overlap" in str(k) for k in dict(spread.data.__dask_graph__()))
        np.testing.assert_array_equal(spread.values, ref)
    assert shares_memory()
