"""``ptrmgeo realism train``: rebuild the realism model (seeded) from bundled DEMs + generators."""

from __future__ import annotations

import argparse
import logging
from typing import Any

log = logging.getLogger("ptrmgeo.realism")

#: bundled DEMs kept out of training, scored whole in the report: file -> (sea level, note)
HELD_OUT: dict[str, tuple[float | None, str]] = {
    "srtm30s_luxembourg.tif": (None, "RF, ~930 m cells upsampled to 200 m (out of scale)"),
    "merit30s_rhine_basin.tif": (None, "RF, ~930 m cells upsampled to 200 m (out of scale)"),
    "merc_topobathy_salish_sea.tif": (0.0, "RC, 3.7 km cells upsampled, sea masked at 0 m"),
}


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("realism", help="the project's realism model (train, ...)")
    sub = p.add_subparsers(dest="realism_command", metavar="ACTION")
    t = sub.add_parser(
        "train",
        help="rebuild the realism model from the bundled DEMs and every synthetic generator",
        description=(
            "Cut the bundled real DEMs (at 200 m) and synthetic DEMs of every generator "
            "(seeded) into windows, compare feature sets by nested grouped cross-validation, "
            "fit the logistic model and write it (and optionally a validation report)."
        ),
    )
    t.add_argument("--out", required=True, help="model .json to write")
    t.add_argument("--report", default=None, help="validation report .md (figures beside it)")
    t.add_argument("--seeds", type=int, default=5, help="synthetic DEMs per generator (5)")
    t.add_argument("--synth-size", type=int, default=512, help="synthetic DEM side, cells")
    t.add_argument("--window", type=int, default=128, help="window side in cells (128)")
    t.add_argument("--searches", default="3,10",
                   help="candidate geomorphon search radii, comma-separated (3,10)")
    t.add_argument("--name", default="realism-v1", help="model name")
    t.set_defaults(func=train_handler)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _held_out(model: Any) -> Any:
    import warnings

    import pandas as pd

    from ptrmgeo.errors import PtrmgeoError
    from ptrmgeo.ptrm.api import ptrm
    from ptrmgeo.realism.corpus import BUNDLED_DEMS

    rows = []
    for name, (sea, note) in HELD_OUT.items():
        path = BUNDLED_DEMS / name
        if not path.exists():
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = ptrm(path, model=model, sea_level=sea)
            rows.append({"dem": name, "realism": r.score, "note": note})
        except PtrmgeoError as exc:
            log.warning("%s: %s", name, exc)
    return pd.DataFrame(rows)


def train_handler(args: argparse.Namespace) -> int:
    import time

    from ptrmgeo.errors import ParameterError
    from ptrmgeo.realism.corpus import CorpusSpec
    from ptrmgeo.realism.train import train

    try:
        searches = tuple(int(s) for s in str(args.searches).split(",") if s.strip())
    except ValueError as exc:
        raise ParameterError(f"--searches must be integers like 3,10 ({exc})") from exc
    if args.seeds < 2:
        raise ParameterError("--seeds must be at least 2 (grouped CV holds out one seed)")
    t0 = time.perf_counter()
    spec = CorpusSpec(window=args.window, step=max(1, args.window // 2),
                      synth_step=args.window, min_side=max(16, args.window // 2),
                      synth_size=args.synth_size, seeds=tuple(range(args.seeds)),
                      searches=searches)
    res = train(spec, name=args.name)
    path = res.model.to_json(args.out)
    for k, v in res.candidates.items():
        print(f"{k:<14} nested grouped-CV AUC {v['nested_auc']:.3f}"
              f"{'  (shipped)' if v['shipped'] else ''}")
    if args.report:
        from ptrmgeo.realism.report import write_report

        rep = write_report(res, args.report, extra=_held_out(res.model))
        print(f"report -> {rep}")
    print(f"model {res.model.name} ({res.model.provenance['windows']['real']} real, "
          f"{res.model.provenance['windows']['synthetic']} synthetic windows) -> {path} "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0
