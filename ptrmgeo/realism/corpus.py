"""Training windows for the realism model: geomorphon class counts of real and fake terrain.

**Real**: every usable DEM of ``../shared/data/real`` and ``real2`` listed in
``corpus_real.csv`` beside this module (file, folder, region group, terrain type, sha256;
46 rows, 40 used: the 6 others are out of scale or too small, with the reason).  Files are
read at training time and checked against their sha256 (a missing or changed file is one
:class:`ptrmgeo.errors.InputError` naming the entry).  Each DEM is prepared as for scoring
(:func:`ptrmgeo.ptrm.prepare.prepare_dem`: 200 m, sea masked by default), forms are
computed once on the whole prepared DEM per search radius, then cut into ``window`` x
``window`` cell windows every ``step`` cells (a DEM smaller than a window but at least
``min_side`` cells a side gives one window: itself).  Windows with less than ``min_valid``
valid cells are dropped, so sea and voids never count.

**Fake**: every generator of :func:`ptrmgeo.synth.api.synth` at ``seeds``, with its
parameters and relief drawn per seed over their ranges (:func:`synth_recipe`), plus three
simple fakes that are not terrain generators: i.i.d. Gaussian white noise (``XN``), white
noise smoothed by a Gaussian kernel (``XB``) and a tilted plane with one broad dome or
basin on it and faint noise (``XP``; without it a plane of pure slope scored 0.5).

Every window row holds, per search radius ``S``: the count of each class
(``n_<class>@searchS``), the count of horizontally or vertically adjacent cell pairs
inside the window whose two cells are of that class (``pair_<class>@searchS``) and the
number of valid adjacent pairs (``pairs@searchS``) - all additive over cells, so a window
map can compute them from integral images.  ``scope`` is ``"window"`` or ``"dem"`` (the
whole DEM, as ``ptrmgeo score`` sees it).  ``group`` is the region group for real DEMs and
``seed-<s>`` for fakes (the eroded kinds start from the SP terrain of the same seed).
"""

from __future__ import annotations

import csv
import hashlib
import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER, PAPER_ORDER_CODES
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.adjacency import pair_counts
from ptrmgeo.ptrm.histogram import form_counts
from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem
from ptrmgeo.ptrm.reference import synth_sea_level
from ptrmgeo.ptrm.terrain import (
    NAMES,
    TerrainFeatureError,
    TerrainSample,
    col,
    dem_terrain_features,
)
from ptrmgeo.realdata import data_root
from ptrmgeo.synth import constructions
from ptrmgeo.synth.api import KINDS, synth
from ptrmgeo.synth.grid import to_dataarray
from ptrmgeo.synth.lem import LEGACY_LEM_PARAMS
from ptrmgeo.synth.relief import PRESETS

log = logging.getLogger(__name__)

#: the real-DEM table: file, folder, dem, region, terrain, use, reason, sha256, ...
REAL_TABLE = Path(str(resources.files("ptrmgeo.realism") / "corpus_real.csv"))
#: terrain generators (ptrmgeo.synth) and simple noises
SYNTH_KINDS: tuple[str, ...] = ("SP", "SR", "SM", "ST", "SF", "SC")
NOISE_KINDS: tuple[str, ...] = ("XN", "XB", "XP")
#: further fake families (:mod:`ptrmgeo.synth.constructions`): generated, then transforms
#: of real DEMs
FAMILY_KINDS: tuple[str, ...] = ("YS", "YC", "YW", "YD", "YG", "YF", "YL")
TRANSFORM_KINDS: tuple[str, ...] = ("YT", "YI")
#: fakes built from noise alone (no erosion): the targets of issue 14 are set on these
#: (XP, a plane with a dome, is left out: it is too easy and would flatter the AUC)
NOISE_BASED: tuple[str, ...] = ("SP", "SR", "SM", "XN", "XB")
ERODED: tuple[str, ...] = ("ST", "SF", "SC")
#: relief presets (m, top minus bottom) the fakes cycle through by seed
RELIEF_PRESETS: tuple[float, ...] = (150.0, 600.0, 1500.0, 3000.0)
#: the landscape-evolution parameters the recipe does not draw: given explicitly at the
#: values the shipped models' fakes were made with (:data:`ptrmgeo.synth.lem.
#: LEGACY_LEM_PARAMS`, the defaults before issue 28), so that a new generator default does
#: not change the training fakes
TRAINING_LEM_FIXED: tuple[str, ...] = ("uplift", "n", "flow_exponent", "duration", "steps",
                                       "init_relief")
