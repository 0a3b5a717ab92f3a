"""Hostile input on the fields that came with areas explored from their edge, swap bays and
the calibrated profile figures (docs/zones.md, docs/return.md, docs/profiles.md).

Every number of those fields meets NaN, infinities, absurd magnitudes, zero, negatives, text
and booleans (the generators of ``test_hostile_input``); then the cases a type check cannot
see: zones overlapping each other or the map edge, a footprint over the whole area, ranges
against the grid, a start, base or depot inside an area explored from its edge, and each time
the message must name the file and the exact field (exit code 2) or, for a mission that is
well formed but cannot be met, say why.
"""

from __future__ import annotations

import pytest

from conftest import mission_dict
from sarplan import limits
from sarplan.errors import InputError
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.profiles import parse_profile
from test_hostile_input import (BAD_BOOLS, BAD_INTS, BAD_REALS, BAD_TYPES_FOR_REAL, SRC, _assert_names,
                                _assert_reason, _bad_cases, _int_ok, _mission_with, _profile, _real_ok, _set,
                                refuses_mission_number)

SQ = lambda x0, y0, x1, y1: [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]  # noqa: E731
EDGE = {"name": "collapsed", "reason": "collapsed house", "explore_from_edge": True, "xy_m": SQ(20, 20, 30, 30)}
ZONES = {"zones": {"areas": [EDGE]}}
BAYS = {"return": {"to": "base", "swap_s": 30, "capacity": 1}}
FAST = {"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}  # the paper's 1 m/s runs
DEPOT = {"return": {"to": [{"cell": [0, 0], "capacity": 1}], "swap_s": 30}}

NEW_MISSION_REALS = [  # (field, base changes, lo, hi, lo_open, hi_open)
    ("zones.areas.0.sensing_range_m", ZONES, 0, limits.MAX_SENSING_RANGE_M, True, False),
    ("zones.areas.0.margin_m", ZONES, 0, limits.MAX_LENGTH_M, False, False),
    ("return.swap_s", BAYS, 0, limits.MAX_TRT_S, True, False),
]
NEW_MISSION_INTS = [
    ("return.capacity", BAYS, 1, limits.MAX_BAYS),
    ("return.to.0.capacity", DEPOT, 1, limits.MAX_BAYS),
]
NEW_MISSION_BOOLS = [("zones.areas.0.explore_from_edge", ZONES), ("return.power_down", BAYS)]
NEW_PROFILE_REALS = [  # (field, bundled profile, lo, hi, lo_open, hi_open)
    ("motion.side_slip", "wheeled", 0, limits.MAX_MU, False, False),
    ("max_tilt_deg", "wheeled", 0, 60, True, False),
    ("max_attitude_deg", "wheeled", 0, 90, True, False),
    ("move_overhead_s", "wheeled", 0, limits.MAX_DWELL_S, False, False),
    ("move_overhead_s", "quadruped", 0, limits.MAX_DWELL_S, False, False),
]


@pytest.mark.parametrize("spec, value", _bad_cases(NEW_MISSION_REALS, BAD_REALS + BAD_TYPES_FOR_REAL, _real_ok))
def test_new_mission_numbers_are_finite_typed_and_in_range(spec, value):
    refuses_mission_number(spec, value)


@pytest.mark.parametrize("spec, value", _bad_cases(NEW_MISSION_INTS, BAD_INTS + [None, []], _int_ok))
def test_swap_bays_are_whole_numbers_in_range(spec, value):
    field, base = spec[0], spec[1]
    if value is None:  # null is "no limit": the default, accepted
        assert parse_mission(_mission_with(field, base, value), source=SRC)
        return
    with pytest.raises(InputError) as e:
        parse_mission(_mission_with(field, base, value), source=SRC)
    _assert_names(e, SRC, field)


@pytest.mark.parametrize("field, base", NEW_MISSION_BOOLS)
@pytest.mark.parametrize("value", BAD_BOOLS)
def test_new_mission_booleans_are_booleans(field, base, value):
    with pytest.raises(InputError) as e:
        parse_mission(_mission_with(field, base, value), source=SRC)
    _assert_names(e, SRC, field)


@pytest.mark.parametrize("spec, value", _bad_cases(NEW_PROFILE_REALS, BAD_REALS + BAD_TYPES_FOR_REAL, _real_ok))
def test_new_profile_numbers_are_finite_typed_and_in_range(spec, value):
    field, name = spec[0], spec[1]
    with pytest.raises(InputError) as e:
        parse_profile(_set(_profile(name), field, value), source="p.yaml")
    _assert_names(e, "p.yaml", field)
    _assert_reason(e, value)


def test_borderline_new_values_are_accepted():
    ok = parse_mission(_mission_with("zones.areas.0.sensing_range_m", ZONES, limits.MAX_SENSING_RANGE_M))
    assert ok.spec.zones.areas[0].sensing_range_m == limits.MAX_SENSING_RANGE_M
    bays = parse_mission(_mission_with("return.capacity", BAYS, limits.MAX_BAYS)).spec.finish.capacity
    assert bays == limits.MAX_BAYS
    p = _profile("wheeled")
    p.update(max_tilt_deg=60, max_attitude_deg=90, move_overhead_s=limits.MAX_DWELL_S)
    p["motion"]["side_slip"] = 0
    prof = parse_profile(p)
    assert (prof.max_tilt_deg, prof.max_attitude_deg, prof.motion.side_slip) == (60, 90, 0)



@pytest.mark.parametrize("changes, named", [({"max_tilt_deg": 30, "max_attitude_deg": 5}, "max_tilt_deg"),
                                            ({"max_climb_deg": 20, "max_attitude_deg": 19.5}, "max_climb_deg")])
def test_a_body_limit_below_the_ground_the_robot_may_drive_on_is_refused(changes, named):
    """The body tilts at least as much as the ground under it: an attitude limit below the tilt (or
    climb) limit would let the planner send the robot where the engine must stop it."""
    p = _profile("wheeled")
    p.pop("max_tilt_deg", None)
    p.update(changes)
    with pytest.raises(InputError) as e:
        parse_profile(p, source="p.yaml")
    assert "p.yaml" in str(e.value) and "max_attitude_deg" in str(e.value) and named in str(e.value)
    p["max_attitude_deg"] = p.get("max_tilt_deg", p["max_climb_deg"])  # equal: accepted
    assert parse_profile(p).attitude_limit_deg == p["max_attitude_deg"]


# --- what a type check cannot see: the zones against the grid and the mission's points ---------------
def _problem(**changes):
    """Build the grid and the problem of the paper's 50 m mission (5 x 5 cells of 10 m) with changes."""
    m = parse_mission(mission_dict(**changes), source=SRC)
    grid, _ = build_grid(m)
    return m, grid, build_problem(m, m.spec.tfs, grid)


def _refused(**changes) -> str:
    with pytest.raises(InputError) as e:
        _problem(**changes)
    msg = str(e.value)
    assert msg.startswith(f"{SRC}: field '") and "Traceback" not in msg, msg
    return msg


def _edge(**kw) -> dict:
    return {"areas": [{**EDGE, **kw}]}


@pytest.mark.parametrize("changes, field", [
    ({"start": {"cell": [2, 2]}}, "start"),
    ({"base_station": {"xy_m": [25, 25]}}, "base_station"),
    ({"return": {"to": [{"cell": [0, 0]}, {"cell": [2, 2]}]}}, "return.to.1"),
    ({"fleet": [{**FAST, "start": {"cell": [2, 2]}}]}, "fleet.0.start"),
    ({"tfs": 2, "fleet": [{**FAST, "robots": [{}, {"start": {"xy_m": [25, 25]}}]}]}, "fleet.0.robots.1.start"),
    ({"tfs": 2, "fleet": [{**FAST, "count": 1}, {"profile": "quadruped", "count": 1, "speed_mps": 0.5,
                                               "start": {"cell": [2, 2]}}]},
     "fleet.1.start"),
])
def test_a_point_inside_an_area_explored_from_its_edge_names_its_own_field(changes, field):
    msg = _refused(zones=_edge(), **{"tfs": 1, **changes})
    assert f"field '{field}': cell [2, 2] is inside zone 'collapsed' (collapsed house), an area explored from its " \
           "edge, which no robot enters" in msg, msg


def test_a_zone_too_small_to_close_a_cell_says_so_not_that_it_lies_outside():
    msg = _refused(zones=_edge(xy_m=SQ(24, 24, 24 + 1e-7, 24 + 1e-7)))
    assert "field 'zones.areas.0': the zone closes no cell" in msg and "outside" not in msg, msg
    msg = _refused(zones=_edge(xy_m=SQ(60, 60, 90, 90)))
    assert "field 'zones.areas.0': the zone lies outside the area" in msg, msg


@pytest.mark.parametrize("rng, seers", [(4.999, None), (5.0, "sides"), (7.0, "sides"), (7.08, "ring"),
                                         (80.0, "all"), (80.001, None)])
def test_sensing_range_against_the_cell_and_the_grid(rng, seers):
    """Half a cell is the least range that senses a neighbour (the four beside it), 8 cells the
    most; a range wider than the whole 50 m grid senses from every open cell."""
    if seers is None:
        msg = _refused(zones=_edge(sensing_range_m=rng))
        assert "field 'zones.areas.0.sensing_range_m'" in msg, msg
        return
    _, grid, p = _problem(zones=_edge(sensing_range_m=rng))
    zone = grid.cell_of(2, 2)
    got = {grid.row_col(c) for c in range(grid.n_cells) if zone in p.sight.of(c).tolist()}
    ring = {(2 + dr, 2 + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)} - {(2, 2)}
    want = {"sides": {(1, 2), (3, 2), (2, 1), (2, 3)}, "ring": ring,
            "all": {(r, c) for r in range(5) for c in range(5)} - {(2, 2)}}[seers]
    assert got == want


def test_zones_over_each_other_and_over_the_map_edge_plan_and_count_once():
    """Two overlapping areas explored from their edge, one given twice, one beyond the map edge,
    and a no-go zone over part of one: each cell is counted once and the no-go zone wins."""
    areas = [EDGE, dict(EDGE), {**EDGE, "name": "b", "xy_m": SQ(25, 25, 40, 40), "sensing_range_m": 20},
             {**EDGE, "name": "edge", "xy_m": SQ(40, 40, 90, 90)},
             {"name": "gas", "reason": "gas leak", "xy_m": SQ(30, 30, 40, 40)}]
    _, grid, p = _problem(zones={"areas": areas})
    assert grid.blocked[3, 3] and int(grid.blocked.sum()) == 1  # the no-go zone closes (3, 3) for good
    sensed = {grid.row_col(c) for c in set(p.sight.indices.tolist())}
    assert sensed == {(2, 2), (2, 3), (3, 2), (4, 4)}
    assert int(grid.explorable.sum()) == 24


def test_a_footprint_over_the_whole_area_but_the_start_is_answered_with_the_reason(tmp_path):
    import subprocess
    import sys

    import yaml

    d = mission_dict(zones=_edge(xy_m=[[10, 0], [50, 0], [50, 50], [0, 50], [0, 10], [10, 10]]),
                     solver={"work_limit": 1})
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(d))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(path), "--quiet"], capture_output=True,
                       text=True)
    assert r.returncode == 3, r.stderr
    out = " ".join((r.stdout + r.stderr).split())  # the reason wraps on the terminal
    assert "only 4 of 25 explorable cells can be reached from the start or sensed from the edge" in out, out
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("base", [{"base_station": {"cell": [2, 2]}}, {"start": {"cell": [2, 2]}}])
def test_a_blocked_base_of_return_base_names_the_base_field(base):
    """``return: base`` with the base station (or the start standing for it) in a no-go zone: the field to
    fix is the base, not a made-up 'return.to: base (...)'."""
    gas = {"name": "gas", "reason": "gas leak", "xy_m": SQ(20, 20, 30, 30)}
    msg = _refused(zones={"areas": [gas]}, **{"return": "base"}, **base)
    field = next(iter(base))
    assert f"field '{field}': cell [2, 2] is blocked: in no-go zone 'gas'" in msg, msg


