"""The mission file (YAML): every field, its unit, its default and its checks.

The field reference for users is docs/mission-file.md; keep the two in step. Every number
is strictly typed (``tfs: true`` and ``epoch_s: "10"`` are errors, not 1 and 10), finite
and within the ranges of ``sarplan.limits``.
"""


from typing import Annotated, Literal

from pydantic import AfterValidator, AwareDatetime, BaseModel, Field, StrictBool, StrictStr, WrapValidator, model_validator
from pydantic_core import PydanticCustomError

from sarplan import limits as L
from sarplan.fields import STRICT_CONFIG, Name, Real, Whole

Length = Real(ge=L.MIN_LENGTH_M, le=L.MAX_LENGTH_M)
Speed = Real(ge=L.MIN_SPEED_MPS, le=L.MAX_SPEED_MPS)
Coordinate = Real(ge=-L.MAX_LENGTH_M, le=L.MAX_LENGTH_M)
Lat = Real(ge=-90, le=90)
Lon = Real(ge=-180, le=180)
TimeLimit = Real(ge=L.MIN_TIME_LIMIT_S, le=L.MAX_TIME_LIMIT_S)


class _Strict(BaseModel):
    model_config = STRICT_CONFIG


class LatLon(_Strict):
    """A WGS84 position in degrees."""

    lat: Lat
    lon: Lon