#: ST's share of the excess drop moved per thermal iteration in the shipped models' fakes
TRAINING_TALUS_RATE = 0.5


@dataclass(frozen=True)
class RealEntry:
    """One row of ``corpus_real.csv``."""

    file: str
    folder: str
    dem: str
    region: str
    terrain: str
    use: bool
    reason: str
    sha256: str

    def path(self, root: str | Path | None = None) -> Path:
        """Where the file is read from."""
        return data_root(root) / self.folder / self.file


def real_entries(table: str | Path = REAL_TABLE, *, used_only: bool = True) -> list[RealEntry]:
    """The rows of the real-DEM table (only those used for training by default)."""
    table = Path(table)
    try:
        with table.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise InputError(f"{table}: cannot read the real-DEM table ({exc})") from exc
    need = ("file", "folder", "dem", "region", "terrain", "use", "sha256")
    out = []
    for i, r in enumerate(rows, start=2):
        missing = [k for k in need if k not in r]
        if missing:
            raise InputError(f"{table}: line {i} lacks columns {missing}")
        e = RealEntry(file=r["file"], folder=r["folder"], dem=r["dem"], region=r["region"],
                      terrain=r["terrain"], use=r["use"].strip().lower() == "yes",
                      reason=r.get("reason", ""), sha256=r["sha256"].strip().lower())
        if e.use or not used_only:
            out.append(e)
    return out


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_entry(entry: RealEntry, root: str | Path | None = None) -> Path:
    """The entry's file, after checking that it exists and has the recorded sha256.

    Raises :class:`InputError` naming the entry when the file is missing or its bytes
    differ (a corrupt or replaced copy).
    """
    path = entry.path(root)
    if not path.is_file():
        raise InputError(f"realism corpus entry {entry.dem!r}: {path} not found (the real DEMs "
                         f"are read from {data_root(root)}; set PTRMGEO_REAL_DATA or --data)")
    got = sha256_file(path)
    if got != entry.sha256:
        raise InputError(f"realism corpus entry {entry.dem!r}: {path} has sha256 {got[:16]}..., "
                         f"expected {entry.sha256[:16]}... (corrupt or a different file)")
    return path


def check_corpus(root: str | Path | None = None, table: str | Path = REAL_TABLE) -> Path:
    """The data folder, after checking that it holds every used DEM of the corpus table.

    Raises one :class:`InputError` saying how many DEMs are missing where, and where the
    corpus is looked for (``root``, $PTRMGEO_REAL_DATA, ``../shared/data``); their bytes
    are checked later, as each is read (:func:`check_entry`).
    """
    folder = data_root(root)
    entries = real_entries(table)
    missing = [e for e in entries if not e.path(root).is_file()]
    if missing:
        first = missing[0]
        raise InputError(
            f"training needs the real corpus of {Path(table).name} ({len(entries)} DEMs in "
            f"real/ and real2/): {len(missing)} of them are not under {folder} (e.g. "
            f"{first.folder}/{first.file}). It is read from --data DIR, else "
            "$PTRMGEO_REAL_DATA, else ../shared/data of the working directory (the project's "
            "shared data: run from the root of a checkout beside shared/). The DEMs bundled "
            "in catalogs/dems are too few to train on; the shipped model needs no training.")
    return folder


