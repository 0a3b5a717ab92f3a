"""Robots sharing a start: the fine-grid opening and the regions grown from where it ends."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.large import solve_large
from sarplan.solvers.large.darp import darp_regions, open_shared
from sarplan.solvers.large.partition import robot_fields, target_cells
from sarplan.validate import validate_plan

FOUR = [[0, 1, 0], [1, 1, 1], [0, 1, 0]]


def _problem(n, k, start):
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(start)},
              "overrides": {"max_speed_mps": 1.0, "battery_J": 1e9}} for _ in range(k)]
    m = parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": 100, "timing": "epochs", "trt_epochs": 5000,
        "tfs": k, "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": "physical", "start_explored": True}})
    g, _ = build_grid(m)
    return build_problem(m, k, g, horizon_epochs=n * n // k * 3 + 60)


def _opened(p):
    f = robot_fields(p)
    target = target_cells(p, f, 0.0)
    regions = darp_regions(p, f.epochs_from, target, np.ones(len(p.robots)))
    return f, target, open_shared(p, f.epochs_from, regions.owner)


@pytest.mark.parametrize("n, k, start, last", [(20, 10, (0, 0), 9), (21, 10, (10, 10), 3), (20, 4, (0, 0), 3)])
def test_opening_explores_every_cell_the_reach_term_allows(n, k, start, last):
    """Front by front, one quickest move each: while the front has fewer cells than robots every one of
    its cells is explored (the most the bound's reach term allows), and the robots end on distinct cells
    of the first front that has room for them all."""
    p = _problem(n, k, start)
    f, _, (launches, _) = _opened(p)
    field = f.epochs_from[0]
    assert all(len(ln.prefix) == last for ln in launches)
    for t in range(1, last + 1):
        at = {ln.prefix[t - 1] for ln in launches}
        front = int((field == t).sum())
        assert all(field[c] == t for c in at)
        assert len(at) == min(k, front), (t, len(at), front)
    assert len({ln.start for ln in launches}) == k


def test_regions_from_the_launch_cells_are_one_piece_each_and_share_the_time_left():
    """After the opening, the cells walked on the way out are in nobody's region, every other cell to
    explore is in one, every region is one 4-connected piece, and each robot's cells plus its opening's
    moves are within 5 (or 5 %) of the others' (equal robots finish together)."""
    p = _problem(20, 10, (0, 0))
    _, target, (launches, owner) = _opened(p)
    walked = np.zeros(owner.size, dtype=bool)
    walked[[c for ln in launches for c in ln.prefix[:-1]]] = True
    assert (owner[walked] == -1).all()
    assert (owner[target & ~walked & ~p.explored_at_start] >= 0).all()
    load = []
    for r, ln in enumerate(launches):
        mine = (owner == r).reshape(20, 20)
        assert ndimage.label(mine, structure=FOUR)[1] == 1
        load.append(int(mine.sum()) + len(ln.prefix))
    assert max(load) - min(load) <= max(5, 0.05 * np.mean(load)), load


def _corner(n, k):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    return instance(n, k, "corner", False)[0]


def test_ten_robots_in_a_corner_within_a_deterministic_work_budget():
    """20 x 20 open cells, 10 robots in the corner, two candidates (work_limit): the opening's regions
    bring the plan to 48 moves (53 with the ring fan-out alone; bound 44)."""
    p = _corner(20, 10)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs == 44
    assert out.plan.mission_epochs <= 48, out.plan.mission_epochs


def test_four_robots_in_a_corner_reach_the_bound():
    """20 x 20 open cells, 4 robots in the corner, two candidates: the plan is within one move of the
    bound (101; 103 with the ring fan-out alone)."""
    p = _corner(20, 4)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs == 101 and out.plan.mission_epochs <= 102, out.plan.mission_epochs


def _corner_with_blocks(n, k, seed=0):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    return instance(n, k, "corner", True, seed)[0]


def test_opening_through_a_front_split_by_blocked_cells():
    """20 x 20 with blocks, 10 robots in the corner, the two cells below the start blocked (one cell one
    move out, the fronts then bent round the column): the front-by-front assignment strands robots on
    the grid's edge and finds no front where they stand apart; the flow through the fronts does, on
    the first front with room for all ten, every cell of the fronts before it explored on the way
    (the reach term's dispersal), every step one quickest move outward."""
    from sarplan.solvers.large import opening as op

    p = _corner_with_blocks(20, 10)
    f, target, _ = _opened(p)
    field = f.epochs_from[0]
    regions = darp_regions(p, f.epochs_from, target, np.ones(10))
    todo = (regions.owner >= 0) & ~p.explored_at_start
    group = list(range(10))
    assert op._stepwise(p, group, field, todo, 30) is None
    paths = op.opening(p, group, field, todo, 30.0)
    assert paths is not None and len(paths) == 10
    last = next(d for d in range(1, 30) if int((field == d).sum()) >= 10)
    assert all(len(path) == last and [field[c] for c in path] == list(range(1, last + 1)) for path in paths)
    assert len({path[-1] for path in paths}) == 10
    walked = {c for path in paths for c in path}
    assert {int(c) for c in np.flatnonzero((field >= 1) & (field < last))} <= walked


def test_blocked_corner_within_a_deterministic_work_budget():
    """20 x 20 with blocks (seed 2), 10 robots in the corner, two candidates (work_limit): the opening's
    flow lets the DARP candidate launch the robots apart; 47 moves (50 when the opening finds no front,
    bound 41)."""
    p = _corner_with_blocks(20, 10, seed=2)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs == 41
    assert out.plan.mission_epochs <= 47, out.plan.mission_epochs
