"""Per-robot state at the start: charge (percent or joules), position, availability; bad fleet input."""

from __future__ import annotations

import pytest

from conftest import mission_dict
from sarplan.errors import InputError
from sarplan.fleet import plan_mission
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.validate import validate_plan

WHEELED = {"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}
BATTERY_J = 72_000.0  # the wheeled profile's battery


def _problem(fleet, **changes):
    m = parse_mission(mission_dict(tfs=sum(len(g.get("robots", [])) or g.get("count", 1) for g in fleet),
                                   fleet=fleet, **changes))
    grid, _ = build_grid(m)
    return m, build_problem(m, len(m.fleet), grid)


def test_charges_are_used_as_given():
    m, p = _problem([{**WHEELED, "robots": [{"name": "low", "charge_percent": 30}, {"name": "j", "charge_J": 1234.5},
                                            {"name": "default"}]}], battery={"reserve_percent": 0, "initial_percent": 80})
    by = {r.robot_id: r for r in p.robots}
    assert by["low"].battery_J == pytest.approx(0.3 * BATTERY_J)
    assert by["j"].battery_J == pytest.approx(1234.5)
    assert by["default"].battery_J == pytest.approx(0.8 * BATTERY_J)


def test_one_robot_at_30_percent_plans_with_30_percent():
    """The plan's battery starts at 30 % of the profile's battery, and the sizer reads it: a charge
    that is enough at 100 % is not at 0.5 % (the robot stays at base, its mate goes)."""
    fleet = [{**WHEELED, "robots": [{"name": "w30", "charge_percent": 30}]}]
    m = parse_mission(mission_dict(tfs=1, fleet=fleet, trt_s=400, err_percent=30))
    result = plan_mission(m)
    route = result.answer.outcome.plan.routes[0]
    assert route.battery_J[0] == pytest.approx(0.3 * BATTERY_J)
    assert validate_plan(result.answer.problem, result.answer.outcome.plan).ok
    two = [{**WHEELED, "robots": [{"name": "a-empty", "charge_percent": 0.5}, {"name": "b-full"}]}]
    answer = plan_mission(parse_mission(mission_dict(tfs=2, fleet=two, trt_s=400, err_percent=30))).answer
    assert answer.robot_ids == ["b-full"]


def test_position_per_robot():
    m, p = _problem([{**WHEELED, "start": {"cell": [1, 1]},
                      "robots": [{"name": "a"}, {"name": "b", "start": {"cell": [4, 4]}},
                                 {"name": "c", "start": {"xy_m": [25.0, 5.0]}}]}])
    cells = {r.robot_id: r.start_cell for r in p.robots}
    grid = p.grid
    assert cells == {"a": grid.cell_of(1, 1), "b": grid.cell_of(4, 4), "c": grid.cell_of(0, 2)}


def test_available_later_waits_at_its_start():
    fleet = [{**WHEELED, "robots": [{"name": "late", "available_from_s": 25}]}]
    m = parse_mission(mission_dict(tfs=1, fleet=fleet, trt_s=300, err_percent=20))
    result = plan_mission(m)
    problem, plan = result.answer.problem, result.answer.outcome.plan
    assert problem.robots[0].free_from == 3  # 25 s in steps of 10 s, rounded up
    first = plan.routes[0].legs[0]
    assert first.src == first.dst and first.start_epoch == 0 and first.epochs >= 3
    assert validate_plan(problem, plan).ok


def test_old_missions_keep_their_names_and_charges():
    m, p = _problem([{**WHEELED, "count": 3}])
    assert [r.robot_id for r in p.robots] == ["wheeled-1", "wheeled-2", "wheeled-3"]
    assert all(r.battery_J == pytest.approx(BATTERY_J) for r in p.robots)


def test_names_are_numbered_per_type():
    q = {"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}
    m = parse_mission(mission_dict(tfs=3, fleet=[{**WHEELED, "count": 2}, {**q, "count": 1}]))
    assert [r.robot_id for r in m.fleet] == ["wheeled-1", "wheeled-2", "quadruped-1"]


@pytest.mark.parametrize("group, field", [
    ({**WHEELED, "robots": [{"charge_percent": 120}]}, "fleet.0.robots.0.charge_percent"),
    ({**WHEELED, "robots": [{"charge_J": 80_000}]}, "fleet.0.robots.0.charge_J"),
    ({**WHEELED, "robots": [{"charge_J": 10, "charge_percent": 10}]}, "fleet.0.robots.0"),
    ({**WHEELED, "robots": [{"name": "x"}, {"name": "x"}]}, "fleet.0.robots"),
    ({**WHEELED, "robots": [{"name": "bad name/"}]}, "fleet.0.robots.0.name"),
    ({**WHEELED, "count": 2, "robots": [{"name": "a"}]}, "fleet.0"),
    ({**WHEELED, "robots": [{"available_from_s": -1}]}, "fleet.0.robots.0.available_from_s"),
    ({**WHEELED, "robots": [{"nmae": "a"}]}, "fleet.0.robots.0.nmae"),
    ({**WHEELED, "cost": -1}, "fleet.0.cost"),
])
def test_bad_fleet_input_names_the_field(group, field):
    n = group.get("count") or len(group.get("robots", [])) or 1
    with pytest.raises(InputError) as exc:
        parse_mission(mission_dict(tfs=n, fleet=[group]), source="m.yaml")
    assert "m.yaml" in str(exc.value) and f"'{field}" in str(exc.value), str(exc.value)


def test_bad_sizing_names_the_field():
    with pytest.raises(InputError) as exc:
        parse_mission(mission_dict(sizing={"prefer": "speed"}), source="m.yaml")
    assert "sizing.prefer" in str(exc.value)


def test_robot_busy_past_the_mission_end_waits_and_explores_nothing():
    """A robot free only after the plan ends: one wait to the end, its start not explored by it."""
    from dataclasses import replace

    from sarplan.solvers import SolverOptions, solve

    fleet = [{**WHEELED, "robots": [{"name": "now"}, {"name": "late", "available_from_s": 2000,
                                                      "start": {"cell": [4, 4]}}]}]
    m = parse_mission(mission_dict(tfs=2, fleet=fleet, trt_s=300, err_percent=20))
    grid, _ = build_grid(m)
    p = build_problem(m, 2, grid)
    plan = solve(p, SolverOptions(time_limit_s=10)).plan
    assert plan is not None and plan.mission_epochs < p.robots[1].free_from
    late = plan.routes[1].legs
    assert len(late) == 1 and late[0].src == late[0].dst and late[0].epochs == plan.mission_epochs
    assert not late[0].explores and plan.explored_epoch[p.robots[1].start_cell] == -1
    assert validate_plan(p, plan).ok
    lying = replace(plan, routes=(plan.routes[0], replace(plan.routes[1], legs=(replace(late[0], explores=True),))))
    assert any("busy until step" in e for e in validate_plan(p, lying).errors)
