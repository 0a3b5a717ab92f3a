"""The MuJoCo physics stage on small synthetic height fields (docs/physics.md)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")

from sarplan.physics.calibrate import incline_grid, reference_run  # noqa: E402
from sarplan.physics.compare import drive  # noqa: E402
from sarplan.physics.config import EngineConfig  # noqa: E402
from sarplan.profiles import G, bundled_profile_path, load_profile  # noqa: E402
from sarplan.types import Grid, Leg, Plan, Problem, RobotRoute, RobotSpec, SolveInfo, Status  # noqa: E402

WHEELED = load_profile("wheeled")
CALIBRATED = load_profile(bundled_profile_path("wheeled-calibrated"))
FLAT_TOL = 0.02  # engine J/m on flat ground against the calibrated profile's figure
INCLINE_TOL = 0.03  # steady speed and power on an incline against m g (mu cos + sin) v / efficiency


@pytest.fixture(scope="module")
def flat_run():
    return reference_run(WHEELED, 0.4, 0.0)


def test_flat_energy_per_metre_is_the_calibrated_figure(flat_run):
    """Flat ground: the engine's electrical J/m is what the calibrated profile plans with."""
    planned = float(CALIBRATED.motion_energy_J(1.0, 0.0, 0.4))
    assert flat_run.energy_per_m == pytest.approx(planned, rel=FLAT_TOL)
    # and the paper's mu 0.1 on 7.51 kg (7.37 J/m): the engine's default is set to give it
    assert flat_run.energy_per_m == pytest.approx(0.1 * WHEELED.total_mass_kg * G, rel=FLAT_TOL)
    assert flat_run.speed_mps == pytest.approx(0.4, rel=0.01)


@pytest.mark.parametrize("slope_deg", [6.0])
def test_incline_steady_speed_and_power_follow_the_equation(slope_deg):
    """Uniform incline below the power limit: v = 0.4 m/s and P = m g (c cos + sin) v / efficiency."""
    cfg = EngineConfig()
    run = reference_run(WHEELED, 0.4, slope_deg, cfg)
    th = np.radians(slope_deg)
    want = WHEELED.total_mass_kg * G * (cfg.c_rr * np.cos(th) + np.sin(th)) * run.speed_mps / cfg.efficiency
    assert run.speed_mps == pytest.approx(0.4, rel=INCLINE_TOL)
    assert run.power_W == pytest.approx(want, rel=INCLINE_TOL)
    # the calibrated profile (real masses, fitted efficiency) plans what the engine spends
    assert run.energy_per_m == pytest.approx(float(CALIBRATED.motion_energy_J(1.0, th, run.speed_mps)), rel=INCLINE_TOL)


def test_incline_power_limit_slows_the_robot():
    """Above the power limit the steady speed is the limit over the force: P / (m g (c cos + sin) / eff)."""
    cfg = EngineConfig(power_limit_W=6.0)
    run = reference_run(WHEELED, 0.4, 12.0, cfg)
    th = np.radians(12.0)
    force = WHEELED.total_mass_kg * G * (cfg.c_rr * np.cos(th) + np.sin(th)) / cfg.efficiency
    assert run.power_W == pytest.approx(6.0, rel=INCLINE_TOL)
    assert run.speed_mps == pytest.approx(6.0 / force, rel=INCLINE_TOL)


def _problem_and_plan(grid: Grid, cells: list[int], profile, epoch_s: float = 30.0, speed_mps: float = 0.4):
    """A one-robot problem on ``grid`` and the plan driving through ``cells`` (costs from the planner)."""
    from sarplan.costs import arc_costs

    costs = arc_costs(grid, profile, speed_mps, epoch_s, "physical")
    legs, t = [], 0
    for a, b in zip(cells, cells[1:]):
        k = costs.index.get((a, b))
        n = int(costs.epochs[k]) if k is not None else 1
        legs.append(Leg(t, a, b, n, True))
        t += n
    robot = RobotSpec("r1", "p", cells[0], profile.battery_J, 0.0)
    problem = Problem(grid, (robot,), {"p": costs}, epoch_s, len(cells) - 1, t + 10, t + 10)
    route = RobotRoute("r1", "p", cells[0], tuple(legs), np.zeros(t + 1), 0.0)
    plan = Plan((route,), t, np.zeros(t + 1, dtype=np.int64), np.full(grid.n_cells, -1), grid.n_cells,
                SolveInfo(Status.FEASIBLE, "test", None, 0.0))
    return problem, plan


