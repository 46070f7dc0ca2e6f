"""Refit a PTRM model on perceptual data: statsmodels OLS, VIFs, k random 80/20 splits.

Coverage fractions sum to 1, so under any per-class affine normalization the design
``[1, G_1 .. G_10]`` has rank 10 of 11: OLS on all ten classes is not identifiable
(infinite VIFs).  The fit handles this explicitly (``collinearity``):

* ``"drop:<class>"`` (default ``drop:slope``, the most common class): leave that
  class out; the other coefficients are then effects *relative to it*.
* ``"logratio"``: features ``ln((f_c + eps)/(f_slope + eps))`` for the nine other
  classes (additive log-ratio), which lifts the constraint.
* ``"ridge"`` or ``"ridge:<alpha>"``: all ten classes with an L2 penalty (intercept
  unpenalised); no standard errors or CIs.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pandas as pd
from sklearn.metrics import r2_score
from sklearn.model_selection import ShuffleSplit

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.model import (
    DEFAULT_GEOMORPHON,
    Normalization,
    PTRMModel,
    feat_col,
    fitted_model,
    fractions_matrix,
    load_reference,
)

log = logging.getLogger(__name__)

NORMALIZATIONS = ("minmax-data", "reference", "fraction")
DEFAULT_COLLINEARITY = "drop:slope"


@dataclass
class FitResult:
    """Everything a refit produced."""

    model: PTRMModel  #: fit on all rows
    cv_model: PTRMModel | None  #: mean of the split fits (paper eq. 2 style)
    coefficients: pd.DataFrame  #: coef, std_err, t, p, ci_low, ci_high, vif (+ const)
    stats: dict[str, float]  #: n, r2, adj_r2, f, f_pvalue, df_model, df_resid, se, cond
    cv: pd.DataFrame  #: one row per split: n_train, n_test, r2_test, rmse_test
    observed: np.ndarray
    fitted: np.ndarray
    cv_pred: pd.DataFrame  #: held-out predictions: split, row, observed, predicted
    notes: list[str] = field(default_factory=list)
    #: Pearson r of each class's coverage fraction with the target (paper's table, §4)
    correlations: pd.Series | None = None


def parse_collinearity(spec: str) -> tuple[str, Any]:
    """``drop:<class>`` -> ("drop", class); ``logratio``; ``ridge[:alpha]`` -> ("ridge", a)."""
    s = (spec or DEFAULT_COLLINEARITY).strip()
    if s.startswith("drop:"):
        name = s[5:]
        if name not in PAPER_ORDER:
            raise ParameterError(
                f"--collinearity drop:<class>: {name!r} is not one of {PAPER_ORDER}"
            )
        return "drop", name
    if s == "logratio":
        return "logratio", "slope"
    if s.startswith("logratio:"):
        name = s[9:]
        if name not in PAPER_ORDER:
            raise ParameterError(f"logratio reference {name!r} is not one of {PAPER_ORDER}")
        return "logratio", name
    if s == "ridge" or s.startswith("ridge:"):
        alpha = 1e-3
        if ":" in s:
            try:
                alpha = float(s.split(":", 1)[1])
            except ValueError as exc:
                raise ParameterError(f"bad ridge alpha in {spec!r}") from exc
        if not alpha > 0:
            raise ParameterError("ridge alpha must be > 0")
        return "ridge", alpha
    raise ParameterError(
        f"--collinearity must be drop:<class>, logratio[:<class>] or ridge[:<alpha>], got {spec!r}"
    )


def _normalization(kind: str, frac: np.ndarray, how: tuple[str, Any]) -> Normalization:
    if how[0] == "logratio":
        return Normalization(kind="logratio", reference_class=how[1],
                             reference={"description": "additive log-ratio, no reference data"})
    if kind == "fraction":
        return Normalization(kind="fraction")
    if kind == "reference":
        ref = load_reference(None)
        return Normalization(kind="minmax", lo=dict(ref["lo"]), hi=dict(ref["hi"]), clip=True,
                             reference={k: ref[k] for k in ("name", "description") if k in ref})
    if kind == "minmax-data":
        lo = frac.min(axis=0)
        hi = frac.max(axis=0)
        flat = [PAPER_ORDER[i] for i in range(len(PAPER_ORDER)) if not hi[i] > lo[i]]
        if flat:
            raise InputError(
                f"classes {flat} have the same coverage in every row: min-max normalization "
                "is undefined (use --normalization fraction)"
            )
        return Normalization(
            kind="minmax",
            lo={n: float(v) for n, v in zip(PAPER_ORDER, lo, strict=True)},
            hi={n: float(v) for n, v in zip(PAPER_ORDER, hi, strict=True)},
            clip=False,
            reference={"description": f"per-class min/max over the {len(frac)} training rows"},
        )
    raise ParameterError(f"normalization must be one of {NORMALIZATIONS}, got {kind!r}")


def _design(norm: Normalization, frac: np.ndarray, how: tuple[str, Any]) -> tuple[np.ndarray, list[str]]:  # noqa: E501
    g = norm.apply(frac)
    names = list(norm.feature_names)
    if how[0] == "drop":
        keep = [i for i, n in enumerate(names) if n != how[1]]
        g = g[:, keep]
        names = [names[i] for i in keep]
    return g, names


def _ols(y: np.ndarray, g: np.ndarray, how: tuple[str, Any]):
    import statsmodels.api as sm

    x = sm.add_constant(g, has_constant="add")
    if how[0] == "ridge":
        alpha = np.full(x.shape[1], how[1])
        alpha[0] = 0.0
        res = sm.OLS(y, x).fit_regularized(method="elastic_net", alpha=alpha, L1_wt=0.0)
        return res, np.asarray(res.params)
    res = sm.OLS(y, x).fit()
    return res, np.asarray(res.params)


def _r2(y: np.ndarray, pred: np.ndarray) -> float:
    """scikit-learn's R² of ``pred`` for ``y``; NaN where ``y`` is constant (no variance)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = float(r2_score(y, pred, force_finite=False))
    return r2 if math.isfinite(r2) else math.nan


