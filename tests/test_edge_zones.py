"""Areas explored from their edge (docs/zones.md): a collapsed footprint no robot enters, whose
cells count toward ERR when a robot is in an open cell within the sensing range.

Oracles are independent of the code under test: which cells see which are recomputed with
plain shapely boxes and points; the routes are checked cell by cell; the bound against the
exact MILP's optimum; the footprint as a no-go zone for the comparison.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import shapely

from conftest import EXAMPLES, mission_dict, plan_file, sarplan_in_process
from sarplan.errors import InputError
from sarplan.fleet import options_of
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import solve
from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.constructive import constructive_plan
from sarplan.validate import validate_plan
from test_terrain import local_ring, write_osm

WHEELED = {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}}
RING = [[20, 20], [30, 20], [30, 30], [20, 30]]  # cell [2, 2] of the 5 x 5 grid of 10 m cells


def footprint(ring=RING, **extra):
    return {"name": "collapsed", "reason": "collapsed house", "explore_from_edge": True, "xy_m": ring, **extra}


def mission(zone, **changes):
    d = mission_dict(tfs=1, fleet=[dict(WHEELED)], err_percent=100, trt_s=400, zones={"areas": [zone]})
    d.update(changes)
    return d


def problem_of(d, k=1, base_dir=None):
    m = parse_mission(d, base_dir=base_dir)
    g = build_grid(m)[0]
    return m, g, build_problem(m, k, g)


def oracle_sight(grid, ring, rng) -> set[tuple[int, int]]:
    """(seer, footprint cell) pairs: the seer's centre within ``rng`` of the footprint cell's square."""
    s, poly = grid.cell_size_m, shapely.Polygon(ring)
    boxes = {(r, c): shapely.box(c * s, r * s, (c + 1) * s, (r + 1) * s) for r in range(grid.rows)
             for c in range(grid.cols)}
    inside = {rc for rc, b in boxes.items() if b.intersection(poly).area > 1e-6}
    out = set()
    for e in inside:
        for rc in boxes:
            if rc not in inside and shapely.Point((rc[1] + .5) * s, (rc[0] + .5) * s).distance(boxes[e]) <= rng + 1e-9:
                out.add((rc[0] * grid.cols + rc[1], e[0] * grid.cols + e[1]))
    return out


def sight_pairs(problem) -> set[tuple[int, int]]:
    sight = problem.sight
    return {(s, int(e)) for s in range(problem.grid.n_cells) for e in sight.of(s)}


# ---------------------------------------------------------------- the sensing relation

@pytest.mark.parametrize("ring,rng", [
    (RING, None),  # default: one cell, the 8 neighbours
    (RING, 15.0),  # 1.5 cells: the 8 neighbours and the 4 cells two away in a row or a column
    ([[10, 10], [30, 10], [30, 20], [10, 20]], 10.0),  # two cells
    ([[21, 21], [29, 23], [24, 28]], 10.0),  # a triangle inside one cell
])
def test_sight_is_every_open_centre_within_range_of_a_footprint_cell(ring, rng):
    extra = {} if rng is None else {"sensing_range_m": rng}
    m, g, p = problem_of(mission(footprint(ring, **extra)))
    assert sight_pairs(p) == oracle_sight(g, ring, rng or g.cell_size_m)
    if rng is None:
        assert {s for s, _ in sight_pairs(p)} == {6, 7, 8, 11, 13, 16, 17, 18}
    zone = g.zones[0]
    assert zone.from_edge and not zone.no_go
    closed = zone.cells.reshape(-1)
    assert g.explorable[closed].all()  # explorable: ERR counts them
    for c in p.costs.values():  # no robot enters
        assert not closed[c.dst].any() and not closed[c.src].any()


# ---------------------------------------------------------------- planning and coverage

@pytest.mark.parametrize("method", ["auto", "milp", "large"])
def test_footprint_cells_explored_from_the_edge_count(method):
    d = mission(footprint(), solver={"method": method, "time_limit_s": 30}, trt_s=300, err_percent=100)
    m, g, p = problem_of(d)
    assert p.required_cells == 25 and g.explorable.sum() == 25  # the footprint is in ERR's denominator
    out = solve(p, options_of(m))
    plan = out.plan
    assert plan is not None and validate_plan(p, plan).ok, out
    assert plan.coverage[-1] == 25 and plan.explored_epoch[12] >= 0
    route = plan.routes[0]
    assert 12 not in route.cells  # explored, never entered
    leg = next(leg for leg in route.legs if 12 in leg.sensed)
    assert leg.dst in {6, 7, 8, 11, 13, 16, 17, 18}
    assert leg.start_epoch + leg.epochs == plan.explored_epoch[12]
    # the robot that senses it pays its exploring energy on that arrival: the step's spending is its
    # base energy, its share of the move and the exploring energy of the cells the arrival explores
    t = leg.start_epoch + leg.epochs - 1
    costs = p.costs[route.profile]
    move = costs.energy_J[costs.index[(leg.src, leg.dst)]] / leg.epochs
    want = costs.base_epoch_J + move + costs.explore_J[leg.dst] * leg.explores + costs.explore_J[12]
    assert -np.diff(route.battery_J)[t] == pytest.approx(want, abs=1e-6)


def test_the_papers_rp_explores_the_footprint_from_its_edge():
    """3 x 3 cells, the centre collapsed: the RP (small enough to solve) covers it from the ring."""
    d = mission(footprint([[10, 10], [20, 10], [20, 20], [10, 20]]), area={"width_m": 30, "height_m": 30},
                trt_s=120, solver={"method": "rp", "time_limit_s": 60})
    m, g, p = problem_of(d)
    out = solve(p, options_of(m))
    assert out.plan is not None and validate_plan(p, out.plan).ok, out
    assert out.plan.coverage[-1] == 9 and 4 not in out.plan.routes[0].cells
    milp = solve(p, replace(options_of(m), method="milp"))
    assert milp.plan.mission_epochs == out.plan.mission_epochs


def _optimum(d, k=1, monkeypatch=None):
    """The MILP's proven optimum (the constructive planner switched off, so the MILP finds it)."""
    m, g, p = problem_of(d, k)
    monkeypatch.setattr("sarplan.solvers.constructive_plan", lambda *a, **kw: None)
    out = solve(p, options_of(m))
    assert out.plan is not None and out.plan.info.status.value == "optimal", out
    assert validate_plan(p, out.plan).ok
    return p, out.plan


