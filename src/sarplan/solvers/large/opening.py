"""The opening of robots that share a start: a fan-out on the fine grid, then regions from where they are.

Robots that start in one cell cannot all explore at once: from a corner of a 4-connected
grid the cells ``d`` quickest moves away number ``d + 1`` (the wavefront), so until the
front holds as many cells as the group some robots must waste moves (the dispersal the
bound counts with its reach term). ``opening`` moves the group outward, every robot one
quickest outward move per step, until the robots stand on distinct cells of the first front
with room for them all, covering as many cells of the fronts before it as outward paths can
(all of them while a front is smaller than the group). In a corner of an open grid that is
exactly the bound's dispersal: after ``d`` moves every cell within ``d`` is explored, the most
the reach term allows (docs/large-areas.md, "Corner starts"). Two ways to find the paths:
front by front in angular order (``_stepwise``: robot ``j`` never crosses robot ``j + 1``,
spread evenly along each front), and, where blocked cells split a front or leave a robot no
outward move there (a block beside the start), an integer flow of one unit per robot through
the fronts (``_front_flow``), which finds the most-covering paths whenever any exist.

``launch_regions`` then shares the cells still to explore between the robots as if each
started where its opening ends, its share the time it has left after its opening (robot
``r`` of capacity weight ``w_r`` gets ``w_r (T - p_r)`` cells, ``p_r`` its opening's moves,
``T`` solving for the cells left): DARP's balance with fine cells as units (mega-cells are
too coarse beside launch cells one cell apart on a diagonal front), then every mega-cell
wholly to explore goes whole to the robot holding most of it, so that spanning-tree cycles
cover the regions away from the opening.
"""

from __future__ import annotations

import numpy as np

from sarplan.solvers.large.graph import epochs_field
from sarplan.types import Problem

# an opening stops after this share of a robot's cells (in quickest moves) even when the robots
# are not yet apart (then the ring fan-out of ``darp.ring_fan_out`` is used instead)
OPENING_REACH = 0.5
# launch fields blend the fewest steps with this share of the straight-line distance (in quickest moves):
# from launch cells side by side on a front, 4-connected step counts tie over whole quadrants, and the
# balance's offsets cannot split ties
STRAIGHT = 0.5
COVER, APART = 1e7, 1e4  # score of a front assignment: cells to explore covered, then robots in different mega-cells
LAUNCH_WEIGHT = 1e-3  # a launch cell's weight in the shares (explored on the way out)
UNREACHABLE = 1e12
REBALANCE_AT = 2.0  # cells: a region further than this from its share after the balance is evened out cell by cell


def opening(problem: Problem, group: list[int], field: np.ndarray, todo: np.ndarray,
            reach: float) -> list[list[int]] | None:
    """Per robot of ``group`` (sharing a start), the cells it walks outward until the robots stand on
    distinct cells (None: no such front within ``reach`` steps). ``field``: the group's fewest steps
    from the start; ``todo``: the cells to explore (front cells outside it count nothing covered).

    The fronts are the layers of the outward moves (``_layers``). The front-by-front assignment
    (``_stepwise``) is kept where it ends on the first front with room for the group and covers as
    much as the flow (``_front_flow``) does there; else the flow's paths, on the first front where
    it finds some."""
    grid = problem.grid
    costs = problem.costs[problem.robots[group[0]].profile]
    s = problem.robots[group[0]].start_cell
    layers = _layers(grid, costs, field, s, reach)
    stepwise = _stepwise(problem, group, field, todo, len(layers) - 1)
    for last in range(1, len(layers)):
        if len(layers[last]) < len(group):
            continue
        flow = _front_flow(grid, costs, field, layers[: last + 1], len(group), todo)
        if stepwise is not None and len(stepwise[0]) <= last and \
                (flow is None or _covered(stepwise, todo) >= _covered(flow, todo)):
            return stepwise
        if flow is not None:
            return flow
    return stepwise


def _covered(paths: list[list[int]], todo: np.ndarray) -> int:
    """Cells to explore that the paths walk."""
    cells = {c for p in paths for c in p}
    return int(todo[list(cells)].sum()) if cells else 0


def _layers(grid, costs, field: np.ndarray, s: int, reach: float) -> list[list[int]]:
    """The start, then every front: the cells one quickest outward move from the front before (within
    ``reach`` steps of the start)."""
    q = costs.quickest_steps
    layers = [[int(s)]]
    while (len(layers)) * q <= reach:
        nxt = sorted({v for u in layers[-1] for v in _outward(costs, field, u, grid)})
        if not nxt:
            break
        layers.append(nxt)
    return layers


