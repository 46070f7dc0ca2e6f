"""Glue between the grid rules and the kernel: per-block geometry and the kernel call.

A block is any rectangle of the raster plus the halo it needs.  Everything the kernel
needs is derived from *global* row/column indices and the region, never from the
block's size, so any chunking gives the same cells.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ptrmgeo import outputs as registry
from ptrmgeo.geomorphon import constants, geodesy, kernels
from ptrmgeo.geomorphon.grid import Constants, Region, halo_depth

INT_OUTPUTS = registry.PATTERN_NAMES
FLOAT_OUTPUTS = registry.FLOAT_NAMES
ALL_OUTPUTS: tuple[str, ...] = registry.NAMES


@dataclass(frozen=True)
class Plan:
    """What one run needs besides the pixels: region, constants, reach and outputs."""

    region: Region
    constants: Constants
    depth: tuple[int, int]  #: halo rows, cols
    outputs: tuple[str, ...]
    #: every cell by the kernel's exact per-cell walk (tests of the fast path)
    exact: bool = False

    @property
    def jlims(self) -> np.ndarray:
        """Most steps per direction (N/S: rows, E/W: columns, diagonals: the smaller)."""
        dr, dc = self.depth
        diag = min(dr, dc)
        return np.array([diag, dr, diag, dc, diag, dr, diag, dc], dtype=np.int64)


def make_plan(region: Region, constants: Constants, outputs: tuple[str, ...], *,
              exact: bool = False) -> Plan:
    return Plan(region, constants, halo_depth(region, constants), outputs, exact)


def _easting_codes(eastings: np.ndarray, jmax: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct easting differences E[lc + j*dc] - E[lc] per (sign of dc, j), and codes."""
    wz = eastings.shape[0]
    codes = np.zeros((2, jmax + 1, wz), dtype=np.int8)
    found: list[list[np.ndarray]] = [[np.zeros(1)] * (jmax + 1) for _ in range(2)]
    kmax = 1
    for si, dc in enumerate((-1, 1)):
        for j in range(1, min(jmax, wz - 1) + 1):
            if dc > 0:
                diff = eastings[j:] - eastings[:-j]
                sl = slice(0, wz - j)
            else:
                diff = eastings[:-j] - eastings[j:]
                sl = slice(j, wz)
            vals, inv = np.unique(diff, return_inverse=True)
            if len(vals) > 127:
                raise RuntimeError("too many distinct easting differences")  # pragma: no cover
            codes[si, j, sl] = inv.astype(np.int8)
            found[si][j] = vals
            kmax = max(kmax, len(vals))
    de_vals = np.zeros((2, jmax + 1, kmax))
    de_n = np.ones((2, jmax + 1), dtype=np.int64)
    for si in range(2):
        for j in range(jmax + 1):
            v = found[si][j]
            de_vals[si, j, : len(v)] = v
            de_n[si, j] = len(v)
    return codes, de_vals, de_n


def _geometry(plan: Plan, origin: tuple[int, int], shape: tuple[int, int]
              ) -> kernels.BlockGeometry:
    """Per-block geometry for the kernel: northings, reduced latitudes and easting-difference
    codes (depends on the block's origin and shape only)."""
    region = plan.region
    gr0, gc0 = origin
    jmax = int(plan.jlims.max())
    rows = np.arange(gr0, gr0 + shape[0], dtype=np.float64)
    cols = np.arange(gc0, gc0 + shape[1], dtype=np.float64)
    north = np.asarray(region.northing(rows), dtype=np.float64)
    east = np.asarray(region.easting(cols), dtype=np.float64)
    codes, de_vals, de_n = _easting_codes(east, jmax)
    boa = math.sqrt(1.0 - region.ellipsoid_e2)
    beta = geodesy.reduced_latitudes(north, boa) if region.latlon else np.zeros_like(north)
    return kernels.BlockGeometry(gr0, gc0, north, beta, codes, de_vals, de_n)


