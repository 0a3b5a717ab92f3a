"""What the exact solvers prove: relaxations prove infeasibility, plans pass the re-check.

Regression tests for cases where a model stricter than the real rules would claim a
fleet cannot do what it can.
"""

import json
import subprocess
import sys

import pytest

from conftest import make_problem, sarplan_in_process
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.milp import build_cover_model
from sarplan.solvers.backend import solve_milp
from sarplan.types import Status
from sarplan.validate import validate_plan

SMALL_BATTERY = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1300}}]


def test_binding_battery_milp_does_not_claim_false_infeasibility():
    # a 1 x 5 corridor, two robots, tiny batteries, start explored: 4 epochs is possible
    _, p = make_problem(2, horizon=12, area={"width_m": 50, "height_m": 10}, err_percent=100,
                        fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1000}}],
                        conventions={"moves": "paper", "start_explored": True})
    cm = build_cover_model(p, 4, minimise_energy=False)
    assert not cm.aggregated  # the battery can bind: robots are modelled one by one
    res = solve_milp(cm.model, "highs", 20)
    assert res.status == "optimal" and res.x is not None  # found, not merely "not proven infeasible"
    # the model does prove what is impossible: 3 epochs cannot cover five cells from one end
    assert solve_milp(build_cover_model(p, 3, minimise_energy=False).model, "highs", 20).status == "infeasible"


def test_milp_path_with_binding_battery_finds_a_valid_optimum(monkeypatch):
    _, p = make_problem(2, horizon=10, area={"width_m": 30, "height_m": 30}, fleet=SMALL_BATTERY)
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **k: None)
    out = solve(p, SolverOptions(energy_tiebreak=False, time_limit_s=30))
    assert out.status is Status.OPTIMAL and out.plan.mission_epochs == out.lower_bound_epochs == 4
    assert validate_plan(p, out.plan).ok


@pytest.mark.parametrize("horizon", [5, 20])
def test_paper_rp_battery_lasts_the_mission_not_the_horizon(horizon):
    _, p = make_problem(2, horizon=horizon, area={"width_m": 30, "height_m": 30}, fleet=SMALL_BATTERY)
    out = solve(p, SolverOptions(method="rp", time_limit_s=30))
    assert out.status is Status.OPTIMAL and out.plan.mission_epochs == 4
    assert validate_plan(p, out.plan).ok


def test_paper_rp_keeps_the_energy_to_return():
    _, p = make_problem(2, horizon=6, area={"width_m": 30, "height_m": 30}, fleet=SMALL_BATTERY,
                        battery={"reserve_percent": 0, "return_to_start": True})
    out = solve(p, SolverOptions(method="rp", time_limit_s=30))
    assert out.plan is not None, out.reason
    assert validate_plan(p, out.plan).ok
    fast = solve(p, SolverOptions(method="milp", time_limit_s=30))
    assert fast.plan.mission_epochs == out.plan.mission_epochs


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *args], capture_output=True, text=True)


def test_zero_epoch_plan_reports_the_start_cell(tmp_path, no_plots):
    f = tmp_path / "m.yaml"
    f.write_text("area: {width_m: 50, height_m: 50}\nerr_percent: 4\ntrt_s: 90\ntfs: 2\n"
                 "fleet: [{profile: wheeled, overrides: {max_speed_mps: 1.0}}]\n"
                 "start: {cell: [0, 0]}\nconventions: {start_explored: true}\n")
    r = sarplan_in_process("plan", f, "--out", tmp_path / "out", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["mission_epochs"] == 0
    rows = (tmp_path / "out" / "paths.csv").read_text().splitlines()
    assert rows[1].split(",")[3:6] == ["5.000", "5.000", "0"]


@pytest.mark.parametrize(
    "text, needle",
    [
        ("area: {width_m: 1.0e9, height_m: 1.0e9}\nerr_percent: 75\ntrt_s: 90\ntfs: 1\nfleet: [{profile: wheeled}]\n"
         "speed_mps: 0.4\n", "m.yaml: field 'area.width_m': "),
        ("timing: epochs\narea: {width_m: 50, height_m: 50}\nerr_percent: 75\ntrt_s: 5\ntfs: 1\nfleet: [{profile: wheeled}]\n"
         "speed_mps: 0.4\n", "m.yaml: field 'trt_s': 5 s is shorter than one epoch"),
    ],
)
def test_impossible_sizes_exit_2(tmp_path, text, needle):
    f = tmp_path / "m.yaml"
    f.write_text(text)
    r = sarplan_in_process("plan", f)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_plan_file_types_are_not_coerced(tmp_path):
    from conftest import EXAMPLES, plan_file

    ex = str(EXAMPLES / "paper-50m-wheeled.yaml")
    assert plan_file(ex, tmp_path)[0].feasible  # plan.json as `sarplan plan --out` writes it
    doc = json.loads((tmp_path / "plan.json").read_text())
    doc["plan"]["robots"][0]["legs"][0][4] = "no"
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    r = _cli("validate", ex, str(tmp_path / "bad.json"))
    assert r.returncode == 2 and str(tmp_path / "bad.json") in r.stderr and "plan.robots.0.legs.0.4" in r.stderr


@pytest.mark.parametrize("side, full_J, low_J, n_full, n_low", [(30, 1500, 500, 1, 2), (40, 2500, 700, 2, 1)])
def test_mixed_charge_bound_stays_below_the_exact_optimum(monkeypatch, side, full_J, low_J, n_full, n_low):
    from sarplan.solvers.bounds import lower_bound

    fleet = [{"profile": "wheeled", "count": n_full, "overrides": {"max_speed_mps": 1.0, "battery_J": full_J}},
             {"profile": "wheeled", "count": n_low, "overrides": {"max_speed_mps": 1.0, "battery_J": low_J}}]
    k = n_full + n_low
    _, p = make_problem(k, horizon=16, tfs=k, fleet=fleet, area={"width_m": side, "height_m": side})
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **kw: None)
    exact = solve(p, SolverOptions(method="milp", energy_tiebreak=False, time_limit_s=30))
    assert exact.status is Status.OPTIMAL and validate_plan(p, exact.plan).ok
    assert lower_bound(p).lower_bound_epochs <= exact.plan.mission_epochs
