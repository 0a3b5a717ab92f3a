"""Terrain you can trust: side slopes, bridges, data edges, hostile terrain files, pre-flight.

Every case is a small synthetic mission of the shape that went wrong on real data: DEMs
written with rasterio in tmp_path, OSM XML written as text.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
import yaml
from pyproj import Transformer
from rasterio.transform import from_origin

from sarplan.errors import InputError
from sarplan.mission.schema import Area, TerrainFiles
from sarplan.terrain import build_terrain

UTM31 = "EPSG:32631"
X0, Y1 = 430000.0, 4581000.0  # NW corner of the synthetic DEMs (UTM 31N, near Barcelona)
TO_LL = Transformer.from_crs(UTM31, "EPSG:4326", always_xy=True)


def lonlat(x: float, y: float) -> tuple[float, float]:
    lon, lat = TO_LL.transform(x, y)
    return float(lon), float(lat)


def write_dem(path: Path, z: np.ndarray, px: float = 5.0, nodata=None, dtype="float32") -> Path:
    """North-up GeoTIFF in UTM 31N with its NW corner at (X0, Y1); z[0] is the northern row."""
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype=dtype,
                       crs=UTM31, transform=from_origin(X0, Y1, px, px), nodata=nodata) as dst:
        dst.write(z.astype(dtype), 1)
    return path


def dem_function(path: Path, f, n: int = 60, px: float = 5.0, **kw) -> Path:
    """DEM of z = f(x, y), (x, y) metres east / north of the DEM's SW corner, at pixel centres."""
    xc = (np.arange(n) + 0.5) * px
    yc = n * px - (np.arange(n) + 0.5) * px
    return write_dem(path, f(xc[None, :], yc[:, None]) + np.zeros((n, n)), px, **kw)


def centre_area(w: float, h: float, n: int = 60, px: float = 5.0) -> Area:
    """A w x h rectangle centred on the synthetic DEM."""
    lon, lat = lonlat(X0 + n * px / 2, Y1 - n * px / 2)
    return Area(width_m=w, height_m=h, centre={"lat": lat, "lon": lon})


def build(area: Area, base: Path, cell: float = 10.0, s: int = 4, **files):
    return build_terrain(area, TerrainFiles(**files), cell, base, s)


# ---------------------------------------------------------------- issue 8: hostile terrain files

GOOD_RING = [[2.17, 41.40], [2.171, 41.40], [2.171, 41.401], [2.17, 41.401], [2.17, 41.40]]


def _polygon(coords) -> dict:
    return {"type": "Polygon", "coordinates": coords}


