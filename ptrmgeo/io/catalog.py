"""DEM catalogs (CSV, STAC) and results tables (CSV/Parquet) with resume bookkeeping.

CSV catalog columns: ``id``, ``path`` (relative to the catalog file, or absolute),
``group`` (real | synthetic | transfer), ``category`` (RA RC RF RG RS SP SR SM ST SF
SC R2S S2R or free text), optional ``score`` (perception score) and ``sea_level``
(cells <= it are nodata for this DEM; empty = the command's ``--sea-level``).  STAC: an Item, a
Collection or a Catalog JSON; each item's asset with key or role ``data`` (else its
first GeoTIFF asset) is the DEM; ``group``/``category``/``score`` come from the
item's properties (``ptrm:group`` or ``group``, ...).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError, in_file
from ptrmgeo.io import storage

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("id", "path")
OPTIONAL_COLUMNS = ("group", "category", "score", "sea_level")
GROUPS = ("real", "synthetic", "transfer")
CATEGORIES = ("RA", "RC", "RF", "RG", "RS", "SP", "SR", "SM", "ST", "SF", "SC", "R2S", "S2R")


@dataclass(frozen=True)
class CatalogItem:
    """One DEM to score."""

    id: str
    path: str  #: resolved path or URL
    group: str = ""
    category: str = ""
    score: float = math.nan  #: perception score, NaN if unknown
    sea_level: float = math.nan  #: per-DEM sea level, NaN = not set


def _float(value: Any, where: str, what: str = "score") -> float:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {what} {value!r} is not a number") from exc


def read_csv_catalog(path: str | Path) -> list[CatalogItem]:
    """Items of a CSV catalog (a file or an ``s3://`` / ``https://`` object); raises
    InputError listing every bad row. Relative paths are taken from the catalog's folder
    (for a URL, its prefix)."""
    import io

    path = str(path) if storage.is_url(path) else Path(path)
    try:
        text = storage.read_bytes(path, what="catalog").decode("utf-8-sig")
        reader = csv.DictReader(io.StringIO(text, newline=""))
        header = [h.strip() for h in (reader.fieldnames or [])]
        rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise in_file(path, f"cannot read CSV catalog ({exc})") from exc
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise in_file(path, f"missing column(s) {missing}; found {header}")
    base = storage.parent(path)
    problems: list[str] = []
    items: list[CatalogItem] = []
    seen: dict[str, int] = {}
    for lineno, raw in enumerate(rows, start=2):
        row = {(k or "").strip(): (v or "").strip() for k, v in raw.items() if k is not None}
        where = f"{path}: line {lineno}"
        ident, rel = row.get("id", ""), row.get("path", "")
        if not ident:
            problems.append(f"line {lineno}: empty id")
            continue
        if ident in seen:
            problems.append(f"line {lineno}: duplicate id {ident!r} (first on line {seen[ident]})")
            continue
        seen[ident] = lineno
        if not rel:
            problems.append(f"line {lineno}: id {ident!r} has no path")
            continue
        try:
            score = _float(row.get("score"), where)
            sea = _float(row.get("sea_level"), where, "sea_level")
        except InputError as exc:
            problems.append(f"line {lineno}: {str(exc).split(': ', 2)[-1]}")
            continue
        group = row.get("group", "")
        if group and group not in GROUPS:
            log.warning("%s: group %r is not one of %s", where, group, GROUPS)
        resolved = rel if "://" in rel else storage.resolve(base, rel)
        items.append(CatalogItem(ident, resolved, group, row.get("category", ""), score, sea))
    if problems:
        raise in_file(path, "bad catalog rows:\n  " + "\n  ".join(problems))
    if not items:
        raise in_file(path, "catalog has no rows")
    return items


def _stac_asset_href(item: Any) -> str | None:
    assets = item.assets
    if "data" in assets:
        return assets["data"].get_absolute_href()
    for asset in assets.values():
        if "data" in (asset.roles or []):
            return asset.get_absolute_href()
    for asset in assets.values():
        mt = (asset.media_type or "").lower()
        href = asset.href.lower()
        if "geotiff" in mt or "image/tiff" in mt or href.endswith((".tif", ".tiff")):
            return asset.get_absolute_href()
    return None


def _stac_io() -> Any:
    """A pystac StacIO that reads (and writes) ``s3://`` and ``https://`` hrefs through
    :mod:`ptrmgeo.io.storage` (obstore), and local files as pystac does."""
    import pystac

    class ObjectStoreStacIO(pystac.StacIO):
        def read_text(self, source: Any, *args: Any, **kwargs: Any) -> str:
            return storage.read_bytes(os.fspath(source), what="STAC file").decode("utf-8")

        def write_text(self, dest: Any, txt: str, *args: Any, **kwargs: Any) -> None:
            storage.write_bytes(str(dest), txt.encode("utf-8"))

    return ObjectStoreStacIO()


def read_stac_catalog(path: str | Path) -> list[CatalogItem]:
    """Items of a STAC Item/Collection/Catalog/ItemCollection JSON (a file or an
    ``s3://`` / ``https://`` object; read with pystac). Relative asset hrefs are taken
    from the file holding them."""
    import pystac

    path = str(path) if storage.is_url(path) else Path(path)
    if not storage.is_url(path) and not path.exists():
        raise in_file(path, "STAC file not found")
    stac_io = _stac_io()
    try:
        data = json.loads(stac_io.read_text(str(path)))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - bad bytes or JSON
        raise in_file(path, f"cannot read STAC JSON ({exc})") from exc
    try:
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            obj: Any = pystac.ItemCollection.from_dict(data, root=None)
            stac_items: Iterable[Any] = list(obj)
        else:
            obj = pystac.read_dict(data, href=str(path), stac_io=stac_io)
            stac_items = [obj] if isinstance(obj, pystac.Item) \
                else list(obj.get_items(recursive=True))
    except InputError as exc:  # a child catalog or item that cannot be read
        raise in_file(path, f"cannot read a linked STAC file ({exc})") from exc
    except Exception as exc:  # noqa: BLE001 - pystac raises many types for bad JSON
        raise in_file(path, f"cannot read STAC JSON ({exc})") from exc
    return _stac_items(path, stac_items)


def _stac_items(path: Any, stac_items: Iterable[Any]) -> list[CatalogItem]:
    """Catalog items of pystac Items (shared by files and STAC API searches)."""
    items: list[CatalogItem] = []
    problems: list[str] = []
    seen: set[str] = set()
    for it in stac_items:
        props = it.properties
        href = _stac_asset_href(it)
        if href is None:
            problems.append(f"item {it.id!r}: no 'data' or GeoTIFF asset")
            continue
        if it.id in seen:
            problems.append(f"duplicate item id {it.id!r}")
            continue
        seen.add(it.id)
        if href.startswith("file://"):
            href = href[len("file://") :]

        def prop(name: str, props: dict = props) -> Any:
            return props.get(f"ptrm:{name}", props.get(name, ""))

        try:
            score = _float(prop("score"), f"{path}: item {it.id}")
            sea = _float(prop("sea_level"), f"{path}: item {it.id}", "sea_level")
        except InputError as exc:
            problems.append(str(exc))
            continue
        items.append(
            CatalogItem(it.id, href, str(prop("group")), str(prop("category")), score, sea)
        )
    if problems:
        raise in_file(path, "bad STAC items:\n  " + "\n  ".join(problems))
    if not items:
        raise in_file(path, "STAC file has no items")
    return items


def search_stac_api(url: str, *, collections: Sequence[str] | None = None,
                    bbox: Sequence[float] | None = None, query: Sequence[str] | None = None,
                    max_items: int | None = None) -> list[CatalogItem]:
    """Items of a STAC API search (pystac-client), as a catalog.

    Parameters
    ----------
    url : str
        The API's landing page (``https://.../v1``).
    collections : list of str, optional
        Collection ids to search.
    bbox : (west, south, east, north), optional
        Degrees (WGS84), as the API takes it.
    query : list of str, optional
        Property filters of the API's ``query`` extension, e.g. ``["gsd<=30"]``.
    max_items : int, optional
        Stop after this many items.

    Each item's ``data`` asset (else its first GeoTIFF asset) is the DEM; ``group``,
    ``category``, ``score`` and ``sea_level`` come from its properties as for a STAC file.
    """
    from pystac_client import Client
    from pystac_client.exceptions import APIError

    label = f"STAC API {url}"
    try:
        client = Client.open(url)
        search = client.search(collections=list(collections) if collections else None,
                               bbox=list(bbox) if bbox else None,
                               query=list(query) if query else None, max_items=max_items)
        found = list(search.items())
    except (APIError, OSError, ValueError) as exc:
        raise InputError(storage.redact(f"{label}: search failed ({exc})")) from None
    log.info("%s: %d item(s) found", label, len(found))
    return _stac_items(label, found)


def read_catalog(path: str | Path) -> list[CatalogItem]:
    """A CSV (``.csv``) or STAC (``.json``) catalog: a file or an object URL."""
    suffix = storage.suffix(path)
    if suffix == ".csv":
        return read_csv_catalog(path)
    if suffix == ".json":
        return read_stac_catalog(path)
    raise in_file(path, "catalog must be a .csv or a STAC .json file")


def items_from_args(sources: Sequence[str]) -> list[CatalogItem]:
    """Catalog files and DEM paths given on a command line, as one list of items.

    A DEM path becomes an item with its file name (without suffix) as id.
    """
    items: list[CatalogItem] = []
    for src in sources:
        low = src.lower()
        if low.endswith((".csv", ".json")):
            items.extend(read_catalog(src))
        else:
            name = storage.name(src)
            for suffix in (".hgt.zip", ".tif", ".tiff", ".hgt", ".vrt"):
                if name.lower().endswith(suffix):
                    name = name[: -len(suffix)]
                    break
            items.append(CatalogItem(name, src))
    ids = [it.id for it in items]
    dups = sorted({i for i in ids if ids.count(i) > 1})
    if dups:
        raise InputError(f"duplicate ids across the inputs: {dups}")
    return items


class ResultsTable:
    """A results table (``.csv`` or ``.parquet``), one row per item id, streamed: a local
    file or an ``s3://`` object.

    Rows are persisted as they come and not kept in memory (only each id's last status).
    CSV: each row is appended and flushed.  Parquet: each row is appended (flushed,
    fsynced) to a journal ``OUT.parquet.journal.jsonl``; the journal is merged into the
    Parquet file atomically (temp file + rename) on opening an existing table, on
    :meth:`close`, and at most every ``rewrite_seconds`` (and never more often than 20x
    the time a merge took, so a huge table is not rewritten over and over); readers merge
    the journal, so a kill loses nothing.  On reading, the last row of an id wins, so a
    retried item replaces its failure.  ``done`` holds the ids whose last row is ok.

    In object storage (a URL; objects cannot be appended to), every row, CSV or Parquet,
    is one journal object ``OUT.journal/<time>-<id>.json`` (a PUT is atomic), merged into
    ``OUT`` in the same way; a merge deletes the journal objects it read once ``OUT``
    holds their rows.
    """

    def __init__(self, path: str | Path, columns: Sequence[str], *,
                 rewrite_seconds: float = 60.0):
        self.remote = storage.is_url(path)
        self.path: Any = str(path) if self.remote else Path(path)
        self.kind = _kind(self.path)
        self.columns = list(columns)
        self.rewrite_seconds = float(rewrite_seconds)
        self._status: dict[str, str] = {}
        self._merge_cost = 0.0
        self._csv_header_ok = False
        self._merged: list[str] = []  # journal objects read by the last read (remote)
        if self._has_rows():
            old, self._merged = _read(self.path)
            for c in old.columns:
                if c not in self.columns:
                    self.columns.append(c)
            if "id" in old.columns:
                self._status = dict(zip(old["id"].astype(str),
                                        old.get("status", pd.Series([""] * len(old)))
                                        .astype(str), strict=True))
            self._write(old)  # normalise the header to the full column list
        self._last_write = time.monotonic()

    def _has_rows(self) -> bool:
        if self.remote:
            return storage.exists(self.path) or bool(storage.list_keys(_journal(self.path)))
        return (self.path.exists() and self.path.stat().st_size > 0) or \
            _journal(self.path).exists()

    @property
    def done(self) -> set[str]:
        """Ids whose last row is ok."""
        return {k for k, v in self._status.items() if v == "ok"}

    def append(self, row: dict[str, Any]) -> None:
        """Add one row and persist it now."""
        extra = [k for k in row if k not in self.columns]
        self._status[str(row.get("id"))] = str(row.get("status"))
        self.columns.extend(extra)
        if self.remote:
            import uuid

            name = f"{time.time_ns():020d}-{uuid.uuid4().hex[:12]}.json"
            storage.write_bytes(storage.join(_journal(self.path), name),
                                json.dumps(row, default=_json_default).encode("utf-8"))
            self._merge_if_due()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.kind == "parquet":
            with open(_journal(self.path), "a", encoding="utf-8") as fh:
                fh.write(json.dumps(row, default=_json_default) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
            self._merge_if_due()
            return
        if extra or not self._csv_header_ok:
            old = read_results(self.path) if self.path.exists() and \
                self.path.stat().st_size > 0 else pd.DataFrame(columns=self.columns)
            self._write(pd.concat([old, pd.DataFrame([row])], ignore_index=True)
                        if len(old) else pd.DataFrame([row], columns=self.columns))
            return
        frame = pd.DataFrame([row], columns=self.columns)
        with open(self.path, "a", newline="", encoding="utf-8") as fh:
            frame.to_csv(fh, header=False, index=False)
            fh.flush()
            os.fsync(fh.fileno())

    def _merge_if_due(self) -> None:
        wait = max(self.rewrite_seconds, 20 * self._merge_cost)
        if time.monotonic() - self._last_write >= wait:
            self._merge()

    def close(self) -> None:
        """Merge the journal into the table; no-op for a local CSV."""
        if self.remote or (self.kind == "parquet" and _journal(self.path).exists()):
            self._merge()

    def __enter__(self) -> ResultsTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def frame(self) -> pd.DataFrame:
        """The table (last row per id), in the order ids were first seen (read back)."""
        if not self._has_rows():
            return pd.DataFrame(columns=self.columns)
        return read_results(self.path).reindex(columns=self.columns)

    def _merge(self) -> None:
        t0 = time.monotonic()
        df, self._merged = _read(self.path)
        self._write(df)
        self._merge_cost = time.monotonic() - t0

    def _write(self, df: pd.DataFrame) -> None:
        df = _dedup(df).reindex(columns=self.columns)
        if self.remote:
            import io

            buf = io.BytesIO()
            if self.kind == "csv":
                buf.write(df.to_csv(index=False).encode("utf-8"))
            else:
                _to_parquet(df, buf)
            storage.write_bytes(self.path, buf.getvalue())
            for url in self._merged:  # their rows are in the table now
                storage.delete(url)
            self._merged = []
            self._last_write = time.monotonic()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(_hidden(self.path) + self.path.name + ".tmp")
        if self.kind == "csv":
            df.to_csv(tmp, index=False)
        else:
            _to_parquet(df, tmp)
        os.replace(tmp, self.path)
        if self.kind == "parquet":
            _journal(self.path).unlink(missing_ok=True)
        self._csv_header_ok = self.kind == "csv"
        self._last_write = time.monotonic()


def _hidden(path: Path) -> str:
    """"." for a part of a Parquet dataset (a file in a ``*.parquet`` folder): readers of
    the dataset (pyarrow) then skip its journal and temp files."""
    return "." if path.parent.suffix.lower() == ".parquet" else ""


def _journal(path: Any) -> Any:
    """The journal of a table: a file next to a local one, a prefix next to an object."""
    if storage.is_url(path):
        return f"{path}.journal"
    return path.with_name(_hidden(path) + path.name + ".journal.jsonl")


def dataset_parts(path: Path) -> list[Path]:
    """The parts of a Parquet dataset folder (written or only journaled), in name order."""
    names = {p.name for p in path.glob("*.parquet") if p.is_file()}
    names |= {p.name[1:-len(".journal.jsonl")] for p in path.glob(".*.parquet.journal.jsonl")}
    return [path / n for n in sorted(names)]


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def _read_journal(path: Path) -> list[dict[str, Any]]:
    rows = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # a row torn by a kill mid-write: it was not done
                log.warning("%s: skipped an incomplete journal line", path)
    return rows


def _kind(path: Any) -> str:
    suffix = storage.suffix(path)
    if suffix == ".csv":
        return "csv"
    if suffix in (".parquet", ".pq"):
        return "parquet"
    raise in_file(path, "results table must end in .csv or .parquet")


def _to_parquet(df: pd.DataFrame, path: Any) -> None:
    df = df.copy()
    for c in df.columns:
        if df[c].dtype == object:
            df[c] = df[c].map(_str_or_none)
    df.to_parquet(path, index=False)


def _str_or_none(v: Any) -> str | None:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return None
    return str(v)


def _dedup(df: pd.DataFrame) -> pd.DataFrame:
    if "id" not in df.columns or df.empty:
        return df.reset_index(drop=True)
    df = df.copy()
    df["id"] = df["id"].astype(str)
    order = {k: i for i, k in enumerate(dict.fromkeys(df["id"]))}
    last = df.drop_duplicates("id", keep="last")
    return last.sort_values("id", key=lambda s: s.map(order)).reset_index(drop=True)


def _parse(source: Any, kind: str) -> pd.DataFrame:
    if kind == "csv":
        # only empty cells are missing: ids or categories such as "NA" stay text
        return pd.read_csv(source, dtype={"id": str}, keep_default_na=False, na_values=[""])
    return pd.read_parquet(source)


def _read_remote(url: str, kind: str) -> tuple[pd.DataFrame, list[str]]:
    import io

    journal = storage.list_keys(_journal(url))
    if storage.exists(url):
        df = _parse(io.BytesIO(storage.read_bytes(url, what="results table")), kind)
    elif journal:
        df = pd.DataFrame()
    else:
        raise in_file(url, "results table not found")
    rows = []
    for part in journal:
        try:
            rows.append(json.loads(storage.read_bytes(part)))
        except (json.JSONDecodeError, InputError):  # deleted by a concurrent merge
            log.warning("%s: skipped an unreadable journal object", part)
    if rows:
        extra = pd.DataFrame(rows)
        df = extra if df.empty else pd.concat([df, extra], ignore_index=True)
    return df, journal


def _read(path: Any) -> tuple[pd.DataFrame, list[str]]:
    """The merged table at ``path`` and (remote) the journal objects it includes. A local
    ``.parquet`` folder is a dataset of parts (one per ``score --shard`` task): its parts
    in name order, the last row of an id winning as in one file."""
    kind = _kind(path)
    if kind == "parquet" and not storage.is_url(path) and Path(path).is_dir():
        parts = [_read(p)[0] for p in dataset_parts(Path(path))]
        parts = [p for p in parts if not p.empty]
        return (_dedup(pd.concat(parts, ignore_index=True)) if parts else pd.DataFrame()), []
    try:
        if storage.is_url(path):
            df, parts = _read_remote(str(path), kind)
            return _dedup(df), parts
        path = Path(path)
        journal = _journal(path)
        if kind == "csv":
            df = _parse(path, kind)
        elif path.exists() or not journal.exists():
            df = _parse(path, kind)
        else:
            df = pd.DataFrame()
        if kind == "parquet" and journal.exists():
            extra = pd.DataFrame(_read_journal(journal))
            df = extra if df.empty else pd.concat([df, extra], ignore_index=True)
    except InputError:
        raise
    except FileNotFoundError as exc:
        raise in_file(path, "results table not found") from exc
    except Exception as exc:  # noqa: BLE001 - pandas/pyarrow parse errors
        raise in_file(path, f"cannot read results table ({exc})") from exc
    return _dedup(df), []


def read_results(path: str | Path) -> pd.DataFrame:
    """A results table written by :class:`ResultsTable` (last row per id; the journal of
    rows not yet merged is included), from a local file or an ``s3://`` URL."""
    return _read(path)[0]
