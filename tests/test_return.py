"""Return to base, battery swaps and powering down (docs/return.md): planners, bounds, validator, plan file."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml

from conftest import make_problem, mission_dict, sarplan_in_process
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.homing import robot_home
from sarplan.solvers.timeline import assemble_plan
from sarplan.types import Leg, SolveInfo, Status
from sarplan.validate import validate_plan

SMALL_J = 3500.0  # one wheeled robot explores at most 12 of the 25 cells on this battery (19 needed)


def _kw(battery_J: float = 9000.0, trt_s: float = 600.0, ret=None, tfs: int = 1) -> dict:
    kw = dict(tfs=tfs, trt_s=trt_s, conventions={"moves": "physical", "start_explored": False},
              fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": battery_J}}])
    if ret is not None:
        kw["return"] = ret
    return kw


def _solve(k: int = 1, **kw):
    m, p = make_problem(k, **_kw(**kw))
    return m, p, solve(p, SolverOptions(time_limit_s=5))


def test_return_plan_ends_at_the_base_by_trt_with_reserve():
    _, p, out = _solve(ret="base", trt_s=400, tfs=2, k=2)
    plan = out.plan
    assert plan is not None and validate_plan(p, plan).ok
    assert plan.end <= p.trt_epochs and plan.end > plan.mission_epochs
    for robot, route in zip(p.robots, plan.routes):
        assert route.end_cell in p.depots
        assert route.battery_J.min() >= robot.reserve_J
        assert route.off_epoch == max(g.start_epoch + g.epochs for g in route.legs if g.src != g.dst)
        # after the mission end the robot only heads home: it explores nothing
        assert not any(g.explores for g in route.legs if g.start_epoch + g.epochs > plan.mission_epochs)


def test_every_extension_keeps_a_way_home_in_time():
    # a TRT just long enough: the planner must stop exploring in time to get back
    import random

    from sarplan.solvers.constructive import greedy_walks

    _, p, out = _solve(ret="base", trt_s=200, battery_J=72000.0)
    assert out.plan is not None, out.reason
    assert out.plan.end <= p.trt_epochs
    table = robot_home(p, p.robots[0])
    for g in out.plan.routes[0].legs:
        assert g.start_epoch + g.epochs + table.steps[g.dst] <= p.trt_epochs
    hard = replace(p, required_cells=p.n_explorable)  # walks that would go on to the horizon
    for seed in range(5):
        t = 0
        for src, dst, steps in greedy_walks(hard, p.trt_epochs, random.Random(seed))[0]:
            t += steps
            assert t + table.steps[dst] <= p.trt_epochs


def test_swaps_change_a_battery_bound_answer():
    _, p0, without = _solve(battery_J=SMALL_J, trt_s=1000, ret="base")
    assert without.status is Status.INFEASIBLE and "battery" in without.reason
    _, p, out = _solve(battery_J=SMALL_J, trt_s=1000, ret={"to": "base", "swap_s": 30})
    plan = out.plan
    assert plan is not None and validate_plan(p, plan).ok
    route = plan.routes[0]
    swaps = [g for g in route.legs if g.swap]
    assert swaps and all(g.src in p.depots and g.epochs >= p.swap_steps for g in swaps)
    for g in swaps:  # the battery is full right after each swap, never reset elsewhere
        assert route.battery_J[g.start_epoch + g.epochs] == pytest.approx(SMALL_J)
    assert len(route.no_return) == len(swaps) + 1
    # the bound with swaps is a time bound: it never exceeds the plan found
    assert lower_bound(p).lower_bound_epochs <= plan.mission_epochs


def test_power_down_charges_only_what_is_spent():
    _, p = make_problem(2, **_kw(tfs=2, trt_s=400))
    on = replace(p, power_down=True)
    raw = [[(0, 1, 1), (1, 2, 1)], [(0, 5, 1)] + [(5, 5, 1)] * 3 + [(5, 10, 1), (10, 15, 1)]]
    info = SolveInfo(Status.FEASIBLE, "test", None, 0.0)
    a = replace(assemble_plan(p, raw, info, trim=False), n_explorable=p.basis_cells)
    b = replace(assemble_plan(on, raw, info, trim=False), n_explorable=p.basis_cells)
    assert validate_plan(p, a).valid and validate_plan(on, b).valid
    base = p.costs[p.robots[0].profile].base_epoch_J
    r0a, r0b = a.routes[0], b.routes[0]
    assert r0b.off_epoch == 2 and a.routes[0].off_epoch is None
    assert r0a.energy_J - r0b.energy_J == pytest.approx(base * (a.mission_epochs - 2))
    assert np.all(r0b.battery_J[2:] == r0b.battery_J[2])
    # a plan that claims the power-down saving on a mission that keeps robots powered is refused
    assert any("off_epoch" in e for e in validate_plan(p, b).errors)


def test_power_down_bound_stays_below_plans():
    for battery in (3000.0, 5000.0, 9000.0):
        _, p = make_problem(1, **_kw(battery_J=battery, trt_s=1000, ret={"to": "stay"}))
        out = solve(p, SolverOptions(time_limit_s=3))
        lb = lower_bound(p).lower_bound_epochs
        if out.plan is not None:
            assert lb is not None and lb <= out.plan.mission_epochs
            assert validate_plan(p, out.plan).ok


def _tampered(plan, p, route_change=None, **plan_change):
    routes = list(plan.routes)
    if route_change:
        routes[0] = route_change(routes[0])
    return replace(plan, routes=tuple(routes), **plan_change)


@pytest.fixture(scope="module")
def swap_plan():
    _, p, out = _solve(battery_J=SMALL_J, trt_s=1000, ret={"to": "base", "swap_s": 30})
    assert out.plan is not None
    return p, replace(out.plan, n_explorable=p.basis_cells)


def _swap_index(route):
    return next(i for i, g in enumerate(route.legs) if g.swap)


def _with_leg(route, i, **change):
    legs = list(route.legs)
    legs[i] = replace(legs[i], **change)
    return replace(route, legs=tuple(legs))


@pytest.mark.parametrize("case, needle", [
    ("short_swap", "swap takes"),
    ("no_swap_flag", "battery_J"),
    ("swap_not_allowed", "allows none"),
    ("pnr", "no_return"),
    ("early_off", "powered down"),
    ("end_claim", "end_epochs"),
])
def test_validator_refuses_tampered_return_plans(swap_plan, case, needle):
    p, plan = swap_plan
    assert validate_plan(p, plan).ok
    i = _swap_index(plan.routes[0])
    if case == "short_swap":
        # the swap leg shortened by one step, the next leg waits one step longer
        p2 = replace(p, swap_steps=plan.routes[0].legs[i].epochs + 1)
        bad, prob = plan, p2
    elif case == "no_swap_flag":
        bad, prob = _tampered(plan, p, lambda r: _with_leg(r, i, swap=False)), p
    elif case == "swap_not_allowed":
        bad, prob = plan, replace(p, swap_steps=None)
    elif case == "pnr":
        bad = _tampered(plan, p, lambda r: replace(r, no_return=((r.no_return[0][0], r.no_return[0][1],
                                                                  r.no_return[0][2] + 5),) + r.no_return[1:]))
        prob = p
    elif case == "early_off":
        bad, prob = _tampered(plan, p, lambda r: replace(r, off_epoch=r.off_epoch - 1)), p
    else:
        bad, prob = plan, replace(p, depots=(), swap_steps=None)
    errors = validate_plan(prob, bad).errors
    assert errors and any(needle in e for e in errors), errors


def test_robot_not_back_at_a_depot_is_refused():
    _, p, out = _solve(ret="base", trt_s=400)
    plan = replace(out.plan, n_explorable=p.basis_cells)
    end = plan.routes[0].end_cell
    other = next(c for c in range(p.grid.n_cells) if c != end)
    errors = validate_plan(replace(p, depots=(other,)), plan).errors
    assert any("not at a depot" in e for e in errors), errors


def test_swap_away_from_a_depot_is_refused(swap_plan):
    p, plan = swap_plan
    depot = plan.routes[0].legs[_swap_index(plan.routes[0])].src
    others = tuple(c for c in range(p.grid.n_cells) if c != depot)
    errors = validate_plan(replace(p, depots=others), plan).errors
    assert any("away from a depot" in e for e in errors), errors


def _run(*args):
    """``sarplan ARGS`` in this process (test_exact_method_refused_with_a_return_section runs the command)."""
    return sarplan_in_process(*args)


def _write(tmp_path, name, data) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.mark.parametrize("ret, field", [
    ("home", "return.to"),
    ({"to": [{"cell": [40, 40]}]}, "return.to.0"),
    ({"to": "stay", "swap_s": 10}, "return"),
    ({"to": "base", "swap_s": -1}, "return.swap_s"),
    ({"to": "base", "power_down": "yes"}, "return.power_down"),
])
def test_bad_return_section_exits_2_naming_the_field(tmp_path, ret, field):
    path = _write(tmp_path, "m.yaml", mission_dict(**_kw(ret=ret)))
    res = _run("plan", path)
    assert res.returncode == 2, res.stderr
    assert "m.yaml" in res.stderr and f"'{field}" in res.stderr and "Traceback" not in res.stderr


def test_exact_method_refused_with_a_return_section(tmp_path):
    d = mission_dict(**_kw(ret="base"))
    d["solver"] = {"method": "milp"}
    res = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", _write(tmp_path, "m.yaml", d)],
                         capture_output=True, text=True)  # the command itself: exit 2, no traceback
    assert res.returncode == 2 and "way back" in res.stderr and "Traceback" not in res.stderr


def test_plan_file_round_trip_and_tampering(tmp_path, no_plots):
    mission = _write(tmp_path, "m.yaml", mission_dict(**_kw(battery_J=SMALL_J, trt_s=1000,
                                                           ret={"to": "base", "swap_s": 30})))
    out = tmp_path / "out"
    res = _run("plan", mission, "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "Back at a depot by" in res.stdout and "after 1 battery swap(s)" in res.stdout
    assert "wheeled-1: turns for home at" in res.stdout
    doc = json.loads((out / "plan.json").read_text())
    robot = doc["plan"]["robots"][0]
    _, cell, _ = robot["no_return"][0]  # printed as [row, column], as the mission gives cells
    assert f"in cell {list(divmod(cell, doc['summary']['grid']['cols']))}" in res.stdout
    assert doc["plan"]["end_epochs"] >= doc["plan"]["mission_epochs"]
    assert robot["swap_legs"] and robot["no_return"] and robot["off_epoch"] > 0
    assert _run("validate", mission, str(out / "plan.json")).returncode == 0
    for key, value in (("swap_legs", [len(robot["legs"]) + 3]), ("off_epoch", 1), ("no_return", [[0, 0, 0]])):
        bad = json.loads(json.dumps(doc))
        bad["plan"]["robots"][0][key] = value
        path = tmp_path / f"bad-{key}.json"
        path.write_text(json.dumps(bad))
        res = _run("validate", mission, str(path))
        said = res.stdout + res.stderr
        assert res.returncode == 1 and (f"plan.robots.0.{key}" in said or key == "off_epoch" and
                                        "is powered down from step 1" in said), (key, said)


def test_executor_swaps_and_powers_down_as_planned():
    from sarplan.execution import Executor

    kw = _kw(battery_J=SMALL_J, trt_s=1000, ret={"to": "base", "swap_s": 30})
    kw.update(timing="continuous", conventions={"start_explored": False})
    kw.pop("trt_s")
    m, p = make_problem(1, trt_s=2500, **kw)
    plan = solve(p, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    assert plan is not None and any(g.swap for g in plan.routes[0].legs)
    assert validate_plan(p, replace(plan, n_explorable=p.basis_cells)).ok  # continuous timing too
    ex = Executor(p, plan, m, replan_options=SolverOptions(work_limit=2000, energy_tiebreak=False))
    ex.advance(plan.end * p.epoch_s + 60.0)
    tr = ex.trace
    state = np.array(tr["state"])
    battery = np.array(tr["battery_J"])
    total = np.array(tr["P_total_W"])
    assert "swap" in state and "off" in state
    # (the tick in which it arrives is still powered)
    assert np.all(total[state == "off"][1:] == 0.0) and np.all(total[state == "swap"] == 0.0)
    after = np.flatnonzero(state == "swap")[-1] + 1
    assert battery[after] == pytest.approx(SMALL_J, rel=0.01)  # full again after the swap
    assert ex.robots[0].cell in p.depots and ex.robots[0].status == "available"
    off = np.array(tr["time_s"])[state == "off"]
    assert off.min() >= plan.routes[0].off_epoch * p.epoch_s - 1e-6


def test_round_trip_bound_keeps_every_cell_a_plan_explores():
    from sarplan.solvers.bounds import round_trip_cells

    for battery in (SMALL_J, 9000.0):
        for ret in ("base", {"to": "base", "swap_s": 30}):
            _, p, out = _solve(battery_J=battery, trt_s=1000, ret=ret)
            mask = round_trip_cells(p, p.horizon_epochs)
            if out.plan is not None:
                explored = np.flatnonzero(out.plan.explored_epoch >= 0)
                assert mask[explored].all()


def test_round_trip_range_rules_a_mission_out():
    # a battery for a few moves: the far cells cannot be explored and still be left for home
    _, p, out = _solve(battery_J=1200.0, trt_s=1000, ret="base")
    assert out.status is Status.INFEASIBLE and out.reason.startswith("return:"), out.reason
    _, p2, out2 = _solve(battery_J=1200.0, trt_s=1000)
    assert "return" not in out2.reason


def test_large_planner_flies_sorties_where_batteries_bind():
    kw = dict(tfs=3, trt_s=3000.0, area={"width_m": 300, "height_m": 300, "cell_size_m": 10}, err_percent=50,
              fleet=[{"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}],
              conventions={"moves": "physical", "start_explored": False})
    _, p0 = make_problem(3, **kw)
    assert solve(p0, SolverOptions(method="large", time_limit_s=5)).status is Status.INFEASIBLE
    _, p = make_problem(3, **kw, **{"return": {"to": "base", "swap_s": 60}})
    out = solve(p, SolverOptions(method="large", time_limit_s=10))
    assert out.plan is not None, out.reason
    assert validate_plan(p, out.plan).ok
    assert all(any(g.swap for g in r.legs) for r in out.plan.routes)


def test_back_after_trt_does_not_meet_trt():
    _, p, out = _solve(ret="base", trt_s=400)
    plan = replace(out.plan, n_explorable=p.basis_cells)
    assert validate_plan(p, plan).meets_trt
    late = replace(p, trt_epochs=plan.end - 1)
    assert plan.mission_epochs <= late.trt_epochs
    rep = validate_plan(late, plan)
    assert not rep.meets_trt


def test_power_down_saves_a_robot_that_cannot_idle_to_the_end():
    # the second robot's battery cannot pay its idle power to TRT: kept powered, no plan can keep
    # its reserve; powered down once done, it need not (and the bound must allow that plan)
    fleet = [{"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0, "battery_J": 9000.0}},
             {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0, "battery_J": 400.0}}]
    kw = dict(_kw(trt_s=1000, tfs=2), fleet=fleet)
    _, p0 = make_problem(2, **kw)
    assert solve(p0, SolverOptions(time_limit_s=3)).status is Status.INFEASIBLE
    _, p = make_problem(2, **kw, **{"return": {"to": "stay"}})
    out = solve(p, SolverOptions(time_limit_s=3))
    assert out.plan is not None and validate_plan(p, out.plan).ok, out.reason
    assert lower_bound(p).lower_bound_epochs <= out.plan.mission_epochs


def test_a_plan_to_the_edge_of_the_range_is_inside_the_round_trip_set():
    from sarplan.solvers.bounds import round_trip_cells

    _, p = make_problem(1, **_kw(ret="base", trt_s=1000))
    table = robot_home(p, p.robots[0])
    far = int(np.nanargmax(np.where(np.isfinite(table.steps), table.steps, -1)))
    out_legs, here = [], p.robots[0].start_cell
    path = [far] + table.path(far)  # far -> ... -> depot; drive it backwards to reach far
    for cell in reversed(path[:-1]):
        out_legs.append((here, cell, int(p.costs[p.robots[0].profile].epochs[p.costs[p.robots[0].profile].index[(here, cell)]])))
        here = cell
    info = SolveInfo(Status.FEASIBLE, "test", None, 0.0)
    probe = assemble_plan(replace(p, required_cells=p.n_explorable), [out_legs], info, trim=False)
    spent = probe.routes[0].energy_J
    tight = replace(p, robots=(replace(p.robots[0], battery_J=spent + p.robots[0].reserve_J + 1.0),),
                    required_cells=int((probe.explored_epoch >= 0).sum()))
    plan = replace(assemble_plan(tight, [out_legs], info, trim=False), n_explorable=p.basis_cells)
    assert plan.routes[0].end_cell in p.depots and validate_plan(tight, plan).valid
    assert plan.explored_epoch[far] >= 0
    assert round_trip_cells(tight, tight.horizon_epochs)[far]


def test_coverage_bound_counts_only_round_trip_cells():
    from sarplan.solvers.bounds import round_trip_cells

    # with swaps no battery term bounds the coverage: only the round trips on a full battery do
    _, p = make_problem(1, **_kw(battery_J=1200.0, trt_s=1000, ret={"to": "base", "swap_s": 30}))
    mask = round_trip_cells(p, p.horizon_epochs) & p.grid.explorable
    assert mask.sum() < p.n_explorable
    assert lower_bound(p).ub_coverage.max() <= mask.sum()


def test_battery_check_refuses_a_route_away_from_the_depots():
    from sarplan.solvers.timeline import battery_ok

    _, p = make_problem(1, **_kw(trt_s=400))
    _, q = make_problem(1, **_kw(trt_s=400, ret={"to": "stay"}))
    plan = solve(p, SolverOptions(time_limit_s=2)).plan
    away = replace(p, depots=(p.robots[0].start_cell,))
    assert plan.routes[0].end_cell != p.robots[0].start_cell
    assert battery_ok(p, plan) and not battery_ok(away, plan)


def test_robots_back_after_trt_are_not_within_trt_anywhere():
    # one meaning of "within TRT" for the sizer, the summary and the file check: ERR met and
    # every robot back at a depot by TRT (Plan.done_by)
    from sarplan.fleet import FleetSizeResult
    from sarplan.report import _fleet_entry

    _, p, out = _solve(ret="base", trt_s=400)
    plan = out.plan
    assert plan.end > plan.mission_epochs  # the way home takes time after ERR is met
    on_time = _fleet_entry(FleetSizeResult(1, p, out), p.epoch_s, plan.end, p.required_cells)
    late = _fleet_entry(FleetSizeResult(1, p, out), p.epoch_s, plan.end - 1, p.required_cells)
    assert on_time["meets_trt"] and not late["meets_trt"]
    assert plan.mission_epochs <= plan.end - 1  # ERR itself is met in time: only the return is late


def test_robots_power_down_by_default_in_continuous_timing_only():
    # real time: a robot that is done powers down unless the mission says otherwise; the paper's
    # epoch model keeps every robot powered to the end, as the paper charges it
    cont = {"timing": "continuous", "conventions": {"start_explored": False}}
    _, real = make_problem(3, **cont)
    _, kept = make_problem(3, **cont, **{"return": {"to": "stay", "power_down": False}})
    _, paper = make_problem(3)
    assert real.power_down and not kept.power_down and not paper.power_down
    out = solve(real, SolverOptions(work_limit=2000, energy_tiebreak=False))
    assert validate_plan(real, out.plan).valid
    assert all(r.off_epoch is not None for r in out.plan.routes)
    assert min(r.off_epoch for r in out.plan.routes) < out.plan.mission_epochs  # one is done early and pays less
    missing = replace(out.plan, routes=tuple(replace(r, off_epoch=None) for r in out.plan.routes))
    assert any("off_epoch" in e and "missing" in e for e in validate_plan(real, missing).errors)


def test_start_time_gives_clock_times_in_the_answer_and_the_kml(tmp_path, no_plots):
    # with the mission's wall-clock start, the return line reads as a commander's clock and the
    # KML track starts then (not at the nominal 2000-01-01)
    import re
    from datetime import datetime, timedelta

    data = mission_dict(**_kw(battery_J=SMALL_J, trt_s=1000, ret={"to": "base", "swap_s": 30}))
    data["area"]["centre"] = {"lat": 41.40, "lon": 2.15}
    data["start_time"] = "2026-12-15T18:00:00+01:00"
    mission = _write(tmp_path, "m.yaml", data)
    out = tmp_path / "out"
    res = _run("plan", mission, "--out", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads((out / "plan.json").read_text())
    back = datetime.fromisoformat(data["start_time"]) + timedelta(
        seconds=doc["plan"]["end_epochs"] * doc["summary"]["step_s"])
    line = next(x for x in res.stdout.splitlines() if x.startswith("Back at a depot by"))
    assert f"by {doc['plan']['end_epochs']} epochs ({back:%H:%M})" in line and "(TRT 100 epochs (18:16))" in line
    whens = re.findall(r"<(?:gx:)?when>([^<]+)</(?:gx:)?when>", (out / "mission.kml").read_text())
    assert whens and datetime.fromisoformat(whens[0]) == datetime.fromisoformat(data["start_time"])
    bad = dict(data, start_time="2026-12-15T18:00:00")  # no UTC offset: which 18:00?
    res = _run("plan", _write(tmp_path, "bad.yaml", bad))
    assert res.returncode == 2 and "start_time" in res.stderr and "Traceback" not in res.stderr


def test_a_best_effort_late_only_for_the_way_home_says_so():
    from sarplan.cli import _late

    assert _late({"meets_trt": False, "mission_time_s": 2348.0}, 2400.0) == \
        ", but the robots are back at a depot only after the TRT of 2400 s"
    assert _late({"meets_trt": False, "mission_time_s": 2500.0}, 2400.0) == " > TRT 2400 s"
    assert _late({"meets_trt": True, "mission_time_s": 2348.0}, 2400.0) == ""


def test_return_lines_are_printed_for_a_best_effort_too(capsys):
    # with no answer, the plan shown is the best effort: its way home is printed all the same
    from types import SimpleNamespace

    from sarplan.cli import _print_return
    from sarplan.fleet import FleetSizeResult
    from sarplan.report import return_facts

    m, p, out = _solve(ret="base", trt_s=400)
    entry = FleetSizeResult(1, p, out)
    result = SimpleNamespace(answer=None, chosen=entry, mission=m)
    _print_return(result, return_facts(result))
    text = capsys.readouterr().out
    assert "Back at a depot by" in text and "wheeled-1: turns for home at" in text


@pytest.mark.parametrize("profile, battery_J", [("wheeled", SMALL_J), ("quadruped", 60_000.0)])
def test_a_robot_out_of_link_goes_home_to_swap_before_its_point_of_no_return(profile, battery_J):
    """Its link drops before its planned swap and stays down: it cannot be given tasks, so it holds,
    and its failsafe takes it home to swap once its point of no return is near (without it, it runs
    flat where it holds; a quadruped must not lie down on the way)."""
    from sarplan.execution import Executor
    from sarplan.execution.events import Event

    kw = _kw(battery_J=battery_J, trt_s=1000, ret={"to": "base", "swap_s": 30})
    kw["fleet"][0]["profile"] = profile
    kw.update(timing="continuous", conventions={"start_explored": False})
    kw.pop("trt_s")
    m, p = make_problem(1, trt_s=2500, **kw)
    plan = solve(p, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    swap = next(g for g in plan.routes[0].legs if g.swap)
    down_s = max(0.0, swap.start_epoch * p.epoch_s - 120.0)  # well before it turns for home
    ex = Executor(p, plan, m, replan_options=SolverOptions(work_limit=2000, energy_tiebreak=False))
    ex.advance(plan.end * p.epoch_s + 1500.0, [Event(time_s=down_s, kind="link_lost", robot=p.robots[0].robot_id,
                                                     until_s=plan.end * p.epoch_s + 1500.0)])
    r = ex.robots[0]
    kinds = [e["kind"] for e in ex.events]
    assert r.status == "available" and "failsafe_home" in kinds, (r.status, kinds)
    state, battery = np.array(ex.trace["state"]), np.array(ex.trace["battery_J"])
    first = np.flatnonzero(state == "swap")
    assert first.size and np.array(ex.trace["time_s"])[first[0]] > down_s
    assert battery.min() >= p.robots[0].reserve_J * 0.9 and r.cell in p.depots


def test_a_quadruped_on_its_failsafe_way_home_does_not_lie_down_between_moves():
    """Out of link, a robot on its failsafe's way home follows its tasks: a legged one stays up for a
    move due within its break-even time (it lay down for good when only a commandable robot's next
    task counted)."""
    from sarplan.execution import Executor
    from sarplan.execution.executor import Task

    kw = _kw(battery_J=60_000.0, trt_s=1000, ret={"to": "base", "swap_s": 30})
    kw["fleet"][0]["profile"] = "quadruped"
    kw.update(timing="continuous", conventions={"start_explored": False})
    kw.pop("trt_s")
    m, p = make_problem(1, trt_s=2500, **kw)
    plan = solve(p, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    ex = Executor(p, plan, m, replan_options=SolverOptions(work_limit=2000, energy_tiebreak=False))
    r = ex.robots[0]
    r.tasks.clear()
    r.tasks.append(Task(r.cell, r.cell + 1, ex.t + 1.0, 10.0))
    r.link_down_until = ex.t + 1e6
    assert r.model.pose is not None and r.model.pose.break_even_s > 1.0
    ex._pose(r, ex.dt)
    assert r.pose == "to_down"  # held out of link, its tasks are not its own to follow
    r.pose, r.failsafe = "up", True
    ex._pose(r, ex.dt)
    assert r.pose == "up"


def test_an_obstacle_on_the_only_depot_stops_robots_short_of_it_and_says_why():
    """An obstacle blocks the depot while the robot is out: the replan says no robot can be brought back,
    and the robot neither drives into the blocked cell nor swaps there (it did both)."""
    from sarplan.execution import Executor
    from sarplan.execution.events import Event

    kw = _kw(battery_J=SMALL_J, trt_s=1000, ret={"to": "base", "swap_s": 30})
    kw.update(timing="continuous", conventions={"start_explored": False})
    kw.pop("trt_s")
    m, p = make_problem(1, trt_s=2500, **kw)
    plan = solve(p, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    swap = next(g for g in plan.routes[0].legs if g.swap)
    (depot,) = p.depots
    when = swap.start_epoch * p.epoch_s - 60.0
    ex = Executor(p, plan, m, replan_options=SolverOptions(work_limit=2000, energy_tiebreak=False))
    ex.advance(plan.end * p.epoch_s + 60.0, [Event(time_s=when, kind="obstacle", cell=p.grid.row_col(depot),
                                                   size_m=1.0)])
    entry = next(e for e in ex.replans if e["trigger"].startswith("obstacle"))
    assert entry["status"] == "infeasible" and "every depot is blocked" in entry["message"]
    t, cell, state = (np.array(ex.trace[k]) for k in ("time_s", "cell", "state"))
    after = t > when + 1.0
    assert after.any() and not np.any(cell[after] == depot) and "swap" not in set(state[after])
