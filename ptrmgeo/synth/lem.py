"""Landscape evolution model (SF, SC): uplift, stream-power incision and hillslope diffusion.

Built on fastscapelib (Bovy, Braun et al.; C++ core): per time step

1. rock uplift ``U(x, y)·dt`` of every land node (base-level nodes stay at 0 m);
2. linear hillslope diffusion ``dh/dt = D ∇²h`` (``DiffusionADIEroder``, implicit ADI);
3. flow routing: D8 (``SingleFlowRouter``) with closed depressions resolved by the
   minimum-spanning-tree resolver of Cordonnier et al. (2019), which also **fills them**
   (nearly flat, draining surfaces): depressions are taken to fill with lake sediment
   within one step, so the model keeps no closed basins; then, with ``flow_exponent``
   p > 0 (default 1.1), the flow of every node is shared among all its downslope
   neighbours in proportion to slope^p (``MultiFlowRouter``, multiple flow directions,
   Quinn et al. 1991, Freeman 1991) — water spreads over hillslopes instead of running
   down the steepest of 8 directions, so the incision does not cut grid-parallel rills
   a cell apart (p = 0, or a slope exponent n ≠ 1: D8 only, the routing before issue 28,
   about 2.3x faster per step; ``params["flow_routing"]`` says which);
4. detachment-limited stream-power incision ``dh/dt = −K A^m S^n`` (``SPLEroder``,
   implicit, Braun & Willett 2013; n = 1 with multiple flow directions), last, because
   the implicit scheme never lowers a node below its receiver: the surface it returns has
   no closed depression (diffusion, which can dam a channel within a step, comes before
   the routing that fills such dams).

The run starts from a low Perlin-fBm surface (``init_relief`` m; the SP noise parameters
shape it) and runs ``duration`` years in ``steps`` implicit steps, long enough for the
default parameters to come close to steady state (uplift balanced by erosion).  The
operator-split implicit steps are not small enough to be free of the step size: longer
steps smooth the surface like a stronger diffusion (SF 256², seeds 1-2, multiple flow
directions, diffusivity 0.5: valley share 0.056 at 30 steps, 0.081 at 60, 0.10 at 120,
0.11 at 240).  The defaults, 60 steps of 67 kyr with diffusivity 0.05 m²/yr, give what
120 steps with 0.1 m²/yr give (valley share 0.13, slope at 700 m relief 14.9-15.5°) at
half the run time.  Uplift
varies in space: ``U = uplift · (1 − contrast + contrast · w)`` with ``w`` ∈ [0, 1] a
low-frequency fBm field (``uplift_wavelength``), which gives massifs and lower
valleys/basins instead of one dome.

Base level: every border node of the model grid is a fixed-value (0 m) outlet — water
leaves on all four sides. :func:`ptrmgeo.synth.synth` runs the model on the requested grid
plus :func:`margin` cells on every side (32 with multiple flow directions, 8 with D8) and
crops them, so the tile's own edges are not at base level (rivers leave it as they leave a
window of a real DEM). For SC the sea nodes are fixed-value outlets too, so the land
drains to the coast: the sea is where ``w`` plus the initial surface's detail (weight
:data:`COAST_ROUGHNESS`) is below its ``sea_share`` quantile, which gives a fractal
coastline; on land ``w`` is re-ramped from 0 at the coast, so the coast rises inland.
After the run a sea-level rise (SC's ``sea_rise``) drowns the lowest valley mouths into
embayments (rias). Wave erosion is not modelled.
"""

from __future__ import annotations

import logging

import numpy as np

from ptrmgeo.synth import noise
from ptrmgeo.synth.params import Param
from ptrmgeo.synth.rng import derive_seed

log = logging.getLogger(__name__)

