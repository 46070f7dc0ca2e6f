"""One cell's geomorphon, step by step, for humans (like GRASS's ``profiledata``).

``explain(dem, row, col, **params)`` walks the 8 lines of sight of one cell exactly as
r.geomorphon does (libm ``atan2`` at every step, strict comparisons) and reports, per
direction, every sample, the steps that set the zenith and nadir angles, the
thresholds, the ternary digit and — from the production kernel — the form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ptrmgeo.errors import ParameterError, source_name
from ptrmgeo.forms import BY_CODE
from ptrmgeo.geomorphon import constants, geodesy
from ptrmgeo.geomorphon.api import _as_2d, region_of
from ptrmgeo.geomorphon.blocks import _geometry, make_plan, run_block, run_params
from ptrmgeo.geomorphon.grid import derive_constants
from ptrmgeo.geomorphon.rays import _ternary_digit, explain_ray
from ptrmgeo.params import GeomorphonParams

DIRECTION_NAMES = ("NE", "N", "NW", "W", "SW", "S", "SE", "E")


@dataclass
class Ray:
    """One line of sight of the explained cell."""

    direction: str
    counted: bool  #: False: absent (outside the row window / raster, or null neighbour)
    steps: list[tuple[int, float, float, float]] = field(default_factory=list)
    #: (step j, distance m, relative height m, angle rad) for every sample taken
    zenith_step: int | None = None
    nadir_step: int | None = None
    zenith_angle: float = -math.pi / 2  #: radians
    nadir_angle: float = math.pi / 2
    zenith_threshold: float = 0.0
    nadir_threshold: float = 0.0
    digit: int = 0  #: +1 terrain rises, -1 falls, 0 level / absent


@dataclass
class Explanation:
    """Everything that decides one cell's form."""

    source: str
    row: int
    col: int
    elevation: float
    form: int  #: GRASS code, 0 = NULL
    ternary: int
    search_distance: float  #: metres (map units for projected non-metre CRSs)
    rays: list[Ray]

    @property
    def form_name(self) -> str:
        return BY_CODE[self.form].name if self.form in BY_CODE else "NULL"

    def to_text(self) -> str:
        """A readable report."""
        deg = 180.0 / math.pi
        lines = [
            f"{self.source}: cell row {self.row}, col {self.col}, elevation {self.elevation:g}",
            f"search distance {self.search_distance:.3f} m; form {self.form} "
            f"({self.form_name}); ternary code {self.ternary}",
            f"{'dir':<4}{'steps':>6}{'zenith°':>10}{'at j':>6}{'nadir°':>10}{'at j':>6}"
            f"{'thr z°':>9}{'thr n°':>9}{'digit':>7}",
        ]
        for r in self.rays:
            if not r.counted:
                lines.append(f"{r.direction:<4}{'absent':>6}")
                continue
            zj = "-" if r.zenith_step is None else str(r.zenith_step)
            nj = "-" if r.nadir_step is None else str(r.nadir_step)
            lines.append(
                f"{r.direction:<4}{len(r.steps):>6}{r.zenith_angle * deg:>10.4f}{zj:>6}"
                f"{r.nadir_angle * deg:>10.4f}{nj:>6}{r.zenith_threshold * deg:>9.4f}"
                f"{r.nadir_threshold * deg:>9.4f}{r.digit:>+7d}"
            )
        lines.append("samples (j: distance m, height m, angle °):")
        for r in self.rays:
            if r.counted:
                samples = ", ".join(f"{j}: {d:.1f} {h:+.2f} {a * deg:+.3f}"
                                    for j, d, h, a in r.steps)
                lines.append(f"  {r.direction}: {samples or '(none)'}")
        return "\n".join(lines)


