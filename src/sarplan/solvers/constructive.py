"""A fast constructive planner: multi-start greedy covering walks.

Each robot, whenever it is free, steps to an unexplored neighbour if it has one, picking
the quickest move and, among those, the cell with the fewest unexplored neighbours left
(Warnsdorff's rule, which keeps walks from leaving holes behind); otherwise it heads
along the quickest path to the nearest unexplored cell nobody has claimed. A move is
only taken if the battery can pay it, its base energy and an estimate of the base energy
of the rest of the mission while staying above the reserve (and the return energy, when
the mission asks; in a return plan, the way back to a depot by the horizon, and with swaps a
robot short of battery flies home, swaps and comes back out: docs/return.md). Randomised
tie-breaking and robot orders give many different walks; a cell's value is what its arrival
explores (itself and the cells of areas explored from their edge it senses, docs/zones.md),
and among equally quick moves the one exploring more is taken; the best (earliest ERR, then least energy) is kept. Its plans are incumbents and warm
starts for the exact solvers.
"""

from __future__ import annotations

import heapq
import math
import random
import time


from sarplan.problem import arrival_explores, return_energy
from sarplan.solvers.homing import fleet_ways
from sarplan.solvers.timeline import RawLeg, assemble_plan, battery_ok, explored_at_start, leading_wait, plan_energy
from sarplan.types import Plan, Problem, SolveInfo, Status


class _Graph:
    """Adjacency lists of one cost table, for fast pure-Python walks."""

    def __init__(self, costs, n_cells: int):
        self.out: list[list[tuple[int, int, float]]] = [[] for _ in range(n_cells)]
        for s, d, e, en in zip(costs.src.tolist(), costs.dst.tolist(), costs.epochs.tolist(), costs.energy_J.tolist()):
            self.out[s].append((d, e, en))
        self.nbrs = [[d for d, _, _ in arcs if d != s] for s, arcs in enumerate(self.out)]
        self.base = costs.base_epoch_J
        self.explore = costs.explore_J.tolist()
        self.quickest = costs.quickest_steps


def greedy_walks(problem: Problem, horizon: int, rng: random.Random, noise: float = 1.0,
                 sees: list[tuple[int, ...]] | None = None) -> list[list[RawLeg]]:
    """One randomised greedy run; returns each robot's raw legs (``sees``: ``sees_lists(problem)``)."""
    grid = problem.grid
    explorable = grid.explorable.tolist()
    graphs = {key: _Graph(c, grid.n_cells) for key, c in problem.costs.items()}
    explored = explored_at_start(problem)
    n_explored = sum(explored)
    claimed: set[int] = set()
    k = len(problem.robots)
    cell = [r.start_cell for r in problem.robots]
    free_at = [r.free_from for r in problem.robots]  # a busy robot departs when it is free
    battery = [r.battery_J - r.free_from * graphs[r.profile].base for r in problem.robots]
    legs: list[list[RawLeg]] = [leading_wait(r) for r in problem.robots]
    pending: list[list[int]] = [[] for _ in range(k)]  # cells explored on arrival
    paths: list[list[int]] = [[] for _ in range(k)]
    backs = [return_energy(problem, r) for r in problem.robots]

    sees = sees_lists(problem) if sees is None else sees

    def gain(c) -> list[int]:
        """The cells an arrival in ``c`` would explore that nobody explored or claimed."""
        own, edge = arrival_explores(problem.sight, explorable, explored, c)
        return [x for x in ([c] if own else []) + list(edge) if x not in claimed]

    def fresh(c) -> bool:
        """``gain(c)`` is not empty (the walks' hot test, on plain lists)."""
        if explorable[c] and not explored[c] and c not in claimed:
            return True
        return any(not explored[e] and e not in claimed for e in sees[c])

    for i, r in enumerate(problem.robots):  # a busy robot's leading wait explores an unexplored start
        if r.free_from > 0:
            pending[i] = gain(r.start_cell)
            claimed.update(pending[i])
            battery[i] -= sum(graphs[r.profile].explore[x] for x in pending[i])
    homes = fleet_ways(problem, horizon) if problem.returns else None
    need = problem.required_cells
    order = list(range(k))
    t = min(free_at, default=0)
    while t < horizon and n_explored < need:
        for i in range(k):  # arrivals
            if free_at[i] == t and pending[i]:
                for c in pending[i]:
                    claimed.discard(c)
                    if not explored[c]:
                        explored[c] = True
                        n_explored += 1
                pending[i] = []
        if n_explored >= need:
            break
        rng.shuffle(order)
        for i in order:
            if free_at[i] != t:
                continue
            g = graphs[problem.robots[i].profile]
            here = cell[i]
            # base energy still to pay: one quickest move per cell left to explore, shared by
            # the fleet, but never past the horizon (a mission that cannot end later cannot cost more)
            remaining_est = min(math.ceil((need - n_explored) / k) * g.quickest, horizon - t)
            reserve = problem.robots[i].reserve_J + g.base * remaining_est
            short = []  # a move refused for its battery (a return plan may swap and come back)

            def affordable(dst, ep, en, explore_J):
                cost = en + ep * g.base + explore_J
                if homes is not None:
                    ok_t, ok_b = homes[i].can(dst, t + ep, battery[i] - cost)
                    if ok_t and not ok_b:
                        short.append(dst)
                    return ok_t and ok_b
                keep = reserve + (backs[i][dst] if backs[i] is not None else 0.0)
                return battery[i] - cost >= keep

            best = None
            for dst, ep, en in g.out[here]:
                if not fresh(dst):
                    continue
                got = gain(dst)
                if affordable(dst, ep, en, sum(g.explore[x] for x in got)):
                    deg = sum(1 for n in g.nbrs[dst] if fresh(n))
                    key = (ep, -len(got), deg, en * (1.0 + noise * rng.random()))
                    if best is None or key < best[0]:
                        best = (key, dst, ep, en, got)
            got = None  # what the move taken explores, when already known
            if best is None:
                dst = _next_step(g, here, paths[i], fresh, rng, noise)
                if dst is not None:
                    ep, en = next((e, x) for d, e, x in g.out[here] if d == dst)
                    got = gain(dst)  # empty unless fresh(dst)
                    if not affordable(dst, ep, en, sum(g.explore[x] for x in got)):
                        dst, got = None, None
                        paths[i].clear()
                if dst is None and homes is not None:
                    trip = homes[i].sortie(here, t, bool(short) or fresh_left(g, here, fresh), battery[i])
                    if trip is None:  # done: the assembly takes it home
                        idle = idle_steps(free_at, i, t, horizon)
                        if short or not affordable(here, idle, 0.0, 0.0):
                            free_at[i] = horizon
                            continue
                        dst, ep, en = here, idle, 0.0
                    else:
                        legs[i].extend(trip.legs)
                        cell[i], free_at[i], battery[i] = trip.depot, t + trip.steps, trip.battery_J
                        paths[i].clear()
                        continue
                if dst is None:
                    dst, ep, en = here, idle_steps(free_at, i, t, horizon), 0.0
                move = (dst, ep, en)
            else:
                _, d, ep, en, got = best
                move = (d, ep, en)
                paths[i] = []
            dst, ep, en = move
            new = gain(dst) if got is None else got
            battery[i] -= en + ep * g.base + sum(g.explore[x] for x in new)
            if new:
                claimed.update(new)
                pending[i] = new
            legs[i].append((here, dst, ep))
            cell[i] = dst
            free_at[i] = t + ep
        t = min(free_at)  # the next arrival: nothing happens in between
    return legs


