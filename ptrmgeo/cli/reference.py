"""``ptrmgeo reference``: rebuild (or check) the presets' min-max reference JSON."""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path
from typing import Any

from ptrmgeo.ptrm.reference import BUNDLED_DEMS, REFERENCE_FILE, SYNTH_SEEDS


def _packaged() -> Path:
    """Where the package's reference lives (a file of an installed or editable package)."""
    return Path(str(resources.files("ptrmgeo").joinpath("data", REFERENCE_FILE)))


def register(subparsers: Any) -> None:
    """Add ``reference``."""
    from ptrmgeo.ptrm import reference

    p = subparsers.add_parser(
        "reference",
        help="rebuild the min-max reference of the paper presets (bundled + synthetic DEMs)",
        description=reference.__doc__,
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
                        "it exists) still hash as recorded; exit 1 if any changed")


def run(args: argparse.Namespace) -> int:
    """Build and write the reference from parsed options (or --check it)."""
    from ptrmgeo.forms import PAPER_ORDER
    from ptrmgeo.ptrm.model import load_reference
    from ptrmgeo.ptrm.reference import (
        build_reference,
        default_corpus,
        grass_forms,
        stale_members,
        write_reference,
    )

    out = Path(args.out) if args.out else _packaged()
    if args.check:
        ref = load_reference(out if args.out and out.exists() else None)
        stale = stale_members(ref)
        if stale:
            print(f"stale members (rebuild the reference): {', '.join(stale)}")
            return 1
        print(f"all {len(ref['members'])} members hash as recorded")
        return 0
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
