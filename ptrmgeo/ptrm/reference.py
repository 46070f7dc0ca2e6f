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

Rebuild: ``ptrmgeo reference --out ptrmgeo/data/ptrm_reference.json`` (or
``python -m ptrmgeo.ptrm.reference``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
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

if TYPE_CHECKING:
    import xarray as xr

#: package data file holding the presets' frozen min-max reference (defined here, in a
#: light module, so that ``ptrmgeo --help`` does not load pandas or xarray)
REFERENCE_FILE = "ptrm_reference.json"

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[2]
BUNDLED_DEMS = REPO / "catalogs" / "dems"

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
#: synthetic categories and seeds in the default corpus (512 x 512 cells of 200 m)
SYNTH_KINDS: tuple[str, ...] = ("SP", "SR", "SM", "ST", "SF", "SC")
SYNTH_SEEDS: tuple[int, ...] = (0, 1, 2)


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


def default_corpus(dems: Path = BUNDLED_DEMS) -> list[CorpusMember]:
    """The corpus behind the packaged reference (see the module docstring)."""
    members = []
    for name, (cat, sea) in REAL_MEMBERS.items():
        members.append(CorpusMember(id=name.split(".")[0], group="real", category=cat,
                                    path=str(dems / name), sea_level=sea))
    for kind in SYNTH_KINDS:
        for seed in SYNTH_SEEDS:
            members.append(CorpusMember(
                id=f"{kind}-{seed}", group="synthetic", category=kind,
                synth={"kind": kind, "size": 512, "cell": 200.0, "seed": seed},
            ))
    return members


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _load(member: CorpusMember) -> xr.DataArray:
    if member.synth is not None:
        from ptrmgeo.synth.api import synth

        spec = dict(member.synth)
        dem = synth(spec.pop("kind"), **spec)
        dem.attrs["source"] = member.id
        # hash of the generated heights: shows when a generator's output has changed
        values = np.ascontiguousarray(dem.values, dtype=np.float32)
        member.sha256 = hashlib.sha256(values.tobytes()).hexdigest()
        return dem
    if member.path is None:
        raise ParameterError(f"corpus member {member.id!r} has neither a path nor a synth recipe")
    from ptrmgeo.io.dem import open_dem

    member.sha256 = _sha256(member.path)
    return open_dem(member.path)


def _synth_sea_level(dem: xr.DataArray) -> float | None:
    """The sea level a synthetic generator used (coastal erosion), if it recorded one."""
    try:
        level = json.loads(dem.attrs.get("params", "{}")).get("sea_level_m")
    except (TypeError, ValueError):
        return None
    return None if level is None else float(level)


def _forms_ptrmgeo(dem: xr.DataArray, params: dict[str, Any]) -> xr.DataArray:
    from ptrmgeo.geomorphon.api import geomorphons

    return geomorphons(dem, outputs=("forms",), **params)


def grass_forms(oracle: str | Path) -> Callable[[xr.DataArray, dict[str, Any]], xr.DataArray]:
    """A forms function running real GRASS r.geomorphon through the oracle script."""
    import rasterio

    def run(dem: xr.DataArray, params: dict[str, Any]) -> xr.DataArray:
        opts = [f"search={params['search']}", f"skip={params['skip']}",
                f"flat={params['flat']}", f"dist={params['dist']}",
                f"comparison={params['comparison']}"]
        if params.get("units") == "meters":
            opts.append("-m")
        if params.get("extended"):
            opts.append("-e")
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
    geomorphon: dict[str, Any] | None = None,
    forms_fn: Callable[[xr.DataArray, dict[str, Any]], xr.DataArray] | None = None,
    engine: str = "ptrmgeo.geomorphons",
    name: str = "ptrmgeo-reference-v1",
) -> dict[str, Any]:
    """Per-class min/max coverage over ``corpus`` (default :func:`default_corpus`).

    Returns a JSON-able dict: ``lo``/``hi`` per paper class, ``recipe`` (resolution,
    geomorphon parameters, engine, members), ``members`` (each one's fractions).
    ``forms_fn(dem, params)`` computes forms (default :func:`ptrmgeo.geomorphons`).
    """
    members = list(default_corpus() if corpus is None else corpus)
    if not members:
        raise ParameterError("reference corpus is empty")
    from ptrmgeo.ptrm.histogram import form_histogram
    from ptrmgeo.ptrm.model import DEFAULT_GEOMORPHON
    from ptrmgeo.ptrm.prepare import ScaleWarning, prepare_dem

    params = {**DEFAULT_GEOMORPHON, **(geomorphon or {})}
    fn = forms_fn or _forms_ptrmgeo
    rows = []
    for k, m in enumerate(members, start=1):
        dem = _load(m)
        if m.synth is not None and m.sea_level is None:
            m.sea_level = _synth_sea_level(dem)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ScaleWarning)
            prepared = prepare_dem(dem, target_res=target_res, sea_level=m.sea_level)
        forms = fn(prepared, params)
        hist = form_histogram(forms)
        frac = {n: float(hist.loc[n, "fraction"]) for n in PAPER_ORDER}
        rows.append({**{k2: v for k2, v in asdict(m).items() if v is not None},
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
            "synth": "ptrmgeo.synth.api.synth(kind, size=512, cell=200, seed=s), defaults, "
            "sea masked at the generator's recorded sea_level_m (SC); "
            "a member's sha256 hashes its generated float32 heights (generators may change)",
        },
        "members": rows,
    }


