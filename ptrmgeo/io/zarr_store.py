"""Resumable Zarr v3 result stores: one store, one variable per output, CRS kept.

Layout of a store written by :func:`write_zarr` (a local folder, or an ``s3://`` prefix
through obstore: :func:`ptrmgeo.io.storage.zarr_store`):

- one array per output (``forms`` uint8 fill 0, ``ternary``/``positive``/``negative``
  uint16 fill 65535, others float32 fill NaN: the GeoTIFF encodings of
  :mod:`ptrmgeo.io.write`), dims ``(y, x)``, plus the ``y``/``x`` coordinates and the CF
  grid-mapping variable ``spatial_ref`` (``crs_wkt``, ``GeoTransform``) that rioxarray
  reads back, and the GeoZarr ``proj:`` / ``spatial:`` convention attributes on the group
  and on each output (:mod:`ptrmgeo.io.geozarr`; rioxarray 0.19 writes only CF).
- Zarr chunks equal the (regular) dask chunks; irregular dask chunks are rechunked to
  the largest chunk size first, so dask chunks are always whole Zarr chunks.
- chunks holding only the fill value are not written (checked per chunk by ptrmgeo;
  a rerun deletes the file an earlier run wrote for such a chunk).
- root attrs ``ptrmgeo:params`` (the caller's parameters: the inputs as the user gave
  them, the options), ``ptrmgeo:version`` and ``ptrmgeo:layout``.
- ``spatial_ref`` is recorded as a coordinate of every output (CF ``coordinates``), so a
  plain ``xr.open_zarr(store)`` gives ``ds["forms"].rio.crs`` and ``.rio.transform()``.
- a group ``_ptrmgeo`` with the array ``regions_done``: one chunk per region (a band of
  whole chunk rows); chunk *i* is set to 1 after region *i*'s chunk files are written
  and fsynced. A rerun with the same params writes only the regions not marked, so an
  interrupted run (even by SIGKILL) resumes and ends identical to an uninterrupted one.
- consolidated metadata is written once every region is marked done (``consolidated=True``,
  the default), so ``xr.open_zarr(store)`` opens a finished store without a warning; an
  unfinished one has none (xarray then warns), and a resumed run writes it when it ends.
  Zarr v3 does not specify consolidated metadata; zarr-python and xarray read it, and
  ``consolidated=False`` leaves it out.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import time
import uuid
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo import __version__
from ptrmgeo.errors import ParameterError, PtrmgeoError, in_file
from ptrmgeo.io import storage
from ptrmgeo.io.geozarr import geozarr_attrs
from ptrmgeo.io.write import output_encoding
from ptrmgeo.ordered import run_in_order

log = logging.getLogger(__name__)

PARAMS_ATTR = "ptrmgeo:params"
LAYOUT_ATTR = "ptrmgeo:layout"
VERSION_ATTR = "ptrmgeo:version"
MARKER_GROUP = "_ptrmgeo"
MARKER_ARRAY = "regions_done"
#: Zarr chunk size per axis for numpy-backed input
DEFAULT_CHUNK = 1024


def _normalize(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` as it reads back from JSON (tuples -> lists, numpy -> Python)."""
    if not isinstance(params, dict):
        raise ParameterError(f"write_zarr: params must be a dict, got {type(params).__name__}")

    def default(o: Any) -> Any:
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return str(o)

    return json.loads(json.dumps(params, sort_keys=True, default=default))


Root = Path | str  #: a store: a local folder (Path) or an s3:// URL (str)


def _root(store: str | os.PathLike) -> Root:
    return str(store).rstrip("/") if storage.is_url(store) else Path(store)


def _zarr(root: Root) -> Any:
    """What zarr-python and xarray open for ``root``: the folder, or an obstore store."""
    return root if isinstance(root, Path) else storage.zarr_store(root)


def _has(root: Root, key: str) -> bool:
    """Whether the store holds the file/object ``key`` (e.g. ``zarr.json``)."""
    return (root / key).is_file() if isinstance(root, Path) else \
        storage.exists(storage.join(root, key))


