"""What sarplan accepts: every size and range limit on input, in one place.

docs/mission-file.md ("Limits") lists them for users; keep the two in step. The sizes are
set so that whatever is accepted is planned within the memory of a 24 GB machine shared
with other work, and its set-up (grid, cost tables, bounds) takes seconds to a few
minutes, not hours. The ranges are wide enough for any real robot and mission; they exist
so that a typo (1e308, a missing decimal point) is an error, not a hang or a crash.
"""

from __future__ import annotations

# --- sizes that bound memory and time -------------------------------------------------
MAX_ROBOT_COST = 1e12  # fleet.N.cost (any currency or unit)
MAX_TFS = 200  # robots: every fleet size 1..TFS may be solved, each with the time limit
MAX_TRT_EPOCHS = 10_000  # the TRT in epochs (trt_epochs, or trt_s / epoch_s)
# the longest horizon planned (max_horizon_epochs; the default best effort, max(4 TRT,
# TRT + 50), stays below it): the bound's set-up grows with the square of the horizon
MAX_HORIZON_EPOCHS = 50_000
# Grid cells. Peak memory measured (flat grids, large-area planner): 200 x 200 cells with one
# cost table 0.43 GB, with three 0.64 GB; 400 x 400 1.5 GB; 700 x 700 3.8 GB (85 s in all,
# 20 s of it solving). Model: cells x (GRID + TABLE x cost tables) bytes, at most MAX_PLAN_BYTES.
GRID_BYTES_PER_CELL = 5_500  # grid, bounds and planner state
TABLE_BYTES_PER_CELL = 2_500  # per cost table (one per distinct profile and speed of the fleet)
MAX_PLAN_BYTES = 4_000_000_000
MAX_CELLS = 500_000  # = MAX_PLAN_BYTES with one cost table (e.g. 700 x 700 cells)
# solver.method "rp" (the paper's formulation as written) builds every variable for every
# cell, robot and epoch: 25 cells x 2 robots x 4,000 epochs measured 4.3 GB and 28 s.
MAX_RP_SIZE = 200_000  # cells x TFS x longest horizon (the best effort's)
MAX_INPUT_FILE_BYTES = 32 * 1024 * 1024  # mission, profile and plan files
MAX_POLYGON_VERTICES = 100_000
MAX_SIM_RUNS = 100_000  # seeded runs of one simulate or plan --robust call (per fleet size)
MAX_ZONES = 1_000  # zones.areas entries (a GeoJSON file may hold more features)
# areas explored from their edge (docs/zones.md): a camera or thermal sensor's useful range
MAX_SENSING_RANGE_M = 100.0
MAX_SENSING_CELLS = 8  # the range in cells: each open cell then senses at most ~(2 x 8 + 1)^2 cells
MAX_TABLE_ROWS = 1_000  # rows of a profile's slope or speed table
MIN_TABLE_SPACING = 0.01  # least gap between two slopes (deg) or speeds (m/s) of a profile table
MAX_NAME_CHARS = 200  # mission and profile names

# --- ranges of physical quantities (SI units) -----------------------------------------
MIN_EPOCH_S, MAX_EPOCH_S = 0.01, 86_400.0  # 10 ms .. one day
MIN_SPEED_MPS, MAX_SPEED_MPS = 0.001, 100.0  # 1 mm/s .. 360 km/h
MIN_LENGTH_M, MAX_LENGTH_M = 0.01, 1_000_000.0  # 1 cm .. 1,000 km (area sides, cells, distances)
MAX_TRT_S = MAX_TRT_EPOCHS * MAX_EPOCH_S
MAX_ENERGY_J = 1e12  # battery capacity (1 TJ: far beyond any robot)
MIN_POWER_W, MAX_POWER_W = 0.001, 1e7  # motor power and speed-table powers at least 1 mW; any power at most 10 MW
MAX_MASS_KG = 1e5  # robot or payload (100 t)
MAX_MU = 10.0  # rolling resistance coefficient
MIN_EFFICIENCY = 0.01  # a drive efficiency (share of the battery power reaching the wheels) of at least 1 %
MAX_RADIO_FACTOR = 1_000.0  # radio.max_factor
MIN_TIME_LIMIT_S, MAX_TIME_LIMIT_S = 0.01, 1_000_000.0  # solver time limits (--time-limit, solver.*)
MAX_SEED = 2**63 - 1
MAX_WORK_LIMIT = 1_000_000  # solver.work_limit / --work-limit (steps per search, deterministic mode)

# --- continuous timing (``timing: continuous``) ----------------------------------------
# The planners keep time in integer planning steps. A move's travel time is rounded up to
# the step (so a plan never asks a robot to go faster than it can) and, for the bound,
# down (so the bound holds for the unrounded times). With the quickest move of the fleet
# taking STEPS_PER_QUICKEST_MOVE steps, rounding adds less than 1/40 = 2.5 % to the
# quickest move and about half that on average; halving the step halves it.
STEPS_PER_QUICKEST_MOVE = 40
# the TRT is at most this many planning steps: a longer TRT gets a coarser step (which the
# summary reports as ``step_s``): 40,000 steps of 0.25 s (10 m cells at 1 m/s) are 2.8 h
MAX_TRT_STEPS = 40_000
MAX_PLAN_STEPS = 4 * MAX_TRT_STEPS  # the longest horizon planned in continuous timing (the best effort's 4 x TRT)
DEFAULT_CELL_SIZE_M = 10.0  # continuous timing's cell when area.cell_size_m is not given (docs/timing.md)
MAX_DWELL_S = 3_600.0  # a profile's scan stop per cell (dwell_s)
MAX_DEPOTS = 64  # depots of a mission's ``return.to`` list
MAX_BAYS = 10_000  # swap bays of one depot (``return.capacity``)


def planning_bytes(cells: float, tables: int) -> float:
    """Estimated peak memory (bytes) of planning ``cells`` grid cells with ``tables`` cost tables."""
    return cells * (GRID_BYTES_PER_CELL + TABLE_BYTES_PER_CELL * max(1, tables))


def max_cells(tables: int) -> int:
    """Most grid cells planned with ``tables`` cost tables (memory estimate and MAX_CELLS)."""
    return int(min(MAX_CELLS, MAX_PLAN_BYTES // (GRID_BYTES_PER_CELL + TABLE_BYTES_PER_CELL * max(1, tables))))
