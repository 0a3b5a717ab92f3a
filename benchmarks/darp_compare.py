"""DARP's home ground: flat, energy-free grids, full coverage; sarplan against DARP-style baselines.

    .venv/bin/python benchmarks/darp_compare.py            # 20x20, 50x50, 100x100
    .venv/bin/python benchmarks/darp_compare.py --sizes 20 # one size (a quick check)
    .venv/bin/python benchmarks/darp_compare.py --sizes 100 --only sarplan --starts distinct
    .venv/bin/python benchmarks/darp_compare.py --terrain 256 100 --time-limit 120   # batteries + terrain
    .venv/bin/python benchmarks/darp_compare.py --terrain 128 25 --bound-only        # the bound's terms alone

Instances (issue 14): n x n cells (n = 20, 50, 100), k = 4 and 10 robots, starts "distinct"
(k free cells drawn at random over the grid, seed 0) or "corner" (all in cell (0, 0)),
without or with obstacles (random 1-4 x 1-4 blocks until 10 % of the cells are blocked;
cells cut off from (0, 0) blocked too). ERR 100 %, start cells explored at epoch 0, wheeled
profile at 1 m/s on 10 m cells in 10 s epochs, ``moves: physical`` (a straight move is one
epoch, a diagonal two), battery 1 GJ (out of the way), reserve 0. The makespan is in epochs,
which on these grids are moves (sarplan plans 8-connected; a diagonal counts two).

Methods: **sarplan** (``solve_large`` as it is: the DARP-method partition + STC candidate
among the others), **previous** (``solve_large`` without that candidate and without the
early stop near the bound: the behaviour before), **darp+stc** (the DARP-style baseline of
``benchmarks/large_area.py``), and **DARP (published)** when importable: the published
implementation is not on PyPI (the PyPI name ``darp`` is an unrelated argument parser), so
the column says "n/a" unless a module ``darp_published`` exposing
``makespan(n_rows, n_cols, starts, blocked) -> int`` is on the path (a separate, optional
environment; sarplan neither depends on it nor copies it).

``--terrain N K``: N x N cells of Barcelona's Eixample (4 m cells, DEM slopes, OSM buildings
blocked), K robots at distinct street cells, real wheeled batteries, continuous timing
(``terrain_instance``): sarplan alone; a table of the time of each stage of ``solve_large``
in the run (``StageTimer``), its mission time, bound and gap, the gap split by where
the plan's time goes (``gap_parts``), the bound without its path-cover term and without
its time potentials too (``without_path_cover``), how the path cover's flow explores its
cells (``path_cover_structure``), and how many cells a run of quick moves can explore
(``quick_runs``) against the cells each robot needs.

``--bound-only``: with ``--terrain``, the bound's terms and the path cover's structure
without planning (a quick look at the bound alone).

Columns: instance, lower bound (``bounds.lower_bound``), then per method makespan, gap
(makespan / bound - 1) and wall time (s). Every plan is run through the validator.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from large_area import battery_cut, darp_stc  # noqa: E402

import sarplan.solvers.large as large  # noqa: E402
from sarplan.grid import build_grid  # noqa: E402
from sarplan.mission import parse_mission  # noqa: E402
from sarplan.problem import build_problem  # noqa: E402
from sarplan.solvers import SolverOptions  # noqa: E402
from sarplan.solvers.bounds import lower_bound  # noqa: E402
from sarplan.types import Problem  # noqa: E402
from sarplan.grid import random_blocks  # noqa: E402
from sarplan.limits import MAX_TRT_STEPS  # noqa: E402
from sarplan.validate import validate_plan  # noqa: E402

OBSTACLE_SHARE = 0.10


def obstacles(n: int, rng: np.random.Generator) -> np.ndarray:
    """Random 1-4 x 1-4 blocks until OBSTACLE_SHARE of the cells are blocked (``grid.random_blocks``)."""
    return random_blocks(n, rng, OBSTACLE_SHARE)


def instance(n: int, k: int, starts: str, with_obstacles: bool, seed: int = 0) -> tuple[Problem, list, np.ndarray]:
    """(problem, start cells (row, col), blocked mask) of one instance."""
    rng = np.random.default_rng(seed)
    blocked = obstacles(n, rng) if with_obstacles else np.zeros((n, n), dtype=bool)
    free = np.argwhere(~blocked)
    if starts == "corner":
        st = [(0, 0)] * k
    else:
        st = [tuple(int(x) for x in free[i]) for i in rng.choice(len(free), k, replace=False)]
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)},
              "overrides": {"max_speed_mps": 1.0, "battery_J": 1e9}} for s in st]
    m = parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": 100, "timing": "epochs",
        "trt_epochs": 10_000, "tfs": k, "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": "physical", "start_explored": True},
    })
    g, _ = build_grid(m)
    g = replace(g, blocked=blocked)
    need = int((~blocked).sum())
    return build_problem(m, k, g, horizon_epochs=int(need / k * 2.5) + 100), st, blocked


# the terrain instance's TRT: 2 s per cell of the area per robot (1,311 s at 256 x 256 with 100 robots,
# about twice the bound), and its planning step: a 4 m move at 1 m/s in 100 steps, so rounding a
# move's time up to the step costs at most 1 % (the default, 1/15 of the move under the longer TRT
# this instance had before, cost 6.7 % on every move: a move on the DEM's gentle slopes takes
# 4.0004 s, just over 15 steps, so 16)
TERRAIN_TRT_S_PER_CELL = 2.0
TERRAIN_STEPS_PER_MOVE = 100


def terrain_instance(n: int = 256, k: int = 100, seed: int = 0, cell_m: float = 4.0) -> Problem:
    """n x n cells of Barcelona's Eixample (DEM slopes + OSM buildings blocked), k robots at distinct
    street cells (seed), real wheeled batteries (10 % reserve), continuous timing, ERR 40 % of the
    reachable cells (at 256 x 256 with 100 robots about 160 cells a robot; a battery pays for about 200),
    TRT and planning step as above."""
    root = Path(__file__).resolve().parents[1]
    trt_s = TERRAIN_TRT_S_PER_CELL * n * n / k
    per_move = min(TERRAIN_STEPS_PER_MOVE, int(cell_m / (trt_s / MAX_TRT_STEPS)))  # whole steps per move (1 m/s)
    spec = {
        "area": {"width_m": n * cell_m, "height_m": n * cell_m, "centre": {"lat": 41.3838, "lon": 2.1547},
                 "cell_size_m": cell_m},
        "terrain": {"dem": "data/barcelona_dem_1arcsec.tif", "osm": "data/barcelona_eixample_2012.osm",
                    "allow_partial_osm": True},
        "timing": "continuous", "speed_mps": 1.0, "err_percent": 40, "tfs": k,
        "trt_s": trt_s, "planning_step_s": cell_m / per_move,
        "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
        "battery": {"reserve_percent": 10}, "conventions": {"err_of": "reachable"},
    }
    m = parse_mission(spec, base_dir=root)
    g, _ = build_grid(m)
    from scipy import ndimage

    lab, _ = ndimage.label(~g.blocked)
    big = np.argmax(np.bincount(lab.ravel())[1:]) + 1
    free = np.argwhere(lab == big)
    rng = np.random.default_rng(seed)
    st = [tuple(int(x) for x in free[i]) for i in rng.choice(len(free), k, replace=False)]
    probe = [{**spec["fleet"][0], "start": {"cell": list(st[0])}}]
    roomy = _roomy_cells(build_problem(parse_mission({**spec, "fleet": probe}, base_dir=root), 1, g))
    spare = (tuple(int(x) for x in free[i]) for i in rng.permutation(len(free)))
    st = [c if roomy[c] else next(s for s in spare if roomy[s] and s not in st) for c in st]
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(c)}, "overrides": {"max_speed_mps": 1.0}}
             for c in st]
    m = parse_mission({**spec, "fleet": fleet}, base_dir=root)
    return build_problem(m, k, g)


def _roomy_cells(p: Problem) -> np.ndarray:
    """(rows, cols) mask of the largest strongly connected set of cells of the robot's moves: a start
    there can leave and come back (a cell of the largest free block may have no move out: too steep).
    A drawn start outside it is replaced by a later draw, so the other starts stay as drawn."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    c, n = p.costs[p.robots[0].profile], p.grid.n_cells
    moving = c.src != c.dst
    graph = csr_matrix((np.ones(int(moving.sum())), (c.src[moving], c.dst[moving])), shape=(n, n))
    _, comp = connected_components(graph, directed=True, connection="strong")
    big = np.bincount(comp[p.grid.explorable.ravel()]).argmax()
    return ((comp == big) & p.grid.explorable.ravel()).reshape(p.grid.rows, p.grid.cols)


