"""The ten geomorphon forms: codes, GRASS labels, paper names, colours — one table.

Codes, labels and colours are those of GRASS GIS 8.2.1 ``r.geomorphon``; the paper
names and order are those of Rajasekaran et al. (PTRM).  Every other module takes
its facts about forms from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Form:
    """One landform class."""

    code: int  #: GRASS raster value (1..10)
    short: str  #: GRASS two-letter abbreviation (FL, PK, ...)
    name: str  #: GRASS 8.2.1 category label
    paper_name: str  #: name used in the PTRM paper
    meaning: str  #: plain-language description
    rgb: tuple[int, int, int]  #: GRASS colour


FORMS: tuple[Form, ...] = (
    Form(1, "FL", "flat", "flat", "flat", (220, 220, 220)),
    Form(2, "PK", "peak", "summit", "summit", (56, 0, 0)),
    Form(3, "RI", "ridge", "ridge", "ridge", (200, 0, 0)),
    Form(4, "SH", "shoulder", "shoulder", "shoulder", (255, 80, 20)),
    Form(5, "SP", "spur", "spur", "convex slope", (250, 210, 60)),
    Form(6, "SL", "slope", "slope", "slope", (255, 255, 60)),
    Form(7, "HL", "hollow", "hollow", "concave slope", (180, 230, 20)),
    Form(8, "FS", "footslope", "footslope", "footslope", (60, 250, 150)),
    Form(9, "VL", "valley", "valley", "valley", (0, 0, 255)),
    Form(10, "PT", "pit", "depression", "depression", (0, 0, 56)),
)

#: value stored for NULL cells in integer form rasters (as in the oracle's GeoTIFFs)
FORMS_NODATA = 0
CODES: tuple[int, ...] = tuple(f.code for f in FORMS)
GRASS_NAMES: tuple[str, ...] = tuple(f.name for f in FORMS)
BY_CODE: dict[int, Form] = {f.code: f for f in FORMS}
BY_NAME: dict[str, Form] = {f.name: f for f in FORMS} | {f.paper_name: f for f in FORMS}

#: the paper's order of the ten classes (ascending presence), by paper name
PAPER_ORDER: tuple[str, ...] = (
    "depression", "summit", "flat", "valley", "ridge",
    "hollow", "spur", "shoulder", "slope", "footslope",
)
#: GRASS codes in the paper's order
PAPER_ORDER_CODES: tuple[int, ...] = tuple(BY_NAME[n].code for n in PAPER_ORDER)

# Form lookup T[M][P] (M = count of -1, P = count of +1), spec section 6; 11 = impossible.
_T = [
    ["FL", "FL", "FL", "FS", "FS", "VL", "VL", "VL", "PT"],
    ["FL", "FL", "FS", "FS", "FS", "VL", "VL", "VL", None],
    ["FL", "SH", "SL", "SL", "HL", "HL", "VL", None, None],
    ["SH", "SH", "SL", "SL", "SL", "HL", None, None, None],
    ["SH", "SH", "SP", "SL", "SL", None, None, None, None],
    ["RI", "RI", "SP", "SP", None, None, None, None, None],
    ["RI", "RI", "RI", None, None, None, None, None, None],
    ["RI", "RI", None, None, None, None, None, None, None],
    ["PK", None, None, None, None, None, None, None, None],
]
_CODE_OF_SHORT = {f.short: f.code for f in FORMS}
#: FORM_TABLE[M, P] -> GRASS code; 11 where P + M > 8 (cannot occur)
FORM_TABLE: np.ndarray = np.array(
    [[_CODE_OF_SHORT[s] if s else 11 for s in row] for row in _T], dtype=np.uint8
)


def colormap() -> dict[int, tuple[int, int, int, int]]:
    """GRASS colours as a GDAL/rasterio colour map {code: (r, g, b, 255)}; 0 is white (NULL)."""
    cmap = {f.code: (*f.rgb, 255) for f in FORMS}
    cmap[FORMS_NODATA] = (255, 255, 255, 0)
    return cmap


def cf_attrs() -> dict[str, object]:
    """CF ``flag_values``/``flag_meanings`` attributes for a forms variable."""
    return {
        "flag_values": np.array(CODES, dtype=np.uint8),
        "flag_meanings": " ".join(GRASS_NAMES),
        "flag_colors": " ".join("#%02x%02x%02x" % f.rgb for f in FORMS),
    }
