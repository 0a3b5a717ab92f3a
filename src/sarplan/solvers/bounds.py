"""Valid lower bounds on the mission time, and the reason a mission cannot be met.

The coverage (explored cells) at epoch ``T`` of any plan is at most

    UB(T) = explored at 0 + min( fan(T), sum_r n_r(T), N_energy(T), N_mixed(T), N_time(T) )

and the lower bound is the first ``T`` with ``UB(T) >= required cells``. Every term is
an upper bound on the same quantity for every valid plan, so their minimum is too:

* ``fan(T) = min_{t <= T} ( |R(t)| + sum_r ceil((T - t) / e_r) )``: cells explored by
  ``t`` were reachable by ``t`` (``R(t)``, earliest arrival of any robot); after ``t`` a
  robot explores only on arrivals of moving arcs (a wait explores only an unexplored start,
  at epoch 1), consecutive arrivals are at least its quickest move ``e_r`` apart, so at
  most ``ceil((T - t) / e_r)`` of them fall in ``(t, T]``.
* ``n_r(T)`` (``_robot_capacity``): one robot's time and battery.
* ``N_energy(T)`` (``_fleet_energy_capacity``): the fleet's batteries, with every cell
  explored once (distinct cells).
* ``N_mixed(T)`` (``_mixed_capacity``): time capacities of the robots short of time plus
  the pooled batteries of those short of battery.
* ``N_time(T)`` (``_fleet_time_capacity``): every explored cell is entered by an arc of at
  least its quickest entry; one robot's arcs are sequential.

**Continuous timing.** Durations here are ``ArcCosts.bound_durations``: the travel time
rounded *down* to the planning step (the planners round up). A plan with the real times
maps to one with these durations whose every arrival is no later (a sum of values rounded
down is at most the sum rounded down), and its base energy over ``T`` steps is at most the
real one, so a mission time ruled out here is ruled out for the real times too.

**Finishing** (``return`` section, docs/return.md). When robots that are done power down
(``Problem.power_down``) nothing pays ``T * base`` for sure: the energy terms then charge each
explored cell the base energy of its quickest entry instead (a robot is powered while it
moves). A battery swap refills a battery, so with swaps only the time terms bound the mission.
With a return to depots, a cell no robot can explore on a round trip back to a depot (in time
and on one battery) is left out of the reachable cells (``round_trip_cells``).

**Areas explored from their edge** (``Problem.sight``, docs/zones.md). A cell of such an
area is explored without being entered, by an arrival in a cell that senses it, and one
arrival may explore several. The bound splits the coverage: ``UB = UB_plain + UB_edge``.
``UB_plain`` is the bound above on the problem with the edge cells taken out of the
explorable cells: the other cells are still explored one per arrival, by entering them, and
sensing edge cells only spends more of a battery, so every term holds for them.
``UB_edge(T)`` counts the edge cells explored at 0 plus those sensed from a cell some robot
can arrive in by ``T`` (earliest arrivals, as in ``fan``): no edge cell is priced as a visit
to itself, and no energy is assumed for it (a weaker, valid term).

**Potentials.** The energy terms price a cell by its exploring energy plus the cheapest
*reduced* motion energy of an arc into it. A potential ``P`` (J per cell) is *feasible*
when ``e(u, v) - P(v) + P(u) >= 0`` for every moving arc; then the motion energy of any
walk from ``s`` to ``z`` is ``sum of reduced costs + P(z) - P(s) >= sum over its exploring
arcs of their reduced costs + min_reach P - P(s)`` (the other reduced costs are >= 0; a
robot that must keep the energy to return pays a closed walk, where the ``P`` terms
cancel). ``P = 0`` gives the plain cheapest entry move. Downhill moves can cost no motion
energy at all (friction outweighed by gravity), which makes ``P = 0`` weak on hilly or
noisy terrain; ``P = lambda x elevation`` charges climbing where it happens and gives the
energy back only once per walk. Any candidate ``P0`` is made feasible exactly by the
Bellman-Ford correction of Johnson's algorithm (``P = P0 + phi``, ``phi`` the shortest
reduced distance from a virtual source; no negative cycle exists since motion energies
are >= 0), so validity does not depend on the cost model. The bound takes the minimum
over a few candidates (each is valid).

**Time potentials.** The time terms use the same device on durations: with a potential
``P`` (steps per cell) feasible for the bound durations (``t(u, v) - P(v) + P(u) >= 0`` on
every moving arc; Johnson's correction as above), a robot's moving arcs up to ``T`` form a
walk from its start ``s`` to some ``z``, whose duration is the sum of its reduced durations
plus ``P(z) - P(s)``; waits keep their durations. So the reduced quickest entries of the
cells it explores fit in ``T - lag + (P(s) - min_reach P)`` (the walk up to the mission's end
ends anywhere, whether or not the robot returns later). ``P = lambda x elevation`` with
``lambda`` about half the time a climb costs per metre over the way back
(``TIME_POTENTIALS``) charges every cell that can be entered only by climbing or descending
half of that: a robot cannot descend all the time. Each robot's time capacity is the least
over the plain entries and these potentials (so never weaker than the plain one); the fleet's
time term takes the same index of potential for every profile. On ground where most cells
can be entered along the contour (the Eixample's streets) it changes nothing; from the foot
of a slope it raised the bound by up to 27 % in tests/test_bound_terrain.py (all below the optima).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from scipy.sparse.csgraph import breadth_first_order, dijkstra

from sarplan.costs import cell_elevation, step_graph
from sarplan.problem import observed_by, sight_rows
from sarplan.solvers import colour_bound, path_cover_bound
from sarplan.types import ArcCosts, Problem

_EPS_J = 1e-6  # slack against rounding in the reduced costs (J)


@dataclass(frozen=True)
class BoundResult:
    """The lower bound on the mission time, or why there is none, and the coverage bound per epoch."""

    lower_bound_epochs: int | None  # None: not reachable within the horizon
    reason: str  # why not reachable ("" when reachable)
    ub_coverage: np.ndarray  # coverage upper bound at each epoch 0..horizon


@dataclass(frozen=True)
class _Prices:
    """Per profile and potential: the cell price and the potential (see the module docstring)."""

    price_J: np.ndarray  # (n_cells,) explore + cheapest reduced entry (inf if no arc enters)
    potential: np.ndarray  # (n_cells,) feasible potential P (J)


@dataclass(frozen=True)
class _Entries:
    """Per profile and time potential: each cell's cheapest reduced entry and the potential
    (module docstring, *Time potentials*); the first has the potential 0 (the plain entries)."""

    steps: np.ndarray  # (n_cells,) cheapest reduced entry (steps; inf if no arc enters)
    potential: np.ndarray  # (n_cells,) feasible time potential (steps)


@dataclass(frozen=True)
class _Tables:
    """A profile's bound tables, kept with its cost table (``_tables_of``)."""

    costs: ArcCosts  # kept alive so that its id stays its own
    prices: list[_Prices]  # energy potentials
    entries: list[_Entries]  # time potentials, the plain entries first (each cell's quickest entry)
    heights: np.ndarray  # (n_cells,) elevation of each cell centre (m)
    climb: float  # the median half climbing penalty (steps per metre; 0 on the flat)


