"""Reading a study catalog CSV (id,path,group,category[,score]) and the images' study roles.

Paths are relative to the catalog's folder (absolute paths are kept).  Roles are the
paper's image sets: R (real), S (synthetic), R2S (synthetic terrain with real features),
S2R (real terrain with synthetic features).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ptrmgeo.errors import in_file

ROLES: tuple[str, ...] = ("R", "S", "R2S", "S2R")

_ROLE_OF = {
    "r": "R", "real": "R", "s": "S", "synthetic": "S", "synth": "S", "syn": "S",
    "r2s": "R2S", "s2r": "S2R",
}


def role_of(group: object, category: object) -> str | None:
    """Study role of one image from its group and category; None if neither says."""
    for value in (category, group):
        key = str(value).strip().lower() if value is not None and not pd.isna(value) else ""
        if key in ("r2s", "s2r"):
            return _ROLE_OF[key]
    key = str(group).strip().lower() if group is not None and not pd.isna(group) else ""
    return _ROLE_OF.get(key)


def read_catalog(path: str | Path, *, require: tuple[str, ...] = ("id", "path")) -> pd.DataFrame:
    """Catalog as a DataFrame: ``id`` (str), ``path`` (resolved), ``group``, ``category``, ``role``.

    Raises InputError naming the file for a missing file/column, empty table or duplicate id.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     csv = Path(tmp) / "catalog.csv"
    ...     _ = csv.write_text("id,path,group,category\\n1,a.tif,real,RF\\n2,b.tif,synthetic,SP")
    ...     cat = read_catalog(csv)
    >>> cat[["id", "role"]].to_dict("list"), Path(cat["path"][0]).name
    ({'id': ['1', '2'], 'role': ['R', 'S']}, 'a.tif')
    """
    path = Path(path)
    if not path.is_file():
        raise in_file(path, "catalog not found")
    try:
        cat = pd.read_csv(path, dtype={"id": str})
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise in_file(path, f"not a readable CSV ({exc})") from None
    cat.columns = [str(c).strip().lower() for c in cat.columns]
    missing = [c for c in require if c not in cat.columns]
    if missing:
        have = ", ".join(cat.columns)
        raise in_file(path, f"missing column(s) {', '.join(missing)}; have {have}")
    if cat.empty:
        raise in_file(path, "catalog has no rows")
    cat["id"] = cat["id"].astype(str).str.strip()
    dup = cat["id"][cat["id"].duplicated()].unique()
    if len(dup):
        raise in_file(path, f"duplicate id(s): {', '.join(map(str, dup[:5]))}")
    for col in ("group", "category"):
        if col not in cat.columns:
            cat[col] = pd.NA
    base = path.parent
    if "path" in cat.columns:
        cat["path"] = [
            str(p if Path(p).is_absolute() else (base / p)) for p in cat["path"].astype(str)
        ]
    cat["role"] = [role_of(g, c) for g, c in zip(cat["group"], cat["category"], strict=True)]
    return cat.reset_index(drop=True)
