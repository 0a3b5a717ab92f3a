"""Which cells to explore, and which robot explores which: an energy- and time-aware partition.

1. **Capacity.** For a planned mission length ``T``, robot ``r`` can explore at most
   ``min(T - first_r, floor((B_r - reserve_r - T * base_r) / (explore_r + move_r)))`` cells:
   one new cell per epoch after the first one it can reach, and what its battery pays after
   ``T`` epochs of base energy, with each explored cell costing its sensing/transmission
   energy plus (at least) one typical move. This is the robot's share weight.
2. **Target set.** ERR needs only ``required`` of the explorable cells; we choose the
   ``required * (1 + slack)`` cheapest ones, where a cell's price is the least energy to
   reach it from the nearest start (motion + base energy per epoch, so both distance and
   terrain count), in units of one flat move, plus its own exploring energy. Expensive
   cells (far, uphill, costly to sense) are the ones left out.
3. **Regions.** Robots are grouped by start cell. Groups share the target set by a
   capacity-weighted Voronoi partition in epochs (the multiplicative weights are tuned
   until each group's share matches its capacity, as DARP does). Inside a group the
   cells are cut into angular sectors around the start, each sector's size proportional
   to its robot's capacity: every sector touches the start, so every robot explores from
   its first epoch, and sectors are long wedges that a covering walk sweeps outward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sarplan.problem import return_energy
from sarplan.solvers.large.graph import energy_field, entry_energy, epochs_field
from sarplan.types import Problem


@dataclass
class Fields:
    """Per-robot static fields (computed once per problem)."""

    epochs_from: list[np.ndarray]  # per robot: epochs from its start
    energy_from: list[np.ndarray]  # per robot: least energy from its start (J)
    unit_J: list[float]  # per robot: energy of one typical exploring step (J)


def robot_fields(problem: Problem) -> Fields:
    n = problem.grid.n_cells
    cache_e: dict[tuple[str, int], np.ndarray] = {}
    cache_j: dict[tuple[str, int], np.ndarray] = {}
    ep, en, unit = [], [], []
    for r in problem.robots:
        key = (r.profile, r.start_cell)
        c = problem.costs[r.profile]
        if key not in cache_e:
            cache_e[key] = epochs_field(c, n, [r.start_cell])
            cache_j[key] = energy_field(c, n, r.start_cell)
        ep.append(cache_e[key])
        en.append(cache_j[key])
        unit.append(typical_cell_J(problem, r.profile))
    return Fields(ep, en, unit)


def typical_cell_J(problem: Problem, profile: str) -> float:
    """Energy of one typical exploring step: median entry move + exploring + the base energy of a quickest move."""
    c = problem.costs[profile]
    entry = entry_energy(c, problem.grid.n_cells)
    ok = problem.grid.explorable & np.isfinite(entry)
    move = float(np.median(entry[ok])) if ok.any() else 0.0
    return move + float(np.median(c.explore_J[problem.grid.explorable])) + c.base_epoch_J * c.quickest_steps


def capacities(problem: Problem, T: int, fields: Fields, tight: bool = False) -> np.ndarray:
    """Cells each robot can explore in a mission of ``T`` epochs (time and battery)."""
    caps = []
    for i, r in enumerate(problem.robots):
        c = problem.costs[r.profile]
        reach = fields.epochs_from[i][problem.grid.explorable]
        first = float(np.min(reach[np.isfinite(reach)], initial=1.0)) if not problem.start_explored else 1.0
        q = c.quickest_steps
        by_time = max(0.0, (T - max(first, 1.0)) / q + 1.0)
        per_cell = fields.unit_J[i] - c.base_epoch_J * q  # base is paid anyway: T * base below
        spare = r.battery_J - r.reserve_J - T * c.base_epoch_J
        back = return_energy(problem, r)
        if back is not None:
            spare -= float(np.median(back[np.isfinite(back)]))
        by_batt = max(0.0, spare / per_cell) if per_cell > 0 else math.inf
        caps.append(min(by_time, by_batt))
    return np.array(caps)


def target_cells(problem: Problem, fields: Fields, slack: float) -> np.ndarray:
    """Bool mask of the cells chosen to be explored (the cheapest ``required * (1 + slack)``)."""
    grid = problem.grid
    price = np.full(grid.n_cells, np.inf)
    for i, r in enumerate(problem.robots):
        c = problem.costs[r.profile]
        unit = fields.unit_J[i]
        p = (fields.energy_from[i] + c.explore_J) / unit
        price = np.minimum(price, p)
    price[~grid.explorable] = np.inf
    n_ok = int(np.isfinite(price).sum())
    want = min(n_ok, int(math.ceil(problem.required_cells * (1.0 + slack))) + len(problem.robots))
    order = np.argsort(price, kind="stable")
    mask = np.zeros(grid.n_cells, dtype=bool)
    mask[order[:want]] = True
    return mask


def partition(
    problem: Problem,
    fields: Fields,
    target: np.ndarray,
    weights: np.ndarray,
    rotation: float = 0.0,
) -> np.ndarray:
    """Owner (robot index) of every target cell, -1 elsewhere."""
    grid = problem.grid
    k = len(problem.robots)
    owner = np.full(grid.n_cells, -1, dtype=np.int64)
    cells = np.flatnonzero(target)
    if cells.size == 0 or k == 0:
        return owner
    w = np.maximum(np.asarray(weights, dtype=float), 1e-9)
    if not np.isfinite(w).all():
        w = np.where(np.isfinite(w), w, w[np.isfinite(w)].max(initial=1.0) * 10)
    # groups of robots sharing a start cell
    starts = sorted({r.start_cell for r in problem.robots})
    members = {s: [i for i, r in enumerate(problem.robots) if r.start_cell == s] for s in starts}
    g_w = np.array([w[members[s]].sum() for s in starts])
    if len(starts) == 1:
        group_of = np.zeros(cells.size, dtype=np.int64)
    else:
        dist = np.stack([np.min([fields.epochs_from[i][cells] for i in members[s]], axis=0) for s in starts])
        dist = np.where(np.isfinite(dist), dist, 1e9) + 1.0
        share = g_w / g_w.sum() * cells.size
        m = np.ones(len(starts))
        for _ in range(60):  # DARP-style multiplicative weight tuning
            group_of = np.argmin(dist * m[:, None], axis=0)
            got = np.bincount(group_of, minlength=len(starts))
            if np.all(np.abs(got - share) <= max(1.0, 0.01 * cells.size / len(starts))):
                break
            m *= (np.maximum(got, 1) / np.maximum(share, 1)) ** 0.3
    centres = grid.centres_xy()
    for gi, s in enumerate(starts):
        mine = cells[group_of == gi]
        robots = members[s]
        if len(robots) == 1:
            owner[mine] = robots[0]
            continue
        if mine.size == 0:
            continue
        d = centres[mine] - centres[s]
        ang = np.arctan2(d[:, 1], d[:, 0])
        ang = _unwrap(ang) + rotation
        rad = np.hypot(d[:, 0], d[:, 1])
        order = np.lexsort((rad, ang))
        rw = w[robots]
        cuts = np.round(np.cumsum(rw) / rw.sum() * mine.size).astype(int)
        lo = 0
        for ri, hi in zip(robots, cuts):
            owner[mine[order[lo:hi]]] = ri
            lo = hi
    return owner


def _unwrap(ang: np.ndarray) -> np.ndarray:
    """Shift angles so the widest empty angular gap is the cut (sectors never wrap)."""
    a = np.sort(np.mod(ang, 2 * np.pi))
    if a.size < 2:
        return np.mod(ang, 2 * np.pi)
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * np.pi]]))
    j = int(np.argmax(gaps))
    cut = a[(j + 1) % a.size]
    return np.mod(ang - cut, 2 * np.pi)
