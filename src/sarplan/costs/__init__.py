"""Costs stage: epochs and joules of every move of one robot type on one grid.

For each 8-neighbour arc between passable cells the straight segment between the two
cell centres is sampled (at least ``SUBSTEPS_PER_CELL`` sub-segments per cell length, and
at least one per fine elevation sample) bilinearly on the
grid's fine elevation raster; every sub-segment's grade feeds the profile's motion
energy model and its travel time. A sub-segment steeper than the profile's
``max_climb_deg`` makes the arc impassable; so does ground under the robot steeper than
it can stand on (``tilt_limit_deg``), whatever its heading: the full gradient of the fine
raster (``np.gradient``, bilinear between samples) at every sample point of the arc, cell
centres included, so a move along the contour of a steep side slope is refused although
its grade along the track is zero. An arc into a blocked cell, or a diagonal that cuts
the corner of a blocked cell, is absent too; so is one into (or cutting the corner of) a
cell of a zone the profile's type may not enter (``Grid.closed_to``, docs/zones.md).
Every sub-segment's side slope (the ground's roll under the track, from the same full
gradient) feeds the energy model too; only a wheeled profile with ``motion.side_slip``
set uses it (docs/profiles.md).

Timing (docs/timing.md). Durations are counted in steps of ``epoch_s`` seconds: the
epoch in ``timing: epochs``, the planning step in ``timing: continuous``.
- ``paper`` (epochs only): every neighbour move takes one epoch (the paper's RP).
- ``physical``: a move takes ``ceil(travel time / step)`` steps (a 14.1 m diagonal at
  1 m/s with 10 s epochs takes two); in continuous timing the step is a small fraction of
  the quickest move, so the rounding is small, and the bound uses the travel time rounded
  down (``bound_epochs``), which keeps it valid for the unrounded times.
- A profile's ``move_overhead_s`` (starting and stopping) is added to every move's travel
  time in either timing. In continuous timing the bound does not assume it: a move that
  goes straight on does not stop, so the bound stays a lower bound. In epoch timing every
  move starts and ends at rest on an epoch boundary, so the epochs (the model itself) hold it.

Every step a robot pays ``(reception + idle) * step`` (it stays powered for the whole
mission); moving adds the arc's motion energy; exploring a cell adds ``(sensing +
transmission)`` times its sensing time: one epoch (epochs), or the time to cross the
cell plus the profile's dwell (continuous).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sarplan.limits import MAX_HORIZON_EPOCHS, MAX_PLAN_STEPS
from sarplan.profiles import RobotProfile
from sarplan.types import ArcCosts, Grid

SUBSTEPS_PER_CELL = 8
EDGE_CHUNK = 200_000  # arcs sampled at once (bounds the memory of the sample arrays)
UNDIRECTED = ((0, 1), (1, 0), (1, 1), (1, -1))  # each undirected neighbour pair once
NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _edges(grid: Grid, dr: int, dc: int) -> tuple[np.ndarray, np.ndarray]:
    """(src, dst) of every move by (dr, dc) between passable cells (no corner cutting)."""
    rows, cols = grid.rows, grid.cols
    free = ~grid.blocked
    r0, r1 = max(0, -dr), rows - max(0, dr)
    c0, c1 = max(0, -dc), cols - max(0, dc)
    ok = free[r0:r1, c0:c1] & free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    if dr and dc:  # a diagonal must not brush a blocked cell
        ok &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
    rr, cc = np.nonzero(ok)
    src = (rr + r0) * cols + (cc + c0)
    return src, src + dr * cols + dc


def neighbour_arcs(grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(src, dst, is_diagonal) of every 8-neighbour move between passable cells."""
    parts = [(*_edges(grid, dr, dc), bool(dr and dc)) for dr, dc in NEIGHBOURS]
    return (
        np.concatenate([p[0] for p in parts]),
        np.concatenate([p[1] for p in parts]),
        np.concatenate([np.full(p[0].size, p[2]) for p in parts]),
    )