_STREAM_UPLIFT = 3  # SeedSequence key of the uplift field
#: weight of the initial surface's detail in the coastline (SC), against the uplift field's 1
COAST_ROUGHNESS = 0.6
#: cells added on every side of the requested grid and cropped after the run
#: (:func:`margin`, ptrmgeo.synth.api) with D8 routing: the realism models' fakes and the
#: PTRM reference's members (``LEGACY_LEM_PARAMS``, D8) were made with it
MARGIN = 8
#: the same with multiple flow directions (the defaults since issue 28): with 8 cells the
#: fixed base level pulls the tile's outer ~25 cells down (mean height at the tile edge
#: 37 % of the interior's, SF 256², seed 1) and cuts short valleys straight to the border,
#: which show as a sawtooth along the tile edge; 32 cells (6.4 km at 200 m) move the
#: base level out of the tile
MARGIN_MFD = 32
#: smallest side (cells) the LEM accepts: a drainage network needs room
MIN_LEM_SIDE = 32

LEM_PARAMS: tuple[Param, ...] = (
    Param("uplift", 1e-3, 1e-6, 0.1, "m/yr",
          "mean rock uplift rate (before the relief scaling; see uplift_effective_m_per_yr)"),
    Param("uplift_contrast", 0.9, 0.0, 1.0, "",
          "share of the uplift that varies in space (low-frequency fBm field); 0 = uniform"),
    Param("uplift_wavelength", 51200.0, 0.0, 1e8, "m",
          "wavelength of the uplift field's first octave", lo_open=True),
    Param("k", 1e-4, 0.0, 1.0, "m^(1-2m)/yr", "stream-power erodibility K", lo_open=True),
    Param("m", 0.45, 0.1, 1.0, "", "drainage-area exponent m of the stream-power law"),
    Param("n", 1.0, 0.5, 2.0, "", "slope exponent n of the stream-power law"),
    Param("diffusivity", 0.05, 0.0, 10.0, "m²/yr", "hillslope diffusivity D"),
    Param("flow_exponent", 1.1, 0.0, 10.0, "",
          "flow routing: 0 = all flow to the steepest of the 8 neighbours (D8); > 0 = "
          "shared among the downslope neighbours in proportion to slope**flow_exponent "
          "(multiple flow directions; n = 1 only: with another n the routing is D8, "
          "recorded as flow_routing)"),
    Param("duration", 4e6, 1e3, 1e9, "yr", "model run time"),
    Param("steps", 60, 5, 2000, "", "implicit time steps", integer=True),
    Param("init_relief", 50.0, 0.01, 5000.0, "m", "relief of the initial noise surface"),
)


#: the LEM defaults before issue 28 changed them.  The shipped realism models' fakes
#: (:mod:`ptrmgeo.realism.corpus`: k, m, diffusivity and the uplift field drawn, the others
#: these) and the PTRM reference's synthetic members (:mod:`ptrmgeo.ptrm.reference`) were
#: made with them and give them explicitly, so that they do not change with the defaults
LEGACY_LEM_PARAMS: dict[str, float | int] = {
    "uplift": 1e-3, "uplift_contrast": 0.9, "uplift_wavelength": 51200.0, "k": 1e-4,
    "m": 0.45, "n": 1.0, "diffusivity": 0.5, "flow_exponent": 0.0, "duration": 4e6,
    "steps": 30, "init_relief": 50.0}


def multiple_flow(p: dict) -> bool:
    """Whether the parameters ``p`` route by multiple flow directions: ``flow_exponent``
    > 0 and n = 1 (fastscapelib's implicit stream power takes them for n = 1 only, so
    another n routes by D8)."""
    return p["flow_exponent"] > 0 and p["n"] == 1.0


def margin(p: dict) -> int:
    """Cells of model grid added on every side of the requested tile for the parameters
    ``p``: :data:`MARGIN_MFD` with multiple flow directions (:func:`multiple_flow`),
    :data:`MARGIN` with D8."""
    return MARGIN_MFD if multiple_flow(p) else MARGIN


def _uplift_field(shape: tuple[int, int], cell: float, seed: int, wavelength: float) -> np.ndarray:
    """Low-frequency fBm field in [0, 1] (3 octaves, persistence 0.5)."""
    w = noise.perlin_fbm(shape, cell, derive_seed(seed, _STREAM_UPLIFT),
                         wavelength=max(wavelength, 2 * cell), octaves=3, persistence=0.5,
                         lacunarity=2.0)
    span = float(w.max() - w.min())
    return (w - w.min()) / span if span > 0 else np.zeros(shape)


