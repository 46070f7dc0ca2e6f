"""The twelve r.geomorphon outputs: one table of what each is and how it is stored.

Every other module takes its facts about outputs from here: the kernel its result slots
and which groups to compute, :func:`ptrmgeo.geomorphons` the dtypes and attributes,
the GeoTIFF and Zarr writers the encodings, the CLI its choices.  An output's values
come from one of four kernel groups:

* ``forms``: the landform (uint8 1..10, 0 = NULL; :mod:`ptrmgeo.forms` has the classes);
* ``pattern``: ternary / positive / negative codes (uint16, 65535 = NULL), slot in the
  kernel's integer stack;
* ``height``: intensity, exposition, range, variance (float32, NaN = NULL; from the rays'
  zenith / nadir heights), slot in the float stack;
* ``octagon``: elongation, azimuth, extend, width (float32, NaN = NULL; from the rays'
  distances), slot in the float stack.

>>> from ptrmgeo.outputs import OUTPUTS, by_name
>>> len(OUTPUTS), by_name("ternary").dtype, by_name("ternary").nodata
(12, dtype('uint16'), 65535)
>>> by_name("width").units
'm'
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ptrmgeo.errors import ParameterError

Group = Literal["forms", "pattern", "height", "octagon"]


@dataclass(frozen=True)
class Output:
    """One r.geomorphon output."""

    name: str  #: GRASS's output name
    group: Group  #: the kernel group computing it
    slot: int  #: index in the kernel's integer (pattern) or float (height, octagon) stack
    dtype: np.dtype  #: dtype of the result and of its GeoTIFF / Zarr variable
    nodata: float  #: value of NULL cells (NaN for floats)
    units: str  #: CF units ("1": dimensionless)
    long_name: str

    @property
    def is_float(self) -> bool:
        return self.group in ("height", "octagon")


_U8, _U16, _F32 = np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32)
NAN = float("nan")
#: nodata of the pattern codes (ternary code 0 is a valid pattern)
PATTERN_NODATA = 65535

OUTPUTS: tuple[Output, ...] = (
    Output("forms", "forms", 0, _U8, 0, "1", "geomorphon landform"),
    Output("ternary", "pattern", 0, _U16, PATTERN_NODATA, "1",
           "geomorphon ternary pattern code (rotation/mirror invariant)"),
    Output("positive", "pattern", 1, _U16, PATTERN_NODATA, "1",
           "geomorphon positive pattern code (GRASS 8.2.1 index-sum quirk)"),
    Output("negative", "pattern", 2, _U16, PATTERN_NODATA, "1",
           "geomorphon negative pattern code (GRASS 8.2.1 index-sum quirk)"),
    Output("intensity", "height", 0, _F32, NAN, "m",
           "mean relative height of the visible neighbourhood (negated)"),
    Output("exposition", "height", 1, _F32, NAN, "m",
           "largest absolute relative height (negated)"),
    Output("range", "height", 2, _F32, NAN, "m",
           "range of relative heights of the visible neighbourhood"),
    Output("variance", "height", 3, _F32, NAN, "m2",
           "variance of relative heights of the visible neighbourhood"),
    Output("elongation", "octagon", 4, _F32, NAN, "1", "elongation of the geomorphon octagon"),
    Output("azimuth", "octagon", 5, _F32, NAN, "degree", "azimuth of the geomorphon octagon"),
    Output("extend", "octagon", 6, _F32, NAN, "1",
           "area of the geomorphon octagon relative to the search octagon"),
    Output("width", "octagon", 7, _F32, NAN, "m", "width of the geomorphon octagon"),
)
_BY_NAME = {o.name: o for o in OUTPUTS}
NAMES: tuple[str, ...] = tuple(o.name for o in OUTPUTS)
#: names of the integer stack's slots, in slot order
PATTERN_NAMES: tuple[str, ...] = tuple(o.name for o in OUTPUTS if o.group == "pattern")
#: names of the float stack's slots, in slot order
FLOAT_NAMES: tuple[str, ...] = tuple(o.name for o in sorted(
    (o for o in OUTPUTS if o.is_float), key=lambda o: o.slot))


def by_name(name: str) -> Output:
    """The output called ``name``; ParameterError naming the choices otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ParameterError(
            f"unknown output {name!r}; choose from {', '.join(NAMES)}") from None


def normalise(outputs: str | Iterable[str]) -> tuple[str, ...]:
    """Output names from a comma-separated string or an iterable, duplicates dropped,
    each checked (ParameterError for an unknown name or none at all)."""
    if isinstance(outputs, str):
        outputs = [o.strip() for o in outputs.split(",") if o.strip()]
    outs = tuple(dict.fromkeys(outputs))
    if not outs:
        raise ParameterError("at least one output is needed")
    bad = [o for o in outs if o not in _BY_NAME]
    if bad:
        raise ParameterError(
            f"unknown output(s) {', '.join(bad)}; choose from {', '.join(NAMES)}"
        )
    return outs


def wants(outputs: Iterable[str], group: Group) -> bool:
    """Whether any of ``outputs`` comes from kernel group ``group``."""
    return any(_BY_NAME[o].group == group for o in outputs)