def sample_elevation(grid: Grid, xy: np.ndarray) -> np.ndarray:
    """Bilinear elevation (m) at local points ``xy[..., 2]`` (m from the SW corner)."""
    if grid.elevation_fine_m is not None:
        raster, spacing = grid.elevation_fine_m, grid.cell_size_m / grid.samples_per_cell
    else:
        raster, spacing = grid.elevation_m, grid.cell_size_m
    if not np.any(raster):
        return np.zeros(xy.shape[:-1])
    col = xy[..., 0] / spacing - 0.5
    row = xy[..., 1] / spacing - 0.5
    flat = ndimage.map_coordinates(raster, [row.ravel(), col.ravel()], order=1, mode="nearest")
    return flat.reshape(xy.shape[:-1])



def cell_elevation(grid: Grid) -> np.ndarray:
    """Elevation (m) of every cell centre (0 on grids without elevation), bilinear in the DEM."""
    return sample_elevation(grid, grid.centres_xy())

def transmit_factor(
    grid: Grid,
    base_xy: tuple[float, float],
    reference_m: float = 100.0,
    exponent: float = 3.0,
    radiated_share: float = 0.3,
    max_factor: float = 4.0,
) -> np.ndarray:
    """Per cell, the transmission power relative to the profiled one (log-distance path loss).

    Distance is 3-D from the base station (on the ground at ``base_xy``, local metres) to
    each cell centre; the factor is 1 up to ``reference_m``.
    """
    centres = grid.centres_xy()
    z = grid.elevation_m.reshape(-1)
    bz = float(sample_elevation(grid, np.asarray(base_xy, float)[None, :])[0])
    d = np.sqrt(((centres - np.asarray(base_xy)) ** 2).sum(axis=1) + (z - bz) ** 2)
    growth = (np.maximum(d, reference_m) / reference_m) ** exponent
    return np.minimum(max_factor, (1 - radiated_share) + radiated_share * growth)


@dataclass(frozen=True)
class _EdgeTerrain:
    """Terrain along the undirected arcs of one direction (forward: ``a`` -> ``b``)."""

    a: np.ndarray  # (e,) source cells
    b: np.ndarray  # (e,) destination cells
    length: float  # horizontal length of each arc (m)
    dz: np.ndarray  # (e, n_sub) rise of each sub-segment (m), forward
    ground_rad: np.ndarray  # (e,) steepest full-gradient slope under the robot along the arc
    cross_rad: np.ndarray  # (e, n_sub) roll of the ground under each sub-segment (side slope), unsigned


def _gradient(grid: Grid) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(dz/dy, dz/dx, spacing) of the fine raster (rows south first), None on flat ground."""
    if grid.elevation_fine_m is not None:
        raster, spacing = grid.elevation_fine_m, grid.cell_size_m / grid.samples_per_cell
    else:
        raster, spacing = grid.elevation_m, grid.cell_size_m
    if not np.any(raster):
        return None
    raster = np.asarray(raster, float)
    gy = np.gradient(raster, spacing, axis=0) if raster.shape[0] > 1 else np.zeros_like(raster)
    gx = np.gradient(raster, spacing, axis=1) if raster.shape[1] > 1 else np.zeros_like(raster)
    return gy, gx, spacing


def _gradient_at(grad, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dz/dx, dz/dy) of the fine raster, bilinear at local points ``xy[..., 2]`` (shape ``xy[..., 0]``)."""
    gy, gx, spacing = grad
    coords = [(xy[..., 1] / spacing - 0.5).ravel(), (xy[..., 0] / spacing - 0.5).ravel()]
    sy = ndimage.map_coordinates(gy, coords, order=1, mode="nearest")
    sx = ndimage.map_coordinates(gx, coords, order=1, mode="nearest")
    return sx.reshape(xy.shape[:-1]), sy.reshape(xy.shape[:-1])


