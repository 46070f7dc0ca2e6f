"""Window and step of a sliding-window map, resolved once to whole cells of one grid.

``--window 100km --step 10km`` (or cells: ``25``) become a :class:`Lattice` on the grid
the forms are computed on: the window and the step in cells (rows, cols), with the lengths
as given.  Everything downstream (window counts, scores, georeferencing, the map's
metadata) reads the lattice instead of parsing the lengths again; maps store it as one
JSON attribute (:data:`ATTR`) next to the readable ``window_cells``/``step_cells`` strings
that maps written before it carry, and :meth:`Lattice.from_attrs` reads either.

Examples
--------
>>> import numpy as np, xarray as xr
>>> grid = xr.DataArray(np.zeros((60, 80), "u1"), dims=("y", "x"),
...                     coords={"y": 30.0 * np.arange(60)[::-1], "x": 30.0 * np.arange(80)})
>>> lat = Lattice.resolve("600m", 10, like=grid)
>>> lat.window, lat.step, lat.out_shape(grid.shape)
((20, 20), (10, 10), (6, 8))
>>> Lattice.from_attrs(lat.attrs()) == lat
True
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError
from ptrmgeo.geo import cell_size_m

#: attribute holding the lattice as JSON on window counts and maps (and their stores)
ATTR = "ptrmgeo_lattice"

_LENGTH = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(km|m|cells?)?\s*$")


def parse_length(value: int | float | str) -> tuple[float, str]:
    """``"100km"`` -> (100000.0, "m"); ``"5000m"`` -> (5000.0, "m"); ``25``/``"25"`` -> cells."""
    if isinstance(value, bool):
        raise ParameterError(f"bad length {value!r}")
    if isinstance(value, int | np.integer):
        return float(value), "cells"
    if isinstance(value, float):
        if not value.is_integer():
            raise ParameterError(f"a length in cells must be a whole number, got {value!r}")
        return value, "cells"
    m = _LENGTH.match(str(value))
    if not m:
        raise ParameterError(
            f"bad length {value!r}: use cells (25) or metres/kilometres ('5000m', '100km')"
        )
    number, unit = float(m.group(1)), (m.group(2) or "cells")
    if unit == "km":
        return number * 1000.0, "m"
    if unit == "m":
        return number, "m"
    if not number.is_integer():
        raise ParameterError(f"a length in cells must be a whole number, got {value!r}")
    return number, "cells"


def to_cells(value: int | float | str, forms: xr.DataArray, what: str) -> tuple[int, int]:
    """A length (cells or metres) as whole cells per axis (y, x), at least 1.

    Metres use the ground cell size at the raster's centre (lat-lon grids included).
    """
    number, unit = parse_length(value)
    if number <= 0:
        raise ParameterError(f"{what} must be positive, got {value!r}")
    if unit == "cells":
        return int(number), int(number)

    size = cell_size_m(forms)
    return tuple(max(1, int(round(number / c))) for c in (size.y, size.x))  # type: ignore[return-value]


def _cells_text(cells: tuple[int, int]) -> str:
    return f"{cells[0]} x {cells[1]}"


@dataclass(frozen=True)
class Lattice:
    """The windows of a map on one grid: ``window`` and ``step`` in cells (rows, cols).

    ``window_length`` and ``step_length`` are the lengths as given (``"100km"``, ``"25"``),
    kept for messages and metadata.
    """

    window: tuple[int, int]
    step: tuple[int, int]
    window_length: str = ""
    step_length: str = ""

    def __post_init__(self) -> None:
        for name in ("window", "step"):
            cells = tuple(getattr(self, name))
            if len(cells) != 2 or any(isinstance(c, bool) or int(c) != c or c < 1
                                      for c in cells):
                raise ParameterError(f"{name} must be two whole numbers of cells >= 1, "
                                     f"got {getattr(self, name)!r}")
            object.__setattr__(self, name, (int(cells[0]), int(cells[1])))
        object.__setattr__(self, "window_length", str(self.window_length))
        object.__setattr__(self, "step_length", str(self.step_length))

    @classmethod
    def resolve(cls, window: int | str, step: int | str, *, like: xr.DataArray) -> Lattice:
        """``window`` and ``step`` (cells, or metres: ``"5000m"``, ``"100km"``) on the grid
        of ``like`` (metres use its ground cell size at its centre)."""
        return cls(to_cells(window, like, "window"), to_cells(step, like, "step"),
                   str(window), str(step))

    @property
    def area(self) -> int:
        """Cells in one window."""
        return self.window[0] * self.window[1]

    def out_shape(self, shape: tuple[int, int]) -> tuple[int, int]:
        """Cells of the step grid over a raster of ``shape`` (rows, cols)."""
        return -(-int(shape[0]) // self.step[0]), -(-int(shape[1]) // self.step[1])

    # --- metadata ----------------------------------------------------------------------
    def to_json(self) -> str:
        """One JSON object: window and step in cells (rows, cols) and as given."""
        return json.dumps({"window_cells": list(self.window), "step_cells": list(self.step),
                           "window": self.window_length, "step": self.step_length})

    @classmethod
    def from_json(cls, text: str) -> Lattice:
        """Inverse of :meth:`to_json`."""
        try:
            d = json.loads(text)
            return cls(tuple(d["window_cells"]), tuple(d["step_cells"]), d.get("window", ""),
                       d.get("step", ""))
        except (TypeError, ValueError, KeyError) as exc:
            raise InputError(f"not a window lattice: {text!r} ({exc})") from None

    def attrs(self) -> dict[str, str]:
        """The attributes a map carries: :data:`ATTR` (JSON) and the readable strings."""
        return {"window_cells": _cells_text(self.window), "step_cells": _cells_text(self.step),
                "window": self.window_length, "step": self.step_length, ATTR: self.to_json()}

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> Lattice:
        """The lattice of a map's (or window counts') attributes: :data:`ATTR`, or the
        ``window_cells``/``step_cells`` strings (``"25 x 25"``) of maps written before it.

        >>> Lattice.from_attrs({"window_cells": "10 x 12", "step_cells": "5 x 6",
        ...                     "window": "2km", "step": "1km"})
        Lattice(window=(10, 12), step=(5, 6), window_length='2km', step_length='1km')
        """
        if ATTR in attrs:
            return cls.from_json(str(attrs[ATTR]))
        try:
            cells = [tuple(int(v) for v in str(attrs[k]).split(" x "))
                     for k in ("window_cells", "step_cells")]
        except (KeyError, ValueError) as exc:
            raise InputError(f"no window lattice in these attributes ({exc})") from None
        return cls(cells[0], cells[1], str(attrs.get("window", "")), str(attrs.get("step", "")))
