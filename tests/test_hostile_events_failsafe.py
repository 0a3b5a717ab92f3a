"""Hostile event files for what the failsafe and the replans read (docs/execution.md): a clear error
naming the file, field and reason, exit code 2, no traceback."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from conftest import EXAMPLES, sarplan_in_process
from sarplan.errors import InputError
from sarplan.execution.events import check_against, parse_events

MISSION = EXAMPLES / "paper-50m-wheeled.yaml"


@pytest.fixture(scope="module")
def plan_path(tmp_path_factory):
    from conftest import plan_file

    out = tmp_path_factory.mktemp("plan")
    plan_file(MISSION, out, work_limit=200)
    return out / "plan.json"


@pytest.mark.parametrize("events, field, words", [
    ([{"time_s": 5, "kind": "obstacle_cleared", "cell": [2, 2]}], "events.0.cell", "no obstacle event at cell [2, 2]"),
    ([{"time_s": 9, "kind": "obstacle", "cell": [2, 2], "size_m": 1.0},
      {"time_s": 5, "kind": "obstacle_cleared", "cell": [2, 2]}], "events.1.cell", "before time_s 5"),
    ([{"time_s": 5, "kind": "obstacle", "cell": [2, 2], "size_m": 1.0},
      {"time_s": 5, "kind": "obstacle_cleared", "cell": [2, 2]}], "events.1.cell", "before time_s 5"),
    ([{"time_s": 5, "kind": "obstacle_cleared", "cell": [9, 2]}], "events.0.cell", "outside the 5 x 5 grid"),
    ([{"time_s": 5, "kind": "obstacle_cleared", "cell": [2, 2, 2]}], "events.0.cell", ""),
    ([{"time_s": 5, "kind": "obstacle_cleared"}], "events.0", "an obstacle_cleared event needs 'cell'"),
    ([{"time_s": 5, "kind": "obstacle", "cell": [2, 2]}], "events.0", "an obstacle event needs 'size_m'"),
    ([{"time_s": 5, "kind": "obstacle", "cell": [2, 2], "size_m": 1.0, "until_s": 50}], "events.0",
     "'until_s' is not a field of an obstacle event"),
    ([{"time_s": 5, "kind": "link_lost", "robot": "wheeled-1", "until_s": 50, "cell": [1, 1]}], "events.0",
     "'cell' is not a field of a link_lost event"),
    ([{"time_s": 5, "kind": "link_lost", "robot": "wheeled-1", "until_s": float("nan")}], "events.0.until_s", ""),
    ([{"time_s": 5, "kind": "link_lost", "robot": "wheeled-1", "until_s": 1e12}], "events.0.until_s", ""),
    ([{"time_s": 5, "kind": "link_lost", "robot": "wheeled-9", "until_s": 50}], "events.0.robot", "not in the plan's fleet"),
    ([{"time_s": 5, "kind": "obstacle_cleared", "cell": [2, "x"]}], "events.0.cell.1", ""),
])
def test_bad_events_exit_2_naming_file_and_field(tmp_path, plan_path, events, field, words):
    path = tmp_path / "ev.yaml"
    path.write_text(yaml.safe_dump({"events": events}))
    res = sarplan_in_process("simulate", MISSION, "--plan", plan_path, "--events", path, "--nominal", "--quiet")
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert f"{path}: field '{field}'" in res.stderr and words in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


def test_a_cell_the_terrain_blocks_cannot_be_cleared():
    events = parse_events({"events": [{"time_s": 1, "kind": "obstacle", "cell": [1, 1], "size_m": 1.0},
                                      {"time_s": 5, "kind": "obstacle_cleared", "cell": [1, 1]}]})
    blocked = np.zeros((5, 5), dtype=bool)
    check_against(events, ["wheeled-1"], 5, 5, "ev.yaml", blocked)  # an obstacle's obstacle: fine
    blocked[1, 1] = True
    with pytest.raises(InputError, match=r"ev.yaml: field 'events.1.cell': cell \[1, 1\] is blocked by the terrain"):
        check_against(events, ["wheeled-1"], 5, 5, "ev.yaml", blocked)


def test_an_obstacle_cleared_in_a_run_replans(tmp_path, plan_path):
    """The event file's obstacle_cleared is applied in a run: the cell is free again and replanned."""
    import json

    path = tmp_path / "ev.yaml"
    path.write_text(yaml.safe_dump({"events": [{"time_s": 5, "kind": "obstacle", "cell": [2, 2], "size_m": 1.0},
                                               {"time_s": 15, "kind": "obstacle_cleared", "cell": [2, 2]}]}))
    res = sarplan_in_process("simulate", MISSION, "--plan", plan_path, "--events", path, "--nominal", "--quiet",
                             "--json")
    assert res.returncode == 0, res.stderr
    run = json.loads(res.stdout)["runs"][0]
    triggers = [rp["trigger"] for rp in run["replans"]]
    assert "obstacle at cell [2, 2]" in triggers and "obstacle cleared at cell [2, 2]" in triggers
    assert run["completion_s"] is not None


@pytest.mark.parametrize("event, words", [
    ({"time_s": 1, "kind": "link_lost", "robot": "wheeled-7", "until_s": 9}, "event: field 'robot': robot 'wheeled-7'"),
    ({"time_s": 1, "kind": "obstacle_cleared", "cell": [5, 0]}, "event: field 'cell': cell [5, 0] is outside"),
    ({"time_s": 1, "kind": "obstacle", "cell": [0, 12], "size_m": 1.0}, "event: field 'cell': cell [0, 12] is outside"),
])
def test_an_event_fed_to_the_executor_is_checked(event, words):
    """A fleet manager's events (``Executor.on_event``) are checked as an event file's are: InputError."""
    from conftest import make_problem
    from sarplan.execution import Executor
    from sarplan.solvers import SolverOptions, solve

    m, p = make_problem(4)
    ex = Executor(p, solve(p, SolverOptions(work_limit=200)).plan, m)
    with pytest.raises(InputError, match=re.escape(words)):
        ex.on_event(parse_events({"events": [event]}).events[0])
    assert not ex.events  # nothing applied
