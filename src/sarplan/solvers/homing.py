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
    depot: np.ndarray  # (n_cells,) the depot it leads to (-1 where cut off)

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
    dist, pred, source = dijkstra(reverse, directed=True, indices=list(depots), min_only=True, return_predecessors=True)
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
    depot = np.where(source >= 0, source, -1).astype(np.int64)  # scipy marks a cell no depot reaches -9999
    table = HomeTable(steps, motion, explore, nxt, float(costs.base_epoch_J), depot)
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


def home_legs(costs: ArcCosts, table: HomeTable, here: int) -> list[tuple[int, int, int]]:
    """The way back from ``here`` as raw legs (src, dst, steps) to the depot (empty at a depot)."""
    legs = []
    for nxt in table.path(here):
        legs.append((here, nxt, int(costs.epochs[costs.index[(here, nxt)]])))
        here = nxt
    return legs


class Bays:
    """Swap bays booked at each depot (``Problem.bays``; unlimited elsewhere): a swap starts when
    fewer than the depot's capacity of booked swaps overlap it; until then the robot waits."""

    def __init__(self, problem: Problem):
        self.capacity = dict(problem.bays)
        self.booked: dict[int, list[tuple[int, int]]] = {}

    def first_free(self, depot: int, at: int, steps: int) -> int:
        """First step >= ``at`` from which a bay of ``depot`` is free for ``steps`` steps."""
        cap = self.capacity.get(depot)
        booked = self.booked.get(depot, [])
        if cap is None:
            return at
        for start in sorted({at} | {e for _, e in booked if e > at}):
            if busiest(booked, start, start + steps) < cap:
                return start
        return at  # unreachable: after the last booking every bay is free

    def book(self, depot: int, start: int, steps: int) -> None:
        if depot in self.capacity:
            self.booked.setdefault(depot, []).append((start, start + steps))


def busiest(spans, start: int, end: int) -> int:
    """Most of ``spans`` ([s, e) steps) under way at one instant of [start, end)."""
    points = [start] + [s for s, _ in spans if start < s < end]
    return max((sum(1 for s, e in spans if s <= p < e) for p in points), default=0)


def bays_ok(problem: Problem, routes) -> bool:
    """True when no depot has more swaps under way at one instant than its bays (``Problem.bays``)."""
    swaps: dict[int, list[tuple[int, int]]] = {}
    for route in routes:
        for leg in route.legs:
            if leg.swap and leg.src in problem.bays:
                swaps.setdefault(leg.src, []).append((leg.start_epoch, leg.start_epoch + leg.epochs))
    return all(busiest(spans, s, e) <= problem.bays[d] for d, spans in swaps.items() for s, e in spans)


class WayHome:
    """One robot's way back in a return plan: can it still get home, and a swap sortie (docs/return.md)."""

    def __init__(self, problem: Problem, robot, horizon: int, bays: Bays | None = None):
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
        self.bays = bays if bays is not None else Bays(problem)
        self.queue = self.swap is not None and bool(problem.bays)  # a sortie may wait for a bay
        self.depot = self.table.depot.tolist()

    def can(self, cell: int, at: int, battery_J: float) -> tuple[bool, bool]:
        """(time, battery): from ``cell`` at step ``at`` with ``battery_J``, a depot is reached by the
        horizon, and with the reserve kept (with limited bays, also through the wait for one)."""
        back = self.steps[cell]
        if not back < math.inf or at + back > self.horizon:
            return False, False
        keep = self.reserve + self.cost[cell] + (self.base * (self.horizon - at - back) if self.idle_to_end else 0.0)
        return True, battery_J >= keep and battery_J >= keep + self.wait_J(cell, at)  # the wait is never negative

    def wait_J(self, cell: int, at: int) -> float:
        """Base energy of the wait for a free bay of a sortie from ``cell`` at step ``at`` (0 with no limit)."""
        if not self.queue or not self.steps[cell] < math.inf:
            return 0.0
        arrive = at + int(self.steps[cell])
        return self.base * (self.bays.first_free(self.depot[cell], arrive, self.swap) - arrive)

    def sortie(self, here: int, t: int, wanted: bool, battery_J: float):
        """Legs home, a wait for a free bay, a swap and the charge after it, when a swap is allowed,
        work is left, the battery pays the wait (powered, at the depot) and there is time to come
        back out (None otherwise). The bay is booked."""
        if self.swap is None or not wanted or not self.steps[here] < math.inf:
            return None
        legs = home_legs(self.costs, self.table, here)
        depot = self.depot[here]
        arrive = t + int(self.steps[here])
        start = self.bays.first_free(depot, arrive, self.swap)
        wait = start - arrive
        if wait and battery_J - self.cost[here] - wait * self.base < self.reserve - 1e-9:
            return None
        steps = start + self.swap - t
        if t + steps + 2 * self.quickest > self.horizon or self.full <= self.reserve:
            return None
        self.bays.book(depot, start, self.swap)
        legs += [(depot, depot, wait)] if wait else []
        legs.append(SwapLeg(depot, self.swap))
        return Sortie(legs, depot, steps, self.full)


class Sortie(NamedTuple):
    """A swap trip: the legs home (and any wait for a bay) and the swap, the depot, their steps,
    the charge after the swap."""

    legs: list
    depot: int
    steps: int
    battery_J: float


def fleet_ways(problem: Problem, horizon: int) -> list[WayHome]:
    """Every robot's ``WayHome``, sharing the depots' swap bays."""
    bays = Bays(problem)
    return [WayHome(problem, r, horizon, bays) for r in problem.robots]


def with_sorties(problem: Problem, raw: list[list[tuple[int, int, int]]], horizon: int, route_to) -> list[list]:
    """Routes (raw legs, e.g. a DARP + STC walk) that turn for home where a depot stops being
    reachable with the reserve: with swaps they fly home, wait for a bay, swap, and resume the walk
    at the cell they left (``route_to(robot, a, b)``: raw legs of its quickest route); without, or when no
    sortie fits, they are cut there (``assemble_plan`` takes them home). Each leg is paid as if it
    entered a fresh cell, the base energy move by move (docs/return.md)."""
    ways = fleet_ways(problem, horizon)
    return [_sorties_of(problem, robot, list(legs), way, route_to) for robot, legs, way in zip(problem.robots, raw, ways)]


def _sorties_of(problem: Problem, robot, legs: list, way: WayHome, route_to) -> list:
    """One robot's legs followed while its way home holds, with a sortie (or the cut) where it fails."""
    costs = problem.costs[robot.profile]
    out, t, battery, i = [], 0, robot.battery_J, 0
    while i < len(legs):
        src, dst, ep = legs[i]
        cost = float(costs.energy_J[costs.index[(src, dst)]] + costs.explore_J[dst]) + ep * costs.base_epoch_J
        ok_t, ok_b = way.can(dst, t + ep, battery - cost)
        if ok_t and ok_b:
            out.append(legs[i])
            t, battery, i = t + ep, battery - cost, i + 1
            continue
        if not out or isinstance(out[-1], SwapLeg):  # not before its first leg, nor again right after a swap
            break
        depot = way.depot[src]
        back = route_to(robot, depot, src) if depot >= 0 and depot != src else []
        trip = way.sortie(src, t, ok_t, battery) if back or depot == src else None
        if trip is None:
            break
        out += trip.legs
        t, battery = t + trip.steps, trip.battery_J
        legs[i:i] = back  # back out to where it turned, then on with its walk
    return out
