"""Route samples: the one table of a plan that every plot and export reads.

``route_samples(plan, grid, step_s)`` gives, per robot, one sample per waypoint: the start,
the arrival of every leg, and the mission end when the robot's last leg ends earlier.
Each sample holds

- ``step`` (planning steps) and ``time_s`` = step x ``step_s`` (``Problem.epoch_s``: the
  planning step, never the reporting step of a continuous mission);
- ``x_m``, ``y_m`` in the planning CRS (local metres from the area's south-west corner on
  an abstract area, where ``lon``/``lat`` are None) and WGS84 ``lon``/``lat`` on a placed one;
- ``elevation_m`` of the cell (the grid's mean elevation; 0 on an abstract area);
- ``battery_J`` left on arrival and ``energy_J`` spent since the start (every component:
  motion, reception, idle, sensing, transmission: the battery's drops, a battery swap's fresh
  charge not counted back, so it ends at the route's ``energy_J``);
- ``heading_rad``: the yaw of the leg arriving there, ENU (0 = east, counter-clockwise
  positive, as ROS REP 103); a wait keeps the heading it had, the start takes the first
  move's heading;
- ``speed_mps`` of the leg arriving there (length / duration; 0 for a wait or the start);
- ``action``: ``start``, ``explore`` (senses a new cell on arrival: its own, or cells of an
  area explored from its edge; also the start cell when it is explored in place), ``move``
  (over explored ground, sensors off), ``wait`` (a wait, also for a free swap bay) or ``swap``
  (a battery swap at a depot: full when it ends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from sarplan.types import Grid, Plan, RobotRoute


@dataclass(frozen=True)
class RouteSamples:
    """One robot's waypoints (arrays of equal length, one entry per waypoint)."""

    robot_id: str
    profile: str
    step: np.ndarray  # int, planning steps
    time_s: np.ndarray
    cell: np.ndarray  # int
    x_m: np.ndarray  # planning CRS (local frame on an abstract area)
    y_m: np.ndarray
    lon: np.ndarray | None  # WGS84 degrees; None on an abstract area
    lat: np.ndarray | None
    elevation_m: np.ndarray
    battery_J: np.ndarray
    energy_J: np.ndarray  # spent since the start
    heading_rad: np.ndarray  # ENU yaw of the arriving leg
    speed_mps: np.ndarray
    action: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.step.size)


@dataclass(frozen=True)
class PlanSamples:
    """Every robot's samples and the frame they are given in."""

    robots: tuple[RouteSamples, ...]
    step_s: float
    crs: str | None  # planning CRS; None: an abstract area (local frame, no lon/lat)
    origin_xy: tuple[float, float]  # the area's south-west corner in the planning CRS (m)

    @property
    def placed(self) -> bool:
        return self.crs is not None


def _legs_with_end(route: RobotRoute, mission_steps: int) -> list[tuple[int, int, int]]:
    """The route's legs as (start, dst, steps), plus a wait to the mission end."""
    legs = [(g.start_epoch, g.dst, g.epochs) for g in route.legs]
    end = legs[-1][0] + legs[-1][2] if legs else 0
    if end < mission_steps:
        legs.append((end, route.end_cell, mission_steps - end))
    return legs


def _action(leg) -> str:
    """What a leg's arrival does (module docs)."""
    if leg.swap:
        return "swap"
    if leg.senses:
        return "explore"
    return "wait" if leg.src == leg.dst else "move"


def spent_J(route: RobotRoute) -> np.ndarray:
    """Energy spent from the start to each step (J): the battery's drops; the jump to a full
    battery at the end of a swap leg is a new battery, not energy gained back."""
    battery = np.asarray(route.battery_J, dtype=float)
    drop = np.concatenate([[0.0], battery[:-1] - battery[1:]])
    for g in route.legs:
        if g.swap and g.start_epoch + g.epochs < drop.size:
            drop[g.start_epoch + g.epochs] = 0.0
    return np.cumsum(drop)


