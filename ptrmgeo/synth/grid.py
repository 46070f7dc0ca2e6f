"""The synthetic grid: a DEM-contract DataArray for an array of elevations.

Synthetic DEMs live on EPSG:3857 (Web Mercator) centred on (0 m, 0 m), i.e. on the
equator at 0° longitude, where Web Mercator's scale factor is 1: the nominal cell size in
metres is the true ground distance (to better than 0.2 % within ±300 km of the origin),
and every GIS recognises the CRS as projected metres.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from ptrmgeo.errors import in_file

#: CRS of every synthetic DEM
CRS = "EPSG:3857"


def to_dataarray(
    z: np.ndarray, cell: float, *, kind: str, seed: int, params: dict,
    relief: tuple[float, float] | str,
) -> xr.DataArray:
    """Wrap elevations ``z`` (metres, row 0 = north) as the DEM-contract DataArray.

    float32, named "elevation", dims (y, x), cell-centre coords (y descending), CRS and
    transform set; attrs: kind, seed, params (JSON), relief (the preset name, or the
    requested "lo,hi" in metres), cell_size (m), units, source.
    """
    import rioxarray  # noqa: F401  (registers .rio)

    ny, nx = z.shape
    x = (np.arange(nx) - nx / 2 + 0.5) * cell
    y = (ny / 2 - 0.5 - np.arange(ny)) * cell
    da = xr.DataArray(
        np.ascontiguousarray(z, dtype=np.float32),
        dims=("y", "x"),
        coords={"y": y, "x": x},
        name="elevation",
        attrs={
            "kind": kind,
            "category": kind,
            "seed": int(seed),
            "params": json.dumps(params, sort_keys=True),
            "relief": relief if isinstance(relief, str) else f"{relief[0]:g},{relief[1]:g}",
            "cell_size": float(cell),
            "units": "m",
            "long_name": "synthetic elevation",
            "source": f"synth:{kind}:seed={int(seed)}",
        },
    )
    da = da.rio.write_crs(CRS)
    da = da.rio.write_transform(da.rio.transform(recalc=True))
    return da.rio.write_nodata(np.nan, encoded=False)


def write_geotiff(dem: xr.DataArray, path: str | Path) -> None:
    """Write ``dem`` as a Float32 GeoTIFF (DEFLATE, floating-point predictor, tiled).

    Raises :class:`ptrmgeo.errors.InputError` naming the file if it cannot be written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tile = min(256, max(16, (min(dem.shape) // 2) // 16 * 16))  # GeoTIFF: multiple of 16
        dem.rio.to_raster(path, dtype="float32", compress="DEFLATE", predictor=3, tiled=True,
                          blockxsize=tile, blockysize=tile)
    except OSError as exc:
        raise in_file(path, f"cannot write GeoTIFF ({exc})") from None
