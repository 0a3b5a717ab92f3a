"""Grid stage: turn the mission's area (and terrain, if any) into the planning grid."""

from __future__ import annotations

import numpy as np

from sarplan.mission import Mission
from sarplan.types import BLOCK_FREE, Grid, TerrainReport


def flat_grid(width_m: float, height_m: float, cell_size_m: float) -> Grid:
    """An unplaced, obstacle-free, flat rectangle of cells."""
    rows = max(1, int(np.floor(height_m / cell_size_m + 0.5)))  # halves round up, as on the map
    cols = max(1, int(np.floor(width_m / cell_size_m + 0.5)))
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
    if not area.placed and files.dem is None and files.osm is None:
        return flat_grid(area.width_m, area.height_m, mission.cell_size_m), None
    from sarplan.terrain import build_terrain

    return build_terrain(area, files, mission.cell_size_m, mission.base_dir, source=mission.source)
