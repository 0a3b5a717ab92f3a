"""Depot swap bays (``return.capacity``) and the DARP + STC candidate's sorties (docs/return.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest
import yaml

from conftest import make_problem, mission_dict, plan_file, sarplan_in_process
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.homing import fleet_ways
from sarplan.solvers.timeline import SwapLeg, assemble_plan, battery_ok
from sarplan.types import SolveInfo, Status
from sarplan.validate import validate_plan

LOW_J = 2500.0  # two wheeled robots on this battery swap at the base at about the same time


def _kw(capacity=None, battery_J: float = LOW_J, k: int = 2, err: float = 90, depot_capacity=None) -> dict:
    ret = {"to": "base", "swap_s": 30}
    if capacity is not None:
        ret["capacity"] = capacity
    if depot_capacity is not None:
        ret["to"] = [{"cell": [0, 0], "capacity": depot_capacity}]
    return dict(tfs=k, trt_s=1000, err_percent=err, conventions={"moves": "physical", "start_explored": False},
                fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": battery_J}}],
                **{"return": ret})


def _swaps(plan):
    """(start, end, robot) of every swap leg of a plan."""
    return [(g.start_epoch, g.start_epoch + g.epochs, ri) for ri, r in enumerate(plan.routes) for g in r.legs if g.swap]


def _most_at_once(plan) -> int:
    spans = _swaps(plan)
    return max((sum(1 for s, e, _ in spans if s <= t < e) for t, _, _ in spans), default=0)


@pytest.mark.parametrize("where", ["return", "depot"])
def test_two_robots_at_a_one_bay_depot_one_waits(where):
    kw = _kw(capacity=1) if where == "return" else _kw(depot_capacity=1)
    _, p = make_problem(2, **kw)
    assert p.bays == {p.depots[0]: 1}
    full = p.full_J[p.robots[0].profile]
    a, b = fleet_ways(p, p.horizon_epochs)
    first, second = a.sortie(1, 5, True, full), b.sortie(1, 5, True, full)
    assert first is not None and second is not None
    wait = [g for g in second.legs if not isinstance(g, SwapLeg) and g[0] == g[1]]
    assert not any(g[0] == g[1] for g in first.legs if not isinstance(g, SwapLeg))
    assert wait == [(p.depots[0], p.depots[0], p.swap_steps)]  # until the first robot's swap ends
    assert second.steps == first.steps + p.swap_steps
    # unlimited bays (the default): nobody waits
    _, free = make_problem(2, **_kw())
    assert free.bays == {}
    a, b = fleet_ways(free, free.horizon_epochs)
    assert a.sortie(1, 5, True, full).steps == b.sortie(1, 5, True, full).steps


def test_a_wait_for_a_bay_is_paid_from_the_battery():
    _, p = make_problem(2, **_kw(capacity=1))
    a, b = fleet_ways(p, p.horizon_epochs)
    base = p.costs[p.robots[0].profile].base_epoch_J
    battery = p.robots[0].battery_J
    assert a.sortie(1, 0, True, battery) is not None
    # the second robot can pay the way home but not the wait: no sortie
    just_home = p.robots[1].reserve_J + b.cost[1] + 0.5 * base * p.swap_steps
    assert b.sortie(1, 0, True, just_home) is None
    # and the check on every move counts the wait too
    assert b.can(1, 0, just_home) == (True, False)
    assert b.can(1, 0, just_home + base * p.swap_steps) == (True, True)


def test_planners_keep_to_the_bays():
    _, free = make_problem(2, **_kw())
    unlimited = solve(free, SolverOptions(time_limit_s=5)).plan
    assert unlimited is not None and _most_at_once(unlimited) == 2  # without a limit both swap at once
    _, p = make_problem(2, **_kw(capacity=1))
    for method in ("auto", "large"):
        out = solve(p, SolverOptions(method=method, time_limit_s=5))
        plan = out.plan
        assert plan is not None, (method, out.reason)
        assert validate_plan(p, replace(plan, n_explorable=p.basis_cells)).ok
        assert _swaps(plan) and _most_at_once(plan) == 1
        assert lower_bound(p).lower_bound_epochs <= plan.mission_epochs  # the bound stays valid


def _three_swapping(p):
    """Hand-made routes of three robots that all swap at the base at once, then explore."""
    s = p.swap_steps
    cells = [[5, 10, 15], [1, 2, 3], [6, 7, 8]]
    raw = []
    for path in cells:
        legs = [(0, 0, 1), SwapLeg(0, s)]
        here = 0
        for c in path:
            costs = p.costs[p.robots[0].profile]
            legs.append((here, c, int(costs.epochs[costs.index[(here, c)]])))
            here = c
        raw.append(legs)
    plan = assemble_plan(p, raw, SolveInfo(Status.FEASIBLE, "test", None, 0.0))
    return replace(plan, n_explorable=p.basis_cells)


def _bay_errors(p, plan):
    return [e for e in validate_plan(p, plan).errors if "bay" in e]


def test_validator_refuses_three_robots_swapping_at_a_two_bay_depot():
    _, p3 = make_problem(3, **_kw(capacity=3, battery_J=9000.0, k=3, err=40))
    plan = _three_swapping(p3)
    assert validate_plan(p3, plan).ok and _most_at_once(plan) == 3
    assert not battery_ok(replace(p3, bays={0: 2}), plan)  # the planners' check refuses it too
    errors = _bay_errors(replace(p3, bays={0: 2}), plan)
    assert len(errors) == 1 and errors[0].startswith("plan.robots.") and "3 robots swap at depot cell 0" in errors[0]
    assert "2 bay(s)" in errors[0]


def _run(*args):
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *args], capture_output=True, text=True)


def _write(tmp_path, name, data) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _low_charge_mission(capacity=None) -> dict:
    """Three robots at 3 % charge at the base: each must swap before it can explore."""
    d = mission_dict(trt_s=150, tfs=3, err_percent=75, conventions={"moves": "physical", "start_explored": False},
                     fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 9000},
                             "robots": [{"charge_percent": 3}] * 3}],
                     solver={"time_limit_s": 4, "work_limit": 20})  # deterministic, and quick
    d["return"] = {"to": "base", "swap_s": 30}
    if capacity is not None:
        d["return"]["capacity"] = capacity
    return d


def test_plan_file_swapping_three_at_a_two_bay_depot_is_refused(tmp_path):
    from sarplan.grid import build_grid
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem, fleet_costs
    from sarplan.validate.document import problem_fingerprint

    free = _write(tmp_path, "free.yaml", _low_charge_mission())
    two = _write(tmp_path, "two.yaml", _low_charge_mission(capacity=2))
    assert plan_file(free, tmp_path / "out")[0].feasible  # plan.json as `sarplan plan --out` writes it
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert sarplan_in_process("validate", free, tmp_path / "out" / "plan.json").returncode == 0
    swaps = [(leg[0], leg[0] + leg[3]) for r in doc["plan"]["robots"] for i, leg in enumerate(r["legs"])
             if i in r.get("swap_legs", [])]
    assert max(sum(1 for s, e in swaps if s <= t < e) for t, _ in swaps) == 3  # all three at once
    # the same routes claimed for the mission with two bays (fingerprint and all)
    mission = load_mission(two)
    grid, _ = build_grid(mission)
    doc["mission"]["fingerprint"] = problem_fingerprint(build_problem(mission, mission.spec.tfs, grid,
                                                                      fleet_costs(mission, grid)))
    path = tmp_path / "claimed.json"
    path.write_text(json.dumps(doc))
    res = _run("validate", two, str(path))
    said = res.stdout + res.stderr
    assert res.returncode == 1 and "3 robots swap at depot cell 0" in said and "2 bay(s)" in said, said
    assert "plan.robots." in said and "mission.fingerprint" not in said
    # planned with two bays, the plan keeps to them and validates
    assert plan_file(two, tmp_path / "out2")[0].feasible
    assert sarplan_in_process("validate", two, tmp_path / "out2" / "plan.json").returncode == 0


@pytest.mark.parametrize("ret, field", [
    ({"to": "base", "swap_s": 30, "capacity": 0}, "return.capacity"),
    ({"to": "base", "swap_s": 30, "capacity": 1.5}, "return.capacity"),
    ({"to": "base", "swap_s": 30, "capacity": "2"}, "return.capacity"),
    ({"to": [{"cell": [0, 0], "capacity": -1}], "swap_s": 30}, "return.to.0.capacity"),
    ({"to": "base", "capacity": 2}, "return"),
    ({"to": [{"cell": [0, 0], "capacity": 1}, {"cell": [0, 0]}], "swap_s": 30}, "return.to.1"),
])
def test_bad_capacity_exits_2_naming_the_field(tmp_path, ret, field):
    d = mission_dict(**_kw())
    d["return"] = ret
    res = sarplan_in_process("plan", _write(tmp_path, "m.yaml", d))
    assert res.returncode == 2, res.stderr
    assert "m.yaml" in res.stderr and f"'{field}" in res.stderr and "Traceback" not in res.stderr, res.stderr


def _quadrupeds(**ret):
    kw = dict(tfs=3, trt_s=3000.0, area={"width_m": 300, "height_m": 300, "cell_size_m": 10}, err_percent=50,
              fleet=[{"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}],
              conventions={"moves": "physical", "start_explored": False})
    if ret:
        kw["return"] = ret
    return make_problem(3, **kw)[1]


@pytest.mark.parametrize("capacity", [None, 1])
def test_darp_candidate_flies_sorties_on_a_battery_bound_mission(capacity):
    from sarplan.solvers.large.partition import capacities, robot_fields, target_cells
    from sarplan.solvers.large.stc import darp_stc_routes

    ret = {"to": "base", "swap_s": 60} | ({"capacity": capacity} if capacity else {})
    p = _quadrupeds(**ret)
    fields = robot_fields(p)
    _, raw = darp_stc_routes(p, fields.epochs_from, target_cells(p, fields, 0.0),
                             capacities(p, p.horizon_epochs, fields), 0)
    plan = replace(assemble_plan(p, raw, SolveInfo(Status.FEASIBLE, "test", None, 0.0)), n_explorable=p.basis_cells)
    assert plan.meets_err and battery_ok(p, plan)
    assert validate_plan(p, plan).ok
    assert all(any(g.swap for g in r.legs) for r in plan.routes)  # every robot flies a sortie
    assert _most_at_once(plan) <= (capacity or 3)
    # without the return section the same candidate's routes are cut by their batteries: ERR is out of reach
    p0 = _quadrupeds()
    f0 = robot_fields(p0)
    _, raw0 = darp_stc_routes(p0, f0.epochs_from, target_cells(p0, f0, 0.0), capacities(p0, p0.horizon_epochs, f0), 0)
    assert not assemble_plan(p0, raw0, SolveInfo(Status.FEASIBLE, "test", None, 0.0)).meets_err
