"""Zones on the planning grid: no-go polygons and areas only some robot types pass (docs/zones.md).

A zone comes from the mission file (``zones.areas``: inline ``lonlat`` or ``xy_m`` vertices,
or a GeoJSON file) or from OpenStreetMap tags (``DEFAULT_OSM_RULES``, overridden by
``zones.osm_tags``). Every zone is turned into local metres and rasterised conservatively:

    a cell is closed by a zone when the zone (widened by ``margin_m``) overlaps the
    cell's interior by more than ``ZONE_OVERLAP_TOL`` of the cell's area.

Robots move on straight segments between the centres of neighbouring cells, and a
diagonal is taken only when the two cells beside it are open too (``costs``), so every
point a robot occupies lies in the closure of open cells: a route over open cells never
enters a zone's interior (at most it runs along its boundary). The tolerance only absorbs
floating-point slivers (1e-9 of a 10 m cell is 1e-7 m^2) of a zone drawn along cell edges.

A no-go zone (no ``passable_to``) blocks its cells for every robot (``BLOCK_ZONE``): they
are not explorable and ERR is a share of the other cells. A per-type zone leaves its cells
explorable; they leave the cost tables of the types it does not admit (``Grid.closed_to``).
An area explored from its edge (``explore_from_edge``: a collapsed footprint) is closed to
every robot and stays explorable: its cells are sensed from open cells nearby
(``problem.edge_sight``). A cell of it that the terrain stage blocked as an obstacle (the
footprint itself) is reopened as explorable when its centre lies inside the zone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import osmium
import shapely
from shapely.geometry import LineString, Polygon
from shapely.validation import explain_validity

from sarplan import limits as L
from sarplan.errors import InputError
from sarplan.io import read_text_file, unique_pairs
from sarplan.terrain.area import Frame, _ring
from sarplan.terrain.cover import covered_fraction
from sarplan.terrain.geo import WGS84, transformer
from sarplan.terrain.osm import _half_width
from sarplan.types import BLOCK_FREE, BLOCK_OBSTACLE, BLOCK_OUTSIDE, BLOCK_ZONE, Grid, TerrainReport, Zone

ZONE_OVERLAP_TOL = 1e-9  # share of a cell's area: a smaller overlap is rounding, not ground
KINDS = ("wheeled", "quadruped", "other")  # profile kinds (profiles.RobotProfile.kind)
EDGE = "explore_from_edge"  # the rule of an area explored from its edge
# OpenStreetMap "key=value" ("key=*": any value) -> "no_go", EDGE or the robot types that may pass
# (docs/zones.md)
DEFAULT_OSM_RULES: dict[str, str | tuple[str, ...]] = {
    "highway=steps": ("quadruped",),  # stairs: legged robots only
    "landuse=construction": "no_go",  # construction sites: open trenches, machinery
    "highway=construction": "no_go",  # a road being built
    "building=collapsed": EDGE,  # collapsed building: searched from its edge
    "ruins=yes": EDGE,  # ruins: unsafe to enter, searched from the edge
    "damage=*": EDGE,  # a damage assessment tag (damage=destroyed, partial, ...)
}


@dataclass(frozen=True)
class _Shape:
    """A zone before rasterising: its geometry in local metres and where it was given."""

    name: str
    reason: str
    passable_to: tuple[str, ...]
    geometry: object  # shapely (Multi)Polygon, local metres
    field: str  # mission field, e.g. "zones.areas.2"
    where: str  # file holding it (the mission, or the GeoJSON file)
    from_osm: bool = False  # an OSM tag rule: no zone (rather than an error) where the area has none
    sensing_range_m: float | None = None  # an area explored from its edge (None: not one)


def apply_zones(mission, grid: Grid, report: TerrainReport | None) -> tuple[Grid, TerrainReport | None]:
    """The grid with the mission's zones (no-go cells blocked, every zone in ``grid.zones``)."""
    spec = mission.spec
    if not spec.zones.areas and not spec.zones.osm_tags and not spec.terrain.osm:
        return grid, report
    notes: list[str] = []
    shapes = _mission_shapes(mission, grid, notes) + _osm_shapes(mission, grid, notes)
    known = set(KINDS) | {m.profile.name for m in mission.fleet}
    zones = [_rasterise(s, grid, known) for s in shapes]
    zones = [z for z in zones if z is not None]
    if not zones:
        return grid, _with_notes(report, notes)
    reason = grid.block_reason.copy() if grid.block_reason is not None else \
        np.where(grid.blocked, 1, BLOCK_FREE).astype(np.uint8)
    reopened = _reopen_footprints(zones, grid, reason)
    no_go = _union(zones, lambda z: z.no_go, grid)
    newly = no_go & (reason == BLOCK_FREE)
    reason[newly] = BLOCK_ZONE
    edge = _union(zones, lambda z: z.from_edge, grid) & (reason == BLOCK_FREE)
    typed = _union(zones, lambda z: not z.no_go and not z.from_edge, grid) & (reason == BLOCK_FREE) & ~edge
    notes.append(f"zones: {len(zones)} zone(s); {int(newly.sum())} cell(s) blocked by no-go zones, "
                 f"{int(typed.sum())} open cell(s) passable only to some robot types"
                 + (f", {int(edge.sum())} cell(s) explored from their edge ({reopened} of them footprint cells "
                    "the buildings had blocked)" if edge.any() else "") + " (docs/zones.md)")
    notes += _swallowed(zones, edge)
    grid = replace(grid, blocked=reason != BLOCK_FREE, block_reason=reason, zones=tuple(zones))
    _check_edge_points(mission, grid)
    return grid, _with_notes(report, notes)


