"""``ptrmgeo fit``: refit a PTRM model (OLS) on a scores table with a perception column."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "fit",
        help="refit PTRM (OLS of a perception score on normalized geomorphon coverage)",
        description=(
            "statsmodels OLS of TARGET on the normalized class coverage in a scores table "
            "(from 'ptrmgeo score'): coefficients with CIs, R2, adj. R2, F, p, standard error, "
            "VIFs, condition number, k random 80/20 splits. Fractions sum to 1, so one class "
            "is dropped by default (drop:slope) - the others are relative to it."
        ),
    )
    p.add_argument("scores", metavar="SCORES", help="scores table (.csv or .parquet)")
    p.add_argument("--target", required=True, help="column with the perception score")
    p.add_argument("--out", required=True, help="model .json (usable by score and map)")
    p.add_argument("--report", default=None, help="Markdown report (PNG figures next to it)")
    p.add_argument("--splits", type=int, default=5, help="random 80/20 splits (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the splits (default 0)")
    p.add_argument("--collinearity", default="drop:slope",
                   help="drop:<class> (default drop:slope), logratio[:<class>] or ridge[:<alpha>]")
    p.add_argument("--normalization", default="minmax-data",
                   choices=("minmax-data", "reference", "fraction"),
                   help="min-max over the training rows (default), the packaged reference, "
                        "or raw fractions")
    p.add_argument("--save", choices=("full", "cv-mean"), default="full",
                   help="save the fit on all rows (default) or the mean of the split fits")
    p.add_argument("--name", default=None, help="model name (default: OUT's stem)")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.errors import InputError
    from ptrmgeo.io.catalog import read_results
    from ptrmgeo.ptrm.fit import fit_ptrm, model_summary
    from ptrmgeo.reports.fit import write_report

    table = read_results(args.scores)
    out = Path(args.out)
    result = fit_ptrm(
        table, args.target, normalization=args.normalization, collinearity=args.collinearity,
        splits=args.splits, seed=args.seed, name=args.name or out.stem, source=str(args.scores),
    )
    model = result.model
    if args.save == "cv-mean":
        if result.cv_model is None:
            raise InputError(f"{args.scores}: too few rows for cross-validation; use --save full")
        model = result.cv_model
    model.to_json(out)
    s = result.stats
    for note in result.notes:
        print(f"note: {note}")
    print(model_summary(model))
    print(f"n={int(s['n'])} R2={s['r2']:.4f} adj.R2={s['adj_r2']:.4f} F={s['f']:.3f} "
          f"p={s['f_pvalue']:.3g} SE={s['se']:.4f} cond={s['condition_number']:.3g}")
    if len(result.cv):
        print(f"CV ({len(result.cv)} splits): held-out R2 {result.cv['r2_test'].mean():.4f}, "
              f"RMSE {result.cv['rmse_test'].mean():.4f}")
    print(f"model -> {out}")
    if args.report:
        files = write_report(result, args.report, target=args.target)
        print("report -> " + ", ".join(str(f) for f in files))
    return 0
