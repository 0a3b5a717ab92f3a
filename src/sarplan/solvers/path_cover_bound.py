"""A bound on coverage from the path cover the robots' walks contain (slow moves between quick runs).

The time terms of ``bounds.py`` price every explored cell at its quickest entry, as if a robot
could chain quickest entries for its whole walk. On sloped or bumpy ground it cannot: a sweep
that turns back climbs. This term charges the moves *between* consecutive explorations.

Durations ``t(u, v)`` are the bound's (``ArcCosts.bound_durations``, rounded down; with several
profiles the least over the fleet's profiles, on the union of their arcs), ``q`` the quickest
moving arc, ``d(u, v)`` the quickest travel time from ``u`` to ``v`` on them.

**Lemma 1 (a robot's explorations).** Let robot ``r`` (start ``s``, lag ``L``: ``bounds._lag``)
explore the counted cells ``v_1, ..., v_n`` (not explored at step 0) at steps ``t_1 < ... <
t_n <= T``. Then ``t_1 >= L + d(s, v_1)`` (``L + 1`` when ``v_1 = s``, an unexplored start
explored by a one-step wait) and ``t_{i+1} - t_i >= d(v_i, v_{i+1})``, so ``sum_i
d(v_{i-1}, v_i) <= T - L`` (``v_0 = s``; nothing explored when ``T <= L``). *Proof.* Without
edge sensing a cell is explored by an arrival in it (a wait explores only its own unexplored
start); between two arrivals the robot's arcs form a walk from one cell to the other, at least
as long as the quickest one; the earliest arrival anywhere is as in ``bounds._first_arrival``.

**Lemma 2 (arc prices).** ``d(u, v) >= c(u, v)`` where, for a moving arc ``u -> v``,
``c(u, v) = min(t(u, v), P2(u, v), max(in2(v), out2(u)) + q)`` (``P2`` the quickest two-arc walk
``u -> w -> v``; ``in2(v)`` the quickest two-arc walk ``x -> w -> v`` with ``x != v``, ``out2(u)``
the quickest ``u -> w -> x`` with ``x != u``), and ``d(u, v) >= in2(v)`` when no arc joins ``u``
to ``v`` (``u != v``). *Proof.* A quickest walk is a simple path (durations are positive); one
of one arc is the arc, one of two arcs is at least ``P2``, one of three or more ends with two
arcs into ``v`` from a cell other than ``v`` and begins with two arcs out of ``u`` into a cell
other than ``u``, plus at least one more arc (``>= q``); without an arc from ``u`` to ``v`` it
has at least two arcs.

**Lemma 3 (the flow).** Build the network: per counted cell reachable from a start a node
``v_in -> v_out`` (capacity 1, cost ``-lambda``: a reward per explored cell), ``u_out -> v_in``
at ``c(u, v)`` for every moving arc between two such cells, ``u_out -> hub`` at 0,
``hub -> v_in`` at ``in2(v)`` and ``v_out -> sink`` at 0; per start cell ``s`` holding ``g`` robots
a source (``g`` units from the root) with ``s -> v_in`` at ``c(s, v)`` per moving arc,
``s -> hub`` at 0, ``s -> s_in`` at 1 when ``s`` is counted (the wait), and a root -> sink bypass.
Every plan gives an integral flow of it: robot ``r`` sends one unit ``s -> v_1 -> ... -> v_n ->
sink`` along its explorations (through the hub where ``v_i`` and ``v_{i+1}`` are not
joined by an arc); each explored cell is on exactly one robot's list (explored once), so every node
capacity holds. By Lemmas 1-2 its cost is at most ``sum_r max(0, T - L_r) - lambda M`` (``M``
cells explored by ``T``). With ``g(lambda)`` the least cost of an integral flow (found exactly:
integer costs, an exact min-cost-flow solver),

    M <= (sum_r max(0, T - L_r) - g(lambda)) / lambda     for every lambda > 0.

The relaxation allows cycles (flow not from a start): a cycle must climb as much as it descends,
so slopes and bumps cost in it, where the quickest entries of ``bounds.py`` price every cell at
its downhill move. The bound is the least over the ``lambda`` tried (each is valid); they are
chosen by cutting planes on the concave ``g(lambda) + lambda N`` (the count of a flow is a
supergradient) to make it tightest at the ``N`` cells ERR needs.

**Lemma 4 (cells in reach).** A cell explored by ``T`` has its earliest arrival (``arrive``,
``bounds._first_arrival``; out of reach of a round trip when robots return) at most ``T``. So
the network on the counted cells with ``arrive <= T1`` holds every plan's flow up to any
``T <= T1``, and its curve bounds the coverage there (the whole horizon's cells for the rest).
Where that leaves cells out (small grids, short walks), ``T1`` is bisected for the largest one
whose curve rules out the required cells up to ``T1``.

The term holds only where its assumptions do (``applies``): no edge sensing (``bounds.py`` splits
those cells off first), moving arcs in every profile.
"""

