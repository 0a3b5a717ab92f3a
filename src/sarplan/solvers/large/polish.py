"""Or-opt between the coverage walks: cells that cost a detour move to a walk that passes them.

The spanning-tree walks (``stc``) lose steps where a cell is visited by a detour or a jump:
a lone cell of a partly blocked mega-cell, the end of a dead end. The same cell often sits
in the middle of another walk's jump (that walk passes it anyway) or beside a lone cell of
its own that it pairs with. ``polish`` moves single cells and pairs of consecutive cells
from their walk to the place in any walk (the same one included) next to one of their grid
neighbours where they cost least, when that lowers the total of the walks' steps and raises
neither walk above the longer of the two before (so the mission never gets longer), or when
it shortens the longer of the two. Costs per robot: its arc steps between neighbours, its
quickest move per grid step elsewhere (two more where a straight two-step jump's middle cell
is blocked).
"""

from __future__ import annotations

import numpy as np

from sarplan.solvers.large.graph import arc_table, grid_nbrs, step_between, steps_between
from sarplan.types import Problem

POLISH_MOVES = 3000  # cell moves at most per call
SEGMENTS = (1, 2)  # lengths of the runs of consecutive cells moved


class _Walks:
    """Every robot's walk as a list of cells from its start, with each cell's robot and position."""

    def __init__(self, problem: Problem, seqs: list[list[int]], fixed: list[int]):
        grid = problem.grid
        self.rows, self.cols = grid.rows, grid.cols
        self.blocked = ~grid.explorable
        self.cells = [[r.start_cell] + list(s) for r, s in zip(problem.robots, seqs)]
        self.fixed = [1 + f for f in fixed]  # positions before this stay put (start, way out of a shared start)
        self.costs = [problem.costs[r.profile] for r in problem.robots]
        self.q = [c.quickest_steps for c in self.costs]
        self.table = [arc_table(c, grid.n_cells, self.cols) for c in self.costs]  # cached per cost table
        self.n = grid.n_cells
        shared: dict[int, dict[int, float]] = {}  # steps between cells, remembered per cost table
        self.memo = [shared.setdefault(id(t), {}) for t in self.table]
        self.robot = np.full(grid.n_cells, -1, dtype=np.int64)
        self.pos = np.full(grid.n_cells, -1, dtype=np.int64)
        for r in range(len(self.cells)):
            self._index(r)
        self.steps = np.array([self._path(r, self.cells[r]) for r in range(len(self.cells))], dtype=float)

    def _index(self, r: int) -> None:
        cells = self.cells[r]
        f = self.fixed[r]
        self.robot[cells[f:]] = r
        self.pos[cells[f:]] = np.arange(f, len(cells))

    def d(self, r: int, a: int, b: int) -> float:
        """Steps of robot ``r`` from ``a`` to ``b``: an arc, else its quickest move per grid step."""
        memo = self.memo[r]
        key = a * self.n + b
        hit = memo.get(key)
        if hit is None:
            hit = memo[key] = step_between(self.table[r], self.q[r], self.cols, self.blocked, a, b)
        return hit

    def _path(self, r: int, cells: list[int]) -> float:
        return sum(self.d(r, a, b) for a, b in zip(cells, cells[1:]))

    def dv(self, r: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``d`` for arrays of cell pairs."""
        return steps_between(self.table[r], self.q[r], self.cols, self.blocked, a, b)

    def spots(self, r: int) -> list[int]:
        """Positions whose cell (or run of two from there) costs a detour: where a move may gain."""
        c = np.asarray(self.cells[r], dtype=np.int64)
        f = self.fixed[r]
        n = c.size
        if n - f < 1:
            return []
        e = self.dv(r, c[:-1], c[1:])  # e[t]: steps from c[t] to c[t + 1]
        i = np.arange(f, n)
        out = e[i - 1] + np.where(i + 1 < n, e[np.minimum(i, n - 2)], 0.0)
        nxt = np.minimum(i + 1, n - 1)
        out -= np.where(i + 1 < n, self.dv(r, c[i - 1], c[nxt]), 0.0)
        hot = out >= 0.5
        if n - f >= 2:  # runs of two
            i2 = np.arange(f, n - 1)
            s2 = e[i2 - 1] + e[i2] + np.where(i2 + 2 < n, e[np.minimum(i2 + 1, n - 2)], 0.0)
            s2 -= np.where(i2 + 2 < n, self.dv(r, c[i2 - 1], c[np.minimum(i2 + 2, n - 1)]), 0.0)
            hot[:-1] |= s2 >= 0.5
        return (i[hot]).tolist()

    def nbrs(self, c: int) -> list[int]:
        return grid_nbrs(c, self.rows, self.cols)

    def removal(self, r: int, i: int, m: int) -> float:
        """Steps saved by taking ``cells[r][i:i + m]`` out of robot ``r``'s walk."""
        w = self.cells[r]
        prev, seg = w[i - 1], w[i:i + m]
        save = self.d(r, prev, seg[0]) + self._path(r, seg)
        if i + m < len(w):
            nxt = w[i + m]
            save += self.d(r, seg[-1], nxt) - self.d(r, prev, nxt)
        return save

    def insertion(self, r: int, j: int, seg: list[int]) -> float:
        """Steps added by putting ``seg`` into robot ``r``'s walk right after position ``j``."""
        w = self.cells[r]
        add = self.d(r, w[j], seg[0]) + self._path(r, seg)
        if j + 1 < len(w):
            add += self.d(r, seg[-1], w[j + 1]) - self.d(r, w[j], w[j + 1])
        return add

    def move(self, a: int, i: int, m: int, b: int, j: int, seg: list[int], save: float, add: float) -> None:
        """Take ``cells[a][i:i + m]`` out and put ``seg`` (the same cells, maybe reversed) after ``cells[b][j]``."""
        wa = self.cells[a]
        old = wa[i:i + m]
        if a == b:
            anchor = wa[j]
            del wa[i:i + m]
            j = wa.index(anchor, self.fixed[a] - 1)
        else:
            del wa[i:i + m]
        self.cells[b][j + 1:j + 1] = seg
        self.robot[old] = b
        self._index(a)
        if b != a:
            self._index(b)
        if a == b:
            self.steps[a] = self._path(a, wa)
        else:
            self.steps[a] -= save
            self.steps[b] += add


def polish(problem: Problem, seqs: list[list[int]], fixed: list[int] | None = None) -> list[list[int]]:
    """The walks after or-opt moves of detour cells (see the module); ``fixed[r]``: leading cells of
    robot r's sequence that stay put (its way out of a shared start)."""
    fixed = [0] * len(seqs) if fixed is None else fixed
    w = _Walks(problem, seqs, fixed)
    todo = np.argsort(-w.steps).tolist()
    done = 0
    while todo and done < POLISH_MOVES:
        a = todo.pop(0)
        spots, at = w.spots(a), 0
        while at < len(spots) and done < POLISH_MOVES:
            i = spots[at]
            b = _improve_at(w, a, i)
            if b is None:
                at += 1
                continue
            done += 1  # go on from just before the change (the walk's earlier part is as it was)
            spots, at = w.spots(a), 0
            while at < len(spots) and spots[at] < i - 2:
                at += 1
            if b != a and b not in todo:
                todo.append(b)
    return [cells[1:] for cells in w.cells]


def _improve_at(w: _Walks, a: int, i: int) -> int | None:
    """Move the run of cells at ``cells[a][i]`` to a better place, if there is one (the receiving robot)."""
    for m in SEGMENTS:
        if i + m > len(w.cells[a]):
            break
        save = w.removal(a, i, m)
        seg = w.cells[a][i:i + m]
        if save < 0.5:  # in the middle of a run: taking it out leaves a jump as long
            continue
        best = None
        for end, x in ((0, seg[0]), (m - 1, seg[-1])):
            for y in w.nbrs(x):
                b = int(w.robot[y])
                if b < 0:
                    continue
                j = int(w.pos[y])
                for jj in (j - 1, j):  # before y or after y
                    if jj < w.fixed[b] - 1 or (b == a and i - 1 <= jj < i + m):
                        continue
                    for s in (seg, seg[::-1]):
                        add = w.insertion(b, jj, s)
                        if b == a:
                            gain = save - add
                            ok = gain >= 0.5
                        else:
                            before = max(w.steps[a], w.steps[b])
                            after = max(w.steps[a] - save, w.steps[b] + add)
                            gain = save - add
                            ok = after <= before and (gain >= 0.5 or after < before - 0.5)
                        if ok and (best is None or gain > best[0]):
                            best = (gain, b, jj, s, add)
        if best is not None:
            _, b, jj, s, add = best
            w.move(a, i, m, b, jj, s, save, add)
            return b
    return None
