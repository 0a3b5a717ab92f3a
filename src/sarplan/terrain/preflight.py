"""Pre-flight check of a mission's terrain: start cells, base station, reachability, moves.

``preflight(mission, grid, report)`` returns a JSON-ready dict (what ``sarplan terrain``
prints); ``write_preflight(...)`` writes elevation.tif, slope.tif, cells.geojson and
grid.png. A start cell outside the grid or blocked is an InputError saying why.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
from pyproj.transformer import AreaOfInterest, TransformerGroup

from sarplan.costs import move_counts
from sarplan.errors import InputError
from sarplan.terrain.export import REASONS, cells_geojson, terrain_summary, write_terrain_geotiffs
from sarplan.grid import blocked_why, nearest_free
from sarplan.terrain.geo import WGS84, local_to_lonlat, transformer
from sarplan.types import BLOCK_FREE, Grid, TerrainReport

PNG_NAME = "grid.png"


def _point_cell(mission, grid: Grid, point, fld: str) -> tuple[int, int] | None:
    """[row, col] of a mission point, None when it lies outside the grid."""
    from sarplan.problem import inside, point_rc

    rc = point_rc(mission, grid, point, fld)
    return rc if inside(grid, rc) else None


def check_starts(mission, grid: Grid) -> list[dict]:
    """Each distinct start of the fleet: its cell; InputError if outside the grid or blocked."""
    out, seen = [], set()
    for gi, group in enumerate(mission.spec.fleet):
        fld = f"fleet.{gi}.start" if group.start is not None else "start"
        if fld in seen:
            continue
        seen.add(fld)
        point = group.start or mission.spec.start
        rc = _point_cell(mission, grid, point, fld)
        if rc is None:
            raise InputError(f"{mission.source}: field '{fld}': the start lies outside the {grid.rows} x {grid.cols} grid")
        if grid.blocked[rc]:
            raise InputError(f"{mission.source}: field '{fld}': start cell [{rc[0]}, {rc[1]}] is "
                             f"{blocked_why(grid, rc)}; {nearest_free(grid, rc)}")
        out.append({"field": fld, "cell": [int(rc[0]), int(rc[1])]})
    return out


def check_base_station(mission, grid: Grid) -> dict:
    """Where the base station is: its cell (or outside the grid) and whether that cell is blocked."""
    spec = mission.spec
    point, fld = (spec.base_station, "base_station") if spec.base_station else (spec.start, "start")
    rc = _point_cell(mission, grid, point, fld)
    if rc is None:
        if point.cell is not None:
            raise InputError(f"{mission.source}: field '{fld}': cell {list(point.cell)} is outside the grid")
        return {"field": fld, "cell": None, "note": "outside the grid (allowed: the radio reaches in)"}
    blocked = bool(grid.blocked[rc])
    return {"field": fld, "cell": [int(rc[0]), int(rc[1])], "blocked": blocked,
            "note": REASONS.get(int(grid.block_reason[rc]) if grid.block_reason is not None else 0, "blocked")}


def reachability(mission, grid: Grid, costs: dict) -> dict:
    """Per cost table: cells reachable from its robots' starts (and the cells of areas explored from
    their edge those sense, as ``problem.reachable_cells`` counts them), and the union over the fleet."""
    from sarplan.problem import edge_sight, observed_by, reachable_by_table

    per: dict[str, dict] = {}
    union = np.zeros(grid.n_cells, bool)
    sight = edge_sight(grid)
    for key, (seen, starts) in reachable_by_table(mission, grid, costs).items():
        seen = observed_by(sight, seen) & grid.explorable
        union |= seen
        per[key] = {"reachable_cells": int(seen.sum()), "starts": [list(grid.row_col(s)) for s in starts],
                    "mask": seen}
    return {"per_type": per, "union": union, "explorable": int(grid.explorable.sum())}


def _operation_at(src: str, dst: str, lonlat: tuple[float, float] | None):
    """The transformation PROJ uses from ``src`` to ``dst`` at ``lonlat`` (WGS84).

    Where several operations are candidates (e.g. NAD83 to WGS84, one per US state), the
    default transformer describes itself only as "unavailable until proj_trans is called";
    the first candidate for the area of interest is then the one PROJ applies there."""
    tr = transformer(src, dst)
    if lonlat is None or not tr.description.startswith("unavailable"):
        return tr
    aoi = AreaOfInterest(lonlat[0], lonlat[1], lonlat[0], lonlat[1])
    with warnings.catch_warnings():  # "best transformation is not available" (a missing grid file)
        warnings.simplefilter("ignore")
        group = TransformerGroup(src, dst, always_xy=True, area_of_interest=aoi)
    return group.transformers[0] if group.transformers else tr


def datum_transformations(report: TerrainReport, grid: Grid | None = None) -> list[dict]:
    """pyproj's transformations between the files' CRS and the planning CRS, with stated accuracy
    (the one used at the area's centre, given a placed ``grid``)."""
    out = []
    if not report.planning_crs:
        return out
    pairs = [("DEM", report.dem_crs)] if report.dem_crs else []
    pairs += [("OSM", WGS84)] if report.osm_path else []
    centre = None
    if grid is not None and grid.crs is not None:
        lon, lat = local_to_lonlat(grid, [grid.cols * grid.cell_size_m / 2, grid.rows * grid.cell_size_m / 2])[0]
        centre = (float(lon), float(lat))
    for what, crs in pairs:
        tr = _operation_at(report.planning_crs, crs, centre)
        acc = float(tr.accuracy) if tr.accuracy is not None else -1.0
        out.append({"input": what, "from": report.planning_crs, "to": crs, "description": tr.description,
                    "accuracy_m": acc if acc >= 0 else None})
    return out


def preflight(mission, grid: Grid, report: TerrainReport | None, costs: dict | None = None) -> dict:
    """The pre-flight summary of a mission's terrain (JSON-ready except the private ``_masks``).

    ``costs`` default: ``sarplan.problem.fleet_costs``, computed after the start checks."""
    from sarplan.problem import fleet_costs

    report = report or TerrainReport()
    s = terrain_summary(grid, report)
    s["timing"] = mission.spec.timing
    s["starts"] = check_starts(mission, grid)
    s["base_station"] = check_base_station(mission, grid)
    costs = fleet_costs(mission, grid) if costs is None else costs
    reach = reachability(mission, grid, costs)
    s["reachable"] = {"explorable_cells": reach["explorable"], "from_any_start": int(reach["union"].sum()),
                      "per_robot_type": {k: v["reachable_cells"] for k, v in reach["per_type"].items()}}
    profiles = {m.profile.name: m.profile for m in mission.fleet}
    s["moves"] = {}
    for key, c in costs.items():
        moving = c.src != c.dst
        s["moves"][key] = {
            "arcs": int(moving.sum()),
            "epochs_max": int(c.epochs[moving].max(initial=0)),
            "multi_epoch_arcs": int((c.epochs[moving] > 1).sum()),
            # unrounded travel time of a move (s): what continuous timing plans with
            **{f"travel_s_{k}": round(float(f(c.travel_s[moving])), 3) if moving.any() else None
               for k, f in (("min", np.min), ("mean", np.mean), ("max", np.max))},
            "motion_J_per_m_mean": round(float((c.energy_J[moving] / c.length_m[moving]).mean()), 3) if moving.any() else None,
        }
    s["impassable_moves"] = {}
    for name, prof in profiles.items():
        mc = move_counts(grid, prof)
        s["impassable_moves"][name] = {
            "moves": mc.total, "passable": mc.passable, "blocked_cells": mc.blocked,
            "too_steep_along_track": mc.too_steep_along, "too_steep_sideways": mc.too_steep_ground,
            "max_climb_deg": prof.max_climb_deg, "max_tilt_deg": prof.tilt_limit_deg,
        }
    s["datum_transformations"] = datum_transformations(report, grid)
    tilt = min(p.tilt_limit_deg for p in profiles.values())
    s["_masks"] = {"reachable": reach["union"].reshape(grid.rows, grid.cols),
                   "steep": (grid.slope_rad if grid.slope_rad is not None else np.zeros((grid.rows, grid.cols)))
                   > math.radians(tilt), "tilt_deg": tilt}
    return s


def write_preflight(mission, grid: Grid, s: dict, out_dir: Path) -> list[Path]:
    """Write grid.png and, for a placed grid, elevation.tif, slope.tif and cells.geojson."""
    import json

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot create the folder: {exc.strerror or exc}") from None
    written = []
    if grid.crs is not None:
        written += write_terrain_geotiffs(grid, out_dir)
        fc = cells_geojson(grid)
        reach = s["_masks"]["reachable"].reshape(-1)
        for f, ok in zip(fc["features"], reach):
            f["properties"]["reachable"] = bool(ok)
        p = out_dir / "cells.geojson"
        p.write_text(json.dumps(fc))
        written.append(p)
    written.append(draw_grid(mission, grid, s, out_dir / PNG_NAME))
    return written


def draw_grid(mission, grid: Grid, s: dict, path: Path) -> Path:
    """PNG of the grid: free, steep, unreachable, obstacle and outside cells; starts and base station."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    reason = grid.block_reason if grid.block_reason is not None else np.where(grid.blocked, 1, 0)
    m = s["_masks"]
    cat = np.zeros((grid.rows, grid.cols), int)  # 0 free and reachable
    cat[(reason == BLOCK_FREE) & m["steep"]] = 1  # reachable although its mean slope is above the limit
    cat[(reason == BLOCK_FREE) & ~m["reachable"]] = 2
    cat[reason == 1] = 3
    cat[reason == 2] = 4
    colours = ["#cfe8c4", "#f2b35c", "#d7301f", "#555555", "#ffffff"]
    labels = ["free, reachable", f"free, reachable, mean slope > {m['tilt_deg']:g} deg", "free, unreachable",
              "obstacle", "outside the area"]
    cs = grid.cell_size_m
    ext = (0, grid.cols * cs, 0, grid.rows * cs)
    fig, ax = plt.subplots(figsize=(8, 8 * max(0.4, min(2.0, grid.rows / grid.cols))), dpi=110)
    ax.imshow(cat, origin="lower", extent=ext, cmap=ListedColormap(colours), vmin=-0.5, vmax=4.5,
              interpolation="nearest")
    if grid.rows * grid.cols <= 10_000:  # cell edges while they stay readable
        ax.set_xticks(np.arange(0, grid.cols * cs + 1e-9, cs), minor=True)
        ax.set_yticks(np.arange(0, grid.rows * cs + 1e-9, cs), minor=True)
        ax.grid(which="minor", color="#00000022", linewidth=0.4)
    if np.ptp(grid.elevation_m) > 0:
        yy, xx = (np.arange(grid.rows) + 0.5) * cs, (np.arange(grid.cols) + 0.5) * cs
        cl = ax.contour(xx, yy, grid.elevation_m, levels=8, colors="#1f4e79", linewidths=0.6, alpha=0.7)
        if grid.n_cells <= 900:  # labels stay legible on small grids only
            ax.clabel(cl, fontsize=6, fmt="%.0f m")
    steep = (reason == BLOCK_FREE) & m["steep"]
    if steep.any() and steep.sum() <= 5_000:  # hatch steep cells whatever their colour
        for r, c in np.argwhere(steep):
            ax.add_patch(Rectangle((c * cs, r * cs), cs, cs, fill=False, hatch="///", edgecolor="#7f3b08", lw=0))
    starts = {tuple(st["cell"]) for st in s["starts"]}
    for r, c in starts:
        ax.plot((c + 0.5) * cs, (r + 0.5) * cs, marker="*", ms=16, color="#1a9850", mec="black", zorder=5)
    bs = s["base_station"]
    if bs.get("cell") is not None:
        r, c = bs["cell"]
        dx = 0.3 * cs if (r, c) in starts else 0.0  # beside a start in the same cell
        ax.plot((c + 0.5) * cs + dx, (r + 0.5) * cs + dx, marker="^", ms=9, color="#2c7bb6", mec="black", zorder=6)
    present = sorted(set(np.unique(cat).tolist()))
    handles = [Patch(facecolor=colours[i], edgecolor="black", label=labels[i]) for i in present]
    if steep.any():
        handles.append(Patch(facecolor="none", edgecolor="#7f3b08", hatch="///",
                             label=f"mean slope > {m['tilt_deg']:g} deg (tilt limit)"))
    handles += [Line2D([], [], marker="*", ls="", ms=12, color="#1a9850", mec="black", label="start"),
                Line2D([], [], marker="^", ls="", ms=9, color="#2c7bb6", mec="black", label="base station")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    rch = s["reachable"]
    ax.set_title(f"{mission.spec.name}: {grid.rows} x {grid.cols} cells of {cs:g} m\n"
                 f"{rch['from_any_start']} of {rch['explorable_cells']} explorable cells reachable", fontsize=10)
    ax.set_xlabel("metres east of the south-west corner")
    ax.set_ylabel("metres north")
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)
    return path