def sees_lists(problem: Problem) -> list[tuple[int, ...]]:
    """Per cell, the edge cells it senses (``Problem.sight``) as plain tuples; empty for plain
    cells. Built once per sensing relation and kept with it (every randomised run asks)."""
    n = problem.grid.n_cells
    if problem.sight is None:
        return [()] * n
    cache = problem.sight.__dict__.setdefault("_lists", {})
    if n not in cache:
        cache[n] = [tuple(problem.sight.of(c).tolist()) for c in range(n)]
    return cache[n]


def fresh_left(g: _Graph, here: int, fresh) -> bool:
    """True when a fresh cell is next to ``here`` (the robot stopped for want of battery, not of work)."""
    return any(fresh(d) for d in g.nbrs[here])


def idle_steps(free_at: list[int], i: int, t: int, horizon: int) -> int:
    """How long robot ``i``, with nothing to do at ``t``, waits: until another robot's next
    arrival (nothing changes before it), one step if another still moves at ``t``."""
    later = [f for j, f in enumerate(free_at) if j != i and f >= t]
    if not later or min(later) == t:
        return 1 if later else max(1, horizon - t)
    return min(later) - t


def _next_step(g: _Graph, here: int, path: list[int], fresh, rng: random.Random, noise: float) -> int | None:
    """First cell on the quickest path towards the nearest fresh cell (path is cached)."""
    if path and fresh(path[-1]) and any(d == path[0] for d, _, _ in g.out[here]):
        return path.pop(0)
    path.clear()
    dist = {here: 0}
    prev = {}
    heap = [(0, 0.0, here)]
    target = None
    while heap:
        d, _, u = heapq.heappop(heap)
        if d > dist.get(u, math.inf):
            continue
        if u != here and fresh(u):
            target = u
            break
        for v, ep, _ in g.out[u]:
            nd = d + ep
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                prev[v] = u
                heapq.heappush(heap, (nd, noise * rng.random(), v))
    if target is None:
        return None
    node = target
    while node != here:
        path.append(node)
        node = prev[node]
    path.reverse()
    return path.pop(0)


def constructive_plan(
    problem: Problem,
    horizon: int,
    time_budget_s: float = 0.2,
    max_runs: int = 200,
    stop_at: int | None = None,
    seed: int = 0,
) -> Plan | None:
    """Best plan of many randomised greedy runs (earliest ERR, then least energy); None if none is valid."""
    rng = random.Random(seed)
    best: Plan | None = None
    best_key = None
    sees = sees_lists(problem)
    t0 = time.perf_counter()
    runs = 0
    hits = 0
    while runs < max_runs and (runs < 4 or time.perf_counter() - t0 < time_budget_s):
        noise = 0.0 if runs == 0 else 1.0
        raw = greedy_walks(problem, horizon, rng, noise, sees)
        runs += 1
        info = SolveInfo(Status.FEASIBLE, "constructive", None, 0.0)
        plan = assemble_plan(problem, raw, info)
        if not plan.meets_err or not battery_ok(problem, plan):
            continue
        key = (plan.mission_epochs, plan_energy(plan))
        if best_key is None or key < best_key:
            best, best_key = plan, key
        if stop_at is not None and plan.mission_epochs <= stop_at:
            hits += 1
            if hits >= 8:  # enough runs at the bound to pick a low-energy one
                break
    return best


def legs_of(plan: Plan) -> list[list[RawLeg]]:
    """The raw legs of a plan's routes (for warm starts and re-assembly); a wait of several
    steps becomes that many one-step waits (the MILP's wait arcs take one step)."""
    out = []
    for r in plan.routes:
        legs = []
        for leg in r.legs:
            legs.extend([(leg.src, leg.dst, 1)] * leg.epochs if leg.src == leg.dst else [(leg.src, leg.dst, leg.epochs)])
        out.append(legs)
    return out


__all__ = ["constructive_plan", "greedy_walks", "legs_of"]
