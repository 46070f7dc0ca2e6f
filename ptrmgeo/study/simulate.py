"""Simulated participants: 2AFC choices drawn from known latent realism values.

Each image has a latent realism v (any real scale; the paper's per-category scores are
a convenient choice).  A participant shown (left, right) picks left with

- Bradley–Terry: P = 1 / (1 + exp(-(v_left - v_right) / scale))
- Thurstone (case V): P = Phi((v_left - v_right) / (scale * sqrt(2)))

optionally with a per-participant bias towards the left image (``left_bias`` log-odds sd).
Seeded, so a simulated study is reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from scipy.special import expit, ndtr

from ptrmgeo.errors import ParameterError

#: measured per-category perception scores of the paper (E1/E2, spec ptrm.md §5)
PAPER_CATEGORY_SCORES: dict[str, float] = {
    "RG": 0.61, "RF": 0.78, "RA": 0.75, "RS": 0.73, "RC": 0.69,
    "ST": 0.50, "SP": 0.35, "SF": 0.40, "SM": 0.35, "SC": 0.24, "SR": 0.02,
    "R2S": 0.67, "S2R": 0.38,
}


def latent_by_category(
    catalog: pd.DataFrame, means: Mapping[str, float], *, sd: float = 0.05, seed: int = 0
) -> pd.Series:
    """Latent realism per image id: its category's mean plus N(0, sd²) image noise.

    Examples
    --------
    >>> import pandas as pd
    >>> cat = pd.DataFrame({"id": ["a", "b", "c"], "category": ["RF", "RF", "SP"]})
    >>> latent_by_category(cat, {"RF": 0.8, "SP": 0.3}, sd=0.0).to_dict()
    {'a': 0.8, 'b': 0.8, 'c': 0.3}
    """
    missing = sorted(set(catalog["category"].astype(str)) - set(means))
    if missing:
        raise ParameterError(f"no latent mean for category/ies {', '.join(missing)}")
    rng = np.random.default_rng([seed, 2])
    base = catalog["category"].astype(str).map(means).to_numpy(float)
    return pd.Series(base + rng.normal(0.0, sd, len(catalog)), index=catalog["id"].to_numpy(),
                     name="latent")


def simulate_responses(
    pairs: pd.DataFrame,
    assignments: pd.DataFrame,
    latent: Mapping[str, float] | pd.Series,
    *,
    model: str = "bradley-terry",
    scale: float = 0.1,
    left_bias: float = 0.0,
    seed: int = 0,
) -> pd.DataFrame:
    """One response per assignment row: pair_id, participant, choice (left|right).

    ``model``: ``"bradley-terry"`` or ``"thurstone"`` (see the module docstring);
    ``scale``: judgement noise on the latent scale; ``left_bias``: sd of each
    participant's log-odds bias towards the left image; seeded.

    Examples
    --------
    >>> import pandas as pd
    >>> pairs = pd.DataFrame({"pair_id": ["p1"], "left_id": ["a"], "right_id": ["b"]})
    >>> assign = pd.DataFrame({"participant": [f"u{i}" for i in range(200)], "pair_id": "p1"})
    >>> resp = simulate_responses(pairs, assign, {"a": 0.8, "b": 0.3}, scale=0.25)
    >>> round(float((resp["choice"] == "left").mean()), 1)  # sigmoid(0.5 / 0.25) = 0.88
    0.9
    """
    if scale <= 0:
        raise ParameterError(f"scale={scale}: must be > 0")
    lat = pd.Series(latent, dtype=float)
    info = pairs.set_index("pair_id").loc[assignments["pair_id"], ["left_id", "right_id"]]
    missing = sorted(set(info["left_id"]).union(info["right_id"]) - set(lat.index))
    if missing:
        raise ParameterError(f"no latent value for image(s) {', '.join(missing[:5])}")
    diff = lat.loc[info["left_id"]].to_numpy() - lat.loc[info["right_id"]].to_numpy()
    rng = np.random.default_rng([seed, 3])
    people = pd.Index(pd.unique(assignments["participant"]))
    bias = rng.normal(0.0, left_bias, len(people)) if left_bias > 0 else np.zeros(len(people))
    b = bias[people.get_indexer(assignments["participant"])]
    if model in ("bradley-terry", "bt"):
        p_left = expit(diff / scale + b)
    elif model == "thurstone":
        p_left = ndtr(diff / (scale * math.sqrt(2.0)) + b)
    else:
        raise ParameterError(f"model {model!r}: use 'bradley-terry' or 'thurstone'")
    left = rng.random(len(diff)) < p_left
    return pd.DataFrame({
        "pair_id": assignments["pair_id"].to_numpy(),
        "participant": assignments["participant"].to_numpy(),
        "choice": np.where(left, "left", "right"),
    })
