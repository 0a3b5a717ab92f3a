"""The colour bound of robots sharing a start (solvers/colour_bound.py) against exact optima."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import sarplan.solvers.colour_bound as dispersal
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.types import Status

EXACT = SolverOptions(method="milp", time_limit_s=120)


def _problem(rows, cols, starts, start_explored=True, err=100, blocked=(), moves="physical"):
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)},
              "overrides": {"max_speed_mps": 1.0, "battery_J": 1e9}} for s in starts]
    m = parse_mission({
        "area": {"width_m": 10 * cols, "height_m": 10 * rows}, "err_percent": err, "timing": "epochs",
        "trt_epochs": 10_000, "tfs": len(starts), "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": moves, "start_explored": start_explored}})
    g, _ = build_grid(m)
    if blocked:
        b = np.zeros((g.rows, g.cols), dtype=bool)
        for r, c in blocked:
            b[r, c] = True
        g = replace(g, blocked=b)
    return build_problem(m, len(starts), g, horizon_epochs=rows * cols // len(starts) + 8)


def _without_colour(monkeypatch, p):
    monkeypatch.setattr(dispersal, "colour_capacity", lambda problem, T: None)
    out = lower_bound(p).lower_bound_epochs
    monkeypatch.undo()
    return out


@pytest.mark.parametrize("rows, cols, k, start_explored, optimum", [
    (3, 5, 2, True, 8), (4, 6, 3, True, 9), (4, 6, 3, False, 9), (6, 6, 3, True, 13)])
def test_colour_bound_is_the_exact_optimum_where_the_reach_terms_fall_one_short(
        monkeypatch, rows, cols, k, start_explored, optimum):
    """Robots sharing a corner: the late starters start on the front's colour, which runs short; the
    bound rises by one step to the MILP's proven optimum (the other terms stay one below it)."""
    p = _problem(rows, cols, [(0, 0)] * k, start_explored)
    exact = solve(p, EXACT)
    assert exact.status is Status.OPTIMAL and exact.plan.mission_epochs == optimum
    assert lower_bound(p).lower_bound_epochs == optimum
    assert _without_colour(monkeypatch, p) == optimum - 1


def _random_case(seed):
    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(3, 5)), int(rng.integers(4, 6))
    k = int(rng.integers(2, 4))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    order = rng.permutation(len(cells))
    blocked = [cells[i] for i in order[: int(rng.integers(0, 3))]]
    free = [cells[i] for i in order[len(blocked):]]
    kind = ("shared", "distinct", "pair")[seed % 3]
    if kind == "shared":
        starts = [free[0]] * k
    elif kind == "distinct":
        starts = free[:k]
    else:
        starts = [free[0]] * (k - 1) + [free[1]]
    return _problem(rows, cols, starts, bool(rng.integers(0, 2)), int(rng.choice([70, 85, 100])), blocked)


@pytest.mark.parametrize("seed", range(9))
def test_bound_with_the_colour_term_never_above_the_exact_optimum(seed):
    """Random small grids: blocked cells, shared / distinct / mixed starts, ERR below 100 %, the start
    explored or not: the bound never exceeds the MILP's proven optimum."""
    p = _random_case(seed)
    exact = solve(p, EXACT)
    if exact.status is Status.INFEASIBLE:  # blocked cells may cut the area: the bound must agree
        assert lower_bound(p).lower_bound_epochs is None
        return
    assert exact.status is Status.OPTIMAL, exact.reason
    lb = lower_bound(p).lower_bound_epochs
    assert lb is not None and lb <= exact.plan.mission_epochs, (lb, exact.plan.mission_epochs)


def test_colour_term_applies_only_where_quick_moves_change_colour():
    """Physical moves (a diagonal takes two epochs): the term applies; the paper's one-epoch diagonals
    join cells of one colour in one move, so it does not."""
    assert dispersal.applies(_problem(4, 6, [(0, 0)] * 3))
    paper = _problem(4, 6, [(0, 0)] * 3, moves="paper")
    assert not dispersal.applies(paper)
    assert dispersal.colour_capacity(paper, np.arange(10)) is None


def test_group_capacity_counts_each_colour_of_the_earliest_first_cells():
    """Two robots, first cells at step 1 (colour 1) and step 2 (colour 0 or 1): by step 5 a robot first
    on colour c at step t explores at most ceil(tau / 2) of c and floor(tau / 2) of the other,
    tau = T - t + 1."""
    e = [np.array([2.0]), np.array([1.0, 1.0])]  # colour 0: one cell at 2; colour 1: two cells at 1
    c0, c1, tot = dispersal._group_capacity(e, 2, 1, np.array([5]))
    # m = 0: both first on colour 1 at step 1 (tau 5): colour 1 3 + 3, colour 0 2 + 2
    # m = 1: one on colour 0 at 2 (tau 4: 2 and 2), one on colour 1 at 1 (3 of 1, 2 of 0)
    assert (c0[0], c1[0], tot[0]) == (4, 6, 10)
