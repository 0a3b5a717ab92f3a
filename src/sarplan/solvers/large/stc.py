"""Spanning-tree coverage walks inside each robot's region (Gabriely & Rimon), the rest by cheapest insertion.

Gabriely & Rimon ("Spanning-tree based coverage of continuous areas by a mobile robot",
Ann. Math. Artif. Intell. 2001): on the 2 x 2-coarsened grid, a walk around a spanning
tree of the mega-cells, keeping the tree on one side, visits every fine cell of those
mega-cells exactly once and returns next to where it began: ``4 m`` cells in ``4 m - 1``
straight moves, nothing lost. Built here without recursion: every mega-cell starts as the
4-cycle of its fine cells, and each tree edge splices the two cycles it joins (drop the
two facing sides, add the two crossing links), which leaves one Hamiltonian cycle of the
fine cells; the robot walks it from its start (or from the cycle cell nearest its start).

"Where the region allows it": only **full** mega-cells (all four fine cells to explore,
owned by the robot) are walked that way, those of the tree's component nearest the
robot's start. Every other cell of the region (partly blocked or partly targeted
mega-cells, odd rows and columns, other components) is inserted into the walk where it
lengthens it least (before or after an adjacent cell, in order of distance from the
walk, so chains of such cells are threaded one after the other); consecutive cells that
are not adjacent are joined by the robot's quickest route.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from sarplan.solvers.large.darp import mega_layout
from sarplan.solvers.large.graph import epochs_field
from sarplan.solvers.timeline import RawLeg, leading_wait
from sarplan.types import ArcCosts, Problem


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
    u_list, v_list = [], []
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
    return np.minimum(t.row, t.col), np.maximum(t.row, t.col)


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


def region_sequence(problem: Problem, owner: np.ndarray, robot: int, start_field: np.ndarray,
                    rng: np.random.Generator | None = None) -> list[int]:
    """The order in which ``robot`` explores its region: STC cycles of its full mega-cells plus inserted cells.

    The cycle of the component of full mega-cells nearest the start is walked from the start
    (or from its cycle cell nearest the start); every other component's cycle is spliced in
    whole, next to the walk cell it touches, entered at that cell's neighbour; the remaining
    cells are threaded in by cheapest insertion.
    """
    from scipy import ndimage

    grid = problem.grid
    r = problem.robots[robot]
    R, C, unit_of = mega_layout(grid.rows, grid.cols)
    full = full_units(problem, owner, robot)
    nb = stc_cycle(grid.rows, grid.cols, full, rng)
    on_cycle = nb[:, 0] >= 0
    reverse = bool(rng.random() < 0.5) if rng is not None else False
    lab, n_comp = ndimage.label(full.reshape(R, C), structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    comp = np.where(on_cycle, lab.reshape(-1)[unit_of], 0)  # per fine cell: its cycle's component (0: none)
    seq: list[int] = []
    if on_cycle.any():
        cyc = np.flatnonzero(on_cycle)
        entry = r.start_cell if on_cycle[r.start_cell] else int(cyc[np.argmin(start_field[cyc])])
        seq = walk_cycle(nb, entry, reverse)
        if entry == r.start_cell and problem.start_explored:
            seq = seq[1:]
        seq = _splice_components(problem.costs[r.profile], nb, comp, n_comp, comp[entry], seq, start_field)
    rest = np.flatnonzero((owner == robot) & ~on_cycle)
    rest = rest[rest != r.start_cell] if problem.start_explored else rest
    return _insert(problem, r, seq, rest)


def _splice_components(costs: ArcCosts, nb: np.ndarray, comp: np.ndarray, n_comp: int, first: int,
                       seq: list[int], start_field: np.ndarray) -> list[int]:
    """Splice the cycles of the other components into the walk, nearest the start first."""
    if n_comp <= 1:
        return seq
    moving = costs.src != costs.dst
    src, dst = costs.src[moving], costs.dst[moving]
    done = {first}
    pending = sorted((c for c in range(1, n_comp + 1) if c != first),
                     key=lambda c: float(start_field[comp == c].min()))
    while pending:
        in_walk = np.zeros(comp.size, dtype=bool)
        in_walk[seq] = True
        pos = {c: i for i, c in enumerate(seq)}
        placed = False
        for c in pending:
            sel = in_walk[src] & (comp[dst] == c)  # arcs from the walk into this component
            if not sel.any():
                continue
            a, x = int(src[sel][0]), int(dst[sel][0])
            block = walk_cycle(nb, x)
            i = pos[a]
            seq = seq[: i + 1] + block + seq[i + 1:]
            pending.remove(c)
            done.add(c)
            placed = True
            break
        if not placed:  # no component touches the walk: the nearest to its end goes last, as a jump
            c = pending.pop(0)
            seq = seq + walk_cycle(nb, int(np.flatnonzero(comp == c)[0]))
    return seq


def _insert(problem: Problem, robot, seq: list[int], rest: np.ndarray) -> list[int]:
    """Thread ``rest`` into the walk ``start -> seq`` where each lengthens it least (cheapest insertion)."""
    if rest.size == 0:
        return seq
    grid = problem.grid
    n = grid.n_cells
    costs = problem.costs[robot.profile]
    start = robot.start_cell
    nxt = np.full(n + 1, -1, dtype=np.int64)
    prv = np.full(n + 1, -1, dtype=np.int64)
    head = n  # virtual head: the start before any exploring
    chain = [head] + list(seq)
    nxt[chain[:-1]] = chain[1:]
    prv[chain[1:]] = chain[:-1]
    in_seq = np.zeros(n + 1, dtype=bool)
    in_seq[chain] = True
    index = costs.index
    steps = costs.epochs
    q = int(steps[costs.src != costs.dst].min()) if (costs.src != costs.dst).any() else 1
    cols = grid.cols

    def d(u: int, v: int) -> float:
        if u < 0 or v < 0:
            return 0.0
        u = start if u == head else u
        if u == v:
            return 0.0
        a = index.get((u, v))
        if a is not None:
            return float(steps[a])
        ur, uc = divmod(u, cols)
        vr, vc = divmod(v, cols)
        return float(q * (abs(ur - vr) + abs(uc - vc)))

    nbrs = _neighbours(costs, n)
    seeds = [c for c in chain if c != head] or [start]
    order = rest[np.argsort(epochs_field(costs, n, seeds)[rest], kind="stable")]
    tail = chain[-1]
    for x in order.tolist():
        anchors = [a for a in nbrs[x] if in_seq[a]] or [tail]  # no neighbour in the walk: go there last
        best = None
        for a in anchors:
            b = int(nxt[a])
            gain = d(a, x) + d(x, b) - (d(a, b) if b >= 0 else 0.0)
            if best is None or gain < best[0]:
                best = (gain, a, b)
            p = int(prv[a])
            if p >= 0 and d(p, x) + d(x, a) - d(p, a) < best[0]:
                best = (d(p, x) + d(x, a) - d(p, a), p, a)
        _, a, b = best
        nxt[a], prv[x], nxt[x] = x, a, b
        if b >= 0:
            prv[b] = x
        else:
            tail = x
        in_seq[x] = True
    out, c = [], int(nxt[head])
    while c >= 0:
        out.append(c)
        c = int(nxt[c])
    return out


def _neighbours(costs: ArcCosts, n: int) -> list[list[int]]:
    moving = costs.src != costs.dst
    nb: list[list[int]] = [[] for _ in range(n)]
    for s, t in zip(costs.src[moving].tolist(), costs.dst[moving].tolist()):
        nb[t].append(s)
    return nb


class RouteFinder:
    """Quickest routes of one cost table (Dijkstra from each source asked for, on demand)."""

    def __init__(self, costs: ArcCosts, n: int):
        moving = costs.src != costs.dst
        self.g = csr_matrix((costs.epochs[moving].astype(float) + 1e-9, (costs.src[moving], costs.dst[moving])),
                            shape=(n, n))
        self.index = costs.index
        self.epochs = costs.epochs

    def legs(self, a: int, b: int) -> list[RawLeg]:
        if a == b:
            return []
        arc = self.index.get((a, b))
        if arc is not None:
            return [(a, b, int(self.epochs[arc]))]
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
    legs: list[RawLeg] = []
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


def stc_routes(problem: Problem, owner: np.ndarray, epochs_from: list[np.ndarray],
               rng: np.random.Generator | None = None) -> list[list[RawLeg]]:
    """Every robot's raw legs: its region's STC walk (plus inserted cells), along quickest routes."""
    finders: dict[str, RouteFinder] = {}
    raw = []
    for i, r in enumerate(problem.robots):
        if r.profile not in finders:
            finders[r.profile] = RouteFinder(problem.costs[r.profile], problem.grid.n_cells)
        seq = region_sequence(problem, owner, i, epochs_from[i], rng)
        raw.append(leading_wait(r) + sequence_legs(problem, i, seq, finders[r.profile]))  # busy until free_from
    return raw


def darp_stc_routes(problem: Problem, epochs_from: list[np.ndarray], target: np.ndarray, capacity: np.ndarray,
                    seed: int = 0) -> tuple[np.ndarray, list[list[RawLeg]]]:
    """A DARP partition of ``target`` by capacity, walked by STC: (owner of every cell, raw legs)."""
    from sarplan.solvers.large.darp import darp_regions

    rng = np.random.default_rng(seed)
    regions = darp_regions(problem, epochs_from, target, capacity, rng=rng)
    return regions.owner, stc_routes(problem, regions.owner, epochs_from, rng)