BAD_GEOJSON = {
    "top level a list": [GOOD_RING],
    "top level a number": 3,
    "features not a list (object)": {"type": "FeatureCollection", "features": {"a": 1}},
    "features not a list (string)": {"type": "FeatureCollection", "features": "Polygon"},
    "features null": {"type": "FeatureCollection", "features": None},
    "two features": {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": _polygon([GOOD_RING])}] * 2},
    "feature without geometry": {"type": "FeatureCollection", "features": [{"type": "Feature"}]},
    "feature geometry a string": {"type": "Feature", "geometry": "Polygon"},
    "a point": {"type": "Point", "coordinates": [2.17, 41.4]},
    "a line": {"type": "LineString", "coordinates": GOOD_RING},
    "coordinates a number": _polygon(5),
    "coordinates a string": _polygon("2.17,41.40"),
    "coordinates null": _polygon(None),
    "ring a number": _polygon([7]),
    "ring a string": _polygon(["abc"]),
    "vertex a number": _polygon([[1, 2, 3, 4]]),
    "vertex with one number": _polygon([[[2.17], [2.171], [2.171], [2.17]]]),
    "vertex of strings": _polygon([[["2.17", "41.40"]] * 4]),
    "vertex of booleans": _polygon([[[True, False]] * 4]),
    "vertex of nulls": _polygon([[[None, None]] * 4]),
    "vertex too deep": _polygon([[[[2.17, 41.40]]] * 4]),
    "empty polygon": _polygon([]),
    "empty ring": _polygon([[]]),
    "too few vertices": _polygon([GOOD_RING[:3]]),
    "multipolygon of two": {"type": "MultiPolygon", "coordinates": [[GOOD_RING], [GOOD_RING]]},
    "multipolygon coordinates a number": {"type": "MultiPolygon", "coordinates": 4},
    "crs not WGS84": {"type": "Polygon", "coordinates": [GOOD_RING],
                      "crs": {"type": "name", "properties": {"name": "EPSG:25831"}}},
}


@pytest.mark.parametrize("case", sorted(BAD_GEOJSON))
def test_malformed_geojson_is_an_input_error_naming_file_and_field(tmp_path, case):
    (tmp_path / "area.geojson").write_text(json.dumps(BAD_GEOJSON[case]))
    with pytest.raises(InputError, match=r"area.geojson: field 'area.geojson': "):
        build(Area(geojson="area.geojson"), tmp_path)


NOT_FINITE = [float("nan"), float("inf"), -float("inf")]
ABSURD = [1e308, -1e300, -1e6, 181.0, -180.5]
BAD_LON = NOT_FINITE + ABSURD
BAD_LAT = NOT_FINITE + ABSURD + [90.5, -91.0]
BAD_VERTEX = [(v, (1, 0)) for v in BAD_LON] + [(v, (2, 1)) for v in BAD_LAT]


@pytest.mark.parametrize("value, at", BAD_VERTEX)
def test_non_finite_or_absurd_vertices_in_geojson(tmp_path, value, at):
    ring = [list(v) for v in GOOD_RING]
    ring[at[0]][at[1]] = value
    text = json.dumps(_polygon([ring]))  # NaN / Infinity are what Python's json writes; readers accept them
    (tmp_path / "area.geojson").write_text(text)
    with pytest.raises(InputError, match=rf"field 'area.geojson': vertex {at[0]} .*(finite|degrees)"):
        build(Area(geojson="area.geojson"), tmp_path)


@pytest.mark.parametrize("value, at", BAD_VERTEX)
def test_non_finite_or_absurd_vertices_in_mission_polygon(tmp_path, value, at):
    from sarplan.mission import parse_mission

    ring = [list(v) for v in GOOD_RING[:4]]
    ring[at[0]][at[1]] = value
    # read from a mission file: the schema names the field
    mission = {"area": {"polygon": ring}, "err_percent": 75, "trt_s": 90, "tfs": 1, "fleet": [{"profile": "wheeled"}],
               "speed_mps": 0.4}
    with pytest.raises(InputError, match=rf"mission file: field 'area.polygon.{at[0]}.{at[1]}': "):
        parse_mission(mission, source="mission file")
    # built in code past the schema: the terrain stage refuses it too
    with pytest.raises(InputError, match=rf"mission file: field 'area.polygon': vertex {at[0]} "):
        build(Area.model_construct(polygon=[tuple(v) for v in ring], crs="auto"), tmp_path)


def test_huge_number_literal_in_geojson(tmp_path):
    (tmp_path / "area.geojson").write_text(json.dumps(_polygon([GOOD_RING])).replace("41.401", "1e999", 1))
    with pytest.raises(InputError, match=r"field 'area.geojson': vertex 2 .*not a finite"):
        build(Area(geojson="area.geojson"), tmp_path)


@pytest.mark.parametrize("w", [float("inf"), 1e12])
def test_absurd_rectangle_sizes(tmp_path, w):
    from sarplan.mission.schema import LatLon

    area = Area.model_construct(width_m=w, height_m=50, centre=LatLon(lat=41.4, lon=2.17), crs="auto")
    with pytest.raises(InputError, match=r"field 'area.width_m'"):
        build(area, tmp_path)


@pytest.mark.parametrize("bad", [3.4028235e38, -3.4028235e38, 9500.0, -600.0, 1e20])
@pytest.mark.parametrize("n_bad", [1, 3])
def test_impossible_elevations_are_voids_filled_and_counted(tmp_path, bad, n_bad):
    z = np.full((60, 60), 120.0)
    z[30, 30:30 + n_bad] = bad  # under the area, no nodata value declared
    dem = write_dem(tmp_path / "spike.tif", z)
    g, r = build(centre_area(50, 50), tmp_path, dem="spike.tif")
    assert np.allclose(g.elevation_fine_m, 120.0)  # the spike is gone, filled from its neighbours
    assert r.voids_filled == n_bad
    assert any(f"{n_bad} DEM pixel(s) under the area hold elevations outside" in n for n in r.notes)


def test_impossible_elevations_in_a_large_patch_are_refused(tmp_path):
    z = np.full((60, 60), 120.0)
    z[26:31, 26:31] = 3.4028235e38  # 25 pixels inside the 10 x 10 pixels under the area
    write_dem(tmp_path / "patch.tif", z)
    with pytest.raises(InputError, match=r"patch.tif: field 'terrain.dem': a DEM void \(.*outside -500 .. 9000 m\) "
                                         r"of 25 pixels"):
        build(centre_area(50, 50), tmp_path, dem="patch.tif")


def test_real_elevations_at_the_limits_are_kept(tmp_path):
    z = np.full((60, 60), 100.0)
    z[30, 30] = -420.0  # Dead Sea shore
    z[28, 28] = 8848.0  # Everest
    write_dem(tmp_path / "ok.tif", z)
    g, r = build(centre_area(50, 50), tmp_path, dem="ok.tif")
    assert r.voids_filled == 0 and g.elevation_fine_m.min() < 0 and g.elevation_fine_m.max() > 4000


def test_dem_of_another_place_is_named(tmp_path):
    write_dem(tmp_path / "far.tif", np.full((60, 60), 10.0))
    area = Area(width_m=50, height_m=50, centre={"lat": 36.1, "lon": -115.2})  # Nevada, not Barcelona
    with pytest.raises(InputError, match=r"far.tif: field 'terrain.dem': the DEM does not cover the area at all"):
        build(area, tmp_path, dem="far.tif")


# ---------------------------------------------------------------- OSM files written as text

class Osm:
    """A small OSM XML file built from local metres of a reference grid (``g0``)."""

    def __init__(self, g0, bounds_m=(-200.0, -200.0, 300.0, 300.0)):
        self.g0, self.nodes, self.ways, self.rels, self.nid = g0, [], [], [], 0
        self.bounds_m = bounds_m  # (x0, y0, x1, y1) local metres, None: no <bounds>

    def ll(self, x, y):
        from sarplan.terrain import local_to_lonlat

        return tuple(local_to_lonlat(self.g0, np.array([[x, y]]))[0])

    def node(self, x, y) -> int:
        self.nid += 1
        lon, lat = self.ll(x, y)
        self.nodes.append(f' <node id="{self.nid}" lat="{lat:.9f}" lon="{lon:.9f}"/>')
        return self.nid

    def way(self, wid, pts, tags, closed=False, missing=()) -> int:
        refs = [self.node(x, y) for x, y in pts]
        refs += refs[:1] if closed else []
        refs[1:1] = list(missing)  # references to nodes not in the file
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        self.ways.append(f' <way id="{wid}">{nds}{_tags(tags)}</way>')
        return wid

    def relation(self, rid, members, tags):
        ms = "".join(f'<member type="way" ref="{ref}" role="{role}"/>' for ref, role in members)
        self.rels.append(f' <relation id="{rid}">{ms}{_tags({"type": "multipolygon", **tags})}</relation>')

    def write(self, path: Path) -> Path:
        head = []
        if self.bounds_m is not None:
            (w, s), (e, n) = self.ll(*self.bounds_m[:2]), self.ll(*self.bounds_m[2:])
            head = [f' <bounds minlat="{s:.7f}" minlon="{w:.7f}" maxlat="{n:.7f}" maxlon="{e:.7f}"/>']
        path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n'
                        + "\n".join(head + self.nodes + self.ways[::-1] + self.rels) + "\n</osm>\n")
        return path


