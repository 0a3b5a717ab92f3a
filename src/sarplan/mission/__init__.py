"""Mission files: read, validate and resolve a mission (profiles, speeds, conventions)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from sarplan import limits as L
from sarplan.errors import InputError, format_validation_error
from sarplan.io import load_yaml
from sarplan.mission.schema import FleetGroup, MissionSpec, Point
from sarplan.profiles import RobotProfile, load_profile, parse_profile

__all__ = ["Mission", "FleetMember", "load_mission", "parse_mission", "as_continuous", "MissionSpec", "Point", "rectangle_cells",
           "check_cell_count", "check_rp_size", "area_fields"]

_METRES_PER_DEGREE = 111_320.0  # along a meridian, and along the equator (scaled by cos(lat))
EPOCH_SPEED_MPS = 1.0  # epoch timing's default speed_mps (with epoch_s it sets the cell size)


def epoch_speed_mps(spec: MissionSpec) -> float:
    """The mission's speed_mps in epoch timing: as given, else ``EPOCH_SPEED_MPS``."""
    return spec.speed_mps if spec.speed_mps is not None else EPOCH_SPEED_MPS


@dataclass(frozen=True)
class FleetMember:
    """One robot of the available fleet (TFS), resolved from its fleet group."""

    robot_id: str
    profile: RobotProfile
    speed_mps: float
    start: Point
    charge_J: float  # charge at the start, resolved here (``_charge_J``): the one home of a robot's start charge
    available_from_s: float = 0.0  # free to move from then on (a robot still on its way)
    cost: float = 0.0  # per robot sent (fleet.N.cost)
    group: int = 0  # index of its fleet group (for error messages)


@dataclass(frozen=True)
class Mission:
    """A validated mission: the spec, where it was read from, and the resolved fleet."""

    spec: MissionSpec
    source: str
    base_dir: Path
    fleet: tuple[FleetMember, ...]  # all TFS robots, in the order they are added

    @property
    def continuous(self) -> bool:
        """True in continuous timing (moves take their real travel time)."""
        return self.spec.timing == "continuous"

    @property
    def cell_size_m(self) -> float:
        """Grid cell size (m): the area's, else speed x epoch (epochs) or DEFAULT_CELL_SIZE_M (continuous)."""
        if self.spec.area.cell_size_m:
            return self.spec.area.cell_size_m
        return L.DEFAULT_CELL_SIZE_M if self.continuous else epoch_speed_mps(self.spec) * self.spec.epoch_s

    @property
    def trt_s(self) -> float:
        """TRT in seconds."""
        s = self.spec
        return s.trt_s if s.trt_s is not None else s.trt_epochs * s.epoch_s

    @property
    def step_s(self) -> float:
        """The planners' time step (s): epoch_s in epoch timing; in continuous timing
        ``planning_step_s``, else the quickest move of the fleet over STEPS_PER_QUICKEST_MOVE
        (over fewer, a whole number, where the TRT would be more than MAX_TRT_STEPS steps;
        docs/timing.md)."""
        s = self.spec
        if not self.continuous:
            return s.epoch_s
        if s.planning_step_s is not None:
            return s.planning_step_s
        # a whole number of steps per quickest move (a straight move on the flat is then exact),
        # at most STEPS_PER_QUICKEST_MOVE, fewer where the TRT would exceed MAX_TRT_STEPS steps
        quick = self.quickest_move_s
        per_move = min(L.STEPS_PER_QUICKEST_MOVE, math.floor(quick / (self.trt_s / L.MAX_TRT_STEPS)))
        return quick / max(1, per_move)

    @property
    def quickest_move_s(self) -> float:
        """Quickest move of any robot of the fleet: one cell on the flat at its speed, plus its dwell."""
        return min(self.cell_size_m / m.speed_mps + m.profile.dwell_s for m in self.fleet)

    @property
    def trt_epochs(self) -> int:
        """TRT in whole planning steps (``step_s``; epochs in epoch timing), rounded down."""
        s = self.spec
        if s.trt_epochs is not None:
            return s.trt_epochs
        return int(math.floor(s.trt_s / self.step_s + 1e-9))

    @property
    def best_effort_horizon_epochs(self) -> int:
        """Longest plan looked for when TRT cannot be met, in planning steps: max_horizon_epochs
        (epochs of epoch_s) or max(4 TRT, TRT + 50 epochs)."""
        per_epoch = self.spec.epoch_s / self.step_s
        if self.spec.max_horizon_epochs:
            steps = int(math.floor(self.spec.max_horizon_epochs * per_epoch + 1e-9))
        else:
            steps = max(4 * self.trt_epochs, self.trt_epochs + int(math.ceil(50 * per_epoch)))
        return min(steps, L.MAX_PLAN_STEPS) if self.continuous else steps

    @property
    def cost_tables(self) -> int:
        """Distinct (figures, speed) pairs of the fleet: one cost table each (``problem.member_cost_keys``)."""
        return len({(m.profile.model_dump_json(), m.speed_mps) for m in self.fleet})