def _root_meta(store: Root) -> dict[str, Any] | None:
    if not _has(store, "zarr.json"):
        return None
    try:
        return json.loads(storage.read_bytes(storage.join(store, "zarr.json")))
    except ValueError as exc:
        raise in_file(store, f"unreadable Zarr metadata ({exc})") from None


def _root_attrs(store: Root) -> dict[str, Any] | None:
    meta = _root_meta(store)
    return None if meta is None else meta.get("attributes", {})


def _as_dataset(obj: xr.Dataset | xr.DataArray) -> xr.Dataset:
    if isinstance(obj, xr.DataArray):
        return obj.to_dataset(name=obj.name if obj.name is not None else "forms")
    if not obj.data_vars:
        raise ParameterError("write_zarr: the Dataset has no variables to write")
    return obj


def _regular(sizes: tuple[int, ...]) -> bool:
    return all(s == sizes[0] for s in sizes[:-1]) and sizes[-1] <= sizes[0]


def _store_chunks(dask_chunks: dict[str, tuple[int, ...]],
                  store_chunks: tuple[int, int] | None) -> tuple[int, int]:
    """The Zarr chunk shape: the dask chunks, or ``store_chunks`` where every dask chunk is
    whole store chunks (so no two tasks write one chunk file)."""
    cy, cx = dask_chunks["y"][0], dask_chunks["x"][0]
    if store_chunks is None:
        return cy, cx
    sy, sx = (int(v) for v in store_chunks)
    sy, sx = min(sy, cy), min(sx, cx)  # a small raster: its one chunk
    if sy != cy or any(c % sx for c in dask_chunks["x"][:-1]):
        raise ParameterError(
            f"write_zarr: store chunks {sy}x{sx} must have the dask chunks' {cy} rows and "
            f"divide their widths {sorted(set(dask_chunks['x']))}")
    return sy, sx


def _prepare(ds: xr.Dataset, store_chunks: tuple[int, int] | None = None
             ) -> tuple[xr.Dataset, dict[str, dict[str, Any]], tuple[int, int]]:
    """Encoded, dask-backed, regularly chunked dataset; Zarr encodings; the Zarr chunk shape
    (chunk_y, chunk_x), whose rows are the dask chunks' rows."""
    import rioxarray  # noqa: F401  (registers .rio)

    for name, var in ds.data_vars.items():
        if set(var.dims) != {"y", "x"}:
            raise ParameterError(f"write_zarr: {name} must have dims (y, x), got {var.dims}")
    crs = ds.rio.crs
    out = {}
    for name, var in ds.data_vars.items():
        dtype, nodata = output_encoding(str(name), var.dtype)
        v = var.transpose("y", "x")
        if dtype.kind in "ui" and v.dtype.kind == "f":
            v = v.fillna(nodata)
        v = v.astype(dtype)
        v.attrs = {k: a for k, a in var.attrs.items() if k not in ("_FillValue", "grid_mapping")}
        v.encoding = {}
        out[name] = v
    new = xr.Dataset(out, attrs=dict(ds.attrs))
    if crs is not None:
        new = new.rio.write_crs(crs)
    if "spatial_ref" in ds.coords and "GeoTransform" in ds.spatial_ref.attrs:
        new = new.rio.write_transform(ds.rio.transform())
    if all(v.chunks is None for v in new.data_vars.values()):
        new = new.chunk({d: min(DEFAULT_CHUNK, new.sizes[d]) for d in ("y", "x")})
    else:
        new = new.chunk({})  # numpy variables join the dask ones
        new = new.unify_chunks()
        want = {}
        for dim in ("y", "x"):
            sizes = new.chunks[dim]
            if not _regular(sizes):
                want[dim] = max(sizes)
        if want:
            log.info("rechunking %s to regular chunks (whole Zarr chunks)", want)
            new = new.chunk(want)
    cy, cx = _store_chunks(new.chunks, store_chunks)
    if "spatial_ref" in new.coords:  # CF: each output names its grid mapping, and
        for v in new.data_vars.values():  # spatial_ref reads back as a coordinate
            v.attrs["grid_mapping"] = "spatial_ref"
            v.encoding = {"coordinates": "spatial_ref"}
    if "spatial_ref" in new.coords or crs is not None:  # GeoZarr: group and each array

        geo = geozarr_attrs(crs, new.rio.transform(), (new.sizes["y"], new.sizes["x"]))
        new.attrs.update(geo)
        for v in new.data_vars.values():
            v.attrs.update(geo)
    enc = {}
    for name, v in new.data_vars.items():
        _, nodata = output_encoding(str(name), v.dtype)
        enc[name] = {"chunks": (cy, cx), "fill_value": nodata}
    return new, enc, (cy, cx)