@dataclass
class CorpusSpec:
    """How the training windows are made (recorded in the model file, except the cache)."""

    target_res: float = 200.0  #: metres per cell
    window: int = 128  #: window side in cells (25.6 km)
    step: int = 64  #: window spacing in cells (real DEMs)
    synth_step: int = 128  #: window spacing in cells (synthetic DEMs)
    min_side: int = 64  #: smallest DEM side (cells) that still gives one window
    min_valid: float = 0.5  #: least valid share of a window's cells
    synth_size: int = 512  #: synthetic DEM side in cells
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4, 5)  #: synthetic seeds per kind
    kinds: tuple[str, ...] = (*SYNTH_KINDS, *NOISE_KINDS)
    searches: tuple[int, ...] = (3, 10, 20)  #: geomorphon search radii (cells) computed
    dems: tuple[str, ...] | None = None  #: real DEM ids to use (None: every used entry)
    table: str = str(REAL_TABLE)
    data_root: str | None = None  #: None: $PTRMGEO_REAL_DATA or ../shared/data
    cache_dir: str | None = field(default=None, compare=False)  #: forms cache (development)
    #: also compute the height-based terrain features (:mod:`ptrmgeo.ptrm.terrain`)
    terrain: bool = False
    #: a whole DEM's terrain features: the median over this many windows of it
    #: (:class:`ptrmgeo.ptrm.terrain.TerrainSample`; 0: from the whole DEM)
    terrain_windows: int = 4

    def entries(self) -> list[RealEntry]:
        """The real DEMs of this corpus."""
        entries = real_entries(self.table)
        if self.dems is not None:
            known = {e.dem for e in entries}
            bad = sorted(set(self.dems) - known)
            if bad:
                raise ParameterError(f"unknown real DEM ids {bad}; known: {sorted(known)}")
            entries = [e for e in entries if e.dem in self.dems]
        return entries

    def terrain_sample(self) -> TerrainSample | None:
        """How the whole-DEM rows (and the model's scores of whole DEMs) take their terrain
        features: windows of the training size."""
        if not self.terrain_windows:
            return None
        return TerrainSample(window=self.window, windows=self.terrain_windows,
                             min_valid=self.min_valid)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able record (paths relative to the repository; no machine-specific paths)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__
             if k not in ("cache_dir", "data_root")
             and not (k in ("terrain", "terrain_windows") and not self.terrain)}
        for k in ("seeds", "kinds", "searches"):
            d[k] = list(d[k])
        d["dems"] = None if self.dems is None else list(self.dems)
        d["table"] = _table_name(self.table)
        return d


def _table_name(table: str | Path) -> str:
    """A table's path as recorded: ``ptrmgeo/...`` for package data, else relative to the
    working directory where it lies below it, else as given (never this machine's prefix
    for the packaged table)."""
    path = Path(table).resolve()
    package = Path(str(resources.files("ptrmgeo"))).resolve()
    for base in (package.parent, Path.cwd().resolve()):
        try:
            return str(path.relative_to(base))
        except ValueError:
            continue
    return str(table)


def label(search: int) -> str:
    """Setting label of a search radius (as in stacked model feature names)."""
    return f"search{int(search)}"


def count_col(name: str, search: int) -> str:
    """Column of a class's cell count at one search radius."""
    return f"n_{name}@{label(search)}"


def pair_col(name: str, search: int) -> str:
    """Column of a class's same-class adjacent pair count at one search radius."""
    return f"pair_{name}@{label(search)}"


def block_counts(forms: np.ndarray) -> dict[str, Any]:
    """Class counts, same-class pair counts and valid pairs of one block of forms.

    Pairs are horizontally or vertically adjacent cells both inside the block
    (:func:`ptrmgeo.ptrm.adjacency.pair_counts`, as ``ptrm()`` and the window maps count
    them).  Returns ``{"n": (10,), "pair": (10,), "pairs": int}`` in paper order.
    """
    forms = np.asarray(forms)
    n = form_counts(forms)
    pc = pair_counts(forms)
    order = [c - 1 for c in PAPER_ORDER_CODES]
    return {"n": n[order], "pair": pc[:10][order], "pairs": int(pc[10])}