def _open_sea(low: np.ndarray) -> np.ndarray:
    """The parts of ``low`` connected to the grid border (8-connected): enclosed low patches
    are land (basins that drain across their rim), not inland seas."""
    from scipy import ndimage

    labels, _ = ndimage.label(low, structure=np.ones((3, 3), bool))
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return np.isin(labels, edge[edge > 0])


def evolve(
    init: np.ndarray,
    cell: float,
    seed: int,
    p: dict,
    *,
    sea_share: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the LEM from ``init`` (m); returns (heights in m, sea mask).

    ``p`` holds the validated :data:`LEM_PARAMS`.  With ``sea_share`` (0..1) that share of
    the grid, where the uplift field is lowest, is sea: fixed at 0 m, the land's base level.
    The sea mask is all False without it.
    """
    import fastscapelib as fs

    shape = init.shape
    w = _uplift_field(shape, cell, seed, p["uplift_wavelength"])
    c = p["uplift_contrast"]
    sea = np.zeros(shape, dtype=bool)
    status: dict = {}
    if sea_share is not None:
        # coastline: a contour of the uplift field roughened by the initial surface's detail
        span = float(np.ptp(init))
        rough = w + COAST_ROUGHNESS * (init - init.min()) / (span if span > 0 else 1.0)
        level = float(np.quantile(rough, sea_share))
        sea = _open_sea(rough <= level)
        level = float(np.quantile(w, sea_share))
        w = np.clip((w - level) / max(1e-12, 1.0 - level), 0.0, 1.0)
        from scipy import ndimage

        # base level: the sea's nodes next to land (all of them with multiple flow
        # directions, which cannot share flow over the flat sea floor)
        ring = sea & ndimage.binary_dilation(~sea, structure=np.ones((3, 3), bool))
        outlets = sea if multiple_flow(p) else ring
        status = {(int(i), int(j)): fs.NodeStatus.FIXED_VALUE
                  for i, j in np.argwhere(outlets)}
    uplift = p["uplift"] * (1.0 - c + c * w)
    uplift[sea] = 0.0
    border = np.zeros(shape, dtype=bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    fixed = sea | border
    uplift[border] = 0.0

    grid = fs.RasterGrid(list(shape), [cell, cell], fs.NodeStatus.FIXED_VALUE, status)
    routing = [fs.SingleFlowRouter(), fs.MSTSinkResolver()]
    # shares the flow once the depressions are resolved (multiple_flow: n = 1 only)
    multiple = multiple_flow(p)
    p["flow_routing"] = "multiple" if multiple else "D8"
    if multiple:
        routing.append(fs.MultiFlowRouter(p["flow_exponent"]))
    graph = fs.FlowGraph(grid, routing)
    spl = fs.SPLEroder(graph, p["k"], p["m"], p["n"])
    # diffusion on a grid with fixed borders only (the ADI solver does not honour inner
    # fixed nodes: with the sea's nodes it oscillates); the sea is reset to 0 m after it
    dgrid = fs.RasterGrid(list(shape), [cell, cell], fs.NodeStatus.FIXED_VALUE)
    diffusion = fs.DiffusionADIEroder(dgrid, p["diffusivity"]) if p["diffusivity"] > 0 else None
    dt = p["duration"] / p["steps"]
    z = np.where(fixed, 0.0, np.asarray(init, dtype=np.float64))
    for step in range(p["steps"]):
        z = z + uplift * dt
        if diffusion is not None:
            z = z - diffusion.erode(z, dt)
            z[fixed] = 0.0
        z = graph.update_routes(z)  # routes, and fills closed depressions
        area = graph.accumulate(1.0)
        z = z - spl.erode(z, area, dt)  # implicit: never below a receiver, digs no pit
        if (step + 1) % 10 == 0:
            log.info("LEM step %d/%d: max %.0f m", step + 1, p["steps"], float(z.max()))
    del grid, dgrid
    return z, sea
