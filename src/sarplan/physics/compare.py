"""Drive a plan in the engine and set what it measures against what the planner predicted.

Per leg the planner predicts the move's travel time (``ArcCosts.travel_s``, unrounded;
the plan schedules it as whole steps) and its motion energy (``ArcCosts.energy_J``); the
engine measures both. Per mission: the summed moving time and motion energy of every
robot, and the time ERR is met (the plan's against the engine's: arrivals that explore,
counted until the required cells are reached).

Before driving, every leg is checked on the engine's terrain against the robot's
limits (grade along the track, ground slope under it in any heading, as
``sarplan.costs`` does); a leg beyond them is reported and not driven: the robot stops
before it. While driving, a chassis tilted beyond the robot's limit for
``EngineConfig.tilt_check_s`` stops it too, and is reported.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from sarplan.costs import SUBSTEPS_PER_CELL, ground_slope
from sarplan.physics.config import ControllerConfig, EngineConfig
from sarplan.physics.engine import DriveLeg, Engine, RobotOutcome, RobotRun
from sarplan.physics.world import Terrain, terrain_of
from sarplan.types import Grid, Plan, Problem

SLOPE_MARGIN_DEG = 1e-6


@dataclass
class LegRow:
    """One leg: the planner's prediction and the engine's measurement."""

    robot_id: str
    leg: int
    src: int
    dst: int
    explores: bool
    predicted_s: float
    measured_s: float
    predicted_J: float
    measured_J: float
    status: str
    max_tilt_deg: float
    max_speed_mps: float

    @property
    def time_error(self) -> float | None:
        return _rel(self.measured_s, self.predicted_s)

    @property
    def energy_error(self) -> float | None:
        return _rel(self.measured_J, self.predicted_J)


@dataclass
class PhysicsResult:
    """A plan driven in the engine: per leg, per robot and per mission."""

    legs: list[LegRow]
    outcomes: list[RobotOutcome]
    predicted_mission_s: float  # when the plan meets ERR
    measured_mission_s: float | None  # when the engine's robots do (None: never)
    required_cells: int
    refused: list[str] = field(default_factory=list)  # legs not driven, and why
    seed: int = 0

    def totals(self) -> dict:
        """Moving time and motion energy summed over driven move legs, with relative errors."""
        moves = [r for r in self.legs if r.src != r.dst and r.status == "done"]
        ps, ms = sum(r.predicted_s for r in moves), sum(r.measured_s for r in moves)
        pj, mj = sum(r.predicted_J for r in moves), sum(r.measured_J for r in moves)
        return {
            "moves": len(moves), "predicted_moving_s": ps, "measured_moving_s": ms, "moving_time_error": _rel(ms, ps),
            "predicted_motion_J": pj, "measured_motion_J": mj, "motion_energy_error": _rel(mj, pj),
            "predicted_mission_s": self.predicted_mission_s, "measured_mission_s": self.measured_mission_s,
            "mission_time_error": None if self.measured_mission_s is None else
            _rel(self.measured_mission_s, self.predicted_mission_s),
            "refused": list(self.refused), "seed": self.seed,
        }

    def to_json(self) -> dict:
        return {"schema": "sarplan.physics/1", "mission": self.totals(),
                "legs": [asdict(r) | {"time_error": r.time_error, "energy_error": r.energy_error} for r in self.legs]}

    def legs_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["robot", "leg", "src", "dst", "explores", "predicted_s", "measured_s", "time_error",
                    "predicted_J", "measured_J", "energy_error", "status", "max_tilt_deg", "max_speed_mps"])
        for r in self.legs:
            w.writerow([r.robot_id, r.leg, r.src, r.dst, int(r.explores), f"{r.predicted_s:.3f}", f"{r.measured_s:.3f}",
                        _pct(r.time_error), f"{r.predicted_J:.3f}", f"{r.measured_J:.3f}", _pct(r.energy_error),
                        r.status, f"{r.max_tilt_deg:.2f}", f"{r.max_speed_mps:.3f}"])
        return buf.getvalue()


def _rel(measured: float, predicted: float) -> float | None:
    return None if abs(predicted) < 1e-9 else (measured - predicted) / predicted


def _pct(x: float | None) -> str:
    return "" if x is None else f"{x:.5f}"


def steep_legs(grid: Grid, terrain: Terrain, run: RobotRun) -> dict[int, str]:
    """Legs of ``run`` (index -> reason) steeper than its profile allows on the engine's terrain."""
    p = run.profile
    c = grid.centres_xy()
    out = {}
    for i, leg in enumerate(run.legs):
        if leg.src == leg.dst:
            continue
        a, b = c[leg.src], c[leg.dst]
        length = float(np.hypot(*(b - a)))
        n = max(SUBSTEPS_PER_CELL, int(math.ceil(length / terrain.spacing_m))) * 2
        pts = a + (b - a) * np.linspace(0, 1, n + 1)[:, None]
        z = terrain.height_at(pts)
        grade = float(np.degrees(np.arctan(np.abs(np.diff(z)) / (length / n))).max())
        ground = float(np.degrees(ground_slope(grid, pts).max())) if terrain.heights.any() else 0.0
        if grade > p.max_climb_deg + SLOPE_MARGIN_DEG:
            out[i] = f"grade {grade:.1f} deg along the track > max_climb_deg {p.max_climb_deg:g}"
        elif ground > p.tilt_limit_deg + SLOPE_MARGIN_DEG:
            out[i] = f"ground slope {ground:.1f} deg under the track > tilt limit {p.tilt_limit_deg:g}"
    return out