from __future__ import annotations

import numpy as np
from ortools.graph.python import min_cost_flow

from sarplan.types import ArcCosts, Problem

# cost scale: durations are multiplied so that the quickest move is at least this many units
# (lambda is an integer in those units; a finer scale brings it closer to the best real lambda)
COST_UNITS = 64
MAX_FLOWS = 10  # most min-cost flows solved per curve (each lambda tried gives a valid bound)
FLOW_ARC_BUDGET = 2_000_000  # and at most this many arcs over the flows solved (at least two flows)
BRACKET_STEP = 1.04  # the first lambda is the plain entries' price times this, then steps of it until
# the count is bracketed (on the Eixample the best lambda is 4-6 % above that price)
DUAL_TOLERANCE = 1e-3  # stop once the best lambda is proven within this share of the best bound
RESTRICT_ROUNDS = 8  # most curves on the cells reachable by a candidate T1 (small grids)
RESTRICT_MIN_CUT = 0.02  # tried only when that leaves out at least this share of the cells


def path_cover_capacity(problem: Problem, T: np.ndarray, arrive: np.ndarray) -> np.ndarray | None:
    """Upper bound on the counted cells (not explored at step 0) explored by each step of ``T``
    (module docstring); ``arrive``: per cell the earliest step any robot can explore it (inf: out of
    reach); tightest near the required cells less those explored at 0. None where the assumptions
    do not hold."""
    from sarplan.solvers.bounds import _counted, _lag  # here: bounds imports this module

    if not applies(problem):
        return None
    T = np.asarray(T, dtype=np.int64)
    need = problem.required_cells - int(problem.explored_at_start.sum())
    counted = _counted(problem)
    lags = np.array([_lag(r) for r in problem.robots], dtype=float)
    busy = np.maximum(T[:, None] - lags[None, :], 0.0).sum(axis=1)  # sum_r max(0, T - L_r)
    arcs = _union_arcs(problem, problem.grid.n_cells)
    arcs = (arcs, arc_prices(arcs, problem.grid.n_cells))
    cells = counted & (arrive <= T[-1])
    ub = _curve(problem, arcs, cells, need, busy)
    if ub is None:
        return None
    # the cells reachable by T1 only: a curve valid for T <= T1; bisect for the largest T1 it rules out
    hit = np.flatnonzero(ub >= need)
    lo, hi = (int(T[hit[0]]), None) if hit.size else (None, None)
    for _ in range(RESTRICT_ROUNDS if lo is not None else 0):
        t1 = lo if hi is None else (lo + hi) // 2
        sub = counted & (arrive <= t1)
        if sub.sum() > (1 - RESTRICT_MIN_CUT) * cells.sum() or (hi is not None and hi - lo <= 1):
            break
        part = _curve(problem, arcs, sub, need, busy)
        upto = T <= t1
        if part is not None:
            ub[upto] = np.minimum(ub[upto], part[upto])
        if part is not None and not np.any(part[upto] >= need):  # ruled out up to t1
            first = np.flatnonzero(part >= need)
            lo, hi = t1, (int(T[first[0]]) if first.size else int(T[-1])) if hi is None else hi
        else:
            hi = t1
    return ub


