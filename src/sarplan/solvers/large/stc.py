"""Spanning-tree coverage walks inside each robot's region (Gabriely & Rimon), woven with the rest.

Gabriely & Rimon ("Spanning-tree based coverage of continuous areas by a mobile robot",
Ann. Math. Artif. Intell. 2001): on the 2 x 2-coarsened grid, a walk around a spanning
tree of the mega-cells, keeping the tree on one side, visits every fine cell of those
mega-cells exactly once and returns next to where it began: ``4 m`` cells in ``4 m - 1``
straight moves, nothing lost. Built here without recursion: every mega-cell starts as the
4-cycle of its fine cells, and each tree edge splices the two cycles it joins (drop the
two facing sides, add the two crossing links), which leaves one Hamiltonian cycle of the
fine cells.

"Where the region allows it": only **full** mega-cells (all four fine cells to explore,
owned by the robot) get cycles, one per 4-connected component. The walk (``_Weaver``)
grows from the start and weaves in those cycles and every other cell of the region
(partly blocked or partly targeted mega-cells, odd rows and columns) at one move per
cell where the grid allows it, at the least extra length elsewhere, untangles its jumps
by 2-opt reversals, and ends in a dead end it would otherwise walk back out of (Posa
rotations bring the rest of the walk's end beside it: the makespan is a path, not a
tour). Then ``darp_stc_routes`` evens the walks out: partitions again with shares scaled
by each walk's cells per step (robots sharing a start fanned out to their
sectors first, where that is better), trades border cells between neighbouring regions,
moves detour cells to walks that pass them (``polish``); routes are cut where their
batteries run out.
"""

from __future__ import annotations

import heapq

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from sarplan.solvers.large.factor import region_cycles, walk_path
from sarplan.solvers.large.darp import FOUR, Launch, darp_regions, fan_out, mega_layout, stay
from sarplan.solvers.large.graph import arc_table, grid_nbrs, has_arc, step_between, steps_between, symmetric_arcs
from sarplan.solvers.large.polish import polish
from sarplan.solvers.timeline import RawLeg, assemble_plan, leading_wait
from sarplan.types import ArcCosts, Problem, SolveInfo, Status

RETUNE_ROUNDS = 4  # partitions per DARP candidate, each share scaled by the last walks' cells per step
# the retuning stops after this many rounds in a row without a shorter longest walk (on the obstacle
# instances of benchmarks/darp_compare.py, walked over fine-grid cycles, the second round wins now and
# then, the third never did)
ROUND_PATIENCE = 1
SHARED_ROUND_PATIENCE = 2  # where robots share a start (walks from a fan's cells vary more from round to round)
TRADES = 12  # border trades between regions per partition, to even out the walks
TRADE_WORK = 20_000  # cells re-woven at most by the trades of one DARP candidate
TRADE_CANDIDATES = 8  # cell groups tried per pair of neighbouring regions
TAIL_PASSES = 8  # segments moved to the walk's end at most
ROUTE_REACH = 2.0  # a jump's route is searched within this many slowest moves per grid step first
SNAKE = 6  # longest run of leftover cells woven in between two neighbouring walk cells
UNTANGLE_MOVES = 400  # 2-opt reversals at most when the walk's jumps are untangled
POCKET = 40  # longest run of cells (a dead end walked back out of) moved to the walk's end by rotations
POCKET_PASSES = 4  # runs moved to the walk's end at most
ROTATIONS = 50  # rotated paths tried at most per run (best-first: the end nearest the run first)
POCKET_RUNS = 12  # runs tried at most per pass (the most promising first)


