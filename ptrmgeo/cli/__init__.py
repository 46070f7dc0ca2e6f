"""The ``ptrmgeo`` command line: thin parsers that call the API.

Each module in this package that defines ``register(subparsers)`` adds one or more
subcommands; the parser it adds sets ``func`` (called with the parsed namespace,
returning an exit code).  Modules import heavy dependencies inside their handlers so
that ``ptrmgeo --help`` stays fast.  A :class:`ptrmgeo.errors.PtrmgeoError` is printed
as one line, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Sequence

from ptrmgeo import __version__
from ptrmgeo.cli._parser import Parser
from ptrmgeo.errors import PtrmgeoError

log = logging.getLogger("ptrmgeo")


def build_parser() -> argparse.ArgumentParser:
    """The full parser, with every subcommand found in this package."""
    parser = Parser(
        prog="ptrmgeo",
        description="GRASS-exact geomorphons at scale and the Perceived Terrain Realism Metric.",
    )
    parser.add_argument("--version", action="version", version=f"ptrmgeo {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def _setup_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.DEBUG if verbose > 1 else logging.INFO)
    from ptrmgeo.io.storage import RedactSecrets

    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    for handler in logging.getLogger().handlers:  # object-storage secrets never reach a log
        handler.addFilter(RedactSecrets())
    if verbose < 2:
        for noisy in ("distributed", "numba", "rasterio", "matplotlib", "fiona", "PIL",
                      "botocore", "boto3", "urllib3"):
            logging.getLogger(noisy).setLevel(logging.WARNING)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ptrmgeo`` console script."""
    # distributed configures its own loggers at import; keep them quiet unless -vv
    os.environ.setdefault("DASK_DISTRIBUTED__LOGGING__DISTRIBUTED", "warning")
    # GDAL's block cache defaults to 5 % of RAM per process; chunked reads of big mosaics
    # do not need it, and it would dominate the memory of a batch job
    os.environ.setdefault("GDAL_CACHEMAX", "256")
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    words = None
    if "--" in argv and "jobscript" in argv[:argv.index("--")]:
        # the command a job script runs, taken whole (argparse's subparsers mishandle "--")
        cut = argv.index("--")
        argv, words = argv[:cut], argv[cut + 1:]
    args = parser.parse_args(argv)
    if words is not None:
        args.words = words
    _setup_logging(args.verbose, args.quiet)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PtrmgeoError as exc:
        print(f"ptrmgeo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ptrmgeo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
