"""Zones (docs/zones.md): no-go polygons, areas only some robot types pass, OSM tag rules.

Oracles are independent of the code under test: cell overlaps recomputed with plain
shapely boxes, routes checked cell by cell against the zone masks, the bound against the
exact MILP's optimum, and plans with routes through a zone built by hand.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import shapely

from conftest import EXAMPLES, mission_dict, plan_file, sarplan_in_process
from sarplan.costs import epochs_from
from sarplan.errors import InputError
from sarplan.fleet import options_of
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem, fleet_costs
from sarplan.solvers import solve
from sarplan.solvers.bounds import lower_bound
from sarplan.terrain.geo import local_to_lonlat
from sarplan.types import BLOCK_ZONE, Leg, Plan, RobotRoute
from sarplan.validate import validate_plan
from test_terrain import local_ring, write_osm

WHEELED = {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}}
QUADRUPED = {"profile": "quadruped", "count": 1, "overrides": {"max_speed_mps": 1.0}}
HOLE = {"name": "hole", "reason": "collapsed", "xy_m": [[20, 20], [30, 20], [30, 30], [20, 30]]}
RUBBLE = {"name": "rubble", "reason": "rubble", "passable_to": ["quadruped"],
          "xy_m": [[0, 30], [20, 30], [20, 50], [0, 50]]}


def mixed(zones, **changes):
    """The paper's 50 m area (5 x 5 cells of 10 m) with one wheeled robot and one quadruped."""
    d = mission_dict(tfs=2, fleet=[WHEELED, QUADRUPED], err_percent=100, trt_s=400, zones=zones)
    d.update(changes)
    return d


def grid_of(d, base_dir=None):
    m = parse_mission(d, base_dir=base_dir)
    return m, build_grid(m)[0]


def overlapped(grid, geom) -> np.ndarray:
    """Independent oracle: cells whose box shares area with ``geom`` (local metres)."""
    s = grid.cell_size_m
    out = np.zeros((grid.rows, grid.cols), bool)
    for r in range(grid.rows):
        for c in range(grid.cols):
            out[r, c] = shapely.box(c * s, r * s, (c + 1) * s, (r + 1) * s).intersection(geom).area > 1e-6
    return out


# ---------------------------------------------------------------- rasterising

@pytest.mark.parametrize("ring", [
    [[20, 20], [30, 20], [30, 30], [20, 30]],  # along cell edges: one cell, not its neighbours
    [[19.5, 20], [30, 20], [30, 30.2], [19.5, 30]],  # slivers into the west and north neighbours
    [[3, 3], [47, 9], [25, 44]],  # a slanted triangle
    [[0, 0], [50, 0], [50, 2], [2, 2], [2, 50], [0, 50]],  # an L along the south and west edges
])
def test_a_cell_is_closed_when_the_zone_overlaps_any_of_its_interior(ring):
    _, g = grid_of(mixed({"areas": [dict(HOLE, xy_m=ring)]}))
    expect = overlapped(g, shapely.Polygon(ring))
    assert (g.zones[0].cells == expect).all()
    assert (g.block_reason[expect] == BLOCK_ZONE).all() and not g.blocked[~expect].any()
    assert g.explorable.sum() == g.n_cells - expect.sum()  # no-go cells are not in ERR's basis


def test_margin_widens_the_zone():
    _, g0 = grid_of(mixed({"areas": [HOLE]}))
    _, g1 = grid_of(mixed({"areas": [dict(HOLE, margin_m=1.0)]}))
    assert g0.zones[0].cells.sum() == 1 and g1.zones[0].cells.sum() == 9


def test_lonlat_zone_on_a_placed_area_matches_the_same_zone_in_local_metres():
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    ring = [[12, 14], [41, 17], [33, 48]]
    _, g_xy = grid_of(mixed({"areas": [dict(HOLE, xy_m=ring)]}, area=area))
    ll = local_to_lonlat(g_xy, np.array(ring)).tolist()
    _, g_ll = grid_of(mixed({"areas": [dict(HOLE, xy_m=None, lonlat=ll)]}, area=area))
    assert g_ll.zones[0].cells.sum() >= 4 and (g_ll.zones[0].cells == g_xy.zones[0].cells).all()


# ---------------------------------------------------------------- cost tables and planners