def test_err_is_met_sooner_than_with_the_footprint_as_no_go(monkeypatch):
    """A 2 x 2 footprint in a 6 x 6 area, ERR 50 %: from its edge, its four cells come with the
    arrivals round it (18 of 36 cells); as a no-go zone, 16 of the other 32 must each be entered."""
    ring = [[20, 20], [40, 20], [40, 40], [20, 40]]
    base = dict(area={"width_m": 60, "height_m": 60}, err_percent=50, trt_s=600,
                solver={"method": "milp", "time_limit_s": 60})
    edge_p, edge = _optimum(mission(footprint(ring), **base), monkeypatch=monkeypatch)
    nogo = {"name": "collapsed", "reason": "collapsed house", "xy_m": ring}
    nogo_p, blocked = _optimum(mission(nogo, **base), monkeypatch=monkeypatch)
    assert edge_p.required_cells == 18 and nogo_p.required_cells == 16
    assert edge.mission_epochs < blocked.mission_epochs
    assert int(sum(bool(leg.explores) for leg in edge.routes[0].legs)) < 16  # fewer cells entered


STRIP = [[20, 10], [40, 10], [40, 20], [20, 20]]


@pytest.mark.parametrize("changes,ring", [
    ({}, STRIP),
    ({"err_percent": 60}, STRIP),
    ({"tfs": 2, "fleet": [dict(WHEELED, count=2)]}, STRIP),
    ({"area": {"width_m": 60, "height_m": 40}, "err_percent": 80}, STRIP),
    # a corridor with the footprint at its far end: the bound is tight only if the edge term is
    ({"area": {"width_m": 60, "height_m": 10}}, [[50, 0], [60, 0], [60, 10], [50, 10]]),
])
@pytest.mark.parametrize("rng", [10.0, 15.0])
def test_the_bound_stays_below_the_milp_optimum(changes, ring, rng, monkeypatch):
    d = mission(footprint(ring, sensing_range_m=rng), trt_s=400, solver={"method": "milp", "time_limit_s": 60},
                **changes)
    p, plan = _optimum(d, d["tfs"], monkeypatch)
    lb = lower_bound(p).lower_bound_epochs
    assert lb is not None and lb <= plan.mission_epochs


