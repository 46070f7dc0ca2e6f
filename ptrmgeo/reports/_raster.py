"""Numba kernels of the stimulus renderer: sky visibility and a z-buffer triangle rasterizer.

Arrays in, arrays out; no xarray, no files.  All kernels are single-threaded loops in a
fixed order, so the same input always gives bit-identical output.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(nogil=True, cache=True)
def sky_irradiance(
    z: np.ndarray,
    nx: np.ndarray,
    ny: np.ndarray,
    nz: np.ndarray,
    cell_x: float,
    cell_y: float,
    n_dir: int,
    max_dist: float,
    n_elev: int,
) -> np.ndarray:
    """Irradiance from a sky dome (radiance 0.5 at the horizon to 1 at the zenith), occluded.

    ``z`` are heights (same unit as the cell sizes ``cell_x``/``cell_y``), NaN = no data;
    ``nx, ny, nz`` the unit surface normals (x east = column, y north = -row, z up).
    For each of ``n_dir`` azimuths the horizon elevation is found by marching up to
    ``max_dist`` cells; the visible sky above it is integrated with ``n_elev`` midpoint
    samples, weighted by radiance and by the cosine to the normal.  The result is
    divided by the same integral for an unoccluded horizontal plane, so an open flat
    plane gets exactly 1.  NaN cells get NaN.
    """
    rows, cols = z.shape
    out = np.full((rows, cols), np.nan, dtype=np.float32)
    ref = 0.0
    de0 = (0.5 * math.pi) / n_elev
    for j in range(n_elev):
        e = (j + 0.5) * de0
        ref += (0.5 + 0.5 * math.sin(e)) * math.sin(e) * math.cos(e) * de0
    ref *= n_dir
    dxs = np.empty(n_dir)
    dys = np.empty(n_dir)
    step = np.empty(n_dir)
    mdx = np.empty(n_dir)
    mdy = np.empty(n_dir)
    for k in range(n_dir):
        a = 2.0 * math.pi * (k + 0.5) / n_dir
        dxs[k] = math.sin(a)  # east component
        dys[k] = math.cos(a)  # north component
        step[k] = math.hypot(dxs[k] * cell_x, dys[k] * cell_y)  # metres per cell step
        mdx[k] = dxs[k] * cell_x / step[k]  # the same direction in metric space
        mdy[k] = dys[k] * cell_y / step[k]
    for r in range(rows):
        for c in range(cols):
            z0 = z[r, c]
            if math.isnan(z0):
                continue
            total = 0.0
            for k in range(n_dir):
                dx = dxs[k]
                dy = dys[k]
                tmax = 0.0
                d = 1.0
                while d <= max_dist:
                    rr = int(round(r - dy * d))
                    cc = int(round(c + dx * d))
                    if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                        break
                    zz = z[rr, cc]
                    if not math.isnan(zz):
                        t = (zz - z0) / (d * step[k])
                        if t > tmax:
                            tmax = t
                    d = d + 1.0 if d < 8.0 else d * 1.12
                h = math.atan(tmax)
                de = (0.5 * math.pi - h) / n_elev
                for j in range(n_elev):
                    e = h + (j + 0.5) * de
                    ce = math.cos(e)
                    se = math.sin(e)
                    cosn = (nx[r, c] * mdx[k] + ny[r, c] * mdy[k]) * ce + nz[r, c] * se
                    if cosn > 0.0:
                        total += (0.5 + 0.5 * se) * cosn * ce * de
            out[r, c] = total / ref
    return out


@numba.njit(nogil=True, cache=True)
def rasterize(
    sx: np.ndarray,
    sy: np.ndarray,
    inv_w: np.ndarray,
    rgb: np.ndarray,
    valid: np.ndarray,
    width: int,
    height: int,
    background: np.ndarray,
) -> np.ndarray:
    """Z-buffer rasterization of the heightfield mesh (two triangles per grid quad).

    ``sx, sy`` are screen coordinates of the grid vertices (pixels, y down), ``inv_w``
    their inverse view depth (larger = nearer), ``rgb`` (rows, cols, 3) float vertex
    colours, ``valid`` a boolean mask (a triangle is drawn only if its three vertices
    are valid).  Colours are interpolated linearly in screen space, depth as ``1/w``
    (exact under perspective).  Returns a float32 (height, width, 3) image whose
    uncovered pixels are ``background[row]`` (one RGB per image row).
    """
    rows, cols = sx.shape
    img = np.empty((height, width, 3), dtype=np.float32)
    for y in range(height):
        for ch in range(3):
            img[y, :, ch] = background[y, ch]
    depth = np.zeros((height, width), dtype=np.float64)
    tri = np.empty((3, 2), dtype=np.int64)
    for r in range(rows - 1):
        for c in range(cols - 1):
            for t in range(2):
                if t == 0:
                    tri[0, 0] = r
                    tri[0, 1] = c
                    tri[1, 0] = r + 1
                    tri[1, 1] = c
                    tri[2, 0] = r
                    tri[2, 1] = c + 1
                else:
                    tri[0, 0] = r + 1
                    tri[0, 1] = c
                    tri[1, 0] = r + 1
                    tri[1, 1] = c + 1
                    tri[2, 0] = r
                    tri[2, 1] = c + 1
                ok = True
                for v in range(3):
                    if not valid[tri[v, 0], tri[v, 1]]:
                        ok = False
                if not ok:
                    continue
                x0 = sx[tri[0, 0], tri[0, 1]]
                y0 = sy[tri[0, 0], tri[0, 1]]
                x1 = sx[tri[1, 0], tri[1, 1]]
                y1 = sy[tri[1, 0], tri[1, 1]]
                x2 = sx[tri[2, 0], tri[2, 1]]
                y2 = sy[tri[2, 0], tri[2, 1]]
                area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                if area == 0.0:
                    continue
                xmin = max(int(math.floor(min(x0, min(x1, x2)))), 0)
                xmax = min(int(math.ceil(max(x0, max(x1, x2)))), width - 1)
                ymin = max(int(math.floor(min(y0, min(y1, y2)))), 0)
                ymax = min(int(math.ceil(max(y0, max(y1, y2)))), height - 1)
                if xmin > xmax or ymin > ymax:
                    continue
                w0v = inv_w[tri[0, 0], tri[0, 1]]
                w1v = inv_w[tri[1, 0], tri[1, 1]]
                w2v = inv_w[tri[2, 0], tri[2, 1]]
                for py in range(ymin, ymax + 1):
                    fy = py + 0.5
                    for px in range(xmin, xmax + 1):
                        fx = px + 0.5
                        b0 = ((x1 - fx) * (y2 - fy) - (x2 - fx) * (y1 - fy)) / area
                        b1 = ((x2 - fx) * (y0 - fy) - (x0 - fx) * (y2 - fy)) / area
                        b2 = 1.0 - b0 - b1
                        if b0 < 0.0 or b1 < 0.0 or b2 < 0.0:
                            continue
                        iw = b0 * w0v + b1 * w1v + b2 * w2v
                        if iw <= depth[py, px]:
                            continue
                        depth[py, px] = iw
                        for ch in range(3):
                            img[py, px, ch] = (
                                b0 * rgb[tri[0, 0], tri[0, 1], ch]
                                + b1 * rgb[tri[1, 0], tri[1, 1], ch]
                                + b2 * rgb[tri[2, 0], tri[2, 1], ch]
                            )
    return img