def explain(
    dem: xr.DataArray,
    row: int,
    col: int,
    geomorphon: GeomorphonParams | None = None,
    **params: Any,
) -> Explanation:
    """Explain the geomorphon of cell (``row``, ``col``) (0-based, from the north-west).

    ``geomorphon`` (a :class:`ptrmgeo.params.GeomorphonParams`, whose defaults are
    GRASS's) and/or ``params``, the keyword arguments of :func:`ptrmgeo.geomorphons`
    (search, skip, flat, dist, comparison, units, extended) on top of it.
    """
    dem = _as_2d(dem)
    src = source_name(dem)
    try:
        gp = GeomorphonParams.of(geomorphon, **params)
    except ParameterError as exc:
        raise ParameterError(f"{src}: {exc}") from None
    region = region_of(dem, units=gp.units)
    if not (0 <= row < region.rows and 0 <= col < region.cols):
        raise ParameterError(
            f"{src}: cell ({row}, {col}) is outside the raster ({region.rows} x {region.cols})"
        )
    k = derive_constants(region, gp)
    plan = make_plan(region, k, ("forms", "ternary"))
    dr_, dc_ = plan.depth
    r0, r1 = max(0, row - dr_), min(region.rows, row + dr_ + 1)
    c0, c1 = max(0, col - dc_), min(region.cols, col + dc_ + 1)
    z = np.ascontiguousarray(np.asarray(dem.data[r0:r1, c0:c1], dtype=np.float32))
    forms, ints, _ = run_block(z, plan, (r0, c0), (row, row + 1, col, col + 1))

    jl = plan.jlims
    jmax = int(jl.max())
    geo = _geometry(plan, (r0, c0), z.shape)  # the kernel's own geometry of this block
    prm = run_params(plan)
    dist_tab = np.empty((8, jmax + 1, max(1, geo.de_vals.shape[2])))
    lr, lc = row - r0, col - c0
    s = k.search_distance
    geodesy.row_distances(lr, geo.north, geo.beta, geo.de_vals, geo.de_n, region.latlon,
                          prm.mpu, prm.a, prm.f, prm.ff64, jl, s, dist_tab)
    codes = geo.codes
    win_lo, win_hi = (int(v) for v in geodesy.row_window(row, region.rows, k.row_radius))
    j0 = k.skip_cells + 1
    zc = float(z[lr, lc])
    rays: list[Ray] = []
    buf = np.empty((jmax + 2, 3))
    for i in range(8):
        dr, dc = int(constants.DR[i]), int(constants.DC[i])
        ray = Ray(DIRECTION_NAMES[i], counted=False)
        rays.append(ray)
        tr0, tc0 = row + j0 * dr, col + j0 * dc
        if not (win_lo <= tr0 <= win_hi and 0 <= tc0 < region.cols) or math.isnan(zc):
            continue
        if not (0 <= lr + dr < z.shape[0] and 0 <= lc + dc < z.shape[1]):
            continue
        if math.isnan(z[lr + dr, lc + dc]):
            continue
        ray.counted = True
        codes_dc = codes[(dc + 1) // 2 if dc != 0 else 0]
        m = explain_ray(z, lr, lc, dr, dc, j0, int(jl[i]), win_lo, win_hi, row, col,
                        region.cols, s, dist_tab[i], codes_dc, buf)
        for q in range(m):
            d, h, a = (float(v) for v in buf[q])
            ray.steps.append((j0 + q, d, h, a))
            if a > ray.zenith_angle:
                ray.zenith_angle, ray.zenith_step = a, j0 + q
            if a < ray.nadir_angle:
                ray.nadir_angle, ray.nadir_step = a, j0 + q
        zd = ray.steps[ray.zenith_step - j0][1] if ray.zenith_step else 0.0
        nd = ray.steps[ray.nadir_step - j0][1] if ray.nadir_step else 0.0
        fd, fh, thr = k.flat_distance, k.flat_height, k.flat_threshold
        ray.zenith_threshold = math.atan2(fh, zd) if (fd > 0 and fd < zd) else thr
        ray.nadir_threshold = math.atan2(fh, nd) if (fd > 0 and fd < nd) else thr
        # the digit from the kernel's own rule (one source of truth for the comparison modes)
        has = ray.zenith_step is not None
        zh = ray.steps[ray.zenith_step - j0][2] if has else 0.0
        nh = ray.steps[ray.nadir_step - j0][2] if has else 0.0
        ray.digit = int(_ternary_digit(
            k.comparison, has, zh, zd, zh / zd if has else 0.0, nh, nd, nh / nd if has else 0.0,
            fd, fh, thr, math.tan(thr))[0])
    return Explanation(
        source=src, row=row, col=col, elevation=zc, form=int(forms[0, 0]),
        ternary=int(ints[0, 0, 0]), search_distance=s, rays=rays,
    )