def _drive_leg(costs, leg, step_s: float) -> DriveLeg:
    """The plan's leg to drive, with the planner's sensing + transmission energy of its arrival
    (every cell it explores: ``dst`` when it explores it, and each edge-explored cell it senses)."""
    d = DriveLeg(leg.src, leg.dst, leg.start_epoch * step_s, leg.epochs * step_s, leg.explores, sensed=leg.sensed)
    return replace(d, explore_J=float(sum(costs.explore_J[c] for c in d.explored_cells)))


def runs_of(problem: Problem, plan: Plan, profiles: dict, speeds: dict) -> list[RobotRun]:
    """The plan's routes as engine runs: legs with their scheduled departure (s)."""
    step = problem.epoch_s
    out = []
    for robot, route in zip(problem.robots, plan.routes):
        costs = problem.costs[robot.profile]
        legs = tuple(_drive_leg(costs, leg, step) for leg in route.legs)
        out.append(RobotRun(robot.robot_id, profiles[robot.robot_id], speeds[robot.robot_id], robot.start_cell, legs,
                            robot.battery_J))
    return out


def drive(problem: Problem, plan: Plan, profiles: dict, speeds: dict, engine: EngineConfig | None = None,
          controller: ControllerConfig | None = None, seed: int = 0) -> PhysicsResult:
    """Drive ``plan`` in the engine; ``profiles`` / ``speeds`` by robot id."""
    engine = engine or EngineConfig()
    terrain = terrain_of(problem.grid, engine, seed)
    runs = runs_of(problem, plan, profiles, speeds)
    refused = []
    for k, run in enumerate(runs):
        bad = steep_legs(problem.grid, terrain, run)
        if bad:
            first = min(bad)
            refused += [f"robot {run.robot_id} leg {i} (cell {run.legs[i].src} -> {run.legs[i].dst}): {why}; not driven"
                        for i, why in sorted(bad.items())]
            runs[k] = RobotRun(run.robot_id, run.profile, run.speed_mps, run.start_cell, run.legs[:first], run.battery_J)
    outcomes = Engine(problem.grid, runs, engine, controller, seed, terrain).run()
    rows = _rows(problem, plan, runs, outcomes)
    for o in outcomes:
        refused += [f"robot {o.robot_id} leg {r.index}: {r.status}" for r in o.legs if r.status.startswith(("stopped", "stalled", "timeout"))]
    return PhysicsResult(rows, outcomes, plan.mission_epochs * problem.epoch_s,
                         _mission_time(outcomes, problem, plan), problem.required_cells, refused, seed)


def _rows(problem: Problem, plan: Plan, runs: list[RobotRun], outcomes: list[RobotOutcome]) -> list[LegRow]:
    rows = []
    for robot, route, run, out in zip(problem.robots, plan.routes, runs, outcomes):
        costs = problem.costs[robot.profile]
        measured = {r.index: r for r in out.legs}
        for i, leg in enumerate(route.legs):
            a = costs.index[(leg.src, leg.dst)]
            wait = leg.src == leg.dst
            pred_s = leg.epochs * problem.epoch_s if wait else float(costs.travel_s[a])
            m = measured.get(i)
            status = m.status if m is not None else "not driven (refused above)"
            rows.append(LegRow(robot.robot_id, i, leg.src, leg.dst, leg.explores, pred_s,
                               m.duration_s if m else 0.0, float(costs.energy_J[a]), m.motion_J if m else 0.0,
                               status, m.max_tilt_deg if m else 0.0, m.max_speed_mps if m else 0.0))
    return rows


def _mission_time(outcomes: list[RobotOutcome], problem: Problem, plan: Plan) -> float | None:
    """When the engine's robots have explored the required cells (each cell counted once)."""
    arrivals = sorted((t, cell) for o in outcomes for t, cell in o.trace.explored)
    seen = set()
    if problem.start_explored:
        seen.update(r.start_cell for r in problem.robots)
    need = problem.required_cells
    if len(seen) >= need:
        return 0.0
    for t, cell in arrivals:
        seen.add(cell)
        if len(seen) >= need:
            return t
    return None


def motion_by_explored(result: PhysicsResult, n_basis: int) -> list[tuple[float, float]]:
    """(explored %, cumulative motion J of the fleet) at each exploring arrival (box plots)."""
    events = sorted((t, cell) for o in result.outcomes for t, cell in o.trace.explored)
    out, seen = [], set()
    for t, cell in events:
        seen.add(cell)
        joules = sum(float(np.interp(t, o.trace.t, o.trace.motion_J)) for o in result.outcomes)
        out.append((100.0 * len(seen) / max(n_basis, 1), joules))
    return out


def write_result(result: PhysicsResult, out_dir) -> list:
    """physics.json and physics_legs.csv into ``out_dir`` (created)."""
    from pathlib import Path

    from sarplan.report import write_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    j, c = out / "physics.json", out / "physics_legs.csv"
    write_atomic(j, json.dumps(result.to_json(), indent=1) + "\n")
    write_atomic(c, result.legs_csv())
    return [j, c]
