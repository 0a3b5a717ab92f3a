"""Local search on a fleet plan: each robot's sequence of explored cells, and the cells between robots.

The plan is read as one **sequence of cells to explore** per robot (after the mission so far:
cells explored before are never explored again, a busy robot starts when it is free) (the cells it explores,
in order); a sequence is walked along quickest routes (fewest epochs, then least motion
energy, over the robot's own arcs: multi-epoch moves, terrain, blocked cells as they are
in its cost table). ERR needs ``required`` cells, so the search keeps exactly that many in
the sequences and minimises the latest finish, the fleet's mission time, with moves that

* **drop** the tail: cells explored after the mission ends are not needed;
* **relocate** a cell of a robot that finishes last to another robot (best insertion
  next to one of its cells, or at its end) that then still finishes earlier;
* **exchange** a cell of a robot that finishes last for a cell nobody explores, added to
  another robot;
* **2-opt** (reverse a window of a sequence; arcs are directed, so the reversed window's
  own cost is recomputed) and **or-opt** (move one cell elsewhere in the same sequence) on
  the robots that finish last.

Energy- and battery-aware: a move is kept only if every robot it touches still pays, at the
new mission time, its base energy for every epoch, the motion energy of its routes and the
exploring energy of its cells within ``battery - reserve`` (and the return energy when asked).
The score is a proxy (routes as if no robot crossed another's fresh cells); every improvement
is checked exactly: the sequences are turned into routes, through ``assemble_plan`` and
``battery_ok``, and only a plan that is valid and better than the incumbent is kept. The search
ends at a local optimum or at the deadline.
"""

from __future__ import annotations

import math
import random
from collections import OrderedDict

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sarplan.problem import return_energy
from sarplan.solvers.budget import Budget
from sarplan.solvers.timeline import assemble_plan, battery_ok, leading_wait, plan_energy
from sarplan.types import ArcCosts, Plan, Problem

SCALE = 1e9  # lexicographic weight: epochs * SCALE + motion energy (J)
MAX_CELLS = 5000  # above this the all-sources rows would not fit; the search is skipped
WINDOW = 25  # 2-opt window
ROUNDS_PER_STEP = 20  # local-search rounds one work step allows (deterministic mode)


class _Paths:
    """Quickest (then least-energy) routes of one cost table, one Dijkstra row per source, cached."""

    def __init__(self, costs: ArcCosts, n: int, max_rows: int):
        moving = costs.src != costs.dst
        w = costs.epochs[moving].astype(float) * SCALE + np.maximum(costs.energy_J[moving], 0.0)
        self.g = csr_matrix((w, (costs.src[moving], costs.dst[moving])), shape=(n, n))
        self.index = costs.index
        self.epochs = costs.epochs
        self.rows: OrderedDict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self.max_rows = max_rows
        # an arc of the quickest move is the one quickest route between its cells (any other takes two
        # moves or more): its steps and energy need no Dijkstra row
        quick = costs.epochs[moving].min() if moving.any() else 0
        sel = moving & (costs.epochs == quick)
        self.direct = {(a, b): (float(ep), max(float(en), 0.0)) for a, b, ep, en in
                       zip(costs.src[sel].tolist(), costs.dst[sel].tolist(), costs.epochs[sel].tolist(),
                           costs.energy_J[sel].tolist())}

    def row(self, a: int):
        hit = self.rows.get(a)
        if hit is not None:
            self.rows.move_to_end(a)
            return hit
        dist, pred = dijkstra(self.g, directed=True, indices=a, return_predecessors=True)
        ok = np.isfinite(dist)
        ep = np.where(ok, np.floor(np.where(ok, dist, 0.0) / SCALE), np.inf)
        en = np.where(ok, dist - np.where(ok, ep, 0.0) * SCALE, np.inf)
        ep[a], en[a] = 0.0, 0.0
        hit = (ep, en, pred)
        self.rows[a] = hit
        if len(self.rows) > self.max_rows:
            self.rows.popitem(last=False)
        return hit

    def d(self, a: int, b: int) -> float:
        hit = self.direct.get((a, b))
        return hit[0] if hit is not None else self.row(a)[0][b]

    def step(self, a: int, b: int) -> tuple[float, float]:
        """(steps, motion energy) of the quickest route from ``a`` to ``b``."""
        if a == b:
            return 0.0, 0.0
        hit = self.direct.get((a, b))
        if hit is not None:
            return hit
        ep, en, _ = self.row(a)
        return ep[b], en[b]

    def legs(self, a: int, b: int) -> list[tuple[int, int, int]]:
        if a == b:
            return []
        if (a, b) in self.direct:
            return [(a, b, int(self.epochs[self.index[(a, b)]]))]
        _, _, pred = self.row(a)
        cells = [b]
        while cells[-1] != a:
            p = int(pred[cells[-1]])
            if p < 0:
                raise ValueError("no route")
            cells.append(p)
        cells.reverse()
        return [(u, v, int(self.epochs[self.index[(u, v)]])) for u, v in zip(cells, cells[1:])]


