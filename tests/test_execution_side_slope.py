"""The executor charges side slopes as the planner does (a profile with ``motion.side_slip``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarplan.execution import Executor
from sarplan.grid import build_grid
from sarplan.mission import load_mission
from sarplan.problem import build_problem
from sarplan.profiles import bundled_profile_path, load_profile
from sarplan.solvers import SolverOptions, solve

from test_terrain_trust import side_slope_mission

GRADE_DEG = 20.0  # below the calibrated rover's measured tilt limit, so it drives the contour


def _contour_motion(tmp_path, profile: str):
    """(motion power, speed, profile) of every trace row where the robot cruises east-west."""
    mission = load_mission(side_slope_mission(tmp_path, GRADE_DEG, profile=profile))
    grid, _ = build_grid(mission)
    problem = build_problem(mission, 1, grid)
    plan = solve(problem, SolverOptions(work_limit=2000, energy_tiebreak=False)).plan
    ex = Executor(problem, plan, mission)
    ex.advance(plan.mission_epochs * problem.epoch_s)
    r = ex.robots[0]
    tr = ex.trace
    y, v, p = (np.array(tr[c]) for c in ("y_m", "speed_mps", "P_motion_W"))
    cruising = (np.abs(np.diff(y, prepend=y[0])) < 1e-9) & (v > 0.5 * r.model.speed_mps) & (p > 0)
    assert cruising.sum() > 10, "the plan has contour moves"
    return p[cruising], v[cruising], r.model.profile


def test_contour_moves_pay_the_side_slope_term_in_the_executor(tmp_path):
    phi = math.radians(GRADE_DEG)
    p, v, profile = _contour_motion(tmp_path, str(bundled_profile_path("wheeled-calibrated")))
    want = profile.motion_power_W(np.zeros_like(v), v, np.full_like(v, phi))
    flat_track = profile.motion_power_W(np.zeros_like(v), v)  # the side slope ignored
    assert np.allclose(p, want, rtol=2e-3)
    assert not np.allclose(p, flat_track, rtol=5e-3)


def test_a_profile_without_side_slip_keeps_the_papers_equation(tmp_path):
    p, v, profile = _contour_motion(tmp_path, "wheeled")
    assert np.allclose(p, profile.motion_power_W(np.zeros_like(v), v), rtol=2e-3)


def test_profiles_command_shows_the_side_slip_coefficient():
    import subprocess
    import sys

    path = bundled_profile_path("wheeled-calibrated")
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "profiles", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    coefficient = load_profile(path).motion.side_slip
    assert "side slip" in r.stdout and f"{coefficient:g}" in r.stdout  # the table may fold the cell
