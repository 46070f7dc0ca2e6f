"""``ptrmgeo map``: sliding-window PTRM map of a DEM or a forms raster."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    from ptrmgeo.cli.score import add_geomorphon_options, add_model_options

    p = subparsers.add_parser(
        "map",
        help="sliding-window PTRM map (GeoTIFF or Zarr)",
        description=(
            "PTRM of every window x window block on a grid with step spacing. IN is a DEM "
            "(resampled to the model's 200 m and turned into forms first) or a uint8 forms "
            "raster (used as is). Lengths: cells (25) or metres ('5000m', '100km')."
        ),
    )
    p.add_argument("input", metavar="IN", help="DEM or forms GeoTIFF")
    p.add_argument("output", metavar="OUT", help="output .tif or .zarr")
    p.add_argument("--window", default="100km", help="window size (default 100km)")
    p.add_argument("--step", default="10km", help="output spacing (default 10km)")
    add_model_options(p)
    p.add_argument("--min-valid", type=float, default=0.5,
                   help="least valid share of a window's cells, else NaN (default 0.5)")
    p.add_argument("--target-res", type=float, default=None, help="DEM: metres per cell")
    p.add_argument("--no-resample", action="store_true", help="DEM: keep its own resolution")
    p.add_argument("--sea-level", type=float, default=None,
                   help="DEM: sea is the large edge region at or below Z (default: a flat "
                        "region at exactly 0 m touching the edge)")
    p.add_argument("--keep-sea", action="store_true", help="DEM: mask no sea")
    p.add_argument("--chunks", type=int, default=None,
                   help="process lazily in blocks of this many cells per side (dask)")
    add_geomorphon_options(p)
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from ptrmgeo.cli.score import geomorphon_overrides, load_model
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.ptrm.api import compute_forms, geomorphon_params, is_forms_file, open_forms
    from ptrmgeo.ptrm.window import ptrm_map

    out = Path(args.output)
    if out.suffix.lower() not in (".tif", ".tiff", ".zarr"):
        raise ParameterError(f"{out}: output must end in .tif or .zarr")
    model = load_model(args)
    chunks = {"y": args.chunks, "x": args.chunks} if args.chunks else None
    if model.stack and is_forms_file(args.input):
        raise ParameterError(f"{args.input}: model {model.name!r} stacks geomorphons at "
                             "several settings; give it the DEM, not a forms raster")
    forms = None
    if not model.stack and is_forms_file(args.input):
        forms = open_forms(args.input, chunks=chunks)
    else:
        from ptrmgeo.io.dem import open_dem
        from ptrmgeo.ptrm.prepare import mask_sea, prepare_dem

        dem = open_dem(args.input)
        if args.no_resample:
            dem = dem if args.keep_sea else mask_sea(
                dem, 0.0 if args.sea_level is None else args.sea_level,
                auto=args.sea_level is None)
        else:
            res = args.target_res or model.resolution
            dem = prepare_dem(dem, target_res=res, sea_level=args.sea_level,
                              keep_sea=args.keep_sea)
        if chunks and not model.stack:  # stacked models are scored in memory
            dem = dem.chunk(chunks)
        if not model.stack:
            forms = compute_forms(dem, geomorphon_params(model, geomorphon_overrides(args)))
    if forms is None:  # a model on several geomorphon settings (e.g. realism-v1)
        from ptrmgeo.realism.maps import stacked_map

        result = stacked_map(dem, model, window=args.window, step=args.step,
                             min_valid=args.min_valid, overrides=geomorphon_overrides(args))
    else:
        result = ptrm_map(forms, window=args.window, step=args.step, model=model,
                          min_valid=args.min_valid)
    result.attrs["source"] = str(args.input)
    # the map is small (one cell per step): compute it once, then write it
    result = result.compute()
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".zarr":
        from ptrmgeo.io.zarr_store import write_zarr

        params = {"input": str(args.input), "model": model.name, "window": str(args.window),
                  "step": str(args.step), "min_valid": float(args.min_valid)}
        write_zarr(result.to_dataset(name="ptrm"), out, params=params, overwrite=True,
                   progress=False)
    else:
        from ptrmgeo.io.write import write_geotiff

        write_geotiff(result, out)
    valid = np.isfinite(np.asarray(result.values))
    vals = np.asarray(result.values)[valid]
    summary = f"{vals.min():.3f}..{vals.max():.3f}" if vals.size else "no valid windows"
    print(f"PTRM map {result.shape[1]}x{result.shape[0]} ({result.attrs['window_cells']} cell "
          f"windows, step {result.attrs['step_cells']}): {summary} -> {out}")
    return 0