def _tags(tags: dict) -> str:
    return "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())


AREA = Area(width_m=100, height_m=60, centre={"lat": 41.40, "lon": 2.17})  # 6 x 10 cells of 10 m


def reference_grid():
    return build(AREA, Path("."))[0]


def reach(g, start_rc) -> np.ndarray:
    """(rows, cols) bool: cells a wheeled robot reaches from ``start_rc`` on grid ``g``."""
    from sarplan.costs import arc_costs, epochs_from
    from sarplan.profiles import load_profile

    c = arc_costs(g, load_profile("wheeled"), 0.4, 35.0)
    return np.isfinite(epochs_from(c, g.n_cells, g.cell_of(*start_rc))).reshape(g.rows, g.cols)


RIVER = [(-50, 20), (150, 20), (150, 40), (-50, 40)]  # rows 2 and 3, across the whole area


@pytest.mark.parametrize("tags", [
    {"highway": "footway", "bridge": "yes"}, {"highway": "residential", "bridge": "viaduct", "width": "6"},
    {"highway": "track", "ford": "yes"}, {"highway": "service", "tunnel": "yes"}, {"highway": "path"},
    {"railway": "rail", "bridge": "yes"},
])
def test_a_crossing_way_connects_both_banks(tmp_path, tags):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, RIVER, {"natural": "water"}, closed=True)
    osm.way(2, [(45, 5), (45, 55)], tags)  # north-south through column 4
    g, r = build(AREA, tmp_path, osm=osm.write(tmp_path / "river.osm").name)
    assert g.blocked[2:4].sum() == 2 * 10 - 2 and not g.blocked[2:4, 4].any()  # the bridge cells are free
    assert reach(g, (0, 0))[5].all()  # the whole north bank from the south-west corner
    assert any("stay passable where bridges" in n for n in r.notes)
    # the summary note counts the water as well as the buildings, and the cells blocked
    assert any("0 building footprint(s) and 1 water area(s)" in n and "(18 cells)" in n for n in r.notes)


