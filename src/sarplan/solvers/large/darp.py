"""Balanced connected regions on the 2 x 2-coarsened grid, grown from each robot's start (DARP's method).

Written from the published method (Kapoutsis, Chatzichristofis & Kostaras, "DARP: Divide
Areas Algorithm for Optimal Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst.
2017), with sarplan's own choices where the paper's setting is narrower:

* **Units** are the mega-cells of the 2 x 2-coarsened grid (what spanning-tree coverage
  walks around); a unit weighs the number of its fine cells that are to be explored, so
  partly blocked or partly targeted mega-cells count for what they hold.
* **Distance** of a unit to a robot: the fewest planning steps from the robot's seed to
  the unit's nearest target cell, over the robot's own arcs (terrain, blocked cells of any
  shape, multi-step moves, mixed fleets: whatever its cost table says).
* **Seeds**: the unit of each robot's start; robots whose start unit is taken (robots
  sharing a start, which DARP does not handle) are seeded at the nearest free unit.
* **Shares** are each robot's capacity (time and battery, ``partition.capacities``), not
  equal: unit ``u`` goes to ``argmin_r C_r(u) m_r d_r(u)``, and each multiplicative weight
  ``m_r`` is raised while robot ``r`` holds more than its share and lowered while it holds
  less (the paper's ``m_r += c (k_r - f_r)``, here relative to the share, with a step that
  shrinks when the error stops falling).
* **Connectivity correction** (the paper's ``C_r``): when a robot's region falls apart,
  units near the part that holds its seed get ``C_r < 1`` and units near the cut-off parts
  ``C_r > 1`` (Euclidean distance transforms of the two), so the next assignment pulls the
  region together.

Iterated until every region is connected and within ``tolerance`` cells of its share (the
tolerance is relaxed slowly when the weights do not settle); the best connected assignment
seen is kept, and any unit still cut off from its robot's seed goes to a neighbouring region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sarplan.solvers.large.graph import epochs_field
from sarplan.types import Problem

MAX_ITER = 600  # weight updates at most (then connectivity-keeping transfers finish the balance)
MAX_TRANSFERS = 20_000  # unit transfers at most in the final balancing
STEP = 0.02  # first step of each weight (log scale); adapted per robot within [MIN_STEP, MAX_STEP]
MIN_STEP, MAX_STEP = 1e-4, 0.2
CC_GAIN = 0.02  # connectivity correction: C_r ranges over [1 - CC_GAIN, 1 + CC_GAIN]
RELAX_EVERY = 400  # iterations without convergence before the tolerance grows
RELAX_FACTOR = 1.5
UNREACHABLE = 1e12
SPREAD = 1.5  # robots sharing a start: seeds within SPREAD x sqrt(robots) mega-cells of it
STALL = 50  # balancing transfers without a lower squared error before it stops
FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


@dataclass
class Regions:
    """A DARP partition: fine-cell owners, the mega-cell layout and how it converged."""

    owner: np.ndarray  # (n_cells,) robot index of every target cell, -1 elsewhere
    unit_owner: np.ndarray  # (R, C) robot index of every mega-cell holding target cells, -1 elsewhere
    seeds: list[int]  # per robot: flat index of its seed mega-cell
    shares: np.ndarray  # per robot: target cells it should hold
    held: np.ndarray  # per robot: target cells it holds
    converged: bool  # every region connected and within the (initial) tolerance
    iterations: int


def mega_layout(rows: int, cols: int) -> tuple[int, int, np.ndarray]:
    """(R, C, unit_of): the coarsened grid's size and each fine cell's mega-cell (flat index)."""
    R, C = (rows + 1) // 2, (cols + 1) // 2
    r, c = np.divmod(np.arange(rows * cols), cols)
    return R, C, (r // 2) * C + c // 2


def darp_regions(problem: Problem, epochs_from: list[np.ndarray], target: np.ndarray, capacity: np.ndarray,
                 tolerance: float = 2.0, rng: np.random.Generator | None = None) -> Regions:
    """Connected regions of 2 x 2 mega-cells, one per robot, each holding its capacity share of ``target``.

    ``epochs_from[r]`` is robot r's fewest-steps field from its start; ``capacity`` the cells
    each robot can explore (shares are proportional); ``tolerance`` in fine cells.
    """
    grid = problem.grid
    k = len(problem.robots)
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    cells = np.flatnonzero(target)
    weight = np.bincount(unit_of[cells], minlength=R * C).astype(float)
    units = np.flatnonzero(weight > 0)
    seeds = _seeds(problem, epochs_from, target, unit_of, weight)
    dist = _unit_distances(problem, epochs_from, target, unit_of, seeds, R * C)[:, units]
    shares = _shares(capacity, weight.sum())
    w_u = weight[units]
    seed_pos = np.searchsorted(units, seeds)
    m = np.ones(k)
    step = np.full(k, STEP)
    last_sign = np.zeros(k)
    corr = np.ones((k, units.size))
    best = None  # (worst share error, assignment) of the best connected assignment
    tol = tolerance
    converged = False
    it = 0
    for it in range(1, MAX_ITER + 1):
        assign = np.argmin(corr * m[:, None] * dist, axis=0)
        assign[seed_pos] = np.arange(k)
        held = np.bincount(assign, weights=w_u, minlength=k)
        err = held - shares
        corr, connected = _connectivity(_to_grid(assign, units, R, C), seeds, k, corr, units)
        worst = float(np.abs(err).max())
        if connected and (best is None or worst < best[0]):
            best = (worst, assign.copy())
        if connected and worst <= tol + 1e-9:
            converged = tol <= tolerance + 1e-9
            break
        if it % RELAX_EVERY == 0:
            tol *= RELAX_FACTOR
        # per-robot adaptive step (grows while the error keeps its sign, halves when it flips)
        sign = np.sign(np.where(np.abs(err) <= tolerance, 0.0, err))
        step = np.clip(np.where(sign * last_sign < 0, step * 0.5, step * 1.1), MIN_STEP, MAX_STEP)
        last_sign = np.where(sign != 0, sign, last_sign)
        m *= np.exp(step * sign)
        if rng is not None and it % 97 == 0:
            m *= np.exp(rng.normal(0.0, MIN_STEP, k))  # shake weights out of a cycle
        m /= np.exp(np.log(m).mean())
    assign = best[1] if best is not None else assign
    grid_assign = _absorb_cut_off(_to_grid(assign, units, R, C), seeds, weight.reshape(R, C), shares)
    if not converged:
        grid_assign = rebalance(grid_assign, seeds, weight.reshape(R, C), shares, tolerance, dist_grid(dist, units, R, C))
    owner = np.full(grid.n_cells, -1, dtype=np.int64)
    owner[cells] = grid_assign.reshape(-1)[unit_of[cells]]
    held = np.bincount(owner[cells], minlength=k).astype(float)
    return Regions(owner, grid_assign, seeds, shares, held, converged, it)


def _shares(capacity: np.ndarray, total: float) -> np.ndarray:
    cap = np.asarray(capacity, dtype=float)
    cap = np.where(np.isfinite(cap), cap, np.nan)
    cap = np.where(np.isnan(cap), np.nanmax(cap, initial=1.0) * 10.0, cap)
    cap = np.maximum(cap, 0.0)
    if cap.sum() <= 0:
        cap = np.ones_like(cap)
    return cap / cap.sum() * total


def _seeds(problem: Problem, epochs_from, target, unit_of, weight) -> list[int]:
    """Each robot's seed mega-cell: its start's, or (robots sharing a start) spread units near it.

    A robot whose start unit is taken is seeded at the reachable target unit, within
    ``SPREAD`` x sqrt(group size) units of its start, farthest from the seeds already chosen
    (adjacent seeds would wall each other in: a region cannot grow through another's seed).
    """
    R, C = (problem.grid.rows + 1) // 2, (problem.grid.cols + 1) // 2
    taken: list[int] = []
    seeds = []
    cells = np.flatnonzero(target)
    ui, uj = np.divmod(np.arange(weight.size), C)
    group = {}
    for r in problem.robots:
        group[unit_of[r.start_cell]] = group.get(unit_of[r.start_cell], 0) + 1
    for i, r in enumerate(problem.robots):
        home = int(unit_of[r.start_cell])
        if home not in taken and weight[home] > 0:
            seed = home
        else:
            d = np.full(weight.size, np.inf)
            np.minimum.at(d, unit_of[cells], epochs_from[i][cells])
            hi, hj = divmod(home, C)
            radius = SPREAD * np.sqrt(group[home])
            near = np.isfinite(d) & (np.hypot(ui - hi, uj - hj) <= radius)
            near[taken] = False
            if not near.any():
                near = np.isfinite(d)
                near[taken] = False
            if taken:
                ti, tj = np.divmod(np.array(taken), C)
                spread = np.hypot(ui[:, None] - ti[None, :], uj[:, None] - tj[None, :]).min(axis=1)
            else:
                spread = np.zeros(weight.size)
            seed = int(np.argmax(np.where(near, spread, -1.0))) if near.any() else home
        taken.append(seed)
        seeds.append(seed)
    return seeds


def _unit_distances(problem: Problem, epochs_from, target, unit_of, seeds, n_units) -> np.ndarray:
    """(k, n_units) fewest steps from each robot's seed to each unit's nearest target cell."""
    grid = problem.grid
    cells = np.flatnonzero(target)
    out = np.full((len(problem.robots), n_units), np.inf)
    for i, r in enumerate(problem.robots):
        field = epochs_from[i]
        if unit_of[r.start_cell] != seeds[i]:  # relocated seed: distances from it, not from the shared start
            mine = cells[unit_of[cells] == seeds[i]]
            field = epochs_field(problem.costs[r.profile], grid.n_cells, [int(mine[np.argmin(field[mine])])])
        np.minimum.at(out[i], unit_of[cells], field[cells])
    return np.where(np.isfinite(out), out + 1.0, UNREACHABLE)


def _to_grid(assign: np.ndarray, units: np.ndarray, R: int, C: int) -> np.ndarray:
    g = np.full(R * C, -1, dtype=np.int64)
    g[units] = assign
    return g.reshape(R, C)


def _connectivity(grid_assign: np.ndarray, seeds, k: int, corr: np.ndarray, units: np.ndarray):
    """The correction factors C_r for the next assignment, and whether every region is connected."""
    connected = True
    corr = np.ones_like(corr)
    for r in range(k):
        region = grid_assign == r
        lab, n = ndimage.label(region, structure=FOUR)
        if n <= 1:
            continue
        connected = False
        mine = lab == lab.flat[seeds[r]]
        others = region & ~mine
        d_mine = ndimage.distance_transform_edt(~mine)
        d_other = ndimage.distance_transform_edt(~others)
        x = (d_mine - d_other).reshape(-1)[units]
        scale = np.abs(x).max()
        if scale > 0:
            corr[r] = 1.0 + CC_GAIN * x / scale
    return corr, connected


def _absorb_cut_off(grid_assign: np.ndarray, seeds, weight: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """Give every unit cut off from its robot's seed to an adjacent region that reaches its seed."""
    g = grid_assign.copy()
    k = len(seeds)
    R, C = g.shape
    for _ in range(R * C):
        reached = np.zeros_like(g, dtype=bool)
        for r in range(k):
            lab, _ = ndimage.label(g == r, structure=FOUR)
            s = lab.flat[seeds[r]]
            if s:
                reached |= lab == s
        loose = (g >= 0) & ~reached
        if not loose.any():
            break
        held = np.bincount(g[g >= 0], weights=weight[g >= 0], minlength=k)
        load = held / np.maximum(shares, 1e-9)
        moved = False
        for a, b in np.argwhere(loose):
            cand = [g[a + da, b + db] for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1))
                    if 0 <= a + da < R and 0 <= b + db < C and reached[a + da, b + db]]
            if cand:
                g[a, b] = min(cand, key=lambda r: load[r])
                moved = True
        if not moved:  # cut off from every seed (e.g. unreachable): left unowned
            g[loose] = -1
            break
    return g


