"""``ptrmgeo reference``: rebuild (or check) the presets' min-max reference JSON."""

from __future__ import annotations

import argparse
import ast
import importlib.util
from importlib import resources
from pathlib import Path
from typing import Any

from ptrmgeo.ptrm.defaults import BUNDLED_DEMS, REFERENCE_FILE, SYNTH_SEEDS


def _module_doc(name: str) -> str | None:
    """A module's docstring, read from its source without importing it (``--help`` stays
    light: the reference builder loads the geomorphon kernels and the generators)."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        return None
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text()), clean=False)


def _packaged() -> Path:
    """Where the package's reference lives (a file of an installed or editable package)."""
    return Path(str(resources.files("ptrmgeo").joinpath("data", REFERENCE_FILE)))


def _source_tree() -> Path | None:
    """The working directory when it holds the bundled DEMs, else the source tree of an
    editable install (or a clone on PYTHONPATH) when it does; None for a release."""
    for candidate in (Path.cwd(), Path(__file__).resolve().parents[2]):
        if (candidate / BUNDLED_DEMS).is_dir():
            return candidate
    return None


def register(subparsers: Any) -> None:
    """Add ``reference``."""
    p = subparsers.add_parser(
        "reference",
        help="rebuild the min-max reference of the paper presets (bundled + synthetic DEMs)",
        description=_module_doc("ptrmgeo.ptrm.reference"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.set_defaults(func=run)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of the reference builder."""
    p.add_argument("--out", default=None,
                   help=f"output JSON (default: the package's data/{REFERENCE_FILE})")
    p.add_argument("--dems", default=str(BUNDLED_DEMS),
                   help=f"folder of the bundled real DEMs (default {BUNDLED_DEMS}: run from the "
                        "repository root, member paths are recorded relative to it)")
    p.add_argument("--target-res", type=float, default=200.0)
    p.add_argument("--seeds", type=int, default=len(SYNTH_SEEDS),
                   help=f"synthetic DEMs per category (default {len(SYNTH_SEEDS)})")
    p.add_argument("--no-synthetic", action="store_true", help="bundled real DEMs only")
    p.add_argument("--grass-oracle", default=None,
                   help="compute forms with real GRASS through this oracle script instead")
    p.add_argument("--check", action="store_true",
                   help="only check that the members of the packaged reference (or --out, if "
                        "it exists) still hash as recorded; exit 1 if any changed. Real "
                        "members are read from --root (default: the working directory, or "
                        "the source tree of an editable install, when it holds catalogs/dems)"
                        "; with --no-synthetic only they are checked")
    p.add_argument("--root", default=None, metavar="CLONE",
                   help="--check: the repository clone the real members' paths "
                        "(catalogs/dems/...) are relative to")


def run(args: argparse.Namespace) -> int:
    """Build and write the reference from parsed options (or --check it)."""
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.ptrm.model import load_reference
    from ptrmgeo.ptrm.reference import (
        build_reference,
        default_corpus,
        grass_forms,
        write_reference,
    )

    out = Path(args.out) if args.out else _packaged()
    if args.check:
        return _check(load_reference(out if args.out and out.exists() else None), args)
    corpus = default_corpus(args.dems, seeds=args.seeds, synthetic=not args.no_synthetic)
    fn, engine = None, "ptrmgeo.geomorphons"
    if args.grass_oracle:
        fn, engine = grass_forms(args.grass_oracle), "GRASS r.geomorphon (oracle)"
    ref = build_reference(corpus, target_res=args.target_res, forms_fn=fn, engine=engine)
    path = write_reference(ref, out)
    print(f"reference over {len(ref['members'])} DEMs -> {path}")
    for n in PAPER_ORDER:
        print(f"  {n:<11} lo {ref['lo'][n]:.4f}  hi {ref['hi'][n]:.4f}")
    return 0


def _check(ref: dict[str, Any], args: argparse.Namespace) -> int:
    """``--check``: 1 when a member changed; members that could not be checked are named,
    with what is needed to check them."""
    from ptrmgeo.ptrm.reference import check_members

    found = check_members(ref, root=args.root or _source_tree(),
                          synthetic=not args.no_synthetic)
    if found.stale:
        print(f"stale members (rebuild the reference): {', '.join(found.stale)}")
    if found.missing:
        where = (f"not under {found.root}" if found.root is not None else
                 "not here: the bundled real DEMs ship with the repository "
                 f"({BUNDLED_DEMS}/), not with the installed package")
        print(f"{len(found.missing)} real member(s) not checked, their files are {where}: "
              f"{', '.join(found.missing)}; to check them run from a clone's root or pass "
              "--root CLONE")
    if found.stale:
        return 1
    print(f"{len(found.ok)} of {len(ref['members'])} members checked: all hash as recorded")
    return 0
