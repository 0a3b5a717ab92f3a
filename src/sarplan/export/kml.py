"""``mission.kml`` for Google Earth (through simplekml): the plan on the map, with time.

One folder per robot holds its timed track (``gx:Track``: a ``when`` and a lon/lat/elevation
per waypoint, clamped to the ground: Google Earth's terrain is not the mission's DEM); the
folder "area" holds the area outline, the blocked cells (merged into polygons), the start
cells and the base station. Times are the mission start ``t0`` plus the waypoint's time.
Only placed areas have a KML (an abstract area has no lon/lat).
"""

from __future__ import annotations

from datetime import datetime, timedelta

import numpy as np
import simplekml

COLOURS = ("ff1f77b4", "ff0e7fff", "ff2ca02c", "ff2827d6", "ffbd6794", "ff4b568c", "ffc277e3", "ff7f7f7f",
           "ff22bdbc", "ffcfbe17")  # tab10 as KML aabbggrr
EDGE_POINTS = 16  # vertices per side of the area outline (the planning CRS is not lon/lat-straight)


def _lonlat(grid, xy) -> list[tuple[float, float]]:
    from sarplan.terrain.geo import local_to_lonlat

    return [(round(float(a), 8), round(float(b), 8)) for a, b in local_to_lonlat(grid, np.asarray(xy, float))]


def _outline(grid) -> list[tuple[float, float]]:
    w, h = grid.cols * grid.cell_size_m, grid.rows * grid.cell_size_m
    t = np.linspace(0, 1, EDGE_POINTS, endpoint=False)
    sides = [np.column_stack((t * w, 0 * t)), np.column_stack((w + 0 * t, t * h)),
             np.column_stack(((1 - t) * w, h + 0 * t)), np.column_stack((0 * t, (1 - t) * h))]
    ring = _lonlat(grid, np.vstack(sides))
    return ring + ring[:1]


def blocked_polygons(grid):
    """The blocked cells merged into shapely polygons (local metres from the SW corner)."""
    from shapely.geometry import box
    from shapely.ops import unary_union

    s = grid.cell_size_m
    rows, cols = np.nonzero(grid.blocked)
    merged = unary_union([box(c * s, r * s, (c + 1) * s, (r + 1) * s) for r, c in zip(rows.tolist(), cols.tolist())])
    return [] if merged.is_empty else list(getattr(merged, "geoms", [merged]))


def _area_folder(doc, view) -> None:
    grid = view.grid
    area = doc.newfolder(name="area")
    outline = area.newpolygon(name=f"{view.name}: area", outerboundaryis=_outline(grid))
    outline.style.polystyle.fill = 0
    outline.style.linestyle.width = 2
    for k, poly in enumerate(blocked_polygons(grid)):
        p = area.newpolygon(name=f"blocked {k + 1}", outerboundaryis=_lonlat(grid, poly.exterior.coords),
                            innerboundaryis=[_lonlat(grid, ring.coords) for ring in poly.interiors])
        p.style.polystyle.color = "a0404040"
    for k, xy in enumerate(dict.fromkeys(view.start_xy)):
        area.newpoint(name="start" if k == 0 else f"start {k + 1}", coords=_lonlat(grid, [xy]))
    area.newpoint(name="base station", coords=_lonlat(grid, [view.base_xy]))


def mission_kml(view, t0: datetime) -> str:
    """The KML document of a placed run with a plan (text)."""
    kml = simplekml.Kml(name=f"sarplan: {view.name}")
    _area_folder(kml, view)
    for k, rs in enumerate(view.samples.robots):
        folder = kml.newfolder(name=rs.robot_id)
        track = folder.newgxtrack(name=f"{rs.robot_id} route", altitudemode=simplekml.AltitudeMode.clamptoground)
        track.newwhen([(t0 + timedelta(seconds=float(t))).isoformat(timespec="milliseconds").replace("+00:00", "Z")
                        for t in rs.time_s])
        track.newgxcoord([(round(float(a), 8), round(float(b), 8), round(float(z), 2))
                          for a, b, z in zip(rs.lon, rs.lat, rs.elevation_m)])
        track.style.linestyle.color = COLOURS[k % len(COLOURS)]
        track.style.linestyle.width = 3
        track.description = (f"{len(rs)} waypoints, {rs.time_s[-1]:.1f} s, "
                             f"{rs.energy_J[-1] / 1000:.2f} kJ spent")
    return kml.kml()
