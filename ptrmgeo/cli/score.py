"""``ptrmgeo score``: PTRM of every DEM in catalogs / on the command line, one row each."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # (imported lazily: --help stays fast)
    from ptrmgeo.params import GeomorphonParams

log = logging.getLogger("ptrmgeo.score")


def add_geomorphon_options(p: argparse.ArgumentParser) -> None:
    """--search/--skip/--flat/--dist/--comparison/-m/-e (default: the model's own)."""
    from ptrmgeo.params import GeomorphonParams

    g = p.add_argument_group("geomorphon parameters (default: those the model is calibrated at)")
    GeomorphonParams.add_arguments(g, unset=True)


def model_setting(args: argparse.Namespace, model: Any) -> GeomorphonParams:
    """The :class:`~ptrmgeo.params.GeomorphonParams` to run ``model`` at: its own, with
    the geomorphon options given (:func:`add_geomorphon_options`) on top, checked here."""
    from ptrmgeo.params import GeomorphonParams

    return GeomorphonParams.from_args(args, base=model.geomorphon)


def add_model_options(p: argparse.ArgumentParser, *, default: str | None = None) -> None:
    """--model (default: the default model) and --reference."""
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    default = default or DEFAULT_MODEL
    p.add_argument("--model", default=default,
                   help=f"default {default} (the project's validated real-vs-fake "
                        "model, score in [0, 1]; docs/realism.md); realism-v3, realism-v2, "
                        "realism-v1 (its predecessors); paper-eq1, paper-eq2 (the paper's "
                        "coefficients on this package's own min-max reference, not the "
                        "paper's scale; docs/ptrm.md); paper-eq1-raw (eq. 1 on raw fractions, "
                        "rgeomorphon's convention) or a model .json")
    p.add_argument("--reference", default=None, metavar="REF.json",
                   help="with a paper preset: use this min-max reference instead of the "
                        "packaged one (see 'ptrmgeo reference')")


def load_model(args: argparse.Namespace) -> Any:
    """The model the options name."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.ptrm.model import PAPER_EQUATIONS, PTRMModel

    if args.reference:
        if args.model not in PAPER_EQUATIONS:
            raise ParameterError("--reference applies to the paper presets only; a model .json "
                                 "carries its own normalization")
        return PTRMModel.preset(args.model, reference=args.reference)
    return PTRMModel.load(args.model)


def load_realism(spec: str | None, diagnose: bool = False) -> Any:
    """The model of the realism column, or None for 'none'."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.ptrm.model import PTRMModel

    if spec is None or str(spec).lower() == "none":
        if diagnose:
            raise ParameterError("--diagnose needs a realism model (not --realism-model none)")
        return None
    model = PTRMModel.load(spec)
    if diagnose and not model.provenance.get("real_reference"):
        raise ParameterError(f"--diagnose: realism model {model.name!r} carries no real "
                             "reference windows (train one with 'ptrmgeo realism train')")
    return model


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "score",
        help="PTRM of DEMs listed in catalogs (CSV/STAC) or given as files",
        description=(
            "Score every DEM: resample to the model's resolution, compute geomorphons, "
            "write one row per DEM (fractions, normalized features, ptrm, status). Rows are "
            "written as they come; a rerun skips DEMs already scored ok."
        ),
    )
    p.add_argument("inputs", nargs="*", metavar="CATALOG|DEM",
                   help=".csv/.json catalogs or DEMs (files or s3:// / https:// URLs)")
    p.add_argument("--stac-api", default=None, metavar="URL",
                   help="also score the items of a STAC API search (pystac-client) at URL")
    p.add_argument("--collections", default=None, metavar="ID[,ID...]",
                   help="--stac-api: collections to search")
    p.add_argument("--bbox", default=None, metavar="W,S,E,N",
                   help="--stac-api: bounding box in degrees")
    p.add_argument("--query", action="append", default=None, metavar="EXPR",
                   help="--stac-api: a property filter of the query extension, e.g. "
                        "'gsd<=30' (repeatable)")
    p.add_argument("--max-items", type=int, default=None, help="--stac-api: at most N items")
    p.add_argument("--out", required=True, help="results table (.csv or .parquet)")
    add_model_options(p)
    p.add_argument("--target-res", type=float, default=None,
                   help="resample to this many metres per cell (default: the model's, 200)")
    p.add_argument("--no-resample", action="store_true", help="use DEMs at their own resolution")
    p.add_argument("--sea-level", type=float, default=None,
                   help="sea is the large edge region at or below this height (default: "
                        "a flat region at exactly 0 m touching the edge, as SRTM stores "
                        "sea; land below sea level stays; a catalog's sea_level column "
                        "overrides it per DEM)")
    p.add_argument("--keep-sea", action="store_true",
                   help="mask no sea: score cells at 0 m as terrain")
    p.add_argument("--rescore", action="store_true", help="score again DEMs already ok in --out")
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    p.add_argument("--realism-model", default=DEFAULT_MODEL, metavar="NAME|FILE.json",
                   help="model of the 'realism' column, at its own calibrated geomorphon "
                        f"parameters (default {DEFAULT_MODEL}; 'none' leaves the column empty)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes scoring DEMs (default: one per core for 200 or "
                        "more DEMs, else 1); the compute options use a Dask cluster instead")
    p.add_argument("--diagnose", action="store_true",
                   help="add a 'diagnosis' column: which classes fall outside the real "
                        "reference of the realism model, and in which direction")
    from ptrmgeo.shard import add_shard_argument

    add_shard_argument(p, "DEMs (split by file size)")
    add_geomorphon_options(p)
    from ptrmgeo.parallel import add_cluster_arguments

    add_cluster_arguments(p)
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from ptrmgeo.parallel import ClusterOptions, dry_run
    from ptrmgeo.parallel.options import cluster_requested
    from ptrmgeo.pipeline.score import score_catalog

    if (code := dry_run(args)) is not None:
        return code
    from ptrmgeo.geomorphon.firstrun import announce_compile

    announce_compile()
    model = load_model(args)
    summary = score_catalog(
        _inputs(args), args.out, model=model, resample=not args.no_resample,
        target_res=args.target_res, sea_level=args.sea_level, keep_sea=args.keep_sea,
        geomorphon=model_setting(args, model),
        realism=load_realism(args.realism_model, args.diagnose), diagnose=args.diagnose,
        rescore=args.rescore, jobs=args.jobs,
        cluster=ClusterOptions.from_any(args) if cluster_requested(args) else None,
        shard=args.shard)
    print(summary)
    # out_of_scale is a result (the row says why), not a failure of the run
    return 0 if summary.failed == 0 else 1


def _inputs(args: argparse.Namespace) -> list[Any]:
    """The command line's catalogs and DEMs, plus the items of ``--stac-api``'s search."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.io.catalog import items_from_args, search_stac_api

    if not args.inputs and not args.stac_api:
        raise ParameterError("score: give catalogs or DEMs, or --stac-api URL")
    items = items_from_args(args.inputs) if args.inputs else []
    if args.stac_api:
        bbox = None
        if args.bbox:
            try:
                bbox = [float(v) for v in args.bbox.split(",")]
            except ValueError:
                bbox = []
            if len(bbox) != 4:
                raise ParameterError(f"--bbox: expected W,S,E,N in degrees, got {args.bbox!r}")
        items += search_stac_api(
            args.stac_api, bbox=bbox, query=args.query, max_items=args.max_items,
            collections=args.collections.split(",") if args.collections else None)
        ids = [it.id for it in items]
        dups = sorted({i for i in ids if ids.count(i) > 1})
        if dups:
            raise ParameterError(f"duplicate ids across the inputs: {dups}")
    return items