def test_without_a_crossing_the_river_cuts_the_area(tmp_path):
    g0 = reference_grid()
    for name, tags in (("none", None), ("aqueduct", {"waterway": "canal", "bridge": "aqueduct"}),
                       ("disused", {"highway": "proposed"})):
        osm = Osm(g0)
        osm.way(1, RIVER, {"natural": "water"}, closed=True)
        if tags:
            osm.way(2, [(45, 5), (45, 55)], tags)
        g, _ = build(AREA, tmp_path, osm=osm.write(tmp_path / f"{name}.osm").name)
        assert g.blocked[2:4].all(), name
        assert not reach(g, (0, 0))[4:].any(), name


def test_a_diagonal_bridge_gives_a_corridor_without_corner_cuts(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, RIVER, {"natural": "water"}, closed=True)
    osm.way(2, [(22, 8), (78, 52)], {"highway": "footway", "bridge": "yes"})
    g, _ = build(AREA, tmp_path, osm=osm.write(tmp_path / "diag.osm").name)
    assert reach(g, (0, 0))[5].all()


def test_a_bridge_outline_and_buildings_on_a_bridge(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, RIVER, {"natural": "water"}, closed=True)
    osm.way(2, [(62, 15), (68, 15), (68, 45), (62, 45)], {"man_made": "bridge"}, closed=True)  # column 6
    osm.way(3, [(44, 18), (46, 18), (46, 42), (44, 42)], {"highway": "footway", "bridge": "yes"}, closed=False)
    osm.way(4, [(40, 20), (50, 20), (50, 30), (40, 30)], {"building": "yes"}, closed=True)  # on the footbridge
    g, _ = build(AREA, tmp_path, osm=osm.write(tmp_path / "outline.osm").name)
    assert not g.blocked[2:4, 6].any()  # the bridge area opens its cells
    assert g.blocked[2, 4] and not g.blocked[3, 4]  # a building is not opened by a bridge
    assert reach(g, (0, 0))[5].all()


