"""Problem stage: grid + per-robot cost tables + the robots to plan + ERR + horizon."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from sarplan.costs import arc_costs, energy_to_reach, epochs_from, transmit_factor
from sarplan.errors import InputError
from sarplan.grid import blocked_why, nearest_free
from sarplan.mission import Mission
from sarplan.mission.schema import Point
from sarplan.types import ArcCosts, Grid, Problem, RobotSpec, Sight

SIGHT_TOL_M = 1e-9  # a cell centre exactly at the sensing range senses the cell


def point_rc(mission: Mission, grid: Grid, point: Point, field: str) -> tuple[int, int]:
    """[row, col] of a mission point (a cell, local metres or lat/lon), inside the grid or not."""
    if point.cell is not None:
        return tuple(point.cell)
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
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"{mission.source}: field '{field}': the position is not a finite place on the grid")
    return int(math.floor(y / grid.cell_size_m)), int(math.floor(x / grid.cell_size_m))


def inside(grid: Grid, rc: tuple[int, int]) -> bool:
    """True when [row, col] is a cell of the grid."""
    return 0 <= rc[0] < grid.rows and 0 <= rc[1] < grid.cols


def resolve_cell(mission: Mission, grid: Grid, point: Point, field: str) -> int:
    """Grid cell of a mission point; InputError if outside the grid or blocked."""
    row, col = point_rc(mission, grid, point, field)
    if not inside(grid, (row, col)):
        raise InputError(
            f"{mission.source}: field '{field}': cell [{row}, {col}] is outside the "
            f"{grid.rows} x {grid.cols} grid"
        )
    if grid.blocked[row, col]:
        raise InputError(f"{mission.source}: field '{field}': cell [{row}, {col}] is blocked: "
                         f"{blocked_why(grid, (row, col))}; {nearest_free(grid, (row, col))}")
    from sarplan.terrain.zones import refuse_edge_zone

    refuse_edge_zone(mission, grid, (row, col), field)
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
    """Cost tables for every distinct (figures, speed) in the fleet, keyed as ``member_cost_keys``.

    Two fleet groups of one profile with different ``overrides`` get two tables: every
    robot is planned (and validated) with its own figures.
    """
    radio = mission.spec.radio
    tx = transmit_factor(
        grid, base_station_xy(mission, grid), radio.reference_distance_m, radio.path_loss_exponent,
        radio.radiated_share, radio.max_factor,
    )
    out: dict[str, ArcCosts] = {}
    for key, member in zip(member_cost_keys(mission), mission.fleet):
        if key not in out:
            out[key] = arc_costs(grid, member.profile, member.speed_mps, mission.step_s,
                                 mission.spec.conventions.moves, tx, continuous=mission.continuous)
    return out


def member_cost_keys(mission: Mission) -> tuple[str, ...]:
    """Per fleet member, the name of its cost table: ``profile@speed``, plus a digest of the
    profile's figures where one name and speed stand for several sets of figures."""
    plain = [f"{m.profile.name}@{m.speed_mps:g}mps" for m in mission.fleet]
    digests = [_figures_digest(m.profile) for m in mission.fleet]
    variants: dict[str, set[str]] = {}
    for key, digest in zip(plain, digests):
        variants.setdefault(key, set()).add(digest)
    return tuple(key if len(variants[key]) == 1 else f"{key}~{digest}" for key, digest in zip(plain, digests))


def _figures_digest(profile) -> str:
    """Short digest of every figure of a profile (independent of where it is listed)."""
    text = json.dumps(profile.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:6]


def reachable_by_table(mission: Mission, grid: Grid, costs: dict[str, ArcCosts]) -> dict[str, tuple[np.ndarray, list[int]]]:
    """Per cost table: (flat bool mask of the cells its robots can reach from their starts, the starts)."""
    starts: dict[str, set[int]] = {}
    for key, member in zip(member_cost_keys(mission), mission.fleet):
        starts.setdefault(key, set()).add(resolve_cell(mission, grid, member.start, _start_field(mission, member)))
    out = {}
    for key, cells in starts.items():
        reach = np.zeros(grid.n_cells, dtype=bool)
        for start in sorted(cells):
            reach |= np.isfinite(epochs_from(costs[key], grid.n_cells, start))
        out[key] = (reach, sorted(cells))
    return out