_CACHE: dict[int, _Tables] = {}
# time potentials lambda x elevation tried: these multiples of the median half climbing penalty
# (steps per metre; module docstring); the plain entries (lambda = 0) are always kept
TIME_POTENTIALS = (0.5, 1.0, 1.5)
_EPS_STEPS = 1e-6  # slack against rounding in the reduced durations (steps)


def _profile_prices(problem: Problem, costs: ArcCosts) -> tuple[list[_Prices], np.ndarray]:
    """Cell prices under a few feasible potentials, and the quickest entry epochs per cell."""
    tab = _tables_of(problem, costs)
    return tab.prices, tab.entries[0].steps


def _time_entries(problem: Problem, costs: ArcCosts) -> list[_Entries]:
    """Cheapest reduced entries under a few feasible time potentials, the plain entries first."""
    return _tables_of(problem, costs).entries


def _tables_of(problem: Problem, costs: ArcCosts) -> _Tables:
    hit = _CACHE.get(id(costs))
    if hit is not None and hit.costs is costs:
        return hit
    n = problem.grid.n_cells
    moving = costs.src != costs.dst
    src, dst = costs.src[moving], costs.dst[moving]
    steps = costs.bound_durations[moving].astype(float)
    entry_ep = np.full(n, np.inf)
    np.minimum.at(entry_ep, dst, steps)
    h = cell_elevation(problem.grid)
    e = costs.energy_J[moving].astype(float)
    prices = [_Prices(costs.explore_J + _cheapest_entry(P, src, dst, e, n, _EPS_J), P)
              for P in _potentials(h, src, dst, e, _energy_lambdas(h, src, dst, e))]
    entries = [_Entries(entry_ep, np.zeros(n))]
    climb = _half_climb_penalty(h, src, dst, steps, n)
    entries += [_Entries(_cheapest_entry(P, src, dst, steps, n, _EPS_STEPS), P)
                for P in _potentials(h, src, dst, steps, _time_lambdas(climb))]
    if len(_CACHE) > 32:  # the cache keeps cost tables alive: bound it
        _CACHE.clear()
    _CACHE[id(costs)] = tab = _Tables(costs, prices, entries, h, climb)
    return tab


def climb_terms(problem: Problem, costs: ArcCosts) -> tuple[np.ndarray, float]:
    """(elevation of every cell centre in m, the median half climbing penalty in steps per metre of
    climb, 0 on the flat): the time potentials' terms (``_time_lambdas``), computed once per cost table."""
    tab = _tables_of(problem, costs)
    return tab.heights, tab.climb


def _energy_lambdas(h: np.ndarray, src: np.ndarray, dst: np.ndarray, e: np.ndarray) -> list[float]:
    """Energy potentials tried (J per metre): 0, and fractions of the cheapest climb's J per metre."""
    dh = h[dst] - h[src]
    up = dh > 1e-9
    lam_max = float(np.min(e[up] / dh[up])) if up.any() else 0.0
    return [0.0] if lam_max <= 0 else [0.0, 0.5 * lam_max, lam_max, 1.25 * lam_max]


def _time_lambdas(mid: float) -> list[float]:
    """Time potentials tried (steps per metre): TIME_POTENTIALS x ``mid``, the median half climbing
    penalty; none on the flat (or when climbing costs no time)."""
    return [f * mid for f in TIME_POTENTIALS] if mid > 0 else []


def _half_climb_penalty(h: np.ndarray, src: np.ndarray, dst: np.ndarray, t: np.ndarray, n: int) -> float:
    """The median of ``(t(u->v) - t(v->u)) / (2 (h(v) - h(u)))`` over the climbing moving arcs
    ``src -> dst`` (durations ``t``, ``n`` cells) that have a way back and climb slower than they
    descend (0 if none)."""
    keys = src.astype(np.int64) * n + dst
    order = np.argsort(keys)
    up = np.flatnonzero(h[dst] - h[src] > 1e-6)
    back_keys = dst[up].astype(np.int64) * n + src[up]
    pos = np.clip(np.searchsorted(keys, back_keys, sorter=order), 0, max(keys.size - 1, 0))
    has_back = keys[order[pos]] == back_keys if keys.size else np.zeros(0, dtype=bool)
    up, back = up[has_back], order[pos[has_back]]
    pen = (t[up] - t[back]) / (2 * (h[dst[up]] - h[src[up]]))
    pen = pen[pen > 0]
    return float(np.median(pen)) if pen.size else 0.0