def test_per_type_zone_leaves_only_the_tables_of_types_it_does_not_admit():
    m, g = grid_of(mixed({"areas": [RUBBLE]}))
    rubble = g.zones[0].cells
    assert not g.blocked[rubble].any() and g.explorable.reshape(g.rows, g.cols)[rubble].all()
    costs = fleet_costs(m, g)
    wheeled, quad = costs["wheeled@1mps"], costs["quadruped@1mps"]
    flat = rubble.reshape(-1)
    assert wheeled.kind == "wheeled" and quad.kind == "quadruped"
    assert not flat[wheeled.src].any() and not flat[wheeled.dst].any()  # no arc, no wait in the rubble
    assert flat[quad.dst].any()
    # no wheeled diagonal cuts the corner of a rubble cell
    rs, cs = np.divmod(wheeled.src, g.cols)
    rd, cd = np.divmod(wheeled.dst, g.cols)
    diag = (rs != rd) & (cs != cd)
    assert not (rubble[rs[diag], cd[diag]] | rubble[rd[diag], cs[diag]]).any()
    assert np.isinf(epochs_from(wheeled, g.n_cells, 0)[flat]).all()


# auto with a work limit plans by the constructive walks (they reach the bound); wall-clock auto would
# take milp's path here (the MILP, after a short greedy), so the three cover the three planners
@pytest.mark.parametrize("method, work_limit", [("auto", 2000), ("large", None), ("milp", None)],
                         ids=["auto", "large", "milp"])
def test_every_planner_keeps_each_type_out_of_what_it_cannot_pass(method, work_limit):
    m, g = grid_of(mixed({"areas": [HOLE, RUBBLE]}, solver={"method": method, "time_limit_s": 20,
                                                            "work_limit": work_limit}))
    p = build_problem(m, 2, g)
    out = solve(p, options_of(m))
    plan = out.plan
    assert plan is not None and validate_plan(p, plan).ok
    hole, rubble = (z.cells.reshape(-1) for z in g.zones)
    by = {r.robot_id: r.cells for r in plan.routes}
    assert not hole[by["wheeled-1"]].any() and not hole[by["quadruped-1"]].any()
    assert not rubble[by["wheeled-1"]].any()
    assert rubble[by["quadruped-1"]].any()  # ERR 100 %: the quadruped explores the rubble
    assert out.lower_bound_epochs <= plan.mission_epochs
    if method == "milp":  # the bound, on the per-type tables, is below the proven optimum
        assert plan.info.status.value == "optimal"
        assert lower_bound(p).lower_bound_epochs <= plan.mission_epochs


def test_cells_no_robot_of_the_fleet_can_pass_are_proven_out_of_reach():
    d = mixed({"areas": [RUBBLE]}, tfs=1, fleet=[dict(WHEELED)])
    m, g = grid_of(d)
    p = build_problem(m, 1, g, horizon_epochs=200)
    lb = lower_bound(p)
    assert lb.lower_bound_epochs is None and "blocked" in lb.reason


def test_start_in_a_zone_the_type_may_not_enter_is_an_error():
    d = mixed({"areas": [RUBBLE]}, start={"cell": [4, 0]})
    m, g = grid_of(d)
    with pytest.raises(InputError, match=r"field 'start': robot wheeled-1 \(wheeled\) starts in cell \[4, 0\], "
                                         r"inside zone 'rubble'"):
        build_problem(m, 2, g)
    with pytest.raises(InputError, match=r"field 'start': cell \[2, 2\] is blocked: in no-go zone 'hole' \(collapsed\)"):
        m2, g2 = grid_of(mixed({"areas": [HOLE]}, start={"cell": [2, 2]}))
        build_problem(m2, 2, g2)


# ---------------------------------------------------------------- the validator

def _route_through(p, robot_index, cells):
    """A route along ``cells`` (neighbours) with one step per move, battery left to the checks."""
    r = p.robots[robot_index]
    legs = tuple(Leg(t, a, b, 1, False) for t, (a, b) in enumerate(zip(cells, cells[1:])))
    return RobotRoute(r.robot_id, r.profile, r.start_cell, legs, np.zeros(len(legs) + 1), 0.0)


def _plan(routes, m_epochs, n_cells):
    from sarplan.types import SolveInfo, Status

    return Plan(tuple(routes), m_epochs, np.zeros(m_epochs + 1), np.full(n_cells, -1), 25,
                SolveInfo(Status.FEASIBLE, "hand", None, 0.0))


def test_validator_names_the_zone_a_route_enters():
    m, g = grid_of(mixed({"areas": [RUBBLE]}))
    p = build_problem(m, 2, g)
    # wheeled-1 drives north from cell 0 into the rubble (rows 3-4 of column 0)
    north = [0, 5, 10, 15, 20]
    rep = validate_plan(p, _plan([_route_through(p, 0, north), _route_through(p, 1, north)], 4, g.n_cells))
    zone_errors = [e for e in rep.errors if "zone 'rubble'" in e]
    assert zone_errors and all(e.startswith("plan.robots.0.legs.") for e in zone_errors)
    assert "wheeled-1 (wheeled) leg 2 10 -> 15: enters zone 'rubble' (rubble), which only quadruped may enter" \
        in zone_errors[0]


