"""Statistics of per-image study scores (paper §7): per-category summaries and tests.

Per category: n, mean, median, mode, min, max, range, standard deviation, standard
error, 95 % confidence interval (Student t).  Tests: unpaired Welch t-tests between the
image roles (R, S, R2S, S2R), one-way ANOVA across categories, Tukey HSD
(statsmodels ``pairwise_tukeyhsd``) between categories and between roles, and the
paper's significance matrix (Tukey-adjusted p per pair of categories).
"""

from __future__ import annotations

import logging
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from ptrmgeo.errors import ParameterError
from ptrmgeo.reports.plot import figure, save
from ptrmgeo.study.catalog import ROLES

log = logging.getLogger(__name__)


def attach_catalog(scores: pd.DataFrame, catalog: pd.DataFrame | None) -> pd.DataFrame:
    """Scores with group/category/role from the catalog (catalog wins over the scores' own)."""
    df = scores.copy()
    df["id"] = df["id"].astype(str)
    if catalog is not None:
        cols = [c for c in ("group", "category", "role") if c in catalog.columns]
        df = df.drop(columns=[c for c in cols if c in df.columns])
        df = df.merge(catalog[["id", *cols]], on="id", how="left")
        lost = df["category"].isna().sum() if "category" in df.columns else len(df)
        if lost:
            log.warning("%d scored image(s) are not in the catalog (no category)", lost)
    if "category" not in df.columns:
        raise ParameterError("scores have no category column and no catalog was given")
    return df


def category_summary(df: pd.DataFrame, column: str = "score") -> pd.DataFrame:
    """One row per category, sorted by mean (ascending, as in the paper's plots).

    Columns: category, group, role, n, mean, median, mode, min, max, range, std, sem,
    ci95_low, ci95_high (Student t interval of the mean).

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"score": [1, 2, 2, 3, 5, 7.0], "category": list("XXXXYY")})
    >>> category_summary(df)[["category", "n", "mean", "mode", "std"]].round(3)
      category  n  mean  mode    std
    0        X  4   2.0   2.0  0.816
    1        Y  2   6.0   5.0  1.414
    """
    _need(df, column)
    rows = []
    for cat, grp in df.dropna(subset=[column, "category"]).groupby("category"):
        v = grp[column].to_numpy(float)
        n = len(v)
        sd = float(np.std(v, ddof=1)) if n > 1 else np.nan
        sem = sd / np.sqrt(n) if n > 1 else np.nan
        half = sps.t.ppf(0.975, n - 1) * sem if n > 1 else np.nan
        role = grp["role"].mode().iloc[0] if "role" in grp and grp["role"].notna().any() else None
        group = (grp["group"].mode().iloc[0] if "group" in grp and grp["group"].notna().any()
                 else None)
        mode = float(pd.Series(np.round(v, 6)).mode().min())
        mean = float(v.mean())
        rows.append({
            "category": cat, "group": group, "role": role, "n": n, "mean": mean,
            "median": float(np.median(v)), "mode": mode, "min": float(v.min()),
            "max": float(v.max()), "range": float(v.max() - v.min()), "std": sd, "sem": sem,
            "ci95_low": mean - half, "ci95_high": mean + half,
        })
    return pd.DataFrame(rows).sort_values("mean", kind="mergesort").reset_index(drop=True)