def as_continuous(data: dict) -> dict:
    """An epoch-timing mission mapping as the same mission in continuous timing: TRT in
    seconds, the cell size kept (speed x epoch when it was the default), no ``moves`` rule,
    and an epoch-only solver method replaced by ``auto``. Used to compare the timings."""
    import copy

    d = copy.deepcopy(data)
    d["timing"] = "continuous"
    epoch = d.get("epoch_s", 10.0)
    if "trt_epochs" in d:
        d["trt_s"] = d.pop("trt_epochs") * epoch
    d.setdefault("area", {})
    d["area"].setdefault("cell_size_m", d.get("speed_mps", EPOCH_SPEED_MPS) * epoch)
    d.get("conventions", {}).pop("moves", None)
    if d.get("solver", {}).get("method") in ("milp", "rp"):
        d["solver"]["method"] = "auto"
    return d


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission YAML file; raises InputError naming the field."""
    path = Path(path)
    data = load_yaml(path, "mission file")
    return parse_mission(data, source=str(path), base_dir=path.parent)


def parse_mission(data: dict, source: str = "mission", base_dir: Path | None = None) -> Mission:
    """Validate a mission mapping and resolve its fleet."""
    base_dir = base_dir or Path(".")
    try:
        spec = MissionSpec.model_validate(data)
    except ValidationError as exc:
        raise InputError(format_validation_error(source, exc)) from None
    _check_horizon(spec, source)
    from sarplan.solvers import method_backend_problem

    if why := method_backend_problem(spec.solver.method, spec.solver.backend):
        raise InputError(f"{source}: field 'solver.backend': {why}")
    fleet: list[FleetMember] = []
    for gi, group in enumerate(spec.fleet):
        profile = _resolve_profile(group, gi, source, base_dir)
        speed = group.speed_mps or spec.speed_mps or (profile.max_speed_mps if spec.timing == "continuous"
                                                      else EPOCH_SPEED_MPS)
        if speed > profile.max_speed_mps + 1e-12:
            where = f"fleet.{gi}.speed_mps" if group.speed_mps else "speed_mps"
            raise InputError(
                f"{source}: field '{where}': {speed:g} m/s is above the maximum speed "
                f"{profile.max_speed_mps:g} m/s of profile {profile.name!r} "
                f"(lower it, or raise it with fleet.{gi}.overrides.max_speed_mps)"
            )
        fleet.extend(_group_members(spec, group, gi, profile, speed, fleet, source))
    _check_robot_names(fleet, source)
    mission = Mission(spec=spec, source=source, base_dir=base_dir, fleet=tuple(fleet))
    _check_area_size(mission)
    _check_steps(mission)
    return mission


def _group_members(spec: MissionSpec, group: FleetGroup, gi: int, profile: RobotProfile, speed: float,
                   before: list[FleetMember], source: str) -> list[FleetMember]:
    """The robots of fleet group ``gi``: named ``<profile>-<n>`` (numbered per profile) unless
    the group lists them, each with its own charge, start and availability."""
    from sarplan.mission.schema import RobotEntry

    count = group.count if group.count is not None else spec.tfs
    entries = group.robots or [RobotEntry() for _ in range(count)]
    numbered = sum(1 for m in before if m.profile.name == profile.name)
    out = []
    for ri, entry in enumerate(entries):
        where = f"fleet.{gi}.robots.{ri}"
        charge = _charge_J(spec, entry, profile, where, source)
        out.append(FleetMember(
            robot_id=entry.name or f"{profile.name}-{numbered + ri + 1}", profile=profile, speed_mps=speed,
            start=entry.start or group.start or spec.start, charge_J=charge,
            available_from_s=entry.available_from_s, cost=group.cost, group=gi))
    return out


def _charge_J(spec: MissionSpec, entry, profile: RobotProfile, where: str, source: str) -> float:
    """A robot's charge at the start (J): as given, else battery.initial_percent of its battery."""
    if entry.charge_J is not None:
        if entry.charge_J > profile.battery_J * (1 + 1e-12):
            raise InputError(f"{source}: field '{where}.charge_J': {entry.charge_J:g} J is more than the "
                             f"{profile.battery_J:g} J battery of profile {profile.name!r}")
        return float(entry.charge_J)
    percent = entry.charge_percent if entry.charge_percent is not None else spec.battery.initial_percent
    return profile.battery_J * percent / 100.0


