"""The way back to a depot from every cell, per cost table (return plans, docs/return.md).

``home_table(costs, n_cells, depots)`` follows, from every cell, the quickest route to the
nearest depot (ties broken by the least battery: motion plus base energy) and records its
steps, its motion energy, the exploring energy of every cell on it (what the robot would
pay at most if it entered them unexplored before the mission ends) and the next cell. The
planners only extend a route with a cell from which this way back still fits in time and
battery, and follow it home; the validator reads the same table for the point of no return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sarplan.solvers.timeline import SwapLeg
from sarplan.types import ArcCosts, Problem, RobotSpec

STEP_WEIGHT_J = 1e7  # a step outweighs any battery difference: quickest first, then least battery


@dataclass(frozen=True)
class HomeTable:
    """Per cell: the way back to the nearest depot (inf / -1 where no depot can be reached)."""

    steps: np.ndarray  # (n_cells,) planning steps of the way back
    motion_J: np.ndarray  # (n_cells,) motion energy along it
    explore_J: np.ndarray  # (n_cells,) exploring energy of the cells it enters (upper bound of what it pays)
    next_cell: np.ndarray  # (n_cells,) next cell on the way back (-1 at a depot or where cut off)
    base_epoch_J: float

    def cost_J(self) -> np.ndarray:
        """Battery the way back may take from each cell: motion, exploring on the way and base energy."""
        return self.motion_J + self.explore_J + self.steps * self.base_epoch_J

    def path(self, cell: int) -> list[int]:
        """Cells after ``cell`` on its way back, the depot last (empty at a depot or where cut off)."""
        out = []
        while self.next_cell[cell] >= 0:
            cell = int(self.next_cell[cell])
            out.append(cell)
        return out


_CACHE: dict[tuple[int, tuple[int, ...]], tuple[ArcCosts, HomeTable]] = {}


def home_table(costs: ArcCosts, n_cells: int, depots: tuple[int, ...]) -> HomeTable:
    """The way back from every cell to the nearest of ``depots`` on one cost table (cached)."""
    key = (id(costs), tuple(depots))
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is costs:
        return hit[1]
    moving = costs.src != costs.dst
    src, dst = costs.src[moving], costs.dst[moving]
    ep = costs.epochs[moving].astype(float)
    en = costs.energy_J[moving].astype(float)
    weight = ep * STEP_WEIGHT_J + en + ep * costs.base_epoch_J + 1e-9
    reverse = csr_matrix((weight, (dst, src)), shape=(n_cells, n_cells))
    dist, pred, _ = dijkstra(reverse, directed=True, indices=list(depots), min_only=True, return_predecessors=True)
    steps = np.full(n_cells, np.inf)
    motion = np.full(n_cells, np.inf)
    explore = np.full(n_cells, np.inf)
    nxt = np.full(n_cells, -1, dtype=np.int64)
    index = costs.index
    for cell in np.argsort(dist, kind="stable").tolist():
        if not np.isfinite(dist[cell]):
            break
        p = int(pred[cell])
        if p < 0:  # a depot
            steps[cell] = motion[cell] = explore[cell] = 0.0
            continue
        a = index[(cell, p)]
        nxt[cell] = p
        steps[cell] = steps[p] + int(costs.epochs[a])
        motion[cell] = motion[p] + float(costs.energy_J[a])
        explore[cell] = explore[p] + float(costs.explore_J[p])
    table = HomeTable(steps, motion, explore, nxt, float(costs.base_epoch_J))
    if len(_CACHE) > 32:
        _CACHE.clear()
    _CACHE[key] = (costs, table)
    return table


def robot_home(problem: Problem, robot: RobotSpec) -> HomeTable:
    """The way back for one robot of a return problem (its cost table, the problem's depots)."""
    return home_table(problem.costs[robot.profile], problem.grid.n_cells, problem.depots)


def latest_departure(table: HomeTable, cell: int, step: int, battery_J: float, reserve_J: float,
                     deadline: int) -> int:
    """Last step a robot in ``cell`` at ``step`` with ``battery_J`` can leave and still reach a depot
    by ``deadline`` with its reserve, on the way back with its sensors off (waiting there pays the
    base energy); below ``step``: it cannot. (The planners budget the exploring on the way too.)"""
    if not np.isfinite(table.steps[cell]):
        return -1
    by_time = deadline - int(table.steps[cell])
    slack = battery_J - reserve_J - float(table.motion_J[cell] + table.steps[cell] * table.base_epoch_J)
    if table.base_epoch_J <= 0:
        by_battery = by_time if slack >= -1e-6 else -1
    else:
        by_battery = step + int(np.floor(slack / table.base_epoch_J + 1e-9)) if slack >= -1e-6 else -1
    return int(min(by_time, by_battery))


class WayHome:
    """One robot's way back in a return plan: can it still get home, and a swap sortie (docs/return.md)."""

    def __init__(self, problem: Problem, robot, horizon: int):
        self.table = robot_home(problem, robot)
        self.steps = self.table.steps.tolist()
        self.cost = self.table.cost_J().tolist()
        self.reserve = robot.reserve_J
        self.base = self.table.base_epoch_J
        self.idle_to_end = not problem.power_down  # it waits powered at the depot until the horizon
        self.horizon = horizon
        self.swap = problem.swap_steps
        self.full = problem.full_J.get(robot.profile, 0.0)
        self.costs = problem.costs[robot.profile]
        self.quickest = self.costs.quickest_steps

    def can(self, cell: int, at: int, battery_J: float) -> tuple[bool, bool]:
        """(time, battery): from ``cell`` at step ``at`` with ``battery_J``, a depot is reached by the
        horizon, and with the reserve kept."""
        back = self.steps[cell]
        if not back < math.inf or at + back > self.horizon:
            return False, False
        keep = self.reserve + self.cost[cell] + (self.base * (self.horizon - at - back) if self.idle_to_end else 0.0)
        return True, battery_J >= keep

    def sortie(self, here: int, t: int, wanted: bool):
        """Legs home, a swap and the charge after it, when a swap is allowed, work is left and
        there is time to come back out (None otherwise)."""
        if self.swap is None or not wanted:
            return None
        path = self.table.path(here)
        steps = int(self.steps[here]) + self.swap
        if t + steps + 2 * self.quickest > self.horizon or self.full <= self.reserve:
            return None
        legs, at = [], here
        for nxt in path:
            legs.append((at, nxt, int(self.costs.epochs[self.costs.index[(at, nxt)]])))
            at = nxt
        legs.append(SwapLeg(at, self.swap))
        return Sortie(legs, at, steps, self.full)


class Sortie(NamedTuple):
    """A swap trip: the legs home and the swap, the depot, their steps, the charge after the swap."""

    legs: list
    depot: int
    steps: int
    battery_J: float