# stages of solve_large timed by the terrain benchmark: (label, module attribute wrapped)
STAGES = (("bound", "bound_or_infeasible"), ("stop bound", "stop_bound"), ("fields", "robot_fields"),
          ("graphs", "adjacency_cache"), ("partition", "partition"), ("walks", "walk"),
          ("DARP candidates", "darp_stc_routes"), ("assemble", "assemble_plan"), ("local search", "improve_plan"))


class StageTimer:
    """Wall time and calls of the stages of ``solve_large``, by wrapping its module's names."""

    def __init__(self):
        self.seconds = {label: 0.0 for label, _ in STAGES}
        self.calls = {label: 0 for label, _ in STAGES}
        self._saved = {}

    def __enter__(self):
        for label, name in STAGES:
            fn = getattr(large, name)
            self._saved[name] = fn
            setattr(large, name, self._wrap(label, fn))
        return self

    def __exit__(self, *exc):
        for name, fn in self._saved.items():
            setattr(large, name, fn)

    def _wrap(self, label, fn):
        def timed(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.seconds[label] += time.perf_counter() - t0
                self.calls[label] += 1
        return timed


def gap_parts(p: Problem, plan, lb: int) -> dict[str, float]:
    """Where the plan's steps go beyond the bound's, as shares of ``k * lb`` (robot-steps).

    The bound is about the fleet's explored cells each entered by its quickest entry on the
    bound's durations. Per robot, up to the mission end: *rounding* (each exploring move's
    planned steps over its bound duration), *slower entries* (an exploring move's bound
    duration over the quickest entry of its cell: uphill, diagonal), *moves that explore
    nothing*, *waits* (idle, or done early), and the quickest entries of the cells the plan
    explored less the bound's robot-steps (negative where the bound counts more than those
    entries, e.g. its fan-out term). They add up to the gap."""
    from sarplan.solvers.bounds import _profile_prices

    M, k = plan.mission_epochs, len(p.robots)
    parts = dict.fromkeys(("rounding", "slower entries", "non-exploring moves", "waits", "entries less the bound"), 0.0)
    entries = 0.0
    for robot, route in zip(p.robots, plan.routes):
        c = p.costs[robot.profile]
        quick = _profile_prices(p, c)[1]
        busy = 0
        for leg in route.legs:
            if leg.start_epoch >= M:
                break
            steps = min(leg.epochs, M - leg.start_epoch)
            busy += steps
            if leg.src == leg.dst:
                parts["waits"] += steps
            elif not leg.explores:
                parts["non-exploring moves"] += steps
            else:
                b = int(c.bound_durations[c.index[(leg.src, leg.dst)]])
                q = float(quick[leg.dst])
                parts["rounding"] += steps - b
                parts["slower entries"] += b - q
                entries += q
        parts["waits"] += M - busy
    parts["entries less the bound"] = entries - k * lb
    return {key: v / (k * lb) for key, v in parts.items()}


# quick moves for ``quick_runs``: at most these multiples of the quickest move
QUICK_FACTORS = (1.05, 1.2, 1.45)


def quick_runs(p: Problem, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(per explorable cell, per robot start) an upper estimate of the most explorable cells on one
    run of *quick* moves (at most ``factor`` x the quickest move) from there: the longest path in
    the strongly connected components of the quick moves, each component counted whole.

    A robot whose runs are short must make slower moves between them; the bound prices every
    explored cell at its quickest entry, as if a robot could chain quick moves for its whole walk."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    c = p.costs[p.robots[0].profile]
    n = p.grid.n_cells
    quick = (c.src != c.dst) & (c.bound_durations <= factor * c.quickest_steps)
    graph = csr_matrix((np.ones(int(quick.sum())), (c.src[quick], c.dst[quick])), shape=(n, n))
    n_comp, comp = connected_components(graph, directed=True, connection="strong")
    size = np.bincount(comp, weights=p.grid.explorable.ravel().astype(float), minlength=n_comp)
    a, b = comp[c.src[quick]], comp[c.dst[quick]]
    between = a != b
    succ: dict[int, set[int]] = {}
    for u, v in zip(a[between].tolist(), b[between].tolist()):
        succ.setdefault(u, set()).add(v)
    longest = size.copy()
    for u in _topological(n_comp, succ)[::-1]:  # successors first
        for v in succ.get(u, ()):
            longest[u] = max(longest[u], size[u] + longest[v])
    per_cell = longest[comp]
    return per_cell[p.grid.explorable.ravel()], per_cell[[r.start_cell for r in p.robots]]


def _topological(n: int, succ: dict[int, set[int]]) -> list[int]:
    indeg = np.zeros(n, dtype=np.int64)
    for vs in succ.values():
        for v in vs:
            indeg[v] += 1
    order, stack = [], [int(u) for u in np.flatnonzero(indeg == 0)]
    while stack:
        u = stack.pop()
        order.append(u)
        for v in succ.get(u, ()):
            indeg[v] -= 1
            if indeg[v] == 0:
                stack.append(v)
    return order


def plain_bound(p: Problem) -> int | None:
    """The bound without its time potentials (``bounds.TIME_POTENTIALS`` emptied for the call)."""
    import sarplan.solvers.bounds as bounds

    saved, cache = bounds.TIME_POTENTIALS, dict(bounds._CACHE)
    bounds.TIME_POTENTIALS, bounds._CACHE = (), {}
    try:
        return lower_bound(p).lower_bound_epochs
    finally:
        bounds.TIME_POTENTIALS, bounds._CACHE = saved, cache


def without_path_cover(p: Problem, potentials: bool = True) -> int | None:
    """The bound without its path-cover term (``solvers/path_cover_bound.py``), and without the time
    potentials too when not ``potentials`` (the bound as it was before both)."""
    import sarplan.solvers.path_cover_bound as pcb

    saved = pcb.path_cover_capacity
    pcb.path_cover_capacity = lambda *a, **kw: None
    try:
        return lower_bound(p).lower_bound_epochs if potentials else plain_bound(p)
    finally:
        pcb.path_cover_capacity = saved


def path_cover_structure(p: Problem) -> dict[str, float]:
    """How the path-cover bound's flow explores its cells at its best lambda (the cells any robot can
    reach by the horizon): the cells, their mean priced entry (quickest moves), and how many are on
    chains from a robot's start, on chains after a jump of two or more moves (through the hub), and
    on closed cycles of moves (a relaxation: no robot's walk is a cycle), with the cycles' count and
    median size. Many small cycles far apart mean the bound ignores the moves that join them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    import sarplan.solvers.bounds as bounds
    import sarplan.solvers.path_cover_bound as pcb

    n = p.grid.n_cells
    cells = p.grid.explorable & ~p.explored_at_start & (bounds._first_arrival(p) <= p.horizon_epochs)
    arcs = pcb._union_arcs(p, n)
    net = pcb._Network(p, (arcs, pcb.arc_prices(arcs, p.grid.n_cells)), cells)
    need = int(min(p.required_cells - int(p.explored_at_start.sum()), net.m))
    lam = max(pcb._duals(net, need), key=lambda lg: lg[1] + lg[0] * need)[0]
    _, count, flow = net.solve(lam, flows=True)
    m, used = net.m, flow > 0
    t, h, cost = net.tails[used], net.heads[used], net.costs[used]
    q = net.scale * int(arcs[2].min())
    into = h < m
    direct = (t >= m) & (t < 2 * m) & into  # cell -> cell
    u, v = t[direct] - m, h[direct]
    on = np.zeros(m, dtype=bool)
    on[h[into]] = True
    _, comp = connected_components(coo_matrix((np.ones(u.size), (u, v)), shape=(m, m)), directed=False)
    nodes = np.bincount(comp[on], minlength=comp.max() + 1)
    edges = np.bincount(comp[u], minlength=comp.max() + 1)
    heads = np.zeros(comp.max() + 1, dtype=int)  # chains by how their first cell is entered
    heads[comp[h[(t == net.hub) & into]]] = 1  # a jump
    heads[comp[h[(t > net.root) & into]]] = 2  # a robot's start
    cyc = (nodes > 0) & (edges == nodes)
    return {"lambda_q": lam / q, "cells": count, "price_q": float(cost[into].sum()) / max(count, 1) / q,
            "from starts": int(nodes[~cyc & (heads == 2)].sum()), "after jumps": int(nodes[~cyc & (heads == 1)].sum()),
            "jumps": int(((t == net.hub) & into).sum()), "on cycles": int(nodes[cyc].sum()), "cycles": int(cyc.sum()),
            "median cycle": float(np.median(nodes[cyc])) if cyc.any() else 0.0}


def print_terrain_diagnostics(p: Problem, lb: int) -> None:
    """The bound with and without its path cover and time potentials, how the path cover's flow
    explores its cells, and how long runs of quick moves can be."""
    plain, no_cover = without_path_cover(p, potentials=False), without_path_cover(p)
    show = lambda x: p.span(x) if x is not None else "-"  # noqa: E731
    print(f"bound {p.span(lb)}; without the path cover {show(no_cover)}; without the path cover and the "
          f"time potentials {show(plain)}")
    s = path_cover_structure(p)
    print(f"path cover at lambda = {s['lambda_q']:.3f} x the quickest move: {s['cells']} cells entered at "
          f"{s['price_q']:.3f} x the quickest move on average; {s['from starts']} on chains from robot starts, "
          f"{s['after jumps']} on chains after {s['jumps']} jumps of two or more moves, {s['on cycles']} on "
          f"{s['cycles']} cycles (median {s['median cycle']:.0f} cells)")
    print(f"| run of quick moves (cells) | cells: median | 90 % | max | robot starts: median | max |\n"
          f"|---|---:|---:|---:|---:|---:|")
    for f in QUICK_FACTORS:
        cells, starts = quick_runs(p, f)
        print(f"| moves <= {f:g} x the quickest | {np.median(cells):.0f} | {np.quantile(cells, 0.9):.0f} | "
              f"{cells.max():.0f} | {np.median(starts):.0f} | {starts.max():.0f} |")
    print(f"cells to explore per robot: {p.required_cells / len(p.robots):.0f}")


def run_terrain_bound(n: int, k: int) -> None:
    """The terrain instance's bound alone: its terms, the path cover's structure, and the path cover's
    share of the bound's time within the run."""
    p = terrain_instance(n, k)
    t0 = time.perf_counter()
    lb = lower_bound(p).lower_bound_epochs
    t_all = time.perf_counter() - t0
    t0 = time.perf_counter()
    without_path_cover(p)
    t_rest = time.perf_counter() - t0
    print(f"terrain {n}x{n} k={k}: {p.required_cells:,} cells to explore; the bound took {t_all:.2f} s, "
          f"{t_rest:.2f} s of it without the path cover (its share {100 * (1 - t_rest / t_all):.0f} %)")
    print_terrain_diagnostics(p, lb)


def run_terrain(n: int, k: int, time_limit: float) -> None:
    """The large terrain instance: sarplan only (DARP knows neither batteries nor terrain).

    Prints the time of each stage (within one run: compare stages, not machines) and the gap
    to the bound split by where the plan's time goes (``gap_parts``)."""
    t0 = time.perf_counter()
    p = terrain_instance(n, k)
    t_build = time.perf_counter() - t0
    with StageTimer() as stages:
        t0 = time.perf_counter()
        out = large.solve_large(p, SolverOptions(time_limit_s=time_limit))
        dt = time.perf_counter() - t0
    lb = out.lower_bound_epochs
    print(f"terrain {n}x{n} k={k}: {p.grid.n_cells:,} cells, {p.required_cells:,} to explore, planning step "
          f"{p.epoch_s:.3g} s, horizon {p.span(p.horizon_epochs)}")
    print(f"| stage | calls | s |\n|---|---:|---:|\n| build the problem | 1 | {t_build:.2f} |")
    for label, _ in STAGES:
        print(f"| {label} | {stages.calls[label]} | {stages.seconds[label]:.2f} |")
    t0 = time.perf_counter()
    rep = validate_plan(p, out.plan) if out.plan is not None else None
    t_val = time.perf_counter() - t0
    print(f"| solve_large (all) | 1 | {dt:.2f} |\n| validate | {int(rep is not None)} | {t_val:.2f} |")
    if out.plan is None:
        print(f"no plan ({out.reason}); bound {p.span(lb) if lb is not None else '-'}")
        return
    assert rep.ok, rep.errors[:3]
    m = out.plan.mission_epochs
    print(f"mission {p.span(m)}, bound {p.span(lb)}, gap {100 * (m / lb - 1):.1f} %, valid; total "
          f"{t_build + dt:.1f} s")
    print("| where the gap goes (share of the bound) | % |\n|---|---:|")
    for key, v in gap_parts(p, out.plan, lb).items():
        print(f"| {key} | {100 * v:.1f} |")
    print_terrain_diagnostics(p, lb)


def previous(problem: Problem, options: SolverOptions):
    """``solve_large`` as it was before the DARP-method candidate (and its early stop)."""
    configs, patience = large._configs, (large.CLOSE_PATIENCE, large.CLOSE_PATIENCE_ALL)
    large._configs = lambda: [c for c in configs() if c[0] != "darp"]
    large.CLOSE_PATIENCE = large.CLOSE_PATIENCE_ALL = 10 ** 9
    try:
        return large.solve_large(problem, options)
    finally:
        large._configs, (large.CLOSE_PATIENCE, large.CLOSE_PATIENCE_ALL) = configs, patience


def published(n: int, starts, blocked) -> int | None:
    """The published DARP's makespan, if an adapter module ``darp_published`` is importable."""
    try:
        import darp_published  # type: ignore[import-not-found]
    except ImportError:
        return None
    return int(darp_published.makespan(n, n, starts, blocked))


def run(n: int, k: int, starts: str, obst: bool, time_limit: float, only_sarplan: bool = False) -> list:
    p, st, blocked = instance(n, k, starts, obst)
    lb = lower_bound(p).lower_bound_epochs
    row = [f"{n}x{n} k={k} {starts}{' obst' if obst else ''}", lb]
    opts = SolverOptions(time_limit_s=time_limit)
    for name in ("sarplan", "previous", "darp+stc"):
        if only_sarplan and name != "sarplan":
            row.append((None, 0.0))
            continue
        t0 = time.perf_counter()
        if name == "darp+stc":
            plan = battery_cut(p, darp_stc(p))
        else:
            plan = (large.solve_large(p, opts) if name == "sarplan" else previous(p, opts)).plan
        dt = time.perf_counter() - t0
        if plan is not None:
            rep = validate_plan(p, plan)
            assert rep.ok, (row[0], name, rep.errors[:3])
        row.append((plan.mission_epochs if plan is not None else None, dt))
    t0 = time.perf_counter()
    row.append((published(n, st, blocked), time.perf_counter() - t0))
    return row


def _cell(lb: int, m_dt) -> str:
    m, dt = m_dt
    if m is None:
        return f"{'n/a':>6} {'':>6} {'':>6}"
    return f"{m:6d} {100 * (m / lb - 1):5.1f}% {dt:6.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 10])
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--terrain", type=int, nargs=2, metavar=("N", "K"),
                    help="only the terrain instance: N x N cells of the Eixample, K robots, batteries on")
    ap.add_argument("--bound-only", action="store_true", help="with --terrain: the bound and its terms, no plan")
    ap.add_argument("--only", choices=("sarplan", "all"), default="all", help="sarplan alone, or every method")
    ap.add_argument("--starts", nargs="+", choices=("distinct", "corner"), help="only these start layouts")
    ap.add_argument("--obstacles", choices=("yes", "no"), help="only with (yes) or without (no) obstacles")
    args = ap.parse_args(argv)
    if args.terrain and args.bound_only:
        run_terrain_bound(*args.terrain)
        return 0
    if args.terrain:
        run_terrain(args.terrain[0], args.terrain[1], args.time_limit)
        return 0
    methods = ("sarplan", "previous", "darp+stc", "DARP (published)")
    print(f"{'instance':28} {'bound':>6} " + " ".join(f"{m[:20]:>20}" for m in methods))
    print(f"{'':28} {'':>6} " + " ".join(f"{'moves   gap  time s':>20}" for _ in methods))
    for n in args.sizes:
        for k in args.robots:
            for starts in ("distinct", "corner"):
                for obst in (False, True):
                    if args.starts and starts not in args.starts:
                        continue
                    if args.obstacles is not None and obst != (args.obstacles == "yes"):
                        continue
                    row = run(n, k, starts, obst, args.time_limit, args.only == "sarplan")
                    lb = row[1]
                    print(f"{row[0]:28} {lb:6d} " + " ".join(f"{_cell(lb, c):>20}" for c in row[2:]))
                    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
