"""Training windows for the realism model: class fractions of real and synthetic terrain.

Real: the bundled DEMs whose native cells are <= ~235 m (as for the presets' reference,
see :mod:`ptrmgeo.ptrm.reference`), prepared to 200 m with
:func:`ptrmgeo.ptrm.prepare.prepare_dem`, forms computed once on the whole prepared DEM,
then cut into ``window`` x ``window`` cell windows every ``step`` cells.  A DEM smaller
than one window but at least ``min_side`` cells on each side gives one window (itself).
Windows with less than ``min_valid`` valid (non-NULL) cells are dropped, so sea (masked)
and nodata never count.  Synthetic: every generator of :func:`ptrmgeo.synth.api.synth`
at several seeds, coastal erosion with its sea masked at the generator's sea level.

Every window carries a ``group``: the source DEM for real terrain, ``seed-<s>`` for
synthetic terrain (the eroded kinds start from the SP terrain of the same seed, so all
kinds of one seed form one group).
"""

from __future__ import annotations

import hashlib
import json
import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.forms import PAPER_ORDER, PAPER_ORDER_CODES
from ptrmgeo.ptrm.model import DEFAULT_GEOMORPHON, frac_col

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[2]
BUNDLED_DEMS = REPO / "catalogs" / "dems"

#: bundled real DEMs used for training: file -> (id, category, sea level or None).
#: Left out: the ~930 m DEMs (Luxembourg, Rhine) and the 3.7 km Salish Sea grid (they
#: would be upsampled 4-18x to 200 m: interpolation, not terrain), and the DEMs with
#: fewer than ``min_side`` cells per side at 200 m (Mongon, West Bijou, Maunga Whau).
REAL_DEMS: dict[str, tuple[str, str, float | None]] = {
    "N42E001.hgt": ("pyrenees_andorra", "RG", None),
    "N49E011.hgt.zip": ("franconia_nuremberg", "RF", None),
    "srtm3_N27E088_kangchenjunga.tif": ("kangchenjunga", "RG", None),
    "mapzen_rmnp_colorado.tif": ("rocky_mountain_np", "RG", None),
    "srtmgl3_boulder_creek_colorado.tif": ("boulder_creek", "RG", None),
    "srtm30m_bigtujunga_utm11.tif": ("big_tujunga", "RF", None),
    "srtm3_jacksboro_fault_tennessee.tif": ("jacksboro_fault", "RF", None),
    "hydrosheds3_dfw_texas.tif": ("dallas_fort_worth", "plain", None),
}
SYNTH_KINDS: tuple[str, ...] = ("SP", "SR", "SM", "ST", "SF", "SC")
#: extra negative: i.i.d. Gaussian white noise (not a terrain generator, the simplest fake).
#: Without it the linear model extrapolates "more valleys and ridges = more real" and
#: scores white noise 0.6-1.0 (measured on realism-v1 trained without it).
WHITE_NOISE = "XN"
#: white-noise standard deviations (m), by seed (cycled): relief matters through ``flat``
WHITE_NOISE_SD: tuple[float, ...] = (5.0, 20.0, 50.0, 200.0, 500.0)


@dataclass
class CorpusSpec:
    """How the training windows are made (all of it is recorded in the model file)."""

    target_res: float = 200.0  #: metres per cell
    window: int = 128  #: window side in cells
    step: int = 64  #: window spacing in cells (real DEMs)
    synth_step: int = 128  #: window spacing in cells (synthetic DEMs)
    min_side: int = 64  #: smallest DEM side (cells) that still gives one window
    min_valid: float = 0.5  #: least valid share of a window's cells
    synth_size: int = 512  #: synthetic DEM side in cells
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  #: synthetic seeds per kind
    kinds: tuple[str, ...] = (*SYNTH_KINDS, WHITE_NOISE)
    searches: tuple[int, ...] = (3, 10)  #: geomorphon search radii (cells) to compute
    real: dict[str, tuple[str, str, float | None]] = field(default_factory=lambda: dict(REAL_DEMS))
    dems: str = str(BUNDLED_DEMS)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able record (paths relative to the repository where possible)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["seeds"] = list(self.seeds)
        d["kinds"] = list(self.kinds)
        d["searches"] = list(self.searches)
        d["real"] = {k: list(v) for k, v in self.real.items()}
        try:
            d["dems"] = str(Path(self.dems).resolve().relative_to(REPO))
        except ValueError:
            pass
        return d


def window_fractions(
    forms: np.ndarray, window: int, step: int, *, min_valid: float, min_side: int
) -> list[tuple[int, int, int, np.ndarray]]:
    """(row0, col0, n_valid, fractions in paper order) of every window of a forms array.

    A forms array smaller than ``window`` on a side but at least ``min_side`` there is
    taken whole (one window).  Windows with fewer than ``min_valid`` valid cells are left out.
    """
    ny, nx = forms.shape
    if ny < min_side or nx < min_side:
        return []
    wy, wx = min(window, ny), min(window, nx)
    out = []
    for r in range(0, ny - wy + 1, step):
        for c in range(0, nx - wx + 1, step):
            block = forms[r : r + wy, c : c + wx].ravel()
            counts = np.bincount(block.astype(np.int64), minlength=11)[1:11]
            n = int(counts.sum())
            if n < min_valid * wy * wx or n == 0:
                continue
            frac = np.array([counts[code - 1] for code in PAPER_ORDER_CODES], dtype=float) / n
            out.append((r, c, n, frac))
    return out


