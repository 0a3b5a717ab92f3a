"""Shared helpers for the tests: small missions built in code, solved and validated."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

BASE = {
    "timing": "epochs",
    "area": {"width_m": 50, "height_m": 50},
    "epoch_s": 10,
    "speed_mps": 1.0,
    "err_percent": 75,
    "trt_s": 90,
    "tfs": 10,
    "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
    "battery": {"reserve_percent": 0},
    "conventions": {"moves": "paper", "start_explored": False},
}


def mission_dict(**changes) -> dict:
    """The paper's 50 m wheeled mission as a dict, with top-level fields replaced."""
    d = copy.deepcopy(BASE)
    d.update(copy.deepcopy(changes))
    return d


def make_problem(k: int = 1, horizon: int | None = None, **changes):
    """(mission, problem) for the first k robots of a mission built from BASE."""
    m = parse_mission(mission_dict(**changes))
    grid, _ = build_grid(m)
    return m, build_problem(m, k, grid, horizon_epochs=horizon)


@pytest.fixture
def examples_dir() -> Path:
    return EXAMPLES