def _swallowed(zones, edge: np.ndarray) -> list[str]:
    """Notes for the areas explored from their edge none of whose cells is left to explore (a no-go zone,
    an obstacle or the outside of the area covers them all)."""
    return [f"zone {z.name!r} ({z.source}): explored from its edge, but none of its cells is left to explore "
            "(no-go zones, obstacles or the outside of the area cover them all); it changes nothing"
            for z in zones if z.from_edge and not (z.cells & edge).any()]


def _union(zones, pick, grid: Grid) -> np.ndarray:
    out = np.zeros((grid.rows, grid.cols), dtype=bool)
    for z in zones:
        if pick(z):
            out |= z.cells
    return out


def _reopen_footprints(zones, grid: Grid, reason: np.ndarray) -> int:
    """Cells of areas explored from their edge that the terrain blocked as obstacles (the footprint
    itself) become explorable when their centre lies inside the zone; returns how many."""
    edge = [z for z in zones if z.from_edge]
    if not edge:
        return 0
    centres = shapely.points(grid.centres_xy())
    inside = np.zeros(grid.n_cells, dtype=bool)
    for z in edge:
        inside |= shapely.contains(shapely.from_wkb(z.geometry_wkb), centres)
    reopen = inside.reshape(grid.rows, grid.cols) & (reason == BLOCK_OBSTACLE)
    reason[reopen] = BLOCK_FREE
    return int(reopen.sum())


def _check_edge_points(mission, grid: Grid) -> None:
    """InputError when the base station, or a depot, lies in an area explored from its edge, as the
    grid is built (so that commands that build no problem refuse it too); robots' starts are
    refused where they are resolved to cells (``problem.resolve_cell``)."""
    from sarplan.problem import inside, point_rc

    spec = mission.spec
    points = [("base_station", spec.base_station)] if spec.base_station is not None else []
    to = spec.finish.to if spec.finish is not None else None
    if isinstance(to, list):
        points += [(f"return.to.{i}", p) for i, p in enumerate(to)]
    for field, point in points:
        rc = point_rc(mission, grid, point, field)
        if inside(grid, rc):
            refuse_edge_zone(mission, grid, rc, field)


def refuse_edge_zone(mission, grid: Grid, rc: tuple[int, int], field: str) -> None:
    """InputError when cell ``rc`` (of the mission field ``field``: a start, the base station, a
    depot) lies in an area explored from its edge, which no robot enters."""
    z = edge_zone_at(grid, rc)
    if z is not None:
        raise InputError(f"{mission.source}: field '{field}': cell [{rc[0]}, {rc[1]}] is inside zone {z.name!r} "
                         f"({z.reason}), an area explored from its edge, which no robot enters")


