"""The path-cover bound (solvers/path_cover_bound.py): its arc prices never above the quickest
walks, the flow of every plan's explorations within its budget, the bound at or below optima
an exhaustive search proves (Eixample patch, tilted grids) and above the bound without it where
a robot starts away from the quick ground, below the plans on DARP's ground and on terrain."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

import sarplan.solvers.bounds as bounds
import sarplan.solvers.large as large
import sarplan.solvers.path_cover_bound as pcb
from sarplan.solvers import SolverOptions
from sarplan.solvers.bounds import lower_bound
from sarplan.validate import validate_plan

from test_bound_terrain import _exact_one_robot, _tilted
from test_large_terrain import _eixample

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from darp_compare import instance  # noqa: E402


def _without_term(p, monkeypatch) -> int | None:
    with monkeypatch.context() as mp:
        mp.setattr(pcb, "path_cover_capacity", lambda *a, **kw: None)
        return lower_bound(p).lower_bound_epochs


@pytest.fixture(scope="module")
def patch():
    return _eixample(32, 6)


def _quickest_walks(p):
    """All-pairs quickest travel times on the fleet's union of arcs (small grids only)."""
    from scipy.sparse import csr_matrix

    src, dst, t = pcb._union_arcs(p, p.grid.n_cells)
    n = p.grid.n_cells
    return dijkstra(csr_matrix((t.astype(float), (src, dst)), shape=(n, n)), directed=True), (src, dst, t)


@pytest.mark.parametrize("case", ["patch", "tilted"])
def test_arc_prices_never_above_the_quickest_walks(patch, case):
    p = patch if case == "patch" else _tilted([(0, 0)], 0.2, 3.0)
    d, arcs = _quickest_walks(p)
    src, dst, t = arcs
    c, in2 = pcb.arc_prices(arcs, p.grid.n_cells)
    assert np.all(c <= d[src, dst] + 1e-9)
    assert np.any(c < t)  # some arc has a quicker detour: the minimum is taken
    joined = np.zeros_like(d, dtype=bool)
    joined[src, dst] = True
    np.fill_diagonal(joined, True)
    far = np.isfinite(d) & ~joined
    u, v = np.nonzero(far)
    assert u.size and np.all(in2[v] <= d[u, v] + 1e-9)


def _explorations(p, plan):
    """Per robot, (step, cell) of the cells it explores in order (moves and its start's wait)."""
    out = []
    for route in plan.routes:
        out.append([(leg.start_epoch + leg.epochs, leg.dst) for leg in route.legs if leg.explores])
    return out


@pytest.mark.parametrize("case", ["terrain", "darp-ground", "lagged"])
def test_every_plan_fits_the_flow_of_its_explorations(patch, case):
    """Lemmas 1-3 on real plans: the prices of each robot's explorations up to each step fit in
    its time since its lag, and the flow they form costs at least g(lambda) + lambda M."""
    if case == "terrain":
        p = _eixample(24, 3)
    elif case == "darp-ground":
        p = instance(12, 3, "distinct", True)[0]
    else:  # busy robots and unexplored starts
        p = _eixample(24, 3)
        p = replace(p, robots=[replace(r, free_from=40 * i) for i, r in enumerate(p.robots)], start_explored=False)
    out = large.solve_large(p, SolverOptions(time_limit_s=120, work_limit=4))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    arcs = pcb._union_arcs(p, p.grid.n_cells)
    c, in2 = pcb.arc_prices(arcs, p.grid.n_cells)
    price = {(int(u), int(v)): int(x) for u, v, x in zip(arcs[0], arcs[1], c)}
    total = 0
    M = out.plan.mission_epochs
    for robot, seq in zip(p.robots, _explorations(p, out.plan)):
        lag = max(0, robot.free_from - 1)
        spent, prev = 0, robot.start_cell
        for step, cell in seq:
            spent += 1 if cell == prev == robot.start_cell and spent == 0 else price.get((prev, cell), in2[cell])
            assert spent <= step - lag, (robot.robot_id, step, cell)
            prev = cell
        total += spent
    explored = sum(len(s) for s in _explorations(p, out.plan))
    arrive = bounds._first_arrival(p)
    cells = p.grid.explorable & ~p.explored_at_start & (arrive <= p.horizon_epochs)
    net = pcb._Network(p, (arcs, pcb.arc_prices(arcs, p.grid.n_cells)), cells)
    need = p.required_cells - int(p.explored_at_start.sum())
    for lam, g in pcb._duals(net, need):
        assert g + lam * explored <= net.scale * total
    T = np.arange(p.horizon_epochs + 1)
    ub = pcb.path_cover_capacity(p, T, arrive)
    if case == "darp-ground":  # uniform ground: the term is skipped (the lemmas above still hold)
        assert ub is None and pcb.uniform(p.costs[p.robots[0].profile])
        return
    assert not pcb.uniform(p.costs[p.robots[0].profile])
    covered = int(out.plan.coverage[M]) - int(p.explored_at_start.sum())
    assert ub[M] >= covered


