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
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    p.add_argument("--model", default=DEFAULT_MODEL,
                   help=f"default {DEFAULT_MODEL} (the project's validated real-vs-fake "
                        "model, score in [0, 1]; docs/realism.md); realism-v1 (its "
                        "predecessor); paper-eq1, paper-eq2 (the paper's coefficients on this "
                        "package's own min-max reference, not the paper's scale; "
                        "docs/ptrm.md) or a model .json")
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
    p.add_argument("inputs", nargs="+", metavar="CATALOG|DEM", help=".csv/.json catalogs or DEMs")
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
    p.add_argument("--diagnose", action="store_true",
                   help="add a 'diagnosis' column: which classes fall outside the real "
                        "reference of the realism model, and in which direction")
    add_geomorphon_options(p)
    from ptrmgeo.parallel import add_cluster_arguments

    add_cluster_arguments(p)
    p.set_defaults(func=handler)


def _columns() -> list[str]:
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.ptrm.model import feat_col, frac_col

    return [
        "id", "path", "group", "category", "score",
        *[frac_col(n) for n in PAPER_ORDER], *[feat_col(n) for n in PAPER_ORDER],
        "ptrm", "model", "realism", "realism_model", "diagnosis", "input",
        "search", "skip", "flat", "dist", "comparison", "units", "extended",
        "target_res", "sea_level", "rows", "cols", "n_valid", "valid_fraction",
        "status", "error", "notes", "seconds",
    ]


def score_one(item: Any, model: Any, options: dict[str, Any]) -> dict[str, Any]:
    """One results row for one catalog item; failures become rows with the reason.

    ``options``: resample, target_res, sea_level (default for items without their own),
    geomorphon overrides.  Runs in this process or on a Dask worker.
    """
    from ptrmgeo.errors import PtrmgeoError
    from ptrmgeo.ptrm.api import ptrm

    base = {"id": item.id, "path": item.path, "group": item.group,
            "category": item.category, "score": item.score}
    t0 = time.perf_counter()
    sea = item.sea_level if math.isfinite(item.sea_level) else options["sea_level"]
    try:
        res = ptrm(item.path, model=model, resample=options["resample"],
                   target_res=options["target_res"], sea_level=sea,
                   keep_sea=options.get("keep_sea", False), **options["geomorphon"])
        row = {**base, **res.to_row(), "status": "ok", "error": ""}
        row.pop("source", None)
        row.pop("prepare", None)
        try:
            row.update(realism_columns(item.path, res, options, sea))
        except PtrmgeoError as exc:  # the main score stands; say why realism is missing
            row.update({"realism": float("nan"), "realism_model": options["realism"].name})
            row["notes"] = " | ".join(x for x in (row.get("notes", ""),
                                                  f"realism not computed: {exc}") if x)
    except PtrmgeoError as exc:
        from ptrmgeo.errors import OutOfScaleError

        status = "out_of_scale" if isinstance(exc, OutOfScaleError) else "error"
        row = {**base, "model": model.name, "status": status, "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one bad DEM must not stop the batch
        row = {**base, "model": model.name, "status": "error",
               "error": f"{type(exc).__name__}: {exc}"}
        log.debug("%s: traceback", item.id, exc_info=True)
    row["seconds"] = round(time.perf_counter() - t0, 3)
    return row


def realism_columns(path: Any, res: Any, options: dict[str, Any],
                    sea: float | None) -> dict[str, Any]:
    """``realism``/``realism_model``/``diagnosis`` of one DEM (empty without a realism model).

    The realism model is evaluated at its own geomorphon parameters and resolution; when
    they match the main model's run (and no override was given) its fractions are reused.
    """
    rmodel = options.get("realism")
    if rmodel is None:
        return {}
    from ptrmgeo.ptrm.api import GEOMORPHON_KEYS, ptrm

    if res.parameters.get("input") == "forms":
        if rmodel.stack:  # needs geomorphons at several settings: a forms raster has one
            return {"realism": float("nan"), "realism_model": rmodel.name}
        same = True
    else:
        same_res = (not options["resample"]
                    or res.parameters.get("target_res") == rmodel.resolution)
        same = (not rmodel.stack and not options["geomorphon"] and same_res
                and all(res.parameters.get(k) == rmodel.geomorphon.get(k)
                        for k in GEOMORPHON_KEYS))
    if rmodel.name == res.model and not options["geomorphon"]:  # the main model itself
        fractions, realism = res.all_fractions(), res.score
    elif same:
        fractions = res.fractions
        realism = float(rmodel.score(fractions))
    else:
        rres = ptrm(path, model=rmodel, resample=options["resample"], sea_level=sea,
                    keep_sea=options.get("keep_sea", False))
        fractions, realism = rres.all_fractions(), rres.score
    out: dict[str, Any] = {"realism": realism, "realism_model": rmodel.name}
    if options.get("diagnose"):
        from ptrmgeo.realism.diagnose import diagnose

        out["diagnosis"] = diagnose(fractions, rmodel).attrs["text"]
    return out


def _cluster_requested(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "scheduler", None) or getattr(args, "cluster", None)
                or getattr(args, "workers", None))


def _rows(pending: list, model: Any, options: dict[str, Any], args: argparse.Namespace):
    """Rows in completion order: in this process, or on a Dask cluster when one is asked for."""
    if not _cluster_requested(args):
        for item in pending:
            yield score_one(item, model, options)
        return
    from distributed import as_completed

    from ptrmgeo.parallel import compute_context

    with compute_context(args) as client:
        if client is None:  # --cluster none: dask threads inside each DEM, DEMs in turn
            for item in pending:
                yield score_one(item, model, options)
            return
        futures = [client.submit(score_one, it, model, options, pure=False, key=f"score-{it.id}")
                   for it in pending]
        for fut in as_completed(futures):
            yield fut.result()
            fut.release()


def handler(args: argparse.Namespace) -> int:
    from ptrmgeo.io.catalog import ResultsTable, items_from_args
    from ptrmgeo.parallel import dry_run

    if (code := dry_run(args)) is not None:
        return code
    model = load_model(args)
    items = items_from_args(args.inputs)
    table = ResultsTable(args.out, _columns())
    done = set() if args.rescore else table.done
    pending = [it for it in items if it.id not in done]
    n, n_skip = len(items), len(items) - len(pending)
    if n_skip:
        log.info("%d of %d already scored ok in %s: skipped", n_skip, n, args.out)
    options = {"resample": not args.no_resample, "target_res": args.target_res,
               "sea_level": args.sea_level, "keep_sea": bool(args.keep_sea),
               "geomorphon": geomorphon_overrides(args),
               "realism": load_realism(args.realism_model, args.diagnose),
               "diagnose": bool(args.diagnose)}
    n_ok = n_err = 0
    with table:  # a Parquet table is written in full on the way out, even when interrupted
        for k, row in enumerate(_rows(pending, model, options, args), start=n_skip + 1):
            table.append(row)
            if row["status"] == "ok":
                n_ok += 1
                log.info("%d/%d %s ptrm=%.4f realism=%s", k, n, row["id"], row["ptrm"],
                         f"{row['realism']:.3f}" if "realism" in row else "-")
            else:
                n_err += 1
                log.warning("%d/%d %s error: %s", k, n, row["id"], row["error"])
    print(f"{n_ok} scored, {n_err} failed, {n_skip} already done -> {args.out}")
    return 0 if n_err == 0 else 1
