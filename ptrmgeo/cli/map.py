"""``ptrmgeo map``: sliding-window PTRM map of a DEM, mosaic or forms raster, out of core."""

from __future__ import annotations

import argparse
import contextlib
import logging
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    pass

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    from ptrmgeo.cli.score import add_geomorphon_options, add_model_options
    from ptrmgeo.parallel import add_cluster_arguments

    p = subparsers.add_parser(
        "map",
        help="sliding-window PTRM map (GeoTIFF or Zarr), of any extent",
        description=(
            "PTRM of every window x window block on a grid with step spacing. IN is a DEM, "
            "a mosaic (VRT, directory, glob, several tiles; missing tiles are gaps), "
            "reprojected block by block to the model's 200 m grid in a projection chosen "
            "for the extent, or a uint8 forms raster (used as is). Nothing is held whole in "
            "memory; OUT.zarr is written region by region and a rerun resumes a killed run. "
            "Lengths: cells (25) or metres ('5000m', '100km')."
        ),
    )
    p.add_argument("inputs", nargs="+", metavar="IN", help="DEM(s), mosaic or forms GeoTIFF")
    p.add_argument("output", metavar="OUT", help="output .tif or .zarr")
    p.add_argument("--window", default="100km", help="window size (default 100km)")
    p.add_argument("--step", default="10km", help="output spacing (default 10km)")
    from ptrmgeo.ptrm.defaults import DEFAULT_MAP_MODEL

    add_model_options(p, default=DEFAULT_MAP_MODEL)
    p.add_argument("--min-valid", type=float, default=0.5,
                   help="least valid share of a window's cells, else NaN (default 0.5)")
    p.add_argument("--target-res", type=float, default=None, help="DEM: metres per cell")
    p.add_argument("--no-resample", action="store_true", help="DEM: keep its own resolution")
    p.add_argument("--sea-level", type=float, default=0.0,
                   help="DEM: cells <= Z (m) in large regions touching the extent's edge are "
                        "sea, i.e. nodata (default 0)")
    p.add_argument("--keep-sea", action="store_true", help="DEM: mask no sea")
    p.add_argument("--crs", default=None,
                   help="DEM: projection of the map (e.g. EPSG:3035); default: the DEM's if "
                        "projected and true to 1%%, else azimuthal equidistant on the extent")
    p.add_argument("--zones", default=None, metavar="N|auto",
                   help="DEM: map N bands of longitude, each in its own centred projection, "
                        "merged on a lat-lon grid ('auto': the fewest keeping each within a "
                        "2%% scale error); zone maps are kept in OUT.zones/ (default: one "
                        "projection for the whole extent)")
    p.add_argument("--warp", choices=("box", "gdal"), default="box",
                   help="DEM: resampler to the map's grid when cells are averaged: 'box' "
                        "(default, GDAL's average kernel with exact corners, fast) or 'gdal' "
                        "(GDAL's warper, cell for cell as the in-memory path)")
    p.add_argument("--chunks", type=int, default=None,
                   help="forms input: dask blocks of this many cells per side (default 1024)")
    p.add_argument("--cog", action="store_true", help="write a Cloud-Optimized GeoTIFF")
    p.add_argument("--overwrite", action="store_true",
                   help="replace OUT (a Zarr store made with other parameters is refused "
                        "without it; one with the same parameters is resumed)")
    from ptrmgeo.shard import add_shard_argument

    add_shard_argument(p, "regions of OUT.zarr")
    add_geomorphon_options(p)
    add_cluster_arguments(p)
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from ptrmgeo import __version__, parallel
    from ptrmgeo.cli.score import load_model, model_setting
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.io import storage
    from ptrmgeo.io.forms import is_forms_file, open_forms
    from ptrmgeo.parallel.options import cluster_requested
    from ptrmgeo.pipeline.maps import map_dem, write_map

    out = storage.output_location(args.output, (".tif", ".tiff", ".zarr"))
    if args.shard is not None and storage.suffix(out) != ".zarr":
        raise ParameterError(f"{out}: --shard writes shares of a Zarr store; give OUT.zarr")
    if args.shard is not None and args.zones is not None:
        raise ParameterError("--shard cannot go with --zones yet: run the zones' map "
                             "without --shard")
    if (code := parallel.dry_run(args)) is not None:
        return code
    from ptrmgeo.geomorphon.firstrun import announce_compile

    model = load_model(args)
    setting = model_setting(args, model)
    announce_compile()
    one = args.inputs[0] if len(args.inputs) == 1 else list(args.inputs)
    forms_in = len(args.inputs) == 1 and is_forms_file(args.inputs[0])
    if forms_in and model.stack:
        raise ParameterError(f"{args.inputs[0]}: model {model.name!r} stacks geomorphons at "
                             "several settings; give it the DEM, not a forms raster")
    params = {"inputs": list(args.inputs), "model": model.name, "window": str(args.window),
              "step": str(args.step), "min_valid": float(args.min_valid),
              "target_res": args.target_res, "resample": not args.no_resample,
              "sea_level": None if args.keep_sea else float(args.sea_level),
              "crs": args.crs, "warp": args.warp,
              "geomorphon": setting.changes(model.geomorphon),
              "version": __version__}
    # no compute options: dask's threaded scheduler (measured 2x faster than a LocalCluster
    # of threads on a 23 M-cell mosaic, 2 cores); any option: that Dask deployment
    context = (parallel.compute_context(args) if cluster_requested(args)
               else contextlib.nullcontext())
    with context as client:
        if args.zones is not None:
            if forms_in:
                raise ParameterError("--zones reprojects the DEM; give it the DEM, not a "
                                     "forms raster")
            from ptrmgeo.pipeline.zones import write_zoned_map

            zones = args.zones if args.zones == "auto" else int(args.zones)
            merged, info = write_zoned_map(
                one, out, zones=zones, model=model, window=args.window, step=args.step,
                min_valid=args.min_valid, target_res=args.target_res,
                sea_level=args.sea_level, keep_sea=args.keep_sea, warp=args.warp,
                crs=args.crs, geomorphon=setting, params=params,
                source_name=" ".join(args.inputs), overwrite=args.overwrite,
                progress=parallel.ClusterOptions.from_any(args).progress, client=client,
                cog=args.cog)
            _summary(out, merged.attrs, info)
            return 0
        source = open_forms(args.inputs[0], chunks=args.chunks or 1024) if forms_in else one
        result = map_dem(source, model=model, window=args.window, step=args.step,
                         min_valid=args.min_valid, target_res=args.target_res,
                         resample=not args.no_resample, sea_level=args.sea_level,
                         keep_sea=args.keep_sea, crs=args.crs, warp=args.warp,
                         geomorphon=setting)
        result.attrs["source"] = " ".join(args.inputs)
        info = write_map(result, out, params=params, overwrite=args.overwrite,
                         progress=parallel.ClusterOptions.from_any(args).progress,
                         client=client, cog=args.cog, shard=args.shard)
    if info.get("complete", True):
        _summary(out, result.attrs, info)
    else:
        print(f"PTRM map shard {args.shard}: {info['written']} region(s) written, "
              f"{info['regions'] - info['done']} of {info['regions']} still to do -> {out}")
    return 0


def _summary(out: Any, attrs: dict[str, Any], info: dict[str, Any]) -> None:
    import numpy as np

    from ptrmgeo import parallel
    from ptrmgeo.io import storage
    from ptrmgeo.ptrm.lattice import Lattice

    lattice = Lattice.from_attrs(attrs)
    if storage.suffix(out) == ".zarr":
        from ptrmgeo.io.zarr_store import open_result

        values = open_result(out)["ptrm"].values
    else:
        import rasterio

        with rasterio.open(out) as f:
            values = f.read(1)
    vals = values[np.isfinite(values)]
    summary = f"{vals.min():.3f}..{vals.max():.3f}" if vals.size else "no valid windows"
    rate = parallel.throughput_summary(info["input_cells"], info["seconds"])
    print(f"PTRM map {values.shape[0]} x {values.shape[1]} cells (rows x cols; windows of "
          f"{lattice.window[0]} x {lattice.window[1]} cells, step {lattice.step[0]} x "
          f"{lattice.step[1]}): {summary}; {rate} of "
          f"input -> {out}")
