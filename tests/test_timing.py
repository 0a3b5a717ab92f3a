"""Continuous timing (docs/timing.md): moves take their real travel time, answers do not swing
with a time step, bounds hold for the unrounded times, and the validator re-checks the times."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from conftest import EXAMPLES
from sarplan.costs import arc_costs
from sarplan.errors import InputError
from sarplan.fleet import plan_mission
from sarplan.grid import build_grid
from sarplan.io import load_yaml
from sarplan.limits import STEPS_PER_QUICKEST_MOVE
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.profiles import load_profile
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.types import Grid
from sarplan.validate import validate_plan

DETERMINISTIC = {"work_limit": 2000, "time_limit_s": 120}


def continuous(**changes) -> dict:
    """A flat 50 m x 50 m area of 10 m cells, wheeled robots at 0.4 m/s, continuous timing."""
    d = {
        "area": {"width_m": 50, "height_m": 50, "cell_size_m": 10},
        "speed_mps": 0.4, "err_percent": 75, "trt_s": 400, "tfs": 4,
        "fleet": [{"profile": "wheeled"}], "battery": {"reserve_percent": 10},
        "solver": dict(DETERMINISTIC),
    }
    d.update(changes)
    return d


def answer(data: dict):
    """(fleet size, mission time in s, bound in s, status) of a mission's answer."""
    m = parse_mission(data)
    r = plan_mission(m)
    a = r.answer
    assert a is not None and validate_plan(a.problem, a.outcome.plan).ok
    step = m.step_s
    return a.fleet_size, a.outcome.plan.mission_epochs * step, a.outcome.lower_bound_epochs * step, a.outcome.status


def test_new_missions_plan_in_continuous_timing():
    m = parse_mission(continuous())
    assert m.continuous and m.cell_size_m == 10
    assert m.step_s == pytest.approx(10 / 0.4 / STEPS_PER_QUICKEST_MOVE)
    assert parse_mission(continuous(timing="epochs", trt_s=400, epoch_s=25)).step_s == 25


def test_paper_examples_keep_the_epoch_model():
    for path in EXAMPLES.glob("paper-*.yaml"):
        assert load_yaml(path, "mission")["timing"] == "epochs", path.name


@pytest.mark.parametrize("field, value, needle", [
    ("trt_epochs", 10, "trt_epochs counts epochs"),
    ("conventions", {"moves": "paper"}, "conventions.moves is the epoch model's"),
    ("solver", {"method": "milp"}, "solver.method 'milp' solves the epoch model"),
    ("planning_step_s", 40.0, "planning_step_s': 40 s is longer than the quickest move"),
])
def test_epoch_only_fields_are_refused_in_continuous_timing(field, value, needle):
    data = continuous(**{field: value})
    if field == "trt_epochs":
        del data["trt_s"]
    with pytest.raises(InputError, match=re.escape(needle)):
        parse_mission(data)


def test_planning_step_is_refused_in_epoch_timing():
    with pytest.raises(InputError, match="planning_step_s is continuous timing's step"):
        parse_mission(continuous(timing="epochs", planning_step_s=1.0))


def test_cli_refuses_an_epoch_field_in_a_continuous_mission(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("area: {width_m: 50, height_m: 50}\nerr_percent: 75\ntrt_epochs: 9\ntfs: 1\nfleet: [{profile: wheeled}]\n")
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(f)], capture_output=True, text=True)
    assert r.returncode == 2 and "m.yaml" in r.stderr and "trt_s" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("data", [continuous(), continuous(fleet=[{"profile": "quadruped"}], speed_mps=0.7, trt_s=200)],
                         ids=["wheeled", "quadruped"])
