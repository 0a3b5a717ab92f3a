"""A bound on coverage from the grid's colouring and the robots' first cells (robots sharing a start).

Colour every cell by ``(row + col) mod 2``. On the grids sarplan plans on, a straight move
joins cells of opposite colours and a diagonal move (same colour) takes two straight moves'
time under ``moves: physical``. Then:

**Lemma 1 (one robot).** Let every moving arc of the robot's profile take at least ``q``
steps, and every moving arc of fewer than ``2 q`` steps join cells of opposite colours. If
the robot explores cells ``v_1, ..., v_n`` (its own start cell left out) at steps
``t_1 < ... < t_n``, then ``t_{i+1} - t_i >= q``, and ``>= 2 q`` when ``v_i`` and
``v_{i+1}`` have the same colour. *Proof.* Without edge sensing a cell is explored by an
arrival in it over a moving arc (a wait explores only the robot's start). Between the two
arrivals the robot traverses at least one moving arc (``>= q``); if the colours are equal,
either at least two moving arcs (``>= 2 q``) or one arc joining same-coloured cells, which
takes ``>= 2 q`` by assumption. Leaving some explorations out of the list keeps both
statements (two arrivals apart in the list are at least two arcs apart).

**Lemma 2 (colour capacity).** With ``tau = floor((T - t_1) / q) + 1``, a robot whose
first such cell has colour ``c`` explores by step ``T`` at most ``ceil(tau / 2)`` cells of
colour ``c`` and ``floor(tau / 2)`` of the other. *Proof.* With ``b`` cells of colour ``c``
(``v_1`` among them), ``a`` of the other and ``p`` equal-coloured consecutive pairs, Lemma 1
gives ``(n - 1 + p) q <= T - t_1``, so ``n - 1 + p <= tau - 1``. The sequence starts with
``c``, so ``p >= a - b`` when ``a >= b`` (then ``2 a - 1 <= tau - 1``) and ``p >= b - a - 1``
when ``b > a`` (then ``2 b - 2 <= tau - 1``); in either case ``a <= floor(tau / 2)`` and
``b <= ceil(tau / 2)``.

**Lemma 3 (first cells).** Robots' first cells are distinct (a cell is explored once; two
robots arriving together explore it once, and the other's first cell is another one), and
``t_1 >= `` the robot's earliest arrival in its first cell.

**Bound.** Robots are grouped by (start, profile, lag); inside a group the robots are
interchangeable, so for ``m`` robots whose first colour is 0 the earliest ``m`` cells of
colour 0 and the earliest ``g - m`` of colour 1 give the most of both colours (the
capacities fall as ``t_1`` grows). Per group, ``S0_G, S1_G`` are the colour-0 and colour-1
capacities at the best ``m`` for each, ``S_G`` the best total; across groups first cells
may coincide (a relaxation). With ``A_c`` the cells of colour ``c`` still to explore (start
cells left out and counted on their own, ``F`` of them), any plan explores by ``T`` at most

    F + min(A0 + A1, A0 + sum S1_G, sum S0_G + A1, sum S_G)

cells (``min(A0, X0) + min(A1, X1)`` is the least of those four sums). From one corner of an
open grid the cells at distance ``d`` all have colour ``d mod 2`` and number ``d + 1``: the
robots that must wait while the front is small start late, on the colour the front then
has, and the colours run short.

The term holds only where its assumptions do (checked by ``applies``): no edge sensing (the
bound splits those cells off first), and on every profile every arc shorter than ``2 q``
joins opposite colours (false for the paper's one-epoch diagonals, and in continuous timing
where a diagonal takes ~1.41 straight moves: there it returns None).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from sarplan.costs import step_graph
from sarplan.types import ArcCosts, Problem


def colour_capacity(problem: Problem, T: np.ndarray) -> np.ndarray | None:
    """Upper bound on the cells explored beyond those explored at step 0, at each step of ``T``
    (the module docstring's bound); None where the assumptions do not hold."""
    if not applies(problem):
        return None
    grid = problem.grid
    T = np.asarray(T, dtype=np.int64)
    colour = _colours(grid.rows, grid.cols)
    starts = np.zeros(grid.n_cells, dtype=bool)
    starts[[r.start_cell for r in problem.robots]] = True
    todo = grid.explorable & ~problem.explored_at_start
    free = int((todo & starts).sum())  # unexplored start cells: counted on their own
    arrive = {}
    for key, group in _groups(problem).items():
        profile, cell, lag = key
        costs = problem.costs[profile]
        d = dijkstra(step_graph(costs, grid.n_cells, bound=True), directed=True, indices=cell) + lag
        arrive[key] = (d, len(group), _quickest(costs))
    reach = np.zeros(grid.n_cells, dtype=bool)
    for d, _, _ in arrive.values():
        reach |= np.isfinite(d)
    cells = todo & ~starts & reach
    A = [int((cells & (colour == c)).sum()) for c in (0, 1)]
    s0 = np.zeros(T.size)
    s1 = np.zeros(T.size)
    tot = np.zeros(T.size)
    for d, g, q in arrive.values():
        e = [np.sort(d[cells & (colour == c) & np.isfinite(d)])[:g] for c in (0, 1)]
        a0, a1, at = _group_capacity(e, g, q, T)
        s0 += a0
        s1 += a1
        tot += at
    return free + np.minimum.reduce([np.full(T.size, float(A[0] + A[1])), A[0] + s1, s0 + A[1], tot])


def applies(problem: Problem) -> bool:
    """True when no cell is sensed from its edge and on every profile every moving arc shorter than
    twice its quickest joins cells of opposite colours (Lemma 1's assumptions)."""
    if problem.sight is not None or not problem.robots:
        return False
    colour = _colours(problem.grid.rows, problem.grid.cols)
    for key in {r.profile for r in problem.robots}:
        costs = problem.costs[key]
        moving = costs.src != costs.dst
        if not moving.any():
            return False
        short = moving & (costs.bound_durations < 2 * _quickest(costs))
        if np.any(colour[costs.src[short]] == colour[costs.dst[short]]):
            return False
    return True


def _group_capacity(e: list[np.ndarray], g: int, q: int, T: np.ndarray) -> tuple[np.ndarray, ...]:
    """(most colour-0 cells, most colour-1 cells, most cells) ``g`` interchangeable robots explore by
    each step of ``T``, their first cells the earliest ones (``e[c]``: sorted arrivals at colour-c cells)."""
    same, other = [], []
    for arr in e:  # per colour of the first cell: prefix sums over the robots taking the earliest cells
        tau = np.where(T[None, :] >= arr[:, None], (T[None, :] - arr[:, None]) // q + 1, 0)
        zero = np.zeros((1, T.size))
        same.append(np.vstack([zero, np.cumsum((tau + 1) // 2, axis=0)]))
        other.append(np.vstack([zero, np.cumsum(tau // 2, axis=0)]))
    n0, n1 = e[0].size, e[1].size
    m = np.arange(0, min(g, n0) + 1)
    rest = np.minimum(g - m, n1)
    c0 = same[0][m] + other[1][rest]  # (m, T): colour-0 cells with m robots first on colour 0
    c1 = other[0][m] + same[1][rest]
    return c0.max(axis=0), c1.max(axis=0), (c0 + c1).max(axis=0)


def _groups(problem: Problem) -> dict[tuple[str, int, int], list[int]]:
    """Robots by (profile, start cell, lag): a robot busy until ``f`` arrives anywhere ``f - 1`` later at
    the earliest (as the bound's fan-out counts it)."""
    out: dict[tuple[str, int, int], list[int]] = {}
    for i, r in enumerate(problem.robots):
        out.setdefault((r.profile, r.start_cell, max(0, r.free_from - 1)), []).append(i)
    return out


def _quickest(costs: ArcCosts) -> int:
    moving = costs.src != costs.dst
    return int(costs.bound_durations[moving].min())


def _colours(rows: int, cols: int) -> np.ndarray:
    r, c = np.divmod(np.arange(rows * cols), cols)
    return (r + c) % 2
