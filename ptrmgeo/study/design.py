"""Two-alternative forced-choice study design (paper §7): pairs and participant assignments.

Rules, per pair type A-B of the experiment:

- every image of A is paired with ``k`` *different* images of B;
- every image of A and of B is used exactly ``k`` times in that pair type (so |A| = |B|);
- the left/right position is randomised with p = 0.5;
- each pair is shown to ``viewers`` distinct participants, no participant sees a pair twice,
  and the participants' loads differ by at most one pair.

The pairing of a pair type is a random ``k``-regular bipartite graph: it starts as a
circulant (A image i meets B image (i + s) mod n for ``k`` distinct random shifts s) over
random permutations of both sets, then is shuffled by degree-preserving edge switches
((a1, b1), (a2, b2) -> (a1, b2), (a2, b1) when neither new edge exists), so partners are
not structured; everything is driven by one seeded ``numpy`` generator.
E2 builds its R-S pair type first, so with the same seed its R-S pairs are exactly
the E1 pairs (reused, as in the paper).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ptrmgeo.errors import ParameterError
from ptrmgeo.study.catalog import role_of

log = logging.getLogger(__name__)

#: pair types (role of the first set, role of the second) per experiment
EXPERIMENTS: dict[str, tuple[tuple[str, str], ...]] = {
    "E1": (("R", "S"),),
    "E2": (("R", "S"), ("R2S", "R"), ("S2R", "R"), ("R2S", "S"), ("S2R", "S"), ("S2R", "R2S")),
}

PAIR_COLUMNS: tuple[str, ...] = (
    "pair_id", "left_id", "left_path", "right_id", "right_path", "pair_type",
    "left_role", "right_role", "left_category", "right_category",
)
ASSIGNMENT_COLUMNS: tuple[str, ...] = ("participant", "trial", "pair_id")


@dataclass(frozen=True)
class Design:
    """A study design: the pairs table and the participant -> pairs table."""

    pairs: pd.DataFrame
    assignments: pd.DataFrame


def _image_paths(catalog: pd.DataFrame, image_dir: str | None, image_ext: str) -> pd.Series:
    if image_dir is not None:
        return pd.Series([f"{image_dir.rstrip('/')}/{i}{image_ext}" for i in catalog["id"]],
                         index=catalog.index)
    if "image" in catalog.columns:
        return catalog["image"].astype(str)
    if "path" not in catalog.columns:
        raise ParameterError("the catalog needs an image or path column (or give an image folder)")
    return catalog["path"].astype(str)


def _regular_bipartite(n: int, k: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Edges (a, b) of a random k-regular bipartite graph on n + n nodes (no repeated edge)."""
    pa, pb = rng.permutation(n), rng.permutation(n)
    shifts = rng.choice(n, size=k, replace=False)
    edges = [(int(pa[i]), int(pb[(i + s) % n])) for s in shifts for i in range(n)]
    present = set(edges)
    m = len(edges)
    if m < 2 or k == n:  # complete bipartite graph: nothing to switch
        return edges
    picks = rng.integers(0, m, size=(10 * m, 2))
    for e1, e2 in picks:
        (a1, b1), (a2, b2) = edges[e1], edges[e2]
        if a1 == a2 or b1 == b2 or (a1, b2) in present or (a2, b1) in present:
            continue
        present.difference_update(((a1, b1), (a2, b2)))
        present.update(((a1, b2), (a2, b1)))
        edges[e1], edges[e2] = (a1, b2), (a2, b1)
    return edges


