"""The Mission Planner end to end: the paper's answers, conventions, battery, infeasibility."""

import time
from dataclasses import replace

import numpy as np
import pytest

from conftest import make_problem, mission_dict
from sarplan.fleet import plan_mission
from sarplan.mission import load_mission, parse_mission
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.types import Status
from sarplan.validate import validate_plan


def _valid(problem, plan):
    rep = validate_plan(problem, plan)
    assert rep.ok, rep.errors
    return rep


@pytest.mark.parametrize("name", ["paper-50m-wheeled.yaml", "paper-50m-quadruped.yaml"])
def test_paper_examples_need_three_robots(examples_dir, name):
    r = plan_mission(load_mission(examples_dir / name))
    assert r.feasible and r.answer.fleet_size == 3
    plan = r.answer.outcome.plan
    assert plan.mission_epochs <= 9 and plan.explored_fraction >= 0.75
    assert r.answer.outcome.status is Status.OPTIMAL and r.answer.outcome.lower_bound_epochs == plan.mission_epochs
    assert [e.outcome.status for e in r.tried[:2]] == [Status.SKIPPED, Status.SKIPPED]
    for e in r.tried:
        if e.outcome.plan:
            _valid(e.problem, e.outcome.plan)


def test_start_cell_convention_decides_the_headline():
    d = mission_dict(conventions={"moves": "paper", "start_explored": True})
    r = plan_mission(parse_mission(d))
    assert r.answer.fleet_size == 2
    assert r.answer.outcome.plan.mission_epochs == 9  # 2 start cells + 2 x 9 = 20 >= 19
    _valid(r.answer.problem, r.answer.outcome.plan)


def test_physical_moves_make_diagonals_two_epochs():
    _, p = make_problem(2, horizon=30, conventions={"moves": "physical"})
    # the table the planner plans with: a 14.1 m diagonal at 1 m/s takes two 10 s epochs
    (c,) = p.costs.values()
    diagonal, straight = c.length_m > 10.5, (c.length_m > 0) & (c.length_m < 10.5)
    assert diagonal.any() and set(c.epochs[diagonal].tolist()) == {2} and set(c.epochs[straight].tolist()) == {1}
    out = solve(p, SolverOptions(time_limit_s=20))
    _valid(p, out.plan)
    legs = [leg for r in out.plan.routes for leg in r.legs]
    assert all(leg.epochs == 2 for leg in legs if abs(leg.dst - leg.src) in (4, 6))
    assert all(leg.epochs == 1 for leg in legs if abs(leg.dst - leg.src) in (0, 1, 5))


def test_battery_that_binds_changes_the_answer():
    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1500}}]
    r = plan_mission(parse_mission(mission_dict(fleet=fleet)))
    free = plan_mission(parse_mission(mission_dict()))
    assert free.answer.fleet_size == 3
    assert r.feasible and r.answer.fleet_size > 3
    plan = r.answer.outcome.plan
    _valid(r.answer.problem, plan)
    assert min(route.battery_J.min() for route in plan.routes) >= 0
    # the bound alone shows three robots cannot do it with these batteries
    assert r.tried[2].outcome.status is Status.SKIPPED and "battery" in r.tried[2].outcome.reason


def test_infeasible_mission_says_why_and_gives_best_effort():
    r = plan_mission(parse_mission(mission_dict(tfs=2)))
    assert not r.feasible and r.reason.startswith("time")
    be = r.best_effort.outcome.plan
    assert be is not None and be.meets_err and be.mission_epochs == 10  # 2 robots: 19 cells in 10 epochs
    _valid(r.best_effort.problem, be)


def test_battery_infeasible_reason():
    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 600}}]
    r = plan_mission(parse_mission(mission_dict(tfs=3, fleet=fleet)))
    assert not r.feasible and "battery" in r.reason
    from sarplan.report import summary

    s = summary(r)
    assert s["grid"]["required_cells"] == 19  # the mission's ERR, not what the best effort reached
    assert "best_effort" not in s  # ERR cannot be met at all: only the most the fleet explores by TRT
    mc = s["max_coverage"]
    assert 0 < mc["explored_cells"] <= mc["bound_cells"] < 19 and mc["explored_fraction_by_trt"] < 0.75


def test_blocked_area_reason():
    _, p = make_problem(1, horizon=50)
    blocked = np.zeros((5, 5), bool)
    blocked[:, 1] = True  # a wall cuts the start column off
    grid = replace(p.grid, blocked=blocked)
    from sarplan.costs import arc_costs
    from sarplan.profiles import load_profile

    prof = load_profile("wheeled").model_copy(update={"max_speed_mps": 1.0})
    costs = {k: arc_costs(grid, prof, 1.0, 10, "paper") for k in p.costs}
    p = replace(p, grid=grid, costs=costs, required_cells=int(np.ceil(0.75 * 20)))
    b = lower_bound(p)
    assert b.lower_bound_epochs is None and b.reason.startswith("blocked area")


def test_milp_finds_the_optimum_when_the_heuristic_fails(monkeypatch):
    _, p = make_problem(2, horizon=20)
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **k: None)
    out = solve(p, SolverOptions(energy_tiebreak=False))
    assert out.status is Status.OPTIMAL and out.plan.mission_epochs == 10 and "milp" in out.method
    _valid(p, out.plan)