def reachable_cells(mission: Mission, grid: Grid, costs: dict[str, ArcCosts]) -> np.ndarray:
    """Flat bool mask of explorable cells some robot of the fleet can explore: those it can reach
    from its start, and the cells of areas explored from their edge that those sense."""
    reach = np.zeros(grid.n_cells, dtype=bool)
    for mask, _ in reachable_by_table(mission, grid, costs).values():
        reach |= mask
    return observed_by(edge_sight(grid), reach) & grid.explorable


# ---------------------------------------------------------------- what a visit explores (docs/zones.md)

def edge_sight(grid: Grid) -> Sight | None:
    """The cells of areas explored from their edge that each open cell senses (None: no such area).

    Open cell ``s`` senses edge cell ``e`` when the centre of ``s`` lies within the zone's
    ``sensing_range_m`` of the nearest point of ``e`` (the square); no line of sight is asked.
    Built once per grid and kept with it (the problem and ``reachable_cells`` both ask).
    """
    cache = grid.__dict__
    if "_edge_sight" not in cache:
        cache["_edge_sight"] = _edge_sight(grid)
    return cache["_edge_sight"]


def _edge_sight(grid: Grid) -> Sight | None:
    zones = [z for z in grid.zones if z.from_edge]
    if not zones:
        return None
    closed = np.zeros(grid.n_cells, dtype=bool)
    for z in zones:
        closed |= z.cells.reshape(-1)
    open_ = ~grid.blocked.reshape(-1) & ~closed
    pairs = [_sight_pairs(grid, z, open_) for z in zones]
    pairs = np.unique(np.concatenate(pairs), axis=0)  # one array per zone, and there is one at least
    indptr = np.concatenate([[0], np.cumsum(np.bincount(pairs[:, 0], minlength=grid.n_cells))]).astype(np.int64)
    return Sight(indptr, pairs[:, 1].astype(np.int64))  # np.unique sorts by seer, then by cell


def _sight_pairs(grid: Grid, zone, open_: np.ndarray) -> np.ndarray:
    """(seer, edge cell) pairs of one zone: open seers within its range of the explorable cells it closes."""
    size, rng = grid.cell_size_m, zone.sensing_range_m
    reach = int(np.ceil(rng / size + 0.5))
    edge = np.flatnonzero(zone.cells.reshape(-1) & grid.explorable)
    er, ec = np.divmod(edge, grid.cols)
    out = []
    for dr in range(-reach, reach + 1):
        for dc in range(-reach, reach + 1):
            gap = np.hypot(max(abs(dr) - 0.5, 0.0), max(abs(dc) - 0.5, 0.0)) * size  # centre to square
            if gap > rng + SIGHT_TOL_M:
                continue
            r, c = er + dr, ec + dc
            ok = (r >= 0) & (r < grid.rows) & (c >= 0) & (c < grid.cols)
            seer = r[ok] * grid.cols + c[ok]
            keep = open_[seer]
            out.append(np.column_stack([seer[keep], edge[ok][keep]]))
    return np.concatenate(out) if out else np.zeros((0, 2), np.int64)


def sight_rows(sight: Sight) -> np.ndarray:
    """Per entry of ``sight.indices``: the cell that senses it (the relation's row)."""
    return np.repeat(np.arange(len(sight.indptr) - 1), np.diff(sight.indptr))


def observed_by(sight: Sight | None, visited: np.ndarray) -> np.ndarray:
    """Flat bool mask: the visited cells and every edge cell one of them senses."""
    out = np.asarray(visited, dtype=bool).copy()
    if sight is not None and out.any():
        out[sight.indices[out[sight_rows(sight)]]] = True
    return out


def arrival_explores(sight: Sight | None, explorable, explored, cell: int) -> tuple[bool, tuple[int, ...]]:
    """What an arrival in ``cell`` explores, given ``explored`` (per cell, truthy when explored):
    (``cell`` itself, when explorable and unexplored; the unexplored edge cells it senses).

    The one rule every planner, the timeline and the validator apply (docs/zones.md)."""
    own = bool(explorable[cell]) and not explored[cell]
    if sight is None:
        return own, ()
    return own, tuple(int(e) for e in sight.of(cell) if not explored[e])


