"""``mission.kml`` for Google Earth (through fastkml): the plan on the map, with time.

One folder per robot holds its timed track (``gx:Track``: a ``when`` and a lon/lat/elevation
per waypoint, clamped to the ground: Google Earth's terrain is not the mission's DEM); the
folder "area" holds the area outline, the blocked cells (merged into polygons), the start
cells and the base station. Times are the mission start ``t0`` plus the waypoint's time.
Only placed areas have a KML (an abstract area has no lon/lat).
"""

from __future__ import annotations

from datetime import datetime, timedelta

import warnings

import numpy as np

COLOURS = ("ff1f77b4", "ff0e7fff", "ff2ca02c", "ff2827d6", "ffbd6794", "ff4b568c", "ffc277e3", "ff7f7f7f",
           "ff22bdbc", "ffcfbe17")  # tab10 as KML aabbggrr
KML_NS = "http://www.opengis.net/kml/2.2"
BLOCKED_KML_COLOUR = "a0404040"  # aabbggrr: dark grey, partly transparent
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


def _fastkml():
    """fastkml's modules, writing through the standard library's ElementTree with KML as the
    default namespace (``<kml xmlns=...>``, as Google Earth writes it). Its note that lxml is
    missing (it then writes without pretty printing) is not shown."""
    import xml.etree.ElementTree as ElementTree

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*lxml.*", category=UserWarning)
        from fastkml import config, containers, features, geometry, gx, kml, styles
    config.set_etree_implementation(ElementTree)
    ElementTree.register_namespace("", KML_NS)
    return containers, features, geometry, gx, kml, styles


def _polygon(name: str, outer, inner, style):
    """A placemark of a polygon (lon/lat rings) with its style."""
    from pygeoif.geometry import Polygon

    _, features, _, _, _, _ = _fastkml()
    return features.Placemark(name=name, geometry=Polygon(outer, inner), styles=[style])


def _area_folder(view):
    """The folder "area": outline, blocked cells, start cells and base station."""
    from pygeoif.geometry import Point

    containers, features, _, _, _, styles = _fastkml()
    grid = view.grid
    marks = [_polygon(f"{view.name}: area", _outline(grid), [],
                      styles.Style(styles=[styles.PolyStyle(fill=False), styles.LineStyle(width=2)]))]
    for k, poly in enumerate(blocked_polygons(grid)):
        marks.append(_polygon(f"blocked {k + 1}", _lonlat(grid, poly.exterior.coords),
                              [_lonlat(grid, ring.coords) for ring in poly.interiors],
                              styles.Style(styles=[styles.PolyStyle(color=BLOCKED_KML_COLOUR)])))
    for k, xy in enumerate(dict.fromkeys(view.start_xy)):
        marks.append(features.Placemark(name="start" if k == 0 else f"start {k + 1}",
                                        geometry=Point(*_lonlat(grid, [xy])[0])))
    marks.append(features.Placemark(name="base station", geometry=Point(*_lonlat(grid, [view.base_xy])[0])))
    return containers.Folder(name="area", features=marks)


def _robot_folder(rs, colour: str, t0: datetime):
    """A robot's folder: its timed track (gx:Track), clamped to the ground."""
    from fastkml.enums import AltitudeMode
    from fastkml.times import KmlDateTime

    containers, features, _, gx, _, styles = _fastkml()
    track = gx.Track(altitude_mode=AltitudeMode.clamp_to_ground,
                     whens=[KmlDateTime(t0 + timedelta(seconds=round(float(t), 3))) for t in rs.time_s],
                     coords=[(round(float(a), 8), round(float(b), 8), round(float(z), 2))
                             for a, b, z in zip(rs.lon, rs.lat, rs.elevation_m)])
    mark = features.Placemark(name=f"{rs.robot_id} route", kml_geometry=track,
                              description=f"{len(rs)} waypoints, {rs.time_s[-1]:.1f} s, "
                                          f"{rs.energy_J[-1] / 1000:.2f} kJ spent",
                              styles=[styles.Style(styles=[styles.LineStyle(color=colour, width=3)])])
    return containers.Folder(name=rs.robot_id, features=[mark])


def mission_kml(view, t0: datetime) -> str:
    """The KML document of a placed run with a plan (text)."""
    containers, _, _, _, kml, _ = _fastkml()
    folders = [_area_folder(view)] + [_robot_folder(rs, COLOURS[k % len(COLOURS)], t0)
                                      for k, rs in enumerate(view.samples.robots)]
    doc = containers.Document(name=f"sarplan: {view.name}", features=folders)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + kml.KML(features=[doc]).to_string(prettyprint=False) + "\n"
