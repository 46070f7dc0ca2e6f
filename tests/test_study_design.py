"""2AFC design: the paper's pairing rules, participant assignment, seeding, clear errors."""

from __future__ import annotations

import pandas as pd
import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.study.catalog import role_of
from ptrmgeo.study.design import (
    EXPERIMENTS,
    assign_participants,
    check_design,
    design_pairs,
    design_study,
)


def catalog(**sizes: int) -> pd.DataFrame:
    """A catalog with ``sizes[role]`` images per role (R, S, R2S, S2R)."""
    group = {"R": "real", "S": "synthetic", "R2S": "transfer", "S2R": "transfer"}
    cat = {"R": "RF", "S": "SP", "R2S": "R2S", "S2R": "S2R"}
    rows = [
        {"id": f"{role}{i:03d}", "path": f"/dem/{role}{i}.tif", "group": group[role],
         "category": cat[role]}
        for role, n in sizes.items() for i in range(n)
    ]
    df = pd.DataFrame(rows)
    df["role"] = [role_of(g, c) for g, c in zip(df["group"], df["category"], strict=True)]
    return df


def test_roles_from_group_and_category():
    assert role_of("real", "RF") == "R"
    assert role_of("synthetic", "SR") == "S"
    assert role_of("transfer", "R2S") == "R2S"
    assert role_of("S2R", None) == "S2R"
    assert role_of("other", "XX") is None


def test_e1_every_image_k_times_with_distinct_partners():
    cat = catalog(R=30, S=30)
    pairs = design_pairs(cat, k=5, seed=3)
    assert len(pairs) == 150
    uses = pd.concat([pairs["left_id"], pairs["right_id"]]).value_counts()
    assert set(uses.index) == set(cat["id"]) and (uses == 5).all()
    assert (pairs["left_role"] != pairs["right_role"]).all()
    real = pairs["left_id"].where(pairs["left_role"] == "R", pairs["right_id"])
    synth = pairs["right_id"].where(pairs["left_role"] == "R", pairs["left_id"])
    partners = pd.DataFrame({"r": real, "s": synth}).groupby("r")["s"].nunique()
    assert (partners == 5).all()
    left_real = (pairs["left_role"] == "R").mean()
    assert 0.35 < left_real < 0.65  # left/right randomised with p = 0.5
    assert pairs["left_path"].str.startswith("/dem/").all()


def test_assignments_distinct_viewers_and_balanced_loads():
    pairs = design_pairs(catalog(R=20, S=20), k=5, seed=0)
    a = assign_participants(pairs, viewers=5, participants=13, seed=0)
    per_pair = a.groupby("pair_id")["participant"].agg(["count", "nunique"])
    assert len(per_pair) == len(pairs)
    assert (per_pair["count"] == 5).all() and (per_pair["nunique"] == 5).all()
    load = a.groupby("participant").size()
    assert len(load) == 13 and load.max() - load.min() <= 1
    for _, t in a.groupby("participant")["trial"]:
        assert sorted(t) == list(range(1, len(t) + 1))


def test_seeded_and_image_dir():
    cat = catalog(R=10, S=10)
    a = design_study(cat, k=3, viewers=2, seed=7, image_dir="stimuli")
    b = design_study(cat, k=3, viewers=2, seed=7, image_dir="stimuli")
    c = design_study(cat, k=3, viewers=2, seed=8, image_dir="stimuli")
    pd.testing.assert_frame_equal(a.pairs, b.pairs)
    pd.testing.assert_frame_equal(a.assignments, b.assignments)
    assert not a.pairs.equals(c.pairs)
    assert a.pairs["left_path"].str.match(r"stimuli/(R|S)\d+\.png").all()


def test_e2_layout():
    cat = catalog(R=8, S=8, R2S=8, S2R=8)
    d = design_study(cat, experiment="E2", k=3, viewers=3, seed=1)
    assert set(d.pairs["pair_type"]) == {f"{a}-{b}" for a, b in EXPERIMENTS["E2"]}
    assert (d.pairs["pair_type"].value_counts() == 24).all()
    uses = pd.concat([d.pairs["left_id"], d.pairs["right_id"]]).value_counts()
    assert (uses == 9).all()  # each role is in 3 pair types, k = 3 each
    assert check_design(d.pairs, d.assignments, k=3, viewers=3) == []
    # the R-S pairs of E2 are those of E1 with the same seed (reused)
    e1 = design_pairs(cat, experiment="E1", k=3, seed=1)
    key = ["left_id", "right_id"]
    rs = d.pairs[d.pairs["pair_type"] == "R-S"]
    assert set(map(tuple, rs[key].to_numpy())) == set(map(tuple, e1[key].to_numpy()))


def test_check_design_detects_violations():
    d = design_study(catalog(R=6, S=6), k=2, viewers=2, seed=0)
    broken = d.pairs.copy()
    broken.loc[0, "right_id"] = broken.loc[1, "right_id"]
    assert check_design(broken, d.assignments, k=2, viewers=2)
    dup = pd.concat([d.assignments, d.assignments.iloc[[0]]])
    assert any("twice" in p or "exactly" in p for p in check_design(d.pairs, dup, k=2, viewers=2))


def test_errors_say_what_is_possible():
    with pytest.raises(ParameterError, match=r"12 R and 10 S.*keep 10 of each"):
        design_pairs(catalog(R=12, S=10), k=5)
    with pytest.raises(ParameterError, match="--k 4"):
        design_pairs(catalog(R=4, S=4), k=5)
    with pytest.raises(ParameterError, match="R2S"):
        design_pairs(catalog(R=5, S=5), experiment="E2", k=2)
    pairs = design_pairs(catalog(R=5, S=5), k=2)
    with pytest.raises(ParameterError, match="--participants 5"):
        assign_participants(pairs, viewers=5, participants=3)
    with pytest.raises(ParameterError, match="E1, E2"):
        design_pairs(catalog(R=5, S=5), experiment="E3")