def fit_ptrm(
    table: pd.DataFrame,
    target: str,
    *,
    normalization: str = "minmax-data",
    collinearity: str = DEFAULT_COLLINEARITY,
    splits: int = 5,
    seed: int = 0,
    test_fraction: float = 0.2,
    name: str = "refit",
    source: str = "",
) -> FitResult:
    """OLS of ``table[target]`` on the normalized coverage of the ten classes.

    ``table``: a scores table (``frac_<class>`` columns; rows with ``status`` other
    than ``ok`` or a NaN target are left out).  ``normalization``: ``minmax-data``
    (per-class min/max of these rows, stored in the model), ``reference`` (the
    packaged reference of the presets) or ``fraction``.
    """
    how = parse_collinearity(collinearity)
    if target not in table.columns:
        raise InputError(f"target column {target!r} not in the table (columns: {list(table.columns)})")  # noqa: E501
    df = table
    notes: list[str] = []
    if "status" in df.columns:
        bad = int((df["status"] != "ok").sum())
        if bad:
            notes.append(f"{bad} rows with status != ok left out")
        df = df[df["status"] == "ok"]
    y_all = pd.to_numeric(df[target], errors="coerce")
    if not y_all.notna().any():
        where = f"{source}: " if source else ""
        raise InputError(
            f"{where}target column {target!r} has no values in the {len(df)} usable rows: "
            "fit needs a perception score per DEM (e.g. the 'score' of 'ptrmgeo study score', "
            "merged by id onto the fractions of 'ptrmgeo score'; "
            "examples/simulated_study.py writes such a table, fit_table.csv)"
        )
    frac_all, _, _ = fractions_matrix(df)
    keep = y_all.notna().to_numpy() & np.isfinite(frac_all).all(axis=1)
    if (~keep).sum():
        notes.append(f"{int((~keep).sum())} rows with a missing target or fractions left out")
    y = y_all.to_numpy(dtype=np.float64)[keep]
    frac = frac_all[keep]
    n = len(y)
    norm = _normalization(normalization, frac, how)
    g, names = _design(norm, frac, how)
    p = g.shape[1] + 1
    if n < p + 2:
        raise InputError(f"too few rows to fit: {n} usable rows for {p} parameters (need >= {p + 2})")  # noqa: E501
    if float(np.ptp(y)) == 0.0:
        raise InputError(f"target {target!r} is constant ({y[0]!r}): nothing to fit")
    if how[0] != "logratio":
        full = np.column_stack([np.ones(n), norm.apply(frac)])
        notes.append(
            f"the full design [1, G_1..G_10] has rank {np.linalg.matrix_rank(full)} of "
            f"{full.shape[1]} (fractions sum to 1)"
        )
    if how[0] == "drop":
        notes.append(
            f"fractions sum to 1, so the ten classes are exactly collinear with the intercept; "
            f"class {how[1]!r} was dropped: the other coefficients are relative to it"
        )
    elif how[0] == "logratio":
        notes.append(f"features are log-ratios against {how[1]!r} (eps={norm.eps})")
    else:
        notes.append(f"ridge (L2) penalty alpha={how[1]} on all ten classes; no CIs")
    res, params = _ols(y, g, how)
    fitted = params[0] + g @ params[1:]
    coef = _coef_table(res, params, names, g, how)
    stats = _stats(res, y, fitted, n, p, how, g)
    model = _model(name, norm, params, names, stats, target, how, normalization, source, n)
    cv, cv_pred, cv_model = _cross_validate(
        y, g, names, norm, how, splits, seed, test_fraction, name, target, normalization, source
    )
    if splits and cv_model is None:
        notes.append("cross-validation skipped: too few rows for the requested splits")
    gparams, res_m = _calibration(df[keep], notes)
    for m in (model, cv_model):
        if m is not None:
            m.geomorphon = m.geomorphon.replace(**gparams)
            m.resolution = res_m
    with np.errstate(invalid="ignore", divide="ignore"):
        r = [float(np.corrcoef(frac[:, i], y)[0, 1]) if np.ptp(frac[:, i]) > 0 else math.nan
             for i in range(len(PAPER_ORDER))]
    corr = pd.Series(r, index=list(PAPER_ORDER), name="pearson_r")
    return FitResult(model, cv_model, coef, stats, cv, y, fitted, cv_pred, notes, corr)