def test_an_area_explored_from_its_edge_that_a_no_go_zone_covers_is_noted():
    m = parse_mission(mission_dict(zones={"areas": [EDGE, {"name": "gas", "reason": "gas leak",
                                                           "xy_m": SQ(15, 15, 35, 35)}]}), source=SRC)
    grid, report = build_grid(m)
    notes = [n for n in report.notes if "explored from its edge, but none of its cells is left" in n]
    assert notes == [f"zone 'collapsed' (zones.areas.0): explored from its edge, but none of its cells is left to "
                     "explore (no-go zones, obstacles or the outside of the area cover them all); it changes nothing"]
    assert not any(z.from_edge and (z.cells & ~grid.blocked).any() for z in grid.zones)


@pytest.mark.parametrize("where", ["folder", "under a file"])
def test_calibrate_refuses_an_unwritable_out_before_its_reference_runs(tmp_path, where):
    """``sarplan physics PROFILE --calibrate --out`` a folder, or below a file: exit 2 at once (it failed
    with an internal error after minutes of engine runs)."""
    import subprocess
    import sys
    import time

    (tmp_path / "f.yaml").write_text("x")
    out = tmp_path if where == "folder" else tmp_path / "f.yaml" / "p.yaml"
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "physics", "wheeled", "--calibrate", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith(f"error: --out {out}") and "Traceback" not in r.stderr, r.stderr
    assert time.perf_counter() - t0 < 30  # refused before the engine runs


