"""The bound's time potentials on sloped ground: a potential lambda x elevation charges each
climb where it happens (module docstring of ``solvers.bounds``). Small tilted grids, one robot,
whose optimum an exhaustive search proves: the bound stays at or below it and, where the
robot must climb, above the plain bound; on fleets the bound stays below the plans."""

from __future__ import annotations

import heapq
from dataclasses import replace

import numpy as np
import pytest

import sarplan.solvers.bounds as bounds
import sarplan.solvers.large as large
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import explain_unreachable, lower_bound
from sarplan.validate import validate_plan

from conftest import mission_dict

BIG_J = 1e9  # batteries out of the way: the time terms alone decide


def _tilted(starts, grade: float, epoch_s: float = 4.0, width_m: float = 40, height_m: float = 30,
            horizon: int = 80, timing: str = "epochs", battery_J: float = BIG_J):
    """A grid of 10 m cells on a plane rising ``grade`` per metre along rows + columns, wheeled
    robots (motor-capped uphill) at ``starts`` (row, col), physical moves (so a climb takes
    more epochs than a descent), ERR 75 %."""
    ov = {"max_speed_mps": 1.0, "battery_J": battery_J}
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)}, "overrides": ov} for s in starts]
    d = mission_dict(area={"width_m": width_m, "height_m": height_m, "cell_size_m": 10}, tfs=len(starts),
                     fleet=fleet, epoch_s=epoch_s, trt_s=epoch_s * horizon)
    if timing == "continuous":
        d["timing"] = "continuous"
        d.pop("epoch_s")
        d.pop("conventions")
    else:
        d["conventions"]["moves"] = "physical"
    m = parse_mission(d)
    g, _ = build_grid(m)
    r, c = np.mgrid[0 : g.rows, 0 : g.cols]
    g = replace(g, elevation_m=grade * g.cell_size_m * (r + c).astype(float), elevation_fine_m=None)
    return build_problem(m, len(starts), g, horizon_epochs=None if timing == "continuous" else horizon)


def _exact_one_robot(p) -> int | None:
    """The least mission time of the problem's one robot (time only): Dijkstra over (cell, explored
    cells); a move explores the cell it enters, a one-step wait an unexplored start."""
    robot = p.robots[0]
    c = p.costs[robot.profile]
    out: dict[int, list[tuple[int, int]]] = {}
    for s, d, e in zip(c.src.tolist(), c.dst.tolist(), c.epochs.tolist()):
        if s != d:
            out.setdefault(s, []).append((d, e))
    bit = {cell: i for i, cell in enumerate(np.flatnonzero(p.grid.explorable).tolist())}
    done = 1 << bit[robot.start_cell] if p.start_explored else 0
    best = {(robot.start_cell, done): 0}
    heap = [(0, robot.start_cell, done)]
    while heap:
        t, u, mask = heapq.heappop(heap)
        if best[(u, mask)] < t:
            continue
        if bin(mask).count("1") >= p.required_cells:
            return t
        steps = out.get(u, []) + ([(u, 1)] if not mask >> bit[u] & 1 else [])
        for v, e in steps:
            key = (v, mask | 1 << bit[v])
            if t + e < best.get(key, t + e + 1):
                best[key] = t + e
                heapq.heappush(heap, (t + e, *key))
    return None


def _plain_bound(p, monkeypatch) -> int | None:
    """The bound without time potentials (the plain quickest entries) and without the path cover
    (solvers/path_cover_bound.py, which charges the same climbs)."""
    with monkeypatch.context() as mp:
        mp.setattr(bounds, "TIME_POTENTIALS", ())
        mp.setattr(bounds, "_CACHE", {})
        mp.setattr(bounds.path_cover_bound, "path_cover_capacity", lambda *a, **kw: None)
        return lower_bound(p).lower_bound_epochs


@pytest.mark.parametrize("epoch_s", [3.0, 4.0])
@pytest.mark.parametrize("grade", [0.05, 0.1, 0.2])
@pytest.mark.parametrize("start", [(0, 0), (1, 1), (2, 3)])
def test_time_potentials_stay_at_or_below_the_proven_optimum(monkeypatch, epoch_s, grade, start):
    p = _tilted([start], grade, epoch_s)
    exact = _exact_one_robot(p)
    lb = lower_bound(p).lower_bound_epochs
    plain = _plain_bound(p, monkeypatch)
    assert exact is not None and plain is not None
    assert plain <= lb <= exact
    if start == (0, 0):  # from the lowest cell every explored cell is a climb: the potential charges it
        assert lb > plain


def test_time_potentials_close_most_of_the_gap_on_the_slope(monkeypatch):
    gaps = []
    for grade in (0.05, 0.1, 0.2):
        for start in ((0, 0), (1, 1), (2, 3)):
            p = _tilted([start], grade)
            exact = _exact_one_robot(p)
            gaps.append((exact - _plain_bound(p, monkeypatch), exact - lower_bound(p).lower_bound_epochs))
    plain_gap, gap = np.sum(gaps, axis=0)
    assert gap <= plain_gap / 3, gaps  # measured: 50 epochs below the optima without the potentials, 11 with them


@pytest.mark.parametrize("timing", ["epochs", "continuous"])
def test_bound_stays_below_fleet_plans_on_the_slope(timing):
    p = _tilted([(0, 0), (0, 4), (3, 0)], 0.1, width_m=60, height_m=50, horizon=120, timing=timing)
    out = large.solve_large(p, SolverOptions(time_limit_s=120, work_limit=8))
    assert out.plan is not None, out.reason
    assert validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs <= out.plan.mission_epochs
    if timing == "epochs":
        best = solve(p, SolverOptions(time_limit_s=60, work_limit=4))
        assert best.plan is not None and out.lower_bound_epochs <= best.plan.mission_epochs


def test_sloped_plan_repeats_under_a_work_budget():
    p = _tilted([(0, 0), (4, 5)], 0.1, width_m=60, height_m=50, timing="continuous")
    legs = []
    for _ in range(2):
        out = large.solve_large(p, SolverOptions(time_limit_s=300, work_limit=6))
        assert out.plan is not None and validate_plan(p, out.plan).ok
        legs.append([[(g.start_epoch, g.src, g.dst, g.epochs, g.explores) for g in r.legs] for r in out.plan.routes])
    assert legs[0] == legs[1]


@pytest.mark.parametrize("battery_J, horizon", [(BIG_J, 12), (1_500.0, 80)])
def test_out_of_reach_reason_is_the_one_from_scratch(battery_J, horizon):
    p = _tilted([(0, 0)], 0.1, horizon=horizon, battery_J=battery_J)
    got = lower_bound(p)
    assert got.lower_bound_epochs is None
    assert got.reason == explain_unreachable(p, horizon)
    assert np.array_equal(got.ub_coverage, bounds.coverage_upper_bound(p, horizon))
    assert ("battery" in got.reason) == (battery_J < BIG_J), got.reason
