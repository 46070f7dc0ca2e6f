"""The study CLI end to end, in-process: design -> simulate -> score -> stats -> analyse."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ptrmgeo.cli import main
from ptrmgeo.forms import PAPER_ORDER


@pytest.fixture
def catalog(tmp_path):
    rows = []
    for cat, group, n in [("RF", "real", 12), ("RG", "real", 12), ("SP", "synthetic", 12),
                          ("SR", "synthetic", 12)]:
        rows += [{"id": f"{cat}{i}", "path": f"dems/{cat}{i}.tif", "group": group,
                  "category": cat, "score": ""} for i in range(n)]
    path = tmp_path / "catalog.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def test_pipeline(tmp_path, catalog, capsys):
    pairs, resp, scores = tmp_path / "pairs.csv", tmp_path / "resp.csv", tmp_path / "scores.csv"
    assert main(["study", "design", str(catalog), "--out", str(pairs), "--k", "5",
                 "--viewers", "5", "--participants", "12", "--seed", "3",
                 "--images", "stimuli"]) == 0
    p = pd.read_csv(pairs)
    assert len(p) == 24 * 5
    assert set(p.columns) >= {"pair_id", "left_id", "left_path", "right_id", "right_path",
                              "pair_type"}
    assign = pd.read_csv(tmp_path / "pairs_assignments.csv")
    assert assign["participant"].nunique() == 12 and len(assign) == 600
    assert main(["study", "simulate", str(pairs), "--catalog", str(catalog), "--out", str(resp),
                 "--latent-out", str(tmp_path / "latent.csv"), "--seed", "1"]) == 0
    r = pd.read_csv(resp)
    assert len(r) == 600 and set(r["choice"]) == {"left", "right"}
    # corrupt a few rows: unknown pair, bad choice, duplicate
    bad = pd.DataFrame({"pair_id": ["nope", p["pair_id"][0], r["pair_id"][0]],
                        "participant": ["P01", "P01", r["participant"][0]],
                        "choice": ["left", "maybe", "right"]})
    pd.concat([r, bad]).to_csv(resp, index=False)
    assert main(["study", "score", str(resp), "--pairs", str(pairs), "--out", str(scores),
                 "--assignments", str(tmp_path / "pairs_assignments.csv")]) == 0
    s = pd.read_csv(scores)
    assert len(s) == 48 and s["score"].max() == 1.0
    rej = pd.read_csv(tmp_path / "scores_rejects.csv")
    assert len(rej) == 3 and "600 responses used, 3 rejected" in capsys.readouterr().out
    out = tmp_path / "stats"
    assert main(["study", "stats", str(scores), "--catalog", str(catalog), "--out", str(out)]) == 0
    summary = pd.read_csv(out / "category_stats.csv")
    # paper latent scores: SR 0.02 < SP 0.35 < RG 0.61 < RF 0.78
    assert list(summary["category"]) == ["SR", "SP", "RG", "RF"]
    assert (out / "boxplot.png").exists() and (out / "report.md").exists()


def test_analyse_cli(tmp_path, catalog):
    cat = pd.read_csv(catalog)
    rng = np.random.default_rng(0)
    frac = rng.dirichlet(np.ones(10), len(cat))
    table = pd.DataFrame(frac, columns=[f"frac_{c}" for c in PAPER_ORDER])
    table.insert(0, "id", cat["id"])
    path = tmp_path / "ptrm_scores.csv"
    table.to_csv(path, index=False)
    out = tmp_path / "analysis"
    assert main(["study", "analyse", str(path), "--catalog", str(catalog), "--out", str(out)]) == 0
    assert (out / "tsne.png").exists() and (out / "class_distributions.png").exists()
    assert len(pd.read_csv(out / "tsne.csv")) == len(cat)


def test_errors_are_one_line(tmp_path, catalog, capsys):
    df = pd.read_csv(catalog)
    uneven = tmp_path / "uneven.csv"
    df.iloc[:-2].to_csv(uneven, index=False)
    assert main(["study", "design", str(uneven), "--out", str(tmp_path / "p.csv")]) == 2
    err = capsys.readouterr().err
    assert "24 R and 22 S" in err and "keep 22 of each" in err and "Traceback" not in err
    assert main(["study", "score", str(tmp_path / "none.csv"), "--pairs", str(catalog),
                 "--out", str(tmp_path / "s.csv")]) == 2
    assert "pairs file lacks column(s) pair_id" in capsys.readouterr().err
    assert main(["study", "stats", str(tmp_path / "none.csv"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
    nocols = tmp_path / "nocols.csv"
    pd.DataFrame({"a": [1]}).to_csv(nocols, index=False)
    assert main(["study", "design", str(nocols), "--out", str(tmp_path / "p.csv")]) == 2
    assert "missing column" in capsys.readouterr().err


def test_design_from_a_stimuli_index(tmp_path, catalog):
    """render-catalog's stimuli.csv (id, image, group, category; no path) can be designed on."""
    cat = pd.read_csv(catalog)
    index = tmp_path / "stimuli.csv"
    cat.drop(columns=["path"]).assign(image=[f"{i}.png" for i in cat["id"]]).to_csv(
        index, index=False)
    pairs = tmp_path / "pairs.csv"
    assert main(["study", "design", str(index), "--out", str(pairs), "--k", "3"]) == 0
    p = pd.read_csv(pairs)
    assert p["left_path"].str.fullmatch(r"(RF|RG|SP|SR)\d+\.png").all()
