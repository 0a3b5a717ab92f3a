"""Mission Execution: the executor flies plans, takes faults and replans (the issue's checks)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sarplan.execution import Executor, parse_events, replan_problem
from sarplan.execution.batch import SimJob, run_many
from sarplan.execution.model import ACCEL_MPS2, pose_of
from sarplan.profiles import load_profile
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound

from conftest import EXAMPLES, make_problem

DET = SolverOptions(work_limit=2000, energy_tiebreak=False)
ENERGY_TOL = 0.02  # executed energy within 2 % of the plan's (acceleration, no kinetic energy modelled)


CONTINUOUS = {"timing": "continuous", "conventions": {"start_explored": False}}


def _fly(k=3, events=(), until=300.0, continuous=False, **kw):
    mission, problem = make_problem(k, **(CONTINUOUS if continuous else {}))
    plan = solve(problem, DET).plan
    ex = Executor(problem, plan, mission, replan_options=DET, **kw)
    ex.advance(until, parse_events({"events": list(events)}).events)
    return mission, problem, plan, ex


def _series(ex, rid, col):
    tr = ex.trace
    mask = np.array(tr["robot"]) == rid
    return np.array(tr[col])[mask]


def test_no_faults_no_variation_matches_the_plan():
    # continuous timing: the plan's travel times are the real ones (in the paper's epoch model a
    # diagonal takes one epoch, faster than the wheeled robot's motor power allows)
    _, problem, plan, ex = _fly(until=200.0, continuous=True)
    step = problem.epoch_s
    late = 2 * ex.robots[0].model.speed_mps / ACCEL_MPS2 + ex.dt  # the ramps, caught up within a leg or two
    assert abs(ex.completion_s() - plan.mission_epochs * step) <= late
    times = ex.coverage_times()
    for s, planned in enumerate(plan.coverage):
        assert np.searchsorted(times, s * step + late, side="right") >= planned  # on time within the ramps
        assert np.searchsorted(times, s * step - late, side="right") <= planned  # not ahead of the plan either
    for route, r in zip(plan.routes, ex.robots):
        t, batt = _series(ex, r.rid, "time_s"), _series(ex, r.rid, "battery_J")
        at_end = batt[np.searchsorted(t, plan.mission_epochs * step - 1e-9)]
        spent = route.battery_J[0] - at_end
        assert abs(spent - route.energy_J) <= ENERGY_TOL * route.energy_J


def test_energy_from_the_power_series_equals_the_battery_drop():
    _, problem, plan, ex = _fly(events=[{"time_s": 12, "kind": "link_lost", "robot": "wheeled-1", "until_s": 30}])
    for spec, r in zip(problem.robots, ex.robots):
        power = _series(ex, r.rid, "P_total_W")
        parts = sum(_series(ex, r.rid, c) for c in ("P_rx_W", "P_tx_W", "P_sensing_W", "P_idle_W", "P_motion_W"))
        assert np.allclose(power, parts)
        assert np.isclose((power * ex.dt).sum(), spec.battery_J - r.battery_J, rtol=1e-9)


def test_no_cell_lost_or_counted_twice():
    _, problem, plan, ex = _fly(k=4, events=[{"time_s": 22, "kind": "robot_lost", "robot": "wheeled-2"}])
    counted = np.flatnonzero(ex.uploaded >= 0)
    assert len(ex.uploaded_by) == counted.size == ex.coverage_times().size
    delivered = [c for c, _, _ in ex.deliveries]
    assert len(delivered) == len(set(delivered)) == counted.size  # nobody sensed a cell already explored
    assert ex.completion_s() is not None
    explored = {c for r in ex.robots for c in np.flatnonzero(ex.sensed_at >= 0)}
    held = {c for r in ex.robots if r.status == "available" for c, _ in r.held}
    assert set(counted) | held == explored  # sensed data either reached the base or is still held


def test_lost_robot_cells_are_reassigned_or_reported_and_err_met_when_the_bound_allows():
    mission, problem, plan, ex = _fly(k=4, events=[{"time_s": 22, "kind": "robot_lost", "robot": "wheeled-2"}])
    lost = set(ex.lost_cells["wheeled-2"])
    assert lost
    rp = ex.replans[0]
    assert all(c in rp["owners"] or rp["unassigned"].get(c) for c in lost)
    assert all(rp["owners"][c] != "wheeled-2" for c in lost if c in rp["owners"])
    # the bound on the replanned problem says the three left can make it: then they must
    _, p4 = make_problem(4)
    ex2 = Executor(p4, plan, mission, replan_options=DET)
    ex2.advance(22.0)
    ex2._lose(ex2.robots[1], "lost")
    problem2, now, _ = replan_problem(ex2)
    lb = lower_bound(problem2).lower_bound_epochs
    assert lb is not None and now + lb <= problem.trt_epochs
    assert ex.completion_s() <= problem.trt_epochs * problem.epoch_s


def test_err_out_of_reach_is_said_at_once_with_the_bound():
    # at 15 s: with the robots on schedule (no longer late from their first ramp), two of them can
    # still meet ERR by TRT from 20 s on
    _, problem, plan, ex = _fly(k=3, events=[{"time_s": 15, "kind": "robot_lost", "robot": "wheeled-2"}])
    rp = ex.replans[0]
    assert rp["time_s"] == 15.0 and "can no longer be met within TRT" in rp["message"]
    assert rp["bound_s"] > problem.trt_epochs * problem.epoch_s or rp.get("best_effort")


def test_robot_back_online_is_used_again():
    _, _, _, ex = _fly(k=4, events=[{"time_s": 12, "kind": "robot_lost", "robot": "wheeled-1"},
                                    {"time_s": 30, "kind": "robot_online", "robot": "wheeled-1"}])
    r = ex.robots[0]
    assert r.status == "available" and r.cells_after_online > 0
    assert any(rp["trigger"] == "robot_online wheeled-1" and "wheeled-1" in rp["robots"] for rp in ex.replans)


def test_data_held_during_a_link_loss_counts_when_uploaded_not_before():
    until = 40.0
    _, _, _, ex = _fly(k=3, events=[{"time_s": 5, "kind": "link_lost", "robot": "wheeled-1", "until_s": until}])
    held = [c for c, who in ex.uploaded_by.items() if who == "wheeled-1" and 5 < ex.sensed_at[c] < until]
    assert held, "the robot sensed cells during the link loss"
    for c in held:
        assert ex.uploaded[c] >= until  # counted when it reached the base station
        assert ex.sensed_at[c] < until  # sensed before
    tx = _series(ex, "wheeled-1", "P_tx_W")
    t = _series(ex, "wheeled-1", "time_s")
    assert not tx[(t > 5 + 1) & (t < until - 1)].any()  # the radio did not transmit while the link was down


def test_quadruped_break_even_comes_from_the_profile_and_it_lies_down():
    pose = pose_of(load_profile("quadruped"))
    assert abs(pose.break_even_s - 2.14) < 0.005
    mission, problem = make_problem(3, fleet=[{"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}])
    plan = solve(problem, DET).plan
    runs = {}
    for lie in (True, False):
        ex = Executor(problem, plan, mission, replan_options=DET, lie_down=lie)
        ex.advance(plan.mission_epochs * problem.epoch_s + 30)
        runs[lie] = ex
    states = set(runs[True].trace["state"])
    assert "pose:down" in states and "pose:down" not in set(runs[False].trace["state"])
    assert all(a.battery_J > b.battery_J for a, b in zip(runs[True].robots, runs[False].robots))


def test_blocking_obstacle_replans_and_small_one_slows():
    _, problem, plan, ex = _fly(k=4, events=[{"time_s": 3, "kind": "obstacle", "cell": [2, 2], "size_m": 2.0}])
    assert ex.uploaded[12] < 0 and ex.replans and ex.completion_s() is not None
    _, _, plan, slow = _fly(k=4, events=[{"time_s": 0, "kind": "obstacle", "cell": [1, 1], "size_m": 0.1}])
    assert not slow.replans


def test_bad_event_file_is_input_error_exit_2(tmp_path):
    bad = tmp_path / "events.yaml"
    bad.write_text("events:\n  - {time_s: 5, kind: link_lost, robot: wheeled-1}\n")
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "simulate", str(EXAMPLES / "paper-50m-wheeled.yaml"),
                        "--events", str(bad), "--nominal"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and str(bad) in r.stderr and "events.0" in r.stderr and "until_s" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def plan_json(tmp_path_factory):
    from conftest import plan_file

    out = tmp_path_factory.mktemp("plan")
    assert plan_file(EXAMPLES / "paper-50m-wheeled.yaml", out, work_limit=2000)[0].feasible  # as plan --out writes it
    return (out / "plan.json").read_text()


def test_same_seeds_same_numbers_on_a_process_pool_and_on_dask(plan_json):
    from distributed import LocalCluster

    events = {"events": [{"time_s": 25, "kind": "robot_lost", "robot": "wheeled-2"}]}
    jobs = [SimJob(str(EXAMPLES / "paper-50m-wheeled.yaml"), plan_json, events, seed=s, run=s) for s in (1, 2)]
    pool = run_many(jobs, workers=2)
    with LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        dask = run_many(jobs, cluster=cluster)
    strip = lambda s: json.dumps({k: v for k, v in s.items() if k != "replan_solve_times_s"}, sort_keys=True)  # noqa: E731
    assert [strip(s) for s in pool] == [strip(s) for s in dask]
    assert pool[0]["trace_sha256"] != pool[1]["trace_sha256"]  # the seed matters (variation)


def test_a_tampered_plan_file_is_not_flown(tmp_path, plan_json):
    """simulate re-checks the plan file as sarplan validate does: a false route is bad input, exit 2."""
    import json
    import subprocess
    import sys

    doc = json.loads(plan_json)
    doc["plan"]["robots"][0]["legs"][0][2] += 7  # a jump to a cell that is not a neighbour
    bad = tmp_path / "plan.json"
    bad.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "simulate", str(EXAMPLES / "paper-50m-wheeled.yaml"), "--plan",
                        str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "invalid: plan.robots.0.legs.0" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_traces_give_lon_lat_where_the_area_is_placed():
    from pyproj import Geod

    from sarplan.execution.batch import trace_table

    centre = {"lat": 41.40, "lon": 2.15}
    mission, problem = make_problem(3, area={"width_m": 50, "height_m": 50, "centre": centre})
    plan = solve(problem, DET).plan
    ex = Executor(problem, plan, mission, replan_options=DET)
    ex.advance(60.0)
    table = trace_table(ex)
    lon, lat = np.array(table.column("lon_deg").to_pylist()), np.array(table.column("lat_deg").to_pylist())
    x, y = np.array(table.column("x_m").to_pylist()), np.array(table.column("y_m").to_pylist())
    assert abs(lat.mean() - centre["lat"]) < 5e-4 and abs(lon.mean() - centre["lon"]) < 5e-4
    # distances on the ellipsoid between trace points are the planning frame's (a true georeference)
    i, j = int(np.argmin(x + y)), int(np.argmax(x + y))
    _, _, d = Geod(ellps="WGS84").inv(lon[i], lat[i], lon[j], lat[j])
    assert abs(d - np.hypot(x[j] - x[i], y[j] - y[i])) < 0.005 * d
    assert lon[j] > lon[i] and lat[j] > lat[i]  # east is +x, north is +y
    _, plain, plan2, ex2 = _fly(until=10.0)
    assert "lon_deg" not in trace_table(ex2).column_names  # an abstract area: no lon/lat


def test_a_link_lost_mid_sensing_holds_only_what_was_sensed_offline():
    """Sensing streams to the base while the link is up: after a loss mid-cell only the part sensed
    offline is held and uploaded (for as long as it took), not the whole cell again."""
    mission, problem, plan, ex0 = _fly(k=3, until=100.0)
    r0 = ex0.robots[0]
    cell = min((c for c, who in ex0.uploaded_by.items() if who == "wheeled-1" and ex0.sensed_at[c] > 20),
               key=lambda c: ex0.sensed_at[c])
    sense_s = ex0._sense_s(r0, cell)
    lost = float(ex0.sensed_at[cell] - sense_s / 2)  # halfway through sensing the cell
    back = float(ex0.sensed_at[cell] + 10)
    ex = Executor(problem, plan, mission, replan_options=DET)
    ex.advance(back - 1, parse_events({"events": [{"time_s": lost, "kind": "link_lost", "robot": "wheeled-1",
                                                   "until_s": back}]}).events)
    r = ex.robots[0]
    assert [c for c, _ in r.held] == [cell]
    held_s = r.held[0][1]
    assert abs(held_s - sense_s / 2) <= ex.dt + 1e-9  # the half sensed offline, not the whole cell
    ex.advance(back + sense_s + 5)
    assert back + held_s - ex.dt <= ex.uploaded[cell] <= back + held_s + ex.dt + 1e-9  # counted once it is sent


def test_quadruped_sensing_power_is_split_by_payload_part():
    # the GO1's sensing power in the trace is split into the paper's breakdown (cameras and
    # processor, 3D LiDAR and SLAM, human recognition) in the table's proportions; the parts add
    # up to the sensing power, and a robot without the breakdown leaves the parts empty
    from sarplan.execution.batch import trace_csv, trace_table
    from sarplan.execution.executor import SENSING_PARTS

    fleet = [{"profile": "quadruped", "count": 1, "overrides": {"max_speed_mps": 1.0}},
             {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}}]
    mission, problem = make_problem(2, fleet=fleet, tfs=2, err_percent=50)
    ex = Executor(problem, solve(problem, DET).plan, mission, replan_options=DET)
    ex.advance(200.0, [])
    parts = load_profile("quadruped").components_W
    total = sum(parts[k] for k, _ in SENSING_PARTS)
    tr = ex.trace
    quad, wheel = tr["robot"].index("quadruped-1"), tr["robot"].index("wheeled-1")
    sensing = [i for i, (rid, p) in enumerate(zip(tr["robot"], tr["P_sensing_W"])) if rid == "quadruped-1" and p > 0]
    assert sensing  # the quadruped senses some cells
    for i in sensing[:20]:
        split = [tr[name][i] for _, name in SENSING_PARTS]
        assert sum(split) == pytest.approx(tr["P_sensing_W"][i])
        assert split[1] / tr["P_sensing_W"][i] == pytest.approx(parts["lidar_3d_and_slam"] / total)
    assert all(tr[name][wheel] is None for _, name in SENSING_PARTS) and tr[SENSING_PARTS[0][1]][quad] is not None
    header, row = trace_csv(trace_table(ex)).splitlines()[:2]
    assert "P_sensing_lidar_slam_W" in header.split(",")


def test_a_crashed_run_is_reported_with_its_seed_and_loses_no_other(plan_json):
    from sarplan.execution.batch import aggregate

    mission = str(EXAMPLES / "paper-50m-wheeled.yaml")
    jobs = [SimJob(mission, plan_json, None, seed=5, run=0), SimJob(mission, plan_json[:-40], None, seed=6, run=1),
            SimJob(mission, plan_json, None, seed=7, run=2)]
    out = run_many(jobs, workers=2)
    assert [s["run"] for s in out] == [0, 1, 2]
    assert "error" in out[1] and out[1]["seed"] == 6 and "error" not in out[0] and "error" not in out[2]
    agg = aggregate(out)
    assert agg["failed"] == [{"run": 1, "seed": 6, "error": out[1]["error"]}] and agg["p_meets_trt"] == 1.0


def test_start_cells_explored_at_start_count_from_time_zero():
    """With the convention ``start_explored: true`` the plan counts the start cells at 0; the
    executor does too, so a plan that meets ERR exactly is flown to ERR."""
    mission, problem = make_problem(3, timing="continuous", conventions={"start_explored": True})
    plan = solve(problem, DET).plan
    ex = Executor(problem, plan, mission, replan_options=DET)
    ex.advance(300.0, ())
    starts = np.flatnonzero(problem.explored_at_start)
    assert starts.size and (ex.uploaded[starts] == 0.0).all()
    assert plan.coverage[0] == starts.size == int((ex.coverage_times() == 0.0).sum())
    assert ex.completion_s() is not None and int((ex.uploaded >= 0).sum()) >= problem.required_cells
