"""``ptrmgeo plot forms|histogram|ptrm-map``: PNG figures."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("plot", help="figures: forms map, class histogram, PTRM map, scores")
    sub = p.add_subparsers(dest="plot_kind", metavar="KIND", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--dpi", type=int, default=100, help="dots per inch (default 100)")
    common.add_argument("--title", default=None)

    def kind(name: str, func: Any, metavar: str, help_text: str) -> argparse.ArgumentParser:
        k = sub.add_parser(name, parents=[common], help=help_text)
        k.add_argument("input", metavar=metavar)
        k.add_argument("output", metavar="OUT.png")
        k.set_defaults(func=func)
        return k

    kind("forms", _forms, "FORMS.tif", "forms raster in GRASS colours")
    h = kind("histogram", _histogram, "FORMS.tif",
             "10-class histogram of a forms raster (or of a DEM's forms)")
    h.add_argument("--reference", metavar="FORMS2.tif", help="a second forms raster to compare")
    m = kind("ptrm-map", _ptrm_map, "PTRM.tif|PTRM.zarr", "PTRM map (from 'ptrmgeo map')")
    m.add_argument("--vmin", type=float, default=None)
    m.add_argument("--vmax", type=float, default=None)
    sc = kind("scores", _scores, "SCORES.csv|.parquet",
              "a scores table's PTRM (or another column) per category")
    sc.add_argument("--column", default="ptrm", help="column to plot (default ptrm)")


def _forms(args: argparse.Namespace) -> int:
    from ptrmgeo.plot import plot_forms
    from ptrmgeo.ptrm.api import open_forms

    out = plot_forms(open_forms(args.input), args.output, title=args.title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def _histogram(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.plot import plot_histogram
    from ptrmgeo.ptrm.api import open_forms
    from ptrmgeo.ptrm.histogram import form_histogram

    hist = form_histogram(open_forms(args.input))
    ref = form_histogram(open_forms(args.reference)) if args.reference else None
    out = plot_histogram(hist, args.output, reference=ref, label=Path(args.input).stem,
                         reference_label=Path(args.reference).stem if args.reference else "",
                         title=args.title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def _ptrm_map(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.errors import InputError
    from ptrmgeo.plot import plot_ptrm_map

    src = Path(args.input)
    if not src.exists():
        raise InputError(f"{src}: file not found")
    if src.suffix.lower() == ".zarr":
        from ptrmgeo.io.zarr_store import open_result

        data = open_result(src)["ptrm"].load()
    else:
        import rioxarray

        data = rioxarray.open_rasterio(src, masked=True).squeeze("band", drop=True)
        data.attrs.setdefault("window", "")
    out = plot_ptrm_map(data, args.output, title=args.title, vmin=args.vmin, vmax=args.vmax,
                        dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def _scores(args: argparse.Namespace) -> int:
    from ptrmgeo.io.catalog import read_results
    from ptrmgeo.plot import plot_scores

    out = plot_scores(read_results(args.input), args.output, column=args.column,
                      title=args.title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0
