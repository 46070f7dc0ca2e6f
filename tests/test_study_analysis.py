"""Analysis plots: t-SNE separates distinct fraction distributions; per-class violins."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.study.analysis import (
    class_distribution_plot,
    fraction_columns,
    tsne_embedding,
    tsne_plot,
)


def table(n: int = 25, prefix: str = "frac_") -> pd.DataFrame:
    """Real: wide scatter of fractions; synthetic: tight cluster with much more slope."""
    rng = np.random.default_rng(4)
    real = rng.dirichlet(np.full(10, 2.0), n)
    alpha = np.full(10, 40.0)
    alpha[PAPER_ORDER.index("slope")] = 400.0
    synth = rng.dirichlet(alpha, n)
    df = pd.DataFrame(np.vstack([real, synth]), columns=[prefix + c for c in PAPER_ORDER])
    df.insert(0, "id", [f"r{i}" for i in range(n)] + [f"s{i}" for i in range(n)])
    df["group"] = ["real"] * n + ["synthetic"] * n
    df["category"] = ["RF"] * n + ["SP"] * n
    return df


def test_fraction_columns_accept_paper_grass_and_prefixed_names():
    assert list(fraction_columns(table(prefix=""))) == list(PAPER_ORDER)
    cols = fraction_columns(table(prefix="frac_"))
    assert cols["summit"] == "frac_summit"
    grass = table(prefix="").rename(columns={"summit": "peak", "depression": "pit"})
    assert fraction_columns(grass)["depression"] == "pit"
    with pytest.raises(ParameterError, match="summit"):
        fraction_columns(table().drop(columns=["frac_summit"]))


def test_tsne_is_seeded_and_separates_groups():
    df = table()
    a = tsne_embedding(df, seed=0, max_iter=300)
    b = tsne_embedding(df, seed=0, max_iter=300)
    np.testing.assert_array_equal(a[["tsne_x", "tsne_y"]], b[["tsne_x", "tsne_y"]])
    xy = a[["tsne_x", "tsne_y"]].to_numpy()
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nearest = d.argmin(axis=1)
    same = (a["group"].to_numpy()[nearest] == a["group"].to_numpy()).mean()
    assert same > 0.9  # nearest neighbour in the embedding is almost always of the same group


def test_plots_are_written(tmp_path):
    df = table()
    emb = tsne_plot(df, tmp_path / "tsne.png", max_iter=250)
    assert len(emb) == len(df)
    class_distribution_plot(df, tmp_path / "classes.png", by="category")
    for name in ("tsne.png", "classes.png"):
        w, h = Image.open(tmp_path / name).size
        assert w > 300 and h > 300
    with pytest.raises(ParameterError, match="grouping column"):
        tsne_plot(df, tmp_path / "x.png", by="nope")
    with pytest.raises(ParameterError, match="at least 5"):
        tsne_embedding(df.head(3))


def test_parameter_column_flat_is_not_the_flat_class(tmp_path):
    """A scores table has the parameter ``flat`` (1.0) beside ``frac_flat``: use the class."""
    df = table()
    df["flat"] = 1.0  # the flat threshold in degrees, as ptrmgeo score writes it
    df["search"], df["skip"], df["dist"] = 3, 0, 0.0
    for name in PAPER_ORDER:  # normalized features are not fractions either
        df["G_" + name] = 0.5
    cols = fraction_columns(df)
    assert cols == {n: f"frac_{n}" for n in PAPER_ORDER}
    from ptrmgeo.study.analysis import fractions

    f = fractions(df)
    np.testing.assert_array_equal(f["flat"].to_numpy(), df["frac_flat"].to_numpy())
    assert f["flat"].max() < 0.9  # not the parameter's 1.0
    np.testing.assert_allclose(f.sum(axis=1), 1.0)


def test_bare_class_names_beside_parameters_are_refused():
    df = table(prefix="")
    df["search"] = 3
    with pytest.raises(ParameterError, match="ambiguous"):
        fraction_columns(df)
    both = table(prefix="").assign(pit=0.1)
    with pytest.raises(ParameterError, match="'depression' and 'pit'"):
        fraction_columns(both)


def test_tsne_by_category_keeps_one_category_column():
    emb = tsne_embedding(table(n=6), by="category", max_iter=250)
    assert list(emb.columns) == ["id", "category", "tsne_x", "tsne_y"]