def test_same_seed_same_numbers():
    """Seeded bumps: the same seed gives the same measurements, another seed others."""
    grid = incline_grid(4.0, cells=6)
    problem, plan = _problem_and_plan(grid, [grid.cell_of(1, c) for c in (0, 1, 2, 3)], WHEELED)
    cfg = EngineConfig(roughness_m=0.03)
    prof, speed = {"r1": WHEELED}, {"r1": 0.4}
    a, b = (drive(problem, plan, prof, speed, cfg, seed=7) for _ in range(2))
    c = drive(problem, plan, prof, speed, cfg, seed=8)
    key = lambda r: [(leg.measured_s, leg.measured_J) for leg in r.legs]  # noqa: E731
    assert key(a) == key(b)
    assert key(a) != key(c)


def test_plan_steeper_than_the_robot_is_reported_not_driven():
    """A leg up 35 deg for a robot that climbs 30: refused before driving, the robot stops before it."""
    steep = load_profile("wheeled").model_copy(update={"max_climb_deg": 45.0, "max_tilt_deg": 45.0})
    grid = incline_grid(35.0, cells=5)
    cells = [grid.cell_of(1, 0), grid.cell_of(1, 1), grid.cell_of(1, 2)]
    problem, plan = _problem_and_plan(grid, cells, steep)  # planned for a robot that climbs 45 deg
    res = drive(problem, plan, {"r1": WHEELED}, {"r1": 0.4})  # driven by one that climbs 30
    assert res.refused and "max_climb_deg 30" in res.refused[0]
    assert all(leg.status.startswith("not driven") for leg in res.legs)
    assert res.measured_mission_s is None
    ok = drive(problem, plan, {"r1": steep}, {"r1": 0.4}, seed=0)
    assert not any("max_climb" in r for r in ok.refused)
    # allowed to try, the rover cannot: its driven wheels slip (traction): reported as a stall
    assert ok.refused and "stalled" in ok.refused[0], ok.refused
    assert ok.measured_mission_s is None


def test_climbing_limit_is_traction_and_the_calibrated_profile_carries_it():
    """The engine's rover climbs 20 deg from rest, not 30 (its driven wheels slip: more tyre
    grip lets it); the calibrated profile's max_climb_deg is the measured limit."""
    from sarplan.physics.calibrate import CLIMB_TOL_DEG, climb_limit, climbs

    assert climbs(WHEELED, 0.4, 20.0) and not climbs(WHEELED, 0.4, 30.0)
    assert climbs(WHEELED, 0.4, 30.0, EngineConfig(friction=1.6))
    limit = climb_limit(WHEELED, 0.4, lo=20.0, hi=30.0)
    assert CALIBRATED.max_climb_deg == pytest.approx(limit, abs=CLIMB_TOL_DEG)


def test_cli_bad_plan_file_is_input_error(tmp_path):
    bad = tmp_path / "plan.json"
    bad.write_text(json.dumps({"schema_version": "sarplan.plan/3"}))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "physics", "examples/paper-terrain-flat-wheeled.yaml",
                        "--plan", str(bad)], capture_output=True, text=True, cwd=_root())
    assert r.returncode == 2, r.stderr
    assert str(bad) in r.stderr and "Traceback" not in r.stderr


def test_cli_quadruped_cannot_be_calibrated():
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "physics", "quadruped", "--calibrate"],
                       capture_output=True, text=True, cwd=_root())
    assert r.returncode == 2 and "slope table" in r.stderr


def test_quadruped_body_follows_the_slope_table():
    """No gait: the body's power is the profile's slope-table power at the slope the engine gives."""
    quad = load_profile("quadruped")
    run = reference_run(quad, 0.7, 8.0)
    assert run.speed_mps == pytest.approx(float(quad.speed_on_grade(np.radians(8.0), 0.7)), rel=0.03)
    assert run.power_W == pytest.approx(float(quad.motion_power_W(np.radians(8.0), run.speed_mps)), rel=0.03)


def _root():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