class _State:
    def __init__(self, problem: Problem, plan: Plan, paths: dict[str, _Paths]):
        self.problem = problem
        self.robots = problem.robots
        self.P = [paths[r.profile] for r in problem.robots]
        self.seq: list[list[int]] = []
        self.wait_first: list[bool] = []
        for robot, route in zip(problem.robots, plan.routes):
            cells = [leg.dst for leg in route.legs if leg.explores]
            first = next((leg for leg in route.legs if leg.explores), None)
            wf = (first is not None and first.src == first.dst == robot.start_cell
                  and first.start_epoch == robot.free_from)
            self.wait_first.append(wf)
            self.seq.append(cells[1:] if wf else cells)
        self.spare = [r.battery_J - r.reserve_J for r in problem.robots]
        self.base = [problem.costs[r.profile].base_epoch_J for r in problem.robots]
        self.explore = [problem.costs[r.profile].explore_J for r in problem.robots]
        self.back = [return_energy(problem, r) for r in problem.robots]
        at0 = int(problem.explored_at_start.sum())  # start cells by convention, and the mission so far
        self.need = problem.required_cells - at0 - sum(self.wait_first)

    # --- per robot timeline
    def times(self, i: int, seq: list[int] | None = None) -> tuple[list[float], float]:
        """Arrival epochs at each cell of the sequence, and its motion + exploring energy."""
        seq = self.seq[i] if seq is None else seq
        P = self.P[i]
        t = self.robots[i].free_from + (1.0 if self.wait_first[i] else 0.0)  # a busy robot starts when free
        e = float(self.explore[i][self.robots[i].start_cell]) if self.wait_first[i] else 0.0
        here = self.robots[i].start_cell
        out = []
        ex = self.explore[i]
        for c in seq:
            ep, en = P.step(here, c)
            t += ep
            e += en + ex[c]
            out.append(t)
            here = c
        return out, e

    def energy_ok(self, i: int, energy: float, M: float, seq: list[int]) -> bool:
        need = energy + M * self.base[i]
        if self.back[i] is not None:
            end = seq[-1] if seq else self.robots[i].start_cell
            need += self.back[i][end]
        return need <= self.spare[i] + 1e-6

    def raw(self) -> list[list[tuple[int, int, int]]]:
        out = []
        for i, r in enumerate(self.robots):
            legs = leading_wait(r) + ([(r.start_cell, r.start_cell, 1)] if self.wait_first[i] else [])
            here = r.start_cell
            for c in self.seq[i]:
                legs.extend(self.P[i].legs(here, c))
                here = c
            out.append(legs)
        return out


