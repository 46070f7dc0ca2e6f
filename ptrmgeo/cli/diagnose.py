"""``ptrmgeo diagnose``: where a DEM's landform distribution falls among real terrain."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "diagnose",
        help="what makes a DEM look fake: its classes against the real reference",
        description=(
            "Resample the DEM to the realism model's scale, compute geomorphons at its "
            "parameters and compare every class's coverage with the real training windows "
            "of the model: percentile, z-score of log coverage, direction to move, and the "
            "class's push on the realism score. IN may also be a uint8 forms raster."
        ),
    )
    p.add_argument("input", metavar="DEM", help="DEM (any format open_dem reads) or forms .tif")
    from ptrmgeo.ptrm.defaults import DEFAULT_MODEL

    p.add_argument("--model", default=DEFAULT_MODEL,
                   help=f"realism model: {DEFAULT_MODEL} (default), realism-v1 or a model "
                        ".json with a real reference")
    p.add_argument("--out", default=None, metavar="FIG.png", help="write a figure")
    p.add_argument("--table", default=None, metavar="TABLE.csv", help="write the per-class table")
    p.add_argument("--sea-level", type=float, default=None,
                   help="sea is the large edge region at or below Z (default: a flat region "
                        "at exactly 0 m touching the edge)")
    p.add_argument("--keep-sea", action="store_true", help="mask no sea")
    p.add_argument("--no-resample", action="store_true", help="keep the DEM's own resolution")
    p.add_argument("--lo", type=float, default=5.0, help="'too little' below this percentile")
    p.add_argument("--hi", type=float, default=95.0, help="'too much' above this percentile")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.errors import ParameterError
    from ptrmgeo.ptrm.api import ptrm
    from ptrmgeo.ptrm.model import PTRMModel
    from ptrmgeo.realism.diagnose import diagnose, plot_diagnosis

    if not 0.0 <= args.lo < args.hi <= 100.0:
        raise ParameterError(f"need 0 <= --lo < --hi <= 100, got {args.lo} and {args.hi}")
    model = PTRMModel.load(args.model)
    from ptrmgeo.geomorphon.firstrun import announce_compile

    announce_compile()
    res = ptrm(args.input, model=model, resample=not args.no_resample, sea_level=args.sea_level,
               keep_sea=args.keep_sea)
    df = diagnose(res.model_inputs(), model, lo=args.lo, hi=args.hi)
    print(f"{args.input}: realism {res.score:.3f} ({model.name}, {res.parameters['n_valid']} "
          f"valid cells)")
    width = max(9, *(len(s) for s in df["setting"]))
    print(f"{'class':<11} {'setting':<{width}} {'value':>8} {'real p05':>8} {'median':>8} "
          f"{'real p95':>8} {'pctile':>6} {'z':>6} {'push':>6}  verdict")
    print(f"(value: the share of the cells; on clumping rows ln((share of same-class pairs + "
          f"eps) / (share of cells + eps)), eps {model.normalization.eps:g})")
    for _, r in df.iterrows():
        print(f"{r['class']:<11} {r.setting:<{width}} {r.value:8.4f} {r.real_p05:8.4f} "
              f"{r.real_median:8.4f} {r.real_p95:8.4f} {r.percentile:6.1f} {r.z:6.2f} "
              f"{r.logit_push:6.2f}  {r.verdict}")
    print(df.attrs["text"])
    for note in res.notes:
        print(f"note: {note}")
    if args.table:
        Path(args.table).parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.table)
    if args.out:
        path = plot_diagnosis(df, model, args.out, title=f"{Path(str(args.input)).name}: "
                              f"realism {res.score:.2f}\n{df.attrs['text']}")
        print(f"figure -> {path}")
    return 0
