"""Cycles through a region's fine cells where its mega-cells are partly blocked: a 2-factor, merged.

Spanning-tree coverage (``stc``) gets its lossless cycles from the *full* 2 x 2 mega-cells
only; the cells of partly blocked ones are woven in one by one, and an odd group of them
(a mega-cell with one of its four cells blocked, a lone cell) costs a move each on a
4-grid, although the region as a whole may hold as many cells of one colour as of the
other. This module works on the fine grid instead (Gabriely & Rimon's partially occupied
cells, handled as Umans & Lenhart handle Hamiltonian cycles of grid graphs):

1. a **2-factor**: two edges at every cell of the region where possible (a maximum flow on
   the grid's bipartite black/white graph: source to black cells, capacity 2; black to white
   neighbours, 1; white cells to sink, 2), which splits the region into cycles, and paths
   where degrees fall short (dead ends, more cells of one colour);
2. **merges by 2 x 2 flips**: where two parallel sides of a 2 x 2 square belong to two
   different cycles, swapping them for the other two sides joins the cycles into one (a
   spanning-tree splice, on any pair of cycles); repeated until no flip joins two cycles.

The result has the shape ``stc_cycle`` gives (two cycle neighbours per cell, a component
label per cycle), so the weaver (``stc._Weaver``) walks it the same way: cells off every
cycle are woven in as leftover cells.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, maximum_flow

from sarplan.solvers.large.graph import has_arc

FACTOR_TRIES = 4  # factors at most, each without cells the last left short of two edges (_left_off)
MERGE_PASSES = 8  # sweeps over the 2 x 2 squares at most (a sweep that joins no cycles ends it)


def region_cycles(rows: int, cols: int, mask: np.ndarray, table: np.ndarray, start: int | None = None,
                  rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(nb, comp) of the cells in flat ``mask``: each cell's two neighbours on its cycle (-1 off every
    cycle) and its cycle's label (0 off every cycle), cycles merged by 2 x 2 flips.

    With ``start`` (a cell of ``mask``) the start has one edge in the factor: its component is a
    **path** from it (its label is the start's, one neighbour -1 at either end), which the flips
    grow by whole cycles (a walk is a path: it need not close). Edges join 4-neighbours with arcs
    both ways (``table``: ``graph.arc_table``); ``rng`` varies the factor (the order of the cells
    in the flow) and the order of the flips. Other paths (cells short of two edges: dead ends,
    more cells of one colour) are left off: woven in cell by cell.
    """
    start = start if start is not None and mask[start] else None
    nb = np.full((rows * cols, 2), -1, dtype=np.int64)
    comp = np.zeros(rows * cols, dtype=np.int64)
    cells = np.flatnonzero(mask)
    if cells.size == 0:
        return nb, comp
    r, c = np.divmod(cells, cols)  # the work is done within the region's bounding box
    r0, c0 = int(r.min()), int(c.min())
    h, w = int(r.max()) - r0 + 1, int(c.max()) - c0 + 1
    local = np.zeros(h * w, dtype=bool)
    local[(r - r0) * w + (c - c0)] = True
    box = table.reshape(rows, cols, -1)[r0:r0 + h, c0:c0 + w].reshape(h * w, -1)
    s = None if start is None else (start // cols - r0) * w + (start % cols - c0)
    lnb, lcomp = _box_cycles(h, w, local, box, s, rng)
    lr, lc = np.divmod(np.arange(h * w), w)
    to_grid = (lr + r0) * cols + (lc + c0)
    nb[to_grid] = np.where(lnb >= 0, to_grid[np.maximum(lnb, 0)], -1)
    comp[to_grid] = lcomp
    return nb, comp


def _box_cycles(rows: int, cols: int, mask: np.ndarray, table: np.ndarray, start: int | None,
                rng) -> tuple[np.ndarray, np.ndarray]:
    """``region_cycles`` on a grid of ``rows`` x ``cols`` cells (the region's bounding box)."""
    n = rows * cols
    arcs = _edges(rows, cols, mask, table)  # the arcs never change, only the mask: looked up once
    mask = _peel(rows, cols, mask, arcs, start)
    for _ in range(FACTOR_TRIES):
        right, down = _within(cols, mask, arcs)
        nb = _two_factor(rows, cols, mask, right, down, start, rng)
        _close_paths(nb, cols, right, down, start)
        parent, cycle = _components(nb, n)
        home = int(parent[start]) if start is not None else -1  # every cell points at its root
        short = mask & ((nb >= 0).sum(axis=1) < 2) & (parent != home)
        if not short.any():
            break
        mask &= ~_left_off(rows, cols, mask, short, start)
    _merge(rows, cols, nb, parent, cycle, right, down, home, rng)
    roots = parent.copy()
    while True:  # pointer jumping: every cell's root
        up = roots[roots]
        if np.array_equal(up, roots):
            break
        roots = up
    deg = (nb >= 0).sum(axis=1)
    on = mask & ((cycle[roots] & (deg == 2)) | ((roots == home) & (deg >= 1)))
    nb[~on] = -1
    comp = np.zeros(n, dtype=np.int64)
    _, label = np.unique(roots[on], return_inverse=True)
    comp[on] = label + 1
    return nb, comp


def _left_off(rows: int, cols: int, mask: np.ndarray, short: np.ndarray, start: int | None) -> np.ndarray:
    """The cells to leave off the next factor (woven in one by one): where one colour has more
    cells than a path from the start can take (as many of each, one more of the start's), that
    many of its ``short`` cells (short of two edges, off the start's path); else every short cell."""
    c = np.arange(rows * cols)
    black = (c // cols + c % cols) % 2 == 0
    nb_, nw = int((mask & black).sum()), int((mask & ~black).sum())
    s_black = start is not None and bool(black[start])
    excess = nb_ - nw - int(s_black) if nb_ >= nw else nw - nb_ - int(start is not None and not s_black)
    colour = black if nb_ >= nw else ~black
    pick = np.flatnonzero(short & colour)
    out = np.zeros_like(short)
    if excess > 0 and pick.size:
        out[pick[:excess]] = True
        return out
    return short


def _peel(rows: int, cols: int, mask: np.ndarray, arcs: tuple[np.ndarray, np.ndarray], start: int | None) -> np.ndarray:
    """``mask`` without its dead ends: cells with fewer than two usable edges, again and again
    (no cycle passes them; the weaver walks them, the walk's end in one of them). ``arcs``: the
    ``_edges`` of a mask holding ``mask``."""
    mask = mask.copy()
    for _ in range(rows * cols):
        right, down = _within(cols, mask, arcs)
        deg = right.astype(np.int64) + down
        deg[1:] += right[:-1]
        deg[cols:] += down[:-cols]
        lone = mask & (deg < 2)
        if start is not None:
            lone[start] = False
        if not lone.any():
            break
        mask &= ~lone
    return mask


def _edges(rows: int, cols: int, mask: np.ndarray, table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat bool masks: the edge from each cell to its right (resp. lower) neighbour may be used."""
    n = rows * cols
    c = np.arange(n)
    out = []
    for step, inside in ((1, c % cols < cols - 1), (cols, c < n - cols)):
        ok = inside & mask
        ok[ok] &= mask[c[ok] + step]
        a = c[ok]
        ok[ok] = has_arc(table, cols, a, a + step) & has_arc(table, cols, a + step, a)
        out.append(ok)
    return out[0], out[1]


def _within(cols: int, mask: np.ndarray, arcs: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``_edges`` of ``mask`` from ``arcs``, the ``_edges`` of a mask holding it (no edge there leaves
    the grid's last column or row, so the wrap-around of ``np.roll`` is never used)."""
    right0, down0 = arcs
    return right0 & mask & np.roll(mask, -1), down0 & mask & np.roll(mask, -cols)


def _two_factor(rows: int, cols: int, mask: np.ndarray, right: np.ndarray, down: np.ndarray, start: int | None,
                rng) -> np.ndarray:
    """(n, 2) neighbours of each cell in a maximum subgraph of degree at most 2 (1 at ``start``)."""
    n = rows * cols
    nb = np.full((n, 2), -1, dtype=np.int64)
    cells = np.flatnonzero(mask)
    if cells.size < 2:
        return nb
    if rng is not None:
        cells = rng.permutation(cells)
    m = cells.size
    node = np.full(n, -1, dtype=np.int64)
    node[cells] = np.arange(m)
    ra, da = np.flatnonzero(right), np.flatnonzero(down)
    a = np.concatenate([ra, da])
    b = np.concatenate([ra + 1, da + cols])
    black_a = (a // cols + a % cols) % 2 == 0
    blk, wht = np.where(black_a, a, b), np.where(black_a, b, a)
    is_black = (cells // cols + cells % cols) % 2 == 0
    src, snk = m, m + 1
    u = np.concatenate([node[blk], np.full(int(is_black.sum()), src), node[cells[~is_black]]])
    v = np.concatenate([node[wht], node[cells[is_black]], np.full(int((~is_black).sum()), snk)])
    cap = np.concatenate([np.ones(blk.size), np.full(u.size - blk.size, 2)]).astype(np.int32)
    if start is not None:  # the walk's first cell: one edge (the walk leaves it once)
        cap[blk.size + np.flatnonzero(np.concatenate([cells[is_black], cells[~is_black]]) == start)] = 1
    g = csr_matrix((cap, (u, v)), shape=(m + 2, m + 2))
    flow = maximum_flow(g, src, snk, method="dinic").flow.tocoo()
    sel = (flow.data > 0) & (flow.row < m) & (flow.col < m)
    p, q = cells[flow.row[sel]], cells[flow.col[sel]]
    ends, other = np.concatenate([p, q]), np.concatenate([q, p])
    order = np.argsort(ends, kind="stable")
    ends, other = ends[order], other[order]
    second = np.zeros(ends.size, dtype=bool)
    second[1:] = ends[1:] == ends[:-1]  # a cell's second edge (at most two: capacity 2)
    nb[ends[~second], 0] = other[~second]
    nb[ends[second], 1] = other[second]
    return nb


def _close_paths(nb: np.ndarray, cols: int, right: np.ndarray, down: np.ndarray, start: int | None) -> None:
    """Cut cycles off the factor's paths, in place: where a path's end ``e`` is a grid neighbour of
    its ``i``-th cell, the edge ``e - p_i`` closes ``p_0 .. p_i`` into a cycle and the path goes on from
    ``p_(i+1)`` (the farthest such cell first, so the path left is shortest); from either end, until
    neither end has such a neighbour. What is left of a path is woven in cell by cell."""
    def usable(a: int, b: int) -> bool:
        lo, hi = min(a, b), max(a, b)
        return bool(right[lo]) if hi - lo == 1 else bool(down[lo]) if hi - lo == cols else False

    ends = np.flatnonzero((nb >= 0).sum(axis=1) == 1).tolist()
    nbl = nb.tolist()  # Python lists: one cell at a time
    done: set[int] = set()
    for e in ends:
        if e == start:
            continue
        if e in done or (nbl[e][0] >= 0) + (nbl[e][1] >= 0) != 1:  # already seen, or since closed into a cycle
            continue
        path = walk_path(nbl, e)
        while len(path) >= 4:
            cut = _cut(path, cols, usable, path[-1] == start)
            if cut is None:
                if path[-1] == start:
                    break
                path = path[::-1]
                cut = _cut(path, cols, usable, path[-1] == start)
                if cut is None:
                    break
            i = cut
            if i + 1 < len(path):
                _unlink(nbl, path[i], path[i + 1])
            _link(nbl, path[0], path[i])
            path = path[i + 1:]
        done.update(path)
        done.add(path[-1] if path else e)
    nb[:] = np.asarray(nbl, dtype=np.int64)


def walk_path(nb, e: int) -> list[int]:
    """The cells of the path that ends at ``e``, from ``e`` to its other end (``nb``: rows of two
    neighbours, -1 for none; e.g. ``region_cycles`` with a start, from the start)."""
    out, prev, here = [e], -1, e
    while True:
        a, b = int(nb[here][0]), int(nb[here][1])
        nxt = b if a == prev else a
        if nxt < 0:
            return out
        if nxt == e or len(out) >= len(nb):
            raise ValueError("not a path: the factor's edges close on themselves")
        out.append(nxt)
        prev, here = here, nxt


def _cut(path: list[int], cols: int, usable, keep_last: bool) -> int | None:
    """The farthest position ``i >= 3`` whose cell the path's first cell may be joined to (None: none);
    ``keep_last``: not the last cell (the walk's start stays a path end)."""
    e = path[0]
    at = {c: i for i, c in enumerate(path)}
    best = None
    for y in (e - 1, e + 1, e - cols, e + cols):
        i = at.get(y)
        if i is not None and i >= 3 and usable(e, y) and (best is None or i > best) and not (keep_last and i == len(path) - 1):
            best = i
    return best


def _link(nb: list, p: int, q: int) -> None:
    nb[p][0 if nb[p][0] < 0 else 1] = q
    nb[q][0 if nb[q][0] < 0 else 1] = p


def _unlink(nb: list, p: int, q: int) -> None:
    nb[p][0 if nb[p][0] == q else 1] = -1
    nb[q][0 if nb[q][0] == p else 1] = -1


def _components(nb: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(parent, cycle): a union-find forest of the subgraph's components (each cell its component's
    root to start with) and, per root, True when the component is a cycle (every cell of degree 2)."""
    has = nb >= 0
    p = np.repeat(np.arange(n), 2)[has.reshape(-1)]
    q = nb.reshape(-1)[has.reshape(-1)]
    _, label = connected_components(csr_matrix((np.ones(p.size), (p, q)), shape=(n, n)), directed=False)
    first = np.full(label.max() + 1, -1, dtype=np.int64)
    order = np.arange(n)[::-1]
    first[label[order]] = order  # the lowest cell of each component is its root
    parent = first[label]
    deg = has.sum(axis=1)
    short = np.zeros(label.max() + 1, dtype=bool)
    np.logical_or.at(short, label, deg < 2)
    cycle = np.zeros(n, dtype=bool)
    cycle[first] = ~short
    return parent, cycle


def _merge(rows: int, cols: int, nb: np.ndarray, parent: np.ndarray, cycle: np.ndarray, right: np.ndarray,
           down: np.ndarray, home: int, rng) -> None:
    """Join cycles by 2 x 2 flips, in place (``region_cycles``): two cycles, or a cycle and the start's
    path (root ``home``; -1: none)."""
    n = rows * cols
    corner = np.flatnonzero(right & down & np.roll(right, -cols) & np.roll(down, -1) & (np.arange(n) < n - cols))
    if corner.size == 0:
        return
    if rng is not None:
        corner = rng.permutation(corner)
    nbl = nb.tolist()  # Python lists: the sweeps touch one cell at a time
    par = parent.tolist()
    joins = (cycle | (np.arange(n) == home)).tolist()  # per root: may be joined (a cycle, or the start's path)

    def find(c: int) -> int:
        root = c
        while par[root] != root:
            root = par[root]
        while par[c] != root:
            par[c], c = root, par[c]
        return root

    def swap(p: int, q: int, new: int) -> None:  # p's edge to q becomes an edge to new
        row = nbl[p]
        row[0 if row[0] == q else 1] = new

    for _ in range(MERGE_PASSES):
        joined = False
        for a in corner.tolist():
            b, c = a + 1, a + cols
            d = c + 1
            na, nd = nbl[a], nbl[d]
            if b in na and c in nd:  # a - b and c - d: to a - c and b - d
                p, q, s, t = a, b, c, d
            elif c in na and b in nd:  # a - c and b - d: to a - b and c - d
                p, q, s, t = a, c, b, d
            else:
                continue
            rp, rs = find(p), find(s)
            if rp == rs or not (joins[rp] and joins[rs]):
                continue
            swap(p, q, s)
            swap(s, t, p)
            swap(q, p, t)
            swap(t, s, q)
            if rs == home:
                rp, rs = rs, rp
            par[rs] = rp  # the start's path keeps its root
            joined = True
        if not joined:
            break
    nb[:] = np.asarray(nbl, dtype=np.int64)
    parent[:] = par
