"""Responses of a 2AFC study -> per-image scores: the paper's win score and Bradley–Terry.

- Win score (paper §7): times chosen, divided by the largest count, so the top image is 1.0.
- Bradley–Terry: P(i chosen over j) = 1 / (1 + exp(-(b_i - b_j))).  Default fit:
  penalised maximum likelihood (MAP, scipy's Newton-CG) with a weak Gaussian prior on each b
  (``prior_sd``, default 3), which keeps b finite for images that won or lost every time;
  standard errors from the inverse of the penalised Hessian (Laplace).  ``method="glm"``
  fits the plain MLE as a statsmodels logistic GLM with a reference image (b = 0), as a
  check; it fails when an image won or lost every judgement (perfect separation).
  Strengths are reported centred (mean 0 over the fitted images) with 95 % intervals.

Every malformed response row is rejected with a reason — unknown pair, bad choice,
missing participant, duplicate participant x pair (first kept), not assigned — logged
and returned, never silently dropped.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from ptrmgeo.errors import ParameterError, in_file

log = logging.getLogger(__name__)

Z95 = 1.959963984540054
_CHOICE_COLUMNS = ("choice", "chosen", "chosen_id", "answer")


def read_table(path: str | Path, required: tuple[str, ...], what: str) -> pd.DataFrame:
    """A CSV as strings with the ``required`` columns (lower-cased names); InputError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise in_file(path, f"{what} file not found")
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise in_file(path, f"not a readable {what} CSV ({exc})") from None
    df.columns = [str(c).strip().lower() for c in df.columns]
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise in_file(path, f"{what} file lacks column(s) {', '.join(missing)}; "
                            f"has {', '.join(df.columns)}")
    return df


def read_pairs(path: str | Path) -> pd.DataFrame:
    """A pairs table written by :mod:`ptrmgeo.study.design` (pair_id, left_id, right_id, ...)."""
    pairs = read_table(path, ("pair_id", "left_id", "right_id"), "pairs")
    if pairs["pair_id"].duplicated().any():
        dup = pairs["pair_id"][pairs["pair_id"].duplicated()].iloc[0]
        raise in_file(path, f"duplicate pair_id {dup!r} in the pairs file")
    return pairs


def read_responses(path: str | Path) -> pd.DataFrame:
    """Responses (pair_id, participant, choice); the choice column may be named chosen/chosen_id."""
    df = read_table(path, ("pair_id", "participant"), "responses")
    col = next((c for c in _CHOICE_COLUMNS if c in df.columns), None)
    if col is None:
        raise in_file(path, "responses file needs a choice column (choice = left|right or the "
                            "chosen image id)")
    return df.rename(columns={col: "choice"})


