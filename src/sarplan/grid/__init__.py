"""Grid stage: turn the mission's area (and terrain, if any) into the planning grid."""

from __future__ import annotations

import numpy as np

from sarplan.limits import MAX_CELLS
from sarplan.mission import Mission, area_fields, check_cell_count, check_rp_size, rectangle_cells
from sarplan.types import BLOCK_FREE, BLOCK_ZONE, Grid, TerrainReport

__all__ = ["MAX_CELLS", "grid_shape", "rounding_note", "flat_grid", "build_grid"]

_RECT_FIELDS = "fields 'area.width_m', 'area.height_m', 'area.cell_size_m'"


def grid_shape(width_m: float, height_m: float, cell_size_m: float, source: str = "mission", tables: int = 1,
               fields: str = _RECT_FIELDS) -> tuple[int, int]:
    """(rows, cols) of a width x height rectangle in cells (halves round up); InputError if too many.

    The count is computed in floats and checked before any integer is made, so an absurd
    size (a cell of 1e-300 m) is a clear error, never an overflow or a 300-digit number.
    """
    rows, cols = rectangle_cells(width_m, height_m, cell_size_m)
    check_cell_count(rows, cols, tables, source, fields)
    return int(rows), int(cols)


def rounding_note(width_m: float, height_m: float, cell_size_m: float) -> str:
    """A note when the grid does not cover the area exactly ('' when it does)."""
    rows, cols = grid_shape(width_m, height_m, cell_size_m)
    if abs(rows * cell_size_m - height_m) < 1e-6 and abs(cols * cell_size_m - width_m) < 1e-6:
        return ""
    return (f"the {width_m:g} m x {height_m:g} m area is planned as {rows} x {cols} cells of {cell_size_m:g} m "
            f"= {cols * cell_size_m:g} m x {rows * cell_size_m:g} m")


def flat_grid(width_m: float, height_m: float, cell_size_m: float) -> Grid:
    """An unplaced, obstacle-free, flat rectangle of cells."""
    rows, cols = grid_shape(width_m, height_m, cell_size_m)
    return Grid(
        rows=rows,
        cols=cols,
        cell_size_m=cell_size_m,
        elevation_m=np.zeros((rows, cols)),
        blocked=np.zeros((rows, cols), dtype=bool),
        slope_rad=np.zeros((rows, cols)),
        block_reason=np.full((rows, cols), BLOCK_FREE, dtype=np.uint8),
    )


def build_grid(mission: Mission) -> tuple[Grid, TerrainReport | None]:
    """The planning grid of a mission; real terrain when the area is placed on the map."""
    area, files = mission.spec.area, mission.spec.terrain
    tables, source = mission.cost_tables, mission.source
    if area.width_m is not None and area.height_m is not None:
        grid_shape(area.width_m, area.height_m, mission.cell_size_m, source, tables, area_fields(mission))
    from sarplan.terrain.zones import apply_zones

    if not area.placed and files.dem is None and files.osm is None:
        note = rounding_note(area.width_m, area.height_m, mission.cell_size_m)
        grid = flat_grid(area.width_m, area.height_m, mission.cell_size_m)
        return apply_zones(mission, grid, TerrainReport(notes=(note,) if note else ()))
    from sarplan.terrain import build_terrain

    grid, report = build_terrain(area, files, mission.cell_size_m, mission.base_dir, source=source)
    check_cell_count(grid.rows, grid.cols, tables, source, area_fields(mission))
    check_rp_size(mission, grid.rows * grid.cols)
    return apply_zones(mission, grid, report)


def blocked_why(grid: Grid, rc: tuple[int, int]) -> str:
    """Why a cell is blocked, in words."""
    reason = int(grid.block_reason[rc]) if grid.block_reason is not None else 1
    if reason == BLOCK_ZONE:
        from sarplan.terrain.zones import zone_at

        z = zone_at(grid, rc)
        return f"in no-go zone {z.name!r} ({z.reason})" if z is not None else "in a no-go zone"
    return {1: "an obstacle (buildings, water or walls cover it)", 2: "outside the area polygon"}.get(reason, "blocked")


def nearest_free(grid: Grid, rc: tuple[int, int]) -> str:
    """'the nearest free cell is [r, c]' (or that none is free)."""
    free = np.argwhere(~grid.blocked)
    if free.size == 0:
        return "no cell is free"
    r, c = free[np.argmin(np.hypot(*(free - np.asarray(rc)).T))]
    return f"the nearest free cell is [{r}, {c}]"



def random_blocks(n: int, rng, share: float = 0.10) -> np.ndarray:
    """A synthetic n x n obstacle mask for benchmarks and tests: random 1-4 x 1-4 blocks until
    ``share`` of the cells are blocked, cell (0, 0) kept free, and every cell cut off from it
    blocked too (so the free cells are one connected area)."""
    from scipy import ndimage

    b = np.zeros((n, n), dtype=bool)
    while b.mean() < share:
        h, w = rng.integers(1, 5, 2)
        r, c = rng.integers(0, n - h + 1), rng.integers(0, n - w + 1)
        b[r:r + h, c:c + w] = True
    b[0, 0] = False
    lab, _ = ndimage.label(~b)
    return lab != lab[0, 0]
