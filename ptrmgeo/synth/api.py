"""``synth()``: the six procedural terrain categories of the PTRM study, by paper code.

=====  =====================================================================
code   generator
=====  =====================================================================
SP     Perlin gradient noise summed over octaves (fBm of Perlin noise)
SR     Musgrave ridged multifractal of Perlin noise
SM     fBm surface by spectral synthesis, P(k) ∝ k^-beta, beta = 2 H + 2
ST     thermal erosion (talus-angle transport, Musgrave 1989) of an SP terrain
SF     fluvial (hydraulic, droplet) erosion of an SP terrain
SC     coastal erosion: hydraulic erosion in a band around sea level of an SP terrain
=====  =====================================================================

Every DEM is the DEM contract of :func:`ptrmgeo.open_dem` (float32 "elevation", metres,
dims y/x, cell-centre coords, EPSG:3857 centred on the origin — see
:mod:`ptrmgeo.synth.grid`).  The noise kinds are rescaled exactly onto ``relief``; the
eroded kinds rescale their base terrain onto ``relief`` and then erode it (mass moves,
so their range ends up close to it: usually inside, deposition can overshoot slightly).
Same kind, size, cell, seed, relief and parameters give identical bits with the same
numpy/numba versions on the same CPU architecture (see :mod:`ptrmgeo.synth.rng`).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError
from ptrmgeo.synth import fbm, noise
from ptrmgeo.synth.grid import rescale as _rescale
from ptrmgeo.synth.grid import to_dataarray
from ptrmgeo.synth.hydraulic import HYDRAULIC_PARAMS, hydraulic_erode
from ptrmgeo.synth.params import Param, validate
from ptrmgeo.synth.rng import check_seed
from ptrmgeo.synth.thermal import THERMAL_PARAMS, thermal_erode

log = logging.getLogger(__name__)

#: default relief range (lo, hi) in metres
DEFAULT_RELIEF = (0.0, 2000.0)
MIN_SIZE, MAX_SIZE = 16, 8192
#: estimated run times above this are logged as a warning
WARN_SECONDS = 60.0

_NOISE = (
    Param("wavelength", 25600.0, 0.0, 1e8, "m",
          "wavelength of the first (coarsest) octave; at least 2 cells", lo_open=True),
    Param("octaves", 8, 1, 16, "",
          "number of octaves (those finer than 2 cells are left out: they would alias)",
          integer=True),
    Param("lacunarity", 2.0, 1.5, 4.0, "", "frequency ratio between octaves"),
)
_PERSIST = Param("persistence", 0.5, 0.05, 0.95, "", "amplitude ratio between octaves")
_SP = (*_NOISE, _PERSIST)
_SR = (
    *_NOISE,
    Param("h", 1.0, 0.0, 2.0, "", "fractal increment H: octave weight is frequency**-H"),
    Param("offset", 1.0, 0.5, 1.5, "", "ridge offset (signal = (offset - |noise|)**2)"),
    Param("gain", 2.0, 0.5, 4.0, "", "weight of each octave by the previous signal"),
)
_SM = (
    Param("hurst", 0.7, 0.0, 1.0, "", "Hurst exponent H (beta = 2 H + 2); ignored if beta given"),
    Param("beta", None, 1.0, 5.0, "", "spectral exponent of P(k) ∝ k^-beta (overrides hurst)"),
    Param("max_wavelength", None, 0.0, 1e9, "m",
          "longest wavelength with power-law power (flat below that frequency)", lo_open=True),
)
_ST = (
    *_SP,
    *THERMAL_PARAMS,
)
_SF = (*_SP, *HYDRAULIC_PARAMS)
_COAST = (
    Param("sea_quantile", 0.35, 0.01, 0.99, "",
          "sea level = this quantile of the base terrain's elevations"),
    Param("band", 0.08, 0.0, 1.0, "",
          "half-width (1/e) of the erosion band around sea level, as a share of the relief",
          lo_open=True),
)
_SC = (*_SF, *_COAST)
#: parameters of each erosion kind when applied to a given DEM (no base-noise parameters)
EROSION_PARAMS: dict[str, tuple[Param, ...]] = {
    "ST": THERMAL_PARAMS, "SF": HYDRAULIC_PARAMS, "SC": (*HYDRAULIC_PARAMS, *_COAST),
}


@dataclass(frozen=True)
class Kind:
    """One generator category."""

    code: str
    title: str
    params: tuple[Param, ...]
    make: Callable[[tuple[int, int], float, int, tuple[float, float], dict], np.ndarray]
    cost: Callable[[int, dict], float]  #: estimated seconds for (cells, params)

    def describe(self) -> str:
        """Multi-line text: title and each parameter with default, range and unit."""
        lines = [f"{self.code}: {self.title}"]
        for p in self.params:
            default = "off" if p.default is None else f"{p.default:g}"
            lines.append(f"  {p.name:<15} default {default:<8} {p.range_text():<22} "
                         f"{p.unit or '-':<14} {p.doc}")
        return "\n".join(lines)


def _sp(shape, cell, seed, relief, p) -> np.ndarray:
    p["octaves_used"] = noise.resolvable_octaves(p["wavelength"], cell, p["lacunarity"],
                                                 p["octaves"])
    z = noise.perlin_fbm(shape, cell, seed, wavelength=p["wavelength"], octaves=p["octaves"],
                         persistence=p["persistence"], lacunarity=p["lacunarity"])
    return _rescale(z, relief)


def _sr(shape, cell, seed, relief, p) -> np.ndarray:
    p["octaves_used"] = noise.resolvable_octaves(p["wavelength"], cell, p["lacunarity"],
                                                 p["octaves"])
    z = noise.ridged_multifractal(shape, cell, seed, wavelength=p["wavelength"],
                                  octaves=p["octaves"], lacunarity=p["lacunarity"], h=p["h"],
                                  offset=p["offset"], gain=p["gain"])
    return _rescale(z, relief)


def _sm(shape, cell, seed, relief, p) -> np.ndarray:
    beta = p["beta"] if p["beta"] is not None else fbm.beta_from_hurst(p["hurst"])
    z = fbm.spectral_fbm(shape, cell, seed, beta=beta, max_wavelength=p["max_wavelength"])
    return _rescale(z, relief)


def _base(shape, cell, seed, relief, p) -> xr.DataArray:
    z = _sp(shape, cell, seed, relief, p)
    return to_dataarray(z, cell, kind="SP", seed=seed, params={}, relief=relief)


def _erode(code: str, base: xr.DataArray, seed: int, p: dict) -> xr.DataArray:
    """Erode ``base`` by kind ST, SF or SC with validated parameters ``p`` (which gains
    the derived values talus_used_deg / sea_level_m)."""
    if code == "ST":
        out = thermal_erode(base, **{q.name: p[q.name] for q in THERMAL_PARAMS})
        p["talus_used_deg"] = round(float(out.attrs["talus_deg"]), 4)
        return out
    hyd = {q.name: p[q.name] for q in HYDRAULIC_PARAMS}
    if code == "SF":
        return hydraulic_erode(base, seed=seed, **hyd)
    z = np.asarray(base.values, dtype=np.float64)
    sea = float(np.quantile(z, p["sea_quantile"]))
    band = p["band"] * float(z.max() - z.min())
    p["sea_level_m"] = round(sea, 3)
    return hydraulic_erode(base, seed=seed, sea_level=sea, band=band, **hyd)


def _st(shape, cell, seed, relief, p) -> np.ndarray:
    return _erode("ST", _base(shape, cell, seed, relief, p), seed, p).values


def _sf(shape, cell, seed, relief, p) -> np.ndarray:
    return _erode("SF", _base(shape, cell, seed, relief, p), seed, p).values


def _sc(shape, cell, seed, relief, p) -> np.ndarray:
    return _erode("SC", _base(shape, cell, seed, relief, p), seed, p).values


# --- cost model: seconds per unit of work, measured with benchmarks/synth_bench.py (one core)
_S_NOISE = 3.0e-8  # per cell and octave
_S_RIDGED = 6.0e-8  # per cell and octave
_S_FFT = 1.0e-8  # per cell and log2(cells)
_S_THERMAL = 2.5e-8  # per cell and iteration
_S_DROP = 1.0e-8  # per droplet step and brush cell


def _cost_sp(n: int, p: dict) -> float:
    return _S_NOISE * n * p["octaves"]


def _cost_thermal(n: int, p: dict) -> float:
    return _S_THERMAL * n * p["iterations"]


def _cost_drop(n: int, p: dict) -> float:
    brush = (2 * p["radius"] + 1) ** 2
    return _S_DROP * n * p["rain"] * p["lifetime"] * (brush + 4)


KINDS: dict[str, Kind] = {
    k.code: k
    for k in (
        Kind("SP", "Perlin gradient noise with octaves (fBm)", _SP, _sp, _cost_sp),
        Kind("SR", "ridged multifractal (Musgrave) of Perlin noise", _SR, _sr,
             lambda n, p: _S_RIDGED * n * p["octaves"]),
        Kind("SM", "fBm surface by spectral synthesis (Hurst H or spectral exponent beta)", _SM,
             _sm, lambda n, p: _S_FFT * n * math.log2(max(n, 2))),
        Kind("ST", "thermal erosion (Musgrave talus transport) of an SP terrain", _ST, _st,
             lambda n, p: _cost_sp(n, p) + _cost_thermal(n, p)),
        Kind("SF", "fluvial hydraulic (droplet) erosion of an SP terrain", _SF, _sf,
             lambda n, p: _cost_sp(n, p) + _cost_drop(n, p)),
        Kind("SC", "coastal hydraulic erosion (band around sea level) of an SP terrain", _SC, _sc,
             lambda n, p: _cost_sp(n, p) + _cost_drop(n, p)),
    )
}


def _shape(size: int | Sequence[int]) -> tuple[int, int]:
    dims = (size, size) if isinstance(size, int | np.integer) else tuple(size)
    if len(dims) != 2 or any(isinstance(d, bool) or not isinstance(d, int | np.integer)
                              for d in dims):
        raise ParameterError(f"size: expected an integer or (rows, cols), got {size!r}")
    if not all(MIN_SIZE <= d <= MAX_SIZE for d in dims):
        raise ParameterError(f"size = {size}: each side must be in [{MIN_SIZE}, {MAX_SIZE}] cells")
    return int(dims[0]), int(dims[1])


def _relief(relief: float | Sequence[float] | None) -> tuple[float, float]:
    if relief is None:
        return DEFAULT_RELIEF
    if isinstance(relief, int | float | np.number):
        lo, hi = 0.0, float(relief)
    else:
        try:
            lo, hi = (float(v) for v in relief)
        except (TypeError, ValueError):
            raise ParameterError(
                f"relief: expected hi or (lo, hi) in metres, got {relief!r}"
            ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not hi > lo or hi - lo > 20000:
        raise ParameterError(
            f"relief = ({lo:g}, {hi:g}) m: need finite lo < hi with hi - lo <= 20000 m"
        )
    return lo, hi


def estimate_seconds(kind: str, *, size: int | Sequence[int] = 512, **params: object) -> float:
    """Rough run time in seconds of ``synth(kind, size=size, **params)`` on one core."""
    spec = _kind(kind)
    ny, nx = _shape(size)
    return spec.cost(ny * nx, validate(spec.code, spec.params, params))


def _kind(kind: str) -> Kind:
    spec = KINDS.get(str(kind).upper())
    if spec is None:
        raise ParameterError(f"kind {kind!r} is unknown; choose one of {', '.join(KINDS)}")
    return spec


def synth(
    kind: str,
    *,
    size: int | Sequence[int] = 512,
    cell: float = 200.0,
    seed: int = 0,
    relief: float | Sequence[float] | None = None,
    max_seconds: float = 3600.0,
    **params: object,
) -> xr.DataArray:
    """A synthetic DEM of category ``kind`` (SP, SR, SM, ST, SF, SC; see :data:`KINDS`).

    ``size`` cells per side (or (rows, cols)), ``cell`` in metres (1..10000), ``seed`` an
    integer ≥ 0, ``relief`` hi or (lo, hi) in metres (default 0..2000 m).  ``params`` are
    the kind's documented parameters (``KINDS[kind].describe()``); bad values raise
    ParameterError naming the parameter and its allowed range.  A run estimated above
    ``max_seconds`` is refused (ParameterError with the estimate); above 60 s it is logged.
    """
    spec = _kind(kind)
    shape = _shape(size)
    if isinstance(cell, bool) or not isinstance(cell, int | float | np.number) \
            or not 1.0 <= float(cell) <= 10000.0:
        raise ParameterError(f"cell = {cell!r}: cell size must be in [1, 10000] m")
    cell = float(cell)
    seed = check_seed(seed)
    lohi = _relief(relief)
    p = validate(spec.code, spec.params, params)
    if "wavelength" in p and p["wavelength"] < 2 * cell:
        raise ParameterError(
            f"{spec.code} parameter 'wavelength' = {p['wavelength']:g} m is shorter than 2 cells "
            f"({2 * cell:g} m)"
        )
    _check_time(spec.code, shape, spec.cost(shape[0] * shape[1], p), max_seconds)
    z = spec.make(shape, cell, seed, lohi, p)
    return to_dataarray(z, cell, kind=spec.code, seed=seed, params=p, relief=lohi)


def _check_time(code: str, shape: tuple[int, int], est: float, max_seconds: float) -> None:
    if est > max_seconds:
        raise ParameterError(
            f"{code} at {shape[0]}x{shape[1]} with these parameters would take about "
            f"{est / 60:.0f} min (limit {max_seconds / 60:.0f} min); use a smaller size or "
            f"fewer iterations/droplets, or raise max_seconds"
        )
    if est > WARN_SECONDS:
        log.warning("%s at %dx%d: estimated %.0f s", code, shape[0], shape[1], est)


def erode(
    kind: str, dem: xr.DataArray, *, seed: int = 0, max_seconds: float = 3600.0,
    **params: object,
) -> xr.DataArray:
    """Apply the erosion of kind ST, SF or SC to an existing DEM (projected, metres, no NaN).

    ``params`` are the kind's erosion parameters (:data:`EROSION_PARAMS`; e.g. SC's
    ``sea_quantile`` and ``band`` are relative to this DEM's elevations).  Returns a
    float32 DEM on ``dem``'s grid; attrs record kind, seed, params and the input source.
    """
    code = str(kind).upper()
    if code not in EROSION_PARAMS:
        raise ParameterError(f"erode: kind {kind!r} is not an erosion; choose ST, SF or SC")
    seed = check_seed(seed)
    p = validate(code, EROSION_PARAMS[code], params)
    shape = (int(dem.shape[0]), int(dem.shape[1])) if dem.ndim == 2 else (0, 0)
    cost = _cost_thermal if code == "ST" else _cost_drop
    _check_time(code, shape, cost(shape[0] * shape[1], p), max_seconds)
    out = _erode(code, dem, seed, p)
    source = str(dem.attrs.get("source", dem.name or "DEM"))
    out.attrs.update({"kind": code, "category": code, "seed": seed,
                      "params": json.dumps(p, sort_keys=True),
                      "source": f"erode:{code}:seed={seed}:{source}"})
    return out
