"""Right answers on awkward missions: split areas, more robots than work, best efforts,
per-group figures, fleet order, ERR basis, undecided sizes (issues "Right answers on real
missions" and "Exactness")."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import make_problem, mission_dict
from sarplan.fleet import plan_mission
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.solvers import SolverOptions
from sarplan.solvers.timeline import assemble_plan
from sarplan.types import SolveInfo, Status
from sarplan.validate import validate_plan

INFO = SolveInfo(Status.FEASIBLE, "test", None, 0.0)


def test_padded_waits_in_an_unexplored_start_are_credited():
    # 1 x 3 strip, 3 robots sharing the start, ERR 34 % (2 cells): every robot moves, moves, waits.
    _, p = make_problem(3, horizon=5, area={"width_m": 30, "height_m": 10}, err_percent=34)
    raw = [[(0, 1, 1), (1, 2, 1), (2, 2, 1)] for _ in range(3)]
    plan = assemble_plan(p, raw, INFO)
    rep = validate_plan(p, plan)
    assert rep.ok, rep.errors
    # the robots left waiting explore the start at epoch 1: ERR is met then, not at epoch 2
    assert plan.mission_epochs == 1


def test_move_dropped_at_the_mission_end_leaves_no_unexplored_entry():
    # 2 x 2 cells, physical moves (a diagonal takes 2 epochs), ERR 25 % (1 cell): robot 0
    # meets ERR at epoch 1; robot 1's diagonal is cut by the mission end and becomes a wait
    # in the start cell, which is unexplored: that wait explores it.
    _, p = make_problem(2, horizon=6, area={"width_m": 20, "height_m": 20}, err_percent=25,
                        conventions={"moves": "physical", "start_explored": False})
    raw = [[(0, 1, 1)], [(0, 3, 2)]]
    for trim in (True, False):
        plan = assemble_plan(p, raw, INFO, trim=trim)
        rep = validate_plan(p, plan)
        assert rep.ok, rep.errors
        assert plan.mission_epochs == 1


# --- split areas and more robots than work (issue 7 item 1, issue 15 item 1) -------------

def _walled(mission: dict, rows: int, cols: int, walls):
    """(mission, grid) of an unplaced mission with the given cells blocked."""
    m = parse_mission(mission)
    grid, _ = build_grid(m)
    blocked = np.zeros((rows, cols), dtype=bool)
    for r, c in walls:
        blocked[r, c] = True
    return m, replace(grid, blocked=blocked)


POCKET = [(r, 2) for r in range(5)]  # a wall cutting the two western columns off: 10 cells reachable


@pytest.mark.parametrize("tfs", [6, 12, 18])
@pytest.mark.parametrize("err_of", ["explorable", "reachable"])
def test_more_robots_than_reachable_cells_plan_without_crash(tfs, err_of):
    d = mission_dict(tfs=tfs, err_percent=40, trt_epochs=4, conventions={"moves": "paper", "err_of": err_of})
    d.pop("trt_s")
    m, grid = _walled(d, 5, 5, POCKET)
    r = plan_mission(m, SolverOptions(time_limit_s=20), grid=grid)
    assert r.reachable_cells == 10
    chosen = r.chosen
    assert chosen is not None
    assert validate_plan(chosen.problem, chosen.outcome.plan).ok
    if err_of == "reachable":  # 40 % of 10 reachable cells: 4 cells, by 4 epochs
        assert r.feasible and r.required_cells == 4
    else:  # 40 % of 20 explorable cells: 8 cells
        assert r.required_cells == 8


def test_narrow_neck_between_two_squares_with_many_robots():
    # two 3 x 3 squares joined by one cell: 19 free cells, TFS 25
    walls = [(r, c) for r in range(3) for c in range(3, 4) if r != 1] + [(r, c) for r in range(3, 5) for c in range(7)]
    d = mission_dict(area={"width_m": 70, "height_m": 50}, tfs=25, err_percent=90, trt_epochs=6)
    d.pop("trt_s")
    m, grid = _walled(d, 5, 7, walls)
    r = plan_mission(m, SolverOptions(time_limit_s=20), grid=grid)
    assert r.feasible
    assert validate_plan(r.answer.problem, r.answer.outcome.plan).ok


@pytest.mark.parametrize("k", [9, 10])
def test_battery_binding_example_solves_validly_with_many_robots(examples_dir, k):
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem
    from sarplan.solvers import solve

    m = load_mission(examples_dir / "battery-binds-wheeled.yaml")
    grid, _ = build_grid(m)
    p = build_problem(m, k, grid)
    out = solve(p, SolverOptions(time_limit_s=20))
    assert out.plan is not None and validate_plan(p, out.plan).ok


# --- best effort: the most the fleet explores by TRT (issue 7 item 2) ---------------------

def test_best_effort_explores_every_reachable_cell_it_can():
    # ERR 80 % of the explorable cells, but only 10 of 20 can be reached: ERR is out of reach;
    # 3 robots have time for all 10 reachable cells, and the best effort must explore them.
    d = mission_dict(tfs=3, err_percent=80, trt_epochs=9)
    d.pop("trt_s")
    m, grid = _walled(d, 5, 5, POCKET)
    r = plan_mission(m, SolverOptions(time_limit_s=10), grid=grid)
    assert r.verdict == "infeasible" and "blocked area" in r.reason
    mc = r.max_coverage
    assert mc is not None and int(mc.outcome.plan.coverage[-1]) == 10 == r.coverage_bound_cells
    assert validate_plan(mc.problem, mc.outcome.plan).ok


def test_best_effort_never_claims_more_than_its_bound():
    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 900}}]
    r = plan_mission(parse_mission(mission_dict(tfs=4, fleet=fleet)), SolverOptions(time_limit_s=10))
    assert not r.feasible
    explored = int(r.max_coverage.outcome.plan.coverage[-1])
    assert 0 < explored <= r.coverage_bound_cells < r.required_cells


# --- every robot with its own figures (issue 7 item 3) -------------------------------------

TWO_GROUPS = [
    {"profile": "wheeled", "count": 2, "overrides": {"max_speed_mps": 1.0}},
    {"profile": "wheeled", "count": 2, "overrides": {"max_speed_mps": 1.0, "motion": {"mu": 0.3},
                                                     "power_W": {"idle": 5.0}}},
]


def test_two_groups_of_one_profile_keep_their_own_figures():
    m = parse_mission(mission_dict(tfs=4, fleet=TWO_GROUPS))
    grid, _ = build_grid(m)
    from sarplan.problem import build_problem

    p = build_problem(m, 4, grid)
    assert len({r.profile for r in p.robots}) == 2
    for robot, member in zip(p.robots, m.fleet):
        c = p.costs[robot.profile]
        prof = member.profile
        straight = (c.src != c.dst) & (c.length_m == grid.cell_size_m)
        per_m = prof.motion.mu * prof.total_mass_kg * 9.80665
        assert np.allclose(c.energy_J[straight] / c.length_m[straight], per_m)
        assert c.base_epoch_J == pytest.approx((prof.power_W.reception + prof.power_W.idle) * 10)


def test_validator_sees_a_robot_planned_with_another_groups_figures():
    m = parse_mission(mission_dict(tfs=4, fleet=TWO_GROUPS))
    r = plan_mission(m, SolverOptions(time_limit_s=10))
    p, plan = r.answer.problem, r.answer.outcome.plan
    assert validate_plan(p, plan).ok
    keys = sorted({rb.profile for rb in p.robots})
    assert len(keys) == 2  # the answer mixes both groups: give every robot the first group's table
    same = replace(p, robots=tuple(replace(rb, profile=keys[0]) for rb in p.robots))
    lied = replace(plan, routes=tuple(replace(rt, profile=keys[0]) for rt in plan.routes))
    rep = validate_plan(same, lied)
    assert not rep.ok and any("differs" in e or "energy" in e for e in rep.errors), rep.errors


def test_swapping_the_groups_gives_the_same_answer():
    a = plan_mission(parse_mission(mission_dict(tfs=4, fleet=TWO_GROUPS)), SolverOptions(time_limit_s=10))
    b = plan_mission(parse_mission(mission_dict(tfs=4, fleet=TWO_GROUPS[::-1])), SolverOptions(time_limit_s=10))
    assert _answer(a) == _answer(b)


# --- the fleet's order does not decide the fleet (issue 7 item 8) --------------------------

def _answer(r):
    plan = r.answer.outcome.plan
    figures = sorted((rb.profile, round(rt.energy_J, 6)) for rb, rt in zip(r.answer.problem.robots, plan.routes))
    return r.answer.fleet_size, plan.mission_epochs, figures


def test_half_charged_robot_listed_first_or_last_gives_the_same_answer():
    full = {"profile": "wheeled", "count": 3, "overrides": {"max_speed_mps": 1.0}}
    half = {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0, "battery_J": 500}}
    first = plan_mission(parse_mission(mission_dict(tfs=4, fleet=[half, full])), SolverOptions(time_limit_s=10))
    last = plan_mission(parse_mission(mission_dict(tfs=4, fleet=[full, half])), SolverOptions(time_limit_s=10))
    assert _answer(first) == _answer(last)
    assert first.answer.fleet_size == 3  # the three charged robots do it, the half-charged one stays
    assert all(rb.battery_J > 500 for rb in first.answer.problem.robots)


def test_robots_that_explore_nothing_are_not_sent():
    from sarplan.fleet import _without_idle, FleetSizeResult
    from sarplan.solvers import SolveOutcome

    _, p = make_problem(3, horizon=9, area={"width_m": 30, "height_m": 10}, err_percent=100)
    raw = [[(0, 1, 1), (1, 2, 1)], [(0, 0, 1)], [(0, 0, 1), (0, 0, 1)]]  # robot 2 only waits
    plan = assemble_plan(p, raw, INFO)
    entry = _without_idle(FleetSizeResult(3, p, SolveOutcome(Status.FEASIBLE, plan, None, 0.0)))
    assert entry.fleet_size == 2 and entry.robot_ids == ["wheeled-1", "wheeled-2"]
    assert validate_plan(entry.problem, entry.outcome.plan).ok


# --- the bound screens fleet sizes, the whole fleet first (issue 7 item 9) -----------------

def test_bound_screening_bounds_few_fleet_sizes():
    r = plan_mission(parse_mission(mission_dict(tfs=30)), SolverOptions(time_limit_s=10))
    assert r.answer.fleet_size == 3
    skipped = [e.outcome for e in r.tried if e.outcome.status is Status.SKIPPED]
    assert len(skipped) == 2
    assert any("fewer cannot" in o.reason for o in skipped)  # deduced, not bounded one by one


def test_whole_fleet_bound_first_answers_at_once():
    r = plan_mission(parse_mission(mission_dict(tfs=30, err_percent=100, trt_epochs=1, trt_s=None)))
    assert r.verdict == "infeasible" and len(r.tried) == 30
    assert all(e.outcome.status is Status.SKIPPED for e in r.tried)
    bounded = [e for e in r.tried if "fewer cannot" not in e.outcome.reason]
    assert [e.fleet_size for e in bounded] == [30]


# --- undecided is undecided (issue 15 item 2) and labels beyond TRT (item 4) ---------------

def test_a_fleet_size_ended_by_the_time_limit_is_undecided_not_infeasible():
    from sarplan.solvers import SolveOutcome, solve

    def out_of_time(problem, options, progress=None):  # every fleet size ends at its time limit
        if problem.horizon_epochs == problem.trt_epochs:
            return SolveOutcome(Status.TIME_LIMIT, None, 1, 0.0, "no plan found in the time limit")
        return solve(problem, options, progress=progress)

    r = plan_mission(parse_mission(mission_dict(tfs=4)), SolverOptions(time_limit_s=10), solver=out_of_time)
    # the best effort (the real solver, a longer horizon) finds a plan within TRT: it answers
    assert r.feasible and r.verdict == "feasible" and not r.minimal_proven
    assert validate_plan(r.answer.problem, r.answer.outcome.plan).ok
    from sarplan.report import summary

    assert summary(r)["minimal_fleet_proven"] is False


def test_undecided_when_no_plan_is_found_anywhere(monkeypatch):
    """No search finds a plan, and the most-coverage walks (which answer where they meet ERR by TRT)
    explore nothing: the answer is undecided, naming the fleet sizes neither proven nor planned."""
    import sarplan.fleet as fleet
    from sarplan.solvers import SolveOutcome

    def out_of_time(problem, options, progress=None):
        return SolveOutcome(Status.TIME_LIMIT, None, 1, 0.0, "no plan found in the time limit")

    monkeypatch.setattr(fleet, "greedy_walks", lambda problem, *a, **k: [[] for _ in problem.robots])

    d = mission_dict(tfs=2, trt_s=120)  # the bound does not rule 2 robots out in 12 epochs
    r = plan_mission(parse_mission(d), SolverOptions(time_limit_s=5), solver=out_of_time)
    from sarplan.report import summary

    s = summary(r)
    assert r.verdict == "undecided" and s["status"] == "undecided" and s["verdict"] == "undecided"
    assert r.reason.startswith("undecided with 2 robots")


def test_optimal_beyond_trt_is_labelled():
    from sarplan.report import summary

    r = plan_mission(parse_mission(mission_dict(tfs=2)), SolverOptions(time_limit_s=10))
    s = summary(r)
    assert s["best_effort"]["status"] == "optimal" and s["best_effort"]["meets_trt"] is False
    assert all(e["meets_trt"] is False for e in s["per_fleet_size"])


# --- method and backend checked when the mission is read (issue 7 item 11) ------------------

def test_rp_on_cpsat_is_refused_when_the_mission_is_read():
    from sarplan.errors import InputError

    with pytest.raises(InputError, match="solver.backend"):
        parse_mission(mission_dict(solver={"method": "rp", "backend": "cpsat"}))


def test_greedy_walks_hold_back_no_base_energy_beyond_the_horizon():
    # asked for far more cells than exist, a robot must still explore what its battery pays
    # for within the horizon (it cannot be powered beyond it)
    import random

    from sarplan.solvers.constructive import greedy_walks

    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1500}}]
    _, p = make_problem(1, horizon=9, fleet=fleet)
    wide = replace(p, required_cells=400)
    raw = greedy_walks(wide, 9, random.Random(0), noise=0.0)
    plan = assemble_plan(wide, raw, INFO, trim=False)
    assert int(plan.coverage[-1]) >= 3  # 1.5 kJ: 9 epochs of base energy and 3-4 cells


def test_cpsat_finds_the_plan_highs_finds_on_the_battery_example(examples_dir):
    # issue "Exactness" item 3: CP-SAT's relaxation of this model takes tens of seconds; the
    # strict model, tried first, gives the optimal plan in a second (deterministic work limit)
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem
    from sarplan.solvers import solve

    m = load_mission(examples_dir / "battery-binds-wheeled.yaml")
    grid, _ = build_grid(m)
    p = build_problem(m, 4, grid)
    out = solve(p, SolverOptions(backend="cpsat", work_limit=50, time_limit_s=120))
    assert out.status is Status.OPTIMAL and out.plan.mission_epochs == 5
    assert validate_plan(p, out.plan).ok


def test_late_best_effort_comes_with_the_most_coverage_by_trt(tmp_path, no_plots):
    # 2 robots meet ERR 75 % in 10 epochs, after the TRT of 9: the best efforts are that plan
    # and, beside it, the most cells the 2 robots explore by TRT (at least what the late plan
    # has explored by then), both written to plan.json and both re-checked by validate
    import json

    import yaml

    from conftest import sarplan_in_process as sarplan

    r = plan_mission(parse_mission(mission_dict(tfs=2)), SolverOptions(time_limit_s=10))
    late, most = r.best_effort.outcome.plan, r.max_coverage.outcome.plan
    assert late.mission_epochs == 10 and most.mission_epochs <= 9
    assert int(most.coverage[-1]) >= int(late.coverage[9])
    assert int(most.coverage[-1]) <= r.coverage_bound_cells < r.required_cells
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(mission_dict(tfs=2)))
    run = sarplan("plan", f, "--out", tmp_path / "o", "--quiet")
    assert run.returncode == 3 and "Best with 2 robots: ERR met in 10 epochs" in run.stdout
    assert "Most by TRT with 2 robots" in run.stdout
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert doc["plan"]["mission_epochs"] == 10 and doc["max_coverage_plan"]["mission_epochs"] <= 9
    plan_json = str(tmp_path / "o" / "plan.json")
    check = sarplan("validate", f, plan_json)
    assert check.returncode == 0 and "beyond TRT" in check.stdout, check.stderr  # every claim true, ERR met late
    check = sarplan("validate", f, plan_json, "--require-trt")
    assert check.returncode == 3 and "after the TRT" in check.stderr


def test_an_unknown_err_basis_is_bad_input(tmp_path):
    import yaml

    from conftest import sarplan_in_process

    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(mission_dict(conventions={"moves": "paper", "err_of": "visible"})))
    r = sarplan_in_process("plan", f)
    assert r.returncode == 2 and "m.yaml: field 'conventions.err_of'" in r.stderr and "Traceback" not in r.stderr


def test_no_covering_plan_is_not_printed_as_zero_cells_explored(monkeypatch, tmp_path):
    # when the most-coverage search finds no plan, the answer gives only the bound: it must not
    # read as a plan that explores 0 cells
    from typer.testing import CliRunner

    import sarplan.fleet as fleet
    from sarplan.cli import app

    import yaml

    monkeypatch.setattr(fleet, "most_coverage", lambda problem, *a, **k: (None, 7))
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(mission_dict(tfs=2)))
    run = CliRunner().invoke(app, ["plan", str(f), "--quiet"])
    assert run.exit_code == 3, run.output
    assert "Most by TRT with 2 robots: no plan found; no plan explores more than 7 cells" in run.output
    assert "0 cells" not in run.output
