"""Documented, validated parameters of the synthetic generators.

Each generator kind lists its parameters as :class:`Param` entries (default, allowed
range, unit, meaning); :func:`validate` fills defaults, converts CLI strings and raises
:class:`ptrmgeo.errors.ParameterError` naming the parameter and its allowed range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ptrmgeo.errors import ParameterError


@dataclass(frozen=True)
class Param:
    """One generator parameter."""

    name: str
    default: float | int | None  #: None = optional (off unless given)
    lo: float  #: smallest allowed value
    hi: float  #: largest allowed value
    unit: str  #: "m", "deg", "cells", ... ("" = dimensionless)
    doc: str
    integer: bool = False
    lo_open: bool = False  #: lo itself is not allowed
    hi_open: bool = False  #: hi itself is not allowed

    def range_text(self) -> str:
        """The allowed range as text, e.g. "(0, 0.5]"."""
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        kind = "integer in " if self.integer else ""
        return f"{kind}{left}{self.lo:g}, {self.hi:g}{right}"

    def allowed(self) -> str:
        """Range with its unit, e.g. "(0, 89] deg"."""
        return f"{self.range_text()} {self.unit}".rstrip()

    def check(self, value: object, kind: str) -> float | int:
        """``value`` (number or CLI string) converted and range-checked."""
        where = f"{kind} parameter {self.name!r}"
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise ParameterError(
                    f"{where}: {value!r} is not a number (allowed: {self.allowed()})"
                ) from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            try:
                value = float(value)  # numpy scalars
            except (TypeError, ValueError):
                raise ParameterError(f"{where}: {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ParameterError(f"{where}: must be finite, got {value}")
        if self.integer:
            if value != int(value):
                raise ParameterError(f"{where}: must be an integer, got {value}")
            value = int(value)
        else:
            value = float(value)
        bad_lo = value <= self.lo if self.lo_open else value < self.lo
        bad_hi = value >= self.hi if self.hi_open else value > self.hi
        if bad_lo or bad_hi:
            raise ParameterError(
                f"{where} = {value:g} is out of range; allowed {self.allowed()}"
            )
        return value


def validate(kind: str, spec: tuple[Param, ...], given: Mapping[str, object]) -> dict:
    """All parameters of ``kind``: defaults filled in, ``given`` converted and checked."""
    names = {p.name: p for p in spec}
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ParameterError(
            f"{kind}: unknown parameter(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(names) or 'none'}"
        )
    out: dict = {}
    for p in spec:
        value = given.get(p.name, p.default)
        out[p.name] = None if value is None else p.check(value, kind)
    return out


def parse_assignments(items: list[str] | None) -> dict[str, str]:
    """CLI ``k=v`` strings -> {k: v} (values stay strings; :func:`validate` converts)."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--param {item!r}: expected NAME=VALUE")
        out[key.strip()] = value.strip()
    return out