def _potentials(h, src, dst, w, lams) -> list[np.ndarray]:
    """Feasible potentials ``lambda x h`` (Johnson's correction) for arc weights ``w``."""
    return [_feasible(lam * h, src, dst, w) for lam in lams]


def _cheapest_entry(P: np.ndarray, src, dst, w, n: int, eps: float) -> np.ndarray:
    """Per cell, the cheapest reduced weight ``w - P(dst) + P(src)`` of an arc into it (inf if none)."""
    red = np.maximum(w - P[dst] + P[src] - eps, 0.0)  # >= 0 up to rounding; lowering it keeps it valid
    out = np.full(n, np.inf)
    np.minimum.at(out, dst, red)
    return out


def _feasible(P0: np.ndarray, src: np.ndarray, dst: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Johnson's correction: ``P0 + phi`` with ``e - P(dst) + P(src) >= 0`` on every arc.

    ``phi(v) = min(0, min over arcs (phi(u) + e - P0(v) + P0(u)))`` to its fixed point
    (Bellman-Ford from a virtual source joined to every cell by a zero arc); it converges
    because the reduced costs have no negative cycle (a cycle's reduced cost is its motion
    energy, >= 0). Then ``e + (P0 + phi)(src) - (P0 + phi)(dst) >= 0``.
    """
    red0 = e - P0[dst] + P0[src]
    phi = np.zeros(P0.size)
    for _ in range(P0.size + 1):
        cand = np.full(P0.size, np.inf)
        np.minimum.at(cand, dst, phi[src] + red0)
        new = np.minimum(phi, cand)
        if np.all(new >= phi - 1e-12):
            break
        phi = new
    return P0 + phi


def coverage_upper_bound(problem: Problem, horizon: int, battery: bool = True) -> np.ndarray:
    """UB on explored cells at each epoch 0..horizon."""
    plain, edge_ub = _without_edges(problem, horizon)
    caps = _RobotCaps(plain)
    ub = _time_upper_bound(plain, horizon, caps)
    if battery and plain.swap_steps is None:  # a swap refills it: only time bounds hold
        _apply_battery(plain, ub, 0, horizon, caps)
    return ub + edge_ub


def _without_edges(problem: Problem, horizon: int) -> tuple[Problem, np.ndarray | int]:
    """(the problem with its edge-explored cells taken out, ``UB_edge`` per epoch 0..horizon):
    the module docstring's split ``UB = UB_plain + UB_edge`` (0 and the problem itself when it
    has no such cells)."""
    edge = edge_cells(problem)
    if not edge.any():
        return problem, 0
    blocked = problem.grid.blocked | edge.reshape(problem.grid.rows, problem.grid.cols)
    plain = replace(problem, grid=replace(problem.grid, blocked=blocked), sight=None)
    return plain, _edge_capacity(problem, edge, horizon)


def _time_upper_bound(problem: Problem, horizon: int, caps: "_RobotCaps") -> np.ndarray:
    """Explored at 0 plus the minimum of the time terms (fan-out, per-robot and fleet time), per epoch."""
    grid = problem.grid
    explorable = grid.explorable
    T = np.arange(horizon + 1)
    done = problem.explored_at_start
    at0 = int(done.sum())
    # earliest epoch at which any robot can be in each cell (a wait explores the start cell);
    # a robot busy until f explores nothing before f (its start at f at the earliest)
    first = _first_arrival(problem)
    first[done] = np.inf  # already counted in at0
    if problem.returns:  # a cell no robot can explore and still get back to a depot is out of reach
        first[~round_trip_cells(problem, horizon)] = np.inf
    arrive, first = first, first[explorable]
    reach = np.searchsorted(np.sort(first[np.isfinite(first)]), T, side="right")
    # min over t <= T of reach(t) + sum_r ceil((T - t) / e_r)
    fan = np.full(horizon + 1, np.inf)
    slots = np.zeros(horizon + 1)
    for r in problem.robots:  # moves in (t, T]: at most (T - t) / quickest move (busy or not)
        slots += np.ceil(T / _quickest_move(problem.costs[r.profile]))
    # fan(T) = min_t reach(t) + slots(T - t), a min-plus over the t just before reach grows
    # (reach is a step function and slots grows with T - t) and t = T; any subset of t gives
    # a valid bound, so on long horizons at most FAN_POINTS of those t are kept
    for t in _fan_points(reach, horizon):
        cand = reach[t] + slots[: horizon + 1 - t]
        np.minimum(fan[t:], cand, out=fan[t:])
    np.minimum(fan, reach, out=fan)
    per_robot = np.zeros(horizon + 1)
    for r in problem.robots:
        per_robot += _robot_capacity(problem, r, T, False, caps)
    ub = np.minimum(fan, per_robot)
    ub = np.minimum(ub, _fleet_time_capacity(problem, T))
    # the grid's colouring and the robots' first cells (robots sharing a start; the proof is in
    # solvers/colour_bound.py; None where its assumptions do not hold)
    colour = colour_bound.colour_capacity(problem, T)
    if colour is not None:
        ub = np.minimum(ub, colour)
    # the path cover of each robot's explorations: the moves between them, cycles climbing as much
    # as they descend (the proof is in solvers/path_cover_bound.py; None where it does not hold)
    cover = path_cover_bound.path_cover_capacity(problem, T, arrive)
    if cover is not None:
        ub = np.minimum(ub, cover)
    return at0 + ub


def _apply_battery(problem: Problem, ub: np.ndarray, lo: int, hi: int, caps: "_RobotCaps") -> None:
    """Lower ``ub[lo..hi]`` (in place) by the battery terms: per-robot time and battery, the
    fleet's pooled batteries and the mixed sets. They are evaluated only on the epochs asked
    for: each is a bound on its own epoch, so any subset of epochs gives a valid bound."""
    T = np.arange(lo, hi + 1)
    per_robot = np.zeros(T.size)
    for r in problem.robots:
        per_robot += _robot_capacity(problem, r, T, True, caps)
    pool = _FleetPool(problem, T)
    terms = np.minimum(per_robot, _fleet_energy_capacity(problem, T, pool))
    terms = np.minimum(terms, _mixed_capacity(problem, T, caps, pool))
    at0 = int(problem.explored_at_start.sum())
    np.minimum(ub[lo : hi + 1], at0 + terms, out=ub[lo : hi + 1])


def _first_arrival(problem: Problem, start_step: int | None = None) -> np.ndarray:
    """Earliest step any robot can be in each cell (bound durations; its start: ``start_step``,
    by default 0, or 1 when the start must be explored by a wait; a robot busy until ``f``
    arrives ``f - 1`` later).

    One multi-source Dijkstra per (profile, lag) group: the earliest of the group's robots is
    the group's nearest start; every other robot reaches a start cell at step >= 1."""
    n = problem.grid.n_cells
    first = np.full(n, np.inf)
    groups: dict[tuple[str, int], list[int]] = {}
    for r in problem.robots:
        groups.setdefault((r.profile, _lag(r)), []).append(r.start_cell)
    for (key, lag), starts in groups.items():
        d = dijkstra(step_graph(problem.costs[key], n, bound=True), directed=True, indices=starts, min_only=True)
        d[starts] = (0 if problem.start_explored else 1) if start_step is None else start_step
        first = np.minimum(first, d + lag)
    return first