def dist_grid(dist: np.ndarray, units: np.ndarray, R: int, C: int) -> np.ndarray:
    """(k, R, C) unit distances on the mega grid (UNREACHABLE off the units)."""
    out = np.full((dist.shape[0], R * C), UNREACHABLE)
    out[:, units] = dist
    return out.reshape(dist.shape[0], R, C)


def _region_pairs(g: np.ndarray, k: int) -> list[set[int]]:
    """Per region, the regions it shares a mega-cell side with."""
    adj: list[set[int]] = [set() for _ in range(k)]
    for a, b in ((g[:, :-1], g[:, 1:]), (g[:-1, :], g[1:, :])):
        sel = (a >= 0) & (b >= 0) & (a != b)
        for x, y in set(zip(a[sel].tolist(), b[sel].tolist())):
            adj[x].add(y)
            adj[y].add(x)
    return adj


def _give(g: np.ndarray, src: int, dst: int, seed: int, dist: np.ndarray, apply: bool = True) -> bool:
    """Move one unit of ``src`` next to ``dst`` to ``dst`` (src stays connected, never its seed)."""
    mine = g == src
    theirs = g == dst
    touch = np.zeros_like(mine)
    touch[1:, :] |= theirs[:-1, :]
    touch[:-1, :] |= theirs[1:, :]
    touch[:, 1:] |= theirs[:, :-1]
    touch[:, :-1] |= theirs[:, 1:]
    cand = np.flatnonzero((mine & touch).reshape(-1))
    cand = cand[cand != seed]
    # closest to the receiver's seed first (keeps regions compact)
    for u in cand[np.argsort(dist[dst].reshape(-1)[cand], kind="stable")][:24].tolist():
        mine.flat[u] = False
        _, n = ndimage.label(mine, structure=FOUR)
        mine.flat[u] = True
        if n == 1:
            if apply:
                g.flat[u] = dst
            return True
    return False


