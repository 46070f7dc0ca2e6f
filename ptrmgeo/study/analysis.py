"""Analysis plots of geomorphon class fractions per DEM (paper's t-SNE and per-class figures).

Input: a table with one row per DEM, the 10 class fractions in columns named by paper
name (``depression``, ``summit``, ``flat``, ...; GRASS names and ``frac_``/``g_``
prefixes are accepted too) and a grouping column (``group`` by default), as written by
``ptrmgeo score``.  Class facts and order come from :mod:`ptrmgeo.forms`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import BY_NAME, PAPER_ORDER

log = logging.getLogger(__name__)

_PREFIXES = ("", "frac_", "fraction_", "g_", "p_", "share_")


def fraction_columns(table: pd.DataFrame) -> dict[str, str]:
    """paper name -> the table's column holding that class fraction, in paper order."""
    lower = {str(c).lower(): c for c in table.columns}
    found, missing = {}, []
    for paper in PAPER_ORDER:
        names = {paper, BY_NAME[paper].name}
        col = next((lower[p + n] for n in names for p in _PREFIXES if p + n in lower), None)
        if col is None:
            missing.append(paper)
        else:
            found[paper] = col
    if missing:
        raise ParameterError(f"table lacks class fraction column(s) {', '.join(missing)}; "
                             f"expected the paper names {', '.join(PAPER_ORDER)}")
    return found


def fractions(table: pd.DataFrame) -> pd.DataFrame:
    """The 10 fractions (columns = paper names, paper order) as floats; rows with NaN dropped."""
    cols = fraction_columns(table)
    f = table[list(cols.values())].astype(float)
    f.columns = list(cols)
    return f.dropna()


def tsne_embedding(table: pd.DataFrame, *, by: str = "group", seed: int = 0,
                   perplexity: float | None = None, max_iter: int = 1000) -> pd.DataFrame:
    """2-D t-SNE (scikit-learn, seeded, PCA init) of the fraction vectors.

    Returns id (if present), ``by`` and tsne_x, tsne_y for each complete row.
    """
    from sklearn.manifold import TSNE

    f = fractions(table)
    n = len(f)
    if n < 5:
        raise ParameterError(f"t-SNE needs at least 5 DEMs with all 10 fractions; have {n}")
    perp = perplexity if perplexity is not None else float(min(30.0, (n - 1) / 3))
    emb = TSNE(n_components=2, perplexity=perp, random_state=seed, init="pca",
               learning_rate="auto", max_iter=max(250, max_iter)).fit_transform(f.to_numpy())
    out = table.loc[f.index, [c for c in ("id", by, "category") if c in table.columns]].copy()
    out["tsne_x"], out["tsne_y"] = emb[:, 0], emb[:, 1]
    return out.reset_index(drop=True)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def tsne_plot(table: pd.DataFrame, path: str | Path, *, by: str = "group", seed: int = 0,
              max_iter: int = 1000) -> pd.DataFrame:
    """Scatter of the t-SNE embedding coloured by ``by``; saved as PNG; returns the embedding."""
    if by not in table.columns:
        raise ParameterError(f"grouping column {by!r} not in the table")
    emb = tsne_embedding(table, by=by, seed=seed, max_iter=max_iter)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5), dpi=120)
    for i, (g, grp) in enumerate(emb.groupby(by)):
        ax.scatter(grp["tsne_x"], grp["tsne_y"], s=18, label=str(g), color=f"C{i}", alpha=0.8)
    ax.set_title("t-SNE of geomorphon class fractions")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(title=by, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return emb


def class_distribution_plot(table: pd.DataFrame, path: str | Path, *, by: str = "group") -> Path:
    """Per class (paper order) a violin per group, with the median marked; saved as PNG."""
    if by not in table.columns:
        raise ParameterError(f"grouping column {by!r} not in the table")
    f = fractions(table)
    groups = table.loc[f.index, by].astype(str)
    keys = sorted(groups.unique())
    plt = _plt()
    fig, axes = plt.subplots(2, 5, figsize=(15, 6), dpi=100, sharey=False)
    for ax, cls in zip(axes.ravel(), PAPER_ORDER, strict=True):
        for i, g in enumerate(keys):
            v = f.loc[groups == g, cls].to_numpy()
            if len(v) >= 2 and np.ptp(v) > 0:
                parts = ax.violinplot([v], positions=[i], widths=0.8, showextrema=False)
                for body in parts["bodies"]:
                    body.set_facecolor(f"C{i}")
                    body.set_alpha(0.6)
            ax.scatter(np.full(len(v), i), v, s=4, color=f"C{i}", alpha=0.5)
            if len(v):
                ax.hlines(np.median(v), i - 0.3, i + 0.3, color="k", lw=1.5)
        ax.set_title(cls)
        ax.set_xticks(range(len(keys)), keys, fontsize=7, rotation=30)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"Geomorphon class fractions per {by} (paper order)")
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return Path(path)