def _front_flow(grid, costs, field: np.ndarray, layers: list[list[int]], k: int,
                todo: np.ndarray) -> list[list[int]] | None:
    """``k`` outward paths from the start that end on distinct cells of the last front (or in a dead end
    before it: a cell with no outward move) and cover the most cells to explore of the fronts they
    cross, the ends spread evenly along the last front: an integer flow in the fronts' DAG (one unit
    per robot; ``scipy.optimize.milp``), the paths in angular order of their ends around the start. None
    when no such paths exist."""
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    node = {c: i for i, c in enumerate(c for layer in layers[1:] for c in layer)}
    arcs = [(u, v) for layer in layers[:-1] for u in layer for v in _outward(costs, field, u, grid) if v in node]
    out_of = {u for u, _ in arcs}
    ends = [c for layer in layers[1:-1] for c in layer if c not in out_of] + list(layers[-1])
    n, a, e = len(node), len(arcs), len(ends)
    # columns: arc flows, end flows, covered (one per node)
    rows, cols, vals = [], [], []
    for j, (u, v) in enumerate(arcs):
        if u in node:
            rows.append(node[u]); cols.append(j); vals.append(-1.0)
        rows.append(node[v]); cols.append(j); vals.append(1.0)
        rows.append(n + node[v]); cols.append(j); vals.append(-1.0)
    for j, c in enumerate(ends):
        rows.append(node[c]); cols.append(a + j); vals.append(-1.0)
    for c, i in node.items():
        rows.append(n + i); cols.append(a + e + i); vals.append(1.0)
    s = layers[0][0]  # the start
    src = [j for j, (u, _) in enumerate(arcs) if u == s]
    rows += [2 * n] * len(src); cols += src; vals += [1.0] * len(src)
    A = coo_matrix((vals, (rows, cols)), shape=(2 * n + 1, a + e + n)).tocsr()
    lo = np.concatenate([np.zeros(n), np.full(n, -np.inf), [k]])
    hi = np.concatenate([np.zeros(n), np.zeros(n), [k]])
    fresh = np.array([float(todo[c]) for c in node])
    # a covered cell outweighs every end's spread cost (each below one)
    cost = np.concatenate([np.zeros(a), _end_costs(grid, ends, layers[-1], k, s), -(k + 1.0) * fresh])
    upper = np.concatenate([np.full(a, float(k)), np.ones(e), np.ones(n)])
    res = milp(cost, constraints=LinearConstraint(A, lo, hi), integrality=np.ones(a + e + n),
               bounds=Bounds(np.zeros(a + e + n), upper), options={"mip_rel_gap": 0.0})
    if res.x is None:
        return None
    flow = np.rint(res.x).astype(np.int64)
    return _paths(s, arcs, flow[:a], dict(zip(ends, flow[a:a + e].tolist())), grid)


def _end_costs(grid, ends: list[int], front: list[int], k: int, centre: int) -> np.ndarray:
    """Per end cell: how far it lies from the nearest of ``k`` places spread evenly along the last front
    (in its cells, over their number: below one cell covered); a dead end before the front: one half."""
    cells = np.asarray(front)
    order = _angular_order(grid, cells, centre)
    rank = np.empty(len(front))
    rank[order] = np.arange(len(front))
    m = len(front)
    ideal = np.arange(k) * (m - 1) / max(k - 1, 1)
    off = {int(x): float(np.abs(ideal - i).min()) / m for x, i in zip(cells, rank)}
    return np.array([off.get(int(x), 0.5) for x in ends])


def _angular_order(grid, cells: np.ndarray, centre: int) -> np.ndarray:
    """Indices that sort ``cells`` by their angle around ``centre`` (the widest empty gap the cut)."""
    from sarplan.solvers.large.partition import _unwrap

    r, c = np.divmod(np.asarray(cells), grid.cols)
    cr, cc = divmod(int(centre), grid.cols)
    return np.argsort(_unwrap(np.arctan2(r - cr, c - cc)), kind="stable")


def _paths(s: int, arcs: list[tuple[int, int]], flow: np.ndarray, ends: dict[int, int], grid) -> list[list[int]]:
    """The flow's unit paths from ``s`` (each robot's cells, ``s`` left out), in angular order of their
    ends around ``s``."""
    left: dict[int, list[int]] = {}
    for (u, v), f in zip(arcs, flow.tolist()):
        if f > 0:
            left.setdefault(u, []).extend([v] * f)
    paths = []
    while left.get(s):
        path, u = [], s
        while True:
            if u != s and ends.get(u, 0) > 0:
                ends[u] -= 1
                break
            u = left[u].pop()
            path.append(u)
        paths.append(path)
    order = _angular_order(grid, np.array([p[-1] for p in paths]), s)
    return [paths[i] for i in order]