# ---------------------------------------------------------------- data edges

def test_incomplete_relation_outside_the_area_is_clipped_with_its_distance(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0, bounds_m=(-200, -200, 400, 300))
    # a lake east of the area: its western shore, 77 m past the east edge (x = 100), is in the
    # file; the rest of the ring (way 99) is not
    osm.way(1, [(177, -50), (177, 110), (260, 110)], {})
    osm.relation(5, [(1, "outer"), (99, "outer")], {"natural": "water"})
    g, r = build(AREA, tmp_path, osm=osm.write(tmp_path / "lake.osm").name)
    assert not g.blocked.any()
    note = next(n for n in r.notes if "cannot be closed" in n)
    assert "multipolygon relation 5" in note and "nearest known part is 77 m from the area" in note


@pytest.mark.parametrize("x, where", [(50, "lies inside the area"), (104, "comes within 4 m of the area")])
def test_incomplete_relation_at_the_area_is_refused_with_the_right_distance(tmp_path, x, where):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, [(x, -50), (x, 110)], {})
    osm.relation(5, [(1, "outer"), (99, "outer")], {"natural": "water"})
    with pytest.raises(InputError, match=rf"edge.osm: field 'terrain.osm': multipolygon relation 5 \(natural=water\) "
                                         rf"lacks 1 member way.*its known part {where}"):
        build(AREA, tmp_path, osm=osm.write(tmp_path / "edge.osm").name)


def test_incomplete_relation_at_the_area_is_planned_as_free_ground_when_the_mission_accepts_it(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, [(50, -50), (50, 110)], {})
    osm.relation(5, [(1, "outer"), (99, "outer")], {"natural": "water"})
    g, r = build(AREA, tmp_path, osm=osm.write(tmp_path / "edge.osm").name, allow_partial_osm=True)
    assert not g.blocked.any()
    warning = next(n for n in r.notes if n.startswith("WARNING edge.osm"))
    assert "multipolygon relation 5" in warning and "lies inside the area" in warning and "free ground" in warning


def test_incomplete_relation_keeps_the_rings_its_members_close(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0)
    osm.way(1, [(0, 0), (30, 0), (30, 20)], {})  # two halves of one outer ring: cells (0..1, 0..2)
    osm.way(2, [(30, 20), (0, 20), (0, 0)], {})
    osm.relation(5, [(1, "outer"), (2, "outer"), (98, "inner")], {"building": "yes"})
    g, r = build(AREA, tmp_path, osm=osm.write(tmp_path / "ring.osm").name)
    assert {tuple(c) for c in np.argwhere(g.blocked)} == {(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)}
    assert any("relation 5 (building=yes) lacks members" in n for n in r.notes)


def test_broken_wall_keeps_its_known_stretch(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0)
    # a node missing after the first: the stretch x = 0 .. 20 is unknown, x = 20 .. 100 is known
    osm.way(3, [(0, 35), (20, 35), (60, 35), (100, 35)], {"barrier": "wall"}, missing=[777])
    g, _ = build(AREA, tmp_path, osm=osm.write(tmp_path / "wall.osm").name, block_fraction=0.05)
    assert g.blocked[3, 2:].all() and not g.blocked[3, :2].any() and g.blocked.sum() == 8