def applies(problem: Problem) -> bool:
    """True when no cell is sensed from its edge, every profile of the fleet has moving arcs and
    the ground is not uniform for every profile (``uniform``: there the flow prices every
    exploration at the quickest move, as the fleet term does, and costs seconds at 100 x 100)."""
    if problem.sight is not None or not problem.robots:
        return False
    profiles = {r.profile for r in problem.robots}
    if not all(np.any(problem.costs[key].src != problem.costs[key].dst) for key in profiles):
        return False
    return not all(uniform(problem.costs[key]) for key in profiles)


def uniform(costs: ArcCosts) -> bool:
    """True when every moving arc shorter than two quickest moves takes exactly the quickest and
    its reverse arc does too (flat grids, one-epoch moves): each cell is then entered at the
    quickest from a neighbour it can be entered back from, so the flow's cycles of two cells
    cost what the fleet term charges (it never raised the bound on the 24 DARP-ground instances
    of benchmarks/darp_compare.py)."""
    moving = costs.src != costs.dst
    src, dst, d = costs.src[moving], costs.dst[moving], costs.bound_durations[moving]
    q = d.min()
    short = d < 2 * q
    if np.any(d[short] != q):
        return False
    n = int(max(src.max(), dst.max())) + 1
    keys = src[short].astype(np.int64) * n + dst[short]
    return bool(np.isin(dst[short].astype(np.int64) * n + src[short], keys).all())


def _curve(problem: Problem, arcs, cells: np.ndarray, need: int, busy: np.ndarray) -> np.ndarray | None:
    """The bound on ``cells`` alone, per entry of ``busy`` (the robots' summed time), the least
    over the lambdas tried; None when no such cell exists."""
    net = _Network(problem, arcs, cells)
    if net.m == 0:
        return None
    best = np.full(busy.size, np.inf)
    for lam, g in _duals(net, int(min(max(need, 1), net.m))):
        best = np.minimum(best, np.floor((busy * net.scale - g) / lam + 1e-9))
    return np.maximum(best, 0.0)


