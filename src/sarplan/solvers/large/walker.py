"""Region-guided, battery-budgeted covering walks, simulated epoch by epoch for the whole fleet.

Every robot owns a region (see ``partition``). Whenever it is free it

1. steps to a fresh (unexplored, unclaimed) cell of its own region next to it, quickest
   move first, then Warnsdorff's rule (fewest fresh own neighbours left, so the walk
   sweeps its region without leaving holes), then least energy;
2. outside its region, follows the static epochs-to-region field, preferring fresh cells
   on equally short routes (it explores on the way in);
3. inside its region with no fresh own neighbour (a hole was left), takes the quickest
   route to the nearest fresh own cell (Dijkstra, ties broken by fewest explored cells
   crossed, then energy);
4. once its region is done, helps: any fresh neighbour, else the nearest fresh target cell.

Battery is a hard budget: at planning length ``T`` the robot's spare energy is
``B - reserve - T * base`` (base energy of every epoch is set aside up front), and each
move spends its motion energy plus, if it enters a fresh cell, the exploring energy; a
move is taken only if the spare stays >= the return energy of its destination (when
asked; in a return plan the way back to the nearest depot, ``solvers.homing``, which must
also end by the horizon; ``assemble_plan`` then adds that way back). So every route is
battery-feasible for any mission of at most ``T`` epochs. With battery swaps (docs/return.md)
the base energy is paid move by move instead, and a robot refused a move for its battery flies
home, swaps and comes back out with a full battery.
Entering a fresh cell always explores it (the rule ``assemble_plan`` and the validator
apply), so the walker never enters one it cannot pay for; and a robot never arrives in a
cell another robot has claimed before that robot gets there (it would steal the
exploring energy the other budgeted).
"""

from __future__ import annotations

import heapq
import math
import random
import time

import numpy as np

from sarplan.problem import return_energy
from sarplan.solvers.homing import fleet_ways, robot_home
from sarplan.solvers.constructive import idle_steps
from sarplan.solvers.large.graph import Adjacency, epochs_field
from sarplan.solvers.timeline import RawLeg, explored_at_start, leading_wait
from sarplan.types import Problem

INF = math.inf
REGION_REACH = 64  # quickest moves the field into a robot's region is first searched out to (see _region_fields)
DESCENT_BUCKET = 0.1  # with ``descent``: reduced times this share of the quickest move apart count as equal
STRAIGHT_SLACK = 1.2  # moves up to this times the quickest count as straight (diagonals take sqrt(2) times)