def clean_responses(
    responses: pd.DataFrame, pairs: pd.DataFrame, assignments: pd.DataFrame | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Split responses into valid judgements and rejects.

    Valid: pair_id, participant, winner, loser, side ("left"/"right").  Rejects: the
    original columns plus ``row`` (1-based data row in the file) and ``reason``.
    """
    info = pairs.set_index("pair_id")[["left_id", "right_id"]]
    assigned = None
    if assignments is not None:
        assigned = set(zip(assignments["participant"].astype(str),
                           assignments["pair_id"].astype(str), strict=True))
    seen: set[tuple[str, str]] = set()
    valid, rejects = [], []
    for n, rec in enumerate(responses.to_dict("records"), 1):
        pid = str(rec.get("pair_id", "")).strip()
        who = str(rec.get("participant", "")).strip()
        choice = str(rec.get("choice", "")).strip()
        reason = None
        if pid not in info.index:
            reason = f"unknown pair_id {pid!r}"
        elif not who:
            reason = "missing participant"
        else:
            left, right = info.at[pid, "left_id"], info.at[pid, "right_id"]
            c = choice.lower()
            side = ("left" if c in ("left", "l") else "right" if c in ("right", "r")
                    else "left" if choice == left else "right" if choice == right else None)
            if side is None:
                reason = (f"bad choice {choice!r}: expected left, right, {left!r} or {right!r}")
            elif (who, pid) in seen:
                reason = f"duplicate response of {who} to {pid} (first one kept)"
            elif assigned is not None and (who, pid) not in assigned:
                reason = f"{who} was not assigned pair {pid}"
        if reason is not None:
            rejects.append({**rec, "row": n, "reason": reason})
            continue
        seen.add((who, pid))
        winner, loser = (left, right) if side == "left" else (right, left)
        valid.append((pid, who, winner, loser, side))
    valid_df = pd.DataFrame(valid, columns=["pair_id", "participant", "winner", "loser", "side"])
    rej_df = pd.DataFrame(rejects, columns=[*responses.columns, "row", "reason"])
    if len(rej_df):
        kinds = rej_df["reason"].str.extract(r"^(unknown pair_id|missing participant|bad choice|"
                                             r"duplicate response|.* was not assigned)")[0]
        counts = kinds.fillna("other").value_counts()
        log.warning("rejected %d of %d response rows: %s", len(rej_df), len(responses),
                    ", ".join(f"{v} x {k}" for k, v in counts.items()))
    return valid_df, rej_df


def win_scores(valid: pd.DataFrame, pairs: pd.DataFrame) -> pd.DataFrame:
    """Per image: shown, wins, win_rate and the paper's score (wins / max wins)."""
    ids = pd.Index(pd.unique(pd.concat([pairs["left_id"], pairs["right_id"]])), name="id")
    wins = valid["winner"].value_counts().reindex(ids, fill_value=0)
    shown = (valid["winner"].value_counts().add(valid["loser"].value_counts(), fill_value=0)
             .reindex(ids, fill_value=0).astype(int))
    top = wins.max()
    out = pd.DataFrame({"shown": shown, "wins": wins.astype(int)}, index=ids)
    out["win_rate"] = np.where(out["shown"] > 0, out["wins"] / out["shown"].clip(lower=1), np.nan)
    out["score"] = out["wins"] / top if top > 0 else 0.0
    return out


def _pair_counts(valid: pd.DataFrame, ids: pd.Index) -> tuple[np.ndarray, ...]:
    """Unique ordered comparisons as (i, j, wins of i over j, total i vs j)."""
    w = ids.get_indexer(valid["winner"])
    lo = ids.get_indexer(valid["loser"])
    a, b = np.minimum(w, lo), np.maximum(w, lo)
    df = pd.DataFrame({"a": a, "b": b, "a_won": (w == a).astype(int)})
    g = df.groupby(["a", "b"])["a_won"].agg(["sum", "count"]).reset_index()
    return (g["a"].to_numpy(), g["b"].to_numpy(), g["sum"].to_numpy(float),
            g["count"].to_numpy(float))


def _components(a: np.ndarray, b: np.ndarray, m: int) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
    return int(connected_components(graph, directed=False)[0])


def _bt_penalised(winner: np.ndarray, loser: np.ndarray, m: int, prior_sd: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """MAP strengths under N(0, prior_sd²) priors; (b, covariance).

    Minimises ``alpha * sum(b**2) - log L`` with ``alpha = 1 / (2 prior_sd²)`` (choix's
    ``opt_pairwise`` objective) by ``scipy.optimize.minimize(method="Newton-CG")`` with
    the gradient and Hessian in closed form over all judgements at once; the covariance is
    the inverse Hessian at the optimum (Laplace).  Judgements are summed per ordered pair
    first.  choix itself evaluates these terms in a Python loop per judgement: on a
    paper-sized study (22 500 judgements, 400 images, a loaded 2-core machine) 18 s
    against 2.9 s here, same optimum to 2e-6 (and the fixtures of
    tests/test_study_scoring.py to 1e-7).
    """
    from scipy.optimize import minimize
    from scipy.special import expit

    alpha = 0.5 / prior_sd**2
    # one term per ordered (winner, loser) pair, weighted by how often it was judged so
    pairs, count = np.unique(np.column_stack([winner, loser]), axis=0, return_counts=True)
    win, lose = pairs[:, 0], pairs[:, 1]

    def objective(b: np.ndarray) -> float:
        return float(alpha * b @ b + count @ np.logaddexp(0.0, b[lose] - b[win]))

    def gradient(b: np.ndarray) -> np.ndarray:
        q = count * expit(b[lose] - b[win])  # expected wins of the loser
        return 2 * alpha * b - np.bincount(win, q, m) + np.bincount(lose, q, m)

    def hessian(b: np.ndarray) -> np.ndarray:
        p = expit(b[win] - b[lose])
        w = count * p * (1 - p)
        h = np.zeros((m, m))
        np.add.at(h, (win, lose), -w)
        h += h.T
        h[np.diag_indices(m)] = np.bincount(win, w, m) + np.bincount(lose, w, m) + 2 * alpha
        return h

    res = minimize(objective, np.zeros(m), jac=gradient, hess=hessian, method="Newton-CG",
                   options={"xtol": 1e-12})
    if not res.success and np.abs(gradient(res.x)).max() > 1e-7 * max(1, len(winner)):
        raise ParameterError(f"Bradley-Terry fit did not converge: {res.message}")
    return res.x, np.linalg.inv(hessian(res.x))


def _bt_glm(a, b, wa, n, m: int, ref: int) -> tuple[np.ndarray, np.ndarray]:
    """Plain MLE as a binomial GLM (logit) without intercept, image ``ref`` fixed at 0."""
    import warnings

    import statsmodels.api as sm

    X = np.zeros((len(a), m))
    X[np.arange(len(a)), a] = 1.0
    X[np.arange(len(a)), b] = -1.0
    wins_of = np.bincount(a, wa, m) + np.bincount(b, n - wa, m)
    games = np.bincount(a, n, m) + np.bincount(b, n, m)
    extreme = np.flatnonzero((wins_of == 0) | (wins_of == games))
    if len(extreme):
        raise ParameterError(
            f"Bradley-Terry MLE (GLM) does not exist: {len(extreme)} image(s) won or lost every "
            "judgement (perfect separation); use the default penalised fit")
    keep = np.arange(m) != ref
    endog = np.column_stack([wa, n - wa])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            res = sm.GLM(endog, X[:, keep], family=sm.families.Binomial()).fit()
        except Exception as exc:  # noqa: BLE001 - separation / singular design
            raise ParameterError(
                "Bradley-Terry MLE (GLM) does not exist for these responses: some image won or "
                f"lost every judgement, or the comparison graph is disconnected ({exc}); use the "
                "default penalised fit") from None
    theta = np.zeros(m)
    theta[keep] = res.params
    cov = np.zeros((m, m))
    cov[np.ix_(keep, keep)] = res.cov_params()
    return theta, cov


def bradley_terry(
    valid: pd.DataFrame,
    ids: pd.Index | None = None,
    *,
    method: str = "penalised",
    prior_sd: float = 3.0,
    reference: str | None = None,
) -> pd.DataFrame:
    """Bradley–Terry strengths per image: bt_strength (centred log-odds), bt_se, bt_ci_low/high.

    Images without any judgement get NaN.  ``method`` is "penalised" (default; MAP under
    N(0, ``prior_sd``²) priors, scipy Newton-CG) or "glm" (plain MLE, statsmodels,
    ``reference`` image fixed at 0; default the first id).

    Examples
    --------
    >>> import pandas as pd
    >>> valid = pd.DataFrame({"winner": ["a"] * 3 + ["b"] * 2 + ["a", "c"],
    ...                       "loser": ["b"] * 3 + ["c"] * 2 + ["c", "a"]})
    >>> bt = bradley_terry(valid)
    >>> bt["bt_strength"].round(2).to_dict()
    {'a': 0.89, 'b': -0.18, 'c': -0.71}
    >>> bool((bt["bt_ci_low"] < bt["bt_strength"]).all())
    True
    """
    if ids is None:
        ids = pd.Index(pd.unique(pd.concat([valid["winner"], valid["loser"]])), name="id")
    judged = pd.Index(pd.unique(pd.concat([valid["winner"], valid["loser"]])))
    fit_ids = ids[ids.isin(judged)]
    m = len(fit_ids)
    out = pd.DataFrame(index=ids, columns=["bt_strength", "bt_se", "bt_ci_low", "bt_ci_high"],
                       dtype=float)
    if m < 2:
        return out
    a, b, wa, n = _pair_counts(valid, fit_ids)
    n_comp = _components(a, b, m)
    if n_comp > 1:
        log.warning("the comparison graph has %d disconnected parts: strengths are only "
                    "comparable within a part", n_comp)
    if method == "penalised":
        if not prior_sd > 0:
            raise ParameterError(f"prior_sd={prior_sd}: must be > 0")
        theta, cov = _bt_penalised(fit_ids.get_indexer(valid["winner"]),
                                   fit_ids.get_indexer(valid["loser"]), m, prior_sd)
    elif method == "glm":
        ref = 0 if reference is None else fit_ids.get_loc(reference)
        theta, cov = _bt_glm(a, b, wa, n, m, ref)
    else:
        raise ParameterError(f"Bradley-Terry method {method!r}: use 'penalised' or 'glm'")
    centre = np.eye(m) - 1.0 / m
    theta_c = centre @ theta
    se = np.sqrt(np.clip(np.diag(centre @ cov @ centre.T), 0, None))
    out.loc[fit_ids, "bt_strength"] = theta_c
    out.loc[fit_ids, "bt_se"] = se
    out.loc[fit_ids, "bt_ci_low"] = theta_c - Z95 * se
    out.loc[fit_ids, "bt_ci_high"] = theta_c + Z95 * se
    return out


def image_table(pairs: pd.DataFrame) -> pd.DataFrame:
    """id -> role, category, from the pairs table (where it has those columns)."""
    parts = []
    for side in ("left", "right"):
        cols = {f"{side}_id": "id"}
        for extra in ("role", "category"):
            if f"{side}_{extra}" in pairs.columns:
                cols[f"{side}_{extra}"] = extra
        parts.append(pairs[list(cols)].rename(columns=cols))
    return pd.concat(parts).drop_duplicates("id").set_index("id")


def score_responses(
    responses: pd.DataFrame,
    pairs: pd.DataFrame,
    *,
    assignments: pd.DataFrame | None = None,
    method: str = "penalised",
    prior_sd: float = 3.0,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(image scores, rejects): one row per image of the pairs table, best first.

    Parameters
    ----------
    responses : pandas.DataFrame
        ``pair_id``, ``participant``, ``choice`` (left, right or the chosen image's id).
    pairs : pandas.DataFrame
        The design's pairs (:func:`ptrmgeo.study.design.design_study`).
    assignments : pandas.DataFrame, optional
        If given, responses to pairs a participant was not assigned are rejected.
    method : {"penalised", "glm"}
        Bradley–Terry fit (:func:`bradley_terry`).
    prior_sd : float
        sd of the Gaussian prior on the log-strengths (penalised fit).

    Returns
    -------
    scores : pandas.DataFrame
        Per image: id, role, category, shown, wins, win_rate, score (wins / max wins),
        bt_strength, bt_se, bt_ci_low, bt_ci_high.
    rejects : pandas.DataFrame
        Every rejected response row with its 1-based ``row`` and a ``reason``.

    Examples
    --------
    >>> import pandas as pd
    >>> pairs = pd.DataFrame({"pair_id": ["p1", "p2", "p3"], "left_id": ["a", "b", "c"],
    ...                       "right_id": ["b", "c", "a"]})
    >>> responses = pd.DataFrame({"pair_id": ["p1", "p1", "p2", "p3", "p3", "p9"],
    ...                           "participant": ["u1", "u2", "u1", "u1", "u2", "u1"],
    ...                           "choice": ["left", "left", "right", "a", "right", "left"]})
    >>> scores, rejects = score_responses(responses, pairs)
    >>> scores[["id", "wins", "score"]].to_dict("list")
    {'id': ['a', 'c', 'b'], 'wins': [4, 1, 0], 'score': [1.0, 0.25, 0.0]}
    >>> rejects[["row", "reason"]].to_dict("records")
    [{'row': 6, 'reason': "unknown pair_id 'p9'"}]
    """
    valid, rejects = clean_responses(responses, pairs, assignments)
    if valid.empty:
        raise ParameterError("no valid responses to score (all rows rejected or none given)")
    wins = win_scores(valid, pairs)
    bt = bradley_terry(valid, wins.index, method=method, prior_sd=prior_sd)
    table = image_table(pairs).reindex(wins.index).join(wins).join(bt)
    table = table.sort_values(["score", "bt_strength"], ascending=False, kind="mergesort")
    return table.reset_index(), rejects
