"""Training tiles for the CycleGAN: catalogs -> DEMs at the PTRM scale -> random crops.

A catalog is a CSV with columns ``id,path,group,category,score`` (only ``path`` is
required; ``path`` is relative to the catalog file).  Each DEM is read, resampled to about
200 m per cell (the scale PTRM is calibrated for, spec ptrm.md §2) and kept in memory as a
float32 array with NaN for nodata.  Crops of ``size × size`` cells are drawn uniformly among
the crop positions that contain no NaN (tiles with nodata are skipped, never filled);
each crop is normalized to [-1, 1] by its own min/max (returned, so heights can be
restored) and transformed by one of the 8 rotations/flips of the square (the only
augmentations: they keep terrain physically plausible — no height scaling or jitter).

This module needs no torch.
"""

from __future__ import annotations

import csv
import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.io.dem import open_dem
from ptrmgeo.ptrm.prepare import prepare_dem as ptrm_prepare

log = logging.getLogger(__name__)

#: target cell size of the PTRM scale, metres
PTRM_CELL_M = 200.0

@dataclass(frozen=True)
class CatalogItem:
    """One row of a DEM catalog."""

    id: str
    path: Path  #: absolute path of the DEM
    group: str = ""
    category: str = ""
    score: float | None = None
    sea_level: float | None = None  #: cells at or below this height (m) are sea -> nodata


def _number(path: Path, line: int, row: dict, key: str) -> float | None:
    text = (row.get(key) or "").strip()
    try:
        return float(text) if text else None
    except ValueError:
        raise in_file(path, f"line {line}: {key} {text!r} is not a number") from None


def read_catalog(path: str | Path) -> list[CatalogItem]:
    """Read a CSV catalog (columns id,path,group,category,score; path relative to the CSV).

    An optional ``sea_level`` column (metres) marks cells at or below it as sea (nodata).
    """
    path = Path(path)
    if not path.is_file():
        raise in_file(path, "catalog not found")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise in_file(path, f"cannot read catalog CSV ({exc})") from None
    if not rows or "path" not in rows[0]:
        raise in_file(path, "catalog needs a header with a 'path' column and at least one row")
    items = []
    for i, row in enumerate(rows, start=2):
        rel = (row.get("path") or "").strip()
        if not rel:
            raise in_file(path, f"line {i}: empty 'path'")
        dem = Path(rel) if Path(rel).is_absolute() else (path.parent / rel)
        if not dem.exists():
            raise in_file(path, f"line {i}: DEM {rel!r} not found (looked at {dem})")
        items.append(CatalogItem(
            id=(row.get("id") or "").strip() or dem.stem,
            path=dem.resolve(),
            group=(row.get("group") or "").strip(),
            category=(row.get("category") or "").strip(),
            score=_number(path, i, row, "score"),
            sea_level=_number(path, i, row, "sea_level"),
        ))
    return items


def load_dem(path: str | Path) -> xr.DataArray:
    """Read a DEM as float32 ("y", "x") with NaN nodata (:func:`ptrmgeo.open_dem`)."""
    return open_dem(path)


def prepare_dem(dem: xr.DataArray, cell_m: float | None = PTRM_CELL_M,
                sea_level: float | None = None) -> xr.DataArray:
    """Mask cells at or below ``sea_level`` m (if given), resample to ``cell_m`` (None: native).

    The resampling is the PTRM scoring's own (:func:`ptrmgeo.ptrm.prepare.prepare_dem`:
    lat-lon grids reprojected to a local azimuthal equidistant projection, its default
    sea detection - a flat water surface at exactly 0 m touching the edge - and its scale
    guard), so training tiles match what ``ptrmgeo score`` sees.  A catalog's
    ``sea_level`` is a plain height cut-off on top of that: *every* cell at or below it
    becomes nodata, enclosed basins included, so that no training tile holds a cell below
    it (scoring's ``--sea-level`` masks only the large regions touching the edge,
    :func:`ptrmgeo.ptrm.sea.sea_mask`).  It is applied before resampling, so sea is not
    averaged into the coast.
    """
    if sea_level is not None:
        attrs = dict(dem.attrs)
        dem = dem.where(~(dem <= float(sea_level)))
        dem.attrs = attrs
    if cell_m is None:
        return dem
    with warnings.catch_warnings():  # extent warnings concern scoring, not training tiles
        warnings.simplefilter("ignore", UserWarning)
        return ptrm_prepare(dem, target_res=float(cell_m), min_cells=1)


# ---------------------------------------------------------------- tiles