def rebalance(g: np.ndarray, seeds: list[int], weight: np.ndarray, shares: np.ndarray, tolerance: float,
              dist: np.ndarray) -> np.ndarray:
    """Finish the balance by moving boundary units along chains of adjacent regions, keeping each connected.

    The most loaded region that can sends one unit towards the least loaded region it reaches
    through chains of regions that can each pass a unit on (to a neighbour, without cutting
    itself apart or giving away its seed), as long as that lowers the excess; stops within
    ``tolerance`` cells of every share, or when no chain helps.
    """
    g = g.copy()
    k = len(seeds)
    unit_w = float(np.median(weight[weight > 0])) if (weight > 0).any() else 1.0
    best_sq, best_g, stall = np.inf, g.copy(), 0
    for _ in range(MAX_TRANSFERS):
        held = np.bincount(g[g >= 0], weights=weight[g >= 0], minlength=k)
        e = held - shares
        if np.abs(e).max() <= tolerance + 1e-9:
            break
        adj = _region_pairs(g, k)
        can = {}

        def edge(a: int, b: int) -> bool:
            if (a, b) not in can:
                can[(a, b)] = _give(g, a, b, seeds[a], dist, apply=False)
            return can[(a, b)]

        moved = False
        for r in np.argsort(-e).tolist():
            if e[r] <= unit_w / 2:
                break
            path = _chain(adj, r, e, unit_w, edge)
            if path is None:
                continue
            for a, b in zip(path, path[1:]):  # sender first: each region on the chain grows, then passes on
                if not _give(g, a, b, seeds[a], dist):
                    break
                moved = True
            if moved:
                break
        sq = float((e ** 2).sum())
        if sq < best_sq - 1e-9:
            best_sq, best_g, stall = sq, g.copy(), 0
        else:
            stall += 1
        if not moved or stall >= STALL:
            break
    held = np.bincount(g[g >= 0], weights=weight[g >= 0], minlength=k)
    return g if float(((held - shares) ** 2).sum()) <= best_sq else best_g


def _chain(adj: list[set[int]], r: int, e: np.ndarray, unit_w: float, edge) -> list[int] | None:
    """Shortest chain of regions that can pass a unit on, from ``r`` to the least loaded one it would help."""
    prev = {r: -1}
    frontier = [r]
    while frontier:
        nxt = []
        for a in frontier:
            for b in sorted(adj[a]):
                if b not in prev and edge(a, b):
                    prev[b] = a
                    nxt.append(b)
        frontier = nxt
    ok = [t for t in prev if t != r and e[r] - e[t] > unit_w + 1e-9]
    if not ok:
        return None
    t = min(ok, key=lambda x: (e[x], x))
    path = [t]
    while path[-1] != r:
        path.append(prev[path[-1]])
    return path[::-1]