def edge_zone_at(grid: Grid, rc: tuple[int, int]) -> Zone | None:
    """The first area explored from its edge whose cells include ``rc``, or None."""
    return next((z for z in grid.zones if z.from_edge and z.cells[rc]), None)


def _with_notes(report: TerrainReport | None, notes: list[str]) -> TerrainReport | None:
    if not notes:
        return report
    report = report or TerrainReport()
    return replace(report, notes=tuple(report.notes) + tuple(notes))


def zone_at(grid: Grid, rc: tuple[int, int], profile: str | None = None, kind: str | None = None) -> Zone | None:
    """The first zone closing cell ``rc`` (to this profile and kind when given, else a no-go zone)."""
    for z in grid.zones:
        closes = z.no_go if profile is None else not z.admits(profile, kind or "")
        if closes and z.cells[rc]:
            return z
    return None


# ---------------------------------------------------------------- rasterising

def _rasterise(shape: _Shape, grid: Grid, known: set[str]) -> Zone | None:
    """The cells a zone closes (conservative rule, module docstring); InputError if it misses the area."""
    for t in shape.passable_to:
        if t not in known:
            raise InputError(f"{shape.where}: field '{shape.field}.passable_to': unknown robot type {t!r}: give a "
                             f"profile kind ({', '.join(KINDS)}) or the name of a profile of the fleet")
    frame = Frame(grid.rows, grid.cols, grid.cell_size_m)
    cells = covered_fraction(frame, np.array([shape.geometry], dtype=object)) > ZONE_OVERLAP_TOL
    inside = cells if grid.block_reason is None else cells & (grid.block_reason != BLOCK_OUTSIDE)
    if not inside.any():
        if shape.from_osm:
            return None  # tagged ground near the area, not in it
        box = shapely.box(0, 0, grid.cols * grid.cell_size_m, grid.rows * grid.cell_size_m)
        if not cells.any() and shapely.area(shapely.intersection(shape.geometry, box)) > 0:
            area = shapely.area(shape.geometry)
            raise InputError(f"{shape.where}: field '{shape.field}': the zone closes no cell: it overlaps none "
                             f"by more than {ZONE_OVERLAP_TOL:g} of the cell's area ({area:.3g} m^2 in all); "
                             "draw it round the ground it closes")
        x0, y0, x1, y1 = shape.geometry.bounds
        raise InputError(f"{shape.where}: field '{shape.field}': the zone lies outside the area (its bounds "
                         f"x {x0:.1f} .. {x1:.1f} m, y {y0:.1f} .. {y1:.1f} m from the grid's south-west corner; "
                         f"the grid is {grid.cols * grid.cell_size_m:g} m x {grid.rows * grid.cell_size_m:g} m)")
    return Zone(shape.name, shape.reason, shape.passable_to, cells, shapely.to_wkb(shape.geometry),
                shape.field, shape.sensing_range_m)


def _polygon(rings: list[np.ndarray], field: str, where: str) -> Polygon:
    """A valid polygon of non-zero area from (n, 2) rings (outer first)."""
    if not rings or len(rings[0]) < 3 or any(len(r) < 3 for r in rings[1:]):
        raise InputError(f"{where}: field '{field}': a zone polygon needs rings of at least 3 vertices")
    poly = Polygon(rings[0], rings[1:])
    if not poly.is_valid:
        raise InputError(f"{where}: field '{field}': the polygon is not valid ({explain_validity(poly)}); "
                         "it must not cross itself")
    if poly.area <= 0:
        raise InputError(f"{where}: field '{field}': the polygon has zero area")
    return poly


def _to_local(grid: Grid, lonlat: np.ndarray, field: str, where: str) -> np.ndarray:
    if grid.crs is None:
        raise InputError(f"{where}: field '{field}': lon/lat needs an area placed on the map (area.centre, "
                         "area.polygon or area.geojson); give the zone as xy_m instead")
    x, y = transformer(WGS84, grid.crs).transform(lonlat[:, 0], lonlat[:, 1])
    xy = np.column_stack((np.asarray(x) - grid.origin_xy[0], np.asarray(y) - grid.origin_xy[1]))
    if not np.isfinite(xy).all():
        raise InputError(f"{where}: field '{field}': the polygon cannot be projected to {grid.crs}")
    return xy