def _headings(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Yaw of each arriving leg; waits keep the previous one, the start the first move's."""
    moved = (dx != 0) | (dy != 0)
    yaw = np.arctan2(dy, dx)
    out = np.zeros(dx.size)
    first = np.flatnonzero(moved[1:])
    last = yaw[first[0] + 1] if first.size else 0.0
    for k in range(dx.size):
        last = yaw[k] if moved[k] else last
        out[k] = last
    return out


def robot_samples(route: RobotRoute, grid: Grid, step_s: float, mission_steps: int) -> RouteSamples:
    """One robot's waypoints (see the module docs)."""
    legs = _legs_with_end(route, mission_steps)
    cells = np.array([route.start_cell] + [g[1] for g in legs], dtype=np.int64)
    steps = np.array([0] + [g[0] + g[2] for g in legs], dtype=np.int64)
    xy = grid.centres_xy()[cells]
    dxy = np.vstack([[0.0, 0.0], np.diff(xy, axis=0)])
    dur = np.array([1] + [g[2] for g in legs], dtype=float) * step_s
    dist = np.hypot(dxy[:, 0], dxy[:, 1])
    lon = lat = None
    if grid.crs is not None:
        from sarplan.terrain.geo import local_to_lonlat

        ll = local_to_lonlat(grid, xy)
        lon, lat = ll[:, 0], ll[:, 1]
    battery = np.asarray(route.battery_J, dtype=float)[steps]
    actions = ("start",) + tuple(_action(g) for g in route.legs) + ("wait",) * (len(legs) - len(route.legs))
    return RouteSamples(
        robot_id=route.robot_id, profile=route.profile, step=steps, time_s=steps * step_s, cell=cells,
        x_m=xy[:, 0] + grid.origin_xy[0], y_m=xy[:, 1] + grid.origin_xy[1], lon=lon, lat=lat,
        elevation_m=grid.elevation_m.reshape(-1)[cells].astype(float),
        battery_J=battery, energy_J=spent_J(route)[steps],
        heading_rad=_headings(dxy[:, 0], dxy[:, 1]), speed_mps=np.where(dist > 0, dist / dur, 0.0),
        action=actions,
    )


def route_samples(plan: Plan, grid: Grid, step_s: float) -> PlanSamples:
    """Every robot's waypoints of ``plan`` on ``grid``; ``step_s`` = the planning step (s)."""
    if not (step_s > 0 and math.isfinite(step_s)):
        raise ValueError(f"route_samples: step_s must be a positive number of seconds, not {step_s!r}")
    robots = tuple(robot_samples(r, grid, step_s, plan.end) for r in plan.routes)  # end: back at a depot
    return PlanSamples(robots=robots, step_s=step_s, crs=grid.crs,
                       origin_xy=tuple(float(v) for v in grid.origin_xy))


@dataclass(frozen=True)
class Curve:
    """Explored share over time of one fleet size's plan."""

    fleet_size: int
    time_s: np.ndarray
    percent: np.ndarray  # of the cells ERR is a share of
    chosen: bool  # the plan the outputs show
    kind: str = ""  # "" (a fleet size tried), BEYOND_TRT or MOST_BY_TRT (the best efforts)


BEYOND_TRT = "ERR beyond TRT"  # the best effort: the earliest the whole fleet meets ERR, after the TRT
MOST_BY_TRT = "most explored by TRT"  # the best effort exploring the most cells by the TRT


@dataclass(frozen=True)
class RobotInfo:
    """A robot's battery figures (J): full capacity and the reserve it keeps."""

    capacity_J: float
    reserve_J: float


@dataclass(frozen=True)
class RunView:
    """What the plots, exports and HTML report read of one run (a live result or a plan file)."""

    summary: dict  # the run's summary (plan.json ``summary``)
    grid: Grid
    plan: Plan | None  # the plan the outputs show (the answer, else a best effort)
    samples: PlanSamples | None
    step_s: float
    curves: tuple[Curve, ...]
    robots: dict[str, RobotInfo]
    base_xy: tuple[float, float]  # base station, local metres from the SW corner
    start_xy: tuple[tuple[float, float], ...]  # start of each robot of the plan (local metres)
    notes: tuple[str, ...] = ()
    unreachable: np.ndarray | None = None  # (rows, cols) bool: explorable cells no robot of the fleet can reach
    start_time: datetime | None = None  # the mission's wall-clock start (mission ``start_time``), if given
    depot_xy: tuple[tuple[float, float], ...] = ()  # depots of ``return.to`` (a list; local metres), docs/return.md

    @property
    def name(self) -> str:
        return self.summary["mission"]


def _curve(plan: Plan, step_s: float, chosen: bool, kind: str = "") -> Curve:
    steps = np.arange(plan.coverage.size)
    return Curve(plan.fleet_size, steps * step_s, 100.0 * plan.coverage / max(plan.n_explorable, 1), chosen, kind)


def _robot_infos(mission) -> dict[str, RobotInfo]:
    b = mission.spec.battery
    return {m.robot_id: RobotInfo(m.profile.battery_J, m.profile.battery_J * b.reserve_percent / 100.0)
            for m in mission.fleet}


def run_view(result) -> RunView:
    """The view of a live run (``sarplan.fleet.MissionResult``)."""
    from sarplan.problem import base_station_xy
    from sarplan.report import summary

    m, grid, chosen = result.mission, result.grid, result.chosen
    plan = chosen.outcome.plan if chosen else None
    plans = [e for e in result.tried if e.outcome.plan is not None]
    for extra in (result.best_effort, result.max_coverage):
        if extra is not None and extra.outcome.plan is not None and extra not in plans:
            plans.append(extra)
    kinds = {id(result.best_effort): BEYOND_TRT, id(result.max_coverage): MOST_BY_TRT}
    tried = {id(e) for e in result.tried}
    curves = tuple(_curve(e.outcome.plan, m.step_s, e is chosen, "" if id(e) in tried else kinds.get(id(e), ""))
                   for e in plans)
    costs = result.tried[-1].problem.costs if result.tried else None
    return _view(summary(result), m, grid, plan, curves, base_station_xy(m, grid), costs)


def _unreachable(mission, grid: Grid, costs) -> np.ndarray | None:
    """Explorable cells no robot of the fleet can reach, as a (rows, cols) mask (None without costs)."""
    from sarplan.problem import reachable_cells

    if costs is None:
        return None
    return (grid.explorable & ~reachable_cells(mission, grid, costs)).reshape(grid.rows, grid.cols)


def _view(s: dict, mission, grid: Grid, plan: Plan | None, curves, base_xy, costs=None) -> RunView:
    centres = grid.centres_xy()
    starts = tuple(tuple(map(float, centres[r.start_cell])) for r in plan.routes) if plan else ()
    return RunView(summary=s, grid=grid, plan=plan, step_s=mission.step_s,
                   samples=route_samples(plan, grid, mission.step_s) if plan else None,
                   curves=tuple(curves), robots=_robot_infos(mission), base_xy=tuple(map(float, base_xy)),
                   start_xy=starts, notes=tuple(s.get("notes", ())), unreachable=_unreachable(mission, grid, costs),
                   start_time=mission.spec.start_time, depot_xy=_depots_xy(mission, grid))


def _depots_xy(mission, grid: Grid) -> tuple[tuple[float, float], ...]:
    """Cell centres of the mission's depots (``return.to`` as a list; ``base`` is the base station)."""
    from sarplan.problem import resolve_cell

    to = mission.spec.finish.to if mission.spec.finish is not None else None
    if not isinstance(to, list):
        return ()
    centres = grid.centres_xy()
    return tuple(tuple(map(float, centres[resolve_cell(mission, grid, d, f"return.to.{i}")])) for i, d in enumerate(to))


def document_view(doc, mission, grid: Grid, basis_cells: int, costs=None) -> RunView:
    """The view of a finished run: its parsed plan file ``doc`` and the mission it answers.

    Only the plans the file holds have curves (the chosen plan and the most-coverage one)."""
    from sarplan.problem import base_station_xy
    from sarplan.report import plan_from_document
    from dataclasses import replace

    plans = []
    for which in ("plan", "max_coverage_plan"):
        p = plan_from_document(doc, which)
        if p is not None:
            plans.append(replace(p, n_explorable=basis_cells))
    s = doc.summary.model_dump()
    s_be = s.get("best_effort")
    first = "" if s["feasible"] else BEYOND_TRT if s_be is not None else MOST_BY_TRT
    curves = [_curve(p, mission.step_s, k == 0 and doc.plan is not None,
                     first if k == 0 and doc.plan is not None else MOST_BY_TRT) for k, p in enumerate(plans)]
    return _view(s, mission, grid, plans[0] if doc.plan is not None else None, curves, base_station_xy(mission, grid),
                 costs)
