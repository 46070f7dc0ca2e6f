"""The Markdown report of a PTRM refit (:func:`ptrmgeo.ptrm.fit.fit_ptrm`) and its figures."""

from __future__ import annotations

from pathlib import Path

from ptrmgeo.ptrm.fit import FitResult
from ptrmgeo.reports.plot import plot_coefficients, plot_observed_predicted


def write_report(result: FitResult, path: str | Path, *, target: str, title: str = "") -> list[Path]:  # noqa: E501
    """Markdown report with tables and two PNG figures next to it; returns the files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stem = path.with_suffix("")
    fig1 = Path(f"{stem}_observed_vs_predicted.png")
    fig2 = Path(f"{stem}_coefficients.png")
    plot_observed_predicted(result.observed, result.fitted, fig1, cv=result.cv_pred, target=target)
    plot_coefficients(result.coefficients, fig2)
    s = result.stats
    lines = [
        f"# {title or 'PTRM refit'}",
        "",
        f"OLS of `{target}` on the normalized coverage of the ten geomorphon classes "
        f"(normalization `{result.model.provenance.get('normalization')}`, collinearity "
        f"`{result.model.provenance.get('collinearity')}`).",
        "",
        *[f"- {n}" for n in result.notes],
        "",
        "## Fit (all rows)",
        "",
        "| n | R² | adj. R² | F | p(F) | df model | df resid | std. error | condition number |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| {int(s['n'])} | {s['r2']:.4f} | {s['adj_r2']:.4f} | {s['f']:.3f} | {s['f_pvalue']:.3g} "
        f"| {int(s['df_model'])} | {int(s['df_resid'])} | {s['se']:.4f} | {s['condition_number']:.3g} |",  # noqa: E501
        "",
        "## Coefficients",
        "",
        result.coefficients.to_markdown(floatfmt=".4g"),
        "",
        "## Pearson correlation of each class's coverage with the target",
        "",
        (result.correlations.to_frame().T.to_markdown(floatfmt=".4g")
         if result.correlations is not None else ""),
        "",
        "## Cross-validation (random 80/20 splits)",
        "",
    ]
    if len(result.cv):
        lines += [
            result.cv.set_index("split").to_markdown(floatfmt=".4g"),
            "",
            f"Mean held-out R² {result.cv['r2_test'].mean():.4f}, "
            f"mean held-out RMSE {result.cv['rmse_test'].mean():.4f}.",
            "",
        ]
        if result.cv_model is not None:
            cm = result.cv_model
            terms = " ".join(f"{v:+.4g}·G_{k}" for k, v in cm.coefficients.items())
            lines += [f"Mean model: `PTRM = {cm.intercept:.4g} {terms}`", ""]
    else:
        lines += ["Skipped (too few rows).", ""]
    lines += [f"![observed vs predicted]({fig1.name})", "", f"![coefficients]({fig2.name})", ""]
    path.write_text("\n".join(lines))
    return [path, fig1, fig2]