def improve_plan(problem: Problem, plan: Plan, lb: int, budget: Budget, rng: random.Random, progress=None) -> Plan:
    """The best plan found by local search from ``plan`` (``plan`` itself if nothing better)."""
    n = problem.grid.n_cells
    if n > MAX_CELLS or budget.over():
        return plan
    max_rows = max(64, int(2.5e8 // (24 * n)))
    paths = {key: _Paths(c, n, max_rows) for key, c in problem.costs.items()}
    st = _State(problem, plan, paths)
    best, best_key = plan, (plan.mission_epochs, plan_energy(plan))
    used = np.zeros(n, dtype=bool)
    for s in st.seq:
        used[s] = True
    for i, r in enumerate(problem.robots):
        if st.wait_first[i] or problem.start_explored:
            used[r.start_cell] = True
    used |= problem.explored_at_start  # explored before: never explored again
    explorable = problem.grid.explorable
    out = {key: _neighbours(c, n) for key, c in problem.costs.items()}
    _truncate(st, used)
    # the plan itself needs no check: the first one comes when the sequences' finish gets earlier than
    # the first round's (arrival times are never negative, so that is the sequences' latest finish)
    checked_M = None
    rounds = 0
    while not budget.over(rounds // ROUNDS_PER_STEP):
        rounds += 1
        T = [st.times(i) for i in range(len(st.seq))]
        F = [t[-1] if t else 0.0 for t, _ in T]
        M = max(F)
        if checked_M is None:
            checked_M = M
        if M < checked_M - 0.5 or M <= lb:
            cand = assemble_plan(problem, st.raw(), plan.info)
            if cand.meets_err and battery_ok(problem, cand):
                key = (cand.mission_epochs, plan_energy(cand))
                if key < best_key:
                    best, best_key = cand, key
                    if progress:
                        progress(best.mission_epochs)
            checked_M = M
            if best.mission_epochs <= lb:
                break
        crit = [i for i in range(len(F)) if F[i] >= M - 0.5]
        improved = False
        for i in rng.sample(crit, len(crit)):
            if budget.over(rounds // ROUNDS_PER_STEP):
                break
            if _two_opt(st, i, T[i][0], M) or _relocate(st, i, T, F, M, used, out, explorable, rng):
                improved = True
                break
        if not improved:
            break
    return best


def _neighbours(c: ArcCosts, n: int) -> list[list[int]]:
    nb: list[list[int]] = [[] for _ in range(n)]
    for s, d in zip(c.src.tolist(), c.dst.tolist()):
        if s != d:
            nb[s].append(d)
    return nb


def _truncate(st: _State, used: np.ndarray) -> None:
    """Keep only the ``need`` earliest cells (the others are explored after ERR is met)."""
    events = []
    for i in range(len(st.seq)):
        t, _ = st.times(i)
        events.extend((ti, i, j) for j, ti in enumerate(t))
    events.sort()
    keep = [0] * len(st.seq)
    for _, i, j in events[: st.need]:
        keep[i] = max(keep[i], j + 1)
    for i in range(len(st.seq)):
        for c in st.seq[i][keep[i]:]:
            used[c] = False
        st.seq[i] = st.seq[i][: keep[i]]


def _two_opt(st: _State, i: int, t: list[float], M: float) -> bool:
    """First improving window reversal or single-cell shift in robot ``i``'s sequence."""
    seq = st.seq[i]
    P = st.P[i]
    m = len(seq)
    if m < 3:
        return False
    start = st.robots[i].start_cell
    F = t[-1]

    def node(j):
        return start if j < 0 else seq[j]

    for a in range(-1, m - 2):
        pa = node(a)
        rev = 0.0  # cost of seq[a+1..b] walked backwards
        fwd = 0.0
        for b in range(a + 2, min(m, a + 2 + WINDOW)):
            rev += P.d(seq[b], seq[b - 1])
            fwd += P.d(seq[b - 1], seq[b])
            old = P.d(pa, seq[a + 1]) + fwd + (P.d(seq[b], seq[b + 1]) if b + 1 < m else 0.0)
            new = P.d(pa, seq[b]) + rev + (P.d(seq[a + 1], seq[b + 1]) if b + 1 < m else 0.0)
            if new < old - 0.5:
                cand = seq[: a + 1] + seq[a + 1 : b + 1][::-1] + seq[b + 1 :]
                if _accept(st, i, cand, F):
                    return True
    return False


def _accept(st: _State, i: int, cand: list[int], F_old: float) -> bool:
    t, e = st.times(i, cand)
    Fi = t[-1] if t else 0.0
    if Fi >= F_old - 0.5 or not st.energy_ok(i, e, F_old, cand):
        return False
    st.seq[i] = cand
    return True


def _best_insert(st: _State, q: int, x: int, anchors: list[int]) -> tuple[float, int]:
    """Cheapest insertion (added epochs, position) of cell ``x`` into robot ``q``'s sequence."""
    seq = st.seq[q]
    P = st.P[q]
    start = st.robots[q].start_cell
    best = (math.inf, -1)
    for pos in anchors:  # insert before position pos (pos == len: append)
        prev = start if pos == 0 else seq[pos - 1]
        add = P.d(prev, x)
        if pos < len(seq):
            add += P.d(x, seq[pos]) - P.d(prev, seq[pos])
        if add < best[0]:
            best = (add, pos)
    return best


def _additions(st: _State, q: int, used, out, explorable, limit: float):
    """Cells nobody explores, next to robot ``q``'s cells: (added epochs, cell, position), cheapest first."""
    seq = st.seq[q]
    nb = out[st.robots[q].profile]
    found = {}
    here = [st.robots[q].start_cell] + seq
    for j, c in enumerate(here):
        for x in nb[c]:
            if explorable[x] and not used[x]:
                add, pos = _best_insert(st, q, x, [j, j + 1] if j < len(seq) else [j])
                if add < limit and add < found.get(x, (math.inf,))[0]:
                    found[x] = (add, pos)
    return sorted((a, x, pos) for x, (a, pos) in found.items())


def _relocate(st: _State, i: int, T, F, M: float, used, out, explorable, rng) -> bool:
    """Take a cell off critical robot ``i``: move it to another robot, or swap it for an unused cell."""
    seq = st.seq[i]
    m = len(seq)
    if m == 0:
        return False
    P = st.P[i]
    start = st.robots[i].start_cell
    pos_of = {}
    for q, s in enumerate(st.seq):
        for j, c in enumerate(s):
            pos_of[c] = (q, j)
    k = len(st.seq)
    nb_i = out[st.robots[i].profile]
    removals = []
    for j in range(m - 1, max(-1, m - 80), -1):  # the tail first: it sets the finish
        c = seq[j]
        prev = start if j == 0 else seq[j - 1]
        save = P.d(prev, c) + (P.d(c, seq[j + 1]) - P.d(prev, seq[j + 1]) if j + 1 < m else 0.0)
        if save >= 0.5:
            removals.append((save, j))
    removals.sort(reverse=True)
    others = [q for q in range(k) if q != i and F[q] < M - 1.5]
    pool = None
    for save, j in removals[:20]:
        c = seq[j]
        rest = seq[:j] + seq[j + 1 :]
        ti, ei = st.times(i, rest)
        if not st.energy_ok(i, ei, M, rest):
            continue
        cands = []  # relocate c next to a neighbour of another robot's, or at the end of one with time left
        for d in nb_i[c]:
            if d in pos_of and pos_of[d][0] != i:
                q, jq = pos_of[d]
                cands.append((q, [jq, jq + 1]))
        cands.extend((q, [len(st.seq[q])]) for q in others)
        for q, anchors in cands:
            if F[q] >= M - 1.5:
                continue
            add, pos = _best_insert(st, q, c, anchors)
            if F[q] + add >= M - 0.5:
                continue
            new_q = st.seq[q][:pos] + [c] + st.seq[q][pos:]
            tq, eq = st.times(q, new_q)
            if st.energy_ok(q, eq, M, new_q):
                st.seq[q], st.seq[i] = new_q, rest
                return True
        if pool is None:  # exchange: c goes back to the pool, an unused cell joins a robot with time left
            pool = []
            for q in others:
                pool.extend((a, q, x, pos) for a, x, pos in _additions(st, q, used, out, explorable, M - 0.5 - F[q])[:8])
            pool.sort()
        for add, q, x, pos in pool:
            if x == c or used[x]:
                continue
            new_q = st.seq[q][:pos] + [x] + st.seq[q][pos:]
            tq, eq = st.times(q, new_q)
            if tq[-1] < M - 0.5 and st.energy_ok(q, eq, M, new_q):
                st.seq[q], st.seq[i] = new_q, rest
                used[c], used[x] = False, True
                return True
    return False