def normalize(tile: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Map heights to [-1, 1] by the tile's min/max; returns (normalized, min, max) in metres.

    A constant tile maps to zeros.
    """
    lo, hi = float(np.nanmin(tile)), float(np.nanmax(tile))
    span = hi - lo
    if span <= 0:
        return np.zeros_like(tile, dtype=np.float32), lo, hi
    return ((tile - lo) * (2.0 / span) - 1.0).astype(np.float32), lo, hi


def denormalize(norm: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Inverse of :func:`normalize`: [-1, 1] -> metres in [lo, hi]."""
    return ((np.asarray(norm, dtype=np.float64) + 1.0) * (0.5 * (hi - lo)) + lo).astype(
        np.float32
    )


def dihedral(tile: np.ndarray, k: int) -> np.ndarray:
    """One of the 8 rotations/flips of a square array (k in 0..7; 0 = identity)."""
    out = np.rot90(tile, k % 4, axes=(-2, -1))
    if k >= 4:
        out = out[..., ::-1]
    return np.ascontiguousarray(out)


def _valid_corners(values: np.ndarray, size: int) -> np.ndarray:
    """Flat indices (into the (h-size+1, w-size+1) grid) of crops without NaN."""
    h, w = values.shape
    if h < size or w < size:
        return np.empty(0, dtype=np.int64)
    bad = np.isnan(values).astype(np.int32)
    ii = np.zeros((h + 1, w + 1), dtype=np.int64)
    ii[1:, 1:] = bad.cumsum(0).cumsum(1)
    n_bad = ii[size:, size:] - ii[:-size, size:] - ii[size:, :-size] + ii[:-size, :-size]
    return np.flatnonzero(n_bad == 0)


@dataclass
class TileSource:
    """The prepared DEMs of one domain and a sampler of valid random crops."""

    name: str  #: domain label ("real", "synthetic")
    size: int  #: crop size, cells
    arrays: list[np.ndarray] = field(default_factory=list)
    ids: list[str] = field(default_factory=list)
    cell_m: float | None = PTRM_CELL_M
    _corners: list[np.ndarray] = field(default_factory=list, repr=False)

    def add(self, values: np.ndarray, ident: str) -> bool:
        """Add one DEM's values; False (and a log line) if it has no valid crop."""
        values = np.asarray(values, dtype=np.float32)
        corners = _valid_corners(values, self.size)
        if corners.size == 0:
            log.warning("%s DEM %s skipped: no %d×%d crop without nodata (shape %s)",
                        self.name, ident, self.size, self.size, values.shape)
            return False
        self.arrays.append(values)
        self.ids.append(ident)
        self._corners.append(corners)
        return True

    @property
    def n_positions(self) -> int:
        """Number of distinct valid crop positions over all DEMs."""
        return int(sum(c.size for c in self._corners))

    def n_tiles(self) -> int:
        """Number of non-overlapping valid-sized tiles (≈ distinct crops; ≥ 1), for epochs."""
        n = sum((a.shape[0] // self.size) * (a.shape[1] // self.size) for a in self.arrays)
        return max(1, n)

    def sample(self, rng: np.random.Generator, augment: bool = True
               ) -> tuple[np.ndarray, float, float]:
        """One random crop, normalized to [-1, 1]; returns (tile, min, max)."""
        if not self.arrays:
            raise InputError(f"{self.name} domain has no usable DEM")
        weights = np.array([c.size for c in self._corners], dtype=np.float64)
        i = int(rng.choice(len(self.arrays), p=weights / weights.sum()))
        a, corners = self.arrays[i], self._corners[i]
        flat = int(corners[rng.integers(corners.size)])
        ncols = a.shape[1] - self.size + 1
        r, c = divmod(flat, ncols)
        tile = a[r:r + self.size, c:c + self.size]
        if augment:
            tile = dihedral(tile, int(rng.integers(8)))
        return normalize(tile)

    def batch(self, rng: np.random.Generator, n: int, augment: bool = True) -> np.ndarray:
        """``n`` crops stacked as (n, 1, size, size) float32 in [-1, 1]."""
        return np.stack([self.sample(rng, augment)[0] for _ in range(n)])[:, None]


def build_source(catalog: str | Path, name: str, size: int,
                 cell_m: float | None = PTRM_CELL_M) -> TileSource:
    """Read every DEM of a catalog, resample to ``cell_m`` and index its valid crops."""
    if size < 8 or size % 4:
        raise ParameterError(f"tile size must be a multiple of 4 and >= 8, got {size}")
    src = TileSource(name=name, size=size, cell_m=cell_m)
    for item in read_catalog(catalog):
        dem = prepare_dem(load_dem(item.path), cell_m, item.sea_level)
        src.add(dem.values, item.id)
    if not src.arrays:
        raise in_file(catalog, f"no DEM in the {name} catalog has a {size}×{size} crop without "
                               f"nodata at {cell_m} m cells; use a smaller --size")
    log.info("%s domain: %d DEMs, %d crop positions, %d tiles of %d²", name, len(src.arrays),
             src.n_positions, src.n_tiles(), size)
    return src