def walk(
    problem: Problem,
    adj: dict[str, Adjacency],
    owner: np.ndarray,
    T_plan: int,
    horizon: int,
    rng: random.Random,
    noise: float = 0.5,
    deadline: float = INF,
    robot_order: str = "shuffle",
    shared: bool = False,
    diag_w: float = 1.0,
    stats: dict | None = None,
    descent: float = 0.0,
) -> list[list[RawLeg]] | None:
    """Simulate the fleet's walks; each robot's raw legs, or None if the deadline passed.

    ``descent`` (on sloped ground): the fresh neighbour is chosen by its reduced travel time
    ``t + lambda (h(here) - h(next))``, lambda this multiple of the median half climbing
    penalty (``bounds.climb_terms``), times within DESCENT_BUCKET of the quickest move taken
    as equal (Warnsdorff's rule breaks the tie): a descent is charged the climb it makes
    necessary later. 0 (or flat ground): the travel time itself.

    ``stats`` (if given) receives ``explored`` (cells explored when the walks stopped),
    ``epochs`` (when they stopped) and ``battery_stuck`` (robots that at some point could
    not pay for the fresh cell they were heading to).
    """
    grid = problem.grid
    n = grid.n_cells
    k = len(problem.robots)
    explorable = grid.explorable.tolist()
    own = owner.tolist()
    is_target = (owner >= 0).tolist()
    explored = explored_at_start(problem)
    claim_at = [-1] * n  # arrival epoch of the robot that claimed a fresh cell, -1 if none
    n_explored = sum(explored)
    if shared:  # one region for the whole fleet: plain battery-budgeted Warnsdorff walks
        own = [0 if x else -1 for x in is_target]
        reg = [0] * k
    else:
        reg = list(range(k))
    left_r = [0] * k  # fresh cells left in each region
    for c in np.flatnonzero(owner >= 0).tolist():
        if not explored[c]:
            left_r[own[c]] += 1
    to_region = _region_fields(problem, np.asarray(own), reg, horizon)
    graphs = [adj[r.profile] for r in problem.robots]
    # with swaps a battery pays only its own sortie's base energy: paid move by move, not set aside for T
    per_move = problem.returns and problem.swap_steps is not None
    spare = [r.battery_J - r.reserve_J - (r.free_from if per_move else T_plan) * graphs[i].base
             for i, r in enumerate(problem.robots)]
    backs = []
    for r in problem.robots:
        b = return_energy(problem, r)
        backs.append(b.tolist() if b is not None else None)
    # return plans: steps of each robot's way back to a depot, which must end by the horizon
    homes = [robot_home(problem, r).steps.tolist() for r in problem.robots] if problem.returns else None
    # with battery swaps, a robot short of battery flies home, swaps and comes back out
    ways = fleet_ways(problem, horizon) if homes and problem.swap_steps else None
    cell = [r.start_cell for r in problem.robots]
    free_at = [r.free_from for r in problem.robots]  # a busy robot departs when it is free
    pending = [-1] * k
    legs: list[list[RawLeg]] = [leading_wait(r) for r in problem.robots]
    paths: list[list[int]] = [[] for _ in range(k)]
    entered = [False] * k
    need = problem.required_cells
    rand = rng.random
    height, lower = _heights(problem, descent)
    per_bucket = 1.0 / max(1.0, DESCENT_BUCKET * min(g.quick for g in adj.values()))

    def fresh(c: int) -> bool:
        return explorable[c] and not explored[c] and claim_at[c] < 0

    stuck = [False] * k
    nowhere: list[tuple[int, bool] | None] = [None] * k  # (cell, own region left) where a route search found no goal
    t = rounds = 0
    while t < horizon and n_explored < need:
        rounds += 1
        if (rounds & 31) == 0 and time.perf_counter() > deadline:
            return None
        for i in range(k):
            if free_at[i] == t and pending[i] >= 0:
                c = pending[i]
                if not explored[c]:
                    explored[c] = True
                    n_explored += 1
                claim_at[c] = -1
                pending[i] = -1
        if n_explored >= need:
            break
        order = [i for i in range(k) if free_at[i] == t]  # the robots free now, in a random order if asked
        if robot_order == "shuffle" and len(order) > 1:
            rng.shuffle(order)
        for i in order:
            g = graphs[i]
            ri = reg[i]
            here = cell[i]
            back = backs[i]
            sp = spare[i]
            ex = g.explore
            out = g.out
            straight = g.quick * STRAIGHT_SLACK  # a neighbour this quick is a straight move, not a diagonal
            hh = height[here] if lower else 0.0

            home = homes[i] if homes is not None else None
            queue = ways[i].wait_J if ways is not None and ways[i].queue else None  # limited swap bays
            refused = []  # moves refused for their battery (a swap sortie may help)

            def ok(d: int, ep: int, en: float, new: bool) -> bool:
                if not new and claim_at[d] >= 0 and claim_at[d] >= t + ep:
                    return False  # would arrive first in a cell someone else budgeted to explore
                if home is not None and not t + ep + home[d] <= horizon:
                    return False  # could not be back at a depot by the horizon
                cost = en + (ex[d] if new else 0.0) + (ep * g.base if per_move else 0.0)
                keep = back[d] if back is not None else 0.0
                left = sp - cost
                if left >= keep - 1e-9 and (not queue or left >= keep + queue(d, t + ep) - 1e-9):
                    return True  # the wait for a bay (never negative) is priced only when the rest fits
                refused.append(d)
                return False

            move = None
            if to_region[i][here] == 0:
                entered[i] = True
            outside = left_r[ri] > 0 and not entered[i]
            if outside:
                # 2. head into the region along the static field, exploring on the way when possible
                best = None
                tr = to_region[i]
                for d, ep, en in out[here]:
                    if d == here:
                        continue
                    f = fresh(d)
                    if not ok(d, ep, en, f):
                        continue
                    key = (ep + tr[d], 0 if f else 1, en)
                    if best is None or key < best[0]:
                        best = (key, d, ep, en)
                if best is not None and best[0][0] < tr[here] + 1e-9:
                    move = best[1:]
                    paths[i] = []
            if move is None and not outside:
                # 1. / 4. fresh neighbour: own region first (or any target cell once the region is done)
                best = None
                for d, ep, en in out[here]:
                    if not fresh(d):
                        continue
                    o = own[d]
                    if left_r[ri] > 0 and o != ri:
                        continue
                    if not ok(d, ep, en, True):
                        continue
                    deg = 0.0
                    for d2, e2, _ in out[d]:
                        if d2 != d and d2 != here and (own[d2] == o if o >= 0 else is_target[d2]) and fresh(d2):
                            deg += 1.0 if e2 <= straight else diag_w
                    tk = int((ep + lower * (hh - height[d])) * per_bucket) if lower else ep
                    key = (tk, 0 if o >= 0 else 1, deg + noise * rand(), en)
                    if best is None or key < best[0]:
                        best = (key, d, ep, en)
                if best is not None:
                    move = best[1:]
                    paths[i] = []
            if move is None:
                # 3. / 4. quickest route to the nearest fresh own cell (or any fresh target cell)
                if left_r[ri] > 0:
                    goal = lambda c, ri=ri: own[c] == ri and fresh(c)  # noqa: E731
                else:
                    goal = lambda c: is_target[c] and fresh(c)  # noqa: E731
                p = paths[i]
                if (not p or not goal(p[-1])) and nowhere[i] != (here, left_r[ri] > 0):
                    p = _route(out, here, goal, fresh)
                    if p is None and left_r[ri] == 0:
                        p = _route(out, here, fresh, fresh)
                    if p is None:  # fresh cells only get fewer: from here there never will be one
                        nowhere[i] = (here, left_r[ri] > 0)
                    paths[i] = p = p or []
                if p:
                    d = p[0]
                    ep, en = next((e, x) for dd, e, x in out[here] if dd == d)
                    f = fresh(d)
                    if ok(d, ep, en, f):
                        p.pop(0)
                        move = (d, ep, en)
                    else:
                        paths[i] = []
                        stuck[i] = True
            if move is None and ways is not None and refused:
                trip = ways[i].sortie(here, t, True, sp + problem.robots[i].reserve_J)
                if trip is not None:  # home, swap, and out again with a full battery
                    legs[i].extend(trip.legs)
                    cell[i], free_at[i], paths[i] = trip.depot, t + trip.steps, []
                    spare[i] = trip.battery_J - problem.robots[i].reserve_J
                    if not per_move:
                        spare[i] -= max(0, T_plan - free_at[i]) * g.base
                    continue
            if move is None:
                move = (here, 1 if fresh(here) else idle_steps(free_at, i, t, horizon), 0.0)
                if fresh(here) and not ok(here, 1, 0.0, True):
                    # cannot even pay to explore where it stands: any affordable explored neighbour
                    for d, ep, en in out[here]:
                        if d != here and not fresh(d) and ok(d, ep, en, False):
                            move = (d, ep, en)
                            break
            d, ep, en = move
            new = fresh(d)
            spare[i] = sp - en - (ex[d] if new else 0.0) - (ep * g.base if per_move else 0.0)
            if new:
                claim_at[d] = t + ep
                pending[i] = d
                o = own[d]
                if o >= 0:
                    left_r[o] -= 1
            legs[i].append((here, d, ep))
            cell[i] = d
            free_at[i] = t + ep
        t = min(free_at)  # the next arrival: nothing happens in between
    if stats is not None:
        stats.update(explored=n_explored, epochs=t, battery_stuck=sum(stuck))
    return legs