def ground_slope(grid: Grid, xy: np.ndarray, grad=None) -> np.ndarray:
    """Full-gradient slope ``arctan(|grad z|)`` (rad) at local points ``xy[..., 2]``."""
    grad = _gradient(grid) if grad is None else grad
    if grad is None:
        return np.zeros(xy.shape[:-1])
    return np.arctan(np.hypot(*_gradient_at(grad, xy)))


def roll_angle(gx: np.ndarray, gy: np.ndarray, heading_xy) -> np.ndarray:
    """Roll (rad, unsigned) of a body on ground of gradient (gx, gy) heading along the unit
    vector ``heading_xy``: ``sin(roll) = g_across / (sqrt(1 + |g|^2) sqrt(1 + g_along^2))``."""
    ux, uy = heading_xy
    across, along = uy * gx - ux * gy, ux * gx + uy * gy
    s = np.abs(across) / np.sqrt((1.0 + gx * gx + gy * gy) * (1.0 + along * along))
    return np.arcsin(np.minimum(s, 1.0))


def _edge_terrain(grid: Grid, dr: int, dc: int, grad) -> list[_EdgeTerrain]:
    """The arcs of direction (dr, dc), in chunks of at most ``EDGE_CHUNK`` arcs.

    Each arc is sampled at ``n_sub + 1`` points (both cell centres included): the rise of
    every sub-segment, the steepest full-gradient slope at any sample point, and the roll of
    the ground under every sub-segment (the mean of its two ends).
    """
    a_all, b_all = _edges(grid, dr, dc)
    diag = bool(dr and dc)
    length = grid.cell_size_m * (np.sqrt(2.0) if diag else 1.0)
    n_sub = int(np.ceil(max(SUBSTEPS_PER_CELL, grid.samples_per_cell) * (np.sqrt(2.0) if diag else 1.0)))
    frac = np.linspace(0.0, 1.0, n_sub + 1)
    centres = grid.centres_xy()
    heading = np.array([dc, dr], float) / np.hypot(dc, dr)
    out = []
    for i in range(0, a_all.size, EDGE_CHUNK):
        a, b = a_all[i:i + EDGE_CHUNK], b_all[i:i + EDGE_CHUNK]
        pts = centres[a][:, None, :] + (centres[b] - centres[a])[:, None, :] * frac[None, :, None]
        dz = np.diff(sample_elevation(grid, pts), axis=1)  # (edges, n_sub)
        if grad is None:
            ground, cross = np.zeros(a.size), np.zeros(dz.shape)
        else:
            gx, gy = _gradient_at(grad, pts)
            ground = np.arctan(np.hypot(gx, gy)).max(axis=1)
            roll = roll_angle(gx, gy, heading)
            cross = (roll[:, 1:] + roll[:, :-1]) / 2
        out.append(_EdgeTerrain(a, b, length, dz, ground, cross))
    return out


def _passable(et: _EdgeTerrain, theta: np.ndarray, profile: RobotProfile) -> tuple[np.ndarray, np.ndarray]:
    """(not too steep along the track, not steeper than it stands on) per arc."""
    along = (np.abs(theta) <= np.radians(profile.max_climb_deg) + 1e-12).all(axis=1)
    stands = et.ground_rad <= np.radians(profile.tilt_limit_deg) + 1e-9
    return along, stands


