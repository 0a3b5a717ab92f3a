"""Terrain outputs: GeoTIFFs (planning CRS, north-up), a cells GeoJSON (WGS84), a summary.

Map exports need a placed grid: for an unplaced one (``grid.crs is None``) the GeoTIFF and
GeoJSON writers raise ``InputError`` (GeoJSON is WGS84 by definition, RFC 7946);
``terrain_summary`` works for every grid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin

from sarplan.errors import InputError
from sarplan.terrain.geo import WGS84, transformer
from sarplan.types import BLOCK_FREE, BLOCK_OBSTACLE, BLOCK_OUTSIDE, BLOCK_ZONE, Grid, TerrainReport

REASONS = {BLOCK_FREE: "free", BLOCK_OBSTACLE: "obstacle", BLOCK_OUTSIDE: "outside", BLOCK_ZONE: "no-go zone"}


def _placed(grid: Grid, what: str) -> str:
    if grid.crs is None:
        raise InputError(f"{what}: the area is not placed on the map (no area.centre / polygon), "
                         "so there is nothing to georeference")
    return grid.crs


def _slope(grid: Grid) -> np.ndarray:
    return grid.slope_rad if grid.slope_rad is not None else np.zeros((grid.rows, grid.cols))


def _reason(grid: Grid) -> np.ndarray:
    if grid.block_reason is not None:
        return grid.block_reason
    return np.where(grid.blocked, BLOCK_OBSTACLE, BLOCK_FREE).astype(np.uint8)


def write_terrain_geotiffs(grid: Grid, out_dir: Path) -> list[Path]:
    """Write ``elevation.tif`` (m) and ``slope.tif`` (degrees), one pixel per cell, north-up."""
    crs = _placed(grid, "terrain GeoTIFFs")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    x0, y0 = grid.origin_xy
    profile = dict(driver="GTiff", width=grid.cols, height=grid.rows, count=1, dtype="float32", crs=crs,
                   transform=from_origin(x0, y0 + grid.rows * grid.cell_size_m, grid.cell_size_m, grid.cell_size_m),
                   nodata=-9999.0, compress="deflate")
    paths = []
    for name, data, units in (("elevation.tif", grid.elevation_m, "m"),
                              ("slope.tif", np.degrees(_slope(grid)), "degree")):
        p = out_dir / name
        with rasterio.open(p, "w", **profile) as dst:
            dst.write(np.asarray(data, dtype="float32")[::-1], 1)  # row 0 south -> north-up
            dst.update_tags(1, units=units)
            dst.update_tags(AREA_OR_POINT="Area", source="sarplan terrain stage")
        paths.append(p)
    return paths


def cells_geojson(grid: Grid, explored_epoch: np.ndarray | None = None, step_s: float | None = None) -> dict:
    """FeatureCollection (WGS84) with one Polygon per cell and its terrain attributes.

    ``explored_epoch`` ((n_cells,) or (rows, cols), planning steps, -1 = never) becomes null
    when never; with ``step_s`` each cell also gets ``explored_s``, the time in seconds.
    A grid with zones gives each cell ``zones``: the names of the zones that close it.
    """
    crs = _placed(grid, "cells GeoJSON")
    rows, cols, cell = grid.rows, grid.cols, grid.cell_size_m
    x0, y0 = grid.origin_xy
    cx, cy = np.meshgrid(x0 + np.arange(cols + 1) * cell, y0 + np.arange(rows + 1) * cell)
    lon, lat = transformer(crs, WGS84).transform(cx, cy)
    lon, lat = np.round(lon, 8), np.round(lat, 8)
    elev = np.asarray(grid.elevation_m, float)
    slope = np.degrees(_slope(grid))
    reason = _reason(grid)
    ep = None if explored_epoch is None else np.asarray(explored_epoch).reshape(rows, cols)
    feats = []
    for r in range(rows):
        for c in range(cols):
            ring = [[lon[r, c], lat[r, c]], [lon[r, c + 1], lat[r, c + 1]], [lon[r + 1, c + 1], lat[r + 1, c + 1]],
                    [lon[r + 1, c], lat[r + 1, c]], [lon[r, c], lat[r, c]]]
            e = None if ep is None or ep[r, c] < 0 else int(ep[r, c])
            feats.append({
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [[[float(a), float(b)] for a, b in ring]]},
                "properties": {
                    "cell": r * cols + c, "row": r, "col": c,
                    "elevation_m": round(float(elev[r, c]), 3), "slope_deg": round(float(slope[r, c]), 3),
                    "blocked": bool(grid.blocked[r, c]), "block_reason": REASONS.get(int(reason[r, c]), "blocked"),
                    "explored_epoch": e,
                    **({"zones": [z.name for z in grid.zones if z.cells[r, c]]} if grid.zones else {}),
                    **({} if step_s is None else {"explored_s": None if e is None else round(e * step_s, 6)}),
                },
            })
    return {"type": "FeatureCollection", "features": feats}


def terrain_summary(grid: Grid, report: TerrainReport) -> dict:
    """JSON-ready summary: cells, blocked by reason, elevation and slope statistics.

    Statistics are over the cells inside the area (obstacle cells included, outside excluded);
    ``elevation_m.relief`` is over cell means, ``fine_relief`` over the fine samples.
    """
    reason = _reason(grid)
    inside = reason != BLOCK_OUTSIDE
    elev = np.asarray(grid.elevation_m, float)[inside]
    slope = np.degrees(_slope(grid))[inside]
    k = grid.samples_per_cell
    fine = (np.asarray(grid.elevation_fine_m, float)[np.repeat(np.repeat(inside, k, 0), k, 1)]
            if grid.elevation_fine_m is not None else elev)

    def stat(f, a):
        return round(float(f(a)), 3) if a.size else None

    return {
        "rows": grid.rows, "cols": grid.cols, "cell_size_m": grid.cell_size_m,
        "cells": grid.n_cells, "explorable_cells": int(grid.explorable.sum()),
        "blocked": {"obstacle": int((reason == BLOCK_OBSTACLE).sum()), "outside": int((reason == BLOCK_OUTSIDE).sum())},
        "planning_crs": grid.crs, "origin_xy": list(grid.origin_xy), "samples_per_cell": grid.samples_per_cell,
        "elevation_m": {"min": stat(np.min, elev), "max": stat(np.max, elev),
                        "relief": stat(np.ptp, elev), "mean": stat(np.mean, elev),
                        "fine_min": stat(np.min, fine), "fine_max": stat(np.max, fine),
                        "fine_relief": stat(np.ptp, fine)},
        "slope_deg": {"mean": stat(np.mean, slope), "p95": stat(lambda a: np.percentile(a, 95), slope),
                      "max": stat(np.max, slope)},
        "dem": {"path": report.dem_path, "crs": report.dem_crs, "voids_filled": report.voids_filled},
        "osm": {"path": report.osm_path, "buildings": report.buildings},
        "notes": list(report.notes),
    }