def stc_cycle(rows: int, cols: int, full: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """(n_cells, 2) the two cycle neighbours of every fine cell of the ``full`` mega-cells (-1 elsewhere).

    ``full`` is a flat bool mask over the mega-cells; they must be 4-connected (one tree).
    """
    R, C, _ = mega_layout(rows, cols)
    n = rows * cols
    units = np.flatnonzero(full)
    nb = np.full((n, 2), -1, dtype=np.int64)
    if units.size == 0:
        return nb
    i, j = np.divmod(units, C)
    a = 2 * i * cols + 2 * j  # fine cells of each unit: a (low row, low col), b, c, d counter-clockwise
    b, d = a + 1, a + cols
    c = d + 1
    ring = np.concatenate([_key(a, b, n), _key(b, c, n), _key(c, d, n), _key(d, a, n)])
    tu, tv = _tree(units, full, R, C, rng)
    removed, added = [], []
    for horizontal in (True, False):
        sel = (tv - tu == 1) if horizontal else (tv - tu == C)
        u, v = tu[sel], tv[sel]
        ua = 2 * (u // C) * cols + 2 * (u % C)
        va = 2 * (v // C) * cols + 2 * (v % C)
        if horizontal:  # drop u's east side and v's west side, link across
            removed += [_key(ua + 1, ua + cols + 1, n), _key(va, va + cols, n)]
            added += [_key(ua + 1, va, n), _key(ua + cols + 1, va + cols, n)]
        else:  # drop u's north side and v's south side, link across
            removed += [_key(ua + cols, ua + cols + 1, n), _key(va, va + 1, n)]
            added += [_key(ua + cols, va, n), _key(ua + cols + 1, va + 1, n)]
    edges = np.concatenate([ring[~np.isin(ring, np.concatenate(removed))], *added]) if removed else ring
    p, q = np.divmod(edges, n)
    ends, other = np.concatenate([p, q]), np.concatenate([q, p])
    order = np.argsort(ends, kind="stable")
    ends, other = ends[order], other[order]
    nb[ends[0::2], 0] = other[0::2]
    nb[ends[1::2], 1] = other[1::2]
    return nb


def _key(p: np.ndarray, q: np.ndarray, n: int) -> np.ndarray:
    return np.minimum(p, q) * n + np.maximum(p, q)


def _tree(units: np.ndarray, full: np.ndarray, R: int, C: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Edges (u < v) of a spanning tree of the full mega-cells (4-adjacency, random weights for variety)."""
    right = units[(units % C < C - 1)]
    right = right[full[right + 1]]
    up = units[units // C < R - 1]
    up = up[full[up + C]]
    u_list = np.concatenate([right, up])
    v_list = np.concatenate([right + 1, up + C])
    if u_list.size == 0:
        return u_list, v_list
    w = 1.0 + (rng.random(u_list.size) if rng is not None else np.zeros(u_list.size))
    g = coo_matrix((w, (u_list, v_list)), shape=(R * C, R * C)).tocsr()
    t = minimum_spanning_tree(g).tocoo()
    row, col = t.row.astype(np.int64), t.col.astype(np.int64)  # scipy's int32 overflows in _key beyond 46,340 cells
    return np.minimum(row, col), np.maximum(row, col)


def walk_cycle(nb: np.ndarray, start: int, reverse: bool = False) -> list[int]:
    """The cells of the cycle through ``start``, in walking order from it."""
    seq = [start]
    prev, here = start, int(nb[start, 1 if reverse else 0])
    if here < 0:
        return seq
    while here != start:
        if len(seq) >= nb.shape[0]:
            raise ValueError("not a cycle: the spanning-tree splice left a fine cell without two neighbours")
        seq.append(here)
        a, b = nb[here]
        prev, here = here, int(b if a == prev else a)
    return seq


def full_units(problem: Problem, owner: np.ndarray, robot: int) -> np.ndarray:
    """Flat mask of the mega-cells whose four fine cells all belong to ``robot``'s region."""
    grid = problem.grid
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    mine = owner == robot
    count = np.bincount(unit_of[mine], minlength=R * C)
    return count == 4


def region_sequence(problem: Problem, owner: np.ndarray, robot: int, rng: np.random.Generator | None = None,
                    start: int | None = None, fine: bool = True) -> list[int]:
    """The order in which ``robot`` explores its region: cycles through its cells, woven together.

    The cycles are the fine-grid ones of ``factor.region_cycles`` (a path from the start and
    cycles through partly blocked mega-cells too), or, where those leave more cells off their
    cycles than the spanning-tree ones would, the STC cycle of each 4-connected set of full
    mega-cells. The walk grows from the start (see ``_Weaver``): the cycles and every other
    cell of the region are woven in, losslessly where the grid allows it, at the least extra
    length elsewhere. ``start``: where the walk begins when not at the robot's start cell (its
    cell in a shared start's fan, explored on the way there).
    """
    grid = problem.grid
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    todo = owner == robot
    full = full_units(problem, owner, robot)
    leftover = int(todo.sum()) - 4 * int(full.sum())  # cells the spanning-tree cycles leave to weave in
    nb = None  # the cycles, once chosen
    if fine:
        first = problem.robots[robot].start_cell if start is None else start
        table = arc_table(problem.costs[problem.robots[robot].profile], grid.n_cells, grid.cols)
        nb, comp = region_cycles(grid.rows, grid.cols, todo, table, first, rng)
        if int((todo & (comp == 0)).sum()) >= leftover:
            nb = None
    if nb is None:  # the spanning-tree cycles where the fine-grid ones would leave more cells off
        nb = stc_cycle(grid.rows, grid.cols, full, rng)
        lab, _ = ndimage.label(full.reshape(R, C), structure=FOUR)
        comp = np.where(nb[:, 0] >= 0, lab.reshape(-1)[unit_of], 0)  # per fine cell: its cycle
    reverse = bool(rng.random() < 0.5) if rng is not None else False
    return _Weaver(problem, problem.robots[robot], nb, comp, todo, reverse, start).run()


class _Weaver:
    """Grows one robot's walk (a path from its start) over its region, one piece at a time.

    Pieces are the cycles (``region_sequence``) and the single leftover cells; a path from
    the start (``factor.region_cycles``) is the walk's beginning. Lossless moves, tried first
    wherever the walk changes (a work queue):

    * **splice** a cycle next to a straight step ``c -> d`` of the walk that runs parallel
      to one of the cycle's steps ``x - y`` (``x`` beside ``c``, ``y`` beside ``d``): the
      walk becomes ``c -> x -> (around the cycle) -> y -> d`` (a spanning-tree edge, in effect);
    * **pair** two adjacent leftover cells ``x, y`` beside such a step: ``c -> x -> y -> d``;
    * **extend** the walk's end by a piece next to it.

    Each of these adds exactly one move per cell. When none applies, the piece next to the
    walk that lengthens it least is inserted (a lone cell: one extra move on a 4-grid, whose
    colouring makes a lossless single insertion impossible), unless reaching the pending
    cell nearest the walk's end costs less (a dead end behind a one-cell passage is best
    left for last); a piece that touches no walk cell is reached that way too (a jump along
    the robot's quickest route).
    """

    def __init__(self, problem: Problem, robot, nb: np.ndarray, comp: np.ndarray, todo: np.ndarray, reverse: bool,
                 start: int | None = None):
        grid = problem.grid
        self.rows, self.cols = grid.rows, grid.cols
        n = grid.n_cells
        costs = problem.costs[robot.profile]
        self.arc = costs.index
        self.steps = costs.epochs
        self.q = costs.quickest_steps
        self.table = arc_table(costs, n, self.cols)
        self.blocked = ~grid.explorable
        self.symmetric = symmetric_arcs(costs, n, self.cols)
        self.returns = bool(problem.returns)  # the robots come back: a walk's end is no cheaper place
        self.nb, self.comp, self.reverse = nb, comp, reverse
        self.start = robot.start_cell if start is None else start
        self.nxt = np.full(n, -1, dtype=np.int64)
        self.prv = np.full(n, -1, dtype=np.int64)
        self.in_walk = np.zeros(n, dtype=bool)
        self.in_walk[self.start] = True
        self.tail = self.start
        self.pending = todo.copy()
        self.explore_start = start is None and bool(todo[self.start]) and not problem.start_explored
        self.pending[self.start] = False
        self.fixed = 1 + int(self.explore_start)  # leading cells a walk keeps first: the start and its exploring wait
        self.left = int(self.pending.sum())
        self.frontier: set[int] = set()
        self.queue: list[int] = []
        if comp[self.start] and (nb[self.start] < 0).any():  # the start's own path first (``factor``)
            self._link(self.start, walk_path(nb, self.start)[1:])
        elif comp[self.start]:  # the start's own cycle first, walked from the start
            self._link(self.start, walk_cycle(nb, self.start, reverse)[1:])
        else:
            self._touch([self.start])

    # --- geometry
    def _nbrs(self, c: int) -> list[int]:
        return grid_nbrs(c, self.rows, self.cols)

    def _beside(self, d: int, c: int, x: int) -> int:
        """The cell beside ``d`` as ``x`` is beside ``c`` (-1 off the grid)."""
        (rc, kc), (rx, kx), (rd, kd) = divmod(c, self.cols), divmod(x, self.cols), divmod(d, self.cols)
        ry, ky = rd + rx - rc, kd + kx - kc
        return ry * self.cols + ky if 0 <= ry < self.rows and 0 <= ky < self.cols else -1

    def _d(self, a: int, b: int) -> float:
        if a < 0 or b < 0 or a == b:
            return 0.0
        arc = self.arc.get((a, b))
        if arc is not None:
            return float(self.steps[arc])
        (ra, ka), (rb, kb) = divmod(a, self.cols), divmod(b, self.cols)
        return float(self.q * (abs(ra - rb) + abs(ka - kb)))

    def _est(self, a: int, b: int) -> float:
        """``steps_between`` for one pair of cells."""
        return step_between(self.table, self.q, self.cols, self.blocked, a, b)

    def _adj(self, a: int, b: int) -> bool:
        return (a, b) in self.arc

    # --- the walk
    def _piece(self, x: int, end: int = -1) -> list[int]:
        """The cells of ``x``'s piece in walking order from ``x`` (ending at ``end`` when given)."""
        c = int(self.comp[x])
        if c == 0:
            return [x]
        rev = self.reverse if end < 0 else bool(self.nb[x, 0] == end)
        return walk_cycle(self.nb, x, rev)

    def _link(self, a: int, cells: list[int]) -> None:
        """Put ``cells`` into the walk right after ``a``."""
        b = int(self.nxt[a])
        chain = [a] + cells + ([b] if b >= 0 else [])
        self.nxt[chain[:-1]] = chain[1:]
        self.prv[chain[1:]] = chain[:-1]
        if b < 0:
            self.tail = cells[-1]
        self.in_walk[cells] = True
        self.left -= int(self.pending[cells].sum())  # a cycle may hold cells with nothing to do (the start)
        self.pending[cells] = False
        self._touch(cells + [a] + ([b] if b >= 0 else []))

    def _touch(self, cells: list[int]) -> None:
        for c in cells:
            self.frontier.discard(c)
            for x in self._nbrs(c):
                if self.pending[x]:
                    self.frontier.add(x)
                    self.queue.append(x)

    def _lossless(self, x: int) -> bool:
        """Weave ``x``'s piece in at one move per cell, if some walk step allows it."""
        cx = int(self.comp[x])
        for c in self._nbrs(x):
            if not self.in_walk[c] or not self._adj(c, x):
                continue
            if c == self.tail:
                self._link(c, self._piece(x))
                return True
            for d, after in ((int(self.nxt[c]), True), (int(self.prv[c]), False)):
                if d < 0 or abs(d - c) not in (1, self.cols) or (abs(d - c) == 1 and d // self.cols != c // self.cols):
                    continue
                if not cx:  # leftover cells: a snake of them from beside c to beside d
                    snake = self._snake(x, d)
                    if snake is not None:
                        self._link(c, snake) if after else self._link(d, snake[::-1])
                        return True
                    continue
                y = self._beside(d, c, x)
                if y < 0 or not self.pending[y] or int(self.comp[y]) != cx or y not in (self.nb[x, 0], self.nb[x, 1]):
                    continue
                if after and self._adj(y, d):  # c -> x ... y -> d
                    self._link(c, self._piece(x, y))
                    return True
                if not after and self._adj(d, y) and self._adj(x, c):  # d -> y ... x -> c
                    self._link(d, self._piece(y, x))
                    return True
        return False

    def _snake(self, x: int, d: int) -> list[int] | None:
        """Shortest path of pending leftover cells from ``x`` to a cell beside ``d`` (at most SNAKE cells)."""
        for depth in range(2, SNAKE + 1, 2):
            path = self._dfs([x], d, depth)
            if path is not None:
                return path
        return None

    def _dfs(self, path: list[int], d: int, depth: int) -> list[int] | None:
        u = path[-1]
        if len(path) == depth:
            return path if self._adj(u, d) and self._adj(d, u) and abs(u - d) in (1, self.cols) else None
        for v in self._nbrs(u):
            if self.pending[v] and not self.comp[v] and v not in path and self._adj(u, v) and self._adj(v, u):
                found = self._dfs(path + [v], d, depth)
                if found is not None:
                    return found
        return None

    def _cheapest(self) -> tuple[float, int, list[int]] | None:
        """(extra steps, walk cell to insert after, piece cells) of the frontier piece that lengthens the walk least."""
        best = None
        for x in sorted(self.frontier):
            if not self.pending[x]:
                continue
            piece = self._piece(x)
            first, last = piece[0], piece[-1]
            if len(piece) > 1:  # a cycle: it may end at either neighbour of x
                alt = self._piece(x, piece[1])
            for c in self._nbrs(x):
                if not self.in_walk[c]:
                    continue
                for a in (c, int(self.prv[c])):
                    if a < 0:
                        continue
                    b = int(self.nxt[a])
                    for cells in ([piece] if len(piece) == 1 else [piece, alt]):
                        extra = self._d(a, cells[0]) + (self._d(cells[-1], b) - self._d(a, b) if b >= 0 else 0.0)
                        extra -= self.q * len(cells)
                        if best is None or extra < best[0]:
                            best = (extra, a, cells)
        return best

    def _nearest_to_tail(self) -> tuple[float, int]:
        """(extra steps of a jump, pending cell) nearest the walk's end (straight-line steps)."""
        cand = np.flatnonzero(self.pending)
        r, k = np.divmod(cand, self.cols)
        tr, tk = divmod(self.tail, self.cols)
        dist = np.abs(r - tr) + np.abs(k - tk)
        j = int(np.argmin(dist))
        return float(self.q * (dist[j] - 1)), int(cand[j])

    def run(self) -> list[int]:
        while self.left > 0:
            while self.queue:
                x = self.queue.pop()
                if self.pending[x]:
                    self._lossless(x)
            if self.left <= 0:
                break
            pick = self._cheapest()
            jump, x = self._nearest_to_tail()
            if pick is None or jump < pick[0]:  # a piece off the walk, or one cheaper to visit last
                self._link(self.tail, self._piece(x))
            else:
                self._link(pick[1], pick[2])
        out, c = [], int(self.nxt[self.start])
        while c >= 0:
            out.append(c)
            c = int(self.nxt[c])
        out = ([self.start] if self.explore_start else []) + out
        for _ in range(TAIL_PASSES):
            moved = self._last_segment(out)
            if moved is None:
                break
            out = moved
        return self._end_in_pocket(self._untangle(out))

    # --- the walk's end in a dead end (Posa rotations)
    def _end_in_pocket(self, seq: list[int]) -> list[int]:
        """The walk with runs it walks back out of (dead ends) moved to its end where that shortens it.

        A path need not come back: a dead end costs nothing when the walk ends there. A run
        ``cells[i..j]`` next to a jump whose removal leaves its two sides neighbours is taken
        out, the rest of the walk's end is moved by **Posa rotations** (the end ``t`` beside a
        walk cell ``v``: the part after ``v`` reversed, so ``v -> t`` is a step and ``v``'s old
        successor the new end; no cell added, no step lost on a symmetric grid) towards the
        run, and the run is walked last. Not where the robots must come back (a return plan: the
        walk's end is then no cheaper place than its middle).
        """
        if self.returns:
            return seq
        fixed = self.fixed
        cells = [self.start] + seq
        for _ in range(POCKET_PASSES):
            moved = self._pocket_last(cells, fixed)
            if moved is None:
                break
            cells = moved
        return cells[1:]

    def _rotations(self, walk: "_Rotated", fixed: int, cost: float):
        """(rotated walk, its new end, its steps) of each Posa rotation of ``walk`` (its first ``fixed``
        cells stay)."""
        n = walk.n
        t = walk.at(n - 1)
        for v in self._nbrs(t):
            if not walk.holds(v) or not self._adj(v, t):
                continue
            k = walk.pos(v)
            if k < fixed - 1 or k >= n - 2:
                continue
            new = walk.rotate(k)
            end = walk.at(k + 1)
            if self.symmetric:  # the reversed part costs what it did: only the two joins change
                c_new = cost - self._est(v, end) + self._est(v, t)
            else:
                c_new = self._cost(new.cells())
            yield new, end, c_new

    def _cost(self, cells) -> float:
        c = np.asarray(cells, dtype=np.int64)
        if c.size < 2:
            return 0.0
        return float(steps_between(self.table, self.q, self.cols, self.blocked, c[:-1], c[1:]).sum())

    def _pocket_runs(self, cells: list[int], fixed: int) -> list[tuple[int, int]]:
        """(i, j) of runs ``cells[i..j]`` beside a jump whose neighbours ``cells[i - 1]``, ``cells[j + 1]``
        are joined by an arc (taking the run out leaves no jump there)."""
        c = np.asarray(cells, dtype=np.int64)
        n = c.size
        jumps = np.flatnonzero(~has_arc(self.table, self.cols, c[:-1], c[1:]))
        out: list[tuple[int, int]] = []
        for e in jumps[jumps >= fixed].tolist():  # the jump cells[e] -> cells[e + 1]
            for i in range(e, max(fixed, e - POCKET + 1) - 1, -1):  # the run ends in the jump
                if self._adj(cells[i - 1], cells[e + 1]):
                    out.append((i, e))
                    break
            for j in range(e + 1, min(n - 1, e + POCKET)):  # the run begins after the jump
                if self._adj(cells[e], cells[j + 1]):
                    out.append((e + 1, j))
                    break
        return out

    def _pocket_last(self, cells: list[int], fixed: int) -> list[int] | None:
        """The walk with one run moved to its end (the rest rotated towards it), when that is shorter."""
        old = self._cost(cells)
        best = (old - 0.5, None)
        n = len(cells)
        runs = []
        for i, j in self._pocket_runs(cells, fixed):
            # at most: both joins saved, less the one that joins the two sides and one move to the run
            joins = self._est(cells[i - 1], cells[i]) + self._est(cells[j], cells[j + 1])
            bridge = self._est(cells[i - 1], cells[j + 1])
            if joins - bridge - self.q >= 0.5:
                runs.append((bridge - joins, i, j))
        for _, i, j in sorted(runs)[:POCKET_RUNS]:  # the most promising first; the first that gains is taken
            if best[1] is not None:
                break
            run = cells[i:j + 1]
            rest = cells[:i] + cells[j + 1:]
            if len(rest) <= fixed:
                continue
            ends = (run[0], run[-1])
            inner = (self._cost(run), self._cost(run[::-1]))

            def tail(t: int) -> tuple[float, list[int]]:
                a, b = self._est(t, ends[0]) + inner[0], self._est(t, ends[1]) + inner[1]
                return (a, run) if a <= b else (b, run[::-1])

            base = self._cost(rest)
            start = _Rotated(rest, self.rows * self.cols)
            seen = {rest[-1]}
            heap = [(tail(rest[-1])[0], 0, base, start)]
            tick = 0
            while heap and tick < ROTATIONS:
                add, _, cost, walk = heapq.heappop(heap)
                tick += 1
                if cost + add < best[0]:
                    end = walk.at(walk.n - 1)
                    best = (cost + add, walk.cells() + tail(end)[1])
                if add <= self.q * len(run) + 1e-9:  # the run follows at one move per cell: nothing to gain
                    break
                for new, end, c_new in self._rotations(walk, fixed, cost):
                    if end in seen or c_new > base + 0.5:  # rotations that lose steps are not followed
                        continue
                    seen.add(end)
                    heapq.heappush(heap, (tail(end)[0], len(seen), c_new, new))
        return best[1]

    def _untangle(self, seq: list[int]) -> list[int]:
        """The walk with its jumps removed by 2-opt reversals where that shortens it.

        A jump ``a -> b`` (cells not neighbours) is one of the two steps a reversal replaces;
        the other is chosen so that one new step joins neighbours: a grid neighbour of ``a``
        or ``b`` elsewhere in the walk (or the walk's end: reversing the tail). Asymmetric
        costs are paid both ways (the reversed part is walked backwards).
        """
        fixed = self.fixed
        cells = [self.start] + seq
        n = len(cells)
        if n - fixed < 2:
            return seq
        pos = np.full(self.rows * self.cols, -1, dtype=np.int64)
        pos[cells[fixed:]] = np.arange(fixed, n)
        moves = 0
        while moves < UNTANGLE_MOVES:
            c = np.asarray(cells, dtype=np.int64)
            fwd = steps_between(self.table, self.q, self.cols, self.blocked, c[:-1], c[1:])
            bwd = steps_between(self.table, self.q, self.cols, self.blocked, c[1:], c[:-1])
            F, B = np.concatenate([[0.0], np.cumsum(fwd)]), np.concatenate([[0.0], np.cumsum(bwd)])
            jumps = np.flatnonzero(~has_arc(self.table, self.cols, c[:-1], c[1:]))
            jumps = jumps[jumps >= fixed - 1].tolist()
            best = self._best_reversal(cells, pos, jumps, fixed, F, B)
            if best is None:
                break
            i, j = best
            cells[i:j + 1] = cells[i:j + 1][::-1]
            pos[cells[i:j + 1]] = np.arange(i, j + 1)
            moves += 1
        return cells[1:]

    def _best_reversal(self, cells, pos, jumps, fixed, F, B) -> tuple[int, int] | None:
        """(i, j) of the first reversal of ``cells[i..j]`` that shortens the walk (None: none does)."""
        n = len(cells)
        d = self._est

        def gain(i: int, j: int) -> float:  # steps saved by reversing cells[i..j] (fixed <= i < j)
            old = F[min(j + 1, n - 1)] - F[i - 1]  # the steps into, through and out of the part
            new = d(cells[i - 1], cells[j]) + (B[j] - B[i])
            if j + 1 < n:
                new += d(cells[i], cells[j + 1])
            return old - new

        for e in jumps:  # the jump cells[e] -> cells[e + 1]
            a, b = cells[e], cells[e + 1]
            cand = [(e + 1, n - 1)]  # the tail reversed: a -> the walk's end
            for x in self._nbrs(a):
                p = int(pos[x])
                if p > e + 1:
                    cand.append((e + 1, p))  # a -> x, ..., b -> after x
                elif fixed <= p < e:
                    cand.append((p + 1, e))  # x -> a, ..., (after x) -> b
            for y in self._nbrs(b):
                p = int(pos[y])
                if p > e + 1:
                    cand.append((e + 1, p - 1))  # a -> (before y), ..., b -> y
                elif fixed <= p <= e:
                    cand.append((p, e))  # (before y) -> a, ..., y -> b
            for i, j in cand:
                if fixed <= i < j and gain(i, j) > 0.5:
                    return i, j
        return None

    def _last_segment(self, seq: list[int]) -> list[int] | None:
        """The walk with one segment that ends in a jump moved (maybe reversed) to the end, when
        that shortens it (a dead end entered mid-walk, walked back out of, is best left for last)."""
        if len(seq) < 3:
            return None
        cells = np.asarray([self.start] + seq, dtype=np.int64)
        r, k = np.divmod(cells, self.cols)
        gap = np.abs(np.diff(r)) + np.abs(np.diff(k))  # gap[j]: grid steps from cells[j] to cells[j + 1]
        jumps = np.flatnonzero(gap > 1)
        tail = cells.size - 1
        best = (self.q * 0.5, None)
        for j in jumps.tolist():  # the segment cells[i..j] is followed by the jump cells[j] -> cells[j + 1]
            if j < 1 or j + 1 > tail:
                continue
            i = np.arange(1, j + 1)
            prev, nxt = i - 1, j + 1
            d_prev_next = np.abs(r[prev] - r[nxt]) + np.abs(k[prev] - k[nxt])
            to_first = np.abs(r[tail] - r[i]) + np.abs(k[tail] - k[i])
            to_last = np.abs(r[tail] - r[j]) + np.abs(k[tail] - k[j])
            gain = self.q * (gap[prev] + gap[j] - d_prev_next - np.minimum(to_first, to_last))
            g = int(np.argmax(gain))
            if gain[g] > best[0]:
                best = (float(gain[g]), (int(i[g]), j, bool(to_last < to_first[g])))
        if best[1] is None:
            return None
        i, j, rev = best[1]
        seg = seq[i - 1: j]
        return seq[: i - 1] + seq[j:] + (seg[::-1] if rev else seg)


def rotated(path: list[int], k: int) -> list[int]:
    """``path`` with its part after position ``k`` reversed (a Posa rotation about ``path[k]``)."""
    return path[:k + 1] + path[k + 1:][::-1]


class _Rotated:
    """A walk after a few Posa rotations, kept as its rotations' positions (no copy of the walk per rotation)."""

    __slots__ = ("base", "where", "n", "pivots")

    def __init__(self, base: list[int], n_cells: int, where: np.ndarray | None = None, pivots: tuple = ()):
        self.base, self.n, self.pivots = base, len(base), pivots
        if where is None:
            where = np.full(n_cells, -1, dtype=np.int64)
            where[base] = np.arange(len(base))
        self.where = where

    def holds(self, c: int) -> bool:
        return bool(self.where[c] >= 0)

    def pos(self, c: int) -> int:
        p = int(self.where[c])
        for k in self.pivots:  # each rotation about k sends position p > k to n + k - p
            if p > k:
                p = self.n + k - p
        return p

    def at(self, p: int) -> int:
        for k in reversed(self.pivots):
            if p > k:
                p = self.n + k - p
        return self.base[p]

    def rotate(self, k: int) -> "_Rotated":
        return _Rotated(self.base, 0, self.where, self.pivots + (k,))

    def cells(self) -> list[int]:
        out = self.base
        for k in self.pivots:
            out = rotated(out, k)
        return out


class RouteFinder:
    """Quickest routes of one cost table (Dijkstra from each source asked for, on demand)."""

    def __init__(self, costs: ArcCosts, n: int, cols: int = 0):
        moving = costs.src != costs.dst
        self.g = csr_matrix((costs.epochs[moving].astype(float) + 1e-9, (costs.src[moving], costs.dst[moving])),
                            shape=(n, n))
        self.index = costs.index
        self.epochs = costs.epochs
        self.cols = cols
        self.far = float(costs.epochs[moving].max()) if moving.any() else 1.0  # slowest move (steps)

    def legs(self, a: int, b: int) -> list[RawLeg]:
        if a == b:
            return []
        arc = self.index.get((a, b))
        if arc is not None:
            return [(a, b, int(self.epochs[arc]))]
        pred = None
        if self.cols:  # search only as far as the slowest moves along the grid's shortest path (then everywhere)
            (ra, ka), (rb, kb) = divmod(a, self.cols), divmod(b, self.cols)
            reach = ROUTE_REACH * self.far * (abs(ra - rb) + abs(ka - kb))
            dist, pred = dijkstra(self.g, directed=True, indices=a, return_predecessors=True, limit=reach)
            if not np.isfinite(dist[b]):
                pred = None
        if pred is None:
            _, pred = dijkstra(self.g, directed=True, indices=a, return_predecessors=True)
        cells = [b]
        while cells[-1] != a:
            p = int(pred[cells[-1]])
            if p < 0:
                return []  # unreachable: skipped (the cell stays unexplored)
            cells.append(p)
        cells.reverse()
        return [(u, v, int(self.epochs[self.index[(u, v)]])) for u, v in zip(cells, cells[1:])]


def sequence_legs(problem: Problem, robot: int, seq: list[int], finder: RouteFinder) -> list[RawLeg]:
    """Raw legs visiting ``seq`` in order from the robot's start (a one-step wait explores the start)."""
    r = problem.robots[robot]
    legs: list[RawLeg] = leading_wait(r)  # a robot busy at the start (mid-mission) departs when free
    here = r.start_cell
    for c in seq:
        if c == here:
            legs.append((here, here, 1))
            continue
        step = finder.legs(here, c)
        if step:
            legs.extend(step)
            here = c
    return legs


def route_finders(problem: Problem) -> dict[str, RouteFinder]:
    """One ``RouteFinder`` per robot profile of ``problem``."""
    return {key: RouteFinder(problem.costs[key], problem.grid.n_cells, problem.grid.cols)
            for key in {r.profile for r in problem.robots}}


def _legs_of(problem: Problem, seqs: list[list[int]], finders: dict[str, RouteFinder]) -> list[list[RawLeg]]:
    return [sequence_legs(problem, i, seqs[i], finders[r.profile]) for i, r in enumerate(problem.robots)]


def walk_steps(problem: Problem, robot: int, seq: list[int]) -> float:
    """Steps of walking ``seq`` from the robot's start: arcs where consecutive cells are neighbours,
    the quickest move per grid step elsewhere (a lower estimate of the jumps)."""
    r = problem.robots[robot]
    costs = problem.costs[r.profile]
    cells = np.asarray([r.start_cell] + list(seq), dtype=np.int64)
    if cells.size < 2:
        return 0.0
    cols = problem.grid.cols
    a, b = cells[:-1], cells[1:]
    rows_d = np.abs(a // cols - b // cols) + np.abs(a % cols - b % cols)
    idx = costs.index
    out = 0.0
    for u, v, m in zip(a.tolist(), b.tolist(), rows_d.tolist()):
        arc = idx.get((u, v)) if u != v else None
        out += float(costs.epochs[arc]) if arc is not None else float(max(1, m) * costs.quickest_steps)
    return out


def trade_cells(problem: Problem, owner: np.ndarray, launches: list[Launch], seqs: list[list[int]], tries: int,
                work: list[int] | None = None, fine: bool = True):
    """Even out the walks: a robot whose walk is longest hands a pair of border cells (else one)
    to a neighbouring region whose walk is shorter, when both walks, re-woven, then end sooner
    than it did (or, sideways, when only the receiver then ends as late, so that it may pass cells on
    in turn, never back). Where several walks are longest, each is tried in turn. Regions stay
    connected at cell level; start cells and launch cells (``fan_out``) stay put. ``work`` (a
    one-item list, spent in place) caps the cells re-woven, ``TRADE_WORK`` by default. (owner, walks)."""
    seqs = list(seqs)
    steps = np.array([walk_steps(problem, i, s) for i, s in enumerate(seqs)])
    starts = {r.start_cell for r in problem.robots} | {ln.start for ln in launches}
    gave: set[int] = set()  # robots that handed cells on: never given back to (no cycles of sideways trades)
    work = [TRADE_WORK] if work is None else work
    for _ in range(tries):
        if work[0] <= 0:
            break
        longest = [int(x) for x in np.argsort(-steps, kind="stable") if steps[x] >= steps.max() - 0.5]
        for a in longest:
            trade = _trade_from(problem, owner, launches, seqs, steps, a, starts, gave, work, fine)
            if trade is not None:
                break
        if trade is None:
            break
        b, owner, seqs[a], seqs[b], steps[a], steps[b] = trade
        gave.add(a)
    return owner, seqs


def _trade_from(problem: Problem, owner: np.ndarray, launches: list[Launch], seqs: list[list[int]], steps: np.ndarray,
                a: int, starts: set[int], gave: set[int], work: list[int], fine: bool = True):
    """(receiver, owner, a's walk, receiver's walk, their steps) of the first trade of ``a``'s border
    cells that ``trade_cells`` accepts, or None."""
    rows, cols = problem.grid.rows, problem.grid.cols
    g = owner.reshape(rows, cols)
    mine = g == a
    for b in [int(x) for x in np.argsort(steps, kind="stable") if x != a and x not in gave and steps[x] < steps[a]]:
        theirs = g == b
        touch = np.zeros_like(mine)
        touch[1:] |= theirs[:-1]
        touch[:-1] |= theirs[1:]
        touch[:, 1:] |= theirs[:, :-1]
        touch[:, :-1] |= theirs[:, 1:]
        border = [c for c in np.flatnonzero((mine & touch).reshape(-1)).tolist() if c not in starts]
        bset = set(border)
        groups = [[x, y] for x in border for y in (x + 1, x + cols) if y in bset and (y != x + 1 or y % cols)]
        groups += [[x] for x in border]
        for cells in groups[:TRADE_CANDIDATES]:
            mine_after = mine.copy()
            mine_after.flat[cells] = False
            if ndimage.label(mine_after, structure=FOUR)[1] != 1:
                continue
            work[0] -= len(seqs[a]) + len(seqs[b])
            if work[0] < 0:
                return None
            trial = owner.copy()
            trial[cells] = b
            sa = launch_walk(problem, trial, a, launches[a], fine=fine)
            sb = launch_walk(problem, trial, b, launches[b], fine=fine)
            na, nb_ = walk_steps(problem, a, sa), walk_steps(problem, b, sb)
            # better, or sideways (the longest walk moves on to b, which may pass cells on further)
            if max(na, nb_) < steps[a] or (na < steps[a] and nb_ <= steps[a]):
                return b, trial, sa, sb, na, nb_
    return None


def launch_walk(problem: Problem, owner: np.ndarray, robot: int, launch: Launch,
                rng: np.random.Generator | None = None, fine: bool = True) -> list[int]:
    """The robot's cells in order: the way to its launch cell, then its region's walk from there."""
    start = launch.start if launch.prefix else None
    return launch.prefix + region_sequence(problem, owner, robot, rng, start, fine)


def darp_stc_routes(problem: Problem, epochs_from: list[np.ndarray], target: np.ndarray, capacity: np.ndarray,
                    seed: int = 0, rounds: int = RETUNE_ROUNDS) -> tuple[np.ndarray, list[list[RawLeg]]]:
    """A DARP partition of ``target`` by capacity, walked by STC: (owner of every cell, raw legs).

    The walks go over fine-grid cycles where those leave fewer cells off (``region_sequence``).
    Where robots share a start, the first round walks the regions both from the start and
    fanned out (``fan_out``), and the better of the two goes on; the fine-grid opening
    (``darp.open_shared``) is tried as well, in rounds of its own, and the better walks are kept;
    these over spanning-tree cycles, and the first kind again over fine-grid cycles, in rounds of
    its own (the shorter walks kept, each polished). The walks lose a little where
    regions are partly blocked, more in some regions than in others; so the partition is
    redone ``rounds`` times with each robot's share scaled by the cells per step its walk
    achieved, and the walks that finish first (longest robot route, in steps) are kept, then
    polished (``polish``: detour cells moved to walks that pass them).
    """
    finders = route_finders(problem)  # built once: every candidate's legs and the trim use them
    if len({r.start_cell for r in problem.robots}) < len(problem.robots):
        # robots sharing a start: the spanning-tree walks as they were (from the start or fanned out, and
        # from the opening), and, in rounds of their own, walks over fine-grid cycles; the shorter kept
        kw = {"fine": False, "patience": SHARED_ROUND_PATIENCE}
        best = _rounds(problem, epochs_from, target, capacity, np.random.default_rng(seed), finders,
                       ["ring", None], rounds, **kw)
        opened = _rounds(problem, epochs_from, target, capacity, np.random.default_rng(seed + 1), finders,
                         ["opening"], rounds, **kw)
        if opened[0] < best[0]:
            best = opened
        finer = _rounds(problem, epochs_from, target, capacity, np.random.default_rng(seed + 2), finders,
                        ["ring", None], rounds, patience=SHARED_ROUND_PATIENCE)
        return min((_trimmed(problem, k, finders) for k in (best, finer)), key=lambda t: t[0])[1:]
    # one kind of walk: nothing to compare, so no plan is assembled here (the caller assembles it)
    best = _rounds(problem, epochs_from, target, capacity, np.random.default_rng(seed), finders, [None], rounds)
    _, owner, raw = _polished(problem, best, finders)
    return owner, battery_trim(problem, raw, finders)


def _trimmed(problem: Problem, best, finders) -> tuple[tuple[int, float], np.ndarray, list[list[RawLeg]]]:
    """((cells short of ERR, mission steps of the assembled plan), owner, raw legs) of a ``_rounds``
    result, polished and cut where the batteries run out (``battery_trim``). The kinds are compared
    on the plan the solver will assemble: its timeline ends at ERR, which the longest raw route
    does not tell (an opening's walks 52 steps long gave a 48-step plan where another kind's 50
    gave 50: tests/test_corner_starts.py)."""
    _, owner, raw = _polished(problem, best, finders)
    raw = battery_trim(problem, raw, finders)
    seen = {d for legs in raw for _, d, _ in legs} | set(np.flatnonzero(problem.explored_at_start).tolist())
    plan = assemble_plan(problem, raw, SolveInfo(Status.FEASIBLE, "large:partition+walks", 0, 0.0))
    return (max(0, problem.required_cells - len(seen)), plan.mission_epochs), owner, raw


def _polished(problem: Problem, best, finders) -> tuple[float, np.ndarray, list[list[RawLeg]]]:
    """(longest route in steps, owner, raw legs) of a ``_rounds`` result after ``polish`` (when not longer)."""
    _, owner, raw, seqs, launches = best
    seqs = polish(problem, seqs, [_fixed(problem, i, ln, sq) for i, (ln, sq) in enumerate(zip(launches, seqs))])
    polished = _legs_of(problem, seqs, finders)
    steps = max(sum(leg[2] for leg in legs) for legs in polished)
    if steps <= best[0]:
        return steps, _owners(problem, seqs, owner), polished
    return best[0], owner, raw


def _rounds(problem: Problem, epochs_from, target, capacity, rng, finders, fans: list, rounds: int,
            fine: bool = True, patience: int = ROUND_PATIENCE):
    """The partition and its walks, redone ``rounds`` times (``darp_stc_routes``); ``fans``: the ways
    out of shared starts the first round tries (``fan_out`` modes; None: from the start). The best
    walks: (longest route in steps, owner, raw legs, cell sequences, launches)."""
    cap = np.asarray(capacity, dtype=float).copy()
    best = None
    work = [TRADE_WORK]  # shared by the rounds' trades
    worse = 0  # rounds in a row that did not beat the best
    for _ in range(max(1, rounds)):
        if worse >= patience:
            break
        regions = darp_regions(problem, epochs_from, target, cap)
        tried = []
        worse += 1
        for fan in fans:
            launches, owner = fan_out(problem, epochs_from, regions.owner, fan) if fan else \
                (stay(problem), regions.owner)
            seqs = [launch_walk(problem, owner, i, ln, rng, fine) for i, ln in enumerate(launches)]
            owner, seqs = trade_cells(problem, owner, launches, seqs, TRADES, work, fine)
            raw = _legs_of(problem, seqs, finders)
            steps = np.array([sum(leg[2] for leg in legs) for legs in raw], dtype=float)
            tried.append((steps.max(), fan, steps, owner))
            if best is None or steps.max() < best[0]:
                best = (steps.max(), owner, raw, seqs, launches)
                worse = 0
        _, fan, steps, owner = min(tried, key=lambda t: t[0])
        fans = [fan]
        held = np.bincount(owner[owner >= 0], minlength=len(problem.robots)).astype(float)
        if steps.max() - steps.min() < 1 or not np.isfinite(cap).all():
            break
        rate = np.where(steps > 0, held / np.maximum(steps, 1.0), 1.0)  # cells explored per step of walk
        cap = cap * rate / rate.mean()
    return best


def _fixed(problem: Problem, robot: int, launch: Launch, seq: list[int]) -> int:
    """Leading cells of a robot's sequence that stay put: its way out of a shared start, or the wait
    that explores its start cell."""
    return len(launch.prefix) or int(seq[:1] == [problem.robots[robot].start_cell])


def _owners(problem: Problem, seqs: list[list[int]], owner: np.ndarray) -> np.ndarray:
    """``owner`` with every walked cell given to the robot whose walk explores it (first listed wins)."""
    out = owner.copy()
    for i in range(len(seqs) - 1, -1, -1):
        out[np.asarray(seqs[i], dtype=np.int64)] = i
    return out


def battery_trim(problem: Problem, raw: list[list[RawLeg]], finders: dict[str, RouteFinder],
                 rounds: int = 3) -> list[list[RawLeg]]:
    """Each route cut before the first leg its battery cannot pay by the mission's end.

    Paid as if every move entered a fresh cell (motion + exploring energy), with the base
    energy of the whole mission (the longest route, in steps) set aside; cutting shortens
    the mission, so it is repeated. Cells left out are what the target's slack is for.
    Return plans turn for home where a depot stops being reachable with the reserve, and with
    swaps fly sorties there and resume the walk (``homing.with_sorties``); ``finders``: the
    robots' ``route_finders``, for the legs home and back.
    """
    if problem.returns:
        from sarplan.solvers.homing import with_sorties

        return with_sorties(problem, raw, problem.horizon_epochs, lambda robot, a, b: finders[robot.profile].legs(a, b))
    for _ in range(rounds):
        T = max((sum(leg[2] for leg in legs) for legs in raw), default=0)
        out = []
        for r, legs in zip(problem.robots, raw):
            c = problem.costs[r.profile]
            if not legs:
                out.append(legs)
                continue
            arcs = np.array([c.index[(s, d)] for s, d, _ in legs])
            dst = np.array([d for _, d, _ in legs])
            spend = np.cumsum(c.energy_J[arcs] + c.explore_J[dst])
            ok = spend <= r.battery_J - r.reserve_J - T * c.base_epoch_J + 1e-9
            out.append(legs if ok.all() else legs[: int(np.argmin(ok))])
        if all(len(a) == len(b) for a, b in zip(out, raw)):
            return out
        raw = out
    return raw