def test_validator_checks_the_zone_geometry_not_only_its_cells():
    """A zone whose cells were (wrongly) left open: the segment between centres still meets it."""
    m, g = grid_of(mixed({"areas": [RUBBLE]}))
    p = build_problem(m, 2, g)
    z = g.zones[0]
    emptied = replace(p, grid=replace(g, zones=(replace(z, cells=np.zeros_like(z.cells)),)))
    north = [0, 5, 10, 15]
    rep = validate_plan(emptied, _plan([_route_through(p, 0, north), _route_through(p, 1, north)], 3, g.n_cells))
    assert any("plan.robots.0.legs.2" in e and "zone 'rubble'" in e for e in rep.errors)
    assert not any("plan.robots.1" in e and "zone" in e for e in rep.errors)  # the quadruped may


def test_plan_file_made_without_the_zone_is_invalid_for_the_mission_with_it(tmp_path):
    d = mixed({"areas": []}, timing="epochs")
    (tmp_path / "free.yaml").write_text(json.dumps(d))
    d["zones"] = {"areas": [HOLE]}
    (tmp_path / "zoned.yaml").write_text(json.dumps(d))
    run = lambda *a: subprocess.run([sys.executable, "-m", "sarplan.cli", *a], capture_output=True, text=True)  # noqa: E731
    assert plan_file(tmp_path / "free.yaml", tmp_path / "out", work_limit=2000)[0].feasible  # as plan --out writes it
    r = sarplan_in_process("validate", tmp_path / "free.yaml", tmp_path / "out" / "plan.json")
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("validate", str(tmp_path / "zoned.yaml"), str(tmp_path / "out" / "plan.json"))
    assert r.returncode == 1, r.stdout + r.stderr


# ---------------------------------------------------------------- GeoJSON zones

def _fc(*features):
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ring]}}
        for ring, props in features]}


def test_geojson_features_become_zones_with_their_own_reasons_and_types(tmp_path):
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    _, g0 = grid_of(mixed({"areas": []}, area=area))
    ring = lambda *box: [list(p) for p in local_ring(g0, *box)] + [list(local_ring(g0, *box)[0])]  # noqa: E731
    far = [[2.0, 41.0], [2.001, 41.0], [2.001, 41.001], [2.0, 41.0]]
    (tmp_path / "z.geojson").write_text(json.dumps(_fc(
        (ring(2, 2, 18, 18), {"name": "pit", "reason": "open pit"}),
        (ring(32, 32, 58, 58), {"reason": "stairs", "passable_to": ["quadruped"]}),
        (far, {"reason": "elsewhere"}))))
    _, g = grid_of(mixed({"areas": [{"geojson": "z.geojson", "name": "site"}]}, area=area), base_dir=tmp_path)
    names = [(z.name, z.reason, z.passable_to) for z in g.zones]
    assert names == [("pit", "open pit", ()), ("site-2", "stairs", ("quadruped",))]
    assert g.zones[0].cells.sum() == 4 and g.zones[1].cells.sum() == 9


# ---------------------------------------------------------------- bad input: exit 2, file and field

BAD = [
    ({"areas": [dict(HOLE, xy_m=[[0, 0], [30, 30], [30, 0], [0, 30]])]}, r"zones.areas.0.xy_m': the polygon is not valid"),
    ({"areas": [dict(RUBBLE, passable_to=["hovercraft"])]}, r"zones.areas.0.passable_to': unknown robot type 'hovercraft'"),
    ({"areas": [dict(HOLE, xy_m=[[100, 100], [120, 100], [120, 120]])]}, r"zones.areas.0': the zone lies outside the area"),
    ({"areas": [{"geojson": "nowhere.geojson", "reason": "x"}]}, r"nowhere.geojson: field 'zones.areas.0.geojson': file not found"),
    ({"areas": [dict(HOLE, xy_m=[[0, 0], [float("nan"), 10], [10, 10]])]}, r"zones.areas.0.xy_m.1.0'"),
    ({"areas": [dict(HOLE, xy_m=[[0, 0], [float("inf"), 10], [10, 10]])]}, r"zones.areas.0.xy_m.1.0'"),
    ({"areas": [dict(HOLE, xy_m=None, lonlat=[[2.1, 41.0], [2.2, 41.0], [2.2, 41.1]])]},
     r"zones.areas.0.lonlat': lon/lat needs an area placed on the map"),
    ({"areas": [dict(HOLE, reason=None)]}, r"zones.areas.0': .*give the zone a reason"),
    ({"areas": [dict(HOLE, xy_m=[[0, 0], [10, 0], [20, 0]])]}, r"zones.areas.0.xy_m': the polygon is not valid"),
    ({"areas": [dict(HOLE, geojson="z.geojson")]}, r"zones.areas.0': .*give exactly one of lonlat"),
    ({"osm_tags": {"highway=steps": "ignore"}}, r"zones.osm_tags': there is no OpenStreetMap file"),
]
PLACED = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}


