"""``ptrmgeo study design|simulate|score|stats|analyse``: the perceptual study toolkit."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger(__name__)


def _sibling(path: str, suffix: str) -> Path:
    p = Path(path)
    return p.with_name(f"{p.stem}_{suffix}{p.suffix or '.csv'}")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``study`` with its sub-commands."""
    from ptrmgeo.cli._group import command_group

    sub = command_group(subparsers, "study", dest="study_command", metavar="STEP",
                        help="perceptual 2AFC study: design, score, statistics",
                        description="Design a two-alternative forced-choice realism study, "
                        "score its responses and analyse the scores.")

    d = sub.add_parser("design", help="pairs + participant assignments from a catalog",
                       description="Every image of one set paired with k different images of "
                       "the other, each used exactly k times, left/right random, each pair to "
                       "VIEWERS distinct participants.")
    d.add_argument("catalog", help="catalog CSV: id,path,group,category[,score]")
    d.add_argument("--out", required=True, help="pairs CSV to write")
    d.add_argument("--assignments", help="participant->pairs CSV (default OUT_assignments.csv)")
    d.add_argument("--experiment", default="E1", choices=["E1", "E2"],
                   help="E1: real vs synthetic; E2 adds R2S and S2R pair types (default E1)")
    d.add_argument("--k", type=int, default=5, help="partners per image (default 5)")
    d.add_argument("--viewers", type=int, default=5, help="participants per pair (default 5)")
    d.add_argument("--participants", type=int,
                   help="number of participants (default: about 50 judgements each)")
    d.add_argument("--images", help="stimuli folder (from render-catalog): paths become "
                   "IMAGES/<id>.png; default the catalog's image or path column")
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=_design)

    s = sub.add_parser("simulate", help="simulated responses from latent realism values",
                       description="Participants choose by a Bradley-Terry or Thurstone model "
                       "from latent per-image values (category means + noise).")
    s.add_argument("pairs")
    s.add_argument("--assignments", help="default PAIRS_assignments.csv")
    s.add_argument("--catalog", required=True, help="catalog CSV (categories of the images)")
    s.add_argument("--means", help="CSV category,latent (default: the paper's category scores)")
    s.add_argument("--sd", type=float, default=0.05, help="image-to-image sd of latent values")
    s.add_argument("--scale", type=float, default=0.1, help="judgement noise scale")
    s.add_argument("--model", default="bradley-terry", choices=["bradley-terry", "thurstone"])
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="responses CSV to write")
    s.add_argument("--latent-out", help="also write the latent values (id,latent)")
    s.set_defaults(func=_simulate)

    c = sub.add_parser("score", help="responses -> per-image scores (wins and Bradley-Terry)")
    c.add_argument("responses", help="CSV: pair_id, participant, choice (left|right or chosen id)")
    c.add_argument("--pairs", required=True, help="pairs CSV of the design")
    c.add_argument("--assignments", help="if given, responses to unassigned pairs are rejected")
    c.add_argument("--out", required=True, help="image scores CSV to write")
    c.add_argument("--rejects", help="rejected rows CSV (default OUT_rejects.csv)")
    c.add_argument("--bt-method", default="penalised", choices=["penalised", "glm"],
                   help="Bradley-Terry fit: penalised MLE (default) or plain statsmodels GLM")
    c.add_argument("--prior-sd", type=float, default=3.0,
                   help="sd of the Gaussian prior on BT log-strengths (penalised fit)")
    c.set_defaults(func=_score)

    t = sub.add_parser("stats", help="per-category statistics, tests, table and plot")
    t.add_argument("scores", help="image scores CSV (from study score)")
    t.add_argument("--catalog", help="catalog CSV with group/category per id")
    t.add_argument("--column", default="score", help="score column (score, bt_strength, ...)")
    t.add_argument("--out", required=True, help="output folder")
    t.set_defaults(func=_stats)

    a = sub.add_parser("analyse", help="t-SNE and per-class distributions of geomorphon fractions")
    a.add_argument("table", help="table with the 10 class fractions (paper names) + group column")
    a.add_argument("--catalog", help="catalog CSV to take group/category from")
    a.add_argument("--by", default="group", help="colour/grouping column (default group)")
    a.add_argument("--out", required=True, help="output folder")
    a.add_argument("--seed", type=int, default=0)
    a.set_defaults(func=_analyse)