def sensed_cells(sight: Sight | None, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For arrivals in ``cells``: (index of the arrival, cell it may explore) pairs, the arrival
    cell itself and each edge cell it senses (the covering models' view of a visit)."""
    cells = np.asarray(cells, dtype=np.int64)
    own = np.arange(cells.size)
    if sight is None or sight.indices.size == 0:
        return own, cells
    count = np.diff(sight.indptr)[cells]
    idx = np.repeat(own, count)
    starts = np.repeat(sight.indptr[cells], count)
    offs = np.arange(idx.size) - np.repeat(np.cumsum(count) - count, count)
    return np.concatenate([own, idx]), np.concatenate([cells, sight.indices[starts + offs]])


def err_basis_cells(mission: Mission, grid: Grid, costs: dict[str, ArcCosts]) -> int:
    """Number of cells ERR is a share of: the explorable cells, or those the fleet can reach."""
    if mission.spec.conventions.err_of == "reachable":
        return int(reachable_cells(mission, grid, costs).sum())
    return int(grid.explorable.sum())


def _start_field(mission: Mission, member) -> str:
    """The mission field a robot's start comes from: ``start``, ``fleet.N.start`` or
    ``fleet.N.robots.M.start`` (the robot named where several share the field)."""
    spec = mission.spec
    if member.start is spec.start:
        return "start"
    group = spec.fleet[member.group]
    if member.start is group.start:
        return f"fleet.{member.group}.start"
    for j, entry in enumerate(group.robots or ()):
        if entry.start is member.start:
            return f"fleet.{member.group}.robots.{j}.start"
    return f"fleet.{member.group}.start"


def build_problem(
    mission: Mission,
    fleet_size: int,
    grid: Grid,
    costs: dict[str, ArcCosts] | None = None,
    horizon_epochs: int | None = None,
    members: tuple[int, ...] | None = None,
    basis_cells: int | None = None,
) -> Problem:
    """The planning problem for ``fleet_size`` robots of the mission's fleet.

    ``members`` gives the order in which robots join (indices into ``mission.fleet``;
    default: as listed); the first ``fleet_size`` of them are planned. ``basis_cells``
    (the number of cells ERR is a share of) is computed when not given.
    """
    spec = mission.spec
    costs = costs if costs is not None else fleet_costs(mission, grid)
    if int(grid.explorable.sum()) == 0:
        raise InputError(f"{mission.source}: every cell of the area is blocked: nothing to explore")
    basis = basis_cells if basis_cells is not None else err_basis_cells(mission, grid, costs)
    keys = member_cost_keys(mission)
    order = members if members is not None else tuple(range(len(mission.fleet)))
    robots = []
    for i in order[:fleet_size]:
        member = mission.fleet[i]
        start = resolve_cell(mission, grid, member.start, _start_field(mission, member))
        _check_start_zone(mission, grid, member, start)
        robots.append(
            RobotSpec(
                robot_id=member.robot_id,
                profile=keys[i],
                start_cell=start,
                battery_J=member.charge_J,
                reserve_J=member.profile.battery_J * spec.battery.reserve_percent / 100.0,
                free_from=free_from_steps(mission, member),
            )
        )
    return_J = {}
    if spec.battery.return_to_start:
        for key in {r.profile for r in robots}:
            # every robot of a cost key may start elsewhere: keep one table per start cell
            for start in {r.start_cell for r in robots if r.profile == key}:
                return_J[f"{key}#{start}"] = energy_to_reach(costs[key], grid.n_cells, start)
    trt = mission.trt_epochs
    finish = finish_fields(mission, grid, keys, order[:fleet_size])
    return Problem(
        grid=grid,
        robots=tuple(robots),
        costs=costs,
        epoch_s=mission.step_s,
        required_cells=required_cells(spec.err, basis),
        horizon_epochs=horizon_epochs if horizon_epochs is not None else trt,
        trt_epochs=trt,
        start_explored=spec.conventions.start_explored,
        return_to_start=spec.battery.return_to_start,
        return_J=return_J,
        err_basis_cells=basis,
        continuous=mission.continuous,
        sight=edge_sight(grid),
        **finish,
    )


def _check_start_zone(mission: Mission, grid: Grid, member, start: int) -> None:
    """InputError when a robot starts in a zone its type may not enter (docs/zones.md)."""
    if not grid.zones:
        return
    from sarplan.terrain.zones import zone_at

    rc = grid.row_col(start)
    z = zone_at(grid, rc, member.profile.name, member.profile.kind)
    if z is not None:  # (a start inside an area explored from its edge is refused by resolve_cell)
        raise InputError(f"{mission.source}: field '{_start_field(mission, member)}': robot {member.robot_id} "
                         f"({member.profile.kind}) starts in cell [{rc[0]}, {rc[1]}], inside zone {z.name!r} "
                         f"({z.reason}), which only {', '.join(z.passable_to)} may enter")


def finish_fields(mission: Mission, grid: Grid, keys: tuple[str, ...], members) -> dict:
    """The Problem's ``return`` fields: power down, depot cells, swap steps, full charges (docs/return.md)."""
    rule = mission.spec.finish
    if rule is None:  # robots stay where they finish; in real time they power down once done,
        # in the paper's epoch model they idle to the end as the paper charges them
        return {"power_down": True} if mission.continuous else {}
    out = {"power_down": rule.power_down}
    if rule.to == "stay":
        return out
    if rule.to == "base":
        spec = mission.spec
        point, name = (spec.base_station, "base_station") if spec.base_station else (spec.start, "start")
        depots = [resolve_cell(mission, grid, point, name)]  # the field to fix: the base station (or start)
    else:
        depots = [resolve_cell(mission, grid, p, f"return.to.{i}") for i, p in enumerate(rule.to)]
    out["depots"] = tuple(sorted(set(depots)))
    out["bays"] = depot_bays(mission, rule, depots)
    if rule.swap_s is not None:
        out["swap_steps"] = max(1, int(math.ceil(rule.swap_s / mission.step_s - 1e-9)))
        out["full_J"] = {keys[i]: float(mission.fleet[i].profile.battery_J) for i in members}
    return out


def depot_bays(mission: Mission, rule, depots: list[int]) -> dict[int, int]:
    """Depot cell -> swap bays (``return.capacity``, a depot's own ``capacity`` first); absent: no limit.
    InputError for a cell named twice as a depot when bays are given (whose bays would it have?)."""
    own = [d.capacity for d in rule.to] if isinstance(rule.to, list) else [None]
    bays = [c if c is not None else rule.capacity for c in own]
    out: dict[int, int] = {}
    for i, (cell, n) in enumerate(zip(depots, bays)):
        if depots.index(cell) != i and any(b is not None for b in bays):
            raise InputError(f"{mission.source}: field 'return.to.{i}': the same cell as return.to.{depots.index(cell)}; "
                             "with swap bays (capacity) give each depot once")
        if n is not None:
            out[cell] = n
    return out


def free_from_steps(mission: Mission, member) -> int:
    """Planning steps before a robot still on its way is free to move (``available_from_s``, rounded up)."""
    return int(math.ceil(member.available_from_s / mission.step_s - 1e-9))


def problem_of_robots(mission: Mission, grid: Grid, costs: dict[str, ArcCosts], robot_ids, source: str,
                      field: str) -> Problem:
    """The problem for the named robots of the mission's fleet, in that order (e.g. a plan file's).

    InputError (naming ``source`` and ``field``) for an id the mission does not have, or one named twice.
    """
    index = {m.robot_id: i for i, m in enumerate(mission.fleet)}
    members = []
    for j, rid in enumerate(robot_ids):
        if rid not in index:
            raise InputError(f"{source}: field '{field}.{j}': robot {rid!r} is not in the mission's fleet "
                             f"({', '.join(list(index)[:6])}{', ...' if len(index) > 6 else ''})")
        if index[rid] in members:
            raise InputError(f"{source}: field '{field}.{j}': robot {rid!r} is named twice")
        members.append(index[rid])
    return build_problem(mission, len(members), grid, costs, members=tuple(members))


def required_cells(err: float, n_explorable: int) -> int:
    """Explored cells needed for ERR (a fraction of the explorable cells), rounded up."""
    return int(min(n_explorable, math.ceil(err * n_explorable - 1e-9)))


def return_energy(problem: Problem, robot: RobotSpec) -> np.ndarray | None:
    """Per-cell energy the robot must keep to get back to its start (or, in a return plan, to the
    nearest depot: motion, base and exploring on the way, ``solvers.homing``), or None."""
    if problem.returns:
        from sarplan.solvers.homing import robot_home

        back = robot_home(problem, robot).cost_J()
        if problem.return_to_start:  # both asked: keep the larger
            back = np.maximum(back, problem.return_J[f"{robot.profile}#{robot.start_cell}"])
        return back
    if not problem.return_to_start:
        return None
    return problem.return_J[f"{robot.profile}#{robot.start_cell}"]