class Point(_Strict):
    """A place in the area: a grid cell ``[row, col]``, local metres ``[x, y]`` or lat/lon."""

    cell: tuple[Whole(ge=0, le=L.MAX_CELLS), Whole(ge=0, le=L.MAX_CELLS)] | None = None
    xy_m: tuple[Coordinate, Coordinate] | None = None
    latlon: tuple[Lat, Lon] | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> "Point":
        given = [k for k in ("cell", "xy_m", "latlon") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of cell [row, col], xy_m [x, y] or latlon [lat, lon]")
        return self


class Area(_Strict):
    """The area to explore: a rectangle (optionally placed on the map) or a WGS84 polygon."""

    width_m: Length | None = None
    height_m: Length | None = None
    centre: LatLon | None = None  # places the width x height rectangle on the map
    # WGS84 [lon, lat] vertices
    polygon: Annotated[list[tuple[Lon, Lat]], Field(max_length=L.MAX_POLYGON_VERTICES)] | None = None
    geojson: StrictStr | None = None  # file holding a Polygon (WGS84)
    crs: StrictStr = "auto"  # planning CRS: "auto" = the UTM zone of the area, or e.g. "EPSG:25831"
    cell_size_m: Length | None = None  # default: speed_mps * epoch_s

    @model_validator(mode="after")
    def _one_shape(self) -> "Area":
        has_rect = self.width_m is not None or self.height_m is not None
        has_poly = self.polygon is not None or self.geojson is not None
        if has_rect and has_poly:
            raise ValueError("give either width_m/height_m or polygon/geojson, not both")
        if not has_poly and (self.width_m is None or self.height_m is None):
            raise ValueError("give width_m and height_m (or a polygon / geojson)")
        if self.polygon is not None and self.geojson is not None:
            raise ValueError("give polygon or geojson, not both")
        if self.polygon is not None and len(self.polygon) < 3:
            raise ValueError("a polygon needs at least three vertices")
        return self

    @property
    def placed(self) -> bool:
        """True when the area is placed on the map (centre, polygon or GeoJSON)."""
        return self.centre is not None or self.polygon is not None or self.geojson is not None


class TerrainFiles(_Strict):
    """Real terrain: a DEM (GeoTIFF or SRTM .hgt) and optional OpenStreetMap buildings."""

    dem: StrictStr | None = None
    osm: StrictStr | None = None
    block_fraction: Real(gt=0, le=1) = 0.5  # footprint share that blocks a cell
    max_void_fill_cells: Whole(ge=1, le=L.MAX_CELLS) = 16  # larger DEM voids are an error
    allow_partial_osm: StrictBool = False  # plan cells outside the OSM file's extent (as free ground)


# ---------------------------------------------------------------- zones (docs/zones.md)

ZoneText = Annotated[StrictStr, Field(min_length=1, max_length=L.MAX_NAME_CHARS)]


class ZoneArea(_Strict):
    """One zone: a polygon no robot enters, or (``passable_to``) only the listed robot types.

    Give exactly one of ``lonlat`` (WGS84 [lon, lat] vertices), ``xy_m`` ([x, y] metres in
    the mission's local frame: from the grid's south-west corner, as ``start.xy_m``) or
    ``geojson`` (a file of Polygon / MultiPolygon features in WGS84; a feature's
    ``properties`` may give its own ``name``, ``reason`` and ``passable_to``).
    """

    name: ZoneText | None = None  # default: zone-<index>
    reason: ZoneText | None = None  # why (required, here or in every GeoJSON feature)
    lonlat: Annotated[list[tuple[Lon, Lat]], Field(max_length=L.MAX_POLYGON_VERTICES)] | None = None
    xy_m: Annotated[list[tuple[Coordinate, Coordinate]], Field(max_length=L.MAX_POLYGON_VERTICES)] | None = None
    geojson: StrictStr | None = None
    # robot types that may enter: profile kinds (wheeled, quadruped, other) or profile names; absent: none
    passable_to: Annotated[list[ZoneText], Field(min_length=1, max_length=L.MAX_TFS)] | None = None
    margin_m: Real(ge=0, le=L.MAX_LENGTH_M) = 0.0  # widen the polygon by this much before rasterising
    # --- areas explored from their edge (no robot enters; sensed from open cells nearby) ---
    explore_from_edge: StrictBool = False
    sensing_range_m: Real(gt=0, le=L.MAX_SENSING_RANGE_M) | None = None  # default: one cell

    @model_validator(mode="after")
    def _edge(self) -> "ZoneArea":
        if self.sensing_range_m is not None and not self.explore_from_edge:
            raise ValueError("sensing_range_m is for an area explored from its edge: add explore_from_edge: true")
        if self.explore_from_edge and self.passable_to is not None:
            raise ValueError("an area explored from its edge is entered by no robot: drop passable_to "
                             "(or explore_from_edge)")
        return self

    @model_validator(mode="after")
    def _one_shape(self) -> "ZoneArea":
        given = [k for k in ("lonlat", "xy_m", "geojson") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of lonlat [[lon, lat], ...], xy_m [[x, y], ...] or geojson (a file)")
        ring = self.lonlat if self.lonlat is not None else self.xy_m
        if ring is not None and len(ring) < 3:
            raise ValueError("a zone polygon needs at least three vertices")
        if ring is not None and self.reason is None:
            raise ValueError("give the zone a reason (why robots keep out), e.g. reason: unstable building")
        return self


class Zones(_Strict):
    """The mission's zones: polygons, and how OpenStreetMap tags map to zones."""

    areas: Annotated[list[ZoneArea], Field(max_length=L.MAX_ZONES)] = Field(default_factory=list)
    # "key=value" -> no_go | ignore | [types that may pass]; replaces the default rule of that tag
    osm_tags: dict[StrictStr, Literal["no_go", "ignore", "explore_from_edge"]
                   | Annotated[list[ZoneText], Field(min_length=1)]] = Field(default_factory=dict)


# --- fleet composition: each robot's name, charge, start and availability (docs/fleet.md) ---
RobotName = Annotated[StrictStr, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")]  # also a file name (robots/)


class RobotEntry(_Strict):
    """One robot of a fleet group as it stands at the start of the mission."""

    name: RobotName | None = None  # default: <profile>-<n>, numbered per profile
    charge_percent: Real(ge=0, le=100) | None = None  # default: battery.initial_percent
    charge_J: Real(ge=0, le=L.MAX_ENERGY_J) | None = None  # or the charge in joules (at most the profile's battery_J)
    start: Point | None = None  # default: the group's start, else the mission's
    available_from_s: Real(ge=0, le=L.MAX_TRT_S) = 0.0  # a robot still on its way: free to move from then on

    @model_validator(mode="after")
    def _one_charge(self) -> "RobotEntry":
        if self.charge_percent is not None and self.charge_J is not None:
            raise ValueError("give charge_percent or charge_J, not both")
        return self


class FleetGroup(_Strict):
    """Robots of one profile available for the mission (the sizer picks which to send)."""

    profile: StrictStr = Field(min_length=1, description="bundled profile name or path to a profile YAML")
    count: Whole(ge=1, le=L.MAX_TFS) | None = None  # default: len(robots), else all of TFS (single group)
    speed_mps: Speed | None = None  # default: the mission's speed_mps
    start: Point | None = None  # default: the mission's start
    overrides: dict = Field(default_factory=dict)  # replace profile figures, e.g. max_speed_mps
    robots: Annotated[list[RobotEntry], Field(min_length=1, max_length=L.MAX_TFS)] | None = None
    cost: Real(ge=0, le=L.MAX_ROBOT_COST) = 0.0  # per robot sent: breaks ties between fleets of as many robots

    @model_validator(mode="after")
    def _count_of_robots(self) -> "FleetGroup":
        if self.robots is not None:
            if self.count is not None and self.count != len(self.robots):
                raise ValueError(f"count is {self.count} but {len(self.robots)} robot(s) are listed")
            object.__setattr__(self, "count", len(self.robots))
        return self


class Sizing(_Strict):
    """How the sizer chooses among fleets of the least number of robots meeting ERR within TRT."""

    prefer: Literal["time", "energy"] = "time"  # then the shortest mission, or the least energy
    # after the answer, also the smallest fleets of the other compositions (the Pareto table)
    alternatives: StrictBool = True
# --- end fleet composition ---


class Battery(_Strict):
    """Battery rules: reserve, initial charge, energy to return to the start."""

    reserve_percent: Real(ge=0, lt=100) = 10.0
    initial_percent: Real(gt=0, le=100) = 100.0
    return_to_start: StrictBool = False  # keep the energy to drive back to the start cell


# --- return to base (docs/return.md) ---
Bays = Whole(ge=1, le=L.MAX_BAYS)  # robots that may swap at one depot at once


class Depot(Point):
    """A depot of ``return.to``: a point, and optionally its swap bays (default ``return.capacity``)."""

    capacity: Bays | None = None


def _named_or_depots(value, handler):
    """``base`` / ``stay`` as they are, anything else checked as the list of depots (so that an error in
    a depot is named ``return.to.0.cell``, not by the union's members)."""
    if isinstance(value, list):
        return handler(value)
    if isinstance(value, str) and value in ("base", "stay"):
        return value
    raise PydanticCustomError("literal_error", "Input should be 'base', 'stay' or a list of depots")


# base: the base station (default: the start); a list: depots (cells, local metres or lat/lon);
# stay: no return, robots only power down where they finish
Depots = Annotated[list[Depot], Field(min_length=1, max_length=L.MAX_DEPOTS), WrapValidator(_named_or_depots)]


class Return(_Strict):
    """How robots finish: back at a depot (``to``), battery swaps there, powering down when done.

    ``return: base`` is short for ``{to: base}``; a list is short for ``{to: [depots]}``.
    """

    to: Depots = "base"  # or "stay" (names pass ``Depots``' validator as they are)
    swap_s: Real(gt=0, le=L.MAX_TRT_S) | None = None  # battery swap / recharge time at a depot: allows sorties
    capacity: Bays | None = None  # swap bays at every depot (robots swapping at once); None: no limit
    power_down: StrictBool = True  # a robot that is done powers down (lies down) instead of idling

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data):
        if isinstance(data, str) or isinstance(data, list):
            return {"to": data}
        return data

    @model_validator(mode="after")
    def _swaps_need_depots(self) -> "Return":
        if self.swap_s is not None and self.to == "stay":
            raise ValueError("swap_s needs a depot to swap at: give to: base or a list of depots")
        bays = self.capacity is not None or (isinstance(self.to, list) and any(d.capacity is not None for d in self.to))
        if bays and self.swap_s is None:
            raise ValueError("capacity (swap bays) needs swap_s: without swaps there is nothing to queue for")
        return self


class Conventions(_Strict):
    """Modelling conventions: the move model, whether start cells count at epoch 0, what ERR is a share of."""

    moves: Literal["paper", "physical"] = "physical"
    start_explored: StrictBool = False  # paper: the start cell is not counted at epoch 0
    # ERR is a share of every explorable cell, or only of those the fleet can reach from its starts
    err_of: Literal["explorable", "reachable"] = "explorable"


class Radio(_Strict):
    """Transmission power against distance to the base station (log-distance path loss).

    P_TX(d) = P_TX * min(max_factor, (1 - radiated_share) + radiated_share * (max(d, d0) / d0) ** n)
    with d0 = reference_distance_m and n = path_loss_exponent: the profiled transmission
    power holds up to d0; beyond it, the radiated part grows with the path loss.
    """

    reference_distance_m: Length = 100.0
    path_loss_exponent: Real(ge=1, le=6) = 3.0
    radiated_share: Real(ge=0, le=1) = 0.3
    max_factor: Real(ge=1, le=L.MAX_RADIO_FACTOR) = 4.0


class Solver(_Strict):
    """Solver method, backend and time limits."""

    method: Literal["auto", "milp", "large", "rp"] = "auto"
    backend: Literal["highs", "cpsat"] = "highs"
    time_limit_s: TimeLimit = 60.0  # wall clock of the whole run (a safety cap in deterministic mode)
    energy_tiebreak: StrictBool = True  # among time-optimal plans, spend the least energy
    energy_time_limit_s: TimeLimit = 0.3
    seed: Whole(ge=0, le=L.MAX_SEED) = 0
    # deterministic mode: steps of work per search instead of the wall clock (same plan on any machine)
    work_limit: Whole(ge=1, le=L.MAX_WORK_LIMIT) | None = None


# ---- execution: random field faults of simulated runs (docs/execution.md) ----
MAX_FAULT_RATE_PER_H = 3600.0  # one a second at most
Rate = Real(ge=0, le=MAX_FAULT_RATE_PER_H)


def _ordered(v: tuple[float, float]) -> tuple[float, float]:
    if v[0] > v[1]:
        raise ValueError(f"a range [low, high]: {v[0]:g} is above {v[1]:g}")
    return v


class FaultRates(_Strict):
    """Random faults drawn in every seeded run of ``sarplan simulate`` and ``sarplan plan --robust``.

    Rates are per hour (Poisson processes); a range ``[low, high]`` is drawn uniformly.
    """

    robot_loss_per_h: Rate = 0.0  # per robot: the time it is lost (at most once per run)
    drain_percent: Annotated[tuple[Real(ge=0, le=1000), Real(ge=0, le=1000)],
                             AfterValidator(_ordered)] = (0.0, 0.0)  # each robot drains this much faster
    obstacle_per_h: Rate = 0.0  # obstacles found in the area (a random explorable cell)
    obstacle_size_m: Annotated[tuple[Real(gt=0, le=1000), Real(gt=0, le=1000)], AfterValidator(_ordered)] = (0.1, 1.0)
    link_loss_per_h: Rate = 0.0  # per robot: link losses
    link_loss_s: Annotated[tuple[Real(gt=0, le=L.MAX_TRT_S), Real(gt=0, le=L.MAX_TRT_S)],
                           AfterValidator(_ordered)] = (10.0, 30.0)  # how long each lasts
# ---- end execution ----


class MissionSpec(_Strict):
    """The whole mission file."""

    name: Name = "mission"
    # continuous: every move takes its real travel time (the default); epochs: the paper's model,
    # every move a whole number of epochs of epoch_s (docs/timing.md)
    timing: Literal["continuous", "epochs"] = "continuous"
    area: Area
    terrain: TerrainFiles = Field(default_factory=TerrainFiles)
    # epochs: the planning unit; continuous: only the reporting step of coverage tables and plots
    epoch_s: Real(ge=L.MIN_EPOCH_S, le=L.MAX_EPOCH_S) = 10.0
    # continuous only: the planners' time step (default: the quickest move / STEPS_PER_QUICKEST_MOVE)
    planning_step_s: Real(ge=L.MIN_EPOCH_S, le=L.MAX_EPOCH_S) | None = None
    # default: 1.0 in epoch timing (it sets the cell size); in continuous timing each profile's max_speed_mps
    speed_mps: Speed | None = None
    err_percent: Real(gt=0, le=100) | None = None
    err_fraction: Real(gt=0, le=1) | None = None
    trt_s: Real(gt=0, le=L.MAX_TRT_S) | None = None
    trt_epochs: Whole(ge=1, le=L.MAX_TRT_EPOCHS) | None = None
    tfs: Whole(ge=1, le=L.MAX_TFS)
    fleet: list[FleetGroup] = Field(min_length=1, max_length=L.MAX_TFS)
    start: Point = Field(default_factory=lambda: Point(cell=(0, 0)))
    base_station: Point | None = None  # default: the start
    radio: Radio = Field(default_factory=Radio)
    battery: Battery = Field(default_factory=Battery)
    conventions: Conventions = Field(default_factory=Conventions)
    solver: Solver = Field(default_factory=Solver)
    zones: Zones = Field(default_factory=Zones)  # no-go and per-type zones (docs/zones.md)
    # how robots finish: return to a depot, swaps, power down (None: they idle where they finish)
    finish: Return | None = Field(default=None, alias="return")
    # wall-clock time of t = 0 (ISO 8601 with a UTC offset): clock times in the answer and the KML
    start_time: AwareDatetime | None = None
    # longest plan looked for when TRT cannot be met
    max_horizon_epochs: Whole(ge=1, le=L.MAX_HORIZON_EPOCHS) | None = None
    sizing: Sizing = Field(default_factory=Sizing)  # which robots to send (docs/fleet.md)
    faults: FaultRates | None = None  # random faults of simulated runs (docs/execution.md)

    @model_validator(mode="after")
    def _checks(self) -> "MissionSpec":
        if (self.err_percent is None) == (self.err_fraction is None):
            raise ValueError("give exactly one of err_percent (0-100] or err_fraction (0-1]")
        if (self.trt_s is None) == (self.trt_epochs is None):
            raise ValueError("give exactly one of trt_s (seconds) or trt_epochs")
        if self.timing == "continuous":
            if self.trt_epochs is not None:
                raise ValueError("trt_epochs counts epochs, which continuous timing does not plan in: give trt_s "
                                 "(seconds), or set timing: epochs")
            if "moves" in self.conventions.model_fields_set:
                raise ValueError("conventions.moves is the epoch model's move rule: continuous timing takes every "
                                 "move's real travel time (drop it, or set timing: epochs)")
            if self.solver.method in ("milp", "rp"):
                raise ValueError(f"solver.method {self.solver.method!r} solves the epoch model: use timing: epochs, "
                                 "or method auto / large (docs/timing.md)")
        elif self.planning_step_s is not None:
            raise ValueError("planning_step_s is continuous timing's step: in timing: epochs the step is epoch_s")
        if self.finish is not None and self.solver.method in ("milp", "rp"):
            raise ValueError(f"solver.method {self.solver.method!r} models neither powering down nor the way back: "
                             "with a return section use method auto or large (docs/return.md)")
        counts = [g.count for g in self.fleet]
        if len(self.fleet) == 1 and counts[0] is None:
            pass
        elif any(c is None for c in counts):
            raise ValueError("with several fleet groups, give each a count")
        elif sum(counts) != self.tfs:
            raise ValueError(f"fleet counts add up to {sum(counts)} but tfs is {self.tfs}")
        return self

    @property
    def err(self) -> float:
        """ERR as a fraction of the explorable cells."""
        return self.err_fraction if self.err_fraction is not None else self.err_percent / 100.0