# ---------------------------------------------------------------- zones.areas

def _mission_shapes(mission, grid: Grid, notes: list[str]) -> list[_Shape]:
    out = []
    for i, a in enumerate(mission.spec.zones.areas):
        field, name = f"zones.areas.{i}", a.name or f"zone-{i + 1}"
        types = tuple(a.passable_to or ())
        if a.geojson is not None:
            out += _geojson_shapes(mission, grid, a, field, name, types, notes)
            continue
        if a.xy_m is not None:
            ring, fld = np.asarray(a.xy_m, dtype=float), f"{field}.xy_m"
        else:
            fld = f"{field}.lonlat"
            ring = _to_local(grid, np.asarray(a.lonlat, dtype=float), fld, mission.source)
        geom = _widen(_polygon([ring], fld, mission.source), a.margin_m)
        out.append(_Shape(name, a.reason, types, geom, field, mission.source,
                          sensing_range_m=_range_of(a, grid, field, mission.source)))
    return out


def _range_of(a, grid: Grid, field: str, where: str) -> float | None:
    """A zone entry's sensing range: None unless explored from its edge; by default one cell.
    InputError if it senses no cell (under half a cell) or spans more than ``MAX_SENSING_CELLS``."""
    if not a.explore_from_edge:
        return None
    if a.sensing_range_m is None:
        return float(grid.cell_size_m)
    rng, cell, fld = a.sensing_range_m, grid.cell_size_m, f"{field}.sensing_range_m"
    if rng < 0.5 * cell:
        raise InputError(f"{where}: field '{fld}': {rng:g} m senses no cell: a robot in the next cell is "
                         f"{0.5 * cell:g} m from the zone's cell; give at least half a cell ({0.5 * cell:g} m)")
    if rng > L.MAX_SENSING_CELLS * cell:
        raise InputError(f"{where}: field '{fld}': {rng:g} m is more than {L.MAX_SENSING_CELLS} cells of {cell:g} m; "
                         f"give at most {L.MAX_SENSING_CELLS * cell:g} m")
    return float(rng)


def _widen(geom, margin_m: float):
    return shapely.buffer(geom, margin_m) if margin_m > 0 else geom


def _geojson_shapes(mission, grid, a, field: str, name: str, types: tuple, notes: list[str]) -> list[_Shape]:
    """One zone per Polygon / MultiPolygon feature of the file (WGS84)."""
    path = Path(mission.base_dir) / a.geojson
    fld = f"{field}.geojson"
    features = _features(path, fld)
    out = []
    for j, feat in enumerate(features):
        at, where = f"features.{j}", str(path)  # the field inside the GeoJSON file
        props = feat.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"{where}: field '{at}.properties': must be an object")
        polys = [_polygon([_to_local(grid, _ring(r, f"{at}.geometry", where), f"{at}.geometry", where)
                           for r in rings], f"{at}.geometry", where)
                 for rings in _polygon_rings(feat.get("geometry"), f"{at}.geometry", path)]
        reason = props.get("reason", a.reason)
        if not isinstance(reason, str) or not reason.strip():
            raise InputError(f"{where}: field '{at}.properties.reason': no reason: give it in the feature's "
                             f"properties or as {field}.reason in the mission")
        ptypes = props.get("passable_to", list(types))
        if not (isinstance(ptypes, list) and all(isinstance(t, str) and t for t in ptypes)):
            raise InputError(f"{where}: field '{at}.properties.passable_to': a list of robot types expected")
        fname = props.get("name")
        fname = fname if isinstance(fname, str) and fname else (name if len(features) == 1 else f"{name}-{j + 1}")
        geom = _widen(shapely.union_all(polys), a.margin_m)
        edge = _range_of(a, grid, field, mission.source)
        if edge is not None and ptypes:
            raise InputError(f"{where}: field '{at}.properties.passable_to': the zone is explored from its edge "
                             f"({field}.explore_from_edge): no robot enters it")
        out.append(_Shape(fname, reason, tuple(ptypes), geom, f"{at}.properties", where, sensing_range_m=edge))
    return _drop_far_features(out, grid, field, path, notes)


