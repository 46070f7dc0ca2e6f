"""``ptrmgeo geomorphons IN... OUT`` and ``ptrmgeo explain IN ROW COL``."""

from __future__ import annotations

import argparse
import contextlib
import logging
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # (imported lazily: --help stays fast)
    from ptrmgeo.params import GeomorphonParams

log = logging.getLogger(__name__)

def _outputs_arg(text: str) -> str:
    """``--outputs``: comma-separated names of :mod:`ptrmgeo.outputs`, checked here."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.outputs import normalise

    try:
        return ",".join(normalise(text))
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_geomorphon_arguments(p: argparse.ArgumentParser) -> None:
    """r.geomorphon's parameters, with GRASS's names and defaults."""
    from ptrmgeo.params import GeomorphonParams

    g = p.add_argument_group("geomorphon parameters (as GRASS r.geomorphon)")
    GeomorphonParams.add_arguments(g)


def geomorphon_setting(args: argparse.Namespace, *inputs: str) -> GeomorphonParams:
    """The :class:`~ptrmgeo.params.GeomorphonParams` the options give (GRASS's defaults
    for those not given); a value r.geomorphon refuses names the ``inputs``."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.params import GeomorphonParams

    try:
        return GeomorphonParams.from_args(args)
    except ParameterError as exc:
        raise ParameterError(f"{' '.join(inputs)}: {exc}" if inputs else str(exc)) from None


def _parse_chunks(text: str | None):
    if text is None:
        return None
    if text == "auto":
        return "auto"
    parts = [int(v) for v in text.replace("x", ",").split(",")]
    return (parts[0], parts[-1])


def _run_geomorphons(args: argparse.Namespace) -> int:
    from ptrmgeo import parallel
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.geomorphon.api import geomorphons
    from ptrmgeo.io import storage
    from ptrmgeo.pipeline.chunking import open_chunked

    out = storage.output_location(args.output, (".tif", ".tiff", ".zarr"))
    outputs = tuple(o.strip() for o in args.outputs.split(",") if o.strip())
    setting = geomorphon_setting(args, *args.inputs)
    to_zarr = storage.suffix(out) == ".zarr"
    if args.shard is not None and not to_zarr:
        raise ParameterError(f"{out}: --shard writes shares of a Zarr store; give OUTPUT.zarr")
    if args.dry_run:
        print(parallel.dry_run(args))
        return 0
    from ptrmgeo.geomorphon.firstrun import announce_compile

    announce_compile()
    chunks = _parse_chunks(args.chunks)
    t0 = time.perf_counter()
    halo = setting.search if setting.units == "cells" else None
    dem, store_chunks = open_chunked(list(args.inputs), chunks=chunks, to_zarr=to_zarr,
                                     halo=halo)
    for skipped in dem.attrs.get("skipped_tiles", []) or []:
        log.warning("skipped unreadable tile: %s", skipped)
    lazy = hasattr(dem.data, "dask")
    # an in-memory raster runs on this machine's threads unless a cluster is asked for
    context = (parallel.compute_context(args) if lazy or args.scheduler
               or args.cluster not in (None, "local", "none") else contextlib.nullcontext())
    with context as client:
        result = geomorphons(dem, setting, outputs=outputs)
        cells = int(dem.shape[0] * dem.shape[1])
        if to_zarr:
            from ptrmgeo.io.zarr_store import write_zarr

            params = dict(setting.to_dict(), outputs=list(outputs), inputs=list(args.inputs))
            info = write_zarr(result, out, params=params, overwrite=args.overwrite,
                              progress=not args.no_progress, store_chunks=store_chunks,
                              shard=args.shard)
            log.info("%s: %s regions written, %s already done", out, info.get("written"),
                     info.get("skipped"))
        else:
            from ptrmgeo.io.write import write_geotiff

            if out.exists() and not args.overwrite:
                raise ParameterError(f"{out}: exists; pass --overwrite to replace it")
            if lazy:
                result = parallel.run_with_progress(result, description="geomorphons",
                                                    client=client, show=not args.no_progress,
                                                    cells=cells)
            paths = write_geotiff(result, out, cog=args.cog)
            for p in paths:
                log.info("wrote %s", p)
    dt = time.perf_counter() - t0
    print(f"ptrmgeo geomorphons: {parallel.throughput_summary(cells, dt)} -> {out}")
    return 0


def _run_explain(args: argparse.Namespace) -> int:
    from ptrmgeo.geomorphon.explain import explain
    from ptrmgeo.io.dem import open_dem

    dem = open_dem(args.input)
    report = explain(dem, args.row, args.col, geomorphon_setting(args, args.input))
    print(report.to_text())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from ptrmgeo.parallel import add_cluster_arguments

    p = sub.add_parser(
        "geomorphons",
        help="geomorphon forms (and other r.geomorphon outputs) of a DEM or mosaic",
        description="Compute geomorphons exactly as GRASS GIS 8.2.1 r.geomorphon. INPUT is a "
                    "GeoTIFF/COG, SRTM .hgt/.hgt.zip, VRT, directory, glob or several tiles "
                    "(one mosaic). OUTPUT.tif gets the forms encoded like GRASS's export "
                    "(Byte, 1..10, nodata 0; other outputs go next to it as "
                    "OUTPUT.<name>.tif); OUTPUT.zarr gets all outputs in one resumable store.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="DEM file(s)")
    p.add_argument("output", metavar="OUTPUT", help="OUTPUT.tif or OUTPUT.zarr")
    add_geomorphon_arguments(p)
    from ptrmgeo.outputs import NAMES

    p.add_argument("--outputs", default="forms", type=_outputs_arg,
                   help="comma-separated outputs: " + ",".join(NAMES) + " (default forms)")
    p.add_argument("--chunks", default=None,
                   help="dask chunks ROWS,COLS or 'auto' (storage-aligned, ~16 M cells); "
                        "default: in memory for one file written to GeoTIFF; 1024,8192 for "
                        "mosaics and Zarr, whose chunks are then 1024,1024")
    p.add_argument("--cog", action="store_true", help="write Cloud-Optimized GeoTIFFs")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output (a Zarr store made with other parameters "
                        "is refused without it)")
    from ptrmgeo.shard import add_shard_argument

    add_shard_argument(p, "regions of OUTPUT.zarr")
    add_cluster_arguments(p)
    p.set_defaults(func=_run_geomorphons)

    e = sub.add_parser(
        "explain",
        help="print one cell's lines of sight, angles, ternary digits and form",
        description="Explain the geomorphon of one cell: for each direction every sample "
                    "(distance, relative height, angle), the steps that set the zenith and "
                    "nadir angles, the thresholds and the ternary digit; then the form.",
    )
    e.add_argument("input", metavar="INPUT", help="DEM file")
    e.add_argument("row", type=int, help="row (0 = northernmost)")
    e.add_argument("col", type=int, help="column (0 = westernmost)")
    add_geomorphon_arguments(e)
    e.set_defaults(func=_run_explain)
