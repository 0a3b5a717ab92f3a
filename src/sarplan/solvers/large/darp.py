"""Balanced connected regions on the 2 x 2-coarsened grid, grown from each robot's start (DARP's aim).

Written from the published method (Kapoutsis, Chatzichristofis & Kostaras, "DARP: Divide
Areas Algorithm for Optimal Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst.
2017), not from its code, with sarplan's own choices where the paper's setting is narrower:

* **Units** are the mega-cells of the 2 x 2-coarsened grid (what spanning-tree coverage
  walks around); a unit weighs the number of its fine cells still to be explored, so
  partly blocked or partly targeted mega-cells count for what they hold.
* **Distance** of a unit to a robot: the fewest planning steps from the robot's start to
  the unit's nearest target cell, over the robot's own arcs (terrain, blocked cells of any
  shape, multi-step moves, mixed fleets: whatever its cost table says).
* **Shares** are each robot's capacity (time and battery, ``partition.capacities``).
* **Balance** (``balance``): unit ``u`` goes to ``argmin_r d_r(u) + b_r``. DARP scales the
  distances (``m_r d_r``) and needs a connectivity correction; additive offsets keep every
  region connected by themselves (a unit's quickest route from the start runs through units
  at least as close to the same robot), so each offset just moves by a Newton step: the
  robot's excess over the units on its region's margin.
* **Shared starts** (which DARP does not handle): robots that start in the same cell are
  one group in the balance; the group's region is cut into angular sectors around the
  start, one per robot, each of its share. ``fan_out`` then sends each robot along a
  quickest route to its sector's cell on the nearest ring around the start that crosses
  every sector (the dispersal the bound counts), exploring on the way cells of its own
  sector, else cells no other route takes; its walk starts there.
* **Finish**: a robot keeps the mega-cell it starts in; units cut off from their robot's
  seed go to a neighbouring region; connected transfers along chains of regions
  (``rebalance``) bring every region within ``TOLERANCE`` cells of its share; at cell level
  every region is then made one 4-connected piece (``fine_connected``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sarplan.solvers.large.partition import _unwrap
from sarplan.types import Problem

MAX_ITER = 400  # offset updates at most (then connectivity-keeping transfers finish the balance)
MAX_TRANSFERS = 20_000  # unit transfers at most in the final balancing
DAMP, MIN_DAMP = 0.5, 1e-3  # share of the Newton step taken; halved after STALL_ITER updates without a better balance
STALL_ITER = 25
MARGIN = 1.0  # steps: units within this of a region's border count in its offset's slope
TIE = 1e-3  # Euclidean tie-break (per mega-cell) between equally quick robots
UNREACHABLE = 1e12
TOLERANCE = 0.5  # fine cells: a region within this of its share is balanced
ALREADY_EXPLORED = 1e-3  # weight of a target mega-cell whose cells are all explored at step 0
HOME_PIECE = 2.0  # a region's piece at its seed stays its main piece unless another is this many times larger
STALL = 50  # balancing transfers without a lower squared error before it stops
FAN_REACH = 0.5  # a shared start's fan ring lies at most this share of a robot's cells (in quickest moves) away
FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
FAN_MODES = ("opening", "ring")  # how robots sharing a start leave it (``fan_out``)


@dataclass
class Regions:
    """A DARP partition: fine-cell owners and the mega-cell layout they come from."""

    owner: np.ndarray  # (n_cells,) robot index of every target cell, -1 elsewhere
    unit_owner: np.ndarray  # (R, C) robot index of every mega-cell holding target cells, -1 elsewhere
    seeds: list[int]  # per robot: flat index of its seed mega-cell


@dataclass
class Launch:
    """Where a robot's region walk begins: its start cell, or its cell in a shared start's fan."""

    start: int
    prefix: list[int]  # cells walked from the start cell to ``start`` (inclusive); empty: ``start`` is the start cell


def fan_out(problem: Problem, epochs_from: list[np.ndarray], owner: np.ndarray,
            mode: str = "opening") -> tuple[list[Launch], np.ndarray]:
    """Each robot's launch, and the owners without the cells explored on the way out of shared starts.

    ``mode`` (one of ``FAN_MODES``): "opening", the fine-grid opening (``opening``: front by front
    until the robots stand apart, then regions redone from where they are; the ring where it finds
    no such front); "ring", the ring fan-out into the given regions (``ring_fan_out``).
    """
    if mode not in FAN_MODES:
        raise ValueError(f"fan-out mode {mode!r}: expected one of {FAN_MODES}")
    opened = open_shared(problem, epochs_from, owner) if mode == "opening" else None
    return opened if opened is not None else ring_fan_out(problem, epochs_from, owner)


def open_shared(problem: Problem, epochs_from: list[np.ndarray],
                owner: np.ndarray) -> tuple[list[Launch], np.ndarray] | None:
    """Launches after the fine-grid opening of every shared start, with the regions redone from the
    launch cells (``opening.launch_regions``); None when there is no shared start or some group has
    no front on which its robots stand apart."""
    from sarplan.solvers.large import opening as op

    robots = problem.robots
    groups = [g for g in _groups([r.start_cell for r in robots]) if len(g) > 1]
    if not groups:
        return None
    held = np.bincount(owner[owner >= 0], minlength=len(robots)).astype(float)
    taken = problem.explored_at_start.copy()
    todo = (owner >= 0) & ~taken
    cells = [r.start_cell for r in robots]
    out = stay(problem)
    for g in groups:
        s = robots[g[0]].start_cell
        q = problem.costs[robots[g[0]].profile].quickest_steps
        reach = op.OPENING_REACH * q * float((owner >= 0).sum()) / len(robots)
        paths = op.opening(problem, g, epochs_from[g[0]], todo, reach)
        if paths is None:
            return None
        wait = bool(owner[s] >= 0) and not taken[s]  # the start itself to explore: the first robot waits there
        todo[s] = False
        for r, path in zip(g, paths):
            out[r] = Launch(path[-1], ([s] if wait else []) + path)
            wait = False
            todo[path] = False
            cells[r] = path[-1]
    target = todo.copy()
    target[cells] = True
    moves = [len(ln.prefix) for ln in out]
    return out, op.launch_regions(problem, cells, moves, target, held)


def ring_fan_out(problem: Problem, epochs_from: list[np.ndarray], owner: np.ndarray) -> tuple[list[Launch], np.ndarray]:
    """Each robot's launch on the ring around its shared start, and the owners without the cells
    explored on the way out.

    For robots sharing a start (their regions angular sectors around it): the ring is the band
    one quickest move wide, at the least distance from the start (at most ``FAN_REACH`` of a
    robot's share away), holding a cell of every robot's sector; each robot goes to its
    sector's middle cell of the ring along a quickest route through its own untaken cells
    where it can, else through untaken ones. A group no ring fits keeps its start.
    """
    grid = problem.grid
    robots = problem.robots
    out = stay(problem)
    owner = owner.copy()
    taken = problem.explored_at_start.copy()
    for g in _groups([r.start_cell for r in robots]):
        s = robots[g[0]].start_cell
        if len(g) < 2:
            continue
        q = problem.costs[robots[g[0]].profile].quickest_steps
        reach = FAN_REACH * q * float((owner >= 0).sum()) / len(robots)
        picks = _ring_picks(epochs_from[g[0]], owner, np.array(g), q, reach, s, grid.cols)
        if picks is None:
            continue
        wait = bool(owner[s] >= 0) and not taken[s]  # the start itself to explore: the first robot waits a step there
        taken[s] = True
        routes = {}
        for r, cell in zip(g, picks):
            path = _route_back(problem, r, epochs_from[r], int(cell), taken, owner)
            if path is None:
                continue
            taken[path] = True
            routes[r] = path
        if routes:
            owner[s] = -1  # left behind (explored at step 0, or by the first robot's wait there)
        for r, path in routes.items():
            out[r] = Launch(path[-1], ([s] if wait else []) + path)
            wait = False
            owner[out[r].prefix] = -1
        for r, path in routes.items():
            owner[path[-1]] = r
    return out, owner


def stay(problem: Problem) -> list[Launch]:
    """Every robot's walk starts at its start cell."""
    return [Launch(r.start_cell, []) for r in problem.robots]


def _ring_picks(field: np.ndarray, owner: np.ndarray, group: np.ndarray, q: float, reach: float, centre: int,
                cols: int) -> np.ndarray | None:
    """Per robot of ``group``, its sector's middle cell of the nearest band ``(d - q, d]`` of ``field`` that
    holds a cell of every robot's sector (None: no such band within ``reach`` steps)."""
    mine = np.isin(owner, group)
    cand = np.flatnonzero(mine & np.isfinite(field) & (field > 0) & (field <= reach))
    for top in np.unique(field[cand]):
        band = cand[(field[cand] > top - q) & (field[cand] <= top)]
        if np.unique(owner[band]).size < group.size:
            continue
        band = _by_angle(band, centre, cols)
        picks = []
        for r in group:
            cells = band[owner[band] == r]
            picks.append(cells[cells.size // 2])
        return np.array(picks)
    return None


def _by_angle(cells: np.ndarray, centre: int, cols: int) -> np.ndarray:
    """``cells`` in angular order around ``centre`` (the widest empty gap is the cut)."""
    r, c = np.divmod(cells, cols)
    cr, cc = divmod(int(centre), cols)
    ang = _unwrap(np.arctan2(r - cr, c - cc))
    return cells[np.lexsort((np.hypot(r - cr, c - cc), ang))]


def _route_back(problem: Problem, robot: int, field: np.ndarray, cell: int, taken: np.ndarray,
                owner: np.ndarray) -> list[int] | None:
    """A quickest route from the robot's start to ``cell`` (start excluded): through its own untaken cells
    where it can, else untaken ones, quickest moves first."""
    costs = problem.costs[problem.robots[robot].profile]
    start = problem.robots[robot].start_cell
    rows, cols = problem.grid.rows, problem.grid.cols
    if not np.isfinite(field[cell]):
        return None
    path = [cell]
    while path[-1] != start:
        c = path[-1]
        r, k = divmod(c, cols)
        best = None
        for dr in (-1, 0, 1):
            for dk in (-1, 0, 1):
                x, y = r + dr, k + dk
                if (dr or dk) and 0 <= x < rows and 0 <= y < cols:
                    p = x * cols + y
                    arc = costs.index.get((p, c))
                    if arc is None or abs(field[p] + costs.epochs[arc] - field[c]) > 1e-6:
                        continue
                    key = (p != start and bool(taken[p]), owner[p] != robot, int(costs.epochs[arc]))
                    if best is None or key < best[0]:
                        best = (key, p)
        if best is None:
            return None
        path.append(best[1])
    return path[-2::-1]


def mega_layout(rows: int, cols: int) -> tuple[int, int, np.ndarray]:
    """(R, C, unit_of): the coarsened grid's size and each fine cell's mega-cell (flat index)."""
    R, C = (rows + 1) // 2, (cols + 1) // 2
    r, c = np.divmod(np.arange(rows * cols), cols)
    return R, C, (r // 2) * C + c // 2


def darp_regions(problem: Problem, epochs_from: list[np.ndarray], target: np.ndarray, capacity: np.ndarray,
                 tolerance: float = TOLERANCE) -> Regions:
    """Connected regions of 2 x 2 mega-cells, one per robot, each holding its capacity share of ``target``.

    ``epochs_from[r]`` is robot r's fewest-steps field from its start; ``capacity`` the cells
    each robot can explore (shares are proportional); ``tolerance`` in fine cells. Robots
    sharing a start form one group in the balance and split its region into sectors.
    """
    grid = problem.grid
    k = len(problem.robots)
    starts = [r.start_cell for r in problem.robots]
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    cells = np.flatnonzero(target)
    todo = cells[~problem.explored_at_start[cells]]  # start cells (start_explored) need no exploring
    weight = np.bincount(unit_of[todo], minlength=R * C).astype(float)
    weight[(weight == 0) & (np.bincount(unit_of[cells], minlength=R * C) > 0)] = ALREADY_EXPLORED
    units = np.flatnonzero(weight > 0)
    shares = _shares(capacity, weight.sum())
    w_u = weight[units]
    groups = _groups(starts)
    first = [g[0] for g in groups]
    dist = _unit_distances([epochs_from[i] for i in first], target, unit_of, R * C)
    homes = np.array([unit_of[starts[i]] for i in first])
    ui, uj = np.divmod(units, C)
    hi, hj = np.divmod(homes, C)
    tie = TIE * np.hypot(ui[None, :] - hi[:, None], uj[None, :] - hj[:, None])  # Euclidean tie-break
    g_share = np.array([shares[g].sum() for g in groups])
    g_assign, _, _ = balance(dist[:, units] + tie, w_u, g_share, tolerance)
    assign = np.empty(units.size, dtype=np.int64)
    for gi, g in enumerate(groups):
        sel = np.flatnonzero(g_assign == gi)
        assign[sel] = g[0] if len(g) == 1 else _sectors(units[sel], w_u[sel], homes[gi], C, np.array(g), shares[g])
    for gi, g in enumerate(groups):  # a robot keeps the mega-cell it starts in (its seed)
        pos = int(np.searchsorted(units, homes[gi]))
        if pos < units.size and units[pos] == homes[gi] and (len(g) == 1 or assign[pos] not in g):
            assign[pos] = g[0]
    seeds = _seeds_of(assign, units, starts, unit_of, dist, groups, R, C)
    grid_assign = _absorb_cut_off(_to_grid(assign, units, R, C), seeds, weight.reshape(R, C), shares)
    held = np.bincount(grid_assign[grid_assign >= 0], weights=weight.reshape(R, C)[grid_assign >= 0], minlength=k)
    if np.abs(held - shares).max() > tolerance + 1e-9:
        per_robot = np.stack([dist[next(gi for gi, g in enumerate(groups) if r in g)] for r in range(k)])
        grid_assign = rebalance(grid_assign, seeds, weight.reshape(R, C), shares, tolerance, per_robot.reshape(k, R, C))
    owner = np.full(grid.n_cells, -1, dtype=np.int64)
    owner[cells] = grid_assign.reshape(-1)[unit_of[cells]]
    owner = fine_connected(owner, grid.rows, grid.cols, [np.flatnonzero(unit_of == s) for s in seeds])
    return Regions(owner, grid_assign, seeds)


def balance(cost: np.ndarray, w: np.ndarray, share: np.ndarray, tolerance: float) -> tuple[np.ndarray, int, float]:
    """Units to robots by ``argmin_r cost[r, u] + b_r``, the offsets ``b`` tuned until each holds its share.

    Additive offsets rather than DARP's multiplicative weights: with geodesic costs a unit's
    quickest route from the seed runs through units at least as close to the same robot, so
    every region stays connected along its shortest-path tree (no correction needed). Each
    offset moves by its robot's excess over the units on its region's margin (a Newton
    step, damped when the worst excess stops falling). Returns (assignment, iterations, worst excess).
    """
    g = cost.shape[0]
    if g == 1:
        return np.zeros(cost.shape[1], dtype=np.int64), 0, 0.0
    b = np.zeros(g)
    damp = DAMP
    best = (np.inf, None)
    stall = 0
    it = 0
    w_mean = float(w.mean()) if w.size else 1.0
    for it in range(1, MAX_ITER + 1):
        total = cost + b[:, None]
        a = np.argmin(total, axis=0)
        low = total[a, np.arange(a.size)]
        err = np.bincount(a, weights=w, minlength=g) - share
        worst = float(np.abs(err).max())
        if worst < best[0] - 1e-9:
            best, stall = (worst, a), 0
        else:
            stall += 1
            if stall % STALL_ITER == 0:
                damp *= 0.5
        if worst <= tolerance + 1e-9 or damp < MIN_DAMP:
            break
        margin = np.count_nonzero(total - low[None, :] < MARGIN, axis=1)  # units a unit shift of b_r moves
        b += damp * err / (np.maximum(margin, 1) * w_mean) * MARGIN
    return best[1], it, best[0]


def _groups(starts: list[int]) -> list[list[int]]:
    """Robots grouped by start cell (first appearance order)."""
    out: dict[int, list[int]] = {}
    for i, s in enumerate(starts):
        out.setdefault(s, []).append(i)
    return list(out.values())


def _sectors(units: np.ndarray, w: np.ndarray, home: int, C: int, robots: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """Split a shared start's units into angular sectors around it, each of its robot's share."""
    hi, hj = divmod(int(home), C)
    ui, uj = np.divmod(units, C)
    ang = np.arctan2(ui - hi, uj - hj)
    ang = _unwrap(ang)
    order = np.lexsort((np.hypot(ui - hi, uj - hj), ang))
    cum = np.cumsum(w[order])
    cuts = np.cumsum(shares) / shares.sum() * cum[-1] if cum.size else np.zeros(len(robots))
    pick = np.minimum(np.searchsorted(cuts, cum - w[order] / 2), len(robots) - 1)
    out = np.empty(units.size, dtype=np.int64)
    out[order] = robots[pick]
    return out


def _seeds_of(assign: np.ndarray, units: np.ndarray, starts: list[int], unit_of, dist: np.ndarray, groups,
              R: int, C: int) -> list[int]:
    """Each robot's seed: its start's mega-cell if it holds it, else the unit nearest the start of its
    largest connected piece (a sector's main body; slivers near a shared start are absorbed later)."""
    seeds = []
    grid_assign = _to_grid(assign, units, R, C)
    for gi, g in enumerate(groups):
        for r in g:
            home = int(unit_of[starts[r]])
            if grid_assign.flat[home] == r or not (assign == r).any():
                seeds.append(home)
                continue
            lab, _ = ndimage.label(grid_assign == r, structure=FOUR)
            flat = lab.reshape(-1)
            body = np.flatnonzero(flat == np.argmax(np.bincount(flat)[1:]) + 1)
            seeds.append(int(body[np.argmin(dist[gi, body])]))
    return seeds


def fine_connected(owner: np.ndarray, rows: int, cols: int, homes: list[np.ndarray]) -> np.ndarray:
    """Owners with every region one 4-connected set of fine cells.

    Mega-cells that touch only across blocked fine cells leave a region in pieces a walk
    must jump between; every piece but the robot's main one (the one holding its seed
    mega-cell, unless another is over HOME_PIECE times larger) goes, cell by cell, to a
    region it touches. Cells touching none stay where they are.
    """
    g = owner.reshape(rows, cols).copy()
    k = len(homes)
    for _ in range(rows * cols):
        reached = np.zeros_like(g, dtype=bool)
        for r in range(k):
            lab, n = ndimage.label(g == r, structure=FOUR)
            if n == 0:
                continue
            sizes = np.bincount(lab.reshape(-1))
            sizes[0] = 0
            home = lab.reshape(-1)[homes[r]]
            home = home[home > 0]
            keep = int(np.argmax(sizes))
            if home.size and sizes[home].max() * HOME_PIECE >= sizes[keep]:
                keep = int(home[np.argmax(sizes[home])])
            reached |= lab == keep
        loose = np.argwhere((g >= 0) & ~reached)
        moved = False
        for a, b in loose.tolist():
            for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                x, y = a + da, b + db
                if 0 <= x < rows and 0 <= y < cols and reached[x, y]:
                    g[a, b] = g[x, y]
                    moved = True
                    break
        if not moved:
            break
    return g.reshape(-1)


def _shares(capacity: np.ndarray, total: float) -> np.ndarray:
    cap = np.asarray(capacity, dtype=float)
    cap = np.where(np.isfinite(cap), cap, np.nan)
    cap = np.where(np.isnan(cap), np.nanmax(cap, initial=1.0) * 10.0, cap)
    cap = np.maximum(cap, 0.0)
    if cap.sum() <= 0:
        cap = np.ones_like(cap)
    return cap / cap.sum() * total


def _unit_distances(fields, target, unit_of, n_units: int) -> np.ndarray:
    """(groups, n_units) fewest steps from each group's start to each unit's nearest target cell (+1)."""
    cells = np.flatnonzero(target)
    out = np.full((len(fields), n_units), np.inf)
    for i, field in enumerate(fields):
        np.minimum.at(out[i], unit_of[cells], field[cells])
    return np.where(np.isfinite(out), out + 1.0, UNREACHABLE)

def _to_grid(assign: np.ndarray, units: np.ndarray, R: int, C: int) -> np.ndarray:
    g = np.full(R * C, -1, dtype=np.int64)
    g[units] = assign
    return g.reshape(R, C)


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
