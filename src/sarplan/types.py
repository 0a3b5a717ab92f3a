"""Domain types shared by every stage of sarplan (one home for types).

Units are SI throughout (m, s, J, W, kg, rad). Cells are numbered row-major,
``cell = row * cols + col``; row 0 is the southern edge of the area, column 0
the western edge, and cell centres sit at ``((col + .5) * size, (row + .5) * size)``
in the local metric frame whose origin is the area's south-west corner.

Time is counted in planning steps of ``Problem.epoch_s`` seconds: the epoch in ``timing:
epochs`` (the paper's model), a small step in ``timing: continuous`` (docs/timing.md); the
fields named ``*_epochs`` count these steps. A robot's route is a chain of legs; each leg
is one arc of the movement graph (a wait is the arc from a cell to itself) that departs
at a step and takes a whole number of steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from enum import Enum

import numpy as np


class Status(str, Enum):
    """Outcome of one solve (one fleet size)."""

    OPTIMAL = "optimal"  # mission time proven minimal
    FEASIBLE = "feasible"  # a valid plan, optimality not proven (see gap)
    INFEASIBLE = "infeasible"  # proven: no plan meets ERR within the horizon
    TIME_LIMIT = "time_limit"  # no plan found and nothing proven in the time limit
    SKIPPED = "skipped"  # not solved: a bound already decides this fleet size


BLOCK_FREE, BLOCK_OBSTACLE, BLOCK_OUTSIDE = 0, 1, 2
BLOCK_ZONE = 3  # inside a no-go zone of the mission (``zones``; docs/zones.md)


@dataclass(frozen=True)
class Zone:
    """A zone of the mission rasterised on the grid (docs/zones.md).

    No robot enters a zone whose ``passable_to`` is empty (a no-go zone: its cells are
    blocked for all, ``BLOCK_ZONE``); otherwise only robots whose profile name or kind is
    listed enter it (its cells stay explorable, and leave the other types' cost tables).
    ``cells`` are the cells it closes: every cell whose interior it overlaps.
    """

    name: str
    reason: str
    passable_to: tuple[str, ...]  # profile names or kinds; () = no robot
    cells: np.ndarray  # (rows, cols) bool
    geometry_wkb: bytes  # the zone, margin included, in local metres (m from the SW corner)
    source: str = ""  # where it was given, for messages: "zones.areas.0", "terrain.osm highway=steps"
    # explored from its edge (docs/zones.md): no robot enters, its cells stay explorable and are
    # sensed from open cells whose centre lies within this range of the cell; None: not such a zone
    sensing_range_m: float | None = None

    @property
    def from_edge(self) -> bool:
        """True for an area explored from its edge (closed to every robot, explorable)."""
        return self.sensing_range_m is not None

    @property
    def no_go(self) -> bool:
        return not self.passable_to and not self.from_edge

    def admits(self, profile: str, kind: str) -> bool:
        """True when a robot of this profile name and kind may enter the zone."""
        return profile in self.passable_to or kind in self.passable_to


@dataclass(frozen=True)
class TerrainReport:
    """What the terrain stage did with the input files (for the user)."""

    dem_path: str = ""
    osm_path: str = ""
    dem_crs: str = ""
    planning_crs: str = ""
    voids_filled: int = 0  # DEM nodata samples filled by interpolation
    buildings: int = 0  # building footprints intersecting the area
    obstacle_cells: int = 0
    outside_cells: int = 0
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Grid:
    """The planning grid: geometry, elevation and what can be explored."""

    rows: int
    cols: int
    cell_size_m: float
    elevation_m: np.ndarray  # (rows, cols) mean elevation of each cell
    blocked: np.ndarray  # (rows, cols) bool: impassable and not to be explored
    origin_xy: tuple[float, float] = (0.0, 0.0)  # SW corner in the planning CRS (m)
    crs: str | None = None  # planning CRS; None for an abstract (unplaced) area
    # Fine elevation raster for sampling grades along arcs: (rows*s, cols*s).
    elevation_fine_m: np.ndarray | None = None
    samples_per_cell: int = 1
    slope_rad: np.ndarray | None = None  # (rows, cols) slope from the surface normal
    # (rows, cols) uint8 why a cell is blocked: see BLOCK_* below (0 = free)
    block_reason: np.ndarray | None = None
    zones: tuple[Zone, ...] = ()  # the mission's zones on this grid (no-go cells are also in ``blocked``)

    def closed_to(self, profile: str, kind: str) -> np.ndarray:
        """(rows, cols) bool: cells a robot of this profile name and kind may not enter (blocked or zoned)."""
        closed = self.blocked.copy()
        for z in self.zones:
            if not z.admits(profile, kind):
                closed |= z.cells
        return closed

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def explorable(self) -> np.ndarray:
        """Flat bool mask of cells that count towards ERR."""
        return ~self.blocked.reshape(-1)

    def cell_of(self, row: int, col: int) -> int:
        return row * self.cols + col

    def row_col(self, cell: int) -> tuple[int, int]:
        return divmod(int(cell), self.cols)

    def centres_xy(self) -> np.ndarray:
        """(n_cells, 2) cell centres in the local frame (m from the SW corner)."""
        r, c = np.divmod(np.arange(self.n_cells), self.cols)
        return np.column_stack(((c + 0.5) * self.cell_size_m, (r + 0.5) * self.cell_size_m))


@dataclass(frozen=True)
class ArcCosts:
    """Movement graph of one robot profile on one grid.

    Arc ``a`` goes from ``src[a]`` to ``dst[a]`` in ``epochs[a]`` epochs and costs
    ``energy_J[a]`` of motion energy. Wait arcs (``src == dst``, one epoch, no motion
    energy) are included for every passable cell. Impassable moves are absent.
    """

    profile: str
    src: np.ndarray  # int
    dst: np.ndarray  # int
    epochs: np.ndarray  # int >= 1
    energy_J: np.ndarray  # float >= 0, motion energy of the whole arc
    length_m: np.ndarray  # float
    base_epoch_J: float  # paid every step: (reception + idle) * step_s
    explore_J: np.ndarray  # (n_cells,) sensing + transmission energy to explore a cell
    travel_s: np.ndarray | None = None  # unrounded duration of each arc (s); waits: one step
    bound_epochs: np.ndarray | None = None  # durations the bound may assume (<= epochs); None: epochs
    step_s: float = 0.0  # seconds per step (0: unknown)
    kind: str = ""  # the profile's kind (wheeled, quadruped, other): which zones it may enter

    @property
    def bound_durations(self) -> np.ndarray:
        """Durations (steps) the lower bound may assume: never longer than the real ones."""
        return self.epochs if self.bound_epochs is None else self.bound_epochs

    @property
    def n_arcs(self) -> int:
        return int(self.src.size)

    @cached_property
    def quickest_steps(self) -> int:
        """Steps of the quickest move (1 in the paper's epochs; many in continuous timing)."""
        moving = self.src != self.dst
        return int(self.epochs[moving].min()) if moving.any() else 1

    @cached_property
    def index(self) -> dict[tuple[int, int], int]:
        """Map (src, dst) -> arc index."""
        return {(s, d): a for a, (s, d) in enumerate(zip(self.src.tolist(), self.dst.tolist()))}


@dataclass(frozen=True)
class RobotSpec:
    """One robot of the fleet to plan for."""

    robot_id: str
    profile: str  # key into Problem.costs and Problem.profiles
    start_cell: int
    battery_J: float  # charge at epoch 0
    reserve_J: float  # never go below this
    # busy (finishing a move) until this step: its route starts with a wait leg of this many
    # steps in ``start_cell`` (the cell it is in, or will reach, when the problem starts)
    free_from: int = 0


@dataclass(frozen=True)
class Sight:
    """Which cells of areas explored from their edge each cell senses (docs/zones.md).

    A sparse relation in CSR form: cell ``s`` senses ``indices[indptr[s]:indptr[s + 1]]``
    (sorted), besides itself; a plain cell senses only itself (an empty row).
    """

    indptr: np.ndarray  # (n_cells + 1,) int64
    indices: np.ndarray  # int64 edge cells

    def of(self, cell: int) -> np.ndarray:
        """The edge cells an arrival in ``cell`` senses (besides ``cell``)."""
        return self.indices[self.indptr[cell]: self.indptr[cell + 1]]

    @property
    def widest(self) -> int:
        """The most edge cells one cell senses (``k`` of the bound)."""
        return int(np.diff(self.indptr).max(initial=0))


@dataclass(frozen=True)
class Problem:
    """Everything a solver needs: grid, costs, fleet, goal and horizon."""

    grid: Grid
    robots: tuple[RobotSpec, ...]
    costs: dict[str, ArcCosts]
    epoch_s: float
    required_cells: int  # explored cells needed to meet ERR
    horizon_epochs: int  # plans may not be longer than this
    trt_epochs: int  # target response time in epochs
    start_explored: bool = False  # do start cells count as explored at epoch 0?
    return_to_start: bool = False  # must each robot keep the energy to get back?
    return_J: dict[str, np.ndarray] = field(default_factory=dict)  # per profile, per cell
    # cells ERR is a share of: the explorable ones, or those the fleet can reach
    # (``conventions.err_of``); None = every explorable cell
    err_basis_cells: int | None = None
    continuous: bool = False  # continuous timing: steps are a rounding of real travel times
    # mission state at step 0 (replanning mid-mission): flat bool mask of the cells already
    # explored; they count in the coverage from step 0 (like start cells under start_explored)
    explored_before: np.ndarray | None = None
    # --- finishing (``return`` section, docs/return.md) ---
    power_down: bool = False  # a robot that is done powers down: no base energy after its ``off_epoch``
    depots: tuple[int, ...] = ()  # cells every robot must end in by TRT (empty: it stays where it finishes)
    swap_steps: int | None = None  # steps a battery swap / recharge at a depot takes (None: no swaps)
    full_J: dict[str, float] = field(default_factory=dict)  # per cost table: charge after a swap
    bays: dict[int, int] = field(default_factory=dict)  # depot cell -> robots that may swap there at once (absent: any)
    # areas explored from their edge: the edge cells each cell senses (None: none; docs/zones.md)
    sight: Sight | None = None

    @property
    def returns(self) -> bool:
        """True when every robot must end its route at a depot."""
        return bool(self.depots)

    @cached_property
    def explored_at_start(self) -> np.ndarray:
        """Flat bool mask of the explorable cells explored at step 0: ``explored_before`` and,
        under ``start_explored``, the robots' start cells. The one place every solver, bound
        and the validator read the mission state from."""
        mask = np.zeros(self.grid.n_cells, dtype=bool)
        if self.explored_before is not None:
            mask |= np.asarray(self.explored_before, dtype=bool).reshape(-1)
        if self.start_explored:
            mask[[r.start_cell for r in self.robots]] = True
        return mask & self.grid.explorable

    @property
    def n_explorable(self) -> int:
        """Explorable (not blocked) cells of the grid."""
        return int(self.grid.explorable.sum())

    def span(self, steps: float) -> str:
        """A duration of ``steps`` planning steps as a user reads it: epochs, or seconds in continuous timing."""
        if self.continuous:
            return f"{steps * self.epoch_s:.1f} s"
        return f"{steps:g} epochs"

    @property
    def basis_cells(self) -> int:
        """Cells ERR and explored fractions are shares of."""
        return self.n_explorable if self.err_basis_cells is None else self.err_basis_cells


@dataclass(frozen=True)
class Leg:
    """One arc of a route: depart ``src`` at ``start_epoch``, arrive ``dst`` after ``epochs``."""

    start_epoch: int
    src: int
    dst: int
    epochs: int
    explores: bool  # the robot senses ``dst`` on arrival (it must still be unexplored)
    swap: bool = False  # a battery swap / recharge (a wait at a depot): full charge at its end
    # cells of areas explored from their edge that this arrival senses from ``dst`` (all still
    # unexplored; ``Problem.sight``, docs/zones.md); each costs its exploring energy on arrival
    sensed: tuple[int, ...] = ()

    @property
    def senses(self) -> bool:
        """True when the robot's sensors work on this arrival (``dst`` or edge cells)."""
        return self.explores or bool(self.sensed)


@dataclass(frozen=True)
class RobotRoute:
    """A robot's whole route and its battery, recomputed from the route."""

    robot_id: str
    profile: str
    start_cell: int
    legs: tuple[Leg, ...]
    battery_J: np.ndarray  # (end + 1,) state of charge at each step (end: ``Plan.end``)
    energy_J: float  # total energy spent over the mission
    # step from which the robot is powered down (pays nothing; only waits after it); None: powered to the end
    off_epoch: int | None = None
    # per sortie: (step, cell, latest step): where it turns for a depot and the last step it
    # could leave that cell and still reach a depot by TRT with its reserve (return plans)
    no_return: tuple[tuple[int, int, int], ...] = ()

    @property
    def end_cell(self) -> int:
        """Cell the robot is in when the mission ends."""
        return self.legs[-1].dst if self.legs else self.start_cell

    @property
    def cells(self) -> list[int]:
        """Start cell, then the cell each leg arrives in."""
        return [self.start_cell] + [leg.dst for leg in self.legs]


@dataclass(frozen=True)
class SolveInfo:
    """How a plan was obtained and how good it is proven to be."""

    status: Status
    method: str  # e.g. "bound+constructive", "milp:highs", "rp:highs"
    lower_bound_epochs: int | None
    solve_time_s: float
    reason: str = ""  # why infeasible / skipped / not proven
    energy_status: str = ""  # e.g. "optimal", "heuristic", "gap 3.1%"


@dataclass(frozen=True)
class Plan:
    """A fleet's plan: routes, coverage timeline and how it was proven."""

    routes: tuple[RobotRoute, ...]
    mission_epochs: int  # first epoch at which ERR is met
    coverage: np.ndarray  # (mission_epochs + 1,) explored cells at each epoch
    explored_epoch: np.ndarray  # (n_cells,) epoch each cell was explored, -1 if never
    n_explorable: int  # cells the explored fraction is a share of (the problem's ``basis_cells``)
    info: SolveInfo
    meets_err: bool = True
    # return plans: the step every route ends (robots back at depots), >= mission_epochs; None: mission_epochs
    end_epochs: int | None = None

    @property
    def end(self) -> int:
        """Step at which every route ends: the mission end, or the last robot's return."""
        return self.mission_epochs if self.end_epochs is None else self.end_epochs

    def done_by(self, step: int) -> bool:
        """ERR met and (return plans) every robot back at a depot by ``step``: what "within TRT" means."""
        return self.end <= step

    @property
    def fleet_size(self) -> int:
        return len(self.routes)

    @property
    def explored_fraction(self) -> float:
        return float(self.coverage[-1]) / max(self.n_explorable, 1)

    @property
    def swaps(self) -> int:
        """Battery swaps at depots over all routes."""
        return sum(1 for r in self.routes for g in r.legs if g.swap)

    def gap(self) -> float | None:
        """Relative gap of mission time to the proven lower bound."""
        lb = self.info.lower_bound_epochs
        if lb is None or self.mission_epochs <= 0:
            return None if lb is None else 0.0
        return max(0.0, (self.mission_epochs - lb) / self.mission_epochs)
