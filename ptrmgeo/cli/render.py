"""``ptrmgeo render`` and ``ptrmgeo render-catalog``: study stimuli as PNG."""

from __future__ import annotations

import argparse
import logging

log = logging.getLogger(__name__)


#: RenderSettings fields offered as options, with their help (defaults: RenderSettings's)
_OPTIONS = {
    "exaggeration": "vertical exaggeration over true metres",
    "azimuth": "compass direction from the terrain centre to the camera, degrees",
    "elevation": "camera elevation above the horizon, degrees",
    "supersample": "samples per pixel per axis (3 = 9 per pixel)",
    "low": "normalised height below which flat ground is sand",
    "high": "normalised height above which ground is stone",
    "steep": "slope in degrees (rendered surface) above which ground is stone",
}


def _add_settings(p: argparse.ArgumentParser) -> None:
    from ptrmgeo.reports.render_settings import RenderSettings

    d = RenderSettings()
    p.add_argument("--size", default=f"{d.width}x{d.height}",
                   help=f"image size WIDTHxHEIGHT (default {d.width}x{d.height})")
    for name, text in _OPTIONS.items():
        value = getattr(d, name)
        p.add_argument(f"--{name}", type=type(value), default=value,
                       help=f"{text} (default {value})")


def _settings(args: argparse.Namespace):
    from ptrmgeo.reports.render_settings import RenderSettings, parse_size

    w, h = parse_size(args.size)
    s = RenderSettings(width=w, height=h, **{n: getattr(args, n) for n in _OPTIONS})
    s.validate()
    return s


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``render`` and ``render-catalog``."""
    p = subparsers.add_parser("render", help="render one DEM as a study stimulus (PNG)",
                              description="Perspective sky-lit rendering of a DEM, as in the "
                              "PTRM study: same settings for every terrain, deterministic.")
    p.add_argument("dem", help="DEM file (GeoTIFF, .hgt, .hgt.zip, ...)")
    p.add_argument("out", help="output PNG")
    _add_settings(p)
    p.set_defaults(func=_render)

    c = subparsers.add_parser("render-catalog", help="render every DEM of a catalog CSV",
                              description="Render each catalog row (id,path,...; path relative "
                              "to the catalog) to OUTDIR/<id>.png and write OUTDIR/stimuli.csv.")
    c.add_argument("catalog", help="catalog CSV with columns id,path[,group,category,score]")
    c.add_argument("outdir", help="output folder")
    c.add_argument("--skip-existing", action="store_true", help="keep PNGs that already exist")
    _add_settings(c)
    c.set_defaults(func=_render_catalog)


def _render(args: argparse.Namespace) -> int:
    from ptrmgeo.reports.render import render_file

    out = render_file(args.dem, args.out, _settings(args))
    print(out)
    return 0


def _render_catalog(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ptrmgeo.errors import PtrmgeoError
    from ptrmgeo.reports.render import render_file
    from ptrmgeo.study.catalog import read_catalog

    settings = _settings(args)
    cat = read_catalog(args.catalog)
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    images, status = [], []
    for i, row in enumerate(cat.itertuples(index=False), 1):
        png = outdir / f"{row.id}.png"
        try:
            if not (args.skip_existing and png.exists()):
                render_file(row.path, png, settings)
            images.append(png.name)
            status.append("ok")
            log.info("[%d/%d] %s -> %s", i, len(cat), row.id, png)
        except PtrmgeoError as exc:  # one bad DEM must not stop the batch
            images.append("")
            status.append(f"error: {exc}")
            log.error("[%d/%d] %s: %s", i, len(cat), row.id, exc)
    table = cat.drop(columns=["path"]).assign(image=images, dem=cat["path"], status=status)
    table.to_csv(outdir / "stimuli.csv", index=False)
    n_bad = sum(s != "ok" for s in status)
    print(f"{len(cat) - n_bad} stimuli in {outdir}, {n_bad} failed "
          f"(index: {outdir / 'stimuli.csv'})")
    return 0 if n_bad == 0 else 1
