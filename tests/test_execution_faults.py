"""Random fault rates (the mission's or the event file's ``faults``) and ``sarplan plan --robust``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from sarplan.execution.batch import SimJob, run_many, simulate_run
from sarplan.execution.faults import draw_events
from sarplan.mission.schema import FaultRates

from conftest import EXAMPLES, make_problem, plan_file, sarplan_in_process

PAPER = EXAMPLES / "paper-50m-wheeled.yaml"


def _mission_file(tmp_path, faults=None, name="m.yaml", **changes):
    data = yaml.safe_load(PAPER.read_text()) | changes
    if faults is not None:
        data["faults"] = faults
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def test_draws_repeat_for_a_seed_and_follow_the_rates():
    _, problem = make_problem(3)
    ids = [r.robot_id for r in problem.robots]
    rates = FaultRates(robot_loss_per_h=3600.0, drain_percent=(10, 20), link_loss_per_h=360.0, link_loss_s=(5, 8),
                       obstacle_per_h=120.0, obstacle_size_m=(0.5, 0.6))
    a = draw_events(rates, ids, problem.grid, 600.0, seed=4)
    assert a == draw_events(rates, ids, problem.grid, 600.0, seed=4)
    assert a != draw_events(rates, ids, problem.grid, 600.0, seed=5)
    kinds = [e.kind for e in a]
    assert sorted(e.robot for e in a if e.kind == "robot_lost") == sorted(ids)  # one loss each, a second on average
    drains = [e.percent for e in a if e.kind == "battery_drain"]
    assert len(drains) == 3 and all(10 <= p <= 20 for p in drains)
    links = [e for e in a if e.kind == "link_lost"]
    assert links and all(5 <= e.until_s - e.time_s <= 8 for e in links)
    for rid in ids:  # a link loss starts after the previous one ended
        mine = [e for e in links if e.robot == rid]
        assert all(b.time_s >= x.until_s for x, b in zip(mine, mine[1:]))
    obstacles = [e for e in a if e.kind == "obstacle"]
    assert 5 <= len(obstacles) <= 45  # 20 expected in 10 minutes at 120 an hour
    assert all(problem.grid.explorable[problem.grid.cell_of(*e.cell)] and 0.5 <= e.size_m <= 0.6 for e in obstacles)
    assert kinds.count("robot_lost") == 3 and all(x.time_s <= y.time_s for x, y in zip(a, a[1:]))
    assert draw_events(FaultRates(), ids, problem.grid, 600.0, seed=4) == []  # no rates, no faults


def test_the_mission_rates_fault_the_runs(tmp_path):
    result, _ = plan_file(PAPER, tmp_path / "p", work_limit=2000)
    assert result.feasible
    plan_json = (tmp_path / "p" / "plan.json").read_text()
    lossy = _mission_file(tmp_path, {"robot_loss_per_h": 60.0})
    calm = _mission_file(tmp_path, {"robot_loss_per_h": 0.0}, "calm.yaml")
    runs = [simulate_run(SimJob(str(path), plan_json, None, seed=s, run=s, nominal=True))
            for path in (lossy, calm) for s in range(4)]
    assert all("error" not in r for r in runs)
    lost = [len(r["robots_lost"]) for r in runs]
    assert sum(lost[:4]) > 0 and sum(lost[4:]) == 0
    # the event file's rates replace the mission's
    quiet = simulate_run(SimJob(str(lossy), plan_json, {"faults": {"robot_loss_per_h": 0}}, seed=1, nominal=True))
    assert quiet["robots_lost"] == []


@pytest.mark.parametrize("where, field", [("mission", "faults.drain_percent"), ("events", "faults.link_loss_s"),
                                          ("mission", "faults.robot_loss_per_h"), ("events", "faults.obstacles")])
def test_bad_fault_rates_are_exit_2_naming_the_file_and_field(tmp_path, where, field):
    bad = {"faults.drain_percent": {"drain_percent": [30, 10]}, "faults.link_loss_s": {"link_loss_s": [5]},
           "faults.robot_loss_per_h": {"robot_loss_per_h": -1}, "faults.obstacles": {"obstacles": 1}}[field]
    if where == "mission":
        path = _mission_file(tmp_path, bad)
        r = sarplan_in_process("simulate", path, "--nominal")
    else:
        path = tmp_path / "events.yaml"
        path.write_text(yaml.safe_dump({"faults": bad}))
        r = sarplan_in_process("simulate", PAPER, "--events", path, "--nominal")
    assert r.returncode == 2, r.stderr
    assert str(path) in r.stderr and f"field '{field}" in r.stderr and "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def lossy(tmp_path_factory):
    """The paper's mission losing robots at 20 an hour."""
    return _mission_file(tmp_path_factory.mktemp("lossy"), {"robot_loss_per_h": 20.0})