def arc_costs(
    grid: Grid,
    profile: RobotProfile,
    speed_mps: float,
    epoch_s: float,
    moves: str = "physical",
    tx_factor: np.ndarray | None = None,
    continuous: bool = False,
) -> ArcCosts:
    """Every arc's duration (steps of ``epoch_s``) and motion energy, and each cell's exploring energy.

    ``tx_factor`` (per cell, see ``transmit_factor``) scales the transmission power. With
    ``continuous``, ``epoch_s`` is the planning step: a move takes its travel time plus the
    profile's dwell, rounded up to the step (``epochs``) and, for the bound, down
    (``bound_epochs``); a cell is sensed while the robot crosses it (``sensing_time_s``).
    """
    if grid.zones:  # cells of zones this type may not enter leave its table (docs/zones.md)
        grid = replace(grid, blocked=grid.closed_to(profile.name, profile.kind))
    grad = _gradient(grid)
    parts = []  # per chunk: src, dst, travel time, energy, length (forward then reverse)
    for dr, dc in UNDIRECTED:
        for et in _edge_terrain(grid, dr, dc, grad):
            dh = et.length / et.dz.shape[1]
            seg = np.hypot(dh, et.dz)
            for sign, s_, d_ in ((1.0, et.a, et.b), (-1.0, et.b, et.a)):  # reverse: grades negated
                theta = sign * np.arctan2(et.dz, dh)
                along, stands = _passable(et, theta, profile)
                ok = along & stands
                speed = profile.speed_on_grade(theta[ok], speed_mps, et.cross_rad[ok])
                energy = profile.motion_energy_J(seg[ok], theta[ok], speed, et.cross_rad[ok]).sum(axis=1)
                travel_s = (seg[ok] / speed).sum(axis=1)
                parts.append((s_[ok], d_[ok], travel_s, energy, np.full(int(ok.sum()), et.length)))
    cat = lambda i, dt: np.concatenate([p[i] for p in parts]).astype(dt) if parts else np.zeros(0, dt)  # noqa: E731
    src, dst, travel, energy, length = cat(0, np.int64), cat(1, np.int64), cat(2, float), cat(3, float), cat(4, float)
    sensing_s = crossing_time_s(grid, dst, travel, length) + profile.dwell_s if continuous else \
        np.full(grid.n_cells, float(epoch_s))
    if continuous:
        travel = travel + profile.dwell_s
    bound_travel, travel = travel, travel + profile.move_overhead_s  # the bound never assumes the overhead
    epochs, bound = _durations(travel, epoch_s, "physical" if continuous else moves, continuous, bound_travel)

    waits = np.flatnonzero(~grid.blocked.reshape(-1))
    p = profile.power_W
    one = np.ones(waits.size, dtype=np.int64)
    return ArcCosts(
        profile=profile.name,
        src=np.concatenate([waits, src]),
        dst=np.concatenate([waits, dst]),
        epochs=np.concatenate([one, epochs]),
        energy_J=np.concatenate([np.zeros(waits.size), energy]),
        length_m=np.concatenate([np.zeros(waits.size), length]),
        base_epoch_J=(p.reception + p.idle) * epoch_s,
        explore_J=(p.sensing + p.transmission * (1.0 if tx_factor is None else tx_factor)) * sensing_s,
        travel_s=np.concatenate([np.full(waits.size, float(epoch_s)), travel]),
        bound_epochs=np.concatenate([one, bound]),
        step_s=float(epoch_s),
        kind=profile.kind,
    )


