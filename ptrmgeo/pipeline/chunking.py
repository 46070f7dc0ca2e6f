"""How a DEM or mosaic is cut into dask chunks for geomorphons: the chunking policy.

One file written to GeoTIFF is computed in memory; mosaics and Zarr output get wide
chunks (:data:`DEFAULT_CHUNKS`, fewer rows for very wide mosaics: :func:`default_chunks`)
and square Zarr chunks (:data:`DEFAULT_STORE_CHUNKS`): :func:`open_chunked`.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import xarray as xr

from ptrmgeo.io.dem import open_dem

log = logging.getLogger(__name__)

#: dask chunks (rows, cols) for mosaics and Zarr output unless --chunks says otherwise:
#: wide blocks share the per-row set-up of the kernel (lat-lon distances) over more cells
#: and borrow fewer halo columns (measured on 2 cores, SRTM 1" lat-lon mosaic, search 10:
#: 1024 x 8192 ran ~1.5x faster than 1024 x 1024); memory grows with the chunk *rows*
#: (a Zarr region is one chunk row across the mosaic), not with their width
DEFAULT_CHUNKS = (1024, 8192)
#: Zarr chunks written with the default dask chunks: square, for windowed reads
DEFAULT_STORE_CHUNKS = (1024, 1024)
#: float32 input cells per band of one chunk row above which the default chunk rows
#: shrink (in steps of MIN_CHUNK_ROWS): dask holds the next band's input while a band is
#: computed (its halo), so peak memory follows the band's size. Measured on strips three
#: SRTM 3" tiles high: 3601 x 120001 cells peaked at 1.76 GB with 1024 rows, 1.06 GB with
#: 256 (same speed); 3601 x 480001 at 4.69 GB with 1024 rows, 2.62 GB with 256 (138 s
#: instead of 212 s), 1.73 GB with 128 (126 s)
BAND_CELLS = 64_000_000
#: least default chunk rows: 128 where the halo (the search radius) is at most
#: SMALL_HALO cells, else 256 (the halo's share of each chunk stays small)
MIN_CHUNK_ROWS = 128
SMALL_HALO = 16


def default_chunks(width: int, *, halo: int | None = None) -> tuple[int, int]:
    """Dask chunks for a mosaic ``width`` columns wide: DEFAULT_CHUNKS, with fewer rows
    (a multiple of the least rows, at least that) where one band would exceed BAND_CELLS;
    ``halo``: the search radius in cells (None: unknown, taken as large).

    >>> default_chunks(43201), default_chunks(120001), default_chunks(480001, halo=3)
    ((1024, 8192), (512, 8192), (128, 8192))
    """
    least = MIN_CHUNK_ROWS if halo is not None and halo <= SMALL_HALO else 2 * MIN_CHUNK_ROWS
    rows = min(DEFAULT_CHUNKS[0], BAND_CELLS // max(1, width))
    rows = max(least, rows // least * least)
    return rows, DEFAULT_CHUNKS[1]


def open_chunked(inputs: list[str], *, chunks: Any = None, to_zarr: bool = False,
                 halo: int | None = None) -> tuple[xr.DataArray, tuple[int, int] | None]:
    """Open the DEM or mosaic ``inputs`` (:func:`ptrmgeo.io.dem.open_dem`) in the dask
    chunks the geomorphons of it are computed in, and the Zarr chunks to write them in.

    ``chunks`` given (rows, cols or ``"auto"``): those, and the store's chunks follow the
    dask chunks (``None``). Not given: in memory for one file (not a VRT) written to
    GeoTIFF; else :data:`DEFAULT_CHUNKS` with :data:`DEFAULT_STORE_CHUNKS`, or
    :func:`default_chunks` rows for a very wide mosaic (``halo``: the search radius in
    cells, None if unknown).
    """
    sources = inputs[0] if len(inputs) == 1 else list(inputs)
    one_file = (len(inputs) == 1 and Path(inputs[0]).is_file()
                and not inputs[0].lower().endswith(".vrt"))
    store_chunks = None
    if chunks is None and (to_zarr or not one_file):
        # measured on 2 cores: 512² chunks run 2-3x slower than 1024² (task overhead);
        # ~4096² "auto" chunks make a Zarr region band (one chunk row) large
        chunks = DEFAULT_CHUNKS
        store_chunks = DEFAULT_STORE_CHUNKS
    dem = open_dem(sources, chunks=chunks)
    if store_chunks is not None and default_chunks(dem.sizes["x"], halo=halo) != chunks:
        chunks = default_chunks(dem.sizes["x"], halo=halo)  # very wide: shorter bands
        store_chunks = (chunks[0], DEFAULT_STORE_CHUNKS[1])
        log.info("%d columns: chunks of %d x %d cells (rows x cols)", dem.sizes["x"], *chunks)
        dem = open_dem(sources, chunks=chunks)
    return dem, store_chunks
