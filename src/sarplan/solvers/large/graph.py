"""Compact movement graphs and vectorised distance fields for the large-area planner.

The walker needs, per robot profile, adjacency lists it can scan quickly in Python
(out-arcs of a cell as ``(dst, epochs, energy)``), and a few whole-grid distance fields
(epochs and energy from each start, epochs to a set of cells) that scipy's compiled
Dijkstra computes in milliseconds on 10,000 cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sarplan.costs import step_graph
from sarplan.types import ArcCosts, Problem


@dataclass
class Adjacency:
    """Out-arcs of every cell for one cost table (Python lists, for the walker)."""

    out: list[list[tuple[int, int, float]]]  # cell -> [(dst, epochs, motion J)], wait arc included
    base: float  # base energy per epoch (J)
    explore: list[float]  # exploring energy per cell (J)
    move_min: float  # cheapest moving arc (J)
    quick: int = 1  # steps of the quickest moving arc (a straight move on the flat)

    @classmethod
    def of(cls, costs: ArcCosts, n_cells: int) -> "Adjacency":
        out: list[list[tuple[int, int, float]]] = [[] for _ in range(n_cells)]
        order = np.lexsort((costs.energy_J, costs.epochs, costs.src))  # quickest, cheapest first
        for s, d, e, en in zip(
            costs.src[order].tolist(), costs.dst[order].tolist(), costs.epochs[order].tolist(), costs.energy_J[order].tolist()
        ):
            out[s].append((d, e, en))
        moving = costs.src != costs.dst
        move_min = float(costs.energy_J[moving].min()) if moving.any() else 0.0
        return cls(out, float(costs.base_epoch_J), costs.explore_J.tolist(), move_min, costs.quickest_steps)


def _matrix(costs: ArcCosts, n_cells: int, weight: np.ndarray) -> csr_matrix:
    moving = costs.src != costs.dst
    return csr_matrix((weight[moving] + 1e-12, (costs.src[moving], costs.dst[moving])), shape=(n_cells, n_cells))


def epochs_field(costs: ArcCosts, n_cells: int, sources, reverse: bool = False, limit: float = np.inf) -> np.ndarray:
    """Fewest epochs from (or, with ``reverse``, to) the nearest of ``sources``; inf if cut off
    (or, with ``limit``, farther than ``limit`` epochs: the search stops there)."""
    g = step_graph(costs, n_cells, reverse=reverse)  # built once per cost table
    sources = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    if sources.size == 0:
        return np.full(n_cells, np.inf)
    return np.round(dijkstra(g, directed=True, indices=sources, min_only=True, limit=limit), 9)


def energy_field(costs: ArcCosts, n_cells: int, source: int) -> np.ndarray:
    """Least energy (motion + base per epoch) from ``source`` to every cell."""
    cache = costs.__dict__.setdefault("_energy_graphs", {})
    if n_cells not in cache:  # built once per cost table (one field per robot start)
        cache[n_cells] = _matrix(costs, n_cells, costs.energy_J + costs.epochs * costs.base_epoch_J)
    return dijkstra(cache[n_cells], directed=True, indices=int(source))


def entry_energy(costs: ArcCosts, n_cells: int) -> np.ndarray:
    """Cheapest motion energy of a move into each cell (inf if no move enters it)."""
    moving = costs.src != costs.dst
    out = np.full(n_cells, np.inf)
    np.minimum.at(out, costs.dst[moving], costs.energy_J[moving])
    return out


def adjacency_cache(problem: Problem) -> dict[str, Adjacency]:
    return {key: Adjacency.of(c, problem.grid.n_cells) for key, c in problem.costs.items()}


def steps_between(table: np.ndarray, q: float, cols: int, blocked: np.ndarray, a: np.ndarray,
                  b: np.ndarray) -> np.ndarray:
    """Steps from cells ``a`` to cells ``b``: the arc's (``arc_table``) between neighbours, else ``q`` per
    grid step (two more where a straight two-step jump's middle cell is blocked)."""
    ra, ka = np.divmod(a, cols)
    rb, kb = np.divmod(b, cols)
    dr, dk = rb - ra, kb - ka
    gap = (np.abs(dr) + np.abs(dk)).astype(float)
    near = (np.abs(dr) <= 1) & (np.abs(dk) <= 1)
    arc = np.where(near, table[a, np.clip((dr + 1) * 3 + dk + 1, 0, 8)], np.inf)
    straight2 = (gap == 2) & ((dr == 0) | (dk == 0))
    mid = np.where(straight2, (ra + rb) // 2 * cols + (ka + kb) // 2, 0)
    est = q * (gap + 2 * (straight2 & blocked[mid]))
    return np.where(a == b, 0.0, np.where(np.isfinite(arc), arc, est))


def step_between(table: np.ndarray, q: float, cols: int, blocked: np.ndarray, a: int, b: int) -> float:
    """``steps_between`` for one pair of cells."""
    if a == b:
        return 0.0
    (ra, ka), (rb, kb) = divmod(a, cols), divmod(b, cols)
    dr, dk = rb - ra, kb - ka
    if abs(dr) <= 1 and abs(dk) <= 1:
        arc = float(table[a, (dr + 1) * 3 + dk + 1])
        if math.isfinite(arc):
            return arc
    gap = abs(dr) + abs(dk)
    if gap == 2 and (dr == 0 or dk == 0) and blocked[(ra + rb) // 2 * cols + (ka + kb) // 2]:
        gap += 2  # around the blocked middle cell
    return float(q * gap)


def grid_nbrs(c: int, rows: int, cols: int) -> list[int]:
    """The 4-neighbours of cell ``c`` on a ``rows`` x ``cols`` grid (up, down, left, right)."""
    r, k = divmod(c, cols)
    out = []
    if r > 0:
        out.append(c - cols)
    if r < rows - 1:
        out.append(c + cols)
    if k > 0:
        out.append(c - 1)
    if k < cols - 1:
        out.append(c + 1)
    return out


def has_arc(table: np.ndarray, cols: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pair, True when an arc leads from ``a`` to ``b`` (``arc_table``)."""
    dr, dk = b // cols - a // cols, b % cols - a % cols
    near = (np.abs(dr) <= 1) & (np.abs(dk) <= 1) & (a != b)
    return near & np.isfinite(table[a, np.clip((dr + 1) * 3 + dk + 1, 0, 8)])


def arc_table(costs: ArcCosts, n: int, cols: int) -> np.ndarray:
    """(n, 9) steps of the arc from each cell in each direction ((dr + 1) * 3 + dc + 1), inf where none."""
    cache = costs.__dict__.setdefault("_arc_tables", {})
    if (n, cols) in cache:  # built once per cost table
        return cache[(n, cols)]
    t = np.full((n, 9), np.inf)
    moving = costs.src != costs.dst
    src, dst = costs.src[moving], costs.dst[moving]
    dr, dk = dst // cols - src // cols, dst % cols - src % cols
    ok = (np.abs(dr) <= 1) & (np.abs(dk) <= 1)
    t[src[ok], ((dr + 1) * 3 + dk + 1)[ok]] = costs.epochs[moving][ok]
    cache[(n, cols)] = t
    return t


def symmetric_arcs(costs: ArcCosts, n: int, cols: int) -> bool:
    """True when every arc has a reverse arc of the same steps (a walk costs the same backwards)."""
    cache = costs.__dict__.setdefault("_symmetric", {})
    if (n, cols) not in cache:  # computed once per cost table
        table = arc_table(costs, n, cols)
        src, d = np.nonzero(np.isfinite(table))
        dr, dk = d // 3 - 1, d % 3 - 1
        dst = src + dr * cols + dk
        inside = bool(((dst >= 0) & (dst < n)).all())
        cache[(n, cols)] = inside and bool(np.array_equal(table[np.clip(dst, 0, n - 1), (1 - dr) * 3 + (1 - dk)],
                                                          table[src, d]))
    return cache[(n, cols)]
