"""Exact share of each grid cell covered by obstacle geometries (vectorised shapely).

Footprints are merged first (overlaps count once). Candidate cells come from a rasterio
``all_touched`` rasterisation at cell resolution; for those cells the intersection areas are
computed exactly with an STRtree query and shapely's vectorised ``intersection``.
"""

from __future__ import annotations

import numpy as np
import shapely
from rasterio.features import rasterize
from rasterio.transform import from_origin

from sarplan.terrain.area import Frame


def covered_fraction(frame: Frame, geoms: np.ndarray) -> np.ndarray:
    """(rows, cols) fraction in [0, 1] of each cell's area covered by ``geoms`` (planning CRS)."""
    rows, cols, cell = frame.rows, frame.cols, frame.cell_size_m
    frac = np.zeros((rows, cols))
    geoms = [g for g in np.asarray(geoms, dtype=object).ravel() if g is not None and not g.is_empty]
    if not geoms:
        return frac
    x0, y0 = frame.origin_xy
    extent = shapely.box(x0, y0, x0 + cols * cell, y0 + rows * cell)
    merged = shapely.intersection(shapely.union_all(geoms), extent)
    parts = np.array([p for p in shapely.get_parts(merged) if p.geom_type == "Polygon" and p.area > 0],
                     dtype=object)
    if parts.size == 0:
        return frac
    north_up = rasterize(((p, 1) for p in parts), out_shape=(rows, cols),
                         transform=from_origin(x0, y0 + rows * cell, cell, cell),
                         all_touched=True, fill=0, dtype="uint8")
    r, c = np.nonzero(north_up[::-1])  # back to row 0 = south
    # all_touched can miss a cell grazed by a sliver; widen the candidates by one cell
    cand = np.zeros((rows, cols), bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            cand[np.clip(r + dr, 0, rows - 1), np.clip(c + dc, 0, cols - 1)] = True
    r, c = np.nonzero(cand)
    boxes = shapely.box(x0 + c * cell, y0 + r * cell, x0 + (c + 1) * cell, y0 + (r + 1) * cell)
    bi, pi = shapely.STRtree(parts).query(boxes, predicate="intersects")
    areas = shapely.area(shapely.intersection(boxes[bi], parts[pi]))
    per_box = np.bincount(bi, weights=areas, minlength=boxes.size)
    frac[r, c] = np.clip(per_box / (cell * cell), 0.0, 1.0)
    return frac