def design_pairs(
    catalog: pd.DataFrame,
    *,
    experiment: str = "E1",
    k: int = 5,
    seed: int = 0,
    image_dir: str | None = None,
    image_ext: str = ".png",
) -> pd.DataFrame:
    """The pairs of an experiment over a catalog (columns id, role, category, path/image).

    ``image_dir`` names the stimuli folder (paths become ``image_dir/<id><image_ext>``);
    otherwise a catalog column ``image`` or the DEM ``path`` is used.  Raises
    ParameterError when the rules cannot be met, saying what would be possible.
    """
    exp = experiment.upper()
    if exp not in EXPERIMENTS:
        raise ParameterError(f"experiment {experiment!r}: choose one of {', '.join(EXPERIMENTS)}")
    if k < 1:
        raise ParameterError(f"k={k}: each image needs at least one partner")
    rng = np.random.default_rng(seed)
    if "role" not in catalog.columns:  # a DataFrame not read by read_catalog
        catalog = catalog.assign(**{c: None for c in ("group", "category")
                                    if c not in catalog.columns})
        catalog["role"] = [role_of(g, c) for g, c in zip(catalog["group"], catalog["category"],
                                                         strict=True)]
    paths = _image_paths(catalog, image_dir, image_ext)
    needed = {r for t in EXPERIMENTS[exp] for r in t}
    by_role = {r: catalog.index[catalog["role"] == r].to_numpy() for r in needed}
    unknown = catalog["id"][catalog["role"].isna()].tolist()
    if unknown:
        log.warning("%d catalog image(s) have no study role (group real/synthetic or category "
                    "R2S/S2R) and are left out: %s", len(unknown), ", ".join(unknown[:5]))
    unused = catalog["id"][catalog["role"].notna() & ~catalog["role"].isin(list(needed))]
    if len(unused):
        log.info("%s uses roles %s; %d image(s) of other roles left out",
                 exp, "/".join(sorted(needed)), len(unused))
    rows = []
    for a_role, b_role in EXPERIMENTS[exp]:
        a_idx, b_idx = by_role[a_role], by_role[b_role]
        na, nb = len(a_idx), len(b_idx)
        ptype = f"{a_role}-{b_role}"
        if na == 0 or nb == 0:
            have = ", ".join(f"{r}: {len(v)}" for r, v in sorted(by_role.items()))
            raise ParameterError(f"experiment {exp}, pair type {ptype}: needs images of both roles "
                                 f"({have}); roles come from the catalog's group (real/"
                                 "synthetic) or category (R2S/S2R)")
        if na != nb:
            m = min(na, nb)
            raise ParameterError(
                f"pair type {ptype}: using every image exactly k={k} times, each with k different "
                f"partners, needs as many {a_role} as {b_role} images, but the catalog has "
                f"{na} {a_role} and {nb} {b_role}. Possible: keep {m} of each (drop "
                f"{abs(na - nb)} {a_role if na > nb else b_role} image(s)); any k from 1 to {m} "
                "then works")
        if k > na:
            raise ParameterError(
                f"pair type {ptype}: k={k} different partners per image needs at least {k} "
                f"images per role; there are {na} (use --k {na} or less)")
        for a, b in _regular_bipartite(na, k, rng):
            ia, ib = a_idx[a], b_idx[b]
            if rng.random() < 0.5:
                ia, ib = ib, ia
            rows.append((ptype, ia, ib))
    order = rng.permutation(len(rows))
    width = max(5, len(str(len(rows))))
    out = []
    for n, j in enumerate(order, 1):
        ptype, il, ir = rows[j]
        out.append({
            "pair_id": f"{exp}-{n:0{width}d}",
            "left_id": catalog.at[il, "id"], "left_path": paths[il],
            "right_id": catalog.at[ir, "id"], "right_path": paths[ir],
            "pair_type": ptype,
            "left_role": catalog.at[il, "role"], "right_role": catalog.at[ir, "role"],
            "left_category": catalog.at[il, "category"],
            "right_category": catalog.at[ir, "category"],
        })
    return pd.DataFrame(out, columns=list(PAIR_COLUMNS))


def default_participants(n_pairs: int, viewers: int, per_participant: int = 50) -> int:
    """Participants needed for about ``per_participant`` judgements each (at least ``viewers``)."""
    return max(viewers, math.ceil(n_pairs * viewers / per_participant))


def assign_participants(
    pairs: pd.DataFrame, *, viewers: int = 5, participants: int | None = None, seed: int = 0
) -> pd.DataFrame:
    """participant -> pairs: each pair to ``viewers`` distinct participants, loads balanced.

    Columns participant (``P001``...), trial (1-based presentation order, shuffled per
    participant) and pair_id.
    """
    n_pairs = len(pairs)
    if viewers < 1:
        raise ParameterError(f"viewers={viewers}: each pair needs at least one viewer")
    n_part = default_participants(n_pairs, viewers) if participants is None else participants
    if n_part < viewers:
        raise ParameterError(f"{n_part} participant(s) cannot give each pair {viewers} distinct "
                             f"viewers: use --participants {viewers} or more")
    rng = np.random.default_rng([seed, 1])
    order = rng.permutation(n_pairs)
    who = rng.permutation(n_part)
    width = max(3, len(str(n_part)))
    views: list[list[str]] = [[] for _ in range(n_part)]
    ids = pairs["pair_id"].to_numpy()
    t = 0
    for j in order:
        for _ in range(viewers):  # consecutive views -> distinct participants since viewers <= N
            views[who[t % n_part]].append(ids[j])
            t += 1
    rows = []
    for p in range(n_part):
        seq = views[p]
        for trial, idx in enumerate(rng.permutation(len(seq)), 1):
            rows.append((f"P{p + 1:0{width}d}", trial, seq[idx]))
    return pd.DataFrame(rows, columns=list(ASSIGNMENT_COLUMNS))