def _calibration(df: pd.DataFrame, notes: list[str]) -> tuple[dict[str, Any], float]:
    """Geomorphon parameters and resolution the rows were scored with (one set, or error)."""
    params: dict[str, Any] = {}
    for key in GeomorphonParams.names():
        if key not in df.columns:
            continue
        values = df[key].dropna().unique()
        if len(values) > 1:
            raise InputError(
                f"rows were scored with different geomorphon {key!r} values {sorted(values)}: "
                "fit one setting at a time"
            )
        if len(values) == 1:
            v = values[0]
            params[key] = v.item() if isinstance(v, np.generic) else v
    if "search" in params:
        params["search"] = int(params["search"])
    if "skip" in params:
        params["skip"] = int(params["skip"])
    res = 200.0
    if "target_res" in df.columns:
        values = pd.to_numeric(df["target_res"], errors="coerce").dropna().unique()
        if len(values) > 1:
            raise InputError(f"rows were scored at different resolutions {sorted(values)}")
        if len(values) == 1:
            res = float(values[0])
    if not params:
        notes.append("the table does not say which geomorphon parameters made its forms; "
                     "the model records GRASS defaults")
    return params, res


def _coef_table(res, params, names, g, how) -> pd.DataFrame:
    rows = ["const", *names]
    out = pd.DataFrame({"coef": params}, index=rows)
    if how[0] != "ridge":
        ci = np.asarray(res.conf_int(0.05))
        out["std_err"] = np.asarray(res.bse)
        out["t"] = np.asarray(res.tvalues)
        out["p"] = np.asarray(res.pvalues)
        out["ci_low"], out["ci_high"] = ci[:, 0], ci[:, 1]
    out["vif"] = [np.nan, *vifs(g)]
    return out


