"""``ptrmgeo realism train``: rebuild the realism model (seeded) from real DEMs + fakes."""

from __future__ import annotations

import argparse
import logging
from typing import Any

log = logging.getLogger("ptrmgeo.realism")

def register(subparsers: Any) -> None:
    p = subparsers.add_parser("realism", help="the project's realism model (train, ...)")
    sub = p.add_subparsers(dest="realism_command", metavar="ACTION")
    t = sub.add_parser(
        "train",
        help="rebuild the realism model from the real DEMs of corpus_real.csv and every fake",
        description=(
            "Needs the project's real corpus: cut the 40 real DEMs of "
            "ptrmgeo/realism/corpus_real.csv (read from --data, $PTRMGEO_REAL_DATA or "
            "../shared/data, folders real/ and real2/, sha256-checked; at 200 m, sea masked) "
            "and fakes of every "
            "generator over its parameter ranges (seeded) into windows, compare feature "
            "sets by nested grouped cross-validation, fit the logistic model and write it "
            "(and optionally the validation report). Reruns give identical bytes."
        ),
    )
    t.add_argument("--out", required=True, help="model .json to write")
    t.add_argument("--report", default=None, help="validation report .md (figures beside it)")
    t.add_argument("--data", default=None, metavar="DIR",
                   help="folder holding real/ and real2/ (default $PTRMGEO_REAL_DATA or "
                        "../shared/data from the working directory: run from the repository root)")
    t.add_argument("--cache", default=None, metavar="DIR",
                   help="cache forms per DEM here (development; never changes the result)")
    t.add_argument("--seeds", type=int, default=6, help="fakes per kind (6)")
    t.add_argument("--synth-size", type=int, default=512, help="fake DEM side, cells")
    t.add_argument("--window", type=int, default=128, help="window side in cells (128)")
    t.add_argument("--searches", default="3,10,20",
                   help="geomorphon search radii computed, comma-separated (3,10,20)")
    t.add_argument("--name", default=None,
                   help="model name (default realism-v3, or realism-v2 with --version 2)")
    t.add_argument("--version", type=int, choices=(2, 3), default=3,
                   help="3 (default): the open-set model realism-v3, its fake families and "
                        "terrain features; 2: the recipe of realism-v2")
    t.set_defaults(func=train_handler)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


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
    from ptrmgeo.realism.corpus import check_corpus

    check_corpus(args.data)
    t0 = time.perf_counter()
    from ptrmgeo.geomorphon.firstrun import announce_compile

    announce_compile()
    spec = CorpusSpec(window=args.window, step=max(1, args.window // 2),
                      synth_step=args.window, min_side=max(16, args.window // 2),
                      synth_size=args.synth_size, seeds=tuple(range(args.seeds)),
                      searches=searches, data_root=args.data, cache_dir=args.cache)
    if args.version == 2:
        res = train(spec, name=args.name or "realism-v2")
    else:
        from dataclasses import replace

        from ptrmgeo.realism.train_v3 import V3_KINDS, train_v3

        res = train_v3(replace(spec, kinds=V3_KINDS, terrain=True),
                       name=args.name or "realism-v3")
    path = res.model.to_json(args.out)
    for k, v in res.candidates.items():
        if args.version == 2:
            print(f"{k:<38} held-out AUC {v['auc_all']:.3f} "
                  f"(noise-based {v['auc_noise_based']:.3f}),"
                  f" real DEMs >= 0.5: {v['real_dems_ge_0.5']:.0%}"
                  f"{'  (shipped)' if v['shipped'] else ''}")
        else:
            print(f"{k:<38} held-out (leave-one-family-out) AUC {v['auc_pooled_lofo']:.3f}, "
                  f"highest family mean {v['max_family_mean']:.3f}, "
                  f"real DEMs >= 0.5: {v['real_dems_ge_0.5']:.0%}"
                  f"{'  (shipped)' if v['shipped'] else ''}")
    if args.version == 3:
        sh, form = res.extra["shipped"], res.extra["stacker_forms"]["chosen"]
        print(f"shipped with the {form} stacker: held-out AUC {sh['auc_pooled_lofo']:.3f}, "
              f"highest family mean {sh['max_family_mean']:.3f}, "
              f"real DEMs >= 0.5: {sh['real_dems_ge_0.5']:.0%}")
    if args.report:
        if args.version == 2:
            from ptrmgeo.reports.realism import write_report
        else:
            from ptrmgeo.reports.realism_v3 import write_report_v3 as write_report

        rep = write_report(res, args.report)
        print(f"report -> {rep}")
    print(f"model {res.model.name} ({res.model.provenance['windows']['real']} real, "
          f"{res.model.provenance['windows']['fake']} fake windows) -> {path} "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0