def window_origins(shape: tuple[int, int], window: int, step: int, min_side: int
                   ) -> list[tuple[int, int, int, int]]:
    """(row0, col0, rows, cols) of every window; a DEM smaller than ``window`` but at
    least ``min_side`` on each side gives one window (itself)."""
    ny, nx = shape
    if ny < min_side or nx < min_side:
        return []
    wy, wx = min(window, ny), min(window, nx)
    return [(r, c, wy, wx) for r in range(0, ny - wy + 1, step)
            for c in range(0, nx - wx + 1, step)]


def window_fractions(forms: np.ndarray, window: int, step: int, *, min_valid: float,
                     min_side: int) -> list[tuple[int, int, int, np.ndarray]]:
    """(row0, col0, n_valid, fractions in paper order) of every window with at least
    ``min_valid`` valid cells."""
    out = []
    for r, c, wy, wx in window_origins(forms.shape, window, step, min_side):
        n = block_counts(forms[r:r + wy, c:c + wx])["n"]
        tot = int(n.sum())
        if tot and tot >= min_valid * wy * wx:
            out.append((r, c, tot, n / tot))
    return out


def _forms(dem: xr.DataArray, search: int) -> np.ndarray:
    params = GeomorphonParams(search=int(search))
    return np.asarray(geomorphons(dem, params, outputs=("forms",)).values, dtype=np.uint8)


def _cached_forms(dem: xr.DataArray, search: int, key: str, cache: str | None) -> np.ndarray:
    if not cache:
        return _forms(dem, search)
    path = Path(cache) / f"{key}-s{int(search)}.npy"
    if path.exists():
        return np.load(path)
    forms = _forms(dem, search)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, forms)
    return forms


def prepared_real(spec: CorpusSpec, entry: RealEntry) -> xr.DataArray:
    """A real DEM of the corpus at ``spec.target_res`` (sea masked as for scoring)."""
    path = check_entry(entry, spec.data_root)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        return prepare_dem(open_dem(str(path)), target_res=spec.target_res,
                           min_cells=spec.min_side)


def _relief_presets() -> tuple[Any, ...]:
    """The generators' named relief presets."""
    return tuple(PRESETS)


def _accepted(kind: str) -> set[str] | None:
    return {p.name for p in KINDS[kind].params} if kind in KINDS else None


