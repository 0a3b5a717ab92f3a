"""Large-area benchmark: sarplan's large-area planner against two classic baselines.

    .venv/bin/python benchmarks/large_area.py            # all instances
    .venv/bin/python benchmarks/large_area.py --quick    # skip the 100 x 100 instance

Baselines (implemented here from their papers, energy-blind as published):

* **DARP+STC** (Kapoutsis et al., "DARP: Divide Areas Algorithm for Optimal Multi-Robot
  Coverage Path Planning", 2017; Gabriely & Rimon, "Spanning-tree based coverage", 2001):
  the area is coarsened to 2 x 2 mega-cells, DARP divides them into k equal regions by
  multiplicative-weight Voronoi assignment (robots sharing a start are seeded at the k
  nearest distinct mega-cells), each region gets a spanning tree (BFS from the robot's
  seed) and the robot circumnavigates it, covering every fine cell of its region.
* **Boustrophedon strips**: the area's columns are split into k strips of equal width and
  each robot sweeps its strip column by column (up one column, down the next), after
  driving to the strip's nearest corner.

Both are fed to the same ``assemble_plan`` (first arrival explores, mission time = first
epoch ERR is met) and the validator. They know nothing of batteries, so each robot's route
is cut where its battery would fall below the reserve by the mission's end (iterated to a
fixed point): that is the best a battery-blind plan can be made to do. "-" = no valid plan.

Columns: mission time (epochs), lower bound (epochs, ``bounds.lower_bound``), gap =
(mission - bound) / mission, total fleet energy (kJ), plan time (s).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.large import solve_large
from sarplan.solvers.large.graph import epochs_field
from sarplan.solvers.timeline import assemble_plan, battery_ok, plan_energy
from sarplan.types import Problem, SolveInfo, Status
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- instances


def flat_problem(n: int, k: int, battery_J: float | None = None, horizon: int | None = None,
                 charges: list[float] | None = None) -> Problem:
    ov = {"max_speed_mps": 1.0}
    if battery_J is not None:
        ov["battery_J"] = battery_J
    m = parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": 75, "timing": "epochs", "trt_epochs": 10_000, "tfs": k,
        "fleet": [{"profile": "wheeled", "overrides": ov}], "battery": {"reserve_percent": 0},
    })
    g, _ = build_grid(m)
    need = math.ceil(0.75 * n * n)
    horizon = horizon or int(need / k * 2.2) + 80
    p = build_problem(m, k, g, horizon_epochs=horizon)
    if charges is not None:
        p = replace(p, robots=tuple(replace(r, battery_J=r.battery_J * c) for r, c in zip(p.robots, charges)))
    return p


def tight_battery(n: int, k: int) -> float:
    """A battery 3 % above what a perfect plan at the ample-battery bound would spend.

    Perfect: every epoch explores a new cell after one flat move, the ``required`` cheapest
    cells to sense, and the mission ends at the bound.
    """
    p = flat_problem(n, k, battery_J=1e9)
    lb = lower_bound(p).lower_bound_epochs
    c = next(iter(p.costs.values()))
    moving = c.src != c.dst
    explore = np.sort(c.explore_J[p.grid.explorable])[: p.required_cells].sum()
    per = math.ceil(p.required_cells / k)
    return 1.03 * (lb * c.base_epoch_J + per * float(c.energy_J[moving].min()) + explore / k)


def terrain_problem(k: int) -> Problem:
    """500 m x 500 m of Barcelona's Eixample: real DEM (surface model) and OSM buildings blocked."""
    m_spec = {
        "area": {"width_m": 500, "height_m": 500, "centre": {"lat": 41.3838, "lon": 2.1547}},
        "terrain": {"dem": "data/barcelona_dem_1arcsec.tif", "osm": "data/barcelona_eixample_2012.osm"},
        "err_percent": 75, "timing": "epochs", "trt_epochs": 10_000, "tfs": k,
        "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
        "battery": {"reserve_percent": 0},
    }
    m = parse_mission(m_spec, base_dir=ROOT)
    g, _ = build_grid(m)
    from scipy import ndimage

    lab, _ = ndimage.label(~g.blocked)
    big = np.argmax(np.bincount(lab.ravel())[1:]) + 1
    rr, cc = np.nonzero(lab == big)
    j = int(np.argmin(rr + cc))  # the free cell of the largest street network nearest the SW corner
    m = parse_mission({**m_spec, "start": {"cell": [int(rr[j]), int(cc[j])]}}, base_dir=ROOT)
    return build_problem(m, k, g, horizon_epochs=600)