def _layout(ds: xr.Dataset, chunks: tuple[int, int], region_rows: int) -> dict[str, Any]:
    return {
        "variables": {str(k): str(v.dtype) for k, v in sorted(ds.data_vars.items())},
        "shape": [ds.sizes["y"], ds.sizes["x"]],
        "chunks": list(chunks),
        "region_rows": region_rows,
    }


def _diff(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k, object()) != b.get(k, object()))


def _markers(store: Root, mode: str = "r+") -> Any | None:
    """The ``regions_done`` array, or None where the template was never completed."""
    import zarr

    if not _has(store, f"{MARKER_GROUP}/{MARKER_ARRAY}/zarr.json"):
        return None
    return zarr.open_array(_zarr(store), path=f"{MARKER_GROUP}/{MARKER_ARRAY}", mode=mode)


def _done_regions(markers: Any, n: int) -> set[int]:
    """Indices of the regions marked done (a marker chunk that cannot be read is not done)."""
    try:
        values = markers[:]
        return {int(i) for i in np.flatnonzero(values == 1)}
    except Exception:  # a chunk file cut short by a kill: check them one by one
        done = set()
        for i in range(n):
            try:
                if markers[i] == 1:
                    done.add(i)
            except Exception:
                log.warning("region %d marker unreadable; the region will be rewritten", i)
        return done


def _fsync(path: str) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:  # e.g. a zarr ".partial" temp file renamed meanwhile
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(paths: list[Path]) -> None:
    """fsync every file under ``paths`` and the folders themselves (POSIX durability)."""
    for path in paths:
        if not path.is_dir():
            continue
        for root, _, files in os.walk(path):
            for name in files:
                _fsync(os.path.join(root, name))
            _fsync(root)


def _remove_partials(store: Root, *, names: list[str] | None = None,
                     chunk_rows: list[int] | None = None,
                     regions: list[int] | None = None) -> None:
    """Delete the temp files (``*.partial``) zarr leaves when a write is killed mid-file
    (a local store only: an object PUT leaves nothing behind).

    With ``chunk_rows``/``regions`` (a shard), only under those chunk rows of ``names`` and
    those regions' marker chunks: other tasks of the array may be writing elsewhere.
    """
    if not isinstance(store, Path):
        return
    if chunk_rows is None:
        places = [store]
    else:
        places = [store / n / "c" / str(r) for n in names or [] for r in chunk_rows]
        places.append(store / MARKER_GROUP / MARKER_ARRAY / "c")
    mine = None if regions is None else {str(i) for i in regions}
    n = 0
    for place in places:
        for root, _, files in os.walk(place):
            for name in files:
                if not name.endswith(".partial"):
                    continue
                if mine is not None and Path(root).name == "c" and \
                        Path(root).parent.name == MARKER_ARRAY and name.split(".")[0] not in mine:
                    continue
                Path(root, name).unlink(missing_ok=True)
                n += 1
    if n:
        log.info("%s: removed %d temp file(s) left by an interrupted write", store, n)