def welch_t(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Unpaired Welch t-test (``scipy.stats.ttest_ind``, ``equal_var=False``): (t, df, p).

    ``p`` is two-sided; ``df`` the Welch–Satterthwaite degrees of freedom.

    Examples
    --------
    >>> t, dof, p = welch_t(np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 4.0, 6.0, 8.0]))
    >>> round(t, 4), round(dof, 3), round(p, 4)
    (-1.7321, 4.412, 0.1516)
    """
    res = sps.ttest_ind(a, b, equal_var=False)
    return float(res.statistic), float(res.df), float(res.pvalue)


def role_ttests(df: pd.DataFrame, column: str = "score", by: str = "role") -> pd.DataFrame:
    """Welch t-tests between every two roles (or other grouping column) with >= 2 images."""
    _need(df, column, by)
    groups = {k: g[column].dropna().to_numpy(float) for k, g in df.groupby(by)}
    keys = [r for r in ROLES if r in groups] + sorted(set(groups) - set(ROLES))
    rows = []
    for a, b in combinations(keys, 2):
        x, y = groups[a], groups[b]
        if len(x) < 2 or len(y) < 2:
            continue
        t, dof, p = welch_t(x, y)
        rows.append({"a": a, "b": b, "n_a": len(x), "n_b": len(y), "mean_a": x.mean(),
                     "mean_b": y.mean(), "t": t, "df": dof, "p": p})
    return pd.DataFrame(rows, columns=["a", "b", "n_a", "n_b", "mean_a", "mean_b", "t", "df", "p"])


def anova(df: pd.DataFrame, column: str = "score", by: str = "category") -> dict[str, float]:
    """One-way ANOVA: F, p, df_between, df_within."""
    _need(df, column, by)
    samples = [g[column].dropna().to_numpy(float) for _, g in df.groupby(by)]
    samples = [s for s in samples if len(s)]
    if len(samples) < 2:
        raise ParameterError(f"ANOVA needs at least two {by} values with scores")
    f, p = sps.f_oneway(*samples)
    n = sum(len(s) for s in samples)
    return {"F": float(f), "p": float(p), "df_between": len(samples) - 1,
            "df_within": n - len(samples)}


def tukey(df: pd.DataFrame, column: str = "score", by: str = "category",
          alpha: float = 0.05) -> pd.DataFrame:
    """Tukey HSD between every two values of ``by``: meandiff (b - a), p_adj, CI, reject."""
    from statsmodels.stats.multicomp import pairwise_tukeyhsd

    _need(df, column, by)
    d = df.dropna(subset=[column, by])
    res = pairwise_tukeyhsd(d[column].to_numpy(float), d[by].astype(str).to_numpy(), alpha=alpha)
    groups = res.groupsunique
    rows = []
    k = 0
    for i in range(len(groups)):
        for j in range(i + 1, len(groups)):
            rows.append({"a": groups[i], "b": groups[j], "meandiff": float(res.meandiffs[k]),
                         "p_adj": float(res.pvalues[k]), "lower": float(res.confint[k, 0]),
                         "upper": float(res.confint[k, 1]), "reject": bool(res.reject[k])})
            k += 1
    return pd.DataFrame(rows)


def significance_matrix(tukey_table: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Square table of Tukey-adjusted p-values, rows/columns in ``order`` (diagonal NaN)."""
    m = pd.DataFrame(np.nan, index=order, columns=order)
    for r in tukey_table.itertuples(index=False):
        if r.a in m.index and r.b in m.index:
            m.loc[r.a, r.b] = m.loc[r.b, r.a] = r.p_adj
    return m


def stars(p: float) -> str:
    """Significance marks: *** p<0.001, ** p<0.01, * p<0.05, ns otherwise."""
    if not np.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else "ns"


def _cell(v: object, digits: int) -> str:
    """One table cell: floats with ``digits`` decimals (tiny ones in ``g`` format), NaN empty."""
    if isinstance(v, float | np.floating):
        if not np.isfinite(v):
            return ""
        return f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"
    return "" if v is None or v is pd.NA else str(v)


def to_markdown(df: pd.DataFrame, digits: int = 3, index: bool = False) -> str:
    """A GitHub-flavoured Markdown table (``DataFrame.to_markdown``, cells formatted by ``_cell``).

    Examples
    --------
    >>> print(to_markdown(pd.DataFrame({"a": ["x"], "p": [1.5e-6]})), end="")
    | a   | p       |
    |:----|:--------|
    | x   | 1.5e-06 |
    """
    d = df.reset_index() if index else df
    cells = pd.DataFrame([[_cell(v, digits) for v in row] for row in d.itertuples(index=False)],
                         columns=[str(c) for c in d.columns])
    return cells.to_markdown(index=False, disable_numparse=True) + "\n"


