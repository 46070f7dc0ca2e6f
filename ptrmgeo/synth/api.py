"""``synth()``: the six procedural terrain categories of the PTRM study, by paper code.

=====  =====================================================================
code   generator
=====  =====================================================================
SP     Perlin gradient noise summed over octaves (fBm of Perlin noise)
SR     Musgrave ridged multifractal of Perlin noise
SM     Musgrave hybrid multifractal of Perlin noise
ST     glaciated high mountains: thermal weathering to a talus angle (default 27°) of a
       landscape-evolution run with ST's own defaults
SF     fluvial landscape evolution: uplift, stream power, hillslope diffusion (fastscapelib)
SC     coastal: the SF model with the sea as base level, then a sea-level rise (rias)
=====  =====================================================================

Every DEM is a float32 "elevation" DataArray in metres, dims y/x, cell-centre coords,
EPSG:3857 centred on the origin (see :mod:`ptrmgeo.synth.grid`).  ``relief`` is a preset
(``hills``, ``mountains`` — the default —, ``alpine``: a median 5-km local relief) or an
exact range in metres (see :mod:`ptrmgeo.synth.relief`).  SC's sea is NaN (the GeoTIFF's
nodata) at sea level 0 m, recorded as ``attrs["sea_level"]`` and
``params["sea_level_m"]``; the other kinds have no NaN.  Same kind, size, cell, seed,
relief and parameters give identical bits with the same library versions on the same CPU
architecture, whatever the thread count (see :mod:`ptrmgeo.synth.rng`).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError, source_name
from ptrmgeo.synth import erosion_kernels, lem, noise
from ptrmgeo.synth.grid import to_dataarray
from ptrmgeo.synth.hydraulic import HYDRAULIC_PARAMS, hydraulic_erode
from ptrmgeo.synth.params import Param, validate
from ptrmgeo.synth.relief import DEFAULT_PRESET, apply_relief, median_local_relief, parse_relief
from ptrmgeo.synth.rng import check_seed
from ptrmgeo.synth.thermal import THERMAL_PARAMS, thermal_erode

log = logging.getLogger(__name__)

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
    *_NOISE,
    Param("h", 0.25, 0.0, 2.0, "", "fractal increment H: octave weight is frequency**-H"),
    Param("offset", 0.7, 0.0, 2.0, "", "offset added to the noise (signal = noise + offset)"),
)
#: ST's talus transport (absolute angle of repose: at mountain relief slopes exceed it)
_TALUS = (
    Param("talus", 33.0, 0.0, 90.0, "deg", "angle of repose of the talus", lo_open=True,
          hi_open=True),
    Param("iterations", 300, 1, 100000, "", "thermal iterations", integer=True),
    Param("rate", 0.5, 0.0, 0.5, "", "fraction of the excess drop moved per iteration",
          lo_open=True),
)
_SF = (*_SP, *lem.LEM_PARAMS)
#: ST's own defaults (issue 28 item 3): glaciated high mountains, broader and less
#: dissected valleys than SF's — a lower area exponent m and a higher erodibility k (fewer,
#: longer valleys; concavity θ inside the real glacial range), a more uniform uplift (broad
#: massifs), and a lower angle of repose worked for longer (talus aprons below the faces).
#: Chosen with ``ptrmgeo evaluate`` against the real glacial DEMs (docs/synth.md, "ST as
#: glaciated high mountains")
ST_DEFAULTS: dict[str, float | int] = {"m": 0.4, "k": 2e-4, "uplift_contrast": 0.6,
                                       "talus": 27.0, "iterations": 600}
#: ST's talus transport defaults before issue 28 (the PTRM reference's ST members give
#: them, with ``lem.LEGACY_LEM_PARAMS``, so that they do not change with ST's defaults)
LEGACY_TALUS_PARAMS: dict[str, float | int] = {"talus": 33.0, "iterations": 300, "rate": 0.5}
_ST = tuple(replace(p, default=ST_DEFAULTS[p.name]) if p.name in ST_DEFAULTS else p
            for p in (*_SF, *_TALUS))
_COAST = (
    Param("sea_share", 0.35, 0.05, 0.9, "",
          "share of the grid that is sea while the landscape evolves (where uplift is lowest)"),
    Param("sea_rise", 0.1, 0.0, 1.0, "",
          "sea-level rise after the evolution, as a share of the land's median 5-km relief: "
          "drowns the valley mouths into embayments (rias)"),
)
_SC = (*_SF, *_COAST)
#: parameters of each erosion kind when applied to a given DEM (:func:`erode`)
EROSION_PARAMS: dict[str, tuple[Param, ...]] = {
    "ST": THERMAL_PARAMS, "SF": HYDRAULIC_PARAMS,
    "SC": (*HYDRAULIC_PARAMS,
           Param("sea_quantile", 0.35, 0.01, 0.99, "",
                 "sea level = this quantile of the base terrain's elevations"),
           Param("band", 0.08, 0.0, 1.0, "",
                 "half-width (1/e) of the erosion band around sea level, as a share of the "
                 "relief", lo_open=True)),
}


@dataclass(frozen=True)
class Kind:
    """One generator category."""

    code: str
    title: str
    params: tuple[Param, ...]
    #: (shape, cell, seed, relief, params) -> (heights in m, sea mask or None)
    make: Callable[..., tuple[np.ndarray, np.ndarray | None]]
    cost: Callable[[int, dict], float]  #: estimated seconds for (cells, params)
    lem: bool = False  #: runs the landscape-evolution model (needs MIN_LEM_SIDE cells)
    relief: str = DEFAULT_PRESET  #: relief preset when none is given

    def describe(self) -> str:
        """Multi-line text: title and each parameter with default, range and unit."""
        lines = [f"{self.code}: {self.title}"]
        for p in self.params:
            default = "off" if p.default is None else f"{p.default:g}"
            lines.append(f"  {p.name:<17} default {default:<8} {p.range_text():<22} "
                         f"{p.unit or '-':<14} {p.doc}")
        return "\n".join(lines)


def _octaves(p: dict, cell: float) -> None:
    p["octaves_used"] = noise.resolvable_octaves(p["wavelength"], cell, p["lacunarity"],
                                                 p["octaves"])


def _perlin(shape, cell, seed, p) -> np.ndarray:
    _octaves(p, cell)
    return noise.perlin_fbm(shape, cell, seed, wavelength=p["wavelength"], octaves=p["octaves"],
                            persistence=p["persistence"], lacunarity=p["lacunarity"])


def _scaled(z: np.ndarray, cell: float, relief, p: dict, *, base: float | None = None):
    out, c = apply_relief(z, cell, relief, base=base)
    p["relief_scale"] = round(float(c), 6)
    return out


def _sp(shape, cell, seed, relief, p):
    return _scaled(_perlin(shape, cell, seed, p), cell, relief, p), None


def _sr(shape, cell, seed, relief, p):
    _octaves(p, cell)
    z = noise.ridged_multifractal(shape, cell, seed, wavelength=p["wavelength"],
                                  octaves=p["octaves"], lacunarity=p["lacunarity"], h=p["h"],
                                  offset=p["offset"], gain=p["gain"])
    return _scaled(z, cell, relief, p), None


def _sm(shape, cell, seed, relief, p):
    _octaves(p, cell)
    z = noise.hybrid_multifractal(shape, cell, seed, wavelength=p["wavelength"],
                                  octaves=p["octaves"], lacunarity=p["lacunarity"], h=p["h"],
                                  offset=p["offset"])
    return _scaled(z, cell, relief, p), None


def _evolve(shape, cell, seed, p, sea_share=None):
    """The LEM on the grid plus a margin of :func:`lem.margin` cells, cropped: the tile is a
    window of a larger landscape, not an island whose border is at base level."""
    m = lem.margin(p)
    big = (shape[0] + 2 * m, shape[1] + 2 * m)
    init = _perlin(big, cell, seed, p)
    init = (init - init.min()) * (p["init_relief"] / max(1e-12, float(np.ptp(init))))
    z, sea = lem.evolve(init, cell, seed, p, sea_share=sea_share)
    return z[m:-m, m:-m], sea[m:-m, m:-m]


def _effective_uplift(p: dict) -> None:
    if p["n"] == 1.0:  # the model is linear in height: scaling = scaling the uplift
        p["uplift_effective_m_per_yr"] = round(p["uplift"] * p["relief_scale"], 9)


def _sf(shape, cell, seed, relief, p):
    z, _ = _evolve(shape, cell, seed, p)
    z = _scaled(z, cell, relief, p, base=0.0)
    _effective_uplift(p)
    return z, None


def _st(shape, cell, seed, relief, p):
    z, _ = _sf(shape, cell, seed, relief, p)
    t = math.tan(math.radians(p["talus"]))
    return erosion_kernels.thermal(z, t, cell, p["iterations"], p["rate"]), None


def _sc(shape, cell, seed, relief, p):
    z, sea = _evolve(shape, cell, seed, p, sea_share=p["sea_share"])
    land = np.where(sea, np.nan, z)
    if isinstance(relief, str):
        land = _scaled(land, cell, relief, p, base=0.0)
        lo = 0.0
    else:  # exact range: sea level at lo, the highest land at hi
        lo, hi = relief
        c = (hi - lo) / max(1e-12, float(np.nanmax(land)))
        p["relief_scale"] = round(c, 6)
        land = land * c
    _effective_uplift(p)
    rise = p["sea_rise"] * median_local_relief(land, cell)
    p["sea_rise_m"] = round(rise, 3)
    land = land - rise
    land[~(land > 0)] = np.nan  # drowned valleys join the sea
    p["sea_level_m"] = lo
    return land + lo, np.isnan(land)


# --- cost model: seconds per unit of work, measured with benchmarks/synth_bench.py (one core)
_S_NOISE = 3.0e-8  # per cell and octave
_S_RIDGED = 6.0e-8  # per cell and octave
_S_THERMAL = 2.5e-8  # per cell and iteration
_S_DROP = 1.0e-8  # per droplet step and brush cell
_S_LEM = 8.0e-7  # per cell and time step, D8 (CPU: 2048² + margin, 30 steps = 104 s)
#: per cell and time step with multiple flow directions (flow_exponent > 0; CPU, loaded
#: 2-core machine: 512² + margin, 120 steps = 40 s, where D8 took 18 s)
_S_LEM_MFD = 1.2e-6


def _cost_sp(n: int, p: dict) -> float:
    return _S_NOISE * n * p["octaves"]


def _cost_thermal(n: int, p: dict) -> float:
    return _S_THERMAL * n * p["iterations"]


def _cost_drop(n: int, p: dict) -> float:
    brush = (2 * p["radius"] + 1) ** 2
    return _S_DROP * n * p["rain"] * p["lifetime"] * (brush + 4)


def _cost_lem(n: int, p: dict) -> float:
    per_step = _S_LEM_MFD if lem.multiple_flow(p) else _S_LEM
    return _cost_sp(n, p) + per_step * n * p["steps"]


KINDS: dict[str, Kind] = {
    k.code: k
    for k in (
        Kind("SP", "Perlin gradient noise with octaves (fBm)", _SP, _sp, _cost_sp),
        Kind("SR", "ridged multifractal (Musgrave) of Perlin noise", _SR, _sr,
             lambda n, p: _S_RIDGED * n * p["octaves"]),
        Kind("SM", "hybrid multifractal (Musgrave) of Perlin noise", _SM, _sm,
             lambda n, p: _S_RIDGED * n * p["octaves"]),
        Kind("ST", "thermal weathering to a talus angle of an SF landscape", _ST, _st,
             lambda n, p: _cost_lem(n, p) + _cost_thermal(n, p), lem=True, relief="alpine"),
        Kind("SF", "fluvial landscape evolution (uplift, stream power, diffusion)", _SF, _sf,
             _cost_lem, lem=True),
        Kind("SC", "coast: landscape evolution to the sea as base level, then sea-level rise",
             _SC, _sc, _cost_lem, lem=True),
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
    relief: str | float | Sequence[float] | None = None,
    max_seconds: float = 3600.0,
    **params: object,
) -> xr.DataArray:
    """A synthetic DEM of category ``kind`` (SP, SR, SM, ST, SF, SC; see :data:`KINDS`).

    Parameters
    ----------
    kind : paper code, case-insensitive.
    size : cells per side, or (rows, cols); 16..8192 (32 for the LEM kinds ST, SF, SC).
    cell : cell size in metres (1..10000).
    seed : integer ≥ 0.
    relief : preset ``"hills"``, ``"mountains"`` (default; ST: ``"alpine"``, so that faces
        exceed the angle of repose) or ``"alpine"`` (a median 5-km local relief of 200,
        700, 1300 m), or ``hi`` / ``(lo, hi)`` in metres (exact range;
        SC: sea level at lo, highest land at hi).  See :mod:`ptrmgeo.synth.relief`.
    max_seconds : refuse runs estimated longer (ParameterError with the estimate).
    **params : the kind's documented parameters (``KINDS[kind].describe()``).

    Returns
    -------
    xarray.DataArray
        float32 heights (m); SC's sea is NaN at sea level ``attrs["sea_level"]``.

    Bad values raise ParameterError naming the parameter and its allowed range.

    Example
    -------
    >>> import ptrmgeo
    >>> dem = ptrmgeo.synth("SF", size=64, seed=1, relief="hills")
    >>> dem.shape, dem.attrs["kind"]
    ((64, 64), 'SF')
    """
    spec = _kind(kind)
    shape = _shape(size)
    if spec.lem and min(shape) < lem.MIN_LEM_SIDE:
        raise ParameterError(
            f"size = {size}: {spec.code} runs a landscape-evolution model, which needs at "
            f"least {lem.MIN_LEM_SIDE} cells per side"
        )
    if isinstance(cell, bool) or not isinstance(cell, int | float | np.number) \
            or not 1.0 <= float(cell) <= 10000.0:
        raise ParameterError(f"cell = {cell!r}: cell size must be in [1, 10000] m")
    cell = float(cell)
    seed = check_seed(seed)
    rel = parse_relief(spec.relief if relief is None else relief)
    p = validate(spec.code, spec.params, params)
    if "wavelength" in p and p["wavelength"] < 2 * cell:
        raise ParameterError(
            f"{spec.code} parameter 'wavelength' = {p['wavelength']:g} m is shorter than 2 cells "
            f"({2 * cell:g} m)"
        )
    _check_time(spec.code, shape, spec.cost(shape[0] * shape[1], p), max_seconds)
    z, _sea = spec.make(shape, cell, seed, rel, p)
    out = to_dataarray(z, cell, kind=spec.code, seed=seed, params=p,
                       relief=rel)
    if "sea_level_m" in p:
        out.attrs["sea_level"] = float(p["sea_level_m"])
    return out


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
    """Erode an existing DEM (projected, metres, no NaN): ST thermal, SF/SC droplets.

    These are the surface-process filters of :mod:`ptrmgeo.synth.thermal` and
    :mod:`ptrmgeo.synth.hydraulic` applied to any DEM (the generators' SF/SC run the
    landscape-evolution model instead, which replaces the terrain rather than filtering
    it).  ``params`` are :data:`EROSION_PARAMS` (e.g. SC's ``sea_quantile`` and ``band``
    are relative to this DEM's elevations).  Returns a float32 DEM on ``dem``'s grid;
    attrs record kind, seed, params and the input source.
    """
    code = str(kind).upper()
    if code not in EROSION_PARAMS:
        raise ParameterError(f"erode: kind {kind!r} is not an erosion; choose ST, SF or SC")
    seed = check_seed(seed)
    p = validate(code, EROSION_PARAMS[code], params)
    shape = (int(dem.shape[0]), int(dem.shape[1])) if dem.ndim == 2 else (0, 0)
    cost = _cost_thermal if code == "ST" else _cost_drop
    _check_time(code, shape, cost(shape[0] * shape[1], p), max_seconds)
    if code == "ST":
        out = thermal_erode(dem, **{q.name: p[q.name] for q in THERMAL_PARAMS})
        p["talus_used_deg"] = round(float(out.attrs["talus_deg"]), 4)
    else:
        hyd = {q.name: p[q.name] for q in HYDRAULIC_PARAMS}
        coast = {}
        if code == "SC":
            z = np.asarray(dem.values, dtype=np.float64)
            coast = {"sea_level": float(np.quantile(z, p["sea_quantile"])),
                     "band": p["band"] * float(z.max() - z.min())}
            p["sea_level_m"] = round(coast["sea_level"], 3)
        out = hydraulic_erode(dem, seed=seed, **hyd, **coast)
    source = source_name(dem)
    out.attrs.update({"kind": code, "category": code, "seed": seed,
                      "params": json.dumps(p, sort_keys=True),
                      "source": f"erode:{code}:seed={seed}:{source}"})
    return out