def _stepwise(problem: Problem, group: list[int], field: np.ndarray, todo: np.ndarray,
              levels: int) -> list[list[int]] | None:
    """Front by front, every robot one quickest outward move per front in angular order (an
    order-keeping assignment, ``_assign``), until the robots stand on distinct cells (None: not within
    ``levels`` fronts, or a robot has no outward move)."""
    from sarplan.solvers.large.darp import mega_layout

    grid = problem.grid
    costs = problem.costs[problem.robots[group[0]].profile]
    q = costs.quickest_steps
    _, _, unit_of = mega_layout(grid.rows, grid.cols)
    s = problem.robots[group[0]].start_cell
    pos = [s] * len(group)
    paths: list[list[int]] = [[] for _ in group]
    for level in range(1, levels + 1):
        front = _front(grid, costs, field, pos, level * q)
        if front.size == 0:
            return None
        picks = _assign(grid, costs, field, pos, front, unit_of, s, todo)
        if picks is None:
            return None
        pos = picks
        for p, c in zip(paths, pos):
            p.append(c)
        if len(set(pos)) == len(group):
            return paths
    return None


def _front(grid, costs, field: np.ndarray, pos: list[int], at: float) -> np.ndarray:
    """The cells ``at`` steps from the start that some robot reaches by one quickest outward move."""
    out = set()
    for p in set(pos):
        for c in _outward(costs, field, p, grid):
            out.add(c)
    cells = np.array(sorted(out), dtype=np.int64)
    return cells[np.abs(field[cells] - at) < 1e-6] if cells.size else cells


def _outward(costs, field: np.ndarray, p: int, grid) -> list[int]:
    """Cells one quickest move from ``p``, one such move farther from the start."""
    rows, cols = grid.rows, grid.cols
    r, c = divmod(p, cols)
    out = []
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        x, y = r + dr, c + dc
        if 0 <= x < rows and 0 <= y < cols:
            v = x * cols + y
            arc = costs.index.get((p, v))
            if arc is not None and costs.epochs[arc] == costs.quickest_steps \
                    and abs(field[v] - field[p] - costs.quickest_steps) < 1e-6:
                out.append(v)
    return out


def _assign(grid, costs, field: np.ndarray, pos: list[int], front: np.ndarray, unit_of: np.ndarray, centre: int,
            todo: np.ndarray) -> list[int] | None:
    """Robots (in angular order) to front cells (in angular order), order kept, each one quickest move
    on: the most cells to explore covered, then the most robots apart in mega-cells, then spread evenly."""
    front = front[_angular_order(grid, front, centre)]
    g, m = len(pos), front.size
    fresh = todo[front].astype(float)
    step = {p: set(_outward(costs, field, p, grid)) for p in set(pos)}
    ok = np.array([[v in step[p] for v in front.tolist()] for p in pos])  # (g, m)
    ideal = np.arange(g) * (m - 1) / max(g - 1, 1) if m >= g else np.arange(g) * m / g
    pen = (np.arange(m)[None, :] - ideal[:, None]) ** 2 / max(m, 1) ** 2
    apart = (unit_of[front][:, None] != unit_of[front][None, :]).astype(float)
    lower = np.tril(np.ones((m, m), dtype=bool), -1)  # [i, i']: i' < i
    score = np.where(ok[0], COVER * fresh - pen[0], -np.inf)
    back = np.zeros((g, m), dtype=np.int64)
    back[0] = np.arange(m)
    for j in range(1, g):
        move = np.where(lower, score[None, :] + COVER * fresh[:, None] + APART * apart, -np.inf)  # (i, i')
        move[np.arange(m), np.arange(m)] = score  # the same cell as robot j - 1: nothing new
        best = np.argmax(move, axis=1)
        score = np.where(ok[j], move[np.arange(m), best] - pen[j], -np.inf)
        back[j] = best
    if not np.isfinite(score).any():
        return None
    i = int(np.argmax(score))
    out = [0] * g
    for j in range(g - 1, -1, -1):
        out[j] = int(front[i])
        i = int(back[j, i])
    return out


def launch_regions(problem: Problem, cells: list[int], moves: list[int], target: np.ndarray,
                   weight: np.ndarray) -> np.ndarray:
    """Owners of ``target``: balanced regions grown from the launch ``cells`` (robot ``r``'s share its
    capacity weight times the time it has left after its ``moves[r]`` opening moves)."""
    w = np.asarray(weight, dtype=float)
    w = w / w.mean() if w.mean() > 0 else np.ones_like(w)
    p = np.asarray(moves, dtype=float)
    T = (float(target.sum()) + float((w * p).sum())) / float(w.sum())
    return fine_regions(problem, cells, target, np.maximum(w * (T - p), 1.0), launch_fields(problem, cells))