def test_ground_frame_is_the_plane_under_the_feet():
    """The legged body's stance target: on a plane z = 0.2 x + 0.1 y, its normal and height, any heading."""
    from sarplan.physics.world import Terrain, ground_frame

    xs = np.arange(20) + 0.5
    X, Y = np.meshgrid(xs, xs)
    terrain = Terrain(0.2 * X + 0.1 * Y, 1.0, 0.0)
    for yaw in (0.0, 0.7, 2.5, -1.9):
        x, y, h = ground_frame(terrain, (10.0, 10.0), yaw)
        n = np.cross(x, y)
        assert n / n[2] == pytest.approx([-0.2, -0.1, 1.0])
        assert h == pytest.approx(3.0)
        assert np.arctan2(x[1], x[0]) == pytest.approx(yaw)
        assert np.linalg.norm(x) == pytest.approx(1.0) and x @ y == pytest.approx(0.0, abs=1e-12)


def _bumpy_side_slope(slope_deg: float, rows: int = 7, cols: int = 5, cell_m: float = 2.0) -> Grid:
    """Ground rising east at ``slope_deg``, with 15 cm waves along north (seeded, fixed)."""
    x = (np.arange(cols) + 0.5) * cell_m
    y = (np.arange(rows) + 0.5) * cell_m
    X, Y = np.meshgrid(x, y)
    z = X * np.tan(np.radians(slope_deg)) + 0.15 * np.sin(Y * 1.3) * np.cos(X * 0.9)
    return Grid(rows, cols, cell_m, z, np.zeros((rows, cols), bool))


@pytest.mark.parametrize("slope_deg", [22.0])
def test_quadruped_body_stays_upright_across_a_bumpy_side_slope(slope_deg):
    """Along the contour of a side slope with bumps: the body keeps to the ground's tilt, drives
    every leg at about its speed, and its power is still the slope table's."""
    quad = load_profile("quadruped")
    grid = _bumpy_side_slope(slope_deg)
    cells = [grid.cell_of(r, 2) for r in range(grid.rows)]  # north along the contour, legs back to back
    problem, plan = _problem_and_plan(grid, cells, quad, epoch_s=3.0, speed_mps=0.7)
    res = drive(problem, plan, {"r1": quad}, {"r1": 0.7})
    assert not res.refused, res.refused
    moves = [leg for leg in res.legs if leg.src != leg.dst]
    assert all(leg.status == "done" for leg in moves)
    assert max(leg.max_tilt_deg for leg in moves) < slope_deg + 6.0
    assert sum(leg.measured_s for leg in moves) == pytest.approx(sum(leg.predicted_s for leg in moves), rel=0.08)
    assert sum(leg.measured_J for leg in moves) == pytest.approx(sum(leg.predicted_J for leg in moves), rel=0.08)


TINY_MISSION = """name: tiny-physics
area: {width_m: 12, height_m: 4, cell_size_m: 4}
speed_mps: 0.4
err_percent: 100
trt_s: 200
tfs: 1
fleet: [{profile: wheeled}]
start: {cell: [0, 0]}
"""


def test_simulate_engine_mujoco_drives_the_plan_in_the_engine(tmp_path):
    """`sarplan simulate --engine mujoco`: the plan driven in MuJoCo, the engine's figures out."""
    mission = tmp_path / "m.yaml"
    mission.write_text(TINY_MISSION)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "simulate", str(mission), "--engine", "mujoco",
                        "--out", str(out), "--json"], capture_output=True, text=True, cwd=_root())
    assert r.returncode == 0, r.stderr
    tot = json.loads(r.stdout)
    assert tot["moves"] == 2 and not tot["refused"]
    assert tot["measured_motion_J"] == pytest.approx(8.0 * 0.1 * WHEELED.total_mass_kg * G, rel=0.1)  # 8 m on the flat
    assert json.loads((out / "physics.json").read_text())["schema"] == "sarplan.physics/1"
    bad = subprocess.run([sys.executable, "-m", "sarplan.cli", "simulate", str(mission), "--engine", "mujoco",
                          "--runs", "2"], capture_output=True, text=True, cwd=_root())
    assert bad.returncode == 2 and "--runs" in bad.stderr and "Traceback" not in bad.stderr
    other = subprocess.run([sys.executable, "-m", "sarplan.cli", "simulate", str(mission), "--engine", "ode"],
                           capture_output=True, text=True, cwd=_root())
    assert other.returncode == 2 and "--engine" in other.stderr
