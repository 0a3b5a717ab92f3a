"""Side slopes, the measured tilt limit and the start-stop overhead of the wheeled model
(docs/physics.md, "Calibration"), on small synthetic height fields."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("mujoco")

from sarplan.costs import arc_costs  # noqa: E402
from sarplan.physics.calibrate import (CELL_M, LEG_CELLS, TILT_TOL_DEG, fit_side_slip, incline_grid,  # noqa: E402
                                       reference_run, side_slope_grid, tilt_limit, turns)
from sarplan.physics.engine import DriveLeg, Engine, RobotRun  # noqa: E402
from sarplan.profiles import bundled_profile_path, load_profile  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WHEELED = load_profile("wheeled")
CALIBRATED = load_profile(bundled_profile_path("wheeled-calibrated"))
SIDE_TOL = 0.01  # engine J/m along the contour of a side slope against the planner's side-slope term
START_TOL = 0.15  # a 2 m leg from rest on a side slope against the planner's figure for it
OVERHEAD_TOL_S = 0.1  # a flat leg from rest to rest against the planner's travel time + overhead


def test_side_slope_energy_is_the_planners_side_slope_term():
    """Along the contour of a 25 deg side slope: the engine's J/m is the calibrated profile's
    rolling resistance on the normal load plus its lateral-slip drag, and neither alone."""
    run = reference_run(WHEELED, 0.4, 25.0, side=True)
    phi = np.radians(25.0)
    planned = float(CALIBRATED.motion_energy_J(1.0, 0.0, run.speed_mps, phi))
    assert run.energy_per_m == pytest.approx(planned, rel=SIDE_TOL)
    without_slip = CALIBRATED.model_copy(update={"motion": CALIBRATED.motion.model_copy(update={"side_slip": 0.0})})
    assert abs(float(without_slip.motion_energy_J(1.0, 0.0, run.speed_mps, phi)) / run.energy_per_m - 1) > 3 * SIDE_TOL
    paper = CALIBRATED.model_copy(update={"motion": CALIBRATED.motion.model_copy(update={"side_slip": None})})
    assert abs(float(paper.motion_energy_J(1.0, 0.0, run.speed_mps, phi)) / run.energy_per_m - 1) > 2 * SIDE_TOL


def test_cost_table_charges_the_side_slope_of_every_contour_move():
    """The planner's arcs along the contour of a 20 deg side slope cost the side-slope term; a
    profile without ``side_slip`` (the bundled one) keeps the paper's equation."""
    grid = side_slope_grid(20.0, cells=4, rows=3)
    a, b = grid.cell_of(1, 1), grid.cell_of(1, 2)
    phi = np.radians(20.0)
    for profile, cross in ((CALIBRATED, phi), (WHEELED, 0.0)):
        costs = arc_costs(grid, profile, 0.4, 1.0, continuous=True)
        want = float(profile.motion_energy_J(CELL_M, 0.0, 0.4, cross))
        assert float(costs.energy_J[costs.index[(a, b)]]) == pytest.approx(want, rel=1e-6)
        assert float(costs.energy_J[costs.index[(b, a)]]) == pytest.approx(want, rel=1e-6)
    # and on flat ground the side-slope model changes nothing
    flat = incline_grid(0.0, cells=4)
    costs = arc_costs(flat, CALIBRATED, 0.4, 1.0, continuous=True)
    k = costs.index[(flat.cell_of(1, 1), flat.cell_of(1, 2))]
    assert float(costs.energy_J[k]) == pytest.approx(float(CALIBRATED.motion_energy_J(CELL_M, 0.0, 0.4)), rel=1e-9)


def test_fit_side_slip_recovers_the_coefficient():
    """Runs made from a known side_slip give it back (the least-squares fit itself)."""
    from sarplan.physics.calibrate import ReferenceRun

    known = CALIBRATED.model_copy(update={"motion": CALIBRATED.motion.model_copy(update={"side_slip": 0.05})})
    runs = [ReferenceRun(d, 0.4, float(known.motion_energy_J(1.0, 0.0, 0.4, np.radians(d))), 0.0)
            for d in (10.0, 20.0, 25.0)]
    assert fit_side_slip(CALIBRATED, runs) == pytest.approx(0.05, rel=1e-6)