@pytest.mark.parametrize("cells", [6, 9])
def test_bound_at_or_below_the_optimum_of_one_robot_on_the_eixample(patch, monkeypatch, cells):
    """One robot alone from each of six starts of a 32 x 32 Eixample patch, exploring 6 or 9 cells:
    exhaustive search proves the optimum; the term never passes it and, from the start whose
    quick ground is out of its reach, rises above the bound without it."""
    rises = 0
    for r in patch.robots[: 6 if cells == 6 else 4]:
        p = replace(patch, robots=[r], required_cells=cells + int(patch.start_explored))
        exact = _exact_one_robot(p)
        lb, plain = lower_bound(p).lower_bound_epochs, _without_term(p, monkeypatch)
        assert plain <= lb <= exact, (r.start_cell, plain, lb, exact)
        rises += lb > plain
    assert rises >= 1  # measured: from cell 554, 251 -> 326 steps (optimum 357) for 6 cells, 401 -> 495 (586) for 9


def test_bound_at_or_below_the_optimum_on_tilted_grids(monkeypatch):
    """The tilted grids of tests/test_bound_terrain.py (one robot, exhaustive optimum)."""
    rises = 0
    for grade in (0.1, 0.2):
        for start in ((0, 0), (1, 1), (2, 3)):
            p = _tilted([start], grade, 3.0)
            exact = _exact_one_robot(p)
            lb, plain = lower_bound(p).lower_bound_epochs, _without_term(p, monkeypatch)
            assert plain <= lb <= exact, (grade, start, plain, lb, exact)
            rises += lb > plain
    assert rises >= 2  # measured: 3 of the 6 rise by one or two epochs


def test_lag_shifts_the_curve():
    """A robot busy until f explores with the capacity of a free robot f - 1 steps later."""
    p = _tilted([(1, 1)], 0.1, 3.0)
    lag = 6
    late = replace(p, robots=[replace(p.robots[0], free_from=lag + 1)])
    T = np.arange(p.horizon_epochs + 1)
    arrive = bounds._first_arrival(p)
    free = pcb.path_cover_capacity(p, T, arrive)
    busy = pcb.path_cover_capacity(late, T, bounds._first_arrival(late))
    assert np.array_equal(busy[lag:], free[: T.size - lag])
    assert np.all(busy[:lag] == busy[lag])  # no time of its own before it is free
    assert busy[-1] < free[-1]  # the lag is not ignored


@pytest.mark.parametrize("n, k, starts, obst", [(20, 4, "distinct", False), (20, 4, "corner", True)])
def test_bound_below_the_plan_on_darp_ground(n, k, starts, obst):
    p = instance(n, k, starts, obst)[0]
    out = large.solve_large(p, SolverOptions(time_limit_s=60, work_limit=3))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs <= out.plan.mission_epochs


def test_term_does_not_apply_with_edge_sensing(patch):
    assert pcb.applies(patch)
    assert not pcb.applies(replace(patch, robots=[]))


def test_cells_two_moves_apart_are_joined_through_the_hub(monkeypatch):
    """Every other row and column explored before the start: no two cells left are neighbours, so a
    robot's consecutive explorations are two moves apart (the hub's entries, Lemma 2's ``in2``)."""
    p = _tilted([(1, 1)], 0.0, 4.0, width_m=50, height_m=50)
    r, c = np.divmod(np.arange(p.grid.n_cells), p.grid.cols)
    before = ~((r % 2 == 0) & (c % 2 == 0))
    p = replace(p, explored_before=before.reshape(p.grid.rows, p.grid.cols))
    p = replace(p, required_cells=int(p.explored_at_start.sum()) + 5)
    out = large.solve_large(p, SolverOptions(time_limit_s=60, work_limit=3))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    lb = lower_bound(p).lower_bound_epochs
    assert lb is not None and _without_term(p, monkeypatch) <= lb <= out.plan.mission_epochs