def test_halving_or_doubling_the_planning_step_keeps_the_answer(data):
    """Fleet size unchanged and mission time within 2 %: the step is a rounding, not a parameter."""
    m = parse_mission(data)
    ref = answer(data)
    for factor in (0.5, 2.0):
        got = answer({**data, "planning_step_s": m.step_s * factor})
        assert got[0] == ref[0], (factor, got, ref)
        assert abs(got[1] - ref[1]) <= 0.02 * ref[1], (factor, got, ref)


def test_the_reporting_step_changes_nothing():
    """epoch_s is only the step of the coverage table in continuous timing."""
    ref = answer(continuous())
    for epoch_s in (5.0, 20.0):
        assert answer(continuous(epoch_s=epoch_s)) == ref


def test_a_faster_robot_finishes_a_flat_mission_proportionally_sooner():
    """One robot, flat ground: twice the speed, half the mission time (up to a step per move)."""
    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}]
    slow = answer(continuous(tfs=1, trt_s=2000, speed_mps=0.3, fleet=fleet))
    fast = answer(continuous(tfs=1, trt_s=2000, speed_mps=0.6, fleet=fleet))
    assert slow[0] == fast[0] == 1
    assert fast[1] == pytest.approx(slow[1] / 2, rel=1.0 / STEPS_PER_QUICKEST_MOVE)
    # in epoch timing with 25 s epochs both take one epoch per move: the speed is worth nothing
    ep = {"timing": "epochs", "epoch_s": 25.0, "area": {"width_m": 50, "height_m": 50, "cell_size_m": 10}}
    assert answer(continuous(tfs=1, trt_s=2000, speed_mps=0.45, fleet=fleet, **ep))[1] == \
        answer(continuous(tfs=1, trt_s=2000, speed_mps=0.9, fleet=fleet, **ep))[1]


def _incline(grade_deg: float, rows: int = 1, cols: int = 6) -> Grid:
    """A plane rising eastwards at ``grade_deg``."""
    size = 10.0
    x = (np.arange(cols) + 0.5) * size
    z = np.tile(x * math.tan(math.radians(grade_deg)), (rows, 1))
    return Grid(rows, cols, size, z, np.zeros((rows, cols), bool))


def test_a_five_percent_slowdown_costs_five_percent_not_a_whole_epoch():
    """A motor limit that slows the robot by 5 % uphill makes the move 5 % longer (to the step)."""
    wheeled = load_profile("wheeled")
    theta = math.radians(3.0)
    v = 0.4
    need = float(wheeled.motion_power_W(np.array([theta]), np.array([0.95 * v]))[0])
    prof = wheeled.model_copy(update={"motor_power_W": need})
    flat, hill = _incline(0.0), _incline(3.0)
    step = 10 / v / STEPS_PER_QUICKEST_MOVE
    east = lambda c: int(c.epochs[c.index[(0, 1)]])  # noqa: E731
    c_flat = arc_costs(flat, prof, v, step, continuous=True)
    c_hill = arc_costs(hill, prof, v, step, continuous=True)
    expected = 1 / (0.95 * math.cos(theta))  # 5 % slower, and the slope is a little longer than its run
    assert east(c_hill) / east(c_flat) == pytest.approx(expected, abs=1.0 / STEPS_PER_QUICKEST_MOVE)
    assert float(c_hill.travel_s[c_hill.index[(0, 1)]]) / float(c_flat.travel_s[c_flat.index[(0, 1)]]) == \
        pytest.approx(expected, rel=1e-3)
    # the epoch model with cell = speed x epoch: the same slowdown doubles the move
    e_flat = arc_costs(flat, prof, v, 25.0)
    e_hill = arc_costs(hill, prof, v, 25.0)
    assert east(e_hill) == 2 * east(e_flat)


