"""Analysis plots of geomorphon class fractions per DEM (paper's t-SNE and per-class figures).

Input: a table with one row per DEM, the 10 class fractions and a grouping column
(``group`` by default), as written by ``ptrmgeo score``.  Class facts and order come
from :mod:`ptrmgeo.forms`.

Fraction columns are found by exact name, one naming per table, so that a class can
never be confused with another column of the same name (``ptrmgeo score`` writes both
the fraction ``frac_flat`` and the flat-threshold parameter ``flat``):

* ``frac_<paper name>`` (what ``ptrmgeo score`` writes; :func:`ptrmgeo.ptrm.model.frac_col`):
  used whenever the table has any ``frac_`` column;
* otherwise bare class names, each the paper name or the GRASS name (``summit`` or
  ``peak``) — refused for a table that also holds geomorphon parameter columns, where a
  bare ``flat`` would be ambiguous.

Normalized features (``G_<class>``) are never taken for fractions.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import BY_NAME, PAPER_ORDER
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.model import FRACTION_PREFIX, frac_col
from ptrmgeo.reports.plot import figure, save

log = logging.getLogger(__name__)

#: columns of a scores table that hold geomorphon parameters, not class fractions (``flat``
#: is one too, but in a table of bare class names it is the class)
_PARAMETER_COLUMNS = tuple(n for n in GeomorphonParams.names() if n != "flat")


def fraction_columns(table: pd.DataFrame) -> dict[str, str]:
    """Paper name -> the table's column holding that class fraction, in paper order.

    Resolution is by exact column name (see the module docstring).

    Examples
    --------
    >>> import pandas as pd
    >>> from ptrmgeo.forms import PAPER_ORDER
    >>> row = {"id": "a", "flat": 1.0, **{f"frac_{n}": 0.1 for n in PAPER_ORDER}}
    >>> fraction_columns(pd.DataFrame([row]))["flat"]
    'frac_flat'
    """
    columns = [str(c) for c in table.columns]
    if any(c.startswith(FRACTION_PREFIX) for c in columns):
        found = {p: frac_col(p) for p in PAPER_ORDER if frac_col(p) in columns}
        expected = "the score-table names " + ", ".join(frac_col(p) for p in PAPER_ORDER)
    else:
        params = [c for c in _PARAMETER_COLUMNS if c in columns]
        if params:
            raise ParameterError(
                f"table has geomorphon parameter column(s) {', '.join(params)} but no "
                f"{FRACTION_PREFIX}<class> columns: a bare class column such as 'flat' would be "
                f"ambiguous; name the fractions {frac_col('flat')}, {frac_col('summit')}, ...")
        found = {}
        for paper in PAPER_ORDER:
            names = [n for n in dict.fromkeys((paper, BY_NAME[paper].name)) if n in columns]
            if len(names) > 1:
                raise ParameterError(f"table has both {names[0]!r} and {names[1]!r} for the "
                                     f"class {paper!r}; keep one")
            if names:
                found[paper] = names[0]
        expected = "the paper names " + ", ".join(PAPER_ORDER)
    missing = [p for p in PAPER_ORDER if p not in found]
    if missing:
        raise ParameterError(f"table lacks class fraction column(s) {', '.join(missing)}; "
                             f"expected {expected}")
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
    keep = [c for c in dict.fromkeys(("id", by, "category")) if c in table.columns]
    out = table.loc[f.index, keep].copy()
    out["tsne_x"], out["tsne_y"] = emb[:, 0], emb[:, 1]
    return out.reset_index(drop=True)


def tsne_plot(table: pd.DataFrame, path: str | Path, *, by: str = "group", seed: int = 0,
              max_iter: int = 1000) -> pd.DataFrame:
    """Scatter of the t-SNE embedding coloured by ``by``; saved as PNG; returns the embedding."""
    if by not in table.columns:
        raise ParameterError(f"grouping column {by!r} not in the table")
    emb = tsne_embedding(table, by=by, seed=seed, max_iter=max_iter)
    fig = figure((6, 5), 120)
    ax = fig.subplots()
    for i, (g, grp) in enumerate(emb.groupby(by)):
        ax.scatter(grp["tsne_x"], grp["tsne_y"], s=18, label=str(g), color=f"C{i}", alpha=0.8)
    ax.set_title("t-SNE of geomorphon class fractions")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(title=by, fontsize=8)
    fig.tight_layout()
    save(fig, path)
    return emb


def class_distribution_plot(table: pd.DataFrame, path: str | Path, *, by: str = "group") -> Path:
    """Per class (paper order) a violin per group, with the median marked; saved as PNG."""
    if by not in table.columns:
        raise ParameterError(f"grouping column {by!r} not in the table")
    f = fractions(table)
    groups = table.loc[f.index, by].astype(str)
    keys = sorted(groups.unique())
    fig = figure((15, 6), 100)
    axes = fig.subplots(2, 5, sharey=False)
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
    return save(fig, path)
