"""A plan the tool calls feasible flies as planned when nothing goes wrong: bundled examples
(and physical-move variants of the paper's) planned, then flown nominally (no variation, no
event). No robot runs flat or below its reserve, each robot spends no more than its plan
(within the executor's tick rounding) and not much less, and ERR is met by TRT where the plan
says so (docs/execution.md, "Nominal flights")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sarplan.execution import Executor
from sarplan.execution.batch import SimJob, load_inputs
from sarplan.execution.model import ACCEL_MPS2, RobotModel
from sarplan.profiles import load_profile

from conftest import EXAMPLES, plan_file

OVER_TOL = 0.005  # executed energy at most 0.5 % above the plan's (ticks of 0.25 s, braking creep)
UNDER_TOL = 0.06  # and at most 6 % below it (ramps, the GO1 cheaper per metre above 1 m/s, waits lying down)
WORK = 2000  # deterministic planning (steps per search)

PHYSICAL = {"conventions": {"moves": "physical", "start_explored": False}}
CASES = {
    "paper-terrain-flat-wheeled": ("paper-terrain-flat-wheeled.yaml", None),
    "paper-terrain-tibidabo-wheeled": ("paper-terrain-tibidabo-wheeled.yaml", None),
    "depot-bays (GO1 at 1 m/s, swaps, one bay)": ("depot-bays.yaml", None),
    # the paper's 50 m missions with moves that take their real time (with `moves: paper` a
    # diagonal takes one epoch, faster than the robot goes: such plans run late, docs/execution.md)
    "paper-50m-quadruped, physical moves": ("paper-50m-quadruped.yaml", PHYSICAL),
    "paper-50m-quadruped at the GO1's 0.7 m/s": ("paper-50m-quadruped.yaml", {
        **PHYSICAL, "speed_mps": 0.7, "fleet": [{"profile": "quadruped"}]}),
    "paper-50m-wheeled, physical moves": ("paper-50m-wheeled.yaml", PHYSICAL),
    "paper-50m-wheeled-calibrated, continuous": ("paper-50m-wheeled.yaml", {
        "timing": "continuous", "conventions": {"start_explored": False}, "speed_mps": 0.4, "trt_s": 300,
        "fleet": [{"profile": "wheeled-calibrated"}]}),
    "paper-50m-quadruped, continuous": ("paper-50m-quadruped.yaml", {
        "timing": "continuous", "conventions": {"start_explored": False}}),
    "eixample-zones (terrain, zones, continuous)": ("eixample-zones.yaml", None),
    "eixample-collapsed (terrain, continuous)": ("eixample-collapsed.yaml", None),
}
def _mission_file(name: str, changes: dict | None, tmp_path: Path) -> Path:
    """The example, or a copy with top-level fields replaced (only examples that refer to no
    file of their own are changed)."""
    src = EXAMPLES / name
    if not changes:
        return src
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    if changes.get("timing") == "continuous" and "trt_epochs" in data:  # a continuous mission gives TRT in s
        data["trt_s"] = data.pop("trt_epochs") * data["epoch_s"]
    data.update(changes)
    out = tmp_path / name
    out.write_text(yaml.safe_dump(data), encoding="utf-8")
    return out


def _late_s(ex) -> float:
    """How late a nominal flight may run: a ramp up and down at the fastest commanded speed, and a tick."""
    return 2 * max(r.model.speed_mps for r in ex.robots) / ACCEL_MPS2 + ex.dt


def _end_s(problem, plan) -> float:
    """When the plan's last leg ends (after ERR, a return plan's robots still go home)."""
    return max(leg.start_epoch + leg.epochs for route in plan.routes for leg in route.legs) * problem.epoch_s


def _fly_nominal(path: Path, tmp_path: Path):
    """(problem, plan, summary of the plan file, executor flown to the plan's end plus ``_late_s``)."""
    _, doc = plan_file(path, tmp_path / "out", work_limit=WORK)
    assert doc["plan"] is not None and doc["summary"]["feasible"], doc["summary"].get("reason")
    mission, problem, plan, _ = load_inputs(SimJob(str(path), (tmp_path / "out" / "plan.json").read_text(),
                                                   nominal=True))
    ex = Executor(problem, plan, mission, {}, 0)
    ex.advance(_end_s(problem, plan) + _late_s(ex))
    return problem, plan, doc["summary"], ex


def _check(problem, plan, summary, ex) -> None:
    assert not [e for e in ex.events if e["kind"] == "battery_depleted"]
    assert not [r.rid for r in ex.robots if r.tasks or r.leg is not None or r.sensing >= 0], "flown late"
    tr = ex.trace
    robot, battery = np.array(tr["robot"]), np.array(tr["battery_J"])
    for spec, route, r in zip(problem.robots, plan.routes, ex.robots):
        assert r.status == "available", r.rid
        assert battery[robot == r.rid].min() >= spec.reserve_J - 1e-6, f"{r.rid} below its reserve"
        spent = spec.battery_J - r.battery_J + r.swapped_in_J
        planned = float(route.energy_J)
        base_W = problem.costs[r.key].base_epoch_J / problem.epoch_s  # powered on after the planned end
        over = planned * OVER_TOL + base_W * _late_s(ex)
        assert spent <= planned + over, f"{r.rid}: {spent:.1f} J flown, {planned:.1f} J planned"
        assert spent >= planned * (1 - UNDER_TOL), f"{r.rid}: {spent:.1f} J flown, {planned:.1f} J planned"
    trt_s = problem.trt_epochs * problem.epoch_s
    assert summary["mission_time_s"] <= trt_s + 1e-9  # the plan's claim ...
    done = ex.completion_s()
    assert done is not None and done <= trt_s + 1e-9  # ... holds in the flight


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_feasible_plan_flies_as_planned_when_nothing_goes_wrong(case, tmp_path):
    name, changes = CASES[case]
    _check(*_fly_nominal(_mission_file(name, changes, tmp_path), tmp_path))


BUNDLED = ("wheeled", "wheeled-calibrated", "quadruped")


@pytest.mark.parametrize("name", BUNDLED)
def test_a_robot_goes_faster_than_planned_only_where_it_costs_no_more_per_metre(name):
    profile = load_profile(name)
    p = profile.power_W
    for v_cmd in (0.4, 0.7, 1.0):
        model = RobotModel(profile, v_cmd)
        for grade in np.radians([-10.0, -3.0, 0.0, 3.0, 10.0]):
            planned = float(profile.speed_on_grade(np.array([grade]), v_cmd)[0])
            per_metre = lambda s: (model.motion_W(grade, s) + p.reception + p.idle) / s  # noqa: E731
            for v in (planned, 1.1 * planned, 1.25 * planned):
                got = model.thrifty(grade, v, v_cmd)
                assert got in (v, planned)
                assert per_metre(got) <= per_metre(planned) + 1e-9


def test_a_faster_gait_that_costs_more_per_metre_is_not_taken():
    go1 = load_profile("quadruped")
    steep = go1.model_copy(update={"motion": go1.motion.model_copy(
        update={"speed_table_mps_W": [(0.5, 53.26), (1.0, 142.95), (2.0, 900.0)]})})
    model = RobotModel(steep, 1.0)
    assert model.thrifty(0.0, 1.25, 1.0) == 1.0
    assert RobotModel(go1, 1.0).thrifty(0.0, 1.25, 1.0) == 1.25  # the GO1's own table: cheaper per metre


def test_walking_power_falls_to_zero_at_rest_below_the_speed_table():
    go1 = load_profile("quadruped")
    slowest = min(v for v, _ in go1.motion.speed_table_mps_W)
    v = np.array([0.05, 0.2, slowest])
    per_metre = go1.motion_power_W(np.zeros(3), v) / v
    assert np.allclose(per_metre, per_metre[-1])  # speeding up from rest costs no more per metre
    assert float(go1.motion_power_W(np.zeros(1), np.array([1e-6]))[0]) < 1e-3


def test_a_robot_standing_at_its_cell_pays_no_motion_power():
    from conftest import make_problem
    from sarplan.solvers import SolverOptions, solve

    mission, problem = make_problem(3, conventions={"moves": "physical", "start_explored": False})
    plan = solve(problem, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    ex = Executor(problem, plan, mission, {}, 0)
    r = ex.robots[0]
    r.tasks.clear()
    r.v = 1.0  # as a robot that arrived rolling on and is held at the centre
    ex.advance(ex.dt)
    mine = [p for p, who in zip(ex.trace["P_motion_W"], ex.trace["robot"]) if who == r.rid]
    assert mine == [0.0] and r.v == 0.0
