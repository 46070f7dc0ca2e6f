"""``evaluate()``: judge sets of generated height maps against real terrain.

Per DEM: realism (and typicality, when the model has it), the nearest real terrain type and
DEMs, the diagnosis, the physical measures and which of them lie outside the real range of
the matched type.  Per set: the energy distance to the real DEMs of its matched type, with
a bootstrap interval; two sets are compared and the difference called significant or not
(:mod:`ptrmgeo.evaluate.stats`).  A file that cannot be read or scored is a row with its
status and reason; the batch goes on.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError, PtrmgeoError
from ptrmgeo.evaluate import features as F
from ptrmgeo.evaluate import stats
from ptrmgeo.evaluate.inputs import expand_inputs, load_height_map
from ptrmgeo.evaluate.reference import load_reference

log = logging.getLogger(__name__)

#: measures whose real range is checked per DEM (name, words, decimals)
CHECKED = (("valley_share", "valley share", 3), ("closed_depression_share",
           "closed depressions", 3), ("concavity", "concavity θ", 2),
           ("drainage_density", "drainage density", 2),
           ("slope_at_matched_relief", "slope at 700 m relief", 1),
           ("hypsometric_integral", "hypsometric integral", 2),
           ("spectral_slope", "spectral slope", 2))
#: nearest real DEMs listed per DEM
N_NEAREST = 3


@dataclass
class Evaluation:
    """What :func:`evaluate` found: one row per DEM, per set, per comparison."""

    dems: pd.DataFrame
    sets: pd.DataFrame
    comparisons: pd.DataFrame
    reference: pd.DataFrame
    vectors: dict[str, np.ndarray] = field(default_factory=dict)  #: by set, ok DEMs only
    ref_vectors: np.ndarray | None = None


def _type_mask(ref: pd.DataFrame, terrain: str) -> np.ndarray:
    mask = (ref["terrain"] == terrain).to_numpy()
    return mask if mask.sum() >= 2 else np.ones(len(ref), bool)


def real_ranges(ref: pd.DataFrame, terrain: str | None) -> dict[str, tuple[float, float]]:
    """Per checked measure the real range: min–max over the type's DEMs when it has at
    least 3, else the 5–95 percentiles over every real DEM."""
    sub = ref[ref["terrain"] == terrain] if terrain is not None else ref.iloc[:0]
    out = {}
    for name, _, _ in CHECKED:
        v = (sub if len(sub) >= 3 else ref)[name].to_numpy(float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            continue
        out[name] = ((float(v.min()), float(v.max())) if len(sub) >= 3
                     else tuple(float(q) for q in np.percentile(v, [5, 95])))
    return out


def physical_verdict(row: dict[str, Any], ranges: dict[str, tuple[float, float]]) -> str:
    """"valley share 0.330 above real 0.026–0.197; ..." for the measures outside the range."""
    parts = []
    for name, words, nd in CHECKED:
        v = row.get(name)
        if name not in ranges or v is None or not math.isfinite(v):
            continue
        lo, hi = ranges[name]
        if v < lo or v > hi:
            parts.append(f"{words} {v:.{nd}f} {'above' if v > hi else 'below'} real "
                         f"{lo:.{nd}f}–{hi:.{nd}f}")
    return "; ".join(parts) if parts else "every measure inside the real range"


def _score_file(path: Path, cell_size: Any, z_scale: float, model: Any) -> dict[str, Any]:
    try:
        dem = load_height_map(path, cell_size=cell_size, z_scale=z_scale)
        return {"status": "ok", "reason": "", **F.describe(dem, model=model)}
    except F.ConstantInput as exc:
        return {"status": "constant", "reason": str(exc)}
    except OutOfScaleError as exc:
        return {"status": "out_of_scale", "reason": str(exc)}
    except PtrmgeoError as exc:
        return {"status": "error", "reason": str(exc)}
    except (OSError, ValueError, RuntimeError) as exc:  # a broken file must not stop the batch
        return {"status": "error", "reason": f"{path}: {type(exc).__name__}: {exc}"}


def evaluate(
    inputs: list[str | Path],
    *,
    reference: str | Path = "catalog",
    terrain: str | None = None,
    cell_size: float | str | None = None,
    z_scale: float = 1.0,
    compare: list[tuple[str, str]] | None = None,
    model: Any = None,
    n_boot: int = 1000,
    seed: int = 0,
) -> Evaluation:
    """Evaluate generated height maps (files or folders; a folder is a set, named after it).

    ``reference``: ``"catalog"`` or a folder of real DEMs (:mod:`ptrmgeo.evaluate.reference`).
    ``terrain``: compare every set with this real terrain type instead of its matched one.
    ``cell_size`` (m, or "30m") and ``z_scale`` (m per unit) for bare height maps (PNG,
    ``.npy``, rasters without CRS).  ``compare``: pairs of set names to test; by default
    the two sets when there are exactly two.
    """
    if not inputs:
        raise ParameterError("evaluate: give at least one height map or folder")
    files = expand_inputs(list(inputs))
    ref = load_reference(reference, model=model)
    if terrain is not None and terrain not in set(ref["terrain"]):
        raise ParameterError(f"terrain type {terrain!r} is not in the reference; known: "
                             f"{sorted(set(ref['terrain']))}")
    cols = F.vector_columns(ref.columns)
    scaler = F.standardizer(ref, cols)
    ref_x = F.standardize(ref, cols, scaler)
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    for i, (set_name, path) in enumerate(files, 1):
        row = {"set": set_name, "file": str(path), "name": path.name,
               **_score_file(path, cell_size, z_scale, model)}
        rows.append(row)
        rate = i / max(time.monotonic() - t0, 1e-9)
        log.info("evaluate [%s] %d/%d %s: %s%s (%.2f DEMs/s)",
                 _bar(i, len(files)), i, len(files), path.name, row["status"],
                 f", realism {row['realism']:.2f}" if row["status"] == "ok" else
                 f" ({row['reason']})", rate)
    dems = pd.DataFrame(rows)
    vectors: dict[str, list[np.ndarray]] = {}
    nearest_type, nearest_ids, nearest_d, verdicts = [], [], [], []
    for _, r in dems.iterrows():
        if r["status"] != "ok" or any(c not in r for c in cols):
            nearest_type.append(None)
            nearest_ids.append("")
            nearest_d.append(math.nan)
            verdicts.append("")
            continue
        x = F.standardize(pd.DataFrame([r]), cols, scaler)[0]
        d = np.sqrt(((ref_x - x) ** 2).sum(1))
        order = np.argsort(d, kind="stable")[:N_NEAREST]
        nearest_type.append(str(ref["terrain"].iloc[order[0]]))
        nearest_ids.append(", ".join(f"{ref['id'].iloc[j]} ({ref['terrain'].iloc[j]}, "
                                     f"{d[j]:.2f})" for j in order))
        nearest_d.append(float(d[order[0]]))
        verdicts.append(physical_verdict(r.to_dict(), real_ranges(ref, terrain or
                                                                  nearest_type[-1])))
        vectors.setdefault(r["set"], []).append(x)
    dems["nearest_terrain"] = nearest_type
    dems["nearest_real"] = nearest_ids
    dems["nearest_distance"] = nearest_d
    dems["physical"] = verdicts
    vec = {k: np.asarray(v) for k, v in vectors.items()}
    sets = _sets(dems, vec, ref, ref_x, terrain, n_boot, seed)
    pairs = compare if compare is not None else (
        [tuple(sets["set"].iloc[:2])] if len(sets) == 2 else [])
    comps = _comparisons(pairs, sets, vec, ref, ref_x, terrain, n_boot, seed)
    return Evaluation(dems, sets, comps, ref, vec, ref_x)


def _bar(i: int, n: int, width: int = 20) -> str:
    k = int(round(width * i / max(n, 1)))
    return "#" * k + "." * (width - k)


def _sets(dems: pd.DataFrame, vec: dict[str, np.ndarray], ref: pd.DataFrame,
          ref_x: np.ndarray, terrain: str | None, n_boot: int, seed: int) -> pd.DataFrame:
    out = []
    for name, group in dems.groupby("set", sort=False):
        ok = group[group["status"] == "ok"]
        row: dict[str, Any] = {"set": name, "dems": len(group), "scored": len(ok),
                               "failed": int((group["status"] != "ok").sum())}
        if len(ok):
            counts = Counter(ok["nearest_terrain"])
            matched = terrain or counts.most_common(1)[0][0]
            mask = _type_mask(ref, matched)
            row.update({"matched_terrain": matched, "reference_dems": int(mask.sum()),
                        "realism_mean": float(ok["realism"].mean()),
                        "realism_min": float(ok["realism"].min()),
                        "realism_max": float(ok["realism"].max())})
            typ = pd.to_numeric(ok["typicality"], errors="coerce")
            row["typicality_mean"] = float(typ.mean()) if typ.notna().any() else None
            for key, sub in (("", ref_x[mask]), ("_all", ref_x)):
                iv = stats.bootstrap_distance(vec[name], sub, n_boot=n_boot, seed=seed)
                row.update({f"energy{key}": iv.value, f"energy{key}_lo": iv.lo,
                            f"energy{key}_hi": iv.hi})
            for m in ("valley_share", "closed_depression_share", "concavity",
                      "slope_at_matched_relief", "hypsometric_integral", "spectral_slope"):
                row[f"{m}_mean"] = float(pd.to_numeric(ok[m], errors="coerce").mean())
        out.append(row)
    return pd.DataFrame(out)


def _comparisons(pairs: list[tuple[str, str]], sets: pd.DataFrame,
                 vec: dict[str, np.ndarray], ref: pd.DataFrame, ref_x: np.ndarray,
                 terrain: str | None, n_boot: int, seed: int) -> pd.DataFrame:
    rows = []
    for a, b in pairs:
        for s in (a, b):
            if s not in set(sets["set"]):
                raise ParameterError(f"compare: no set {s!r}; sets: {list(sets['set'])}")
        if len(vec.get(a, ())) < 2 or len(vec.get(b, ())) < 2:
            rows.append({"a": a, "b": b, "verdict": "not compared: fewer than 2 scored DEMs"})
            continue
        matched = terrain or sets.set_index("set").loc[a, "matched_terrain"]
        mask = _type_mask(ref, matched)
        c = stats.compare(vec[a], vec[b], ref_x[mask], n_boot=n_boot, seed=seed)
        p_text = (f"p < {1 / n_boot:.2g}" if c.p_value == 0 else f"p = {c.p_value:.3f}")
        verdict = (f"{a if c.better == 'A' else b} is closer to real {matched} terrain "
                   f"(significant, {p_text})" if c.significant else
                   f"no significant difference ({p_text})")
        rows.append({"a": a, "b": b, "terrain": matched, "energy_diff": c.diff.value,
                     "diff_lo": c.diff.lo, "diff_hi": c.diff.hi, "p_value": c.p_value,
                     "significant": c.significant, "verdict": verdict})
    return pd.DataFrame(rows)


def check_inputs(inputs: list[str | Path]) -> list[str]:
    """The inputs with glob patterns expanded (``'generated/*.tif'``, as a shell would:
    quoted, or on a shell that does not expand them); InputError early when no name is a
    file or folder."""
    import glob

    expanded: list[str] = []
    for p in inputs:
        hits = [] if Path(p).exists() or not glob.has_magic(str(p)) else sorted(glob.glob(str(p)))
        expanded += hits or [str(p)]
    missing = [p for p in expanded if not Path(p).exists()]
    if missing and len(missing) == len(expanded):
        raise InputError(f"no such files or folders: {', '.join(missing)}")
    return expanded