def test_area_half_outside_the_osm_file(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0, bounds_m=(-100, -100, 50, 200))  # ends at x = 50: columns 5..9 are outside
    osm.way(1, [(10, 10), (20, 10), (20, 20), (10, 20)], {"building": "yes"}, closed=True)
    path = osm.write(tmp_path / "half.osm")
    with pytest.raises(InputError, match=r"half.osm: field 'terrain.osm': 30 of the area's 60 cells lie outside the "
                                         r"OSM file \(its declared bounds: .*terrain.allow_partial_osm: true"):
        build(AREA, tmp_path, osm=path.name)
    g, r = build(AREA, tmp_path, osm=path.name, allow_partial_osm=True)
    assert g.blocked[1, 1] and any(n.startswith("WARNING half.osm: 30 of the area's 60 cells") for n in r.notes)
    osm.bounds_m = None  # no declared bounds: the extent of its nodes, said so
    osm.write(tmp_path / "nobounds.osm")
    with pytest.raises(InputError, match=r"the extent of its nodes \(it declares no bounds\)"):
        build(AREA, tmp_path, osm="nobounds.osm")


def test_osm_file_of_another_place_is_an_error_naming_it(tmp_path):
    g0 = reference_grid()
    osm = Osm(g0, bounds_m=(5000, 5000, 6000, 6000))
    osm.way(1, [(5100, 5100), (5200, 5100), (5200, 5200), (5100, 5200)], {"building": "yes"}, closed=True)
    osm.write(tmp_path / "elsewhere.osm")
    for allow in (False, True):
        with pytest.raises(InputError, match=r"elsewhere.osm: field 'terrain.osm': the OSM file does not cover the "
                                             r"area at all"):
            build(AREA, tmp_path, osm="elsewhere.osm", allow_partial_osm=allow)


def test_mission_flag_allow_partial_osm(tmp_path):
    from sarplan.grid import build_grid
    from sarplan.mission import parse_mission

    g0 = reference_grid()
    osm = Osm(g0, bounds_m=(-100, -100, 50, 200))
    osm.way(1, [(10, 10), (20, 10), (20, 20), (10, 20)], {"building": "yes"}, closed=True)
    osm.write(tmp_path / "half.osm")
    doc = {"area": AREA.model_dump(exclude_none=True), "terrain": {"osm": "half.osm"}, "err_percent": 50,
           "timing": "epochs", "trt_epochs": 10, "tfs": 1, "fleet": [{"profile": "wheeled"}], "speed_mps": 0.4}
    with pytest.raises(InputError, match="allow_partial_osm"):
        build_grid(parse_mission(doc, "m.yaml", tmp_path))
    doc["terrain"]["allow_partial_osm"] = True
    g, r = build_grid(parse_mission(doc, "m.yaml", tmp_path))
    assert any(n.startswith("WARNING") for n in r.notes)


# ---------------------------------------------------------------- side slopes on a real-shaped mission

def _run_cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "sarplan.cli", *args], capture_output=True, text=True)


def side_slope_mission(tmp_path: Path, grade_deg: float, extra: dict | None = None, **fleet) -> Path:
    """A 50 m x 50 m mission on a plane rising northwards at ``grade_deg`` (the DEM in UTM 31N)."""
    g = math.tan(math.radians(grade_deg))
    dem_function(tmp_path / "side.tif", lambda x, y: 300.0 + g * y + 0 * x)
    lon, lat = lonlat(X0 + 150, Y1 - 150)
    doc = {"name": "side slope", "area": {"width_m": 50, "height_m": 50, "centre": {"lat": lat, "lon": lon},
                                         "cell_size_m": 10},
           "terrain": {"dem": "side.tif"}, "epoch_s": 35, "speed_mps": 0.4, "err_percent": 50, "timing": "epochs", "trt_epochs": 40,
           "tfs": 2, "fleet": [{"profile": "wheeled", **fleet}], "start": {"cell": [0, 0]}}
    doc.update(extra or {})
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_wheeled_robot_gets_no_contour_moves_on_a_steep_side_slope(tmp_path):
    from sarplan.grid import build_grid
    from sarplan.mission import load_mission
    from sarplan.problem import fleet_costs

    m = load_mission(side_slope_mission(tmp_path, 35.0))
    grid, _ = build_grid(m)
    (c,) = fleet_costs(m, grid).values()
    assert (c.src == c.dst).all()  # east-west moves have zero grade on the track but tilt it 35 deg
    m = load_mission(side_slope_mission(tmp_path, 35.0, overrides={"max_tilt_deg": 40}))
    (c,) = fleet_costs(m, build_grid(m)[0]).values()
    moving = c.src != c.dst
    # along the contour and diagonally (26 deg on the track), never straight up or down (35 deg)
    assert moving.any() and set((c.dst[moving] - c.src[moving]).tolist()) == {1, -1, 4, -4, 6, -6}