def _heights(problem: Problem, descent: float) -> tuple[list[float], float]:
    """(elevation of every cell, lambda in steps per metre) for ``walk``'s ``descent``; lambda 0
    when ``descent`` is 0 or the ground is flat."""
    from sarplan.solvers.bounds import climb_terms

    if descent <= 0:
        return [], 0.0
    costs = problem.costs[problem.robots[0].profile]
    if "_walk_heights" not in costs.__dict__:  # the heights as a list once per cost table (every walk asks)
        h, lam = climb_terms(problem, costs)
        costs.__dict__["_walk_heights"] = (h.tolist(), lam)
    height, lam = costs.__dict__["_walk_heights"]
    return (height, descent * lam) if lam > 0 else ([], 0.0)


def _region_fields(problem: Problem, own: np.ndarray, reg: list[int], horizon: int) -> list[list[float]]:
    """Per robot, fewest steps from each cell into its region, as far as the walk reads it.

    A robot reads the field only until it first enters its region, from its start or (with
    swaps) a depot, moving down the field (or, when a field move is refused, along a route
    towards its region); so the field is searched out to twice the farthest of those cells
    (from REGION_REACH quickest moves, doubled until then; exact there, inf beyond), at a
    fraction of the cost of the whole grid. Robots of one profile sharing a region (the
    shared mode: one region for the fleet) share one field."""
    n = problem.grid.n_cells
    depots = list(problem.depots) if problem.swap_steps is not None else []
    groups: dict[tuple[str, int], list[int]] = {}
    for i, r in enumerate(problem.robots):
        groups.setdefault((r.profile, reg[i]), []).append(i)
    fields: list[list[float]] = [[] for _ in problem.robots]
    for (profile, region), members in groups.items():
        cells = np.flatnonzero(own == region)
        costs = problem.costs[profile]
        where = [problem.robots[i].start_cell for i in members] + depots
        limit = REGION_REACH * costs.quickest_steps
        while True:
            f = epochs_field(costs, n, cells, reverse=True, limit=limit) if cells.size else np.full(n, INF)
            if not cells.size or np.all(f[where] <= limit / 2) or limit > horizon:
                break
            limit *= 2
        field = f.tolist()
        for i in members:
            fields[i] = field  # read only
    return fields


def _route(out, here: int, goal, fresh) -> list[int] | None:
    """Cells of the quickest route from ``here`` to the nearest goal cell (excluding ``here``).

    Ties: fewest explored cells crossed, then least energy. Steps and cells crossed are one
    integer key (steps shifted past any count of cells), so the heap compares pairs."""
    shift = len(out).bit_length() + 1
    dist = {here: (0, 0.0)}
    prev: dict[int, int] = {}
    heap = [(0, 0.0, here)]
    pop, push = heapq.heappop, heapq.heappush
    target = None
    while heap:
        dw, e, u = pop(heap)
        if (dw, e) > dist[u]:
            continue
        if u != here and goal(u):
            target = u
            break
        for v, ep, en in out[u]:
            if v == u:
                continue
            key = (dw + (ep << shift) + (0 if fresh(v) else 1), e + en)
            old = dist.get(v)
            if old is None or key < old:
                dist[v] = key
                prev[v] = u
                push(heap, (*key, v))
    if target is None:
        return None
    path = []
    node = target
    while node != here:
        path.append(node)
        node = prev[node]
    path.reverse()
    return path