def test_starting_on_a_side_slope_does_not_spin_the_uphill_wheel():
    """Legs from rest along the contour of a 25 deg side slope: each costs what the planner
    charges (the commands are ramped; a step from rest spun the unloaded uphill wheel and the
    rover yawed up the slope, at up to 4x the energy)."""
    grid = side_slope_grid(25.0, cells=6)
    cells = [grid.cell_of(1, c) for c in (1, 2, 3, 4)]
    legs = tuple(DriveLeg(a, b, 8.0 * i, 5.0, False) for i, (a, b) in enumerate(zip(cells, cells[1:])))
    out = Engine(grid, [RobotRun("r", CALIBRATED, 0.4, cells[0], legs, 1e9)]).run()[0]
    want = float(CALIBRATED.motion_energy_J(CELL_M, 0.0, 0.4, np.radians(25.0)))
    assert all(leg.status == "done" for leg in out.legs)
    assert [leg.motion_J for leg in out.legs] == pytest.approx([want] * len(legs), rel=START_TOL)


def test_tilt_limit_is_measured_and_the_calibrated_profile_carries_it():
    """The rover drives and turns on the spot on a 23 deg side slope, not on a 27 deg one
    (facing up or down the slope, its driven wheels slip); the calibrated profile's
    max_tilt_deg is the measured limit and its body limit is the source profile's."""
    assert turns(WHEELED, 0.4, 23.0) and not turns(WHEELED, 0.4, 27.0)
    limit = tilt_limit(WHEELED, 0.4, lo=23.0, hi=27.0)
    assert CALIBRATED.max_tilt_deg == pytest.approx(limit, abs=TILT_TOL_DEG)
    assert CALIBRATED.attitude_limit_deg == WHEELED.tilt_limit_deg


def test_planner_keeps_the_measured_tilt_limit_off_a_steeper_side_slope():
    """On a 26 deg side slope (steeper than the measured 24.5) the calibrated robot has no move
    at all; a robot standing 30 deg has the contour moves; on 22 deg the calibrated one has them."""
    steep, gentle = side_slope_grid(26.0, cells=5), side_slope_grid(22.0, cells=5)
    along = (steep.cell_of(1, 1), steep.cell_of(1, 2))
    moves = lambda g, p: {(int(s), int(d)) for s, d in zip(*_moving(arc_costs(g, p, 0.4, 1.0, continuous=True)))}  # noqa: E731
    assert not moves(steep, CALIBRATED)
    assert along in moves(steep, WHEELED)
    assert along in moves(gentle, CALIBRATED)


def _moving(costs):
    m = costs.src != costs.dst
    return costs.src[m], costs.dst[m]


def test_move_overhead_is_in_the_move_not_in_the_bound():
    """A move lasts its travel at speed plus the profile's start-stop overhead; the bound
    assumes the travel alone, rounded down (a move that goes straight on does not stop)."""
    grid = incline_grid(0.0, cells=4)
    k_of = lambda c: c.index[(grid.cell_of(1, 1), grid.cell_of(1, 2))]  # noqa: E731
    step = 0.1
    costs = arc_costs(grid, CALIBRATED, 0.4, step, continuous=True)
    k = k_of(costs)
    travel = CELL_M / 0.4
    assert CALIBRATED.move_overhead_s > 0
    assert float(costs.travel_s[k]) == pytest.approx(travel + CALIBRATED.move_overhead_s)
    assert int(costs.epochs[k]) == int(np.ceil((travel + CALIBRATED.move_overhead_s) / step - 1e-9))
    assert int(costs.bound_durations[k]) == int(np.floor(travel / step + 1e-9))
    none = arc_costs(grid, WHEELED, 0.4, step, continuous=True)  # no overhead: as before
    assert float(none.travel_s[k_of(none)]) == pytest.approx(travel)