def test_a_zone_that_cannot_be_projected_is_an_error():
    far = [[93.0, 0.0], [94.0, 0.0], [94.0, 1.0]]  # 90 degrees from UTM zone 31N: no finite projection
    with pytest.raises(InputError, match=r"mission: field 'zones.areas.0.lonlat': the polygon cannot be projected"):
        grid_of(mixed({"areas": [dict(HOLE, xy_m=None, lonlat=far)]}, area=PLACED))


@pytest.mark.parametrize("zones, message", BAD)
def test_bad_zone_input_names_the_file_and_field(zones, message, tmp_path):
    with pytest.raises(InputError, match=message):
        grid_of(mixed(zones), base_dir=tmp_path)


@pytest.mark.parametrize("doc, message", [
    ("{not json", r"field 'zones.areas.0.geojson': not a readable GeoJSON file"),
    (json.dumps({"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [2, 41]}}),
     r"field 'features.0.geometry': expected a Polygon or MultiPolygon"),
    (json.dumps(_fc(([[2.0, 41.0], [2.1, 41.0], [2.1, 41.1], [2.0, 41.0]], {}))),
     r"field 'features.0.properties.reason': no reason"),
    (json.dumps(_fc(([[2.0, 41.0], [2.1, 41.0], [2.1, 41.1], [2.0, 41.0]], {"reason": "x"}))),
     r"field 'zones.areas.0.geojson': the zone lies outside the area"),
    (json.dumps(_fc(([[2.0, 41.0], [200, 41.0], [2.1, 41.1], [2.0, 41.0]], {"reason": "x"}))),
     r"field 'features.0.geometry': vertex 1"),
    ('{"type": "Polygon", "coordinates": [[[2.0, 41.0], [NaN, 41.0], [2.1, 41.1], [2.0, 41.0]]]}',
     r"field 'zones.areas.0.geojson': not a readable GeoJSON file \(NaN is not a number JSON allows"),
    (json.dumps(_fc(([[2.0, 41.0], [2.1, 41.0], [2.1, 41.1], [2.0, 41.0]], {"reason": "x", "passable_to": "all"}))),
     r"field 'features.0.properties.passable_to': a list of robot types"),
])
def test_bad_geojson_zone_file(doc, message, tmp_path):
    (tmp_path / "z.geojson").write_text(doc)
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    with pytest.raises(InputError, match=r"z.geojson: " + message):
        grid_of(mixed({"areas": [{"geojson": "z.geojson"}]}, area=area), base_dir=tmp_path)


def test_cli_exits_2_naming_the_mission_file_and_field(tmp_path):
    d = mixed({"areas": [dict(RUBBLE, passable_to=["hovercraft"])]})
    path = tmp_path / "bad-zone.yaml"
    path.write_text(json.dumps(d))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(path), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "bad-zone.yaml: field 'zones.areas.0.passable_to': unknown robot type 'hovercraft'" in r.stderr
    assert "Traceback" not in r.stderr


# ---------------------------------------------------------------- OpenStreetMap tags

def _osm_area(tmp_path, **zones):
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    d = mixed(zones, area=area, terrain={"osm": "z.osm"})
    _, g0 = grid_of(mixed({"areas": []}, area=area))
    osm = write_osm(tmp_path / "z.osm", [(1, local_ring(g0, 5, 35, 25, 55), {"landuse": "construction"})])
    (a, b) = local_to_lonlat(g0, np.array([[35, 5], [35, 55]]))
    steps = (f' <node id="1" lat="{a[1]:.9f}" lon="{a[0]:.9f}"/>\n <node id="2" lat="{b[1]:.9f}" lon="{b[0]:.9f}"/>\n'
             ' <way id="7"><nd ref="1"/><nd ref="2"/><tag k="highway" v="steps"/></way>\n</osm>')
    osm.write_text(osm.read_text().replace("</osm>", steps))
    return grid_of(d, base_dir=tmp_path)[1]


def test_osm_steps_are_legged_only_and_construction_is_no_go(tmp_path):
    g = _osm_area(tmp_path)
    by = {z.name: z for z in g.zones}
    steps, site = by["osm highway=steps"], by["osm landuse=construction"]
    assert steps.passable_to == ("quadruped",) and site.no_go
    assert [tuple(rc) for rc in np.argwhere(steps.cells)] == [(r, 3) for r in range(6)]  # a 2 m wide corridor at x 35 m
    assert [tuple(rc) for rc in np.argwhere(site.cells)] == [(r, c) for r in (3, 4, 5) for c in (0, 1, 2)]
    assert (g.block_reason[site.cells] == BLOCK_ZONE).all() and not g.blocked[steps.cells].any()


def test_a_closed_ring_of_steps_is_a_corridor_not_the_square_it_encloses(tmp_path):
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    _, g0 = grid_of(mixed({"areas": []}, area=area))
    write_osm(tmp_path / "ring.osm", [(3, local_ring(g0, 15, 15, 45, 45), {"highway": "steps"})])
    _, g = grid_of(mixed({}, area=area, terrain={"osm": "ring.osm"}), base_dir=tmp_path)
    cells = g.zones[0].cells
    assert cells[1, 1] and cells[1, 2] and cells[4, 4] and not cells[2, 2] and not cells[0, 0]


def test_osm_tag_rules_can_be_overridden(tmp_path):
    g = _osm_area(tmp_path, osm_tags={"highway=steps": "ignore", "landuse=construction": ["quadruped", "wheeled"]})
    assert [(z.name, z.passable_to) for z in g.zones] == [("osm landuse=construction", ("quadruped", "wheeled"))]
    assert not g.blocked.any()
    with pytest.raises(InputError, match=r"field 'zones.osm_tags.steps': an OpenStreetMap tag is written key=value"):
        _osm_area(tmp_path, osm_tags={"steps": "no_go"})
    with pytest.raises(InputError, match=r"zones.osm_tags.highway=steps.passable_to': unknown robot type 'tank'"):
        _osm_area(tmp_path, osm_tags={"highway=steps": ["tank"]})


# ---------------------------------------------------------------- real data

def test_eixample_example_zones_on_the_real_map():
    from sarplan.mission import load_mission

    m = load_mission(EXAMPLES / "eixample-zones.yaml")
    g, report = build_grid(m)
    cordon, rubble = g.zones
    assert cordon.no_go and rubble.passable_to == ("quadruped",) and rubble.name == "rubble"
    assert cordon.cells.sum() >= 9 and rubble.cells.sum() >= 9
    assert any(n.startswith("zones: 2 zone(s)") for n in report.notes)
    costs = fleet_costs(m, g)
    assert not rubble.cells.reshape(-1)[costs["wheeled@0.7mps"].dst].any()


def test_cells_geojson_names_the_zones_of_each_cell():
    from sarplan.terrain.export import cells_geojson

    _, g = grid_of(mixed({"areas": [dict(HOLE, xy_m=[[12, 14], [41, 17], [33, 48]]), RUBBLE]}, area=PLACED))
    props = {f["properties"]["cell"]: f["properties"] for f in cells_geojson(g)["features"]}
    for cell, p in props.items():
        rc = g.row_col(cell)
        assert p["zones"] == [z.name for z in g.zones if z.cells[rc]]
        assert (p["block_reason"] == "no-go zone") == bool(g.zones[0].cells[rc])
    assert sum("rubble" in p["zones"] for p in props.values()) == g.zones[1].cells.sum() > 0


def test_the_map_draws_each_zone_and_the_cells_no_go_zones_close():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sarplan.report.plots import _zones

    _, g = grid_of(mixed({"areas": [HOLE, RUBBLE]}))
    fig, ax = plt.subplots()
    _zones(ax, g)
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["cells a no-go zone closes", "no-go zone", "zone passable to quadruped"]
    assert sorted(t.get_text() for t in ax.texts) == ["hole", "rubble"]
    shown = ax.images[0].get_array()
    assert (~np.isnan(np.asarray(shown, float)) == g.zones[0].cells).all()
    plt.close(fig)


def test_the_note_counts_the_cells_each_kind_of_zone_closes():
    corner = dict(HOLE, name="corner", xy_m=[[0, 40], [10, 40], [10, 50], [0, 50]])  # one rubble cell, no-go too
    m = parse_mission(mixed({"areas": [corner, RUBBLE]}))
    notes = build_grid(m)[1].notes
    assert "zones: 2 zone(s); 1 cell(s) blocked by no-go zones, 3 open cell(s) passable only to some robot types " \
           "(docs/zones.md)" in notes
