"""``ptrmgeo evaluate``: judge sets of generated height maps against real terrain."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="judge a terrain generator: realism, nearest real terrain, physical measures, "
             "set distances with bootstrap intervals, renders",
        description=(
            "Score every height map (GeoTIFF or anything GDAL reads; 16-bit PNG and .npy with "
            "--cell-size), find the nearest real terrain type and DEMs, diagnose what is off "
            "(landforms and physical measures), and measure each set's energy distance to "
            "real terrain with a bootstrap interval. A folder is a set (named after it); with "
            "two sets their difference is tested. Writes OUT/index.html, OUT/summary.md and "
            "OUT/dems.parquet, OUT/sets.parquet."),
    )
    p.add_argument("inputs", nargs="+", metavar="GENERATED",
                   help="height maps or folders of them (one set per folder)")
    p.add_argument("--out", required=True, metavar="DIR", help="report folder")
    p.add_argument("--reference", default="catalog", metavar="DIR|catalog",
                   help="real DEMs to compare with: 'catalog' (the realism corpus's 40 real "
                        "DEMs, default) or a folder of real DEMs")
    p.add_argument("--type", dest="terrain", default=None,
                   help="compare every set with this real terrain type (default: each set's "
                        "nearest type), e.g. fluvial, glacial, coastal")
    p.add_argument("--cell-size", default=None, metavar="LENGTH",
                   help="cell size of bare height maps (PNG, .npy, rasters without CRS), "
                        "e.g. 30m or 0.2km")
    p.add_argument("--z-scale", type=float, default=1.0, metavar="F",
                   help="metres per stored height unit of the inputs (default 1)")
    p.add_argument("--compare", action="append", default=None, metavar="A,B",
                   help="test set A against set B (repeatable; default: the two sets when "
                        "there are two)")
    p.add_argument("--renders", type=int, default=3, metavar="N",
                   help="DEMs per set rendered beside their nearest real DEM (0: none)")
    p.add_argument("--bootstrap", type=int, default=1000, metavar="N",
                   help="bootstrap rounds of the intervals (default 1000)")
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    p.add_argument("--model", default=DEFAULT_MODEL, help="realism model (default %(default)s)")
    p.set_defaults(func=handler)
    r = subparsers.add_parser(
        "evaluate-reference",
        help="rebuild evaluate's real reference rows from the shared real corpus",
        description="Describe every real DEM of the realism corpus (ptrmgeo/realism/"
                    "corpus_real.csv) read from --data, $PTRMGEO_REAL_DATA or ../shared/data "
                    "(else the bundled catalogs/dems) and write the rows evaluate compares "
                    "with (default: the shipped ptrmgeo/data/evaluate-reference.csv).")
    r.add_argument("--out", default=None, metavar="CSV", help="where to write (default: "
                   "the shipped file)")
    r.add_argument("--data", default=None, metavar="DIR", help="real-data root (real/, real2/)")
    r.set_defaults(func=_reference)


def _reference(args: argparse.Namespace) -> int:
    from ptrmgeo.evaluate.reference import SHIPPED, write_shipped

    print(f"reference -> {write_shipped(args.out or SHIPPED, data_root=args.data)}")
    return 0


def handler(args: argparse.Namespace) -> int:
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.evaluate.api import check_inputs, evaluate
    from ptrmgeo.evaluate.inputs import parse_length
    from ptrmgeo.evaluate.report import write_report

    cell = None if args.cell_size is None else parse_length(args.cell_size)
    pairs = None
    if args.compare:
        pairs = []
        for item in args.compare:
            parts = [s.strip() for s in item.split(",")]
            if len(parts) != 2 or not all(parts):
                raise ParameterError(f"--compare {item!r}: expected two set names, A,B")
            pairs.append((parts[0], parts[1]))
    if args.renders < 0 or args.bootstrap < 10:
        raise ParameterError("--renders must be >= 0 and --bootstrap >= 10")
    inputs = check_inputs(args.inputs)
    ev = evaluate(inputs, reference=args.reference, terrain=args.terrain,
                  cell_size=cell, z_scale=args.z_scale, compare=pairs, model=args.model,
                  n_boot=args.bootstrap)
    page = write_report(ev, args.out, renders=args.renders, cell_size=cell,
                        z_scale=args.z_scale)
    for _, s in ev.sets.iterrows():
        if "energy" in s and s.get("scored", 0):
            print(f"{s['set']}: {s['scored']}/{s['dems']} scored, realism mean "
                  f"{s['realism_mean']:.2f}, nearest real type {s['matched_terrain']}, energy "
                  f"distance {s['energy']:.2f} [{s['energy_lo']:.2f}, {s['energy_hi']:.2f}]")
        else:
            print(f"{s['set']}: 0/{s['dems']} scored")
    for _, c in ev.comparisons.iterrows():
        print(f"{c['a']} vs {c['b']}: {c['verdict']}")
    bad = ev.dems[ev.dems["status"] != "ok"]
    for _, r in bad.iterrows():
        print(f"{r['file']}: {r['status']}: {r['reason']}")
    print(f"report -> {page}")
    return 0