def test_exploring_pays_sensing_for_the_real_crossing_time():
    """Sensing and transmission are paid while the robot crosses a cell (cell / speed on the flat), plus the dwell."""
    prof = load_profile("wheeled")
    g = _incline(0.0, 3, 3)
    c = arc_costs(g, prof, 0.4, 0.25, continuous=True)
    p = prof.power_W
    assert c.explore_J == pytest.approx((p.sensing + p.transmission) * 10 / 0.4)
    dwell = prof.model_copy(update={"dwell_s": 5.0})
    d = arc_costs(g, dwell, 0.4, 0.25, continuous=True)
    assert d.explore_J == pytest.approx((p.sensing + p.transmission) * (10 / 0.4 + 5.0))
    a = d.index[(0, 1)]
    assert d.epochs[a] == c.epochs[a] + 20  # the 5 s scan stop at every cell reached, in 0.25 s steps


def test_dwell_lengthens_the_mission_by_the_stops():
    base = answer(continuous(tfs=1, trt_s=3000))
    stops = answer(continuous(tfs=1, trt_s=3000, fleet=[{"profile": "wheeled", "overrides": {"dwell_s": 4.0}}]))
    moves = 18  # 19 cells from an unexplored start: one wait in the start, 18 moves
    assert stops[1] - base[1] == pytest.approx(4.0 * moves, abs=2.0)


def test_bound_holds_for_the_unrounded_times():
    """A 1 x 8 corridor: one robot must drive 7 moves of real time; the bound is at most that and
    the plan is that rounded up to the step (at most a step per move more)."""
    m = parse_mission(continuous(area={"width_m": 80, "height_m": 10, "cell_size_m": 10}, err_percent=100, tfs=1,
                                 trt_s=1000, planning_step_s=0.3,
                                 fleet=[{"profile": "wheeled", "overrides": {"dwell_s": 0.3}}]))
    g, _ = build_grid(m)
    p = build_problem(m, 1, g)
    c = next(iter(p.costs.values()))
    real = 7 * float(c.travel_s[c.index[(0, 1)]]) + p.epoch_s  # the start explored by a one-step wait
    lb = lower_bound(p).lower_bound_epochs * p.epoch_s
    out = solve(p, SolverOptions(work_limit=500))
    plan_s = out.plan.mission_epochs * p.epoch_s
    assert lb <= real + 1e-9 <= plan_s <= real + 8 * p.epoch_s
    assert (plan_s - real) > 0  # 25.3 s moves on a 0.3 s step do not divide: the rounding is there
    assert validate_plan(p, out.plan).ok


def test_validator_catches_a_move_shorter_than_its_travel_time():
    """A cost table that rounds a move down (a planner bug) gives a plan the validator refuses."""
    m = parse_mission(continuous(tfs=1, trt_s=2000))
    g, _ = build_grid(m)
    p = build_problem(m, 1, g)
    out = solve(p, SolverOptions(work_limit=500))
    assert validate_plan(p, out.plan).ok
    key = p.robots[0].profile
    c = p.costs[key]
    broken = c.epochs.copy()
    moving = c.src != c.dst
    broken[moving] -= 2  # every move two steps quicker than its travel time allows
    bad = replace(p, costs={key: replace(c, epochs=broken)})
    plan = solve(bad, SolverOptions(work_limit=500)).plan
    rep = validate_plan(bad, plan)
    assert not rep.ok and any("rounded up" in e for e in rep.errors), rep.errors[:3]


