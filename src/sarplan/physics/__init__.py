"""Physics stage: drive plans in MuJoCo on the mission's terrain, measure time and energy.

The planner predicts every move's time and motion energy from slope equations
(``sarplan.costs``); this stage checks them against rigid-body dynamics (docs/physics.md):

- ``world``: the grid's elevation raster as a MuJoCo height field, blocked cells as boxes,
  robots as MJCF generated in code;
- ``engine``: the robots driven through their legs by a waypoint controller, motors with
  torque and power limits and an efficiency, rolling resistance as an explicit torque,
  electrical power integrated into each robot's battery;
- ``compare``: a plan's legs, predicted against measured;
- ``calibrate``: reference runs (flat, inclines) and the planner's constants fitted to them.

The engine is a motion and energy backend: ``Engine(grid, runs).run()`` takes robots with
legs (cells, scheduled departures) and returns what each leg took; an executor can call it
leg by leg in place of the cost tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sarplan.physics.config import ControllerConfig, EngineConfig
from sarplan.physics.compare import PhysicsResult, drive, write_result

__all__ = ["ControllerConfig", "EngineConfig", "PhysicsResult", "drive", "write_result", "MissionRun", "run_mission"]


@dataclass
class MissionRun:
    """A mission's plan and what the engine made of it."""

    mission: object
    problem: object
    plan: object
    result: PhysicsResult


def run_mission(mission_file: str | Path, plan_file: str | Path | None = None, seed: int = 0,
                engine: EngineConfig | None = None, mission=None) -> MissionRun:
    """Plan ``mission_file`` (or read and check ``plan_file``) and drive the plan in the engine.

    Bad input (mission, plan file, a plan not true for the mission) raises InputError.
    """
    from sarplan.errors import InputError
    from sarplan.mission import load_mission

    mission = mission or load_mission(mission_file)
    problem, plan = (_checked_plan(mission, plan_file) if plan_file is not None else _planned(mission))
    if plan is None:
        raise InputError(f"{mission.source}: the planner found no plan to drive")
    profiles = {m.robot_id: m.profile for m in mission.fleet}
    speeds = {m.robot_id: m.speed_mps for m in mission.fleet}
    return MissionRun(mission, problem, plan, drive(problem, plan, profiles, speeds, engine, seed=seed))


def _planned(mission):
    from sarplan.fleet import plan_mission

    result = plan_mission(mission)
    chosen = result.chosen
    return (None, None) if chosen is None else (chosen.problem, chosen.outcome.plan)


def _checked_plan(mission, plan_file):
    """The plan of ``plan_file`` and its problem, checked as ``sarplan validate`` does."""
    from sarplan.errors import InputError
    from sarplan.grid import build_grid
    from sarplan.io import read_text_file
    from sarplan.problem import fleet_costs
    from sarplan.report.document import read_plan_document
    from sarplan.validate.document import check_plan_file

    doc = read_plan_document(read_text_file(plan_file, "plan file"), str(plan_file))
    if doc.plan is None:
        raise InputError(f"{plan_file}: field 'plan': the plan file holds no plan to drive")
    grid, _ = build_grid(mission)
    rep, plan, problem = check_plan_file(doc, mission, grid, fleet_costs(mission, grid), str(plan_file))
    if not rep.valid:
        lines = "\n".join(f"{plan_file}: {e}" for e in rep.errors[:20])
        raise InputError(f"{lines}\n{plan_file}: the plan is not valid for {mission.source} (sarplan validate); "
                         "not driven")
    return problem, plan