def run_params(plan: Plan) -> kernels.RunParams:
    """The kernel's constants for ``plan`` (named: two swapped floats cannot pass)."""
    region, k = plan.region, plan.constants
    f = 1.0 - math.sqrt(1.0 - region.ellipsoid_e2)
    outs = plan.outputs
    return kernels.RunParams(
        nrows=region.rows, ncols=region.cols, latlon=region.latlon,
        mpu=float(region.meters_per_unit), a=float(region.ellipsoid_a), f=f, ff64=f * f / 64.0,
        jlims=plan.jlims, skip_cells=k.skip_cells, row_radius=k.row_radius,
        s=float(k.search_distance), thr=float(k.flat_threshold),
        tan_thr=math.tan(k.flat_threshold), fd=float(k.flat_distance),
        fh=float(k.flat_height), comparison=k.comparison, extended=bool(k.extended),
        s2=float(k.ext_search_distance), want_ints=registry.wants(outs, "pattern"),
        want_e=registry.wants(outs, "height"), want_d=registry.wants(outs, "octagon"),
        trig=((constants.TRIG_ROTATE if {"elongation", "width"} & set(outs) else 0)
              | (constants.TRIG_ATAN if "azimuth" in outs else 0)),
        exact=plan.exact,
    )


def _run(
    z: np.ndarray, plan: Plan, geometry: kernels.BlockGeometry,
    core: tuple[int, int, int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel on contiguous float32 block ``z`` with its :func:`_geometry`."""
    r0, r1, c0, c1 = core
    h, w = r1 - r0, c1 - c0
    prm = run_params(plan)
    forms = np.zeros((h, w), dtype=np.uint8)
    iout = np.zeros((3, h, w) if prm.want_ints else (3, 1, 1), dtype=np.uint16)
    fout = np.zeros((8, h, w) if prm.want_e or prm.want_d else (8, 1, 1), dtype=np.float32)
    if h > 0 and w > 0:
        kernels.geomorphon_block(z, (r0, r1, c0, c1), geometry, prm, forms, iout, fout)
    return forms, iout, fout


def run_block(
    z: np.ndarray,
    plan: Plan,
    origin: tuple[int, int],
    core: tuple[int, int, int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the kernel on block ``z`` (global origin ``origin``) for the global ``core``
    rectangle (r0, r1, c0, c1).  Returns (forms uint8, ints uint16 (3,h,w), floats (8,h,w))."""
    z = np.ascontiguousarray(z, dtype=np.float32)
    return _run(z, plan, _geometry(plan, origin, z.shape), core)


def has_data(z: np.ndarray) -> bool:
    """Whether the float32 raster ``z`` holds any elevation (not only NaN); stops early."""
    return bool(kernels.any_finite(np.ascontiguousarray(z, dtype=np.float32)))


def run_whole(z: np.ndarray, plan: Plan, threads: int | None = None) -> dict[str, np.ndarray]:
    """All requested outputs of an in-memory raster, rows split over ``threads`` threads.

    The kernel releases the GIL; each row is computed independently, so the result does
    not depend on the number of threads."""
    nrows, ncols = z.shape
    threads = max(1, threads or os.cpu_count() or 1)
    n_bands = min(nrows, threads * 4) if threads > 1 else 1
    edges = np.linspace(0, nrows, n_bands + 1).astype(int)
    z = np.ascontiguousarray(z, dtype=np.float32)
    geometry = _geometry(plan, (0, 0), z.shape)  # once: the bands share it
    if n_bands == 1:
        part = _run(z, plan, geometry, (0, nrows, 0, ncols))
        return {name: pick(part, name) for name in plan.outputs}
    out = {name: np.empty((nrows, ncols), dtype=registry.by_name(name).dtype)
           for name in plan.outputs}

    def band(b: int) -> None:
        # each band copies its rows of the outputs asked for into place itself: the copies
        # run on the pool's threads (numpy releases the GIL) beside the other bands, and a
        # band's stacks are freed as soon as it is done (the kernel writes only the groups
        # asked for, so the other slots' pages are never touched)
        r0, r1 = int(edges[b]), int(edges[b + 1])
        part = _run(z, plan, geometry, (r0, r1, 0, ncols))
        for name in plan.outputs:
            out[name][r0:r1] = pick(part, name)

    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(band, range(n_bands)))
    return out


def pick(result: tuple[np.ndarray, np.ndarray, np.ndarray], name: str) -> np.ndarray:
    """Output ``name`` from a kernel result (forms, integer stack, float stack)."""
    forms, ints, floats = result
    o = registry.by_name(name)
    if o.group == "forms":
        return forms
    return (ints if o.group == "pattern" else floats)[o.slot]
