"""Problem stage: grid + per-profile costs + the first k robots + ERR + horizon."""

from __future__ import annotations

import math

import numpy as np

from sarplan.costs import arc_costs, energy_to_reach, transmit_factor
from sarplan.errors import InputError
from sarplan.mission import Mission
from sarplan.mission.schema import Point
from sarplan.types import ArcCosts, Grid, Problem, RobotSpec


def resolve_cell(mission: Mission, grid: Grid, point: Point, field: str) -> int:
    """Grid cell of a mission point; InputError if outside the grid or blocked."""
    if point.cell is not None:
        row, col = point.cell
    else:
        if point.xy_m is not None:
            x, y = point.xy_m
        else:
            from sarplan.terrain.geo import lonlat_to_local

            if grid.crs is None:
                raise InputError(
                    f"{mission.source}: field '{field}.latlon': the area is not placed on the map "
                    "(give area.centre or area.polygon), use cell or xy_m instead"
                )
            lat, lon = point.latlon
            x, y = lonlat_to_local(grid, lon, lat)
        row, col = int(math.floor(y / grid.cell_size_m)), int(math.floor(x / grid.cell_size_m))
    if not (0 <= row < grid.rows and 0 <= col < grid.cols):
        raise InputError(
            f"{mission.source}: field '{field}': cell [{row}, {col}] is outside the "
            f"{grid.rows} x {grid.cols} grid"
        )
    if grid.blocked[row, col]:
        raise InputError(f"{mission.source}: field '{field}': cell [{row}, {col}] is blocked")
    return grid.cell_of(row, col)


def base_station_xy(mission: Mission, grid: Grid) -> tuple[float, float]:
    """Base station position in local metres (default: the mission's start)."""
    spec = mission.spec
    point = spec.base_station or spec.start
    field = "base_station" if spec.base_station else "start"
    if point.xy_m is not None:
        return tuple(point.xy_m)
    if point.latlon is not None:
        from sarplan.terrain.geo import lonlat_to_local

        if grid.crs is None:
            raise InputError(f"{mission.source}: field '{field}.latlon': the area is not placed on the map")
        return tuple(lonlat_to_local(grid, point.latlon[1], point.latlon[0]))
    row, col = point.cell
    if not (0 <= row < grid.rows and 0 <= col < grid.cols):
        raise InputError(f"{mission.source}: field '{field}': cell [{row}, {col}] is outside the grid")
    return ((col + 0.5) * grid.cell_size_m, (row + 0.5) * grid.cell_size_m)


def fleet_costs(mission: Mission, grid: Grid) -> dict[str, ArcCosts]:
    """Costs for every distinct (profile, speed) in the fleet, keyed by a cost name."""
    radio = mission.spec.radio
    tx = transmit_factor(
        grid, base_station_xy(mission, grid), radio.reference_distance_m, radio.path_loss_exponent,
        radio.radiated_share, radio.max_factor,
    )
    out: dict[str, ArcCosts] = {}
    for member in mission.fleet:
        key = cost_key(member.profile.name, member.speed_mps)
        if key not in out:
            out[key] = arc_costs(
                grid,
                member.profile,
                member.speed_mps,
                mission.spec.epoch_s,
                mission.spec.conventions.moves,
                tx,
            )
    return out


def cost_key(profile_name: str, speed_mps: float) -> str:
    """Name of a cost table: one per (profile, speed)."""
    return f"{profile_name}@{speed_mps:g}mps"


def build_problem(
    mission: Mission,
    fleet_size: int,
    grid: Grid,
    costs: dict[str, ArcCosts] | None = None,
    horizon_epochs: int | None = None,
) -> Problem:
    """The planning problem for the first ``fleet_size`` robots of the mission's fleet."""
    spec = mission.spec
    costs = costs if costs is not None else fleet_costs(mission, grid)
    n_explorable = int(grid.explorable.sum())
    if n_explorable == 0:
        raise InputError(f"{mission.source}: every cell of the area is blocked: nothing to explore")
    robots = []
    for i, member in enumerate(mission.fleet[:fleet_size]):
        field = "start" if member.start is spec.start else f"fleet.start (robot {member.robot_id})"
        start = resolve_cell(mission, grid, member.start, field)
        battery = member.profile.battery_J * spec.battery.initial_percent / 100.0
        robots.append(
            RobotSpec(
                robot_id=member.robot_id,
                profile=cost_key(member.profile.name, member.speed_mps),
                start_cell=start,
                battery_J=battery,
                reserve_J=member.profile.battery_J * spec.battery.reserve_percent / 100.0,
            )
        )
    return_J = {}
    if spec.battery.return_to_start:
        for key in {r.profile for r in robots}:
            # every robot of a cost key may start elsewhere: keep one table per start cell
            for start in {r.start_cell for r in robots if r.profile == key}:
                return_J[f"{key}#{start}"] = energy_to_reach(costs[key], grid.n_cells, start)
    trt = mission.trt_epochs
    return Problem(
        grid=grid,
        robots=tuple(robots),
        costs=costs,
        epoch_s=spec.epoch_s,
        required_cells=required_cells(spec.err, n_explorable),
        horizon_epochs=horizon_epochs if horizon_epochs is not None else trt,
        trt_epochs=trt,
        start_explored=spec.conventions.start_explored,
        return_to_start=spec.battery.return_to_start,
        return_J=return_J,
    )


def required_cells(err: float, n_explorable: int) -> int:
    """Explored cells needed for ERR (a fraction of the explorable cells), rounded up."""
    return int(min(n_explorable, math.ceil(err * n_explorable - 1e-9)))


def return_energy(problem: Problem, robot: RobotSpec) -> np.ndarray | None:
    """Per-cell energy the robot must keep to get back to its start, or None."""
    if not problem.return_to_start:
        return None
    return problem.return_J[f"{robot.profile}#{robot.start_cell}"]