def test_robots_that_cannot_reach_a_depot_are_named_in_a_note():
    """A no-go wall between the start and the only depot: the answer's reason speaks of round trips;
    a note says which robots cannot get home at all, and from where."""
    from sarplan.fleet import plan_mission
    from sarplan.report import summary

    wall = {"name": "wall", "reason": "collapsed wall", "xy_m": SQ(30, 0, 40, 50)}
    m = parse_mission(mission_dict(tfs=2, zones={"areas": [wall]}, solver={"work_limit": 1},
                                   **{"return": {"to": [{"cell": [0, 4]}], "swap_s": 30}}), source=SRC)
    s = summary(plan_mission(m))
    assert not s["feasible"]
    assert "return: no depot can be reached from the start of wheeled-1 (cell [0, 0]), wheeled-2 (cell [0, 0]) " \
           "(the way is closed): no plan can send them and bring them back (docs/return.md)" in s["notes"], s["notes"]
    ok = summary(plan_mission(parse_mission(mission_dict(tfs=2, solver={"work_limit": 1},
                                                         **{"return": {"to": [{"cell": [0, 4]}]}}), source=SRC)))
    assert not any(n.startswith("return: no depot") for n in ok["notes"])


def test_the_terrain_check_counts_the_cells_sensed_from_an_edge_as_the_planner_does():
    """`sarplan terrain` counts a footprint's cells that reachable cells sense as reachable, as the
    plan's ERR basis does (it said 24 of 25 where the plan said 25)."""
    from sarplan.problem import fleet_costs, reachable_cells
    from sarplan.terrain.preflight import preflight

    m, grid, _ = _problem(zones=_edge())
    s = preflight(m, grid, None)
    planner = int(reachable_cells(m, grid, fleet_costs(m, grid)).sum())
    assert grid.explorable.sum() == planner == s["reachable"]["from_any_start"]
    assert list(s["reachable"]["per_robot_type"].values()) == [planner]
