"""The seven r.geomorphon parameters, in one frozen value: defaults, validation, GRASS, JSON, CLI.

:class:`GeomorphonParams` is the one place the parameters of GRASS GIS 8.2.1
``r.geomorphon`` are defined: their names, defaults (GRASS's own), meaning and units, the
checks that need no grid, their GRASS command-line text, their JSON form and the
command-line options generated from them.  Checks that need the grid (a search radius in
metres shorter than one cell, skip >= search once both are whole cells) stay with the
grid arithmetic (:func:`ptrmgeo.geomorphon.grid.derive_constants`).

Examples
--------
>>> p = GeomorphonParams(search=10, flat=2)
>>> p.flat, p.comparison
(2.0, 'anglev1')
>>> p.grass_options()
['search=10', 'skip=0', 'flat=2.0', 'dist=0.0', 'comparison=anglev1']
>>> GeomorphonParams.from_json(p.to_json()) == p
True
>>> GeomorphonParams(search=3, skip=3)
Traceback (most recent call last):
...
ptrmgeo.errors.ParameterError: skip (3) must be smaller than search (3)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from ptrmgeo.errors import ParameterError

#: r.geomorphon's zenith/nadir comparison modes, in GRASS's order
COMPARISONS: tuple[str, ...] = ("anglev1", "anglev2", "anglev2_distance")
#: units of ``search``, ``skip`` and ``dist`` (GRASS: cells, or metres with ``-m``)
UNITS: tuple[str, ...] = ("cells", "meters")

Comparison = Literal["anglev1", "anglev2", "anglev2_distance"]
Units = Literal["cells", "meters"]


def _help(text: str) -> dict[str, str]:
    return {"help": text}


@dataclass(frozen=True, kw_only=True)
class GeomorphonParams:
    """Parameters of r.geomorphon (GRASS 8.2.1 names, meaning and defaults).

    Parameters
    ----------
    search : int
        Outer search radius: cells, or metres with ``units="meters"``; >= 1.
    skip : int
        Inner skip radius: cells or metres; >= 0 and smaller than ``search``.
    flat : float
        Flatness threshold, degrees; > 0.
    dist : float
        Flatness distance: cells or metres; 0 switches it off.
    comparison : {"anglev1", "anglev2", "anglev2_distance"}
        Zenith/nadir comparison mode.
    units : {"cells", "meters"}
        Units of ``search``, ``skip`` and ``dist`` (``"metres"`` is accepted).
    extended : bool
        The extended form correction (GRASS ``-e``).

    Raises
    ------
    ParameterError
        For a value r.geomorphon would refuse whatever the grid.
    """

    search: int = field(default=3, metadata=_help(
        "outer search radius: cells, or metres with --meters"))
    skip: int = field(default=0, metadata=_help(
        "inner skip radius: cells, or metres with --meters"))
    flat: float = field(default=1.0, metadata=_help("flatness threshold in degrees"))
    dist: float = field(default=0.0, metadata=_help(
        "flatness distance: cells, or metres with --meters; 0 = off"))
    comparison: Comparison = field(default="anglev1", metadata=_help(
        "zenith/nadir comparison mode"))
    units: Units = field(default="cells", metadata=_help(
        "search, skip and dist are metres (GRASS -m)"))
    extended: bool = field(default=False, metadata=_help(
        "extended form correction (GRASS -e)"))

    def __post_init__(self) -> None:
        def whole(name: str, value: Any) -> int:
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value) or int(value) != value:
                raise ParameterError(f"{name} must be an integer, not {value!r}")
            return int(value)

        def real(name: str, value: Any) -> float:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ParameterError(f"{name} must be a number, not {value!r}")
            return float(value)

        search, skip = whole("search", self.search), whole("skip", self.skip)
        flat, dist = real("flat", self.flat), real("dist", self.dist)
        units = "meters" if self.units == "metres" else self.units
        if search < 1:
            raise ParameterError(f"search must be >= 1, not {search}")
        if skip < 0:
            raise ParameterError(f"skip must be >= 0, not {skip}")
        if skip >= search:
            raise ParameterError(f"skip ({skip}) must be smaller than search ({search})")
        if not (flat > 0) or not math.isfinite(flat):
            raise ParameterError(f"flat must be a positive angle in degrees, not {flat!r}")
        if not (dist >= 0) or not math.isfinite(dist):
            raise ParameterError(f"dist must be >= 0, not {dist!r}")
        if self.comparison not in COMPARISONS:
            raise ParameterError(f"unknown comparison {self.comparison!r}; use one of "
                                 f"{', '.join(COMPARISONS)}")
        if units not in UNITS:
            raise ParameterError(f"units must be 'cells' or 'meters', not {self.units!r}")
        if not isinstance(self.extended, bool):
            raise ParameterError(f"extended must be true or false, not {self.extended!r}")
        for name, value in (("search", search), ("skip", skip), ("flat", flat),
                            ("dist", dist), ("units", units)):
            object.__setattr__(self, name, value)

    # --- the one way in -----------------------------------------------------------------
    @classmethod
    def of(cls, params: GeomorphonParams | Mapping[str, Any] | None = None,
           **overrides: Any) -> GeomorphonParams:
        """Parameters from a value, a mapping of some of the names, or nothing (GRASS's
        defaults), with the keyword ``overrides`` that are not None on top: what every
        function taking geomorphon parameters accepts.

        Examples
        --------
        >>> GeomorphonParams.of(search=10).search
        10
        >>> GeomorphonParams.of(GeomorphonParams(search=10), flat=2, skip=None).flat
        2.0
        >>> GeomorphonParams.of({"search": 5}) == GeomorphonParams(search=5)
        True
        """
        if params is None:
            base = cls()
        elif isinstance(params, cls):
            base = params
        elif isinstance(params, Mapping):
            base = cls.from_dict(dict(params))
        else:
            raise ParameterError("geomorphon parameters must be a GeomorphonParams or a "
                                 f"mapping of their names, not {type(params).__name__}")
        given = {k: v for k, v in overrides.items() if v is not None}
        return base.replace(**given) if given else base

    def changes(self, base: GeomorphonParams) -> dict[str, Any]:
        """The values that differ from ``base``'s, by name in GRASS's order.

        >>> GeomorphonParams(search=10).changes(GeomorphonParams())
        {'search': 10}
        """
        return {n: getattr(self, n) for n in self.names() if getattr(self, n) != getattr(base, n)}

    def __getitem__(self, name: str) -> Any:
        """``params["search"]``: read access by name (as model files spell them)."""
        if name not in self.names():
            raise KeyError(name)
        return getattr(self, name)

    # --- plain values -----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The seven values by name, in GRASS's order (the keyword arguments of geomorphons)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> GeomorphonParams:
        """From a mapping of some of the seven names (others take the defaults)."""
        unknown = sorted(set(values) - set(cls.names()))
        if unknown:
            raise ParameterError(f"unknown geomorphon parameter(s) {', '.join(unknown)}; "
                                 f"known: {', '.join(cls.names())}")
        return cls(**values)

    def replace(self, **changes: Any) -> GeomorphonParams:
        """A copy with some values changed (validated again)."""
        return self.from_dict({**self.to_dict(), **changes})

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names, in GRASS's order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    # --- JSON --------------------------------------------------------------------------
    def to_json(self) -> str:
        """One JSON object of the seven values."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> GeomorphonParams:
        """Inverse of :meth:`to_json`."""
        try:
            values = json.loads(text)
        except ValueError as exc:
            raise ParameterError(f"geomorphon parameters are not JSON ({exc})") from None
        if not isinstance(values, dict):
            raise ParameterError("geomorphon parameters must be a JSON object")
        return cls.from_dict(values)

    # --- GRASS -------------------------------------------------------------------------
    def grass_options(self) -> list[str]:
        """r.geomorphon's command-line options for these values (``search=3 ... -m -e``)."""
        opts = [f"search={self.search}", f"skip={self.skip}", f"flat={self.flat!r}",
                f"dist={self.dist!r}", f"comparison={self.comparison}"]
        if self.units == "meters":
            opts.append("-m")
        if self.extended:
            opts.append("-e")
        return opts

    # --- command line ------------------------------------------------------------------
    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser | argparse._ArgumentGroup, *,
                      defaults: GeomorphonParams | None = None, unset: bool = False) -> None:
        """Add ``--search --skip --flat --dist --comparison -m/--meters -e/--extended``.

        Each option defaults to its value in ``defaults`` (default: GRASS's) and its help
        says so; with ``unset=True`` no option has a default, so that :meth:`from_args` can
        overlay only the options given on other values (e.g. a model's own).

        Examples
        --------
        >>> import argparse
        >>> ap = argparse.ArgumentParser()
        >>> GeomorphonParams.add_arguments(ap)
        >>> p = GeomorphonParams.from_args(ap.parse_args(["--search", "10", "-m"]))
        >>> p.search, p.units
        (10, 'meters')
        """
        base = defaults or cls()
        for f in dataclasses.fields(cls):
            text = f.metadata["help"]
            value = getattr(base, f.name)
            if f.name in ("units", "extended"):
                flags = ("-m", "--meters") if f.name == "units" else ("-e", "--extended")
                parser.add_argument(*flags, dest=flags[1][2:], action="store_true",
                                    default=None if unset else value in ("meters", True),
                                    help=text)
                continue
            kind = {"search": int, "skip": int, "flat": float, "dist": float}.get(f.name, str)
            extra = {"choices": COMPARISONS} if f.name == "comparison" else {}
            parser.add_argument(f"--{f.name}", type=kind, default=None if unset else value,
                                help=text if unset else f"{text} (default {value})", **extra)

    @classmethod
    def from_args(cls, args: argparse.Namespace, *,
                  base: GeomorphonParams | None = None) -> GeomorphonParams:
        """The values parsed by :meth:`add_arguments`; options not given keep ``base``'s."""
        return (base or cls()).replace(**cls.given(args))

    @classmethod
    def given(cls, args: argparse.Namespace) -> dict[str, Any]:
        """The values of the options given (``unset=True``), by parameter name, unchecked.

        ``-m/--meters`` gives ``units="meters"``, ``-e/--extended`` ``extended=True``.
        """
        given = {n: getattr(args, n) for n in cls.names()
                 if n not in ("units", "extended") and getattr(args, n, None) is not None}
        if getattr(args, "meters", None):
            given["units"] = "meters"
        if getattr(args, "extended", None):
            given["extended"] = True
        return given