def test_move_overhead_is_what_the_engine_takes_from_rest_to_rest():
    """The flat reference leg from rest to rest takes its length at speed plus the calibrated overhead."""
    run = reference_run(WHEELED, 0.4, 0.0)
    assert run.leg_s == pytest.approx(LEG_CELLS * CELL_M / 0.4 + CALIBRATED.move_overhead_s, abs=OVERHEAD_TOL_S)


def test_calibration_writes_the_new_fields(tmp_path):
    """`sarplan physics wheeled --calibrate` writes side_slip, the tilt and body limits and the
    overhead; the engine is deterministic, so they are the bundled calibrated profile's."""
    from conftest import sarplan_in_process  # in-process: test_physics runs the command as a process

    out = tmp_path / "cal.yaml"
    r = sarplan_in_process("physics", "wheeled", "--calibrate", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    data = yaml.safe_load(out.read_text())
    assert data["motion"]["side_slip"] == CALIBRATED.motion.side_slip > 0
    assert data["max_tilt_deg"] == CALIBRATED.max_tilt_deg < WHEELED.tilt_limit_deg
    assert data["max_attitude_deg"] == CALIBRATED.max_attitude_deg == WHEELED.tilt_limit_deg
    assert data["move_overhead_s"] == CALIBRATED.move_overhead_s > 0
    assert "side slope" in r.stdout and "overhead" in r.stdout


@pytest.mark.parametrize("field, value", [("motion.side_slip", -0.1), ("motion.side_slip", 11.0),
                                          ("motion.side_slip", ".nan"), ("max_attitude_deg", 95.0),
                                          ("move_overhead_s", -1.0), ("move_overhead_s", ".inf")])
def test_bad_new_field_is_exit_2_naming_file_and_field(tmp_path, field, value):
    data = yaml.safe_load(bundled_profile_path("wheeled-calibrated").read_text())
    *parents, leaf = field.split(".")
    node = data
    for p in parents:
        node = node[p]
    node[leaf] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data).replace(f"'{value}'", str(value)))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "profiles", str(path)], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 2, r.stdout + r.stderr
    assert str(path) in r.stderr and field in r.stderr and "Traceback" not in r.stderr


def test_engine_stops_a_robot_at_its_body_limit_not_its_ground_limit():
    """Turning round on a 27 deg side slope tilts the body past 30 deg: a robot whose ground
    limit is 60 but whose body limit is 30 is stopped there, once, and its later legs are
    reported as not driven."""
    grid = side_slope_grid(27.0, cells=6)
    cells = [grid.cell_of(1, c) for c in (1, 2, 3, 2, 1)]
    legs = tuple(DriveLeg(a, b, 8.0 * i, 5.0, False) for i, (a, b) in enumerate(zip(cells, cells[1:])))
    robot = WHEELED.model_copy(update={"max_climb_deg": 60.0, "max_tilt_deg": 60.0, "max_attitude_deg": 30.0})
    out = Engine(grid, [RobotRun("r", robot, 0.4, cells[0], legs, 1e9)]).run()[0]
    status = [leg.status for leg in out.legs]
    stopped = [i for i, s in enumerate(status) if s.startswith("stopped: tilt")]
    assert len(stopped) == 1 and "limit 30 deg" in status[stopped[0]], status
    assert all(s == "done" for s in status[:stopped[0]])
    assert all(s.startswith("not driven") for s in status[stopped[0] + 1:]) and stopped[0] < len(status) - 1


def test_a_mission_names_the_calibrated_profile_as_it_names_the_others():
    """`fleet: [{profile: wheeled-calibrated}]` loads the shipped calibrated profile (it could only be
    given by its path inside the package)."""
    from conftest import mission_dict
    from sarplan.mission import parse_mission

    d = mission_dict()
    d["fleet"][0]["profile"] = "wheeled-calibrated"
    d["fleet"][0].pop("overrides", None)
    d["speed_mps"] = 0.4
    m = parse_mission(d)
    prof = m.fleet[0].profile
    assert prof.name == "wheeled-calibrated" and prof.motion.side_slip == pytest.approx(0.0315)
