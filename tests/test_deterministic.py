"""Deterministic mode (``solver.work_limit``): the same mission gives the same plan whatever
the machine is doing, because searches stop on counted work, not on the clock."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import EXAMPLES, mission_dict
from sarplan.fleet import plan_mission
from sarplan.mission import parse_mission
from sarplan.report import plan_document
from sarplan.solvers import SolverOptions

TIMINGS = ("solve_time_s",)


def _strip_timings(value):
    """The document without the measured wall-clock times (the only fields allowed to differ)."""
    if isinstance(value, dict):
        return {k: _strip_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_strip_timings(v) for v in value]
    return value


def _busy(n: int):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


@pytest.mark.parametrize("case", ["large", "milp"])
def test_same_plan_on_an_idle_and_a_loaded_machine(case):
    if case == "large":  # 30 x 30 cells, diagonals of 2 epochs: the large-area planner ends above its
        # bound (165 against 163 epochs), after the multi-start and the local search
        d = mission_dict(area={"width_m": 300, "height_m": 300}, tfs=6, err_percent=90, trt_s=3000,
                         conventions={"moves": "physical"}, solver={"method": "large", "work_limit": 30})
    else:  # the battery-binding example's mission: the covering MILP decides
        d = mission_dict(tfs=5, fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1500}}],
                         solver={"work_limit": 40})
    m = parse_mission(d)
    from sarplan.fleet import options_of

    options = options_of(m)
    assert options.work_limit is not None
    idle = _strip_timings(plan_document(plan_mission(m, options)))
    hogs = _busy(3)
    try:
        loaded = _strip_timings(plan_document(plan_mission(m, options)))
    finally:
        for h in hogs:
            h.kill()
    assert idle["plan"] is not None
    if case == "large":
        assert idle["plan"]["status"] == "feasible"  # the search ran to its work limit, not to the bound
    assert json.dumps(idle, sort_keys=True) == json.dumps(loaded, sort_keys=True)


def test_cli_work_limit_gives_the_same_files(tmp_path):
    ex = str(EXAMPLES / "battery-binds-wheeled.yaml")
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", ex, "--work-limit", "40", "--out", str(out),
                            "--quiet"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        outs.append(out)
    for name in ("paths.csv", "coverage.csv"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes()
    docs = [_strip_timings(json.loads((o / "plan.json").read_text())) for o in outs]
    assert docs[0] == docs[1]


def test_work_limit_is_checked():
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(EXAMPLES / "paper-50m-wheeled.yaml"),
                        "--work-limit", "0"], capture_output=True, text=True)
    assert r.returncode == 2 and "--work-limit" in r.stderr
    from sarplan.errors import InputError

    with pytest.raises(InputError, match="solver.work_limit"):
        parse_mission(mission_dict(solver={"work_limit": 0}))


def test_the_work_limit_bounds_the_search():
    # one step of work: the first candidate of the large-area planner, no local search
    # rounds worth speaking of; thirty steps find a shorter plan (ERR 50 %: at 70 % and 90 % the
    # first candidate, the DARP-method one, is already as short as what thirty steps find)
    def epochs(work):
        d = mission_dict(area={"width_m": 300, "height_m": 300}, tfs=6, err_percent=50, trt_s=3000,
                         conventions={"moves": "physical"}, solver={"method": "large", "work_limit": work})
        m = parse_mission(d)
        from sarplan.fleet import options_of

        return plan_mission(m, options_of(m)).answer.outcome.plan.mission_epochs

    assert epochs(1) > epochs(30)


UNDECIDED = {"area": {"width_m": 40, "height_m": 40}, "err_percent": 80, "timing": "epochs", "trt_epochs": 12, "tfs": 3,
             "fleet": [{"profile": "wheeled", "count": 2, "overrides": {"max_speed_mps": 1.0, "battery_J": 1400}},
                       {"profile": "wheeled", "count": 1, "speed_mps": 0.5,
                        "overrides": {"max_speed_mps": 1.0, "battery_J": 1400}}],
             "conventions": {"moves": "physical"}}


def test_a_search_stopped_by_the_work_limit_says_so_not_a_time():
    # 3 robots, ERR 80 % of 4 x 4 cells, 1.4 kJ batteries: one step of work finds no plan and
    # proves nothing. The reason must name the work limit that stopped it, not the safety
    # cap's seconds (which were not spent, and would differ from run to run if measured).
    from sarplan.grid import build_grid
    from sarplan.problem import build_problem
    from sarplan.solvers import solve

    d = mission_dict(**UNDECIDED)
    d.pop("trt_s")
    m = parse_mission(d)
    p = build_problem(m, 3, build_grid(m)[0])
    out = solve(p, SolverOptions(time_limit_s=45, work_limit=1))
    assert out.plan is None and out.status.value == "time_limit"
    assert "work limit" in out.reason and " s;" not in out.reason, out.reason
    assert out.solve_time_s < 30


def test_cli_undecided_line_names_the_undecided_sizes_once(tmp_path):
    import yaml

    d = mission_dict(**UNDECIDED)
    d.pop("trt_s")
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(d))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(tmp_path / "m.yaml"), "--work-limit", "1",
                        "--quiet"], capture_output=True, text=True, env={**__import__("os").environ, "COLUMNS": "300"})
    assert r.returncode == 3, r.stderr
    (line,) = [x for x in r.stdout.splitlines() if x.startswith("Undecided")]
    assert line.lower().count("undecided") == 1, line
    assert "3 robots" in line