def test_err_of_reachable_counts_the_footprint_cells_a_reachable_cell_senses():
    conv = {"moves": "paper", "start_explored": False, "err_of": "reachable"}
    m, g, p = problem_of(mission(footprint(), conventions=conv))
    assert p.basis_cells == 25 and p.required_cells == 25


def test_a_footprint_only_sensed_is_never_bounded_as_unreachable():
    """Every footprint cell needed: the bound must not call the mission impossible for want of a visit."""
    m, g, p = problem_of(mission(footprint([[0, 0], [20, 0], [20, 10], [0, 10]]), start={"cell": [4, 4]}))
    assert lower_bound(p).lower_bound_epochs is not None
    plan = constructive_plan(p, p.horizon_epochs)
    assert plan is not None and validate_plan(p, plan).ok and plan.coverage[-1] == 25


def test_the_constructive_planner_goes_where_only_edge_cells_are_left():
    """Mid-mission, every open cell explored already: what is left is the footprint, which only an
    arrival in a cell next to it explores (a cell already explored, worth its edge cells alone)."""
    m, g, p = problem_of(mission(footprint(), start={"cell": [0, 0]}))
    before = g.explorable.copy()
    before[12] = False
    p = replace(p, explored_before=before)
    plan = constructive_plan(p, p.horizon_epochs)
    assert plan is not None and validate_plan(p, plan).ok and plan.coverage[-1] == 25
    assert plan.routes[0].cells[-1] in {6, 7, 8, 11, 13, 16, 17, 18}


# ---------------------------------------------------------------- the validator

def _valid(method="auto"):
    d = mission(footprint(), solver={"method": method, "time_limit_s": 20})
    m, g, p = problem_of(d)
    plan = solve(p, options_of(m)).plan
    assert validate_plan(p, plan).ok
    return m, g, p, plan


def _with_leg(plan, ri, li, **changes):
    route = plan.routes[ri]
    legs = list(route.legs)
    legs[li] = replace(legs[li], **changes)
    return replace(plan, routes=(replace(route, legs=tuple(legs)),) + plan.routes[1:])


def test_validator_refuses_coverage_of_the_footprint_claimed_without_a_robot_in_range():
    m, g, p, plan = _valid()
    legs = plan.routes[0].legs
    li = next(i for i, leg in enumerate(legs) if 12 in leg.sensed)
    ring = {6, 7, 8, 11, 13, 16, 17, 18}
    far = next(i for i, leg in enumerate(legs) if leg.dst not in ring and leg.explores)
    # move the claim to an arrival in a cell out of range (two cells from the footprint)
    tampered = _with_leg(_with_leg(plan, 0, li, sensed=()), 0, far, sensed=(12,))
    rep = validate_plan(p, tampered)
    assert not rep.ok
    assert any(f"plan.robots.0.sensed_legs: wheeled-1 leg {far}" in e and "claims to sense cells [12]" in e
               for e in rep.errors), rep.errors
    # dropping the claim where the arrival does sense it is refused too
    rep = validate_plan(p, _with_leg(plan, 0, li, sensed=()))
    assert any(f"leg {li}" in e and "misses [12]" in e for e in rep.errors), rep.errors


def test_validator_recomputes_sight_from_the_zone_geometry_not_the_planners_relation():
    """A problem whose sight relation was (wrongly) emptied: the validator still expects the sensing."""
    m, g, p, plan = _valid()
    emptied = replace(p, sight=replace(p.sight, indptr=np.zeros_like(p.sight.indptr),
                                       indices=p.sight.indices[:0]))
    assert validate_plan(emptied, plan).ok  # its own relation, from the polygon and the range