def _design(args: argparse.Namespace) -> int:
    from ptrmgeo.study.catalog import read_catalog
    from ptrmgeo.study.design import design_study

    cat = read_catalog(args.catalog, require=("id",))
    d = design_study(cat, experiment=args.experiment, k=args.k, viewers=args.viewers,
                     participants=args.participants, seed=args.seed, image_dir=args.images)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    assign = Path(args.assignments) if args.assignments else _sibling(args.out, "assignments")
    d.pairs.to_csv(out, index=False)
    d.assignments.to_csv(assign, index=False)
    print(f"{len(d.pairs)} pairs -> {out}; {len(d.assignments)} judgements by "
          f"{d.assignments['participant'].nunique()} participants -> {assign}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    import pandas as pd

    from ptrmgeo.study.catalog import read_catalog
    from ptrmgeo.study.scoring import read_pairs, read_table
    from ptrmgeo.study.simulate import (
        PAPER_CATEGORY_SCORES,
        latent_by_category,
        simulate_responses,
    )

    pairs = read_pairs(args.pairs)
    assign_path = args.assignments or _sibling(args.pairs, "assignments")
    assignments = read_table(assign_path, ("participant", "pair_id"), "assignments")
    cat = read_catalog(args.catalog)
    means = dict(PAPER_CATEGORY_SCORES)
    if args.means:
        m = read_table(args.means, ("category", "latent"), "latent means")
        means = dict(zip(m["category"], m["latent"].astype(float), strict=True))
    latent = latent_by_category(cat, means, sd=args.sd, seed=args.seed)
    resp = simulate_responses(pairs, assignments, latent, model=args.model, scale=args.scale,
                              seed=args.seed)
    resp.to_csv(args.out, index=False)
    if args.latent_out:
        pd.DataFrame({"id": latent.index, "latent": latent.to_numpy()}).to_csv(
            args.latent_out, index=False)
    print(f"{len(resp)} simulated responses -> {args.out}")
    return 0


def _score(args: argparse.Namespace) -> int:
    from ptrmgeo.study.scoring import read_pairs, read_responses, read_table, score_responses

    pairs = read_pairs(args.pairs)
    responses = read_responses(args.responses)
    assignments = (read_table(args.assignments, ("participant", "pair_id"), "assignments")
                   if args.assignments else None)
    scores, rejects = score_responses(responses, pairs, assignments=assignments,
                                      method=args.bt_method, prior_sd=args.prior_sd)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rej_path = Path(args.rejects) if args.rejects else _sibling(args.out, "rejects")
    scores.to_csv(out, index=False)
    rejects.to_csv(rej_path, index=False)
    print(f"{len(scores)} image scores -> {out}; {len(responses) - len(rejects)} responses used, "
          f"{len(rejects)} rejected -> {rej_path}")
    return 0


def _stats(args: argparse.Namespace) -> int:
    import pandas as pd

    from ptrmgeo.errors import in_file
    from ptrmgeo.study.catalog import read_catalog
    from ptrmgeo.study.stats import study_stats

    if not Path(args.scores).is_file():
        raise in_file(args.scores, "scores file not found")
    scores = pd.read_csv(args.scores, dtype={"id": str})
    cat = read_catalog(args.catalog, require=("id",)) if args.catalog else None
    res = study_stats(scores, cat, args.out, column=args.column)
    order = " < ".join(res["summary"]["category"])
    an = res["anova"]
    print(f"order by mean {args.column}: {order}")
    print(f"ANOVA F = {an['F']:.2f}, p = {an['p']:.3g}; tables and boxplot in {args.out}")
    return 0


def _analyse(args: argparse.Namespace) -> int:
    import pandas as pd

    from ptrmgeo.errors import in_file
    from ptrmgeo.study.analysis import class_distribution_plot, tsne_plot
    from ptrmgeo.study.catalog import read_catalog
    from ptrmgeo.study.stats import attach_catalog

    if not Path(args.table).is_file():
        raise in_file(args.table, "table not found")
    table = pd.read_csv(args.table, dtype={"id": str})
    if args.catalog:
        table = attach_catalog(table, read_catalog(args.catalog, require=("id",)))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    emb = tsne_plot(table, out / "tsne.png", by=args.by, seed=args.seed)
    emb.to_csv(out / "tsne.csv", index=False)
    class_distribution_plot(table, out / "class_distributions.png", by=args.by)
    print(f"t-SNE and class distributions in {out}")
    return 0
