"""Validator: areas explored from their edge (docs/zones.md), recomputed from the zones' geometry.

The planners read ``Problem.sight``, built from the rasterised zone cells. The validator
builds its own relation from each zone's polygon and sensing range, with shapely and not the
planners' raster: the cells a zone closes are those whose square the polygon overlaps by more
than ``ZONE_OVERLAP_TOL`` of the cell's area; an open cell (not blocked, not in such a zone)
senses a closed explorable one when its centre lies within the range of the square. Then it
applies the one arrival rule (``problem.arrival_explores``) and refuses a leg whose claimed
``sensed`` cells are not what its arrival senses.
"""

from __future__ import annotations

import numpy as np

from sarplan.problem import SIGHT_TOL_M
from sarplan.types import Problem, Sight

# the same rule as terrain.zones.ZONE_OVERLAP_TOL (a share of a cell's area), written here so that
# the validator's cells come from the geometry alone
OVERLAP_TOL = 1e-9


def geometric_sight(problem: Problem) -> Sight | None:
    """The sensing relation from the zones' geometry (None: no area explored from its edge)."""
    import shapely

    grid = problem.grid
    zones = [z for z in grid.zones if z.from_edge]
    if not zones:
        return None
    closed = np.zeros(grid.n_cells, dtype=bool)
    size = grid.cell_size_m
    xy = grid.centres_xy()
    boxes = shapely.box(xy[:, 0] - size / 2, xy[:, 1] - size / 2, xy[:, 0] + size / 2, xy[:, 1] + size / 2)
    per_zone = []
    for z in zones:
        g = shapely.from_wkb(z.geometry_wkb)
        cells = shapely.area(shapely.intersection(boxes, g)) > OVERLAP_TOL * size * size
        per_zone.append((cells, z.sensing_range_m))
        closed |= cells
    free = ~grid.blocked.reshape(-1)
    seers = free & ~closed
    seer_idx = np.flatnonzero(seers)
    tree = shapely.STRtree(shapely.points(xy[seers]))
    pairs = set()
    for cells, rng in per_zone:
        edge = np.flatnonzero(cells & free)
        e_at, s_at = tree.query(boxes[edge], predicate="dwithin", distance=rng + SIGHT_TOL_M)
        pairs |= set(zip(seer_idx[s_at].tolist(), edge[e_at].tolist()))
    pairs = sorted(pairs)
    count = np.bincount(np.array([p[0] for p in pairs], dtype=np.int64), minlength=grid.n_cells)
    indptr = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
    return Sight(indptr, np.array([p[1] for p in pairs], dtype=np.int64))


def check_sensed_fields(problem: Problem, plan, err) -> None:
    """Every leg's ``sensed`` cells are distinct cells of the grid, in increasing order."""
    n = problem.grid.n_cells
    for ri, route in enumerate(plan.routes):
        for li, leg in enumerate(route.legs):
            cells = list(leg.sensed)
            if not cells:
                continue
            where = f"plan.robots.{ri}.sensed_legs: {route.robot_id} leg {li}"
            if not all(isinstance(c, (int, np.integer)) and 0 <= c < n for c in cells):
                err(f"{where}: sensed cells {cells[:6]} are not all cells of the {n}-cell grid")
            elif cells != sorted(set(cells)):
                err(f"{where}: sensed cells {cells[:6]} must be distinct and in increasing order")


def check_edge_claim(leg, edge: tuple[int, ...], where: str, late: bool, err) -> None:
    """A leg's claimed edge cells against those its arrival senses (``late``: after the mission end)."""
    claimed = tuple(int(c) for c in leg.sensed)
    if late:
        if claimed:
            err(f"{where}: senses cells {list(claimed)[:6]} after the mission end")
        return
    if claimed != edge:
        extra = sorted(set(claimed) - set(edge))
        missed = sorted(set(edge) - set(claimed))
        said = f"claims to sense cells {list(claimed)[:6]}" if claimed else "claims to sense no cell"
        err(f"{where}: {said} from cell {leg.dst}, but its arrival senses {list(edge)[:6] or 'none'}"
            + (f" (no robot in range of {extra[:6]}, or explored before)" if extra else "")
            + (f" (misses {missed[:6]})" if missed else ""))