def _durations(travel_s: np.ndarray, step_s: float, moves: str, continuous: bool,
               bound_travel_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(steps each move takes, steps the bound may assume): ``paper`` one each; ``physical`` the
    travel time rounded up; in continuous timing the bound's (``bound_travel_s``: the travel
    time without the start-stop overhead) rounded down (at least one step; see ``limits``), in
    epoch timing the rounded-up epochs are the model itself."""
    if moves == "paper":
        one = np.ones(travel_s.size, dtype=np.int64)
        return one, one
    ratio = travel_s / step_s
    # capped beyond the longest horizon planned: a move that long is never taken
    cap = max(MAX_HORIZON_EPOCHS, MAX_PLAN_STEPS) + 1
    up = np.clip(np.ceil(ratio - 1e-9), 1, cap).astype(np.int64)
    if not continuous:
        return up, up
    down = np.clip(np.floor(bound_travel_s / step_s + 1e-9), 1, cap).astype(np.int64)
    return up, np.minimum(up, down)


def crossing_time_s(grid: Grid, dst: np.ndarray, travel_s: np.ndarray, length_m: np.ndarray) -> np.ndarray:
    """Per cell, the time to cross one cell length into it: the mean over the moves entering it
    of their travel time per cell length (a cell nobody enters: one cell at the quickest pace)."""
    per_cell = travel_s * grid.cell_size_m / np.maximum(length_m, 1e-12)
    total = np.bincount(dst, weights=per_cell, minlength=grid.n_cells)
    count = np.bincount(dst, minlength=grid.n_cells)
    fallback = float(per_cell.min()) if per_cell.size else 0.0
    return np.where(count > 0, total / np.maximum(count, 1), fallback)


@dataclass(frozen=True)
class MoveCounts:
    """Directed moves between neighbouring cells of a grid for one profile, by outcome."""

    total: int  # every 8-neighbour move inside the grid
    passable: int
    blocked: int  # into or out of a blocked cell, or a diagonal brushing one
    too_steep_along: int  # a stretch steeper than max_climb_deg along the track
    too_steep_ground: int  # climbable along the track, but the ground under it (full gradient,
    # mostly sideways) is steeper than tilt_limit_deg


def move_counts(grid: Grid, profile: RobotProfile) -> MoveCounts:
    """Count the grid's moves for ``profile``: passable, and why the others are not."""
    rows, cols = grid.rows, grid.cols
    total = 2 * ((rows * (cols - 1)) + ((rows - 1) * cols) + 2 * (rows - 1) * (cols - 1))
    grad = _gradient(grid)
    along_n = ground_n = passable = 0
    for dr, dc in UNDIRECTED:
        for et in _edge_terrain(grid, dr, dc, grad):
            theta = np.arctan2(et.dz, et.length / et.dz.shape[1])
            for sign in (1.0, -1.0):
                along, stands = _passable(et, sign * theta, profile)
                along_n += int((~along).sum())
                ground_n += int((along & ~stands).sum())
                passable += int((along & stands).sum())
    return MoveCounts(total, passable, total - passable - along_n - ground_n, along_n, ground_n)


def energy_to_reach(costs: ArcCosts, n_cells: int, target: int) -> np.ndarray:
    """Least energy (J, motion + per-epoch base) from every cell to ``target``; inf if cut off."""
    moving = costs.src != costs.dst
    weight = costs.energy_J[moving] + costs.epochs[moving] * costs.base_epoch_J + 1e-9
    # reversed graph: distances from target in the reversed graph = distances to target
    graph = csr_matrix((weight, (costs.dst[moving], costs.src[moving])), shape=(n_cells, n_cells))
    return dijkstra(graph, directed=True, indices=target)


def epochs_from(costs: ArcCosts, n_cells: int, source: int, bound: bool = False) -> np.ndarray:
    """Fewest steps from ``source`` to every cell (inf where unreachable); with ``bound``, on
    the durations the lower bound may assume (``ArcCosts.bound_durations``)."""
    return dijkstra(step_graph(costs, n_cells, bound), directed=True, indices=source)


def step_graph(costs: ArcCosts, n_cells: int, bound: bool = False, reverse: bool = False) -> csr_matrix:
    """The moving arcs as a sparse matrix of their steps (``bound``: the bound's durations;
    ``reverse``: arcs turned round, for distances *to* a cell), built once per cost table and
    kept with it (the bounds and the planners ask for it once per robot and candidate)."""
    cache = costs.__dict__.setdefault("_step_graphs", {})
    key = (n_cells, bool(bound), bool(reverse))
    if key not in cache:
        moving = costs.src != costs.dst
        steps = (costs.bound_durations if bound else costs.epochs)[moving].astype(float)
        s, d = (costs.dst[moving], costs.src[moving]) if reverse else (costs.src[moving], costs.dst[moving])
        cache[key] = csr_matrix((steps, (s, d)), shape=(n_cells, n_cells))
    return cache[key]