def _check_robot_names(fleet: list[FleetMember], source: str) -> None:
    """InputError naming the field when two robots of the fleet have one name."""
    seen: dict[str, FleetMember] = {}
    for m in fleet:
        if m.robot_id in seen:
            first = seen[m.robot_id]
            raise InputError(f"{source}: field 'fleet.{m.group}.robots': robot name {m.robot_id!r} is given twice "
                             f"(also in fleet.{first.group}); name every robot once")
        seen[m.robot_id] = m


def _check_steps(mission: Mission) -> None:
    """Continuous timing: a planning step no longer than the quickest move, a TRT of at least one step."""
    if not mission.continuous:
        return
    step, quick, src = mission.step_s, mission.quickest_move_s, mission.source
    if step > quick + 1e-9:
        raise InputError(f"{src}: field 'planning_step_s': {step:g} s is longer than the quickest move "
                         f"({quick:.4g} s, one cell at the fleet's top speed): give at most that")
    if mission.trt_epochs < 1:
        raise InputError(f"{src}: field 'trt_s': {mission.trt_s:g} s is shorter than one planning step ({step:g} s)")
    if mission.trt_epochs > L.MAX_TRT_STEPS:
        raise InputError(f"{src}: field 'planning_step_s': the TRT is {mission.trt_epochs:,} steps of {step:g} s, "
                         f"more than the {L.MAX_TRT_STEPS:,} sarplan plans (give a longer step or leave it out)")


def _check_horizon(spec: MissionSpec, source: str) -> None:
    """TRT at least one epoch and at most MAX_TRT_EPOCHS; a best-effort horizon not below the TRT."""
    if spec.timing == "continuous":
        if spec.max_horizon_epochs is not None and spec.max_horizon_epochs * spec.epoch_s < spec.trt_s:
            raise InputError(
                f"{source}: field 'max_horizon_epochs': {spec.max_horizon_epochs} epochs of {spec.epoch_s:g} s is "
                f"shorter than the TRT ({spec.trt_s:g} s); the best effort looks beyond the TRT")
        return
    if spec.trt_s is not None:
        epochs = spec.trt_s / spec.epoch_s  # both finite and in range: no overflow
        if epochs + 1e-9 < 1:
            raise InputError(
                f"{source}: field 'trt_s': {spec.trt_s:g} s is shorter than one epoch ({spec.epoch_s:g} s): "
                "nothing can be explored in time"
            )
        if epochs > L.MAX_TRT_EPOCHS + 1e-9:
            raise InputError(
                f"{source}: field 'trt_s': {spec.trt_s:g} s is {epochs:.4g} epochs of {spec.epoch_s:g} s, more than "
                f"the {L.MAX_TRT_EPOCHS:,} epochs sarplan plans (lengthen epoch_s or shorten trt_s)"
            )
    trt = spec.trt_epochs if spec.trt_epochs is not None else int(math.floor(spec.trt_s / spec.epoch_s + 1e-9))
    if spec.max_horizon_epochs is not None and spec.max_horizon_epochs < trt:
        raise InputError(
            f"{source}: field 'max_horizon_epochs': {spec.max_horizon_epochs} epochs is shorter than the TRT "
            f"({trt} epochs); the best effort looks beyond the TRT"
        )