def stale_members(ref: dict[str, Any]) -> list[str]:
    """Ids of members whose file or generated heights no longer match the recorded hash."""
    stale = []
    for row in ref.get("members", []):
        member = CorpusMember(
            id=row["id"], group=row.get("group", ""), category=row.get("category", ""),
            path=row.get("path"), synth=row.get("synth"), sea_level=row.get("sea_level"),
        )
        recorded = row.get("sha256")
        try:
            _load(member)
        except Exception as exc:  # noqa: BLE001 - a member that cannot be made is stale
            log.warning("%s: %s", member.id, exc)
            stale.append(member.id)
            continue
        if recorded is None or member.sha256 != recorded:
            stale.append(member.id)
    return stale


def write_reference(ref: dict[str, Any], path: str | Path) -> Path:
    """Write a reference as JSON (keys in a stable order)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(ref, indent=1) + "\n")
    return path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of the reference builder (shared by the CLI and ``python -m``)."""
    default = Path(__file__).resolve().parents[1] / "data" / REFERENCE_FILE
    p.add_argument("--out", default=str(default), help=f"output JSON (default {default})")
    p.add_argument("--target-res", type=float, default=200.0)
    p.add_argument("--seeds", type=int, default=len(SYNTH_SEEDS),
                   help="synthetic DEMs per category (default 3)")
    p.add_argument("--no-synthetic", action="store_true", help="bundled real DEMs only")
    p.add_argument("--grass-oracle", default=None,
                   help="compute forms with real GRASS through this oracle script instead")
    p.add_argument("--check", action="store_true",
                   help="only check that the members of the packaged reference (or --out, if "
                        "it exists) still hash as recorded; exit 1 if any changed")


def run(args: argparse.Namespace) -> int:
    """Build and write the reference from parsed options (or --check it)."""
    if args.check:
        from ptrmgeo.ptrm.model import load_reference

        ref = load_reference(args.out if Path(args.out).exists() else None)
        stale = stale_members(ref)
        if stale:
            print(f"stale members (rebuild the reference): {', '.join(stale)}")
            return 1
        print(f"all {len(ref['members'])} members hash as recorded")
        return 0
    corpus = [m for m in default_corpus()
              if m.group == "real" or (not args.no_synthetic and m.synth
                                       and m.synth["seed"] < args.seeds)]
    if not args.no_synthetic:
        corpus += [
            CorpusMember(id=f"{k}-{s}", group="synthetic", category=k,
                         synth={"kind": k, "size": 512, "cell": 200.0, "seed": s})
            for k in SYNTH_KINDS for s in range(len(SYNTH_SEEDS), args.seeds)
        ]
    fn, engine = None, "ptrmgeo.geomorphons"
    if args.grass_oracle:
        fn, engine = grass_forms(args.grass_oracle), "GRASS r.geomorphon (oracle)"
    ref = build_reference(corpus, target_res=args.target_res, forms_fn=fn, engine=engine)
    out = write_reference(ref, args.out)
    print(f"reference over {len(ref['members'])} DEMs -> {out}")
    for n in PAPER_ORDER:
        print(f"  {n:<11} lo {ref['lo'][n]:.4f}  hi {ref['hi'][n]:.4f}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m ptrmgeo.ptrm.reference``."""
    p = argparse.ArgumentParser(prog="python -m ptrmgeo.ptrm.reference", description=__doc__)
    add_arguments(p)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    return run(p.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