def test_robust_fleet_takes_one_more_robot_when_robots_are_lost(tmp_path, lossy, serial_runs):
    """Nominal: 3 robots (the paper's answer). Losing robots at 20 an hour, 3 meet ERR within TRT in
    only 60 % of 10 runs, 4 in 80 % (seeded, deterministic work limit); without losses 3 suffice."""
    r = sarplan_in_process("plan", lossy, "--robust", 80, "--runs", 10, "--work-limit", 2000, "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    rob = s["robust"]
    assert s["fleet_size"] == 3 and rob["fleet_size"] == 4 and rob["robots"][:3] == s["robots"]
    shares = {e["fleet_size"]: e["p_meets_trt"] for e in rob["sizes"]}
    assert shares[3] < 0.8 <= shares[4]
    calm = _mission_file(tmp_path, {"robot_loss_per_h": 0.0}, "calm.yaml")
    r = sarplan_in_process("plan", calm, "--robust", 80, "--runs", 10, "--work-limit", 2000, "--json", "--quiet")
    assert r.returncode == 0 and json.loads(r.stdout)["robust"]["fleet_size"] == 3


def test_no_robust_fleet_up_to_tfs_is_said_exit_3(tmp_path):
    """The command itself (a real process): with robots lost at once (3600 an hour) no fleet up to
    TFS (the nominal 3) meets ERR within TRT in 100 % of the runs: said, exit 3."""
    small = _mission_file(tmp_path, {"robot_loss_per_h": 3600.0}, "small.yaml", tfs=3)
    r = _cli("plan", small, "--robust", 100, "--runs", 1, "--work-limit", 2000, "--quiet")
    assert r.returncode == 3 and "Robust:" in r.stdout and "no fleet up to TFS" in r.stdout, r.stdout + r.stderr
    assert "Traceback" not in r.stderr


def test_robust_runs_are_the_batch_runs_of_the_same_seeds(lossy):
    """The shares are those of run_many on the same jobs: the same numbers for the same seeds."""
    from dataclasses import replace

    from sarplan.execution.robust import robust_fleet
    from sarplan.fleet import options_of, plan_mission
    from sarplan.mission import load_mission
    from sarplan.report import plan_document

    mission = load_mission(lossy)
    options = replace(options_of(mission), work_limit=2000)
    nominal = plan_mission(mission, options)
    res = robust_fleet(str(lossy), nominal, options, 25.0, 4, seed=7, workers=1)  # 25 %: the first size may do
    jobs = [SimJob(str(lossy), json.dumps(plan_document(nominal)), None, 7 + i, i, work_limit=2000) for i in range(4)]
    direct = run_many(jobs, workers=1)
    assert res.sizes[0]["p_meets_trt"] == np.mean([s["meets_trt"] for s in direct])


def test_robust_option_is_checked(tmp_path):
    for args in (["--robust", "0"], ["--robust", "101"], ["--robust", "90", "--runs", "0"]):
        r = sarplan_in_process("plan", PAPER, *args)
        assert r.returncode == 2 and args[-2] in r.stderr and "Traceback" not in r.stderr
