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

    kind("forms", _forms, "FORMS.tif|FORMS.zarr", "forms raster in GRASS colours")
    h = kind("histogram", _histogram, "FORMS.tif|FORMS.zarr|DEM",
             "10-class histogram of a forms raster (or of a DEM's forms)")
    h.add_argument("--reference", metavar="FORMS2.tif|DEM2",
                   help="a second forms raster (or DEM) to compare")
    from ptrmgeo.cli.geomorphons import add_geomorphon_arguments

    add_geomorphon_arguments(h)
    m = kind("ptrm-map", _ptrm_map, "PTRM.tif|PTRM.zarr", "PTRM map (from 'ptrmgeo map')")
    m.add_argument("--stretch", action="store_true",
                   help="spread the colours over the map's values (default: PTRM's own "
                        "0..1 scale, so that maps compare)")
    m.add_argument("--vmin", type=float, default=None, help="low end of the colour scale")
    m.add_argument("--vmax", type=float, default=None, help="high end of the colour scale")
    m.add_argument("--hillshade", default="auto", metavar="DEM|auto|none",
                   help="grey hillshade of this DEM under the colours; 'auto' (default): "
                        "the map's own DEM or mosaic when it is readable from here and at "
                        "most 50 M cells; 'none': no hillshade")
    sc = kind("scores", _scores, "SCORES.csv|.parquet",
              "a scores table's PTRM (or another column) per category")
    sc.add_argument("--column", default="ptrm", help="column to plot (default ptrm)")


def _forms(args: argparse.Namespace) -> int:
    from ptrmgeo.io.forms import open_forms
    from ptrmgeo.reports.plot import plot_forms

    out = plot_forms(open_forms(args.input), args.output, title=args.title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def _histogram(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.ptrm.histogram import form_histogram
    from ptrmgeo.reports.plot import plot_histogram

    forms = _forms_of(args.input, args)
    hist = form_histogram(forms)
    ref = form_histogram(_forms_of(args.reference, args)) if args.reference else None
    title = args.title or (f"geomorphon classes of {Path(args.input).name}"
                           + (f" ({forms.attrs['computed']})" if "computed" in forms.attrs
                              else ""))
    out = plot_histogram(hist, args.output, reference=ref, label=Path(args.input).stem,
                         reference_label=Path(args.reference).stem if args.reference else "",
                         title=title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def _forms_of(path: str, args: argparse.Namespace) -> Any:
    """A forms raster as it is; a DEM: its forms at the geomorphon options (GRASS's defaults)."""
    import logging
    from pathlib import Path

    from ptrmgeo.cli.geomorphons import geomorphon_setting
    from ptrmgeo.io.forms import is_forms_file, is_zarr_store, open_forms

    p = Path(path)
    if is_zarr_store(p) or is_forms_file(p):
        return open_forms(p)
    from ptrmgeo import geomorphons
    from ptrmgeo.geomorphon.firstrun import announce_compile
    from ptrmgeo.io.dem import open_dem

    setting = geomorphon_setting(args, str(path))
    kwargs = setting.to_dict()
    logging.getLogger(__name__).info(
        "%s: a DEM, not a forms raster: computing its forms (%s)", path,
        ", ".join(f"{k}={v}" for k, v in kwargs.items()))
    announce_compile()
    forms = geomorphons(open_dem(p), setting)
    forms.attrs["computed"] = "forms at " + ", ".join(
        f"{k} {v}" for k, v in kwargs.items() if k in ("search", "skip", "flat"))
    return forms


def _ptrm_map(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.errors import InputError
    from ptrmgeo.reports.plot import plot_ptrm_map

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
                        stretch=args.stretch, hillshade=_hillshade_dem(args.hillshade, data, src),
                        dpi=args.dpi)
    print(f"wrote {out}")
    return 0


#: the largest DEM (cells) that --hillshade auto reads for the hillshade
AUTO_HILLSHADE_CELLS = 50_000_000


def _hillshade_dem(choice: str, data: Any, src: Any) -> Any:
    """The DEM for ``--hillshade``: given, none, or (auto) the map's own source."""
    import logging
    from pathlib import Path

    from ptrmgeo.errors import InputError, PtrmgeoError

    if choice == "none":
        return None
    if choice != "auto":
        if not Path(choice).exists():
            raise InputError(f"{choice}: --hillshade DEM not found")
        return choice
    log = logging.getLogger(__name__)
    source = str(data.attrs.get("source", "")).strip()
    if not source or " " in source:
        log.info("no hillshade: the map's source %r is not one DEM or mosaic (give "
                 "--hillshade DEM)", source)
        return None
    from ptrmgeo.io.dem import open_dem

    for candidate in (source, str(Path(src).parent / source)):
        try:
            dem = open_dem(candidate, chunks=4096)  # lazy: only its size is looked at here
        except PtrmgeoError:
            continue
        if dem.size > AUTO_HILLSHADE_CELLS:
            log.info("no hillshade: the map's DEM %s has %d cells, too many to read for "
                     "one (give --hillshade with a coarser DEM)", candidate, dem.size)
            return None
        return dem
    log.info("no hillshade: the map's source %r is not readable from here (give "
             "--hillshade DEM)", source)
    return None


def _scores(args: argparse.Namespace) -> int:
    from ptrmgeo.io.catalog import read_results
    from ptrmgeo.reports.plot import plot_scores

    out = plot_scores(read_results(args.input), args.output, column=args.column,
                      title=args.title, dpi=args.dpi)
    print(f"wrote {out}")
    return 0
