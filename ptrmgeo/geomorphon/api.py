"""``geomorphons()``: the public function (xarray in, xarray out).

Validates the DEM and the parameters, derives GRASS's region and constants once for
the whole raster, then runs the kernel either on the in-memory array (rows split over
threads) or per dask chunk with a halo computed from the parameters.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence

import numpy as np
import xarray as xr

from ptrmgeo import forms as forms_table
from ptrmgeo import outputs as registry
from ptrmgeo.errors import InputError, ParameterError, source_name
from ptrmgeo.geomorphon.blocks import Plan, has_data, make_plan, pick, run_block, run_whole
from ptrmgeo.geomorphon.grid import (
    WGS84_A,
    WGS84_E2,
    Region,
    derive_constants,
    min_rows,
    region_from_grid,
)
from ptrmgeo.halo import map_halo, shares_memory
from ptrmgeo.params import GeomorphonParams

log = logging.getLogger(__name__)

def _as_2d(dem: xr.DataArray) -> xr.DataArray:
    if not isinstance(dem, xr.DataArray):
        raise ParameterError("dem must be an xarray.DataArray (see ptrmgeo.open_dem)")
    if "band" in dem.dims:
        if dem.sizes["band"] != 1:
            raise InputError(f"{source_name(dem)}: has {dem.sizes['band']} bands; pick one")
        dem = dem.squeeze("band", drop=True)
    if dem.ndim != 2:
        raise InputError(f"{source_name(dem)}: a DEM must be 2-D, got dims {dem.dims}")
    return dem


def _grid_transform(dem: xr.DataArray):
    """``dem.rio.transform(recalc=True)``, the same floats from the 1-D x/y coordinates
    without rioxarray's per-call indexing (~3 ms, a sixth of a 1201² run); other grids
    (no coordinates, one row or column, a rotated cached transform) go to rioxarray."""
    from affine import Affine

    ydim, xdim = dem.dims
    x, y = dem.coords.get(xdim), dem.coords.get(ydim)
    cached = dem.rio._cached_transform()
    if (x is None or y is None or x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 2
            or (cached is not None and (cached.b != 0 or cached.d != 0))):
        return dem.rio.transform(recalc=True)
    xv, yv = x.values, y.values
    left, right, top, bottom = float(xv[0]), float(xv[-1]), float(yv[0]), float(yv[-1])
    res_x = (right - left) / (xv.size - 1)
    res_y = (bottom - top) / (yv.size - 1)
    left -= res_x / 2.0
    top -= res_y / 2.0
    return Affine.translation(left, top) * Affine.scale(res_x, res_y)


def region_of(dem: xr.DataArray, *, units: str = "cells") -> Region:
    """The GRASS region of a DEM DataArray (from its transform and CRS)."""
    src = source_name(dem)
    crs = None
    try:
        crs = dem.rio.crs
    except Exception:  # pragma: no cover - rioxarray missing accessor data
        crs = None
    try:
        transform = _grid_transform(dem)
    except Exception as exc:
        raise InputError(f"{src}: cannot determine the grid (x/y coordinates): {exc}") from exc
    if transform.e > 0:
        raise InputError(f"{src}: the raster is south-up (rows must run north to south)")
    if transform.b != 0 or transform.d != 0:
        raise InputError(f"{src}: rotated rasters are not supported")
    latlon = False
    mpu = 1.0
    ellipsoid = (WGS84_A, WGS84_E2)
    if crs is None:
        if units != "cells":
            raise InputError(
                f"{src}: has no CRS; units='meters' needs one (cell sizes in metres)"
            )
        log.warning("%s: no CRS; treating the grid as projected with metre units", src)
    else:
        latlon = bool(crs.is_geographic)
        if latlon:
            try:
                from pyproj import CRS as PyCRS

                ell = PyCRS.from_wkt(crs.to_wkt()).ellipsoid
                f = 1.0 / ell.inverse_flattening if ell.inverse_flattening else 0.0
                ellipsoid = (ell.semi_major_metre, 2 * f - f * f)
            except Exception:  # pragma: no cover - pyproj always there with rioxarray
                pass
            if ellipsoid[0] == WGS84_A and abs(ellipsoid[1] - WGS84_E2) < 1e-15:
                ellipsoid = (WGS84_A, WGS84_E2)
        else:
            try:
                name, factor = crs.linear_units_factor
                mpu = float(factor)
            except Exception:
                mpu = 1.0
    return region_from_grid(
        transform, (dem.sizes[dem.dims[0]], dem.sizes[dem.dims[1]]), latlon=latlon,
        meters_per_unit=mpu, ellipsoid=ellipsoid,
    )


def _fit_chunks(chunks: Sequence[int], depth: int, axis: str, src: str) -> tuple[int, ...]:
    """Check chunks against the halo; fold a short last chunk into its neighbour.

    dask needs every chunk at least as large as the halo it lends; only the remainder at
    the end of an axis may be shorter (it is merged into the chunk before it)."""
    out = list(chunks)
    if len(out) > 1 and out[-1] < depth:
        last = out.pop()
        out[-1] += last
    small = [c for c in out if c < depth]
    if len(out) > 1 and small:
        raise ParameterError(
            f"{src}: chunks of {min(small)} {axis} are smaller than the halo of {depth} {axis} "
            f"these parameters need; use chunks of at least {depth} {axis} (10x that is "
            "better for speed)"
        )
    return tuple(out)


def _halo_blocks(block, data, depth: tuple[int, int], key: str, chunks: tuple, meta,
                 *, leading: bool):
    """``block(z, bi, bj)`` on every chunk of ``data`` with its halo, as float32.

    In one process (:func:`ptrmgeo.halo.shares_memory`) one task per chunk cuts the halo
    from its neighbours (:func:`ptrmgeo.halo.map_halo`; a scheduler's per-task work is what
    the slices of ``dask.array.overlap`` cost there); with worker processes overlap's
    slices run where the neighbours lie, so that only the strips travel.  The blocks are
    the same cell for cell."""
    import dask.array as da

    if shares_memory():
        return map_halo(block, data, depth, name=key, chunks=chunks, meta=meta,
                        leading=leading)
    # one task per chunk before the overlap: without it dask fuses every halo slice into a
    # read of its own from the file (a 15-column halo of a row-striped SRTM .hgt then reads
    # whole rows), measured ~25 % slower end to end
    data = data.map_blocks(_float32_block, dtype=np.float32,
                           meta=np.empty((0, 0), dtype=np.float32), token="geomorphon-input")
    overlapped = da.overlap.overlap(data, depth={0: depth[0], 1: depth[1]}, boundary="none",
                                    allow_rechunk=False)

    def located(z: np.ndarray, block_info=None) -> np.ndarray:
        bi, bj = block_info[0]["chunk-location"]  # (of the 2-D input)
        return block(z, bi, bj)

    return da.map_blocks(located, overlapped, chunks=chunks, dtype=meta.dtype, meta=meta,
                         new_axis=0 if leading else None, name=key)


def _float32_block(z: np.ndarray) -> np.ndarray:
    """A chunk as contiguous float32 (no copy when it already is)."""
    return np.ascontiguousarray(z, dtype=np.float32)


def _dask_outputs(data, plan: Plan, src: str) -> dict[str, object]:
    from dask.base import tokenize

    depth_r, depth_c = plan.depth
    ch_r = _fit_chunks(data.chunks[0], depth_r, "rows", src)
    ch_c = _fit_chunks(data.chunks[1], depth_c, "columns", src)
    if (ch_r, ch_c) != data.chunks:
        log.info("%s: last chunk shorter than the halo (%d x %d cells) merged into its "
                 "neighbour", src, depth_r, depth_c)
        data = data.rechunk((ch_r, ch_c))
    starts_r = np.concatenate([[0], np.cumsum(ch_r)])
    starts_c = np.concatenate([[0], np.cumsum(ch_c)])
    # an axis in one chunk has no neighbour to borrow from
    depth = (depth_r if len(ch_r) > 1 else 0, depth_c if len(ch_c) > 1 else 0)
    outs = tuple(plan.outputs)

    def block(z: np.ndarray, bi: int, bj: int) -> np.ndarray:
        r0, r1 = int(starts_r[bi]), int(starts_r[bi + 1])
        c0, c1 = int(starts_c[bj]), int(starts_c[bj + 1])
        gr0 = r0 - depth[0] if bi > 0 else 0
        gc0 = c0 - depth[1] if bj > 0 else 0
        result = run_block(z, plan, (gr0, gc0), (r0, r1, c0, c1))
        if outs == ("forms",):
            return result[0]
        # one float32 layer per output asked for, in their order (not whole stacks: the
        # kernel leaves the slots of groups not asked for unwritten)
        out = np.empty((len(outs),) + result[0].shape, dtype=np.float32)
        for q, name in enumerate(outs):
            out[q] = pick(result, name)
        return out

    key = "geomorphon-" + tokenize(data.name, depth, plan)
    if outs == ("forms",):
        forms = _halo_blocks(block, data, depth, key, (ch_r, ch_c),
                             np.empty((0, 0), dtype=np.uint8), leading=False)
        return {"forms": forms}
    stack = _halo_blocks(block, data, depth, key, ((len(outs),), ch_r, ch_c),
                         np.empty((0, 0, 0), dtype=np.float32), leading=True)
    return {name: stack[q].astype(registry.by_name(name).dtype) for q, name in enumerate(outs)}


def _attrs(name: str, params: GeomorphonParams) -> dict:
    o = registry.by_name(name)
    attrs: dict = {"long_name": o.long_name}
    if o.group == "forms":
        attrs.update(forms_table.cf_attrs())
        attrs["_FillValue"] = np.uint8(forms_table.FORMS_NODATA)
    else:
        attrs["units"] = o.units
        if o.dtype.kind == "u":
            attrs["_FillValue"] = o.dtype.type(o.nodata)
    attrs["grass_module"] = "r.geomorphon (GRASS GIS 8.2.1 semantics)"
    attrs["ptrmgeo_params"] = json.dumps(params.to_dict(), sort_keys=True)
    return attrs


def geomorphons(
    dem: xr.DataArray,
    params: GeomorphonParams | None = None,
    *,
    search: int | None = None,
    skip: int | None = None,
    flat: float | None = None,
    dist: float | None = None,
    comparison: str | None = None,
    units: str | None = None,
    extended: bool | None = None,
    outputs: str | Iterable[str] = ("forms",),
    threads: int | None = None,
) -> xr.DataArray | xr.Dataset:
    """Geomorphons of a DEM, cell for cell as GRASS GIS 8.2.1 ``r.geomorphon``.

    ``params`` is a :class:`~ptrmgeo.params.GeomorphonParams` (default: GRASS's defaults);
    the keywords, where given, replace its values.  They follow r.geomorphon: ``search``
    outer radius (default 3) and ``skip`` inner radius (default 0) (cells, or metres with
    ``units="meters"``), ``flat`` flatness threshold (degrees, default 1), ``dist``
    flatness distance (cells or metres, default 0 = off), ``comparison`` one of
    ``anglev1`` (default)/``anglev2``/``anglev2_distance``, ``extended`` the ``-e``
    correction.  ``outputs``: any of forms, ternary, positive, negative, intensity,
    exposition, range, variance, elongation, azimuth, extend, width.

    Returns a DataArray for one output, a Dataset for several, on the DEM's grid with its
    CRS.  ``forms`` is uint8 1..10 with 0 = NULL (``ptrmgeo.forms``); ternary/positive/
    negative are uint16 with 65535 = NULL; the others float32 with NaN = NULL.  Dask input
    gives lazy dask output, identical to the in-memory result for any chunking.
    ``threads`` (in-memory input only) defaults to all cores.

    Examples
    --------
    >>> import numpy as np
    >>> import ptrmgeo
    >>> dem = ptrmgeo.open_dem("catalogs/dems/srtmgl3_boulder_creek_colorado.tif")  # lat-lon
    >>> forms = ptrmgeo.geomorphons(dem, search=10)
    >>> forms.dtype, forms.shape
    (dtype('uint8'), (144, 240))
    >>> codes, counts = np.unique(forms.values[forms.values > 0], return_counts=True)
    >>> ptrmgeo.forms.BY_CODE[int(codes[counts.argmax()])].name  # the commonest form
    'slope'

    Dask input gives the same cells, lazily; several outputs give a Dataset:

    >>> ds = ptrmgeo.geomorphons(dem.chunk(64), search=10, outputs=("forms", "intensity"))
    >>> list(ds.data_vars), ds["intensity"].attrs["units"]
    (['forms', 'intensity'], 'm')
    >>> bool((ds["forms"].values == forms.values).all())
    True

    The same setting as one value (what a model's settings are):

    >>> p = ptrmgeo.GeomorphonParams(search=10)
    >>> bool((ptrmgeo.geomorphons(dem, p).values == forms.values).all())
    True
    """
    outs = registry.normalise(outputs)
    dem = _as_2d(dem)
    src = source_name(dem)
    try:
        gp = GeomorphonParams.of(params, search=search, skip=skip, flat=flat, dist=dist,
                                 comparison=comparison, units=units, extended=extended)
    except ParameterError as exc:
        raise ParameterError(f"{src}: {exc}") from None
    region = region_of(dem, units=gp.units)
    try:
        constants = derive_constants(region, gp)
    except ParameterError as exc:
        raise ParameterError(f"{src}: {exc}") from None
    need = min_rows(constants)
    if region.rows < need:
        raise InputError(
            f"{src}: {region.rows} rows is too small for search={gp.search}"
            f"{' m' if gp.units != 'cells' else ''}: r.geomorphon needs at least {need} rows"
        )
    if region.cols < 2 * (constants.skip_cells + 1) + 1:
        raise InputError(f"{src}: {region.cols} columns is too small: every cell would be NULL")
    if gp.extended and not constants.extended:
        log.info("%s: -e correction inactive: search distance %.3f m is not above 10 cells",
                 src, constants.search_distance)
    plan = make_plan(region, constants, outs)
    data = dem.data
    is_dask = hasattr(data, "dask")
    if is_dask:
        import dask.array as da

        results = _dask_outputs(da.asarray(data), plan, src)  # (made float32 per chunk)
    else:
        z = np.ascontiguousarray(data, dtype=np.float32)
        if not has_data(z):
            raise InputError(f"{src}: every cell is nodata")
        results = run_whole(z, plan, threads=threads)

    coords = {k: v for k, v in dem.coords.items() if set(v.dims) <= set(dem.dims)}
    crs = dem.rio.crs
    # the DEM's own CF grid mapping comes along with the coords (write_crs would rebuild
    # it: ~1.5 ms an output); several outputs become one Dataset of plain variables
    # (12 DataArrays merged into one cost ~5 ms of coordinate alignment)
    own_grid_mapping = (crs is not None and "spatial_ref" in coords
                        and dem.rio.grid_mapping == "spatial_ref")
    variables = {name: xr.Variable(dem.dims, results[name], attrs=_attrs(name, gp))
                 for name in outs}
    if own_grid_mapping:
        for var in variables.values():
            var.encoding["grid_mapping"] = "spatial_ref"
    if len(outs) == 1:
        out: xr.DataArray | xr.Dataset = xr.DataArray(variables[outs[0]], coords=coords,
                                                      name=outs[0])
        out.encoding.update(variables[outs[0]].encoding)
    else:
        out = xr.Dataset(variables, coords=coords)
        out.attrs["ptrmgeo_params"] = json.dumps(gp.to_dict(), sort_keys=True)
        out.attrs["source"] = src
    if crs is not None and not own_grid_mapping:
        out = out.rio.write_crs(crs)
    return out