# ----------------------------------------------------------------------------- baselines


def _bfs_path(problem: Problem, profile: str, a: int, b: int) -> list[tuple[int, int, int]]:
    """Quickest legs from a to b (time), as raw legs."""
    if a == b:
        return []
    c = problem.costs[profile]
    moving = c.src != c.dst
    n = problem.grid.n_cells
    dist = epochs_field(c, n, [b], reverse=True)  # epochs to b
    if not np.isfinite(dist[a]):
        return []
    out: dict[int, list[tuple[int, int]]] = {}
    for s, d, e in zip(c.src[moving].tolist(), c.dst[moving].tolist(), c.epochs[moving].tolist()):
        out.setdefault(s, []).append((d, e))
    legs, here = [], a
    while here != b:
        d, e = min(out[here], key=lambda de: (de[1] + dist[de[0]], de[1]))
        legs.append((here, d, e))
        here = d
    return legs


def _walk_sequence(problem: Problem, profile: str, start: int, seq: list[int]) -> list[tuple[int, int, int]]:
    """Visit ``seq`` in order (adjacent cells by one arc, others by the quickest path)."""
    c = problem.costs[profile]
    arcs = c.index
    legs, here = [], start
    for cell in seq:
        if cell == here:
            continue
        a = arcs.get((here, cell))
        if a is not None:
            legs.append((here, cell, int(c.epochs[a])))
        else:
            legs.extend(_bfs_path(problem, profile, here, cell))
        here = cell
    return legs