def test_terrain_preflight_counts_reachable_and_impassable_moves(tmp_path):
    r = _run_cli("terrain", str(side_slope_mission(tmp_path, 35.0)), "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["reachable"] == {"explorable_cells": 25, "from_any_start": 1, "per_robot_type": {"wheeled@0.4mps": 1}}
    mv = s["impassable_moves"]["wheeled"]
    assert mv["moves"] == 2 * (2 * 5 * 4 + 2 * 4 * 4) and mv["passable"] == 0 and mv["blocked_cells"] == 0
    assert mv["too_steep_along_track"] + mv["too_steep_sideways"] == mv["moves"]
    assert mv["too_steep_along_track"] == 2 * 5 * 4  # north-south: 35 deg on the track
    assert mv["too_steep_sideways"] == 2 * 5 * 4 + 2 * 2 * 4 * 4  # east-west (flat on the track), diagonals (26 deg)
    assert s["starts"] == [{"field": "start", "cell": [0, 0]}] and s["base_station"]["cell"] == [0, 0]
    (t,) = s["datum_transformations"]
    assert t["input"] == "DEM" and t["description"]


def test_terrain_names_the_datum_transformation_of_a_nad83_dem(tmp_path):
    # A NAD83 geographic DEM (as USGS NED tiles are) has several candidate operations from the
    # planning CRS; pyproj's default transformer then describes itself as "unavailable until
    # proj_trans is called". The pre-flight check must name the one used at the area, with its accuracy.
    lat0, lon0, res, n = 38.5, -116.5, 1 / 3600, 40
    with rasterio.open(tmp_path / "ned.tif", "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:4269", transform=from_origin(lon0 - n / 2 * res, lat0 + n / 2 * res, res, res)) as dst:
        dst.write(np.full((n, n), 1500.0, dtype="float32"), 1)
    doc = {"name": "nevada", "area": {"width_m": 50, "height_m": 50, "centre": {"lat": lat0, "lon": lon0},
                                      "cell_size_m": 10},
           "terrain": {"dem": "ned.tif"}, "epoch_s": 35, "speed_mps": 0.4, "err_percent": 50, "timing": "epochs", "trt_epochs": 40,
           "tfs": 2, "fleet": [{"profile": "wheeled"}]}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    r = _run_cli("terrain", str(tmp_path / "m.yaml"), "--json")
    assert r.returncode == 0, r.stderr
    (t,) = json.loads(r.stdout)["datum_transformations"]
    assert "NAD83 to WGS 84" in t["description"] and "unavailable" not in t["description"]
    assert t["accuracy_m"] is not None and t["accuracy_m"] > 0


def test_terrain_reachability_of_a_closed_courtyard(tmp_path):
    area = Area(width_m=100, height_m=60, centre={"lat": 41.40, "lon": 2.17}, cell_size_m=10)
    g0 = build(area, tmp_path)[0]
    osm = Osm(g0)
    # a building ring around cells rows 1..4, cols 3..7 with a courtyard of 3 x 2 cells inside
    osm.way(1, [(30, 10), (80, 10), (80, 50), (30, 50)], {"building": "yes"}, closed=True)
    osm.way(2, [(40, 20), (70, 20), (70, 40), (40, 40)], {"building": "yes"}, closed=True)
    text = osm.write(tmp_path / "yard.osm").read_text()
    rel = (' <relation id="9"><member type="way" ref="1" role="outer"/><member type="way" ref="2" role="inner"/>'
           '<tag k="type" v="multipolygon"/><tag k="building" v="yes"/></relation>\n</osm>')
    (tmp_path / "yard.osm").write_text(text.replace(" <way id=\"2\"", " <way id=\"2\"").replace("</osm>", rel)
                                       .replace('<tag k="building" v="yes"/></way>', "</way>"))
    doc = {"area": area.model_dump(exclude_none=True), "terrain": {"osm": "yard.osm"}, "err_percent": 50,
           "timing": "epochs", "trt_epochs": 20, "tfs": 1, "fleet": [{"profile": "wheeled"}], "speed_mps": 0.4, "epoch_s": 25}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    out = tmp_path / "pre"
    r = _run_cli("terrain", str(tmp_path / "m.yaml"), "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["blocked"]["obstacle"] == 5 * 4 - 3 * 2
    assert s["reachable"]["explorable_cells"] == 60 - 14 and s["reachable"]["from_any_start"] == 60 - 14 - 6
    assert sorted(Path(p).name for p in s["written"]) == ["cells.geojson", "elevation.tif", "grid.png", "slope.tif"]
    fc = json.loads((out / "cells.geojson").read_text())
    yard = {(f["properties"]["row"], f["properties"]["col"]) for f in fc["features"]
            if not f["properties"]["blocked"] and not f["properties"]["reachable"]}
    assert yard == {(r_, c_) for r_ in (2, 3) for c_ in (4, 5, 6)}
    png = (out / "grid.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    r = _run_cli("terrain", str(tmp_path / "m.yaml"))
    assert "reachable from the start(s): 40 of 46 explorable cells" in r.stdout


@pytest.mark.parametrize("start, why", [
    ({"cell": [2, 4]}, r"field 'start': start cell \[2, 4\] is an obstacle .*nearest free cell is"),
    ({"cell": [9, 0]}, r"field 'start': the start lies outside the 6 x 10 grid"),
    ({"xy_m": [-5.0, 3.0]}, r"field 'start': the start lies outside"),
])
def test_terrain_refuses_a_blocked_or_outside_start(tmp_path, start, why):
    area = Area(width_m=100, height_m=60, centre={"lat": 41.40, "lon": 2.17}, cell_size_m=10)
    osm = Osm(build(area, tmp_path)[0])
    osm.way(1, [(30, 10), (80, 10), (80, 50), (30, 50)], {"building": "yes"}, closed=True)
    osm.write(tmp_path / "b.osm")
    doc = {"area": area.model_dump(exclude_none=True), "terrain": {"osm": "b.osm"}, "err_percent": 50,
           "timing": "epochs", "trt_epochs": 20, "tfs": 1, "fleet": [{"profile": "wheeled"}], "speed_mps": 0.4, "start": start}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    r = _run_cli("terrain", str(tmp_path / "m.yaml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    import re

    assert re.search(r"m\.yaml: " + why, r.stderr.replace("\n", " ")), r.stderr  # the file, the field, the reason


def test_geojson_with_a_key_given_twice_is_refused(tmp_path):
    # JSON keeps the last of two equal keys: a polygon read that way is not what the file says
    text = json.dumps(_polygon([GOOD_RING]))
    (tmp_path / "area.geojson").write_text(text[:-1] + ', "type": "Point"}')
    with pytest.raises(InputError, match=r"area.geojson: field 'area.geojson': .*duplicate key 'type'"):
        build(Area(geojson="area.geojson"), tmp_path)
