"""numba kernels for thermal and hydraulic (droplet) erosion: arrays in, arrays out.

No kernel draws random numbers: droplet start positions are drawn in numpy and passed
in (see :mod:`ptrmgeo.synth.rng`).  Kernels are serial, so results do not depend on the
number of numba threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# 8 neighbours: row offset, column offset, distance in cells
_DI = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DJ = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_DD = np.array([math.sqrt(2.0), 1.0, math.sqrt(2.0), 1.0, 1.0, math.sqrt(2.0), 1.0,
                math.sqrt(2.0)])


@numba.njit(nogil=True, cache=True)
def thermal(h: np.ndarray, talus: float, cell: float, iterations: int, rate: float) -> np.ndarray:
    """Musgrave (1989) thermal weathering on a copy of ``h`` (metres); returns it (float64).

    Each iteration, a cell whose height drop to neighbour i exceeds the talus drop
    (``talus`` = tan of the talus angle × distance) by e_i > 0 sends
    ``rate * max(e) * e_i / sum(e)`` to neighbour i (8 neighbours, diagonal distance √2).
    All transfers of an iteration are computed from the same state, then applied, so mass
    is conserved exactly (no flux leaves the grid).
    """
    ny, nx = h.shape
    # padded by a ring of +inf: no cell ever sends across the border, and no bounds checks
    z = np.full((ny + 2, nx + 2), np.inf)
    z[1:-1, 1:-1] = h
    delta = np.zeros((ny + 2, nx + 2))
    thr = np.empty(8)
    for k in range(8):
        thr[k] = talus * cell * _DD[k]
    e = np.empty(8)
    amt = np.zeros((ny + 2, nx + 2, 8))
    inflow = np.zeros((ny + 2, nx + 2))
    gap = np.full((ny + 2, nx + 2), np.inf)
    for _ in range(iterations):
        delta[:, :] = 0.0
        amt[:, :, :] = 0.0
        inflow[:, :] = 0.0
        gap[:, :] = np.inf
        moved = False
        for i in range(1, ny + 1):
            for j in range(1, nx + 1):
                zc = z[i, j]
                emax = 0.0
                esum = 0.0
                for k in range(8):
                    ek = zc - z[i + _DI[k], j + _DJ[k]] - thr[k]
                    if ek > 0.0:
                        esum += ek
                        if ek > emax:
                            emax = ek
                    else:
                        ek = 0.0
                    e[k] = ek
                if esum > 0.0:
                    moved = True
                    move = rate * emax / esum
                    for k in range(8):
                        if e[k] > 0.0:
                            ri = i + _DI[k]
                            rj = j + _DJ[k]
                            amt[i, j, k] = move * e[k]
                            inflow[ri, rj] += move * e[k]
                            g = zc - z[ri, rj]
                            if g < gap[ri, rj]:
                                gap[ri, rj] = g
        if not moved:
            break
        # A cell fed by several neighbours at once must not end above half its smallest
        # height gap to them (the explicit scheme would overshoot, e.g. a pit between
        # steep walls); scaling a receiver's inflow scales its donors' outflow alike, so
        # mass stays conserved and no cell rises above the highest one.
        for i in range(1, ny + 1):
            for j in range(1, nx + 1):
                for k in range(8):
                    a = amt[i, j, k]
                    if a > 0.0:
                        ri = i + _DI[k]
                        rj = j + _DJ[k]
                        cap = 0.5 * gap[ri, rj]
                        if inflow[ri, rj] > cap:
                            a *= cap / inflow[ri, rj]
                        delta[ri, rj] += a
                        delta[i, j] -= a
        for i in range(1, ny + 1):
            for j in range(1, nx + 1):
                z[i, j] += delta[i, j]
    return z[1:-1, 1:-1].copy()


@numba.njit(nogil=True, cache=True)
def _height_grad(z: np.ndarray, x: float, y: float) -> tuple[float, float, float]:
    """Bilinear height and gradient (d/dx, d/dy) at (x, y) in node coordinates."""
    ix = int(x)
    iy = int(y)
    u = x - ix
    v = y - iy
    h00 = z[iy, ix]
    h10 = z[iy, ix + 1]
    h01 = z[iy + 1, ix]
    h11 = z[iy + 1, ix + 1]
    gx = (h10 - h00) * (1.0 - v) + (h11 - h01) * v
    gy = (h01 - h00) * (1.0 - u) + (h11 - h10) * u
    hh = h00 * (1 - u) * (1 - v) + h10 * u * (1 - v) + h01 * (1 - u) * v + h11 * u * v
    return hh, gx, gy


@numba.njit(nogil=True, cache=True)
def _deposit(z: np.ndarray, x: float, y: float, amount: float) -> None:
    """Add ``amount`` bilinearly to the four nodes around (x, y) (weights sum to 1)."""
    ix = int(x)
    iy = int(y)
    u = x - ix
    v = y - iy
    z[iy, ix] += amount * (1 - u) * (1 - v)
    z[iy, ix + 1] += amount * u * (1 - v)
    z[iy + 1, ix] += amount * (1 - u) * v
    z[iy + 1, ix + 1] += amount * u * v


@numba.njit(nogil=True, cache=True)
def _spread(
    z: np.ndarray, x: float, y: float, amount: float,
    brush_di: np.ndarray, brush_dj: np.ndarray, brush_w: np.ndarray,
) -> None:
    """Add ``amount`` over the brush around the node nearest (x, y), renormalised to the grid."""
    ny, nx = z.shape
    ix = int(x + 0.5)
    iy = int(y + 0.5)
    wsum = 0.0
    for b in range(brush_w.shape[0]):
        ii = iy + brush_di[b]
        jj = ix + brush_dj[b]
        if 0 <= ii < ny and 0 <= jj < nx:
            wsum += brush_w[b]
    for b in range(brush_w.shape[0]):
        ii = iy + brush_di[b]
        jj = ix + brush_dj[b]
        if 0 <= ii < ny and 0 <= jj < nx:
            z[ii, jj] += amount * brush_w[b] / wsum


@numba.njit(nogil=True, cache=True)
def droplets(
    z: np.ndarray,
    starts: np.ndarray,
    lifetime: int,
    inertia: float,
    capacity: float,
    min_slope: float,
    erosion: float,
    deposition: float,
    evaporation: float,
    gravity: float,
    brush_di: np.ndarray,
    brush_dj: np.ndarray,
    brush_w: np.ndarray,
    coastal: bool,
    sea: float,
    band: float,
    margin: int,
    max_speed: float,
) -> float:
    """Particle hydraulic erosion (Beyer 2015, after Mei et al. 2007) in place on ``z``.

    ``z`` is height in cell units (metres / cell size), so height steps are gradients.
    Each droplet (start (x, y) in node coordinates from ``starts``) moves one cell per
    step along the inertia-smoothed downhill gradient, carries sediment up to a capacity
    ``max(-dh, min_slope) * speed * water * capacity``, erodes the excess capacity over a
    brush (weights ``brush_w`` at offsets ``brush_di/dj``; no brush cell is lowered below
    the droplet's next height, so erosion digs no pits; speed is capped at ``max_speed``)
    and deposits bilinearly when over capacity or moving uphill (filling the pit).  A
    droplet that dies spreads what it carries over the brush; one that leaves the grid
    exports it.  With ``coastal`` the capacity is weighted by exp(-((h - sea) / band)**2)
    and is zero below ``sea`` (erosion only near the coast, deposition in the sea).

    Cells within ``margin`` cells of the border are never eroded (a fixed base level;
    without it droplets leaving the grid dig runaway canyons along the edges).

    Returns the sediment exported across the border (cell units × cells); terrain mass
    after + exported = terrain mass before, up to rounding.
    """
    ny, nx = z.shape
    nb = brush_w.shape[0]
    exported = 0.0
    xmax = nx - 1.0
    ymax = ny - 1.0
    for d in range(starts.shape[0]):
        x = starts[d, 0]
        y = starts[d, 1]
        dx = 0.0
        dy = 0.0
        speed = 1.0
        water = 1.0
        sed = 0.0
        alive = True
        for _ in range(lifetime):
            hh, gx, gy = _height_grad(z, x, y)
            dx = dx * inertia - gx * (1.0 - inertia)
            dy = dy * inertia - gy * (1.0 - inertia)
            norm = math.sqrt(dx * dx + dy * dy)
            if norm < 1e-12:
                break
            dx /= norm
            dy /= norm
            x1 = x + dx
            y1 = y + dy
            if x1 < 0.0 or y1 < 0.0 or x1 >= xmax or y1 >= ymax:
                exported += sed
                sed = 0.0
                alive = False
                break
            h1, _gx, _gy = _height_grad(z, x1, y1)
            dh = h1 - hh
            cap = max(-dh, min_slope) * speed * water * capacity
            if coastal:
                if hh < sea:
                    cap = 0.0
                else:
                    t = (hh - sea) / band
                    cap *= math.exp(-t * t)
            if sed > cap or dh > 0.0:
                if dh > 0.0:
                    amount = min(dh, sed)
                else:
                    amount = (sed - cap) * deposition
                sed -= amount
                _deposit(z, x, y, amount)
            else:
                amount = min((cap - sed) * erosion, -dh)
                ix = int(x + 0.5)
                iy = int(y + 0.5)
                wsum = 0.0
                for b in range(nb):
                    ii = iy + brush_di[b]
                    jj = ix + brush_dj[b]
                    if margin <= ii < ny - margin and margin <= jj < nx - margin:
                        wsum += brush_w[b]
                if wsum > 0.0:
                    for b in range(nb):
                        ii = iy + brush_di[b]
                        jj = ix + brush_dj[b]
                        if margin <= ii < ny - margin and margin <= jj < nx - margin:
                            # never dig a brush cell below the droplet's next height (no pits)
                            take = min(amount * brush_w[b] / wsum, max(z[ii, jj] - h1, 0.0))
                            z[ii, jj] -= take
                            sed += take
            speed = min(math.sqrt(max(speed * speed - dh * gravity, 0.0)), max_speed)
            water *= 1.0 - evaporation
            x = x1
            y = y1
        if alive and sed > 0.0:
            _spread(z, x, y, sed, brush_di, brush_dj, brush_w)
    return exported


@numba.njit(nogil=True, cache=True)
def max_slope(z: np.ndarray, cell: float) -> np.ndarray:
    """Steepest drop to any of the 8 neighbours, as tan(angle) (0 where none is lower)."""
    ny, nx = z.shape
    out = np.zeros((ny, nx))
    for i in range(ny):
        for j in range(nx):
            best = 0.0
            for k in range(8):
                ii = i + _DI[k]
                jj = j + _DJ[k]
                if 0 <= ii < ny and 0 <= jj < nx:
                    s = (z[i, j] - z[ii, jj]) / (_DD[k] * cell)
                    if s > best:
                        best = s
            out[i, j] = best
    return out