def synth_recipe(kind: str, seed: int) -> dict[str, Any]:
    """Parameters and relief of fake ``kind`` at ``seed``, drawn over their ranges.

    Relief cycles through the generators' relief presets by seed (``hills``,
    ``mountains``, ``alpine``; metres 150/600/1500/3000 with generators that have no
    presets); the generator parameters are drawn (seeded) from ranges inside the allowed
    ones, wide enough to span smooth to rough terrain; the landscape-evolution parameters
    that are not drawn are fixed (:data:`TRAINING_LEM_FIXED`, ST's :data:`TRAINING_TALUS_RATE`),
    so every parameter of ST, SF and SC is given and their generator defaults never apply;
    parameters a generator does not have are left out.
    """
    rng = np.random.default_rng([int(seed), sum(map(ord, kind))])
    presets = _relief_presets()
    relief = presets[int(seed) % len(presets)]
    top = RELIEF_PRESETS[int(seed) % len(RELIEF_PRESETS)]
    u = lambda lo, hi: float(round(rng.uniform(lo, hi), 4))  # noqa: E731
    logu = lambda lo, hi: float(round(np.exp(rng.uniform(np.log(lo), np.log(hi))), 1))  # noqa: E731
    base = {"wavelength": logu(6400.0, 102400.0), "octaves": int(rng.integers(5, 11)),
            "persistence": u(0.35, 0.65), "lacunarity": u(1.8, 2.4)}
    if kind == "SP":
        p = base
    elif kind == "SR":
        p = {**base, "h": u(0.6, 1.4), "offset": u(0.8, 1.2), "gain": u(1.5, 3.0)}
    elif kind == "SM":
        p = {**base, "hurst": u(0.3, 0.95), "h": u(0.1, 0.5), "offset": u(0.5, 0.9)}
    elif kind == "ST":
        p = {**base, "talus_quantile": u(0.2, 0.8), "iterations": int(rng.integers(100, 600))}
        talus = u(25.0, 40.0)  # generators with an absolute angle of repose instead
        if "talus_quantile" not in (_accepted(kind) or {"talus_quantile"}):
            p["talus"] = talus
    elif kind == "SF":
        p = {**base, "rain": u(0.5, 2.5)}
    elif kind == "SC":
        p = {**base, "rain": u(0.5, 2.5), "sea_quantile": u(0.2, 0.5), "sea_share": u(0.2, 0.5)}
    elif kind == "XN":
        p = {"sd_m": logu(2.0, 500.0)}
    elif kind == "XB":
        p = {"sigma_cells": u(1.0, 6.0)}
    elif kind == "XP":
        p = {"tilt_deg": u(0.0, 8.0), "azimuth_deg": u(0.0, 360.0),
             "dome_m": u(-1.0, 1.0) * top, "dome_km": u(15.0, 60.0), "noise_m": u(0.0, 5.0)}
    elif kind in FAMILY_KINDS:
        return {"kind": kind, "seed": int(seed), "relief": None,
                "params": {"family": "ptrmgeo.synth.constructions"}}
    elif kind in TRANSFORM_KINDS:
        return {"kind": kind, "seed": int(seed), "relief": None,
                "params": {"family": "ptrmgeo.synth.constructions",
                           "source_index": transform_source(kind, seed)}}
    else:
        raise ParameterError(f"unknown fake kind {kind!r}; known: "
                             f"{[*SYNTH_KINDS, *NOISE_KINDS, *FAMILY_KINDS, *TRANSFORM_KINDS]}")
    if kind in ("ST", "SF", "SC"):  # landscape-evolution generators (drawn last, so the
        # draws above are the same with generators that lack these parameters)
        k = float(f"{np.exp(rng.uniform(np.log(3e-5), np.log(3e-4))):.4g}")
        p.update({"k": k, "m": u(0.35, 0.6), "diffusivity": u(0.1, 2.0),
                  "uplift_contrast": u(0.5, 1.0), "uplift_wavelength": logu(25600.0, 102400.0),
                  "sea_rise": u(0.0, 0.3)})
        p.update({k: LEGACY_LEM_PARAMS[k] for k in TRAINING_LEM_FIXED})  # fixed, not drawn
        if kind == "ST":
            p["rate"] = TRAINING_TALUS_RATE
    if kind in NOISE_KINDS:
        relief = [0.0, top]
    else:
        ok = _accepted(kind)
        p = {k: v for k, v in p.items() if ok is None or k in ok}
    return {"kind": kind, "seed": int(seed), "relief": relief, "params": p}


def transform_source(kind: str, seed: int) -> int:
    """Index (into the used real entries, in table order) of the real DEM a transform
    family's ``seed`` starts from: spread over the table, different per family."""
    return (int(seed) * 7 + (3 if kind == "YI" else 0)) % 40