def test_plan_file_carries_the_sensed_cells_and_a_tampered_file_is_refused(tmp_path):
    d = mission(footprint(), timing="epochs")
    (tmp_path / "m.yaml").write_text(json.dumps(d))
    run = sarplan_in_process
    assert plan_file(tmp_path / "m.yaml", tmp_path / "out")[0].feasible  # as `sarplan plan --out` writes it
    path = tmp_path / "out" / "plan.json"
    doc = json.loads(path.read_text())
    robot = doc["plan"]["robots"][0]
    assert [c for _, cells in robot["sensed_legs"] for c in cells] == [12]
    r = run("validate", str(tmp_path / "m.yaml"), str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    li = robot["sensed_legs"][0][0]
    robot["sensed_legs"] = [[0, [12]]] if li != 0 else [[1, [12]]]  # claimed from another arrival
    path.write_text(json.dumps(doc))
    r = run("validate", str(tmp_path / "m.yaml"), str(path))
    assert r.returncode != 0 and "sensed_legs" in r.stdout + r.stderr
    robot["sensed_legs"] = [[li, [12]], [li, [12]]]
    path.write_text(json.dumps(doc))
    r = run("validate", str(tmp_path / "m.yaml"), str(path))
    assert r.returncode != 0 and "are not distinct leg indices in order" in r.stdout + r.stderr


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("zone,changes,message", [
    (footprint(sensing_range_m=-1.0), {}, r"field 'zones.areas.0.sensing_range_m'"),
    (footprint(sensing_range_m=math.nan), {}, r"field 'zones.areas.0.sensing_range_m'"),
    (footprint(sensing_range_m=1e9), {}, r"field 'zones.areas.0.sensing_range_m'"),
    (footprint(sensing_range_m=90.0), {}, r"field 'zones.areas.0.sensing_range_m': 90 m is more than 8 cells"),
    (footprint(sensing_range_m=2.0), {}, r"field 'zones.areas.0.sensing_range_m': 2 m senses no cell"),
    ({**footprint(), "passable_to": ["quadruped"]}, {}, r"field 'zones.areas.0'.*drop passable_to"),
    ({k: v for k, v in footprint(sensing_range_m=5.0).items() if k != "explore_from_edge"}, {},
     r"field 'zones.areas.0'.*add explore_from_edge: true"),
    (footprint(), {"start": {"cell": [2, 2]}}, r"field 'start': cell \[2, 2\] is inside zone 'collapsed' "
                                               r"\(collapsed house\), an area explored from its edge"),
    (footprint(), {"base_station": {"cell": [2, 2]}}, r"field 'base_station': cell \[2, 2\] is inside zone "
                                                      r"'collapsed'"),
])
def test_bad_edge_zone_input_names_the_file_and_field(zone, changes, message):
    with pytest.raises(InputError, match=message):
        problem_of(mission(zone, **changes))


def test_cli_exits_2_on_a_bad_sensing_range(tmp_path):
    (tmp_path / "bad.yaml").write_text(json.dumps(mission(footprint(sensing_range_m=-3.0))))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(tmp_path / "bad.yaml"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    assert "bad.yaml: field 'zones.areas.0.sensing_range_m'" in r.stderr and "Traceback" not in r.stderr


# ---------------------------------------------------------------- OpenStreetMap

def _osm(tmp_path, tags, **zones):
    area = {"width_m": 60, "height_m": 60, "centre": {"lat": 41.40, "lon": 2.17}}
    _, g0, _ = problem_of(mission(footprint(), area=area, zones={"areas": []}))
    write_osm(tmp_path / "z.osm", [(1, local_ring(g0, 20.5, 20.5, 39.5, 39.5), {"building": "yes", **tags}),
                                   (2, local_ring(g0, 0, 50, 10, 60), {"building": "yes"})])
    d = mission(footprint(), area=area, terrain={"osm": "z.osm"}, zones=zones, err_percent=50, start={"cell": [0, 0]})
    return problem_of(d, base_dir=tmp_path)


@pytest.mark.parametrize("tags", [{"building": "collapsed"}, {"ruins": "yes"}, {"damage": "destroyed"}])
def test_osm_collapsed_buildings_are_explored_from_their_edge(tmp_path, tags):
    m, g, p = _osm(tmp_path, tags)
    edge = [z for z in g.zones if z.from_edge]
    assert len(edge) == 1 and edge[0].sensing_range_m == g.cell_size_m
    fp = np.zeros((6, 6), bool)
    fp[2:4, 2:4] = True
    assert np.array_equal(edge[0].cells, fp)
    assert g.explorable.reshape(6, 6)[fp].all()  # the footprint, blocked as a building, reopened to ERR
    assert g.blocked[5, 0]  # the intact building stays an obstacle
    assert {int(e) for e in p.sight.indices} == set(np.flatnonzero(fp.reshape(-1)).tolist())


def test_osm_edge_rule_can_be_overridden(tmp_path):
    m, g, p = _osm(tmp_path, {"building": "collapsed"}, osm_tags={"building=collapsed": "ignore"})
    assert not any(z.from_edge for z in g.zones) and g.blocked[2:4, 2:4].all()
    m, g, p = _osm(tmp_path, {"building": "yes", "ruins": "no"}, osm_tags={"building=yes": "explore_from_edge"})
    assert [z.name for z in g.zones if z.from_edge] == ["osm building=yes"]


# ---------------------------------------------------------------- the example on real data

def test_eixample_collapsed_block_example():
    from sarplan.mission import load_mission

    m = load_mission(EXAMPLES / "eixample-collapsed.yaml")
    g = build_grid(m)[0]
    edge = [z for z in g.zones if z.from_edge]
    assert edge and all(z.cells.any() for z in edge)
    p = build_problem(m, len(m.fleet), g)
    assert p.sight is not None and p.sight.indices.size > 0


# ---------------------------------------------------------------- execution

@pytest.mark.parametrize("link_lost", [False, True])
def test_the_executor_counts_the_footprint_sensed_from_its_edge(link_lost):
    """Flying the plan: the footprint's data reaches the base with its arrival's, once, and ERR is met."""
    from sarplan.execution import Executor, parse_events
    from sarplan.solvers import SolverOptions

    d = mission(footprint(), timing="continuous", conventions={"start_explored": False}, trt_s=600)
    m, g, p = problem_of(d)
    det = SolverOptions(work_limit=2000, energy_tiebreak=False)
    plan = solve(p, det).plan
    ex = Executor(p, plan, m, replan_options=det)
    events = [{"time_s": 5, "kind": "link_lost", "robot": "wheeled-1", "until_s": 200}] if link_lost else []
    ex.advance(600.0, parse_events({"events": events}).events)
    assert ex.uploaded[12] >= 0 and ex.uploaded_by[12] == "wheeled-1"
    assert (ex.uploaded >= 0).sum() == 25 and ex.completion_s() is not None
    delivered = [c for c, _, _ in ex.deliveries]
    assert len(delivered) == len(set(delivered)) == 25  # each cell once, the seer's own cell not again


def test_the_executor_senses_from_a_cell_explored_before_without_sending_it_again():
    """A corridor, the footprint at its west end, the robot starting beside it (start cells count as
    explored in the plan): the plan senses the footprint on an arrival in the start cell that explores
    nothing else, and the executor delivers each cell once."""
    from sarplan.execution import Executor, parse_events
    from sarplan.solvers import SolverOptions

    d = mission(footprint([[0, 0], [10, 0], [10, 10], [0, 10]]), area={"width_m": 50, "height_m": 10},
                timing="continuous", conventions={"start_explored": True}, trt_s=600, start={"cell": [0, 1]})
    m, g, p = problem_of(d)
    assert sight_pairs(p) == {(1, 0)}
    det = SolverOptions(work_limit=2000, energy_tiebreak=False)
    plan = solve(p, det).plan
    leg = next(leg for leg in plan.routes[0].legs if leg.sensed)
    assert leg.dst == 1 and not leg.explores and leg.sensed == (0,)
    ex = Executor(p, plan, m, replan_options=det)
    ex.advance(600.0, parse_events({"events": []}).events)
    delivered = [c for c, _, _ in ex.deliveries]
    assert 0 in delivered and len(delivered) == len(set(delivered))


def test_the_physics_engine_counts_and_charges_the_footprint_sensed_from_its_edge():
    """Driving the plan in MuJoCo: the arrival that senses the footprint explores it there and pays
    the planner's exploring energy for it (as the timeline charges it)."""
    pytest.importorskip("mujoco")
    from sarplan.physics import drive
    from sarplan.physics.compare import runs_of

    d = mission(footprint(), timing="continuous", conventions={"start_explored": False}, trt_s=600)
    m, g, p = problem_of(d)
    plan = solve(p, options_of(m)).plan
    profiles = {f.robot_id: f.profile for f in m.fleet}
    speeds = {f.robot_id: f.speed_mps for f in m.fleet}
    (run,) = runs_of(p, plan, profiles, speeds)
    (route,) = plan.routes
    seer = next(i for i, leg in enumerate(route.legs) if 12 in leg.sensed)
    costs = p.costs[p.robots[0].profile]
    assert run.legs[seer].explore_J == pytest.approx(float(costs.explore_J[[route.legs[seer].dst, 12]].sum())
                                                     if route.legs[seer].explores else float(costs.explore_J[12]))
    result = drive(p, plan, profiles, speeds)
    explored = {c for o in result.outcomes for _, c in o.trace.explored}
    assert 12 in explored and len(explored) == 25