def vifs(g: np.ndarray) -> list[float]:
    """Variance inflation factor of each column of ``g`` (with an intercept)."""
    import statsmodels.api as sm
    from statsmodels.stats.outliers_influence import variance_inflation_factor

    x = sm.add_constant(g, has_constant="add")
    out = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(1, x.shape[1]):
            try:
                out.append(float(variance_inflation_factor(x, i)))
            except (np.linalg.LinAlgError, ZeroDivisionError):
                out.append(math.inf)
    return out


def _stats(res, y, fitted, n, p, how, g) -> dict[str, float]:
    r2 = _r2(y, fitted)
    dfm, dfr = p - 1, n - p
    se = math.sqrt(float(((y - fitted) ** 2).sum()) / dfr) if dfr > 0 else math.nan
    x = np.column_stack([np.ones(len(g)), g])
    stats = {
        "n": float(n), "r2": r2, "adj_r2": 1 - (1 - r2) * (n - 1) / dfr if dfr > 0 else math.nan,
        "df_model": float(dfm), "df_resid": float(dfr), "se": se,
        "rmse": math.sqrt(float(((y - fitted) ** 2).mean())),
        "condition_number": float(np.linalg.cond(x)),
    }
    if how[0] != "ridge":
        stats["f"] = float(res.fvalue)
        stats["f_pvalue"] = float(res.f_pvalue)
        stats["condition_number"] = float(res.condition_number)
    else:
        stats["f"] = stats["f_pvalue"] = math.nan
    return stats


def _model(name, norm, params, names, stats, target, how, normalization, source, n,
           kind="full") -> PTRMModel:
    return fitted_model(
        name=name,
        link="identity",
        normalization=norm,
        intercept=float(params[0]),
        coef=[float(v) for v in params[1:]],
        names=list(names),
        geomorphon=dict(DEFAULT_GEOMORPHON),
        resolution=200.0,
        provenance={
            "source": f"ptrmgeo fit of {target!r} on {source or 'a scores table'} "
            f"({n} rows, {kind})",
            "reference_corpus": norm.reference.get("description", norm.kind),
            "collinearity": f"{how[0]}:{how[1]}",
            "normalization": normalization,
            "r2": stats.get("r2"),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        },
    )


def _cross_validate(y, g, names, norm, how, splits, seed, test_fraction, name, target,
                    normalization, source):
    n = len(y)
    n_test = int(round(test_fraction * n))
    p = g.shape[1] + 1
    empty = pd.DataFrame(columns=["split", "n_train", "n_test", "r2_test", "rmse_test"])
    if splits <= 0 or n_test < 2 or n - n_test < p + 1:
        return empty, pd.DataFrame(columns=["split", "row", "observed", "predicted"]), None
    # scikit-learn's ShuffleSplit takes no numpy Generator; a RandomState over the PCG64
    # bit generator of default_rng(seed) draws the same permutations, so a seed gives the
    # splits it gave before ShuffleSplit was used
    shuffle = ShuffleSplit(n_splits=splits, test_size=n_test,
                           random_state=np.random.RandomState(np.random.PCG64(seed)))
    rows, preds, params_all = [], [], []
    for s, (train, test) in enumerate(shuffle.split(g)):
        _, prm = _ols(y[train], g[train], how)
        pred = prm[0] + g[test] @ prm[1:]
        rows.append({
            "split": s, "n_train": len(train), "n_test": len(test),
            "r2_test": _r2(y[test], pred),
            "rmse_test": math.sqrt(float(((y[test] - pred) ** 2).mean())),
        })
        preds.append(
            pd.DataFrame({"split": s, "row": test, "observed": y[test], "predicted": pred})
        )
        params_all.append(prm)
    mean = np.mean(params_all, axis=0)
    cv_model = _model(f"{name}-cv-mean", norm, mean, names, {"r2": math.nan}, target, how,
                      normalization, source, n, kind=f"mean of {splits} 80/20 splits")
    return pd.DataFrame(rows), pd.concat(preds, ignore_index=True), cv_model


def model_summary(model: PTRMModel) -> str:
    """One line: the model's formula."""
    terms = " ".join(f"{v:+.4g}*{feat_col(k)}" for k, v in model.coefficients.items())
    return f"PTRM = ({model.intercept:.4g} {terms}) / {model.scale:.4g}"