def _chunk_rows(index: int, rows: int, cy: int, height: int) -> list[int]:
    """Zarr chunk rows of region ``index`` (``rows`` rows per region, ``cy`` per chunk)."""
    r0, r1 = index * rows, min(height, (index + 1) * rows)
    return list(range(r0 // cy, -(-r1 // cy)))


def _open_existing(store: Root, wanted: dict[str, Any], layout: dict[str, Any],
                   overwrite: bool) -> Any | None:
    """The markers of an existing store made with these params and layout; None where
    there is no store (or it is replaced); ParameterError where it differs."""
    attrs = _root_attrs(store)
    if attrs is None or overwrite:
        return None
    if PARAMS_ATTR not in attrs:
        raise ParameterError(f"{store}: a Zarr store not written by ptrmgeo (no params); "
                             "use overwrite=True to replace it")
    keys = _diff(attrs.get(PARAMS_ATTR, {}), wanted)
    if keys:
        raise ParameterError(f"{store}: exists with different parameters "
                             f"({', '.join(keys)}); use overwrite=True to replace it")
    lkeys = _diff(attrs.get(LAYOUT_ATTR, {}), layout)
    if lkeys:
        raise ParameterError(f"{store}: exists with a different layout ({', '.join(lkeys)}) "
                             "for the same parameters; use overwrite=True to replace it")
    return _markers(store)


def _consolidate(store: Root) -> None:
    """Write consolidated metadata. zarr's local store writes each file to a temp name and
    renames it, so two tasks of an array that both find the store complete write the same
    file, one after the other, and a reader never sees half of it."""
    import zarr

    with warnings.catch_warnings():  # "not part of the v3 spec": the caller chose it
        warnings.filterwarnings("ignore", message="Consolidated metadata")
        zarr.consolidate_metadata(_zarr(store), zarr_format=3)


def _mark_done(store: str, names: list[str], chunk_rows: list[int], index: int,
               _written: Any = None) -> int:
    """Make region ``index``'s chunk files durable, then set its marker (runs as a task).

    In object storage a chunk is durable once its PUT has returned."""
    import zarr

    root = _root(store)
    if isinstance(root, Path):
        _fsync_tree([root / n / "c" / str(r) for n in names for r in chunk_rows])
    markers = zarr.open_array(_zarr(root), path=f"{MARKER_GROUP}/{MARKER_ARRAY}", mode="r+")
    markers[index] = 1
    if isinstance(root, Path):
        chunks = root / MARKER_GROUP / MARKER_ARRAY / "c"
        _fsync(str(chunks / str(index)))
        _fsync(str(chunks))
    return index


def _create_template(ds: xr.Dataset, enc: dict[str, Any], store: Root, n_regions: int,
                     consolidated: bool, *, replace: bool = False) -> bool:
    """Make the empty store (metadata, coordinates, markers); False where another task made
    it meanwhile.

    A local template is built in a folder beside the store and renamed into place: a
    rename onto a folder that is not empty fails, so of the tasks of an array that start
    at once one makes it and the others use it; a store is never seen half made.
    """
    import zarr

    def build(root: Root) -> None:
        ds.to_zarr(_zarr(root), mode="w", compute=False, zarr_format=3, consolidated=False,
                   encoding=enc, write_empty_chunks=False)
        group = zarr.open_group(_zarr(root), path=MARKER_GROUP, mode="w", zarr_format=3)
        group.attrs["description"] = ("ptrmgeo resume bookkeeping: regions_done[i] = 1 "
                                      "when written")
        group.create_array(MARKER_ARRAY, shape=(n_regions,), chunks=(1,), dtype="uint8",
                           fill_value=0, config={"write_empty_chunks": False})

    if not isinstance(store, Path):
        storage.delete_prefix(store)
        build(store)
        return True
    if store.exists() and (replace or _markers(store) is None):
        shutil.rmtree(store)  # replaced, or a template cut short by a kill (old layout)
    tmp = store.with_name(f".{store.name}.{uuid.uuid4().hex}.tmp")
    try:
        build(tmp)
        _fsync_tree([tmp])
        try:
            os.rename(tmp, store)
        except OSError:
            if not (store / "zarr.json").is_file():
                raise
            log.info("%s: made by another task meanwhile; using it", store)
            return False
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    _fsync(str(store.parent))
    log.debug("created Zarr template %s (%d regions, consolidated=%s)", store, n_regions,
              consolidated)
    return True


def write_zarr(ds: xr.Dataset | xr.DataArray, store: str | os.PathLike, *,
               params: dict[str, Any], overwrite: bool = False, progress: bool = True,
               consolidated: bool = True, region_rows: int | None = None,
               store_chunks: tuple[int, int] | None = None, shard: Any = None,
               in_flight: int | None = None) -> dict[str, Any]:
    """Write ``ds`` (outputs on one y/x grid) to a resumable Zarr v3 store (a local folder,
    or an ``s3://bucket/prefix`` URL).

    ``params``: what produced ``ds`` (JSON-able); kept in the store attrs. A rerun with the
    same params (and the same grid/variables/chunks) writes only the regions an earlier,
    interrupted run left unmarked. A store made with other params raises ParameterError
    naming the differing keys, unless ``overwrite=True`` (the store is then replaced).
    ``region_rows``: rows per region (rounded to whole chunk rows; default one chunk row).
    ``progress``: a progress bar on stderr (``distributed.progress`` under a Client).
    ``consolidated``: write consolidated metadata once every region is done (default; not
    part of the Zarr v3 spec, but what ``xr.open_zarr`` looks for first).
    ``store_chunks``: (rows, cols) of the Zarr chunks when they should be narrower than
    the dask chunks (same rows; the width must divide every dask chunk's width): wide
    dask chunks cost less per cell, square store chunks serve windowed reads.

    ``shard``: a :class:`ptrmgeo.shard.Shard`; write only its share of the regions (a
    contiguous band, :func:`ptrmgeo.shard.split`). Tasks of an array may run at once on
    one store: the template is made once (built beside the store and renamed into place;
    a task that loses the race checks the winner's parameters), each task writes whole
    chunk rows of its own regions and their own marker chunks, and the consolidated
    metadata is written by one task only, the one that finds every region done.
    ``in_flight``: regions computed at a time (default :func:`regions_in_flight`); they
    are started in order, so a kill loses at most these.

    Returns ``{"store", "regions", "written", "skipped", "seconds", "done", "complete",
    "shard"}`` (``done``: regions marked done at the end, by any task).
    """
    store = _root(store)
    if shard is not None and not isinstance(store, Path):
        raise ParameterError(f"{store}: --shard writes a local (or shared-filesystem) store "
                             "for now; object-store outputs take one task")
    if shard is not None and overwrite:
        raise ParameterError(f"{store}: --overwrite cannot go with --shard (every task of the "
                             "array would replace the others' work); remove the store before "
                             "submitting the array")
    _check_target(store)
    wanted = _normalize(params)
    dsx, enc, (cy, cx) = _prepare(_as_dataset(ds), store_chunks)
    rows = cy if region_rows is None else max(cy, -(-int(region_rows) // cy) * cy)
    height = dsx.sizes["y"]
    n_regions = math.ceil(height / rows)
    layout = _layout(dsx, (cy, cx), rows)
    dsx.attrs[PARAMS_ATTR] = wanted
    dsx.attrs[LAYOUT_ATTR] = layout

    dsx.attrs[VERSION_ATTR] = __version__

    markers = _open_existing(store, wanted, layout, overwrite)
    t0 = time.perf_counter()
    if markers is None:  # new store, overwrite, or a template cut short
        if not _create_template(dsx, enc, store, n_regions, consolidated, replace=overwrite):
            # another task of the array made it first: it must be the same store
            markers = _open_existing(store, wanted, layout, False)
        if markers is None:
            markers = _markers(store)
    done = _done_regions(markers, n_regions)
    mine = list(range(n_regions)) if shard is None else shard.select([1] * n_regions)
    todo = [i for i in mine if i not in done]
    if shard is None:
        _remove_partials(store)
    else:
        _remove_partials(store, names=[str(n) for n in dsx.data_vars], regions=todo,
                         chunk_rows=[r for i in todo for r in _chunk_rows(i, rows, cy, height)])
    if done:
        log.info("%s: resuming, %d of %d regions already written", store, len(done), n_regions)
    if shard is not None:
        log.info("%s: shard %s: regions %s (%d to write)", store, shard,
                 f"{mine[0]}..{mine[-1]}" if mine else "none", len(todo))

    names = [str(n) for n in dsx.data_vars]
    tasks = _region_tasks(dsx, names, store, todo, rows, cx)
    if tasks:
        run_in_order(tasks, description=f"{store}: {len(tasks)} regions", show=progress,
                     in_flight=in_flight)
    finished = len(_done_regions(markers, n_regions))
    if consolidated and finished == n_regions:
        _consolidate(store)
    seconds = time.perf_counter() - t0
    log.info("%s: wrote %d region(s), skipped %d already written, %d x %d cells, %d output(s) "
             "(%s) in %.1f s", store, len(todo), len(done), height, dsx.sizes["x"], len(names),
             ", ".join(names), seconds)
    return {"store": str(store), "regions": n_regions, "written": len(todo),
            "skipped": len(done), "seconds": seconds, "done": finished,
            "complete": finished == n_regions, "shard": None if shard is None else str(shard)}


def _check_target(store: Root) -> None:
    """InputError for a file/object at the store's name, or a non-empty folder/prefix
    that is not a Zarr store (never deleted)."""
    if isinstance(store, Path):
        if store.exists() and not store.is_dir():
            raise in_file(store, "exists and is a regular file, not a Zarr store (a folder)")
        if store.is_dir() and not (store / "zarr.json").is_file() and any(store.iterdir()):
            raise in_file(store, "folder exists and is not a Zarr store; not touching it")
        return
    if storage.exists(store):
        raise in_file(store, "exists and is an object, not a Zarr store (a prefix)")
    if not _has(store, "zarr.json") and storage.list_keys(store):
        raise in_file(store, "prefix holds objects and is not a Zarr store; not touching it")


def _delete_chunk(folder: str, key: str) -> None:
    """Remove a chunk's file or object (missing is fine)."""
    if storage.is_url(folder):
        storage.delete(storage.join(folder, key))
    else:
        Path(folder, key).unlink(missing_ok=True)


def _is_fill(part: np.ndarray, fill: float) -> bool:
    """Whether ``part`` holds only ``fill`` (NaN: only NaN)."""
    if fill != fill:
        return bool(np.isnan(part).all())
    if fill == 0:
        return not part.any()
    return not (part != part.dtype.type(fill)).any()


def _store_block(block: np.ndarray, target: Any, folder: str, fill: float,
                 store_width: int, block_info: Any = None) -> np.ndarray:
    """Write one dask block (whole Zarr chunk rows) into ``target``, leaving out the Zarr
    chunks that hold only ``fill`` (an earlier run's file for such a chunk is deleted).

    Zarr's own check for empty chunks (``write_empty_chunks=False``) compares each chunk
    through ``np.array_equal`` with a broadcast fill value, ~2 ms per 1024² uint8 chunk;
    this one takes ~0.03 ms. Returns the number of chunks written, as a (1, 1) array."""
    (r0, r1), (c0, c1) = block_info[0]["array-location"]
    i = r0 // target.chunks[0]
    written = 0
    run_start = None
    edges = list(range(0, c1 - c0, store_width)) + [c1 - c0]
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        if _is_fill(block[:, a:b], fill):
            if run_start is not None:
                target[r0:r1, c0 + run_start:c0 + a] = block[:, run_start:a]
                run_start = None
            key = target.metadata.encode_chunk_key((i, (c0 + a) // store_width))
            _delete_chunk(folder, key)
        else:
            written += 1
            run_start = a if run_start is None else run_start
    if run_start is not None:
        target[r0:r1, c0 + run_start:c1] = block[:, run_start:]
    return np.array([[written]], dtype=np.int64)


def _region_tasks(ds: xr.Dataset, names: list[str], store: Root, todo: list[int],
                  rows: int, store_width: int) -> list[Any]:
    """One delayed task per region in ``todo``: it runs after the region's chunks are
    stored and marks the region done.

    The tasks share one optimised graph, built by hand. A ``to_zarr`` call per region
    would give each region its own copy of the upstream graph (dask renames a
    collection's keys when a delayed call takes it), so every region would compute its
    neighbours' halo input again; a ``dask.delayed`` call per region would merge the
    whole graph once per region.
    """
    import dask.array as dsa
    import zarr
    from dask.delayed import Delayed
    from dask.highlevelgraph import HighLevelGraph
    from dask.utils import ensure_dict

    if not todo:  # everything is written: no graph to build
        return []
    stored = []
    for n in names:
        data = ds[n].data
        target = zarr.open_array(_zarr(store), path=n, mode="r+",
                                 config={"write_empty_chunks": True})
        _, fill = output_encoding(n, data.dtype)
        stored.append(data.map_blocks(
            _store_block, target=target, folder=storage.join(store, n), fill=fill,
            store_width=store_width, dtype=np.int64, meta=np.empty((0, 0), np.int64),
            chunks=tuple((1,) * len(c) for c in data.chunks), token=f"store-{n}"))
    # optimised as one graph: the outputs share the kernel's tasks and each input chunk
    # stays one task (dask.optimize would fuse the shared tasks into every output); culled
    # to the regions to write first, so a resume's graph is the size of the work left
    graph = HighLevelGraph.merge(*(a.__dask_graph__() for a in stored))
    keys = [a.__dask_keys__() for a in stored]  # [row][col] per output
    cy = ds.chunks["y"][0]
    height = ds.sizes["y"]
    rows_todo = sorted({r for i in todo for r in _chunk_rows(i, rows, cy, height)})
    graph = dict(ensure_dict(dsa.Array.__dask_optimize__(
        graph, [k for ks in keys for r in rows_todo for k in ks[r]])))
    run = uuid.uuid4().hex
    marks = []
    for i in todo:
        chunk_rows = _chunk_rows(i, rows, cy, height)
        key = f"mark-region-{i}-{run}"
        graph[key] = (_mark_done, str(store), names, chunk_rows, i,
                      [k for ks in keys for r in chunk_rows for k in ks[r]])
        marks.append(key)
    return [Delayed(key, graph) for key in marks]


def _is_consolidated(store: Root) -> bool:
    try:
        meta = _root_meta(store)
    except PtrmgeoError:
        return False
    return bool(meta and meta.get("consolidated_metadata"))


def open_result(store: str | os.PathLike) -> xr.Dataset:
    """A store written by :func:`write_zarr` as a lazy Dataset, CRS restored (``.rio.crs``).

    Integer outputs keep their nodata codes (forms 0, ternary 65535); floats use NaN.
    ``attrs["ptrmgeo:complete"]`` says whether every region was written (a warning is
    logged when not).
    """
    import rioxarray  # noqa: F401  (registers .rio)

    store = _root(store)
    if isinstance(store, Path) and not store.exists():
        raise in_file(store, "Zarr store not found")
    attrs = None if isinstance(store, Path) and not store.is_dir() else _root_attrs(store)
    if attrs is None:
        raise in_file(store, "not a Zarr v3 store (no zarr.json)"
                      if isinstance(store, Path) else "Zarr store not found (no zarr.json)")
    consolidated = _is_consolidated(store)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata")
        ds = xr.open_zarr(_zarr(store), zarr_format=3, consolidated=consolidated,
                          decode_coords="all")
    if "spatial_ref" in ds.coords:
        sr = ds.spatial_ref.attrs
        if sr.get("crs_wkt"):
            ds = ds.rio.write_crs(sr["crs_wkt"])
        if sr.get("GeoTransform"):
            from affine import Affine

            gt = [float(v) for v in sr["GeoTransform"].split()]
            ds = ds.rio.write_transform(Affine.from_gdal(*gt))
    markers = _markers(store, mode="r")
    complete = markers is not None
    if markers is not None:
        total = markers.shape[0]
        got = len(_done_regions(markers, total))
        complete = got == total
        if not complete:
            log.warning("%s: incomplete store, %d of %d regions written", store, got, total)
    ds.attrs["ptrmgeo:complete"] = complete
    return ds
