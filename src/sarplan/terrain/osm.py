"""OpenStreetMap obstacles: building footprints (and water, walls) from OSM XML or PBF.

Reading goes in three filtered passes with pyosmium (relations, ways, nodes), keeping only
what the obstacle tags need. The kept objects are written, sorted by type and id, to a
temporary file and assembled into (multi)polygons by osmium's area handler
(``FileProcessor(...).with_areas()``), which needs sorted input: raw API downloads such as
the bundled Eixample extract are not sorted. Elements the assembler rejects (invalid rings)
fall back to ``shapely.build_area``.

Broken references (a way naming a node that is not in the file, a multipolygon whose member
way is missing, typical of extracts cut at their edge) are handled by where they are: if
the element's nodes that are present come near the area, its footprint would be silently
lost inside the mission area, so it is an InputError; otherwise it is skipped and counted
in the notes.

Obstacle tags: ``building=*`` (not ``no``) on closed ways and multipolygon relations;
``natural=water`` and ``waterway=riverbank`` areas; ``barrier=wall`` lines, buffered by
0.5 m. Old-style multipolygons (tags on the outer way only) are ignored as relations; their
tagged closed outer way is used as a plain footprint, so a courtyard hole is blocked too.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import osmium
import shapely
from shapely.geometry import LineString, Polygon

from sarplan.errors import InputError
from sarplan.terrain.geo import WGS84, transformer

FIELD = "terrain.osm"
WALL_BUFFER_M = 0.5
_NEAR_DEG = 0.001  # ~100 m: broken elements this close to the area are an error


def _is_building(tags) -> bool:
    v = tags.get("building")
    return v is not None and v != "no"


def _is_area_obstacle(tags) -> bool:
    return _is_building(tags) or tags.get("natural") == "water" or tags.get("waterway") == "riverbank"


def _is_wall(tags) -> bool:
    return tags.get("barrier") == "wall"


@dataclass
class Obstacles:
    """Obstacle geometries in the planning CRS, clipped to nothing (whole footprints)."""

    buildings: np.ndarray  # shapely geometries
    others: np.ndarray  # water areas and buffered walls
    notes: list[str] = field(default_factory=list)

    @property
    def all(self) -> np.ndarray:
        return np.concatenate([self.buildings, self.others])


@dataclass
class _Raw:
    rels: dict = field(default_factory=dict)  # id -> (tags, [(type, ref, role)])
    ways: dict = field(default_factory=dict)  # id -> (tags, [node refs])
    nodes: dict = field(default_factory=dict)  # id -> (lon, lat)


def _read(path: Path) -> _Raw:
    raw = _Raw()
    try:
        for r in osmium.FileProcessor(str(path), osmium.osm.RELATION):
            tags = dict(r.tags)
            if tags.get("type") == "multipolygon" and _is_area_obstacle(tags):
                raw.rels[r.id] = (tags, [(m.type, m.ref, m.role) for m in r.members])
        member_ways = {m[1] for _, ms in raw.rels.values() for m in ms if m[0] == "w"}
        for w in osmium.FileProcessor(str(path), osmium.osm.WAY):
            refs = [n.ref for n in w.nodes]
            if not refs:
                continue
            tags = dict(w.tags)
            closed = len(refs) >= 4 and refs[0] == refs[-1]
            if (closed and _is_area_obstacle(tags)) or _is_wall(tags) or w.id in member_ways:
                raw.ways[w.id] = (tags, refs)
        need = {n for _, refs in raw.ways.values() for n in refs}
        for n in osmium.FileProcessor(str(path), osmium.osm.NODE):
            if n.id in need and n.location.valid():
                raw.nodes[n.id] = (n.location.lon, n.location.lat)
    except RuntimeError as exc:
        raise InputError(f"{path}: field '{FIELD}': cannot read the OSM file (.osm XML or .osm.pbf expected): {exc}") from None
    return raw


def _near(coords: list, bbox: tuple[float, float, float, float]) -> bool:
    if not coords:
        return False
    a = np.asarray(coords)
    w, s, e, n = bbox
    return bool(np.any((a[:, 0] >= w - _NEAR_DEG) & (a[:, 0] <= e + _NEAR_DEG)
                       & (a[:, 1] >= s - _NEAR_DEG) & (a[:, 1] <= n + _NEAR_DEG)))


def _drop_broken(path: Path, raw: _Raw, bbox) -> list[str]:
    """Remove elements with missing references; InputError for those near the area."""
    notes = []
    broken_ways = {}
    for wid, (tags, refs) in raw.ways.items():
        missing = [r for r in refs if r not in raw.nodes]
        if missing:
            broken_ways[wid] = len(missing)
    broken_rels = {}
    for rid, (tags, members) in raw.rels.items():
        miss = [m[1] for m in members if m[0] == "w" and (m[1] not in raw.ways or m[1] in broken_ways)]
        if miss:
            broken_rels[rid] = miss
    for wid, n_missing in broken_ways.items():
        tags, refs = raw.ways[wid]
        if (_is_area_obstacle(tags) or _is_wall(tags)) and _near([raw.nodes[r] for r in refs if r in raw.nodes], bbox):
            raise InputError(
                f"{path}: field '{FIELD}': way {wid} ({_kind(tags)}) references {n_missing} node(s) that are "
                "not in the file and it lies at the area, so its footprint cannot be built; use an extract "
                "with complete ways (e.g. osmium extract -s complete_ways) or a bigger one"
            )
    for rid, miss in broken_rels.items():
        tags, members = raw.rels[rid]
        pts = [raw.nodes[n] for m in members if m[0] == "w" and m[1] in raw.ways
               for n in raw.ways[m[1]][1] if n in raw.nodes]
        if _near(pts, bbox):
            raise InputError(
                f"{path}: field '{FIELD}': multipolygon relation {rid} ({_kind(tags)}) lacks {len(miss)} member "
                "way(s) or their nodes (cut at the extract edge?) and it lies at the area, so its footprint "
                "cannot be built; use a bigger or complete extract"
            )
    for wid in broken_ways:
        del raw.ways[wid]
    for rid in broken_rels:
        del raw.rels[rid]
    if broken_ways:
        notes.append(f"{path.name}: skipped {len(broken_ways)} way(s) referencing nodes missing from the file "
                     "(all away from the area)")
    if broken_rels:
        notes.append(f"{path.name}: skipped {len(broken_rels)} incomplete multipolygon relation(s) "
                     "(members cut at the extract edge; all away from the area)")
    return notes


def _kind(tags) -> str:
    for k in ("building", "natural", "waterway", "barrier"):
        if k in tags:
            return f"{k}={tags[k]}"
    return "untagged"


def _assemble(raw: _Raw) -> tuple[list, list, int]:
    """Osmium area assembly on the sorted kept objects: (building geoms, water geoms, fallbacks)."""
    wkb = osmium.geom.WKBFactory()
    got: dict[tuple[str, int], object] = {}
    with tempfile.TemporaryDirectory(prefix="sarplan-osm-") as tmp:
        f = Path(tmp) / "sorted.osm.pbf"
        w = osmium.SimpleWriter(str(f))
        try:
            for nid in sorted(raw.nodes):
                w.add_node(osmium.osm.mutable.Node(id=nid, location=raw.nodes[nid]))
            for wid in sorted(raw.ways):
                tags, refs = raw.ways[wid]
                w.add_way(osmium.osm.mutable.Way(id=wid, nodes=refs, tags=tags))
            for rid in sorted(raw.rels):
                tags, members = raw.rels[rid]
                w.add_relation(osmium.osm.mutable.Relation(id=rid, members=members, tags=tags))
        finally:
            w.close()
        for a in osmium.FileProcessor(str(f)).with_areas():
            if not a.is_area():
                continue
            key = ("w" if a.from_way() else "r", a.orig_id())
            try:
                got[key] = shapely.from_wkb(wkb.create_multipolygon(a))
            except (RuntimeError, shapely.errors.GEOSException):
                pass
    wanted = [("w", wid) for wid, (tags, refs) in raw.ways.items()
              if len(refs) >= 4 and refs[0] == refs[-1] and _is_area_obstacle(tags)]
    wanted += [("r", rid) for rid in raw.rels]
    fallbacks = 0
    buildings, water = [], []
    for key in wanted:
        g = got.get(key)
        if g is None or g.is_empty:  # assembler refused it (e.g. a self-touching ring)
            fallbacks += 1
            g = _build_area(raw, key)
            if g is None:
                continue
        tags = raw.ways[key[1]][0] if key[0] == "w" else raw.rels[key[1]][0]
        (buildings if _is_building(tags) else water).append(g)
    return buildings, water, fallbacks


def _build_area(raw: _Raw, key):
    if key[0] == "w":
        lines = [raw.ways[key[1]][1]]
    else:
        lines = [raw.ways[m[1]][1] for m in raw.rels[key[1]][1] if m[0] == "w" and m[1] in raw.ways]
    ls = [LineString([raw.nodes[n] for n in refs]) for refs in lines if len(refs) >= 2]
    if not ls:
        return None
    g = shapely.make_valid(shapely.build_area(shapely.union_all(ls)))
    g = shapely.union_all([p for p in shapely.get_parts(g) if isinstance(p, Polygon)] or [Polygon()])
    return None if g.is_empty else g


def read_obstacles(path: Path, bbox_lonlat: tuple[float, float, float, float], planning_crs: str) -> Obstacles:
    """Obstacles of ``path`` in ``planning_crs``; ``bbox_lonlat`` (W, S, E, N) is the area's extent."""
    if not path.exists():
        raise InputError(f"{path}: field '{FIELD}': file not found")
    raw = _read(path)
    notes = _drop_broken(path, raw, bbox_lonlat)
    buildings, water, fallbacks = _assemble(raw)
    walls = [LineString([raw.nodes[n] for n in refs]) for tags, refs in raw.ways.values()
             if _is_wall(tags) and len(refs) >= 2]
    if fallbacks:
        notes.append(f"{path.name}: {fallbacks} footprint(s) rejected by osmium's area assembler were rebuilt "
                     "with shapely (make_valid)")
    tr = transformer(WGS84, planning_crs)

    def project(geoms):
        arr = np.array(geoms, dtype=object) if geoms else np.empty(0, dtype=object)
        if arr.size == 0:
            return arr
        return shapely.transform(arr, lambda xy: np.column_stack(tr.transform(xy[:, 0], xy[:, 1])))

    others = np.concatenate([project(water), shapely.buffer(project(walls), WALL_BUFFER_M)]) \
        if (water or walls) else np.empty(0, dtype=object)
    return Obstacles(project(buildings), others, notes)