def box_plot(df: pd.DataFrame, summary: pd.DataFrame, column: str, path: str | Path) -> Path:
    """Box-whisker plot per category, sorted by mean, coloured by role; saved as PNG."""
    order = list(summary["category"])
    data = [df.loc[df["category"] == c, column].dropna().to_numpy(float) for c in order]
    palette = {"R": "#4c9a2a", "S": "#c8a040", "R2S": "#3f7fbf", "S2R": "#b05050"}
    fig = figure((max(5.0, 0.7 * len(order) + 2), 4.0), 120)
    ax = fig.subplots()
    bp = ax.boxplot(data, patch_artist=True, showmeans=True, widths=0.6)
    ax.set_xticks(range(1, len(order) + 1), order)
    for patch, role in zip(bp["boxes"], summary["role"], strict=True):
        patch.set_facecolor(palette.get(str(role), "#aaaaaa"))
    from matplotlib.patches import Patch

    present = [r for r in palette if r in set(summary["role"].astype(str))]
    if present:
        ax.legend(handles=[Patch(facecolor=palette[r], label=r) for r in present],
                  title="role", fontsize=8, loc="best")
    ax.set_ylabel(column)
    ax.set_xlabel("category (sorted by mean)")
    ax.set_title(f"Perception {column} per category")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def study_stats(scores: pd.DataFrame, catalog: pd.DataFrame | None, out_dir: str | Path, *,
                column: str = "score") -> dict[str, object]:
    """Everything above, written to ``out_dir`` (CSV tables, report.md, boxplot.png).

    ``scores``: per-image scores (:func:`ptrmgeo.study.scoring.score_responses`);
    ``catalog``: group/category/role per id (wins over the scores' own), or None.
    Returns the tables: summary, ttests, anova, tukey_categories, tukey_roles,
    significance, data.  See :mod:`ptrmgeo.study` for an example.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    df = attach_catalog(scores, catalog)
    if "role" not in df.columns:
        df["role"] = None
    summary = category_summary(df, column)
    tt = role_ttests(df, column) if df["role"].notna().any() else pd.DataFrame()
    an = anova(df, column)
    tk_cat = tukey(df, column, "category")
    tk_role = tukey(df, column, "role") if df["role"].nunique() > 1 else pd.DataFrame()
    order = list(summary["category"])
    sig = significance_matrix(tk_cat, order)
    summary.to_csv(out / "category_stats.csv", index=False)
    tt.to_csv(out / "ttests.csv", index=False)
    pd.DataFrame([an]).to_csv(out / "anova.csv", index=False)
    tk_cat.to_csv(out / "tukey_categories.csv", index=False)
    tk_role.to_csv(out / "tukey_roles.csv", index=False)
    sig.to_csv(out / "significance_matrix.csv", index_label="category")
    box_plot(df, summary, column, out / "boxplot.png")
    marks = sig.map(stars)
    md = [f"# Study statistics ({column})\n",
          "## Per category (sorted by mean)\n", to_markdown(summary),
          "\nOrder: " + " < ".join(order) + "\n",
          "\n## Welch t-tests between roles\n", to_markdown(tt) if len(tt) else "(one role)\n",
          f"\n## One-way ANOVA across categories\n\nF({an['df_between']}, {an['df_within']}) = "
          f"{an['F']:.2f}, p = {an['p']:.3g}\n",
          "\n## Tukey HSD between roles\n", to_markdown(tk_role) if len(tk_role) else "(one)\n",
          "\n## Significance matrix (Tukey HSD between categories)\n",
          "*** p<0.001, ** p<0.01, * p<0.05, ns not significant\n\n",
          to_markdown(marks, index=True)]
    (out / "report.md").write_text("".join(md))
    log.info("study statistics written to %s", out)
    return {"summary": summary, "ttests": tt, "anova": an, "tukey_categories": tk_cat,
            "tukey_roles": tk_role, "significance": sig, "data": df}


def _need(df: pd.DataFrame, *cols: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ParameterError(f"scores table lacks column(s) {', '.join(missing)}; "
                             f"has {', '.join(map(str, df.columns))}")