FAN_POINTS = 2_000  # most t tried in the fan-out bound's min-plus (see coverage_upper_bound)


def edge_cells(problem: Problem) -> np.ndarray:
    """Flat bool mask of the explorable cells no robot enters and some cell senses (docs/zones.md)."""
    mask = np.zeros(problem.grid.n_cells, dtype=bool)
    if problem.sight is not None:
        mask[problem.sight.indices] = True
    return mask & problem.grid.explorable


def _edge_capacity(problem: Problem, edge: np.ndarray, horizon: int) -> np.ndarray:
    """Most edge cells explored by each epoch 0..horizon: those explored at 0, then each one at the
    earliest arrival of any robot in a cell that senses it (a robot in its start cell senses
    nothing before its first arrival, a wait, at step 1; a busy one not before it is free)."""
    n = problem.grid.n_cells
    first = _first_arrival(problem, start_step=1)
    sight = problem.sight
    when = np.full(n, np.inf)
    np.minimum.at(when, sight.indices, first[sight_rows(sight)])
    done = problem.explored_at_start & edge
    when[done] = 0
    when = when[edge]
    return np.searchsorted(np.sort(when[np.isfinite(when)]), np.arange(horizon + 1), side="right")


def round_trip_cells(problem: Problem, horizon: int) -> np.ndarray:
    """Return plans: flat bool mask of the cells some robot can explore and still reach a depot.

    Robot ``r`` explores ``c`` only on a walk start -> c -> depot (or depot -> c -> depot after a
    swap) that ends by ``horizon``, on the bound durations, and whose battery ``B_r - reserve_r``
    (the full charge after a swap) pays at least each arc's motion energy plus its duration's base
    energy (it is powered while it moves) and the cell's exploring energy. Those least energies and
    times are shortest paths, so a cell outside the mask is in no valid plan.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n = problem.grid.n_cells
    depots = list(problem.depots)
    ok = np.zeros(n, dtype=bool)
    for key in {r.profile for r in problem.robots}:
        c = problem.costs[key]
        moving = c.src != c.dst
        src, dst = c.src[moving], c.dst[moving]
        steps = c.bound_durations[moving].astype(float)
        joules = c.energy_J[moving] + steps * c.base_epoch_J + 1e-12
        fwd_t, back_t = (csr_matrix((steps + 1e-12, ij), shape=(n, n)) for ij in ((src, dst), (dst, src)))
        fwd_e, back_e = (csr_matrix((joules, ij), shape=(n, n)) for ij in ((src, dst), (dst, src)))
        home_t = dijkstra(back_t, indices=depots, min_only=True)
        home_e = dijkstra(back_e, indices=depots, min_only=True)
        trips = [(r.start_cell, r.battery_J - r.reserve_J, _lag(r)) for r in problem.robots if r.profile == key]
        if problem.swap_steps is not None:
            reserve = min(r.reserve_J for r in problem.robots if r.profile == key)
            trips += [(d, problem.full_J.get(key, 0.0) - reserve, 0) for d in depots]
        for start, spare, lag in trips:
            t = dijkstra(fwd_t, indices=start)
            t[start] = 0.0
            e = dijkstra(fwd_e, indices=start)
            e[start] = 0.0
            ok |= (t + lag + home_t <= horizon + 1e-9) & (e + home_e + c.explore_J <= spare + 1e-6)
    return ok


def _fan_points(reach: np.ndarray, horizon: int) -> np.ndarray:
    """The t at which the fan-out bound is evaluated: the last t before each rise of reach."""
    points = np.flatnonzero(np.diff(reach) > 0)
    points = np.concatenate([[0], points, [horizon]])
    if points.size > FAN_POINTS:
        points = points[np.linspace(0, points.size - 1, FAN_POINTS).astype(int)]
    return np.unique(points)


def _quickest_move(costs: ArcCosts) -> int:
    moving = costs.src != costs.dst
    return int(costs.bound_durations[moving].min()) if moving.any() else 1


def _lag(robot) -> int:
    """Steps of a mission a robot busy until ``free_from`` cannot use (its leading wait explores
    its start at ``free_from``, so one step of that wait is counted as the start's entry)."""
    return max(0, robot.free_from - 1)


def _counted(problem: Problem) -> np.ndarray:
    """Cells whose exploration is counted in the capacities (those explored at 0 are not)."""
    return problem.grid.explorable & ~problem.explored_at_start


def _start_waits(problem: Problem, cells: np.ndarray) -> np.ndarray:
    """Bool per counted cell: an unexplored start, which a robot can explore by a wait."""
    starts = np.zeros(problem.grid.n_cells, dtype=bool)
    if not problem.start_explored:
        for r in problem.robots:
            starts[r.start_cell] = True
    return starts[cells]


def _fleet_time_capacity(problem: Problem, T: np.ndarray) -> np.ndarray:
    """Most cells the fleet can explore by ``T``: the cells' quickest entries must fit in ``k T``.

    Every explored cell is entered by an arc ending by ``T`` that takes at least the
    quickest arc into it (over the fleet's cost tables), except an unexplored start,
    explored by a one-epoch wait; one robot's arcs are consecutive, so the entries of the
    cells it explores add up to at most ``T``; the fleet's explored cells are distinct, so
    the ``N`` cheapest entries add up to at most ``k T``. Stronger than one cell per
    quickest move when some cells can only be entered slowly (uphill, rough terrain).
    With a time potential (the same index for every profile; module docstring) the entries
    are the reduced ones and each robot's time grows by its offset; the least over the
    potentials is kept (the first, potential 0, is the plain argument).
    """
    cells = np.flatnonzero(_counted(problem))
    keys = {r.profile for r in problem.robots}
    tables = {key: _time_entries(problem, problem.costs[key]) for key in keys}
    waits = _start_waits(problem, cells)
    best = np.full(T.size, np.inf)
    for j in range(min(len(v) for v in tables.values())):
        ent = np.min([tables[key][j].steps[cells] for key in keys], axis=0)
        ent = np.where(waits, 1.0, ent)
        ent = np.sort(ent[np.isfinite(ent)])
        need = np.concatenate([[0.0], np.cumsum(ent)])
        time_left = np.zeros(T.size)
        for r in problem.robots:
            left = T - _lag(r)
            time_left += np.where(left > 0, left - _walk_offset(problem, r, tables[r.profile][j].potential), 0.0)
        best = np.minimum(best, np.searchsorted(need, time_left + 1e-9, side="right") - 1.0)
    return best


def _fleet_energy_capacity(problem: Problem, T: np.ndarray, pool: "_FleetPool | None" = None) -> np.ndarray:
    """Most cells the whole fleet's batteries can explore by ``T`` (cells are explored once).

    Robot ``r`` spends at most ``B_r - reserve_r - T base_r`` on motion and exploring by
    epoch ``T`` (its battery must stay above the reserve at every epoch). With a feasible
    potential ``P_p`` per profile (module docstring), its motion energy is at least the
    reduced costs of the arcs by which it enters the cells it explores, plus
    ``min_reach P_p - P_p(start_r)`` (0 when it must keep the energy to return). So every
    explored cell costs at least its price ``explore + cheapest reduced entry`` (the cheapest
    over the fleet's profiles; an unexplored start cell its exploring energy alone, explored
    by a wait), and the ``N`` distinct cells cost at least the ``N`` cheapest prices. The
    capacity is the largest ``N`` that the summed spare energy, less the potential offsets,
    pays; the minimum over the candidate potentials (each is a valid bound). A robot that
    cannot pay its base energy makes a mission of ``T`` epochs impossible.
    """
    pool = pool or _FleetPool(problem, T)
    return np.where(pool.dead, -np.inf, np.maximum(pool.capacity(np.arange(len(problem.robots))), 0.0))


class _FleetPool:
    """The pooled-battery argument of ``_fleet_energy_capacity`` for any set of robots: per
    candidate potential the fleet's cumulative cheapest prices, per robot its spare energy
    at each ``T`` and its potential offsets (computed once, shared by the nested sets of
    ``_mixed_capacity``)."""

    def __init__(self, problem: Problem, T: np.ndarray):
        cells = np.flatnonzero(_counted(problem))
        keys = sorted({r.profile for r in problem.robots})
        tables = {key: _profile_prices(problem, problem.costs[key])[0] for key in keys}
        n_pot = min(len(v) for v in tables.values())
        waits = _start_waits(problem, cells)
        ex_min = np.min([problem.costs[key].explore_J[cells] + _wait_base_J(problem, key) for key in keys], axis=0)
        self.need_J = []
        for j in range(n_pot):
            price = np.min([tables[key][j].price_J[cells] + _powered_J(problem, key)[cells] for key in keys], axis=0)
            price = np.sort(np.where(waits, np.minimum(price, ex_min), price))
            self.need_J.append(np.concatenate([[0.0], np.cumsum(price[np.isfinite(price)])]))
        avail = np.array([r.battery_J - r.reserve_J - _base_to_T(problem, problem.costs[r.profile], T)
                          for r in problem.robots]).reshape(len(problem.robots), T.size)
        self.dead = np.any(avail < 0, axis=0)
        self.spare = np.maximum(avail, 0.0)  # (robots, T)
        self.offset = np.array([[_offset(problem, r, tables[r.profile][j].potential) for r in problem.robots]
                                for j in range(n_pot)])  # (potentials, robots)

    def capacity(self, robots: np.ndarray) -> np.ndarray:
        """Most distinct cells the batteries of ``robots`` pay for, per T (before the dead check)."""
        spare = self.spare[robots].sum(axis=0)
        return self.capacity_of(spare, self.offset[:, robots].sum(axis=1))

    def capacity_of(self, spare: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """As ``capacity``, from the summed spare energy per T and the summed offsets per potential."""
        best = np.full(spare.size, np.inf)
        for need, off in zip(self.need_J, offsets):
            best = np.minimum(best, np.searchsorted(need, spare - off + 1e-9, side="right") - 1.0)
        return best


def _base_to_T(problem: Problem, costs: ArcCosts, T: np.ndarray) -> np.ndarray:
    """Base energy every robot pays by ``T`` whatever it does: ``T * base``; none when robots that
    are done power down (``Problem.power_down``: then ``_powered_J`` prices it per explored cell)."""
    return 0.0 * T if problem.power_down else T * costs.base_epoch_J


def _powered_J(problem: Problem, key: str) -> np.ndarray:
    """Per cell, base energy a robot that powers down when done still pays to explore it: it is
    powered while it moves, and it enters the cell by an arc of at least the quickest entry."""
    _, entry_ep = _profile_prices(problem, problem.costs[key])
    if not problem.power_down:
        return np.zeros(entry_ep.size)
    return entry_ep * problem.costs[key].base_epoch_J


def _wait_base_J(problem: Problem, key: str) -> float:
    """The base energy of the one-step wait that explores an unexplored start (power down)."""
    return problem.costs[key].base_epoch_J if problem.power_down else 0.0


def _offset(problem: Problem, robot, P: np.ndarray) -> float:
    """Energy: ``min_reach P - P(start)`` (<= 0), the most a walk from the start gains from the
    potential; 0 when the robot must keep the energy to return (its walk is then closed)."""
    if problem.return_to_start:
        return 0.0
    return _walk_offset(problem, robot, P)


def _walk_offset(problem: Problem, robot, P: np.ndarray) -> float:
    """``min_reach P - P(start)`` (<= 0) over the cells reachable from the robot's start: the
    most any walk from there gains from the potential (time: the walk up to the mission's end,
    which ends anywhere, whether or not the robot returns afterwards)."""
    reach = _reachable(problem.costs[robot.profile], problem.grid.n_cells, robot.start_cell)
    return float(min(0.0, P[reach].min() - P[robot.start_cell]))


def _reachable(c, n_cells: int, start: int) -> np.ndarray:
    """Cells reachable from ``start`` (itself included), kept with the cost table: the fleet
    capacities ask for it once per robot, potential and horizon."""
    cache = c.__dict__.setdefault("_reachable_from", {})
    if (n_cells, start) not in cache:
        reach = np.zeros(n_cells, dtype=bool)
        reach[breadth_first_order(step_graph(c, n_cells), start, directed=True, return_predecessors=False)] = True
        reach[start] = True
        cache[(n_cells, start)] = reach
    return cache[(n_cells, start)]


def _robot_capacity(problem: Problem, robot, T: np.ndarray, battery: bool,
                    caps: "_RobotCaps") -> np.ndarray:
    """Most cells ``robot`` can explore in a mission of ``T`` epochs (per epoch of ``T``).

    Time: the cells it explores are distinct and each is entered by a moving arc of at
    least its quickest entry (an unexplored start: a one-epoch wait); its arcs are
    consecutive, so the ``n`` quickest entries of its cost table must fit in ``T``.
    Battery: it pays ``T * base`` whatever it does and at most ``B - reserve`` in all, and
    (module docstring) each explored cell costs at least its price under a feasible
    potential, its walk gaining at most the potential offset; so ``n`` cells need at least
    the ``n`` cheapest prices. Valid for every candidate potential; the minimum is kept.
    """
    if not battery:
        return caps.time_cap(robot, T)
    time_cap, energy_cap, dead = caps(robot, T)
    # a robot that cannot even pay its base energy makes the whole mission of length T impossible
    return np.where(dead, -np.inf, np.minimum(time_cap, np.maximum(energy_cap, 0)))


class _RobotCaps:
    """(time capacity, battery capacity, cannot pay its base energy) of one robot, per T.

    The sorted entries and prices depend only on the robot's profile and (when starts are
    not explored at 0) its start cell: robots that share both share them."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.cells = np.flatnonzero(_counted(problem))
        self.at = {int(c): j for j, c in enumerate(self.cells.tolist())}  # counted cell -> position
        self._profiles: dict[str, _CountedTables] = {}
        self._sorted: dict[tuple[str, int], tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self._done: dict[tuple[int, int], tuple] = {}

    def _tables(self, robot) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Cumulative sorted entries (one per time potential) and prices (one per energy
        potential) of the robot's counted cells."""
        problem = self.problem
        wait = None if problem.start_explored else robot.start_cell
        key = (robot.profile, -1 if wait is None else wait)
        if key not in self._sorted:
            tab = self._profile(robot.profile)
            entries, prices = tab.entries_sorted, tab.prices_sorted
            if wait is not None and wait in self.at:  # its own unexplored start: explored by a one-step wait
                j = self.at[wait]
                wait_J = float(problem.costs[robot.profile].explore_J[wait]) + _wait_base_J(problem, robot.profile)
                entries = [_swap_sorted(a, float(raw[j]), 1.0) for a, raw in zip(entries, tab.entries)]
                prices = [_swap_sorted(a, float(raw[j]), wait_J) for a, raw in zip(prices, tab.prices)]
            cum = lambda a: np.concatenate([[0.0], np.cumsum(a)])  # noqa: E731
            self._sorted[key] = ([cum(a) for a in entries], [cum(a) for a in prices])
        return self._sorted[key]

    def _profile(self, profile: str) -> "_CountedTables":
        """The profile's entries and prices over the counted cells (no start waits), raw and sorted."""
        if profile not in self._profiles:
            problem, cells = self.problem, self.cells
            costs = problem.costs[profile]
            powered = _powered_J(problem, profile)[cells]
            entries = [tab.steps[cells] for tab in _time_entries(problem, costs)]
            prices = [tab.price_J[cells] + powered for tab in _profile_prices(problem, costs)[0]]
            fin = lambda a: np.sort(a[np.isfinite(a)])  # noqa: E731
            self._profiles[profile] = _CountedTables(entries, prices, [fin(a) for a in entries], [fin(a) for a in prices])
        return self._profiles[profile]

    def __call__(self, robot, T: np.ndarray):
        key = (id(robot), id(T))  # asked once per robot by the per-robot sum and once by _mixed_capacity
        if key not in self._done:
            self._done[key] = (T, self._caps(robot, T))  # T kept alive so its id stays its own
        return self._done[key][1]

    def time_cap(self, robot, T: np.ndarray) -> np.ndarray:
        """The time capacity alone: the most of the robot's cheapest reduced entries that fit in
        ``T`` (less its lag) plus its potential offset, the least over the time potentials."""
        needs, _ = self._tables(robot)
        left = T - _lag(robot)
        best = np.full(T.size, np.inf)
        for tab, need_t in zip(_time_entries(self.problem, self.problem.costs[robot.profile]), needs):
            off = _walk_offset(self.problem, robot, tab.potential)
            budget = np.where(left > 0, left - off, 0.0)  # no arc ends by T: nothing explored
            best = np.minimum(best, np.searchsorted(need_t, budget + 1e-9, side="right") - 1.0)
        return best

    def _caps(self, robot, T: np.ndarray):
        problem = self.problem
        costs = problem.costs[robot.profile]
        _, needs = self._tables(robot)
        tables, _ = _profile_prices(problem, costs)
        cap = self.time_cap(robot, T)
        avail = robot.battery_J - robot.reserve_J - _base_to_T(problem, costs, T)
        by_energy = np.full(T.size, np.inf)
        for tab, need_J in zip(tables, needs):
            off = _offset(problem, robot, tab.potential)
            by_energy = np.minimum(by_energy, np.searchsorted(need_J, avail - off + 1e-9, side="right") - 1.0)
        return cap, by_energy, avail < 0


@dataclass(frozen=True)
class _CountedTables:
    """One profile's reduced entries (per time potential) and prices (per energy potential) of
    the counted cells, in ``_RobotCaps.cells`` order and sorted (finite values only)."""

    entries: list[np.ndarray]
    prices: list[np.ndarray]
    entries_sorted: list[np.ndarray]
    prices_sorted: list[np.ndarray]


def _swap_sorted(a: np.ndarray, old: float, new: float) -> np.ndarray:
    """Sorted finite ``a`` with one ``old`` (if finite) replaced by ``new`` (dropped if not finite)."""
    if np.isfinite(old):
        a = np.delete(a, int(np.searchsorted(a, old)))
    return np.insert(a, int(np.searchsorted(a, new)), new) if np.isfinite(new) else a


def _mixed_capacity(problem: Problem, T: np.ndarray, caps: "_RobotCaps",
                    pool: "_FleetPool | None" = None) -> np.ndarray:
    """Most cells by ``T`` when some robots are short of time and others of battery.

    For any set ``S`` of robots, the robots outside ``S`` explore at most their time
    capacities, and the cells the robots in ``S`` explore are distinct, so they cost at
    least the cheapest prices pooled (as in ``_fleet_energy_capacity``) and are paid from
    the spare energy of ``S`` alone (each also within its time capacity). The sum is a
    valid bound for every ``S``; the minimum is taken over the nested sets of the robots
    with the least spare energy (the 1, 2, ... emptiest batteries). It is what proves that
    robots with full batteries cannot make up for robots with half-empty ones: the cheap
    cells near the base are shared between them, not doubled.
    """
    per = [caps(r, T) for r in problem.robots]
    time_cap = np.array([c[0] for c in per])
    dead = np.any([c[2] for c in per], axis=0)
    spare = [r.battery_J - r.reserve_J for r in problem.robots]
    order = np.argsort(spare, kind="stable")
    pool = pool or _FleetPool(problem, T)
    best = np.full(T.size, np.inf)
    total_time = time_cap.sum(axis=0)
    in_time = np.zeros(T.size)
    in_spare = np.zeros(T.size)
    in_off = np.zeros(len(pool.need_J))
    for i in order[:-1] if len(order) > 1 else []:  # S = everyone is _fleet_energy_capacity
        in_time += time_cap[i]
        in_spare += pool.spare[i]
        in_off += pool.offset[:, i]
        pooled = np.minimum(pool.capacity_of(in_spare, in_off), in_time)
        best = np.minimum(best, (total_time - in_time) + np.maximum(pooled, 0.0))
    return np.where(dead, -np.inf, best)


BOUND_WINDOW = 256  # epochs the battery terms are first evaluated on, from the first epoch time allows


def lower_bound(problem: Problem, horizon: int | None = None) -> BoundResult:
    """First epoch at which coverage could reach the required cells, with the reason if never.

    The battery terms only lower the time terms, so the answer is at or after the first epoch
    the time terms allow; they are evaluated on windows from there (a quarter of the epoch
    reached, at least BOUND_WINDOW, growing) until one reaches ERR, not over the whole horizon
    (on long horizons with many robots they are most of the work). ``ub_coverage`` is an upper
    bound at every epoch: all terms where they were evaluated, the time terms elsewhere (all
    terms everywhere when ERR is out of reach, as the reason reads them)."""
    horizon = problem.horizon_epochs if horizon is None else horizon
    need = problem.required_cells
    plain, edge_ub = _without_edges(problem, horizon)
    caps = _RobotCaps(plain)
    time_ub = _time_upper_bound(plain, horizon, caps)
    ub = time_ub.copy()
    battery = plain.swap_steps is None
    lo = _first_at_least(ub + edge_ub, need, 0)
    while battery and lo is not None:
        hi = min(horizon, lo + max(BOUND_WINDOW, lo // 4))
        _apply_battery(plain, ub, lo, hi, caps)
        hit = _first_at_least((ub + edge_ub)[: hi + 1], need, lo)
        if hit is not None:
            return BoundResult(hit, "", ub + edge_ub)
        lo = _first_at_least(ub + edge_ub, need, hi + 1)
    if not battery and lo is not None:
        return BoundResult(lo, "", ub + edge_ub)
    if battery:  # every term at every epoch, for the reason (the time terms are not computed again)
        _apply_battery(plain, ub, 0, horizon, caps)
    ub, time_ub = ub + edge_ub, time_ub + edge_ub
    reason = (explain_unreachable(problem, horizon, ub, time_ub)
              or f"the bound rules out ERR within {problem.span(horizon)}")
    return BoundResult(None, reason, ub)


def _first_at_least(ub: np.ndarray, need: int, start: int) -> int | None:
    """First index >= ``start`` with ``ub >= need``, or None."""
    hit = np.flatnonzero(ub[start:] >= need)
    return int(hit[0]) + start if hit.size else None


def stop_bound(problem: Problem, horizon: int, lb: int) -> int:
    """Where a search stops: the bound ``lb``, or in continuous timing the bound on the model
    the planners plan in, with the travel times rounded *up* to the step as their plans have
    them (valid for those plans, not for the real times: no plan of theirs can be quicker).
    In epoch timing the two models are one."""
    from dataclasses import replace

    if not problem.continuous:
        return lb
    rounded_up = replace(problem, costs={k: replace(c, bound_epochs=None) for k, c in problem.costs.items()})
    planned = lower_bound(rounded_up, horizon).lower_bound_epochs
    return lb if planned is None else max(lb, planned)


def bound_or_infeasible(problem: Problem, horizon: int, t0: float):
    """(lower bound, None) or (None, an INFEASIBLE outcome with the bound's reason): every solver starts here."""
    import time

    from sarplan.solvers import SolveOutcome
    from sarplan.types import Status

    bound = lower_bound(problem, horizon)
    if bound.lower_bound_epochs is None:
        return None, SolveOutcome(Status.INFEASIBLE, None, None, time.perf_counter() - t0, bound.reason, "bound")
    return bound.lower_bound_epochs, None


def explain_unreachable(problem: Problem, horizon: int, ub: np.ndarray | None = None,
                        time_ub: np.ndarray | None = None) -> str:
    """Why the required coverage cannot be reached by ``horizon`` epochs: blocked, time, battery.

    ``ub`` and ``time_ub``: ``coverage_upper_bound(problem, horizon)`` and its time terms alone
    (``battery=False``) when the caller has them (not computed again)."""
    need = problem.required_cells
    grid = problem.grid
    reachable = np.zeros(grid.n_cells, dtype=bool)
    for r in problem.robots:
        reachable |= _reachable(problem.costs[r.profile], grid.n_cells, r.start_cell)
    reachable = observed_by(problem.sight, reachable)  # and the edge cells those sense
    n_reach = int(((reachable & grid.explorable) | problem.explored_at_start).sum())
    if n_reach < need:
        how = "reached from the start" + (" or sensed from the edge of an area explored from its edge"
                                          if problem.sight is not None else "")
        return f"blocked area: only {n_reach} of {problem.n_explorable} explorable cells can be {how} (ERR needs {need})"
    if problem.returns:
        trip = observed_by(problem.sight, round_trip_cells(problem, horizon))
        trip = int((trip & grid.explorable & ~problem.explored_at_start).sum())
        if trip + int(problem.explored_at_start.sum()) < need:
            return (f"return: only {trip} cells can be explored on a round trip back to a depot within "
                    f"{problem.span(horizon)} and a battery (ERR needs {need})")
    if time_ub is None:
        time_ub = coverage_upper_bound(problem, horizon, battery=False)
    no_batt = int(max(time_ub.max(), 0))
    with_batt = int(max((coverage_upper_bound(problem, horizon) if ub is None else ub).max(), 0))
    if no_batt < need:
        if with_batt < no_batt:
            return (
                f"time and battery: at most {no_batt} cells in {problem.span(horizon)} even with unlimited "
                f"battery, fewer with the real batteries (ERR needs {need})"
            )
        return f"time: at most {no_batt} cells can be explored in {problem.span(horizon)} (ERR needs {need})"
    if with_batt < need:
        return (
            f"battery: the batteries allow at most {with_batt} explored cells "
            f"(ERR needs {need}) within {problem.span(horizon)}"
        )
    return ""  # the bound does not rule it out