def fine_regions(problem: Problem, cells: list[int], target: np.ndarray, cap: np.ndarray,
                 fields: list[np.ndarray]) -> np.ndarray:
    """Regions of ``target`` grown from ``cells`` by DARP's balance over mixed units: every mega-cell
    wholly to explore is one unit (spanning-tree cycles need whole mega-cells), every other cell its
    own (beside the opening, where launch cells stand one cell apart); each launch cell and a cell
    beside it stay with their robot (``_pins``). Then one piece per region and, if the balance fell
    short, connected transfers of cells to the shares."""
    from sarplan.solvers.large.darp import TOLERANCE, _shares, balance, fine_connected, mega_layout, rebalance

    grid = problem.grid
    k = len(cells)
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    pins = _pins(grid, cells, target)
    pinned = np.zeros(grid.n_cells, dtype=bool)
    pinned[[c for p in pins for c in p]] = True
    whole = np.bincount(unit_of[target & ~pinned], minlength=R * C) == 4
    cell_units = np.flatnonzero(target & ~whole[unit_of])
    mega = np.flatnonzero(whole)
    of_cell = np.full(grid.n_cells, -1, dtype=np.int64)  # unit index of every target cell
    of_cell[cell_units] = np.arange(cell_units.size)
    in_mega = target & whole[unit_of]
    of_cell[in_mega] = cell_units.size + np.searchsorted(mega, unit_of[in_mega])
    n_units = cell_units.size + mega.size
    w = np.bincount(of_cell[target], minlength=n_units).astype(float)
    w[of_cell[np.asarray(cells)]] = LAUNCH_WEIGHT  # launch cells are explored on the way
    shares = _shares(cap, w.sum())
    cost = np.full((k, n_units), np.inf)
    for r, f in enumerate(fields):
        np.minimum.at(cost[r], of_cell[target], f[target])
    cost = np.where(np.isfinite(cost), cost, UNREACHABLE)
    for r, p in enumerate(pins):
        col = of_cell[np.asarray(p)]
        cost[:, col] = UNREACHABLE
        cost[r, col] = 0.0
    assign, _, _ = balance(cost, w, shares, TOLERANCE)
    owner = np.full(grid.n_cells, -1, dtype=np.int64)
    owner[target] = assign[of_cell[target]]
    owner = fine_connected(owner, grid.rows, grid.cols, [np.array(p) for p in pins])
    held = np.bincount(owner[owner >= 0], minlength=k).astype(float)
    if np.abs(held - shares).max() <= REBALANCE_AT:
        return owner
    weight = np.where(target, 1.0, 0.0)
    weight[np.asarray(cells)] = LAUNCH_WEIGHT
    dist = np.stack([np.where(np.isfinite(f), f, UNREACHABLE) for f in fields]).reshape(k, grid.rows, grid.cols)
    return rebalance(owner.reshape(grid.rows, grid.cols), list(cells), weight.reshape(grid.rows, grid.cols),
                     shares, TOLERANCE, dist).reshape(-1)


def _pins(grid, cells: list[int], target: np.ndarray) -> list[list[int]]:
    """Per robot, its launch cell and (a matching, so no two robots share one) a cell to explore beside
    it: its region's way in, kept by the balance."""
    from scipy.optimize import linear_sum_assignment

    fresh = target.copy()
    fresh[np.asarray(cells)] = False
    beside = [[v for v in _four(grid, c) if fresh[v]] for c in cells]
    options = sorted({v for b in beside for v in b})
    out = [[int(c)] for c in cells]
    if not options:
        return out
    col = {v: i for i, v in enumerate(options)}
    cost = np.ones((len(cells), len(options)))
    for i, b in enumerate(beside):
        cost[i, [col[v] for v in b]] = 0.0
    for i, j in zip(*linear_sum_assignment(cost)):
        if cost[i, j] == 0.0:
            out[i].append(options[j])
    return out


def _four(grid, c: int) -> list[int]:
    r, k = divmod(int(c), grid.cols)
    return [x * grid.cols + y for x, y in ((r + 1, k), (r - 1, k), (r, k + 1), (r, k - 1))
            if 0 <= x < grid.rows and 0 <= y < grid.cols]


def launch_fields(problem: Problem, cells: list[int]) -> list[np.ndarray]:
    """Per robot, the fewest steps from its launch cell blended with the straight-line distance
    (``STRAIGHT``), in steps."""
    n, cols = problem.grid.n_cells, problem.grid.cols
    y, x = np.divmod(np.arange(n), cols)
    out, cache = [], {}
    for r, c in zip(problem.robots, cells):
        key = (r.profile, int(c))
        if key not in cache:
            costs = problem.costs[r.profile]
            line = np.hypot(y - c // cols, x - c % cols) * costs.quickest_steps
            cache[key] = (1 - STRAIGHT) * epochs_field(costs, n, [int(c)]) + STRAIGHT * line
        out.append(cache[key])
    return out