def _forms(dem: xr.DataArray, search: int) -> np.ndarray:
    from ptrmgeo.geomorphon.api import geomorphons

    params = {**DEFAULT_GEOMORPHON, "search": int(search)}
    return np.asarray(geomorphons(dem, outputs=("forms",), **params).values)


def _sea_level(dem: xr.DataArray) -> float | None:
    try:
        level = json.loads(dem.attrs.get("params", "{}")).get("sea_level_m")
    except (TypeError, ValueError):
        return None
    return None if level is None else float(level)


def prepared_real(spec: CorpusSpec, name: str) -> xr.DataArray:
    """A bundled real DEM at ``spec.target_res`` (sea masked where its entry says)."""
    from ptrmgeo.io.dem import open_dem
    from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem

    _, _, sea = spec.real[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        return prepare_dem(open_dem(str(Path(spec.dems) / name)), target_res=spec.target_res,
                           sea_level=sea, min_cells=spec.min_side)


def prepared_synth(spec: CorpusSpec, kind: str, seed: int) -> xr.DataArray:
    """One synthetic DEM of the corpus (its generator's sea masked, if it has one)."""
    from ptrmgeo.ptrm.prepare import mask_sea
    from ptrmgeo.synth.api import synth

    if kind == WHITE_NOISE:
        return white_noise(spec.synth_size, spec.target_res, seed)
    dem = synth(kind, size=spec.synth_size, cell=spec.target_res, seed=int(seed))
    return mask_sea(dem, _sea_level(dem))


def white_noise(size: int, cell: float, seed: int) -> xr.DataArray:
    """i.i.d. Gaussian heights (sd from :data:`WHITE_NOISE_SD` by seed) around 1000 m."""
    from ptrmgeo.synth.grid import to_dataarray

    sd = WHITE_NOISE_SD[int(seed) % len(WHITE_NOISE_SD)]
    rng = np.random.default_rng([int(seed), 7919])
    z = (1000.0 + sd * rng.standard_normal((size, size))).astype(np.float32)
    return to_dataarray(z, float(cell), kind=WHITE_NOISE, seed=int(seed),
                        params={"sd_m": sd}, relief=(float(z.min()), float(z.max())))


def _rows(dem: xr.DataArray, spec: CorpusSpec, step: int, meta: dict[str, Any]) -> list[dict]:
    per_search = {s: window_fractions(_forms(dem, s), spec.window, step,
                                      min_valid=spec.min_valid, min_side=spec.min_side)
                  for s in spec.searches}
    # keep the windows every search radius kept (their NULL borders differ)
    keys = set.intersection(*({(r, c) for r, c, _, _ in w} for w in per_search.values()))
    rows = []
    for s, wins in per_search.items():
        for r, c, n, frac in wins:
            if (r, c) not in keys:
                continue
            rows.append({**meta, "search": s, "row0": r, "col0": c, "n_valid": n,
                         **{frac_col(k): float(v) for k, v in zip(PAPER_ORDER, frac,
                                                                  strict=True)}})
    return rows


def build_corpus(spec: CorpusSpec | None = None) -> pd.DataFrame:
    """One row per (window, search radius): id, group, category, real (1/0), fractions.

    Columns: ``dem``, ``group``, ``category``, ``real``, ``search``, ``row0``, ``col0``,
    ``n_valid``, ``frac_<class>`` (paper order), ``sha256`` of the DEM's heights.
    """
    spec = spec or CorpusSpec()
    if not spec.real or not spec.kinds or not spec.seeds:
        raise ParameterError("realism corpus needs real DEMs, synthetic kinds and seeds")
    rows: list[dict] = []
    for name, (dem_id, cat, _) in spec.real.items():
        dem = prepared_real(spec, name)
        meta = {"dem": dem_id, "group": dem_id, "category": cat, "real": 1,
                "sha256": _hash(dem)}
        got = _rows(dem, spec, spec.step, meta)
        log.info("real %s: %d x %d cells, %d windows", dem_id, dem.shape[1], dem.shape[0],
                 len(got) // len(spec.searches))
        rows += got
    for kind in spec.kinds:
        for seed in spec.seeds:
            dem = prepared_synth(spec, kind, seed)
            meta = {"dem": f"{kind}-{seed}", "group": f"seed-{seed}", "category": kind,
                    "real": 0, "sha256": _hash(dem)}
            rows += _rows(dem, spec, spec.synth_step, meta)
        log.info("synthetic %s: %d seeds", kind, len(spec.seeds))
    return pd.DataFrame(rows)


def _hash(dem: xr.DataArray) -> str:
    values = np.ascontiguousarray(dem.values, dtype=np.float32)
    return hashlib.sha256(values.tobytes()).hexdigest()[:16]


def fractions_of(corpus: pd.DataFrame, search: int) -> tuple[np.ndarray, pd.DataFrame]:
    """(n, 10) fractions (paper order) and the matching rows, for one search radius."""
    sub = corpus[corpus["search"] == search].reset_index(drop=True)
    return sub[[frac_col(n) for n in PAPER_ORDER]].to_numpy(dtype=float), sub


def real_windows(spec: CorpusSpec | None, names: Sequence[str] | None = None) -> dict:
    """Prepared real DEMs by id (for tests and figures)."""
    spec = spec or CorpusSpec()
    return {spec.real[n][0]: prepared_real(spec, n) for n in (names or spec.real)}