def darp_stc(problem: Problem) -> list[list[tuple[int, int, int]]]:
    """DARP equal partition on 2 x 2 mega-cells, spanning-tree coverage per robot."""
    grid = problem.grid
    R, C = (grid.rows + 1) // 2, (grid.cols + 1) // 2
    free = ~grid.blocked
    mega_ok = np.zeros((R, C), dtype=bool)
    for i in range(R):
        for j in range(C):
            mega_ok[i, j] = free[2 * i: 2 * i + 2, 2 * j: 2 * j + 2].any()
    k = len(problem.robots)
    # seeds: each robot's mega-cell, distinct ones for robots sharing a start (nearest first)
    cells = [(i, j) for i in range(R) for j in range(C) if mega_ok[i, j]]
    seeds = []
    taken = set()
    for r in problem.robots:
        rr, cc = grid.row_col(r.start_cell)
        home = (rr // 2, cc // 2)
        order = sorted(cells, key=lambda m: abs(m[0] - home[0]) + abs(m[1] - home[1]))
        s = next(m for m in order if m not in taken)
        taken.add(s)
        seeds.append(s)
    # distances on the mega grid (BFS, 4-neighbour)
    def bfs(src):
        d = np.full((R, C), np.inf)
        d[src] = 0
        q = deque([src])
        while q:
            i, j = q.popleft()
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < R and 0 <= b < C and mega_ok[a, b] and d[a, b] == np.inf:
                    d[a, b] = d[i, j] + 1
                    q.append((a, b))
        return d
    E = np.stack([bfs(s) for s in seeds])  # (k, R, C)
    E = np.where(np.isfinite(E), E, 1e9)
    m = np.ones(k)
    n_ok = int(mega_ok.sum())
    target = n_ok / k
    for _ in range(2000):  # DARP's multiplicative correction towards equal shares
        assign = np.argmin(E * m[:, None, None], axis=0)
        assign[~mega_ok] = -1
        for i, s in enumerate(seeds):
            assign[s] = i
        counts = np.array([(assign == i).sum() for i in range(k)])
        if np.abs(counts - target).max() <= 1:
            break
        m *= (np.maximum(counts, 1) / target) ** 0.05
    else:
        # DARP does not converge when seeds are adjacent (robots sharing a start): equal
        # connected shares instead, by cutting a boustrophedon order of the mega-cells
        snake = [(i if j % 2 == 0 else R - 1 - i, j) for j in range(C) for i in range(R)]
        snake = [m_ for m_ in snake if mega_ok[m_]]
        assign = np.full((R, C), -1)
        for i, chunk in enumerate(np.array_split(np.arange(len(snake)), k)):
            for q_ in chunk:
                assign[snake[q_]] = i
            seeds[i] = snake[int(chunk[0])]
    # DARP keeps regions connected: cells cut off from their seed join a neighbouring region
    for _ in range(R * C):
        reached = np.zeros((R, C), dtype=bool)
        for i, s in enumerate(seeds):
            q = deque([s])
            reached[s] = True
            while q:
                u = q.popleft()
                for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    v = (u[0] + di, u[1] + dj)
                    if 0 <= v[0] < R and 0 <= v[1] < C and assign[v] == i and not reached[v]:
                        reached[v] = True
                        q.append(v)
        loose = np.argwhere(mega_ok & ~reached)
        if loose.size == 0:
            break
        counts = np.array([(assign == i).sum() for i in range(k)])
        for a, b in loose:
            nb = [assign[a + di, b + dj] for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                  if 0 <= a + di < R and 0 <= b + dj < C and reached[a + di, b + dj]]
            if nb:
                assign[a, b] = min(nb, key=lambda i: counts[i])
    raw = []
    for i, r in enumerate(problem.robots):
        region = assign == i
        # spanning tree (BFS) over the region's mega-cells from the seed
        parent = {seeds[i]: None}
        q = deque([seeds[i]])
        children: dict[tuple, list] = {}
        while q:
            u = q.popleft()
            for di, dj in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                v = (u[0] + di, u[1] + dj)
                if 0 <= v[0] < R and 0 <= v[1] < C and region[v] and v not in parent:
                    parent[v] = u
                    children.setdefault(u, []).append(v)
                    q.append(v)
        seq = _stc_circuit(seeds[i], children)
        seq = [grid.cell_of(a, b) for a, b in seq if a < grid.rows and b < grid.cols and free[a, b]]
        raw.append(_walk_sequence(problem, r.profile, r.start_cell, seq))
    return raw


def _stc_circuit(root, children) -> list[tuple[int, int]]:
    """Fine cells of the circumnavigation of a spanning tree of mega-cells (counter-clockwise)."""
    # Each mega-cell (i, j) has sub-cells SW, SE, NE, NW; walking around the tree keeping it on
    # the left visits every sub-cell once. Recursive: enter a mega-cell, visit children in
    # counter-clockwise order from the entry side, emitting the sub-cells passed.
    sub = {  # sub-cell offsets (row, col) in counter-clockwise order starting SW
        0: (0, 0), 1: (0, 1), 2: (1, 1), 3: (1, 0),
    }
    # direction of a child: E -> between sub 1 and 2, N -> between 2 and 3, W -> between 3 and 0, S -> 0 and 1
    side_after = {(0, 1): 1, (1, 0): 2, (0, -1): 3, (-1, 0): 0}
    out: list[tuple[int, int]] = []
    sys.setrecursionlimit(100_000)

    def visit(u, entry_sub):
        kids = {(v[0] - u[0], v[1] - u[1]): v for v in children.get(u, [])}
        s = entry_sub
        for _ in range(4):
            out.append((2 * u[0] + sub[s][0], 2 * u[1] + sub[s][1]))
            for d, after in side_after.items():
                if after == s and d in kids:
                    v = kids[d]
                    # enter the child at the sub-cell adjacent to sub-cell s
                    entry = {(0, 1): 0, (1, 0): 1, (0, -1): 2, (-1, 0): 3}[d]
                    visit(v, entry)
            s = (s + 1) % 4

    visit(root, 0)
    return out


def strips(problem: Problem) -> list[list[tuple[int, int, int]]]:
    """Columns split into k equal strips, each swept boustrophedon by one robot."""
    grid = problem.grid
    k = len(problem.robots)
    bounds = np.linspace(0, grid.cols, k + 1).round().astype(int)
    raw = []
    for i, r in enumerate(problem.robots):
        cols = range(bounds[i], bounds[i + 1])
        sr, sc = grid.row_col(r.start_cell)
        cols = list(cols) if abs(sc - bounds[i]) <= abs(sc - bounds[i + 1] + 1) else list(cols)[::-1]
        up = sr <= grid.rows // 2
        seq = []
        for col in cols:
            rows = range(grid.rows) if up else range(grid.rows - 1, -1, -1)
            seq.extend(grid.cell_of(row, col) for row in rows if not grid.blocked[row, col])
            up = not up
        raw.append(_walk_sequence(problem, r.profile, r.start_cell, seq))
    return raw


def battery_cut(problem: Problem, raw, rounds: int = 8):
    """Cut each route where its battery would fall below the reserve by the mission's end."""
    info = SolveInfo(Status.FEASIBLE, "baseline", None, 0.0)
    plan = assemble_plan(problem, raw, info)
    for _ in range(rounds):
        if plan.meets_err and battery_ok(problem, plan):
            return plan
        M = plan.mission_epochs
        cut = []
        for robot, legs, route in zip(problem.robots, raw, plan.routes):
            c = problem.costs[robot.profile]
            keep, t, spent = [], 0, 0.0
            explores = {(l.start_epoch, l.src, l.dst): l.explores for l in route.legs}
            for (s, d, e) in legs:
                a = c.index[(s, d)]
                ex = explores.get((t, s, d), True)
                cost = c.energy_J[a] + (c.explore_J[d] if ex else 0.0)
                if robot.battery_J - spent - cost - M * c.base_epoch_J < robot.reserve_J:
                    break
                keep.append((s, d, e))
                spent += cost
                t += e
            cut.append(keep)
        raw = cut
        plan = assemble_plan(problem, raw, info)
    return plan if plan.meets_err and battery_ok(problem, plan) else None


# ----------------------------------------------------------------------------- table


def run(name: str, problem: Problem, time_limit: float) -> list[tuple]:
    rows = []
    lb = lower_bound(problem).lower_bound_epochs
    for method in ("sarplan", "darp+stc", "strips"):
        t0 = time.perf_counter()
        if method == "sarplan":
            out = solve_large(problem, SolverOptions(time_limit_s=time_limit))
            plan = out.plan
        else:
            plan = battery_cut(problem, darp_stc(problem) if method == "darp+stc" else strips(problem))
        dt = time.perf_counter() - t0
        if plan is not None:
            rep = validate_plan(problem, plan)
            assert rep.ok, (name, method, rep.errors[:3])
        rows.append((name, method, plan, lb, dt))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 100 x 100 instance")
    ap.add_argument("--time-limit", type=float, default=30.0)
    args = ap.parse_args(argv)
    inst = []
    for k in (2, 5, 10):
        inst.append((f"flat 50x50 k={k}", flat_problem(50, k, battery_J=1e9)))
    for k in (2, 5, 10):
        inst.append((f"flat 50x50 k={k} tight battery", flat_problem(50, k, battery_J=tight_battery(50, k))))
    inst.append(("flat 50x50 k=10 115 kJ, half at 50 %", flat_problem(50, 10, battery_J=115e3, charges=[1.0] * 5 + [0.5] * 5)))
    inst.append(("Eixample 500 m k=10 (DEM+OSM)", terrain_problem(10)))
    if not args.quick:
        inst.append(("flat 100x100 k=10", flat_problem(100, 10, battery_J=1e9)))
    print(f"{'instance':38} {'method':9} {'mission':>7} {'bound':>6} {'gap':>6} {'energy kJ':>9} {'time s':>7}")
    for name, p in inst:
        for (_, method, plan, lb, dt) in run(name, p, args.time_limit):
            if plan is None:
                print(f"{name:38} {method:9} {'-':>7} {lb!s:>6} {'-':>6} {'-':>9} {dt:7.2f}")
            else:
                gap = (plan.mission_epochs - lb) / plan.mission_epochs if lb is not None else float("nan")
                print(f"{name:38} {method:9} {plan.mission_epochs:7d} {lb!s:>6} {100 * gap:5.1f}% "
                      f"{plan_energy(plan) / 1e3:9.1f} {dt:7.2f}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
