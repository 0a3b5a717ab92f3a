"""`sarplan plan --json` carries the return facts the return lines print (docs/cli.md, docs/return.md):
when the robots are back, the least charge, the battery swaps and each robot's points of no return,
in plan.json's steps and cells, with seconds, [row, col] cells and clock times beside them."""

from __future__ import annotations

import json
from datetime import datetime, timedelta

import yaml

from conftest import mission_dict, sarplan_in_process

SMALL_J = 3500.0  # one wheeled robot explores at most 12 of the 25 cells on this battery: it must swap
START = "2026-12-15T18:00:00+01:00"


def _mission(tmp_path, ret=None, battery_J: float = SMALL_J, start_time: str | None = START, trt_s: float = 1000.0):
    d = mission_dict(tfs=1, trt_s=trt_s, conventions={"moves": "physical", "start_explored": False},
                     fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": battery_J}}])
    if ret is not None:
        d["return"] = ret
    if start_time is not None:
        d["area"]["centre"] = {"lat": 41.40, "lon": 2.15}
        d["start_time"] = start_time
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def _plan(tmp_path, mission, *extra):
    out = tmp_path / "out"
    res = sarplan_in_process("plan", mission, "--json", "--quiet", "--out", out, "--work-limit", 200, *extra)
    assert res.returncode in (0, 3), res.stderr
    return res, json.loads(res.stdout), json.loads((out / "plan.json").read_text())


def test_plan_json_carries_the_return_facts_of_plan_json(tmp_path, no_plots):
    res, s, doc = _plan(tmp_path, _mission(tmp_path, ret={"to": "base", "swap_s": 30}))
    assert res.returncode == 0
    facts, plan = s["return"], doc["plan"]
    step, cols = doc["summary"]["step_s"], doc["summary"]["grid"]["cols"]
    t0 = datetime.fromisoformat(START)
    assert facts["plan"] == "answer"
    assert facts["end_epochs"] == plan["end_epochs"] and facts["end_s"] == plan["end_epochs"] * step
    assert datetime.fromisoformat(facts["end_clock"]) == t0 + timedelta(seconds=facts["end_s"])
    assert datetime.fromisoformat(facts["trt_clock"]) == t0 + timedelta(seconds=s["trt_s"])
    assert facts["back_by_trt"] == (plan["end_epochs"] <= s["trt_epochs"])
    swap_legs = [r.get("swap_legs", []) for r in plan["robots"]]
    assert facts["swap_count"] == sum(map(len, swap_legs)) >= 1
    capacity = SMALL_J
    for fr, pr, legs in zip(facts["robots"], plan["robots"], swap_legs):
        assert fr["robot_id"] == pr["robot_id"] and fr["off_epoch"] == pr["off_epoch"]
        assert fr["swap_legs"] == legs
        assert [[w["epoch"], w["cell"]] for w in fr["swaps"]] == [[pr["legs"][i][0], pr["legs"][i][1]] for i in legs]
        assert fr["end_battery_J"] == pr["battery_J"][-1]
        assert abs(fr["end_charge_percent"] - 100 * pr["battery_J"][-1] / capacity) < 1e-9
        assert [[n["epoch"], n["cell"], n["latest_epoch"]] for n in fr["no_return"]] == pr["no_return"]
        for n in fr["no_return"]:
            assert n["cell_rc"] == list(divmod(n["cell"], cols)) and n["time_s"] == n["epoch"] * step
            assert n["too_late"] == (n["latest_epoch"] < n["epoch"])
            assert (n["latest_s"] is None) == n["too_late"]
    assert facts["min_charge_percent"] == min(r["end_charge_percent"] for r in facts["robots"])


def test_the_printed_return_lines_say_what_the_json_says(tmp_path, no_plots):
    """The text lines are rendered from the same facts: every point of no return printed is in the JSON."""
    mission = _mission(tmp_path, ret={"to": "base", "swap_s": 30}, start_time=None)
    _, s, _ = _plan(tmp_path, mission)
    text = sarplan_in_process("plan", mission, "--quiet", "--work-limit", 200).stdout
    facts = s["return"]
    assert facts["end_clock"] is None and facts["trt_clock"] is None
    line = next(x for x in text.splitlines() if x.startswith("Back at a depot by"))
    assert f"by {facts['end_epochs']} epochs" in line and f">= {facts['min_charge_percent']:.0f} % charge" in line
    assert f"after {facts['swap_count']} battery swap(s)" in line
    for r in facts["robots"]:
        turns = next(x for x in text.splitlines() if x.strip().startswith(f"{r['robot_id']}: turns for home"))
        for n in r["no_return"]:
            assert f"{n['epoch']} epochs in cell {n['cell_rc']} (leave by {n['latest_epoch']} epochs)" in turns


def test_no_return_object_without_a_return_section(tmp_path, no_plots):
    _, s, _ = _plan(tmp_path, _mission(tmp_path, battery_J=90000.0))
    assert "return" not in s


def test_a_best_effort_says_its_return_facts_are_the_best_efforts(tmp_path, no_plots):
    """No answer within TRT (the way home takes too long): the facts are of the plan shown, the best
    effort, and say so; its robots are back only after the TRT."""
    res, s, doc = _plan(tmp_path, _mission(tmp_path, ret="base", battery_J=90000.0, trt_s=180.0))
    assert res.returncode == 3 and not s["feasible"]
    facts = s["return"]
    assert facts["plan"] == "best_effort" and facts["end_epochs"] == doc["plan"]["end_epochs"]
    assert facts["back_by_trt"] is False and facts["end_epochs"] > s["trt_epochs"]