def design_study(
    catalog: pd.DataFrame,
    *,
    experiment: str = "E1",
    k: int = 5,
    viewers: int = 5,
    participants: int | None = None,
    seed: int = 0,
    image_dir: str | None = None,
) -> Design:
    """Pairs and assignments of a study, checked against the rules before returning.

    Parameters
    ----------
    catalog : pandas.DataFrame
        One row per image: ``id``, ``group`` and/or ``category`` (which decide the study
        role R, S, R2S or S2R, see :func:`ptrmgeo.study.catalog.role_of`) and ``path`` or
        ``image`` unless ``image_dir`` is given; :func:`~ptrmgeo.study.catalog.read_catalog`
        reads one from CSV.
    experiment : {"E1", "E2"}
        E1: real vs synthetic; E2 adds the R2S and S2R pair types.
    k : int
        Partners per image; every image is used exactly ``k`` times per pair type.
    viewers : int
        Distinct participants per pair.
    participants : int, optional
        Number of participants (default: about 50 judgements each).
    seed : int
        Seed of the pairing, the left/right order and the assignments.
    image_dir : str, optional
        Stimuli folder: image paths become ``image_dir/<id>.png``.

    Returns
    -------
    Design
        ``pairs`` (pair_id, left/right id, path, role, category, pair_type) and
        ``assignments`` (participant, pair_id).

    Raises
    ------
    ParameterError
        When the rules cannot be met (e.g. unequal numbers of real and synthetic images),
        saying what would be possible.

    Examples
    --------
    >>> import pandas as pd
    >>> catalog = pd.DataFrame({"id": ["r1", "r2", "r3", "s1", "s2", "s3"],
    ...                         "group": ["real"] * 3 + ["synthetic"] * 3})
    >>> d = design_study(catalog, k=2, viewers=3, image_dir="stimuli")
    >>> len(d.pairs), set(d.pairs["pair_type"]), len(d.assignments)
    (6, {'R-S'}, 18)
    >>> pd.concat([d.pairs["left_id"], d.pairs["right_id"]]).value_counts().unique()
    array([2])
    """
    pairs = design_pairs(catalog, experiment=experiment, k=k, seed=seed, image_dir=image_dir)
    assignments = assign_participants(pairs, viewers=viewers, participants=participants, seed=seed)
    problems = check_design(pairs, assignments, k=k, viewers=viewers)
    if problems:  # a bug, not a user error: the constructions above guarantee the rules
        raise AssertionError("design violates its rules: " + "; ".join(problems))
    log.info("%s: %d pairs, %d judgements by %d participants", experiment, len(pairs),
             len(assignments), assignments["participant"].nunique())
    return Design(pairs, assignments)


def check_design(pairs: pd.DataFrame, assignments: pd.DataFrame, *, k: int, viewers: int
                 ) -> list[str]:
    """Every broken rule of a design, in words (empty list = valid)."""
    problems: list[str] = []
    for ptype, grp in pairs.groupby("pair_type"):
        a_role = str(ptype).split("-")[0]
        uses = pd.concat([grp["left_id"], grp["right_id"]]).value_counts()
        bad = uses[uses != k]
        if len(bad):
            problems.append(f"{ptype}: {len(bad)} image(s) used != {k} times")
        a_ids = np.where(grp["left_role"] == a_role, grp["left_id"], grp["right_id"])
        b_ids = np.where(grp["left_role"] == a_role, grp["right_id"], grp["left_id"])
        if pd.DataFrame({"a": a_ids, "b": b_ids}).duplicated().any():
            problems.append(f"{ptype}: an image meets the same partner twice")
    if pairs["pair_id"].duplicated().any():
        problems.append("duplicate pair_id")
    per_pair = assignments.groupby("pair_id")["participant"].agg(["count", "nunique"])
    if len(per_pair) != len(pairs) or (per_pair["count"] != viewers).any():
        problems.append(f"not every pair is shown to exactly {viewers} participants")
    if (per_pair["nunique"] != per_pair["count"]).any():
        problems.append("a participant sees the same pair twice")
    return problems
