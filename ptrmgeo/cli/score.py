"""``ptrmgeo score``: PTRM of every DEM in catalogs / on the command line, one row each."""

from __future__ import annotations

import argparse
import logging
import math
import time
from typing import Any

log = logging.getLogger("ptrmgeo.score")


def add_geomorphon_options(p: argparse.ArgumentParser) -> None:
    """--search/--skip/--flat/--dist/--comparison (default: the model's own)."""
    g = p.add_argument_group("geomorphon parameters (default: those the model is calibrated at)")
    g.add_argument("--search", type=int, help="outer search radius in cells")
    g.add_argument("--skip", type=int, help="inner skip radius in cells")
    g.add_argument("--flat", type=float, help="flatness threshold in degrees")
    g.add_argument("--dist", type=float, help="flatness distance in cells")
    g.add_argument("--comparison", choices=("anglev1", "anglev2", "anglev2_distance"))


def geomorphon_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The geomorphon options the user gave."""
    keys = ("search", "skip", "flat", "dist", "comparison")
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--model and --reference."""
    p.add_argument("--model", default="paper-eq1", help="paper-eq1, paper-eq2 or a model .json")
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
    p.add_argument("inputs", nargs="+", metavar="CATALOG|DEM", help=".csv/.json catalogs or DEMs")
    p.add_argument("--out", required=True, help="results table (.csv or .parquet)")
    add_model_options(p)
    p.add_argument("--target-res", type=float, default=None,
                   help="resample to this many metres per cell (default: the model's, 200)")
    p.add_argument("--no-resample", action="store_true", help="use DEMs at their own resolution")
    p.add_argument("--sea-level", type=float, default=None,
                   help="treat cells <= this height as nodata (default: no sea masking; a "
                        "catalog's sea_level column overrides it per DEM)")
    p.add_argument("--rescore", action="store_true", help="score again DEMs already ok in --out")
    add_geomorphon_options(p)
    p.set_defaults(func=handler)


def _columns() -> list[str]:
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.ptrm.model import feat_col, frac_col

    return [
        "id", "path", "group", "category", "score",
        *[frac_col(n) for n in PAPER_ORDER], *[feat_col(n) for n in PAPER_ORDER],
        "ptrm", "model", "input",
        "search", "skip", "flat", "dist", "comparison", "units", "extended",
        "target_res", "sea_level", "rows", "cols", "n_valid", "valid_fraction",
        "status", "error", "notes", "seconds",
    ]


def handler(args: argparse.Namespace) -> int:
    from ptrmgeo.errors import PtrmgeoError
    from ptrmgeo.io.catalog import ResultsTable, items_from_args
    from ptrmgeo.ptrm.api import ptrm

    model = load_model(args)
    items = items_from_args(args.inputs)
    table = ResultsTable(args.out, _columns())
    done = set() if args.rescore else table.done
    overrides = geomorphon_overrides(args)
    n = len(items)
    n_ok = n_err = n_skip = 0
    for k, item in enumerate(items, start=1):
        if item.id in done:
            n_skip += 1
            log.debug("%d/%d %s already ok, skipped", k, n, item.id)
            continue
        base = {"id": item.id, "path": item.path, "group": item.group,
                "category": item.category, "score": item.score}
        t0 = time.perf_counter()
        sea = item.sea_level if math.isfinite(item.sea_level) else args.sea_level
        try:
            res = ptrm(
                item.path, model=model, resample=not args.no_resample,
                target_res=args.target_res, sea_level=sea, **overrides,
            )
            row = {**base, **res.to_row(), "status": "ok", "error": ""}
            row.pop("source", None)
            row.pop("prepare", None)
            n_ok += 1
            log.info("%d/%d %s ptrm=%.4f", k, n, item.id, res.score)
        except PtrmgeoError as exc:
            row = {**base, "model": model.name, "status": "error", "error": str(exc)}
            n_err += 1
            log.warning("%d/%d %s error: %s", k, n, item.id, exc)
        except Exception as exc:  # noqa: BLE001 - one bad DEM must not stop the batch
            row = {**base, "model": model.name, "status": "error",
                   "error": f"{type(exc).__name__}: {exc}"}
            n_err += 1
            log.warning("%d/%d %s failed: %s: %s", k, n, item.id, type(exc).__name__, exc)
            log.debug("traceback", exc_info=True)
        row["seconds"] = round(time.perf_counter() - t0, 3)
        table.append(row)
    print(f"{n_ok} scored, {n_err} failed, {n_skip} already done -> {args.out}")
    return 0 if n_err == 0 else 1