def test_cpsat_backend_agrees_with_highs(monkeypatch):
    _, p = make_problem(3, horizon=12, conventions={"moves": "physical"})
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **k: None)
    a = solve(p, SolverOptions(backend="highs", energy_tiebreak=False))
    b = solve(p, SolverOptions(backend="cpsat", energy_tiebreak=False))
    assert a.plan.mission_epochs == b.plan.mission_epochs == 7
    _valid(p, b.plan)


def test_bound_is_below_the_reference_rp_optimum():
    _, p = make_problem(2, horizon=8, area={"width_m": 30, "height_m": 40})
    rp = solve(p, SolverOptions(method="rp", time_limit_s=60))
    assert rp.status is Status.OPTIMAL
    _valid(p, rp.plan)
    assert lower_bound(p).lower_bound_epochs <= rp.plan.mission_epochs
    fast = solve(p, SolverOptions())
    assert fast.plan.mission_epochs == rp.plan.mission_epochs


def _mixed_fleet(return_to_start: bool):
    """Two robot types from two starts; the quadruped's 60 kJ battery makes the way home bind."""
    d = mission_dict(
        tfs=2,
        trt_s=400,
        fleet=[
            {"profile": "quadruped", "count": 1, "speed_mps": 0.7, "overrides": {"battery_J": 60000}},
            {"profile": "wheeled", "count": 1, "speed_mps": 0.4, "start": {"cell": [4, 4]}},
        ],
        area={"width_m": 30, "height_m": 30, "cell_size_m": 5},
        conventions={"moves": "physical"},
        battery={"reserve_percent": 10, "return_to_start": return_to_start},
        solver={"time_limit_s": 10},
    )
    r = plan_mission(parse_mission(d))
    assert r.feasible and r.answer.fleet_size == 2
    return r.answer.problem, r.answer.outcome.plan


def _home_margins_J(p, plan):
    """Per robot: battery at the end less the energy to drive back to its start and the reserve."""
    from sarplan.costs import energy_to_reach

    return [route.battery_J[-1] - energy_to_reach(p.costs[robot.profile], p.grid.n_cells, robot.start_cell)[
        route.legs[-1].dst] - robot.reserve_J for robot, route in zip(p.robots, plan.routes)]


def test_mixed_fleet_and_return_to_start():
    # without the rule the best plan strands a robot: the rule binds on this mission
    free_p, free_plan = _mixed_fleet(False)
    assert min(_home_margins_J(free_p, free_plan)) < 0
    p, plan = _mixed_fleet(True)
    _valid(p, plan)
    assert min(_home_margins_J(p, plan)) >= -1e-6


def test_time_limit_stops_the_exact_path_and_says_so(monkeypatch):
    """0.5 s is far too short for this MILP (12 x 12 cells, 4 robots): the solve stops by the
    wall clock, keeps its proven bound and says it ran out of time."""
    _, p = make_problem(4, horizon=40, area={"width_m": 120, "height_m": 120}, conventions={"moves": "physical"})
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **k: None)  # no incumbent: the MILP must find one
    t0 = time.perf_counter()
    out = solve(p, SolverOptions(method="milp", time_limit_s=0.5, energy_tiebreak=False))
    wall = time.perf_counter() - t0
    assert out.status is Status.TIME_LIMIT and out.plan is None, (out.status, out.reason)
    assert out.reason.startswith("no plan found in 0.5 s")
    assert out.lower_bound_epochs is not None and out.lower_bound_epochs >= lower_bound(p).lower_bound_epochs
    assert wall < 0.5 + 2.0  # a generous margin: model building and hand-over included


def test_bundled_battery_example_needs_more_robots(examples_dir):
    r = plan_mission(load_mission(examples_dir / "battery-binds-wheeled.yaml"))
    assert r.feasible and r.answer.fleet_size == 4
    _valid(r.answer.problem, r.answer.outcome.plan)


def test_time_limit_is_the_whole_runs_not_each_fleet_sizes():
    """Six fleet sizes, none decided: with a solver that always uses all the time it is given,
    the run still ends by the mission's time limit (plus a generous margin)."""
    from sarplan.solvers import SolveOutcome

    calls = []

    def uses_all_its_time(problem, options, progress=None):
        calls.append(options.time_limit_s)
        time.sleep(options.time_limit_s)
        return SolveOutcome(Status.TIME_LIMIT, None, 1, options.time_limit_s, "no plan found in the time limit")

    m = parse_mission(mission_dict(tfs=6, trt_s=400))  # the bound rules no fleet size out
    t0 = time.perf_counter()
    r = plan_mission(m, SolverOptions(time_limit_s=2.0), solver=uses_all_its_time)
    wall = time.perf_counter() - t0
    assert [e.fleet_size for e in r.tried] == [1, 2, 3, 4, 5, 6]
    # no search found a plan; the most-coverage walks meet ERR by TRT, so they answer (cut at ERR)
    assert r.verdict == "feasible" and r.answer.outcome.method == "constructive"
    assert len(calls) >= 6 and wall < 2.0 + 2.0


def test_deterministic_mode_on_the_exact_path_repeats_its_plan(monkeypatch):
    _, p = make_problem(2, horizon=20)
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **k: None)  # the MILP must run
    a = solve(p, SolverOptions(energy_tiebreak=False, work_limit=50))
    b = solve(p, SolverOptions(energy_tiebreak=False, work_limit=50))
    assert a.status is Status.OPTIMAL and a.plan.mission_epochs == 10
    assert [r.legs for r in a.plan.routes] == [r.legs for r in b.plan.routes]