def _duals(net: "_Network", need: int) -> list[tuple[int, int]]:
    """(lambda, g(lambda)) pairs tried, towards the best bound at ``need`` cells.

    ``h(lambda) = g(lambda) + lambda need`` is concave; a flow at ``lambda`` exploring ``count``
    cells gives ``h(x) <= h(lambda) + (need - count) (x - lambda)`` for every ``x`` (its cost is
    a candidate for ``g(x)``). The next lambda is where the lines of the last lambda below and
    above meet (cutting planes), until both ends meet or the best is proven close enough."""
    out, lo, hi = [], None, None
    price = int(net.entry[min(need, net.entry.size) - 1]) + 1 if net.entry.size else 1  # the plain entries' price
    lam = max(1, int(price * BRACKET_STEP))
    for _ in range(min(MAX_FLOWS, max(2, FLOW_ARC_BUDGET // max(1, net.tails.size)))):
        solved = net.solve(lam)
        if solved is None:  # the solver refused (cost range): the lambdas so far stand
            break
        g, count = solved
        out.append((lam, g))
        h = g + lam * need
        if count == need:
            break
        if count < need:
            lo = (lam, h, need - count)
        else:
            hi = (lam, h, need - count)
        if lo is None:  # no bracket yet: a step down from the plain entries' price
            lam = max(1, int(lam / BRACKET_STEP))
            continue
        if hi is None:  # a step up; beyond every cell's dearest entry the count is as high as it gets,
            # and the bound tends to that count as lambda grows (doubled)
            lam = max(lam + 1, int(lam * BRACKET_STEP)) if lam < net.top else 2 * lam
            continue
        if hi[0] - lo[0] <= 1:
            break
        x = (hi[1] - lo[1] + lo[0] * lo[2] - hi[0] * hi[2]) / (lo[2] - hi[2])  # the lines meet
        top = lo[1] + (x - lo[0]) * lo[2]
        if top - max(v + l * need for l, v in out) <= DUAL_TOLERANCE * abs(top):
            break
        lam = int(min(max(round(x), lo[0] + 1), hi[0] - 1))
    return out


class _Network:
    """The flow network of Lemma 3 (arc prices in scaled integer units), solved per lambda.

    Nodes: ``v_in = i`` and ``v_out = m + i`` for the ``i``-th of the ``m`` cells, the hub
    ``2 m``, the sink ``2 m + 1``, the root ``2 m + 2``, then one source per start cell."""

    def __init__(self, problem: Problem, arcs, counted: np.ndarray):
        """``arcs``: (``_union_arcs``, their ``arc_prices``); ``counted``: the cells of the network."""
        n = problem.grid.n_cells
        (src, dst, t), (c, in2) = arcs
        self.scale = S = max(1, -(-COST_UNITS // int(t.min())))
        cells = self.cells = np.flatnonzero(counted)
        m = self.m = cells.size
        pos = np.full(n, -1)
        pos[cells] = np.arange(m)
        self.hub, self.sink, self.root = 2 * m, 2 * m + 1, 2 * m + 2
        self.k = len(problem.robots)
        self._parts: list[tuple[np.ndarray, ...]] = []
        idx = np.arange(m)
        self._add(idx, m + idx, 1, 0)  # the first m arcs: v_in -> v_out (their cost is -lambda)
        # arcs priced at least the hub's entry are left out: the hub gives the same cell for no more
        inner = (pos[src] >= 0) & (pos[dst] >= 0) & (c < in2[dst])
        self._add(m + pos[src[inner]], pos[dst[inner]], 1, S * c[inner])
        jump = np.isfinite(in2[cells])
        self._add(m + idx, self.hub, 1, 0)
        self._add(np.full(int(jump.sum()), self.hub), idx[jump], 1, S * in2[cells][jump].astype(np.int64))
        self._add(m + idx, self.sink, 1, 0)
        self.n_nodes = self._sources(problem, src, dst, c, pos)
        self.tails, self.heads, self.caps, self.costs = (np.concatenate(x) for x in zip(*self._parts))
        entry = np.full(n, np.inf)  # each cell's cheapest priced way in
        np.minimum.at(entry, dst, c)
        entry = np.minimum(entry, in2)[cells]
        self.entry = np.sort(S * entry[np.isfinite(entry)])  # scaled, the finite ones
        self.top = int(self.entry[-1]) + 1 if self.entry.size else 1  # every cell pays at lambda = top

    def _add(self, a, b, cap, cost) -> None:
        tail = np.asarray(a, dtype=np.int64).ravel()
        self._parts.append((tail, *(np.broadcast_to(np.asarray(x, dtype=np.int64), tail.shape).ravel()
                                    for x in (b, cap, cost))))

    def _sources(self, problem: Problem, src, dst, c, pos) -> int:
        """One source per start cell holding ``g`` robots (fed by the root), its arcs out, and the
        root's bypass to the sink; the number of nodes."""
        starts: dict[int, int] = {}
        for r in problem.robots:
            starts[r.start_cell] = starts.get(r.start_cell, 0) + 1
        for node, (s, g) in enumerate(starts.items(), start=self.root + 1):
            out = (src == s) & (pos[dst] >= 0)
            self._add(np.full(int(out.sum()), node), pos[dst[out]], 1, self.scale * c[out])
            self._add([node], self.hub, g, 0)
            if pos[s] >= 0:  # an unexplored start: explored by a one-step wait
                self._add([node], pos[s], 1, self.scale)
            self._add([self.root], node, g, 0)
        self._add([self.root], self.sink, self.k, 0)
        return self.root + 1 + len(starts)

    def solve(self, lam: int, flows: bool = False) -> tuple[int, int] | None:
        """(g(lambda): the least cost of a flow, the cells it explores) for the reward ``lambda``
        (``flows``: and the flow on every arc); None when the solver does not prove an optimum
        (then nothing is claimed for this lambda)."""
        f = min_cost_flow.SimpleMinCostFlow()
        costs = self.costs.copy()
        costs[: self.m] = -lam
        arcs = f.add_arcs_with_capacity_and_unit_cost(self.tails, self.heads, self.caps, costs)
        supplies = np.zeros(self.n_nodes, dtype=np.int64)
        supplies[self.root], supplies[self.sink] = self.k, -self.k
        f.set_nodes_supplies(np.arange(self.n_nodes), supplies)
        if f.solve() != f.OPTIMAL:
            return None
        count = int(f.flows(arcs[: self.m]).sum())
        return (int(f.optimal_cost()), count) + ((f.flows(arcs),) if flows else ())


def _union_arcs(problem: Problem, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moving arcs of the fleet's profiles, each (src, dst) once at its least bound duration."""
    keys, durs = [], []
    for key in sorted({r.profile for r in problem.robots}):
        c = problem.costs[key]
        moving = c.src != c.dst
        keys.append(c.src[moving].astype(np.int64) * n + c.dst[moving])
        durs.append(c.bound_durations[moving].astype(np.int64))
    keys, durs = np.concatenate(keys), np.concatenate(durs)
    order = np.lexsort((durs, keys))
    keys, durs = keys[order], durs[order]
    first = np.concatenate([[True], keys[1:] != keys[:-1]])
    keys, durs = keys[first], durs[first]
    return keys // n, keys % n, durs


def arc_prices(arcs, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lemma 2's prices on ``arcs`` (``_union_arcs``): per arc ``c(u, v)`` (steps, integer) and per
    cell ``in2`` (steps; inf where no two-arc walk enters it), lower bounds on ``d``."""
    src, dst, t = arcs
    p2, in2, out2 = _two_arc(src, dst, t, n)
    c = np.minimum(np.minimum(t, p2), np.maximum(in2[dst], out2[src]) + int(t.min()))
    return c.astype(np.int64), in2


def _two_arc(src, dst, t, n):
    """(per arc u -> v the quickest two-arc walk u -> w -> v, inf if none; per cell ``in2``, ``out2``:
    the quickest two-arc walks into it from another cell and out of it into another cell). The arcs
    are sorted by ``src * n + dst``, each pair once (``_union_arcs``)."""
    order = np.argsort(src, kind="stable")
    start = np.searchsorted(src[order], np.arange(n + 1))
    deg = start[dst + 1] - start[dst]  # arcs out of each arc's head
    first = np.repeat(np.arange(src.size), deg)  # arc a = u -> w, then ...
    offs = np.arange(first.size) - np.repeat(np.cumsum(deg) - deg, deg)
    second = order[start[dst[first]] + offs]  # ... arc b = w -> x
    u, x, cost = src[first], dst[second], t[first] + t[second]
    proper = u != x
    u, x, cost = u[proper], x[proper], cost[proper].astype(float)
    in2, out2 = np.full(n, np.inf), np.full(n, np.inf)
    np.minimum.at(in2, x, cost)
    np.minimum.at(out2, u, cost)
    arc_key = src.astype(np.int64) * n + dst  # sorted (``_union_arcs``)
    pair = u.astype(np.int64) * n + x
    at = np.clip(np.searchsorted(arc_key, pair), 0, max(arc_key.size - 1, 0))
    hit = arc_key[at] == pair if arc_key.size else np.zeros(pair.size, dtype=bool)
    p2 = np.full(src.size, np.inf)
    np.minimum.at(p2, at[hit], cost[hit])
    return p2, in2, out2