def rectangle_cells(width_m: float, height_m: float, cell_size_m: float) -> tuple[float, float]:
    """(rows, cols) of a rectangle in cells, as floats (halves round up, at least 1; inf if huge)."""
    with_inf = lambda x: math.floor(x + 0.5) if math.isfinite(x + 0.5) else math.inf  # noqa: E731
    return max(1.0, float(with_inf(height_m / cell_size_m))), max(1.0, float(with_inf(width_m / cell_size_m)))


def check_cell_count(rows: float, cols: float, tables: int, source: str, fields: str) -> None:
    """InputError (naming ``fields``) when a grid of rows x cols cells is more than sarplan plans."""
    cells, limit = rows * cols, L.max_cells(tables)
    if cells > limit:
        per = f" with {tables} cost tables (distinct profile and speed pairs)" if tables > 1 else ""
        raise InputError(
            f"{source}: {fields}: the grid would be {rows:.4g} x {cols:.4g} = {cells:.4g} cells, more than the "
            f"{limit:,} sarplan plans{per} in {L.MAX_PLAN_BYTES / 1e9:g} GB of memory; "
            "use larger cells or a smaller area"
        )


def area_fields(mission: Mission) -> str:
    """The fields that set the grid's size, for error messages."""
    area = mission.spec.area
    shape = "'area.width_m', 'area.height_m'" if area.width_m is not None else (
        "'area.polygon'" if area.polygon is not None else "'area.geojson'")
    cell = "'area.cell_size_m'" if area.cell_size_m is not None else (
        f"'area.cell_size_m' (not given: {L.DEFAULT_CELL_SIZE_M:g} m in continuous timing)" if mission.continuous
        else "'speed_mps' x 'epoch_s' (the cell size, as area.cell_size_m is not given)")
    return f"fields {shape}, {cell}"


def _check_area_size(mission: Mission) -> None:
    """Refuse, before any grid is built, an area of more cells than sarplan plans."""
    area, cell = mission.spec.area, mission.cell_size_m
    if area.width_m is not None and area.height_m is not None:
        rows, cols = rectangle_cells(area.width_m, area.height_m, cell)
    elif area.polygon is not None:  # the bounding box, roughly in metres (the exact count is checked on the grid)
        lons, lats = [p[0] for p in area.polygon], [p[1] for p in area.polygon]
        shrink = max(math.cos(math.radians(max(abs(min(lats)), abs(max(lats))))), 1e-6)
        rows = (max(lats) - min(lats)) * _METRES_PER_DEGREE / cell
        cols = (max(lons) - min(lons)) * _METRES_PER_DEGREE * shrink / cell
        rows, cols = max(1.0, rows / _POLYGON_MARGIN), max(1.0, cols / _POLYGON_MARGIN)
    else:
        return
    check_cell_count(rows, cols, mission.cost_tables, mission.source, area_fields(mission))
    check_rp_size(mission, rows * cols)


def check_rp_size(mission: Mission, cells: float) -> None:
    """InputError when solver.method 'rp' would build a model larger than MAX_RP_SIZE."""
    if mission.spec.solver.method != "rp":
        return
    horizon = mission.best_effort_horizon_epochs
    size = cells * mission.spec.tfs * horizon
    if size > L.MAX_RP_SIZE:
        raise InputError(
            f"{mission.source}: field 'solver.method': 'rp' builds a variable per cell, robot and epoch: "
            f"{cells:.4g} cells x {mission.spec.tfs} robots x {horizon} epochs (the best effort's horizon) = "
            f"{size:.4g}, more than the {L.MAX_RP_SIZE:,} it plans in memory; use method 'auto' or 'milp', "
            "or fewer cells, robots or epochs (max_horizon_epochs)"
        )


_POLYGON_MARGIN = 1.1  # the rough bounding box may exceed the projected one by this factor per side


def _resolve_profile(group: FleetGroup, gi: int, source: str, base_dir: Path) -> RobotProfile:
    profile = load_profile(group.profile, base_dir=base_dir, referrer=f"{source}: field 'fleet.{gi}.profile'")
    if group.overrides:
        merged = _deep_merge(profile.model_dump(), group.overrides)
        profile = parse_profile(merged, source=source, prefix=f"fleet.{gi}.overrides")
    return profile


def _deep_merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out
