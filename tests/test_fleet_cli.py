"""`sarplan plan` on a mixed fleet: the commander's answer, the table, --json, plan.json and its validation."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
import yaml

from conftest import EXAMPLES, plots_skipped, sarplan_in_process

WHEELED = {"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}
QUADRUPED = {"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}


def _run(*args, cwd):
    """``sarplan ARGS`` in ``cwd``, in this process (test_bad_fleet_input_exits_2... runs the command)."""
    return sarplan_in_process(*args, cwd=cwd)


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """The paper's 500 m mission with 2 wheeled robots and 2 quadrupeds available, planned once."""
    root = tmp_path_factory.mktemp("mixed")
    d = yaml.safe_load((EXAMPLES / "paper-500m-wheeled.yaml").read_text())
    d.update(name="mixed", tfs=4, fleet=[{**QUADRUPED, "count": 2}, {**WHEELED, "count": 2}])
    (root / "m.yaml").write_text(yaml.safe_dump(d))
    with plots_skipped():
        text = _run("plan", "m.yaml", "--out", "out", "--quiet", cwd=root)
    js = _run("plan", "m.yaml", "--json", "--quiet", cwd=root)
    return root, text, js


def test_commander_reads_which_robots_to_send(mixed):
    _, text, _ = mixed
    assert text.returncode == 0, text.stderr
    assert "send wheeled-1; ERR 70 % in 70 epochs = 700 s" in text.stdout
    assert "3 robot(s) in reserve" in text.stdout
    lines = text.stdout.splitlines()
    row = next(line for line in lines if "2 quadruped (quadruped-1, quadruped-2)" in line)
    assert "feasible *" in row
    assert any("1 quadruped (quadruped-1)" in line and "bound" in line for line in lines)
    assert text.stdout.index("send wheeled-1") < text.stdout.index("compositions (least robots")
    flat = " ".join(text.stdout.split())
    assert re.search(r"\d+ compositions: \d+ solved \(\d+ of them undecided\), \d+ ruled out by the bound", flat), flat


def test_json_has_the_same_content(mixed):
    root, _, js = mixed
    s = json.loads(js.stdout)
    c = s["composition"]
    assert c["answer"] == ["wheeled-1"] == s["robots"]
    rows = {tuple(r["robots"]): r for r in c["rows"]}
    assert rows[("quadruped-1", "quadruped-2")]["status"] == "feasible" and rows[("quadruped-1", "quadruped-2")]["pareto"]
    assert rows[("wheeled-1",)]["reserve"] == 3
    # "solved": every composition the planner searched, the undecided ones among them
    assert c["solved"] + c["ruled_out_by_bound"] + c["not_needed"] + c["not_reached"] == c["compositions"]
    assert 0 <= c["undecided"] <= c["solved"]
    saved = json.loads((root / "out" / "plan.json").read_text())
    assert saved["summary"]["composition"]["answer"] == ["wheeled-1"]


def test_plan_file_validates(mixed):
    root, _, _ = mixed
    r = _run("validate", "m.yaml", "out/plan.json", cwd=root)
    assert r.returncode == 0, r.stdout + r.stderr


def _tampered(root, name, change):
    doc = json.loads((root / "out" / "plan.json").read_text())
    change(doc["summary"]["composition"])
    (root / name).write_text(json.dumps(doc))
    return _run("validate", "m.yaml", name, cwd=root)


def _row(c, robots):
    return next(r for r in c["rows"] if r["robots"] == robots)


@pytest.mark.parametrize("change, says", [
    (lambda c: _row(c, ["wheeled-1"]).update(status="bound", mission_time_s=None, energy_J=None),
     "summary.composition.rows.1.status: 'bound', but the lower bound"),
    (lambda c: _row(c, ["quadruped-1"]).update(robots=["quadruped-2"]), "not the most charged robots"),
    (lambda c: _row(c, ["quadruped-1", "quadruped-2"]).update(pareto=False), "pareto false"),
    (lambda c: _row(c, ["quadruped-1"]).update(status="feasible", mission_time_s=100.0, energy_J=1.0, pareto=True),
     "also meets the goal"),
    (lambda c: _row(c, ["wheeled-1"]).update(reserve=0), "reserve"),
])
def test_validator_catches_false_composition_claims(mixed, change, says, tmp_path):
    root, _, _ = mixed
    r = _tampered(root, "bad.json", change)
    assert r.returncode == 1, r.stdout + r.stderr
    assert says in r.stdout + r.stderr


def test_bad_fleet_input_exits_2_naming_file_and_field(tmp_path):
    d = yaml.safe_load((EXAMPLES / "paper-500m-wheeled.yaml").read_text())
    d.update(tfs=1, fleet=[{**WHEELED, "robots": [{"name": "w", "charge_percent": 150}]}])
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(d))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", "bad.yaml"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600)  # the command itself: exit 2, no traceback
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "bad.yaml" in r.stderr and "fleet.0.robots.0.charge_percent" in r.stderr


def test_validator_checks_that_smaller_compositions_are_proven_impossible(tmp_path, no_plots):
    """A pool whose answer is three robots: drop a row ruled out by the bound and the proof has a hole."""
    from test_composition import POOLS

    (tmp_path / "m.yaml").write_text(yaml.safe_dump({**POOLS["monotone"], "name": "pool"}))
    assert _run("plan", "m.yaml", "--out", "out", "--quiet", cwd=tmp_path).returncode == 0
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    c = doc["summary"]["composition"]
    assert len(c["answer"]) == 3 and c["minimal_proven"]
    assert _run("validate", "m.yaml", "out/plan.json", cwd=tmp_path).returncode == 0
    c["rows"] = [r for r in c["rows"] if len(r["robots"]) != 2]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    r = _run("validate", "m.yaml", "bad.json", cwd=tmp_path)
    assert r.returncode == 1 and "minimal_proven: plan file says true, but the composition" in r.stdout + r.stderr


def test_out_of_time_leaves_compositions_not_reached_and_the_file_valid(tmp_path, no_plots):
    """A time limit too short for any composition's solve: not reached, not proven, still a valid plan file."""
    d = yaml.safe_load((EXAMPLES / "paper-500m-mixed.yaml").read_text())
    d["solver"] = {"time_limit_s": 0.05}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(d))
    r = _run("plan", "m.yaml", "--out", "out", "--json", "--quiet", cwd=tmp_path)
    assert r.returncode in (0, 3), r.stderr
    s = json.loads(r.stdout)
    c = s["composition"]
    assert c["not_reached"] > 0
    assert s["feasible"] and c["answer"] is not None  # the fleet sizes of the whole pool found one
    v = _run("validate", "m.yaml", "out/plan.json", cwd=tmp_path)
    assert v.returncode in (0, 3), v.stdout + v.stderr
