"""``ptrmgeo synth`` and ``ptrmgeo synth-set``: synthetic DEMs of the six PTRM categories."""

from __future__ import annotations

import argparse
from pathlib import Path

_KINDS = ("SP", "SR", "SM", "ST", "SF", "SC")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``synth``, ``synth-set`` and ``synth-kinds`` subcommands."""
    p = subparsers.add_parser(
        "synth",
        help="generate one synthetic DEM (GeoTIFF)",
        description="Generate one synthetic DEM of a PTRM category and write it as a Float32 "
        "GeoTIFF (DEFLATE, tiled). Kinds: SP Perlin noise, SR ridged multifractal, SM hybrid "
        "multifractal, ST thermal weathering (talus), SF fluvial landscape evolution, SC coast "
        "(landscape evolution to the sea; sea written as nodata). "
        "See `ptrmgeo synth-kinds` for each kind's parameters.",
    )
    p.add_argument("kind", type=str.upper, choices=_KINDS, help="category code")
    p.add_argument("out", type=Path, help="output GeoTIFF")
    _common(p)
    p.add_argument("--seed", type=int, default=0, help="random seed (integer >= 0; default 0)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", default=[],
                   help="a generator parameter (repeatable), e.g. --param uplift=0.002")
    p.add_argument("--base", type=Path, default=None, metavar="DEM",
                   help="ST/SF/SC only: erode this DEM (projected CRS in metres, no nodata) "
                   "instead of a generated noise terrain; --size/--cell/--relief are ignored")
    p.set_defaults(func=_synth)

    s = subparsers.add_parser(
        "synth-set",
        help="generate N synthetic DEMs per category plus catalog.csv",
        description="Write N DEMs of every synthetic category (SP SR SM ST SF SC) into OUTDIR "
        "and OUTDIR/catalog.csv (id,path,group,category,score; the format `ptrmgeo score` "
        "reads) plus OUTDIR/synth-set.json with each DEM's seed and parameters.",
    )
    s.add_argument("outdir", type=Path, help="output folder (created)")
    s.add_argument("--per-category", type=int, default=25, metavar="N",
                   help="DEMs per category (default 25, as in the paper)")
    s.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    s.add_argument("--kinds", type=lambda v: [k.strip().upper() for k in v.split(",")],
                   default=list(_KINDS), help="comma-separated subset of categories")
    _common(s)
    s.set_defaults(func=_synth_set)

    k = subparsers.add_parser("synth-kinds", help="list synthetic kinds and their parameters")
    k.set_defaults(func=_kinds)

    g = subparsers.add_parser(
        "synth-gallery",
        help="render every synthetic kind at three seeds beside three real tiles (PNG)",
        description="Render every synthetic kind (rows) at --seeds (columns) with the study "
        "renderer, above three real tiles resampled to 200 m (from ../shared/data, "
        "$PTRMGEO_REAL_DATA or --real; without them from the DEMs bundled in catalogs/dems), "
        "sea drawn as water; optionally "
        "write the statistics table of docs/synth.md (slope, 5-km relief, drainage metrics, "
        "geomorphon fractions per kind and relief preset, and the real corpus's bands).",
    )
    g.add_argument("out", type=Path, help="output PNG")
    g.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="default 1 2 3")
    g.add_argument("--size", type=int, default=512, help="cells per side (default 512)")
    g.add_argument("--real", type=Path, default=None, metavar="DIR",
                   help="real-data root with real/ and real2/ (default $PTRMGEO_REAL_DATA or "
                        "../shared/data from the working directory)")
    g.add_argument("--table", type=Path, default=None, metavar="MD",
                   help="also write the statistics table (Markdown) here")
    g.set_defaults(func=_gallery)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--size", type=int, default=512, help="cells per side (default 512)")
    p.add_argument("--cell", type=float, default=200.0, help="cell size in m (default 200)")
    p.add_argument("--relief", nargs="+", metavar="R", default=None, type=_relief_word,
                   help="preset hills | mountains | alpine (a median 5-km local relief of "
                   "200 / 700 / 1300 m; default mountains, ST alpine), or HI or LO HI in "
                   "metres (exact elevation range)")


def _relief_word(text: str) -> str | float:
    try:
        return float(text)
    except ValueError:
        return text


def _relief_arg(values: list | None):
    """--relief words -> the ``relief`` argument of synth(): None, a preset, hi or (lo, hi)."""
    from ptrmgeo.errors import ParameterError

    if values is None:
        return None
    if len(values) == 1:
        return values[0]
    if len(values) == 2 and all(isinstance(v, float) for v in values):
        return tuple(values)
    raise ParameterError(f"--relief {' '.join(map(str, values))}: expected a preset, HI or LO HI")


def _synth(args: argparse.Namespace) -> int:
    from ptrmgeo.synth.api import synth
    from ptrmgeo.synth.grid import write_geotiff
    from ptrmgeo.synth.params import parse_assignments

    params = parse_assignments(args.param)
    if args.base is not None:
        from ptrmgeo.io.dem import open_dem
        from ptrmgeo.synth.api import erode

        dem = erode(args.kind, open_dem(str(args.base)), seed=args.seed, **params)
    else:
        dem = synth(args.kind, size=args.size, cell=args.cell, seed=args.seed,
                    relief=_relief_arg(args.relief), **params)
    write_geotiff(dem, args.out)
    cell = abs(dem.rio.transform().a)
    sea = f", sea (NaN) {float(dem.isnull().mean()):.0%}" if "sea_level" in dem.attrs else ""
    print(f"{args.out}: {args.kind} {dem.shape[0]}x{dem.shape[1]} at {cell:g} m, "
          f"{float(dem.min()):.1f}..{float(dem.max()):.1f} m{sea}")
    return 0


def _synth_set(args: argparse.Namespace) -> int:
    import csv
    import json

    from ptrmgeo.errors import ParameterError, in_file
    from ptrmgeo.synth.api import KINDS, estimate_seconds, synth
    from ptrmgeo.synth.grid import write_geotiff
    from ptrmgeo.synth.rng import check_seed, derive_seed

    bad = [k for k in args.kinds if k not in KINDS]
    if bad:
        raise ParameterError(f"--kinds: unknown {', '.join(bad)}; choose from {', '.join(KINDS)}")
    if not 1 <= args.per_category <= 10000:
        raise ParameterError(f"--per-category = {args.per_category}: must be in [1, 10000]")
    master = check_seed(args.seed)
    out: Path = args.outdir
    if out.exists() and not out.is_dir():
        raise in_file(out, "exists and is not a folder")
    total = sum(estimate_seconds(k, size=args.size) for k in args.kinds) * args.per_category
    print(f"{args.per_category} DEMs x {len(args.kinds)} categories at {args.size}^2: "
          f"estimated {total / 60:.1f} min")
    rows, meta = [], []
    for ci, kind in enumerate(KINDS):
        if kind not in args.kinds:
            continue
        for i in range(args.per_category):
            seed = derive_seed(master, ci, i)
            ident = f"{kind}_{i:03d}"
            rel = f"{kind}/{ident}.tif"
            dem = synth(kind, size=args.size, cell=args.cell, seed=seed,
                        relief=_relief_arg(args.relief))
            write_geotiff(dem, out / rel)
            rows.append({"id": ident, "path": rel, "group": "synthetic", "category": kind,
                         "score": ""})
            meta.append({"id": ident, "kind": kind, "seed": seed,
                         "params": json.loads(dem.attrs["params"]), "relief": dem.attrs["relief"],
                         "size": list(dem.shape), "cell": args.cell})
            print(f"{out / rel}")
    with open(out / "catalog.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["id", "path", "group", "category", "score"])
        w.writeheader()
        w.writerows(rows)
    with open(out / "synth-set.json", "w") as fh:
        json.dump({"master_seed": master, "dems": meta}, fh, indent=1)
    print(f"{out / 'catalog.csv'}: {len(rows)} DEMs")
    return 0


def _kinds(args: argparse.Namespace) -> int:
    from ptrmgeo.synth.api import KINDS

    for kind in KINDS.values():
        print(kind.describe())
        print()
    return 0


def _gallery(args: argparse.Namespace) -> int:
    from ptrmgeo.reports.gallery import gallery, table

    seeds = tuple(args.seeds)
    print(gallery(args.out, seeds=seeds, size=args.size, real_root=args.real))
    if args.table is not None:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(table(seeds=seeds, size=args.size, real_root=args.real))
        print(args.table)
    return 0
