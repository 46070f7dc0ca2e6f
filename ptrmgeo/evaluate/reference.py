"""The real reference of ``evaluate``: real DEMs with their terrain type and feature vectors.

``catalog`` (the default) is the realism corpus's 40 real DEMs (``ptrmgeo/realism/
corpus_real.csv``; their terrain types: glacial, fluvial, coastal, basin_range, plain,
coast_ranges), whose rows ship in ``ptrmgeo/data/evaluate-reference.csv`` (built by
:func:`write_shipped`, ``ptrmgeo evaluate-reference``), for the model they were
built with.  With another model the rows are rebuilt from the files that are there: the
shared corpus (``../shared/data`` or ``$PTRMGEO_REAL_DATA``) or, without it, the corpus DEMs
that ship in ``catalogs/dems``.  A folder of the user's DEMs can be the reference too
(terrain type from its ``MANIFEST.csv`` ``terrain_type_guess`` column if any, else
``real``).  Built tables are cached under ``$XDG_CACHE_HOME/ptrmgeo/evaluate``.
"""

from __future__ import annotations

import csv
import hashlib
import logging
import os
from importlib import resources
from pathlib import Path
from typing import Any

import pandas as pd

from ptrmgeo.errors import InputError, OutOfScaleError
from ptrmgeo.evaluate.features import describe
from ptrmgeo.evaluate.inputs import expand_inputs, load_height_map
from ptrmgeo.ptrm.model import DEFAULT_MODEL, PTRMModel
from ptrmgeo.realdata import bundled_dems
from ptrmgeo.realdata import data_root as root_of
from ptrmgeo.realism.corpus import real_entries

log = logging.getLogger(__name__)

#: the shipped reference rows (package data)
SHIPPED = Path(str(resources.files("ptrmgeo").joinpath("data", "evaluate-reference.csv")))


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "ptrmgeo" / "evaluate"


def corpus_items(data_root: str | Path | None = None) -> list[dict[str, Any]]:
    """The realism corpus's real DEMs that are readable here: from the shared corpus if
    present, else those of them that ship in ``catalogs/dems``."""
    root = root_of(data_root)
    out = []
    for e in real_entries():
        shared = root / e.folder / e.file
        path = shared if shared.is_file() else bundled_dems() / e.file
        if path.is_file():
            out.append({"id": e.dem, "terrain": e.terrain, "file": e.file,
                        "folder": e.folder, "path": str(path)})
    return out


def folder_items(folder: str | Path) -> list[dict[str, Any]]:
    """Every height map of a folder of real DEMs (with its MANIFEST.csv terrain, if any)."""
    folder = Path(folder)
    terrain: dict[str, str] = {}
    manifest = folder / "MANIFEST.csv"
    if manifest.is_file():
        with manifest.open(newline="") as fh:
            for rec in csv.DictReader(fh):
                guess = (rec.get("terrain_type_guess") or rec.get("terrain") or "real")
                terrain[rec.get("file", "")] = guess.split("(")[0].strip().split(";")[0] or "real"
    return [{"id": p.stem, "terrain": terrain.get(p.name, "real"), "file": p.name,
             "folder": str(folder), "path": str(p)} for _, p in expand_inputs([folder])]


def build_reference(items: list[dict[str, Any]], *, model: Any = None) -> pd.DataFrame:
    """One :func:`ptrmgeo.evaluate.features.describe` row per real DEM (unscorable ones
    are logged and left out)."""
    rows = []
    for i, it in enumerate(items, 1):
        try:
            dem = load_height_map(it["path"])
            row = describe(dem, model=model)
        except (InputError, OutOfScaleError) as exc:
            log.info("reference: %s left out: %s", it["id"], exc)
            continue
        rows.append({"id": it["id"], "terrain": it["terrain"], "file": it["file"],
                     "folder": it["folder"], **row})
        log.info("reference %d/%d: %s (%s) realism %.2f", i, len(items), it["id"],
                 it["terrain"], row["realism"])
    if not rows:
        raise InputError("the real reference has no scorable DEM")
    return pd.DataFrame(rows)


def _key(items: list[dict[str, Any]], model_name: str) -> str:
    h = hashlib.sha256(model_name.encode())
    for it in items:
        st = Path(it["path"]).stat()
        h.update(f"{it['path']}|{it['terrain']}|{st.st_size}|{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def load_reference(source: str | Path = "catalog", *, model: Any = None,
                   data_root: str | Path | None = None) -> pd.DataFrame:
    """The reference table for ``model`` (default: the default realism model).

    ``source``: ``"catalog"`` (see the module docstring) or a folder of real DEMs.
    """
    mdl = PTRMModel.load(model if model is not None else DEFAULT_MODEL)
    if str(source) == "catalog" and SHIPPED.is_file():
        ref = pd.read_csv(SHIPPED)
        if set(ref["model"]) == {mdl.name}:
            return ref
        log.info("shipped reference is for model %s, not %s: rebuilding it",
                 sorted(set(ref["model"])), mdl.name)
    items = corpus_items(data_root) if str(source) == "catalog" else folder_items(source)
    if not items:
        raise InputError(f"no real DEMs for the reference ({source})")
    path = _cache_dir() / f"reference-{_key(items, mdl.name)}.parquet"
    if path.is_file():
        return pd.read_parquet(path)
    log.info("building the real reference: %d DEMs (cached in %s)", len(items), path.parent)
    ref = build_reference(items, model=mdl)
    path.parent.mkdir(parents=True, exist_ok=True)
    ref.to_parquet(path, index=False)
    return ref


def dem_path(row: Any, data_root: str | Path | None = None) -> Path | None:
    """Where a reference row's DEM can be read here (shared corpus, catalogs/dems, or its
    folder), or None."""
    for p in (root_of(data_root) / str(row["folder"]) / str(row["file"]),
              bundled_dems() / str(row["file"]), Path(str(row["folder"])) / str(row["file"])):
        if p.is_file():
            return p
    return None


def write_shipped(path: str | Path = SHIPPED, *, data_root: str | Path | None = None) -> Path:
    """Rebuild the shipped reference rows from the shared corpus (``ptrmgeo
    evaluate-reference``); returns the path written."""
    ref = build_reference(corpus_items(data_root))
    path = Path(path)
    ref.to_csv(path, index=False, float_format="%.6g")
    log.info("%d real DEMs -> %s", len(ref), path)
    return path