def test_continuous_plan_file_speaks_seconds(tmp_path, no_plots):
    from conftest import sarplan_in_process

    f = tmp_path / "m.yaml"
    f.write_text("area: {width_m: 50, height_m: 50}\nerr_percent: 75\ntrt_s: 400\ntfs: 3\nspeed_mps: 0.4\n"
                 "fleet: [{profile: wheeled}]\nsolver: {work_limit: 500}\n")
    r = sarplan_in_process("plan", f, "--out", tmp_path / "o", "--json")
    assert r.returncode == 0, r.stderr
    import json

    s = json.loads(r.stdout)
    assert s["timing"] == "continuous" and s["step_s"] == pytest.approx(10 / 0.4 / STEPS_PER_QUICKEST_MOVE)
    assert s["mission_time_s"] == pytest.approx(s["mission_epochs"] * s["step_s"])
    assert s["lower_bound_s"] <= s["mission_time_s"] and s["gap_s"] == pytest.approx(s["mission_time_s"] - s["lower_bound_s"])
    rows = (tmp_path / "o" / "coverage.csv").read_text().splitlines()[1:]
    times = [float(x.split(",")[1]) for x in rows]
    assert times[-1] == pytest.approx(s["mission_time_s"])  # the mission end
    assert np.allclose(np.diff(times[:-1]), 10.0)  # every epoch_s (10 s) before it: a reporting step
    v = sarplan_in_process("validate", f, tmp_path / "o" / "plan.json")
    assert v.returncode == 0 and " s " in v.stdout, v.stdout + v.stderr


def test_progress_lines_read_times_as_the_mission_does(capsys):
    """The solve's progress lines give seconds in continuous timing and epochs in epoch timing,
    never raw planning steps."""
    from sarplan.cli import _Progress

    shown = _Progress(quiet=False, step_s=0.25)
    shown.solving(2, 10.0, 400, 300)
    line = capsys.readouterr().err
    assert "incumbent 100.0 s" in line and "bound 75.0 s" in line and "gap 25.0 %" in line
    shown = _Progress(quiet=False)
    shown.solving(1, 10.0, None, 7)
    line = capsys.readouterr().err
    assert "incumbent -" in line and "bound 7 epochs" in line


def test_heartbeat_names_no_fleet_size_that_is_not_being_solved():
    """After the last fleet size ends (writing outputs, say) the heartbeat claims no next size."""
    from types import SimpleNamespace

    from sarplan.cli import _Progress

    shown = _Progress(quiet=True, step_s=0.5)
    shown.solving(2, 1.0, 10, 8)
    assert "fleet size 2: still solving" in shown._heartbeat(5.0) and "bound 4.0 s" in shown._heartbeat(5.0)
    shown.size_done(2, SimpleNamespace())
    assert "fleet size" not in shown._heartbeat(6.0).replace("fleet size 2 done", "")


def test_continuous_robots_default_to_their_own_top_speed():
    # a mixed fleet with no speed_mps: in real time each robot drives at its profile's top
    # speed (1 m/s would be above the wheeled robot's 0.4 m/s and refuse the mission); in epoch
    # timing speed_mps still defaults to 1 m/s, the paper's cell-size rule
    from sarplan.mission import parse_mission
    from sarplan.profiles import load_profile

    data = {"area": {"width_m": 50, "height_m": 50}, "err_percent": 50, "trt_s": 600, "tfs": 2,
            "fleet": [{"profile": "wheeled", "count": 1}, {"profile": "quadruped", "count": 1}]}
    m = parse_mission(data)
    assert [r.speed_mps for r in m.fleet] == [load_profile("wheeled").max_speed_mps,
                                              load_profile("quadruped").max_speed_mps]
    paper = parse_mission({**data, "timing": "epochs", "fleet": [{"profile": "quadruped", "count": 2,
                                                                   "overrides": {"max_speed_mps": 1.0}}]})
    assert paper.cell_size_m == 1.0 * paper.spec.epoch_s and paper.fleet[0].speed_mps == 1.0


def test_progress_names_the_composition_that_ended(capsys):
    from types import SimpleNamespace

    from sarplan.cli import _Progress
    from sarplan.types import Status

    shown = _Progress(quiet=False)
    done = SimpleNamespace(status=Status.TIME_LIMIT, solve_time_s=1.2, method="bound+constructive")
    shown.size_done(3, done, robots=["rover-a", "dog-2", "dog-1"])
    shown.size_done(4, done)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].strip().startswith("fleet size 3 (rover-a, dog-2, dog-1): time_limit")
    assert lines[1].strip().startswith("fleet size 4: time_limit")