def prepared_synth(spec: CorpusSpec, kind: str, seed: int) -> xr.DataArray:
    """One fake DEM of the corpus (a generator's sea masked, if it has one); with
    ``spec.cache_dir`` kept there by recipe (development reruns skip the generators)."""
    if not spec.cache_dir:
        return _make_synth(spec, kind, seed)
    import json

    rec = json.dumps([synth_recipe(kind, seed), spec.synth_size, spec.target_res],
                     sort_keys=True)
    import pickle

    path = Path(spec.cache_dir) / f"fake-{hashlib.sha256(rec.encode()).hexdigest()[:16]}.pkl"
    if path.exists():
        with path.open("rb") as fh:
            return pickle.load(fh)  # noqa: S301 - the developer's own cache
    dem = _make_synth(spec, kind, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        pickle.dump(dem, fh)
    return dem


def _make_synth(spec: CorpusSpec, kind: str, seed: int) -> xr.DataArray:
    rec = synth_recipe(kind, seed)
    n, cell = spec.synth_size, spec.target_res
    if kind in FAMILY_KINDS or kind in TRANSFORM_KINDS:
        if kind in FAMILY_KINDS:
            z = constructions.make(kind, n, cell, int(seed))
        else:
            entries = spec.entries()
            real = prepared_real(spec, entries[rec["params"]["source_index"] % len(entries)])
            z = constructions.TRANSFORMS[kind](real.values, int(seed))
        return to_dataarray(z, float(cell), kind=kind, seed=int(seed), params=rec["params"],
                            relief=(float(np.nanmin(z)), float(np.nanmax(z))))
    if kind in NOISE_KINDS:
        from scipy import ndimage

        rng = np.random.default_rng([int(seed), 7919, sum(map(ord, kind))])
        z = rng.standard_normal((n, n))
        if kind == "XP":
            q = rec["params"]
            yy, xx = (np.mgrid[0:n, 0:n] - (n - 1) / 2.0) * cell
            a = np.radians(q["azimuth_deg"])
            z = (np.tan(np.radians(q["tilt_deg"])) * (xx * np.cos(a) + yy * np.sin(a))
                 + q["dome_m"] * np.exp(-(xx**2 + yy**2) / (2 * (q["dome_km"] * 1000.0) ** 2))
                 + q["noise_m"] * z + 2000.0)
        elif kind == "XN":
            z = 1000.0 + rec["params"]["sd_m"] * z
        else:
            z = ndimage.gaussian_filter(z, rec["params"]["sigma_cells"], mode="wrap")
            z = (z - z.min()) / (z.max() - z.min()) * rec["relief"][1]
        z = z.astype(np.float32)
        return to_dataarray(z, float(cell), kind=kind, seed=int(seed), params=rec["params"],
                            relief=(float(z.min()), float(z.max())))

    relief = rec["relief"] if isinstance(rec["relief"], str) else tuple(rec["relief"])
    dem = synth(kind, size=n, cell=cell, seed=int(seed), relief=relief, **rec["params"])
    return _mask_generator_sea(dem)


def _mask_generator_sea(dem: xr.DataArray) -> xr.DataArray:
    level = synth_sea_level(dem)
    if level is None:
        return dem
    out = dem.where(~(dem <= float(level)))  # the generator's own sea, wherever it is
    out.attrs = dict(dem.attrs)
    return out


def _rows(dem: xr.DataArray, spec: CorpusSpec, step: int, meta: dict[str, Any],
          key: str) -> list[dict]:
    forms = {s: _cached_forms(dem, s, key, spec.cache_dir) for s in spec.searches}
    shape = next(iter(forms.values())).shape
    rows = []
    boxes = [("window", *w) for w in window_origins(shape, spec.window, step, spec.min_side)]
    boxes.append(("dem", 0, 0, shape[0], shape[1]))
    for scope, r, c, wy, wx in boxes:
        row: dict[str, Any] = {**meta, "scope": scope, "row0": r, "col0": c,
                               "rows": wy, "cols": wx}
        ok = True
        for s, f in forms.items():
            b = block_counts(f[r:r + wy, c:c + wx])
            tot = int(b["n"].sum())
            need = spec.min_valid * (wy * wx if scope == "window" else spec.min_side ** 2)
            if tot == 0 or tot < need:
                ok = False
                break
            for name, v, p in zip(PAPER_ORDER, b["n"], b["pair"], strict=True):
                row[count_col(name, s)] = int(v)
                row[pair_col(name, s)] = int(p)
            row[f"pairs@{label(s)}"] = b["pairs"]
        if ok and spec.terrain:
            row.update(_terrain_row(dem, r, c, wy, wx, spec.target_res,
                                    f"{meta['dem']} {scope} {r},{c}",
                                    spec.terrain_sample() if scope == "dem" else None))
        if ok:
            rows.append(row)
    return rows


def _terrain_row(dem: xr.DataArray, r: int, c: int, wy: int, wx: int, cell: float,
                 source: str, sample: TerrainSample | None) -> dict[str, Any]:
    """The terrain features of one box (NaN, with the reason logged, where undefined)."""
    z = np.asarray(dem.values[r:r + wy, c:c + wx], dtype=np.float64)
    try:
        return {col(k): v for k, v in
                dem_terrain_features(z, cell, sample=sample, source=source).items()}
    except TerrainFeatureError as exc:
        log.info("%s", exc)
        return {col(k): float("nan") for k in NAMES}


def _hash(dem: xr.DataArray) -> str:
    values = np.ascontiguousarray(dem.values, dtype=np.float32)
    return hashlib.sha256(values.tobytes()).hexdigest()[:16]


def build_corpus(spec: CorpusSpec | None = None) -> pd.DataFrame:
    """One row per window (and per whole DEM, ``scope == "dem"``) with class and pair counts.

    Columns: ``dem``, ``group``, ``terrain`` (real terrain type or fake kind),
    ``category`` (same), ``real`` (1/0), ``scope``, ``row0``, ``col0``, ``rows``,
    ``cols``, ``sha256`` (file bytes for real DEMs, float32 heights for fakes), then the
    counts per search radius (module docstring).
    """
    spec = spec or CorpusSpec()
    if not spec.kinds or not spec.seeds:
        raise ParameterError("realism corpus needs fake kinds and seeds")
    entries = spec.entries()
    if not entries:
        raise ParameterError("realism corpus needs real DEMs")
    rows: list[dict] = []
    for k, e in enumerate(entries, start=1):
        dem = prepared_real(spec, e)
        meta = {"dem": e.dem, "group": e.region, "terrain": e.terrain, "category": e.terrain,
                "real": 1, "sha256": e.sha256,
                "sea_fraction": float(dem.attrs.get("sea_fraction", 0.0))}
        got = _rows(dem, spec, spec.step, meta, f"{e.sha256[:16]}-{spec.target_res:g}")
        log.info("real %d/%d %s (%s): %d x %d cells (rows x cols), %d windows", k,
                 len(entries), e.dem, e.terrain, dem.shape[0], dem.shape[1], len(got) - 1)
        rows += got
    for kind in spec.kinds:
        for seed in spec.seeds:
            dem = prepared_synth(spec, kind, seed)
            h = _hash(dem)
            meta = {"dem": f"{kind}-{seed}", "group": f"seed-{seed}", "terrain": kind,
                    "category": kind, "real": 0, "sha256": h, "sea_fraction": 0.0}
            rows += _rows(dem, spec, spec.synth_step, meta, f"{kind}-{h}")
        log.info("fake %s: %d seeds", kind, len(spec.seeds))
    df = pd.DataFrame(rows)
    count_cols = [c for c in df.columns if c.startswith(("n_", "pair_", "pairs@"))]
    df[count_cols] = df[count_cols].astype(np.int64)
    return df


def adjacency(corpus: pd.DataFrame, searches: Sequence[int]) -> np.ndarray:
    """(n, 10 * len(searches)) adjacency shares (same-class pairs of each class over the
    valid pairs), paper order, searches in order."""
    blocks = []
    for s in searches:
        pairs = corpus[f"pairs@{label(s)}"].to_numpy(dtype=float)[:, None]
        pc = corpus[[pair_col(c, s) for c in PAPER_ORDER]].to_numpy(dtype=float)
        blocks.append(pc / pairs)
    return np.hstack(blocks) if blocks else np.zeros((len(corpus), 0))


def fractions(corpus: pd.DataFrame, searches: Sequence[int]) -> np.ndarray:
    """(n, 10 * len(searches)) coverage fractions, paper order, searches in order."""
    blocks = []
    for s in searches:
        n = corpus[[count_col(c, s) for c in PAPER_ORDER]].to_numpy(dtype=float)
        blocks.append(n / n.sum(axis=1, keepdims=True))
    return np.hstack(blocks)
