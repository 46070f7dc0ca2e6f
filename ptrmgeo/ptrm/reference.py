"""The min-max reference of the paper presets: per-class min/max coverage over a corpus.

The paper normalized each class's coverage over its own (unpublished) study data, so
its coefficients cannot be applied faithfully to anything.  This package freezes a
reference of its own, built reproducibly by :func:`build_reference` from a corpus it
ships or generates (:func:`default_corpus`): the bundled real DEMs whose native cells
are <= ~235 m (coarser ones would be upsampled 4-12x and give interpolation
artefacts, and the tiny ones give a few hundred cells) plus synthetic terrains of the
six paper categories from :func:`ptrmgeo.synth.api.synth` (coastal-erosion terrains
with their sea masked at the generator's sea level, as real coasts are).  Every DEM is
prepared exactly as for scoring (:func:`ptrmgeo.ptrm.prepare.prepare_dem`, 200 m) and its forms
computed at the presets' geomorphon parameters.  The result, with the recipe and the
fractions of every member, is written to ``ptrmgeo/data/ptrm_reference.json``.

The shipped JSON holds no machine's paths: a real member's ``path`` is relative to the
folder the builder ran in (the repository root: ``catalogs/dems/N42E001.hgt``) and is
checked by its ``sha256``; a synthetic member is its recipe and the hash of its heights.

Rebuild, from the repository root: ``ptrmgeo reference`` (writes
``ptrmgeo/data/ptrm_reference.json``; :mod:`ptrmgeo.cli.reference`).  Check that the
members still hash as recorded: ``ptrmgeo reference --check`` (:func:`check_members`;
real members are read from a clone: the working directory, the source tree of an
editable install, or ``--root CLONE``; an installed release run elsewhere checks the
synthetic members and says which real ones it could not check and why).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import tempfile
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.geomorphon.api import geomorphons
from ptrmgeo.io.dem import open_dem
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.defaults import BUNDLED_DEMS, SYNTH_KINDS, SYNTH_SEEDS
from ptrmgeo.ptrm.histogram import form_histogram
from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem
from ptrmgeo.synth.api import LEGACY_TALUS_PARAMS, synth
from ptrmgeo.synth.lem import LEGACY_LEM_PARAMS

if TYPE_CHECKING:
    import xarray as xr

log = logging.getLogger(__name__)

#: bundled real DEMs in the default corpus: file -> (category, sea level or None)
REAL_MEMBERS: dict[str, tuple[str, float | None]] = {
    "N42E001.hgt": ("RG", None),
    "N49E011.hgt.zip": ("RF", None),
    "srtm3_N27E088_kangchenjunga.tif": ("RG", None),
    "hydrosheds3_dfw_texas.tif": ("plain", None),
    "srtm30m_bigtujunga_utm11.tif": ("RF", None),
    "mapzen_rmnp_colorado.tif": ("RG", None),
    "srtmgl3_boulder_creek_colorado.tif": ("RG", None),
    "srtm3_jacksboro_fault_tennessee.tif": ("RF", None),
}
#: landscape-evolution categories: their members give the LEM parameters they were made with
#: (:data:`ptrmgeo.synth.lem.LEGACY_LEM_PARAMS`; ST also its talus transport's,
#: :data:`ptrmgeo.synth.api.LEGACY_TALUS_PARAMS`), not today's defaults
LEM_KINDS: tuple[str, ...] = ("ST", "SF", "SC")


@dataclass
class CorpusMember:
    """One DEM of a reference corpus: a file, or a synthetic recipe."""

    id: str
    group: str  #: real | synthetic
    category: str
    path: str | None = None
    synth: dict[str, Any] | None = None  #: kwargs of ptrmgeo.synth.api.synth
    sea_level: float | None = None
    sha256: str | None = field(default=None, repr=False)  #: file, or generated float32 heights


def default_corpus(dems: str | Path = BUNDLED_DEMS, *, seeds: int = len(SYNTH_SEEDS),
                   synthetic: bool = True) -> list[CorpusMember]:
    """The corpus behind the packaged reference (see the module docstring).

    Parameters
    ----------
    dems : path
        Folder of the bundled real DEMs (default ``catalogs/dems``, relative to the
        working directory: run from the repository root).
    seeds : int
        Synthetic DEMs per category (seeds ``0 .. seeds-1``; default 3).
    synthetic : bool
        Include the synthetic members (default true).

    Examples
    --------
    >>> corpus = default_corpus()
    >>> len(corpus), corpus[0].path, corpus[-1].id
    (26, 'catalogs/dems/N42E001.hgt', 'SC-2')
    """

    dems = Path(dems)
    members = [CorpusMember(id=name.split(".")[0], group="real", category=cat,
                            path=str(dems / name), sea_level=sea)
               for name, (cat, sea) in REAL_MEMBERS.items()]
    if synthetic:
        members += [CorpusMember(id=f"{kind}-{seed}", group="synthetic", category=kind,
                                 synth={"kind": kind, "size": 512, "cell": 200.0, "seed": seed,
                                        **(LEGACY_LEM_PARAMS if kind in LEM_KINDS else {}),
                                        **(LEGACY_TALUS_PARAMS if kind == "ST" else {})})
                    for kind in SYNTH_KINDS for seed in range(seeds)]
    return members


def _relative(path: str, root: str | Path) -> str:
    """``path`` relative to ``root`` with '/' separators, for the shipped JSON."""
    return Path(os.path.relpath(Path(path).resolve(), Path(root).resolve())).as_posix()


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _load(member: CorpusMember) -> xr.DataArray:
    if member.synth is not None:
        spec = dict(member.synth)
        dem = synth(spec.pop("kind"), **spec)
        dem.attrs["source"] = member.id
        # hash of the generated heights: shows when a generator's output has changed
        values = np.ascontiguousarray(dem.values, dtype=np.float32)
        member.sha256 = hashlib.sha256(values.tobytes()).hexdigest()
        return dem
    if member.path is None:
        raise ParameterError(f"corpus member {member.id!r} has neither a path nor a synth recipe")

    member.sha256 = _sha256(member.path)
    return open_dem(member.path)


def synth_sea_level(dem: xr.DataArray) -> float | None:
    """The sea level a synthetic generator used (coastal erosion), if it recorded one.

    Read from ``attrs["params"]["sea_level_m"]`` (JSON) of a :func:`ptrmgeo.synth.api.synth`
    DEM; None when absent.

    Examples
    --------
    >>> import json
    >>> import xarray as xr
    >>> synth_sea_level(xr.DataArray([[0.0]], attrs={"params": json.dumps({"sea_level_m": 2})}))
    2.0
    >>> synth_sea_level(xr.DataArray([[0.0]])) is None
    True
    """
    try:
        level = json.loads(dem.attrs.get("params", "{}")).get("sea_level_m")
    except (TypeError, ValueError):
        return None
    return None if level is None else float(level)


def _forms_ptrmgeo(dem: xr.DataArray, params: GeomorphonParams) -> xr.DataArray:
    return geomorphons(dem, params, outputs=("forms",))


def grass_forms(oracle: str | Path) -> Callable[[xr.DataArray, GeomorphonParams], xr.DataArray]:
    """A forms function running real GRASS r.geomorphon through the oracle script."""
    import rasterio

    def run(dem: xr.DataArray, params: GeomorphonParams) -> xr.DataArray:
        opts = params.grass_options()
        with tempfile.TemporaryDirectory() as tmp:
            src, dst = Path(tmp) / "dem.tif", Path(tmp) / "forms.tif"
            dem.rio.to_raster(src, dtype="float32", nodata=np.nan)
            subprocess.run([str(oracle), str(src), str(dst), *opts], check=True,
                           capture_output=True, text=True)
            with rasterio.open(dst) as f:
                values = f.read(1)
        import xarray as xr

        return xr.DataArray(values.astype(np.uint8), dims=("y", "x"), coords=dem.coords)

    return run


def build_reference(
    corpus: Sequence[CorpusMember] | None = None,
    *,
    target_res: float = 200.0,
    geomorphon: GeomorphonParams | dict[str, Any] | None = None,
    forms_fn: Callable[[xr.DataArray, GeomorphonParams], xr.DataArray] | None = None,
    engine: str = "ptrmgeo.geomorphons",
    name: str = "ptrmgeo-reference-v1",
    root: str | Path = ".",
) -> dict[str, Any]:
    """Per-class min/max coverage over ``corpus`` (default :func:`default_corpus`).

    Returns a JSON-able dict: ``lo``/``hi`` per paper class, ``recipe`` (resolution,
    geomorphon parameters, engine, members), ``members`` (each one's fractions; a file's
    ``path`` relative to ``root``, default the working directory, and its ``sha256``).
    ``forms_fn(dem, params)`` computes forms (default :func:`ptrmgeo.geomorphons`);
    ``geomorphon`` overrides the presets' parameters (GRASS defaults).
    """
    members = list(default_corpus() if corpus is None else corpus)
    if not members:
        raise ParameterError("reference corpus is empty")

    geomorphon = GeomorphonParams.of(geomorphon)
    params = geomorphon.to_dict()
    fn = forms_fn or _forms_ptrmgeo
    rows = []
    for k, m in enumerate(members, start=1):
        dem = _load(m)
        if m.synth is not None and m.sea_level is None:
            m.sea_level = synth_sea_level(dem)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ScaleWarning)
            prepared = prepare_dem(dem, target_res=target_res, sea_level=m.sea_level)
        forms = fn(prepared, geomorphon)
        hist = form_histogram(forms)
        frac = {n: float(hist.loc[n, "fraction"]) for n in PAPER_ORDER}
        record = {k2: v for k2, v in asdict(m).items() if v is not None}
        if m.path is not None:
            record["path"] = _relative(m.path, root)
        rows.append({**record,
                     "cells": [int(s) for s in forms.shape], "n_valid": hist.attrs["n_valid"],
                     "fractions": frac})
        log.info("%d/%d %s: %d x %d cells", k, len(members), m.id, *forms.shape)
    mat = np.array([[r["fractions"][n] for n in PAPER_ORDER] for r in rows])
    lo, hi = mat.min(axis=0), mat.max(axis=0)
    flat = [n for n, a, b in zip(PAPER_ORDER, lo, hi, strict=True) if not b > a]
    if flat:
        raise InputError(f"reference corpus has the same coverage of {flat} in every member")
    groups = sorted({r["group"] for r in rows})
    return {
        "name": name,
        "description": (
            f"per-class min/max coverage over {len(rows)} DEMs ({', '.join(groups)}) at "
            f"{target_res:g} m, geomorphons search={params['search']} skip={params['skip']} "
            f"flat={params['flat']} dist={params['dist']}"
        ),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "lo": {n: float(v) for n, v in zip(PAPER_ORDER, lo, strict=True)},
        "hi": {n: float(v) for n, v in zip(PAPER_ORDER, hi, strict=True)},
        "recipe": {
            "target_res": float(target_res),
            "geomorphon": params,
            "engine": engine,
            "prepare": "ptrmgeo.ptrm.prepare.prepare_dem (AEQD for lat-lon, average/bilinear)",
            "synth": "ptrmgeo.synth.api.synth(kind, size=512, cell=200, seed=s), defaults "
            "(ST, SF, SC: the landscape-evolution parameters in each member's synth), "
            "sea masked at the generator's recorded sea_level_m (SC); "
            "a member's sha256 hashes its generated float32 heights (generators may change)",
        },
        "members": rows,
    }


@dataclass
class MemberCheck:
    """What :func:`check_members` found: ids that hash as recorded, that changed (or
    cannot be made), and real members whose file is not there to check."""

    root: Path | None  #: the folder real member paths were taken from
    ok: list[str] = field(default_factory=list)
    stale: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


def member_root(root: str | Path | None = None) -> Path | None:
    """The folder a reference's relative member paths (``catalogs/dems/...``) start from:
    ``root`` when given, else the working directory when it holds ``catalogs/dems``, else
    None (an installed release run outside a clone: the bundled real DEMs ship with the
    repository, not with the package; the CLI also tries an editable install's tree).
    """
    if root is not None:
        return Path(root)
    return Path.cwd() if (Path.cwd() / BUNDLED_DEMS).is_dir() else None


def check_members(ref: dict[str, Any], *, root: str | Path | None = None,
                  synthetic: bool = True) -> MemberCheck:
    """Hash every member of ``ref`` again (real files from :func:`member_root`, synthetic
    ones regenerated unless ``synthetic`` is false); a real member whose file is absent
    is *missing*, not stale."""
    base = member_root(root)
    out = MemberCheck(root=base)
    for row in ref.get("members", []):
        path = row.get("path")
        if path is None and not synthetic:
            continue
        if path is not None and not Path(path).is_absolute():
            if base is None or not (base / path).is_file():
                out.missing.append(row["id"])
                continue
            path = str(base / path)
        member = CorpusMember(
            id=row["id"], group=row.get("group", ""), category=row.get("category", ""),
            path=path, synth=row.get("synth"), sea_level=row.get("sea_level"),
        )
        recorded = row.get("sha256")
        try:
            _load(member)
        except Exception as exc:  # noqa: BLE001 - a member that cannot be made is stale
            log.warning("%s: %s", member.id, exc)
            out.stale.append(member.id)
            continue
        (out.ok if recorded is not None and member.sha256 == recorded
         else out.stale).append(member.id)
    return out


def stale_members(ref: dict[str, Any], *, root: str | Path = ".") -> list[str]:
    """Ids of members whose file or generated heights no longer match the recorded hash
    (a real member whose file is absent counts as stale here; see :func:`check_members`).

    Relative member paths are taken from ``root`` (default the working directory).
    """
    found = check_members(ref, root=root)
    return [r["id"] for r in ref.get("members", []) if r["id"] in {*found.stale,
                                                                     *found.missing}]


def write_reference(ref: dict[str, Any], path: str | Path) -> Path:
    """Write a reference as JSON (keys in a stable order)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(ref, indent=1) + "\n")
    return path
