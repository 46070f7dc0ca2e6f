"""Settings of the study stimulus renderer (a light module: the CLI reads its defaults).

See :mod:`ptrmgeo.reports.render` for the renderer itself.
"""

from __future__ import annotations

from dataclasses import dataclass

from ptrmgeo.errors import ParameterError


@dataclass(frozen=True)
class RenderSettings:
    """Everything that decides how a stimulus looks; keep one instance for a whole study.

    Sizes in pixels, angles in degrees, ``low``/``high`` in normalised height (0 = the
    DEM's minimum, 1 = its maximum), ``steep`` in degrees of the rendered (exaggerated)
    surface.
    """

    width: int = 1024
    height: int = 768
    exaggeration: float = 1.5  #: vertical exaggeration (z scale over x/y, true metres)
    azimuth: float = 45.0  #: compass direction from the terrain centre to the camera
    elevation: float = 45.0  #: camera elevation above the horizon, seen from the centre
    distance: float = 1.8  #: camera distance from the centre, in terrain extents
    supersample: int = 3  #: per axis (3 -> 9 samples per pixel, as in the paper)
    max_cells: int = 512  #: DEMs larger than this (per side) are block-averaged first
    low: float = 0.25  #: below: sand (if not steep)
    high: float = 0.70  #: above: stone
    steep: float = 35.0  #: slope above which the surface is stone
    blend: float = 0.04  #: half-width of the colour transitions (normalised height)
    sky_directions: int = 16
    sky_radius: float = 48.0  #: horizon search radius, in cells of the rendered grid
    margin: float = 0.04  #: empty border, fraction of the image size

    def validate(self) -> None:
        """Raise ParameterError for settings that cannot render."""
        if not (16 <= self.width <= 8192 and 16 <= self.height <= 8192):
            raise ParameterError(
                f"image size {self.width}x{self.height}: each side must be 16..8192"
            )
        if not (0 < self.exaggeration <= 100):
            raise ParameterError(f"exaggeration {self.exaggeration}: must be in (0, 100]")
        if not (5 <= self.elevation <= 85):
            raise ParameterError(f"camera elevation {self.elevation}°: must be in [5, 85]")
        if not (1 <= self.supersample <= 6):
            raise ParameterError(f"supersample {self.supersample}: must be 1..6")
        if self.distance <= 0.8:
            raise ParameterError(f"camera distance {self.distance}: must exceed 0.8 extents")
        if not (0 <= self.low < self.high <= 1):
            raise ParameterError(
                f"thresholds low={self.low}, high={self.high}: need 0 <= low < high <= 1"
            )
        if self.max_cells < 8:
            raise ParameterError(f"max_cells {self.max_cells}: must be >= 8")


def parse_size(text: str) -> tuple[int, int]:
    """``"1024x768"`` -> (1024, 768)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"image size {text!r}: expected WIDTHxHEIGHT, e.g. 1024x768") from None
    return w, h
