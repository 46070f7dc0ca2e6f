"""GeoZarr attributes of a result store: the ``proj:`` and ``spatial:`` Zarr conventions.

rioxarray (0.19) writes only the CF grid mapping (``spatial_ref`` with ``crs_wkt`` and
``GeoTransform``, ``grid_mapping`` on each output), which xarray/rioxarray and GDAL read.
The GeoZarr conventions put the same georeference into plain attributes of the group
and of each array, registered in ``zarr_conventions``:

* ``proj:code`` (``"EPSG:32645"``, where the CRS has one), ``proj:wkt2`` and
  ``proj:projjson`` (the CRS as WKT2 and as PROJJSON);
* ``spatial:dimensions`` (``["y", "x"]``), ``spatial:shape`` (``[rows, cols]``),
  ``spatial:transform`` (the affine ``[a, b, c, d, e, f]``, rasterio's order),
  ``spatial:transform_type`` (``"affine"``), ``spatial:bbox``
  (``[xmin, ymin, xmax, ymax]``) and ``spatial:registration`` (``"pixel"``: the
  transform gives cell corners, as GeoTIFF's PixelIsArea).
"""

from __future__ import annotations

from typing import Any

from ptrmgeo.geo import pyproj_crs

#: the registrations of the two conventions (their published identifiers)
PROJ_CONVENTION = {
    "schema_url": "https://raw.githubusercontent.com/zarr-conventions/geo-proj/refs/tags/v1/"
                  "schema.json",
    "spec_url": "https://github.com/zarr-conventions/geo-proj/blob/v1/README.md",
    "uuid": "f17cb550-5864-4468-aeb7-f3180cfb622f",
    "name": "proj",
    "description": "Coordinate reference system information for geospatial data",
}
SPATIAL_CONVENTION = {
    "schema_url": "https://raw.githubusercontent.com/zarr-conventions/spatial/refs/tags/v1/"
                  "schema.json",
    "spec_url": "https://github.com/zarr-conventions/spatial/blob/v1/README.md",
    "uuid": "689b58e2-cf7b-45e0-9fff-9cfc0883d6b4",
    "name": "spatial",
    "description": "Spatial coordinate information",
}


def geozarr_attrs(crs: Any, transform: Any, shape: tuple[int, int]) -> dict[str, Any]:
    """The ``proj:`` / ``spatial:`` attributes of a (y, x) grid (``crs`` None: no ``proj:``).

    Examples
    --------
    >>> from affine import Affine
    >>> a = geozarr_attrs("EPSG:32633", Affine(200, 0, 500000, 0, -200, 4200000), (10, 20))
    >>> a["proj:code"], a["spatial:transform"]
    ('EPSG:32633', [200.0, 0.0, 500000.0, 0.0, -200.0, 4200000.0])
    >>> a["spatial:bbox"]
    [500000.0, 4198000.0, 504000.0, 4200000.0]
    """
    rows, cols = (int(n) for n in shape)
    t = transform
    xs = [t.c, t.c + t.a * cols, t.c + t.b * rows, t.c + t.a * cols + t.b * rows]
    ys = [t.f, t.f + t.d * cols, t.f + t.e * rows, t.f + t.d * cols + t.e * rows]
    attrs: dict[str, Any] = {"zarr_conventions": [SPATIAL_CONVENTION]}
    if crs is not None:
        c = pyproj_crs(crs)
        auth = c.to_authority(min_confidence=90)
        if auth is not None:
            attrs["proj:code"] = f"{auth[0]}:{auth[1]}"
        attrs["proj:wkt2"] = c.to_wkt()
        attrs["proj:projjson"] = c.to_json_dict()
        attrs["zarr_conventions"] = [PROJ_CONVENTION, SPATIAL_CONVENTION]
    attrs.update({
        "spatial:dimensions": ["y", "x"],
        "spatial:shape": [rows, cols],
        "spatial:transform_type": "affine",
        "spatial:transform": [float(v) for v in (t.a, t.b, t.c, t.d, t.e, t.f)],
        "spatial:bbox": [float(min(xs)), float(min(ys)), float(max(xs)), float(max(ys))],
        "spatial:registration": "pixel",
    })
    return attrs