def _drop_far_features(shapes: list[_Shape], grid: Grid, field: str, path: Path, notes: list[str]) -> list[_Shape]:
    """Features of a file that miss the area are dropped with a note; a file of which none is
    in the area is an error (a file of another place?)."""
    box = shapely.box(0, 0, grid.cols * grid.cell_size_m, grid.rows * grid.cell_size_m)
    near = [s for s in shapes if shapely.intersects(s.geometry, box) and not shapely.touches(s.geometry, box)]
    if not near:
        raise InputError(f"{path}: field '{field}.geojson': the zone lies outside the area (none of its "
                         f"{len(shapes)} feature(s) overlaps the {grid.cols} x {grid.rows} cell grid)")
    if len(near) < len(shapes):
        notes.append(f"{path.name}: {len(shapes) - len(near)} of {len(shapes)} zone feature(s) lie outside the area")
    return near


def _features(path: Path, field: str) -> list[dict]:
    """The features of a GeoJSON file (a FeatureCollection, a Feature or a bare geometry)."""
    def bad(why: str) -> InputError:
        return InputError(f"{path}: field '{field}': {why}")

    if not path.exists():
        raise bad("file not found")
    text = read_text_file(path, f"the zones file of field '{field}'")  # size, folder and encoding checked
    try:
        doc = json.loads(text, object_pairs_hook=unique_pairs, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise bad(f"not a readable GeoJSON file ({exc})") from None
    if not isinstance(doc, dict):
        raise bad(f"the top level must be a GeoJSON object, got {type(doc).__name__}")
    crs = doc.get("crs")
    name = crs.get("properties", {}).get("name", "") if isinstance(crs, dict) and \
        isinstance(crs.get("properties"), dict) else ""
    if name and not any(k in str(name).upper() for k in ("CRS84", "4326")):
        raise bad(f"coordinates must be WGS84 lon/lat, the file says crs {name!r}")
    if doc.get("type") == "FeatureCollection":
        feats = doc.get("features")
        if not isinstance(feats, list) or not feats:
            raise bad("'features' must be a non-empty list")
    elif doc.get("type") == "Feature":
        feats = [doc]
    else:
        feats = [{"type": "Feature", "geometry": doc, "properties": {}}]
    for j, f in enumerate(feats):
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise bad(f"feature {j} is not a GeoJSON Feature")
    return feats


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _polygon_rings(geom, at: str, path: Path) -> list[list]:
    """The polygons (each a list of rings) of a Polygon or MultiPolygon geometry."""
    kind = geom.get("type") if isinstance(geom, dict) else type(geom).__name__
    coords = geom.get("coordinates") if isinstance(geom, dict) else None
    if kind not in ("Polygon", "MultiPolygon") or not isinstance(coords, list) or not coords:
        raise InputError(f"{path}: field '{at}': expected a Polygon or MultiPolygon geometry with coordinates, "
                         f"got {kind}")
    polys = [coords] if kind == "Polygon" else coords
    if not all(isinstance(p, list) and p for p in polys):
        raise InputError(f"{path}: field '{at}': each polygon must be a non-empty list of rings")
    return polys


# ---------------------------------------------------------------- OpenStreetMap tags

def osm_rules(mission) -> dict[str, str | tuple[str, ...]]:
    """Tag rules in force: the defaults, with the mission's ``zones.osm_tags`` replacing them."""
    rules = dict(DEFAULT_OSM_RULES)
    for tag, rule in mission.spec.zones.osm_tags.items():
        key, eq, value = tag.partition("=")
        if not (eq and key.strip() and value.strip()) or tag != tag.strip():
            raise InputError(f"{mission.source}: field 'zones.osm_tags.{tag}': an OpenStreetMap tag is written "
                             "key=value, e.g. highway=steps")
        rules[tag] = rule if isinstance(rule, str) else tuple(rule)
    return {t: r for t, r in rules.items() if r != "ignore"}


def _osm_shapes(mission, grid: Grid, notes: list[str]) -> list[_Shape]:
    """One zone per tag rule, from the ways of the OSM file that carry the tag."""
    spec = mission.spec
    if not spec.terrain.osm:
        if spec.zones.osm_tags:
            raise InputError(f"{mission.source}: field 'zones.osm_tags': there is no OpenStreetMap file "
                             "(terrain.osm) to read tags from")
        return []
    rules = osm_rules(mission)
    if not rules or grid.crs is None:
        return []
    path = Path(mission.base_dir) / spec.terrain.osm
    ways, nodes, rels = _read_tagged(path, set(rules))
    tr = transformer(WGS84, grid.crs)
    out = []
    for tag, rule in rules.items():
        geoms = [_way_geometry(refs, tags, nodes, tr, grid) for t, tags, refs in ways if t == tag]
        geoms = [g for g in geoms if g is not None]
        if rels.get(tag):
            notes.append(f"{path.name}: {rels[tag]} multipolygon relation(s) tagged {tag} are not read as zones "
                         "(give them in zones.areas)")
        if not geoms:
            continue
        types = () if rule in ("no_go", EDGE) else tuple(rule)
        what = "explored from its edge" if rule == EDGE else "no robot" if not types else "only " + ", ".join(types)
        given = tag in spec.zones.osm_tags  # the user's rule: its errors name the mission field
        field, where = (f"zones.osm_tags.{tag}", mission.source) if given else (f"terrain.osm {tag}", str(path))
        out.append(_Shape(f"osm {tag}", f"OpenStreetMap {tag} ({len(geoms)} way(s)): {what}", types,
                          shapely.union_all(geoms), field, where, from_osm=True,
                          sensing_range_m=float(grid.cell_size_m) if rule == EDGE else None))
    return out


def _matches(tags, tag: str) -> bool:
    """True when OSM ``tags`` carry ``tag`` ("key=value", or "key=*" for any value)."""
    key, _, value = tag.partition("=")
    have = tags.get(key)
    return have is not None and (value == "*" or have == value)


def _read_tagged(path: Path, tags: set[str]) -> tuple[list, dict, dict]:
    """(tag, tags, node refs) of the ways carrying one of ``tags``, their nodes' lon/lat, and
    per tag the number of multipolygon relations carrying it, in one read of the file (nodes
    come before ways in an OSM file, so each way's node locations are known when it is read)."""
    ways, rels, nodes = [], {}, {}
    try:
        keys = sorted({t.partition("=")[0] for t in tags})
        reader = osmium.FileProcessor(str(path), osmium.osm.NODE | osmium.osm.WAY | osmium.osm.RELATION)
        # node locations are stored before the key filter drops untagged objects (pyosmium applies
        # the location handler first), so the ways that pass it carry their nodes' lon/lat
        for obj in reader.with_locations().with_filter(osmium.filter.KeyFilter(*keys)):
            if obj.is_node():
                continue
            ot = dict(obj.tags)
            hit = sorted(t for t in tags if _matches(ot, t))
            if not hit:
                continue
            if obj.is_relation():
                for tag in hit:
                    rels[tag] = rels.get(tag, 0) + 1
                continue
            refs = [n.ref for n in obj.nodes]
            nodes.update((n.ref, (n.location.lon, n.location.lat)) for n in obj.nodes if n.location.valid())
            ways.extend((tag, ot, refs) for tag in hit)
    except RuntimeError as exc:
        raise InputError(f"{path}: field 'terrain.osm': cannot read the OSM file: {exc}") from None
    return ways, nodes, rels


def _way_geometry(refs: list, tags: dict, nodes: dict, tr, grid: Grid):
    """A closed area way as its polygon; a line (steps, a road) as a corridor of half its width.
    Nodes missing from the file are skipped (the known stretches are kept)."""
    pts = np.array([nodes[r] for r in refs if r in nodes], dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return None
    x, y = tr.transform(pts[:, 0], pts[:, 1])
    xy = np.column_stack((np.asarray(x) - grid.origin_xy[0], np.asarray(y) - grid.origin_xy[1]))
    closed = len(refs) >= 4 and refs[0] == refs[-1] and len(pts) == len(refs)
    is_line = "highway" in tags and tags.get("area") != "yes"
    if closed and not is_line:
        poly = shapely.make_valid(Polygon(xy))
        return poly if poly.area > 0 else None
    return shapely.buffer(LineString(xy), _half_width(tags))


__all__ = ["apply_zones", "zone_at", "osm_rules", "DEFAULT_OSM_RULES", "ZONE_OVERLAP_TOL", "KINDS"]
