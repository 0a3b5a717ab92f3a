"""Tampered plan files, and the commands that read plans, on a plan that uses an area explored
from its edge and a one-bay depot (docs/zones.md, docs/return.md).

The plan is written by ``sarplan plan``: two wheeled robots on small batteries fly sorties to a
base with one swap bay, the second home waits for the bay, and an arrival senses the cell of a
collapsed shed from its edge. Then every field of the file is changed, removed, retyped and
given NaN / infinities / huge numbers (the walkers of ``test_plan_tampering``), and the new
fields (``sensed_legs``, ``swap_legs``, the wait for a bay, ``end_epochs``) are tampered by hand:
``sarplan validate`` must refuse each, naming the field. ``sarplan report`` and ``simulate`` must
read the plan, and what they show must follow it (energy across swaps, the swap actions).
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest

import test_plan_tampering as T
from test_report_html import browser  # noqa: F401  (the headless browser fixture)

INVALID, BAD_INPUT = T.INVALID, T.BAD_INPUT
MISSION = """name: edge-bays
area: {width_m: 50, height_m: 50, cell_size_m: 10}
timing: epochs
epoch_s: 10
speed_mps: 1.0
err_percent: 84
trt_s: 1000
tfs: 2
conventions: {moves: physical, start_explored: false}
fleet:
  - profile: wheeled
    overrides: {max_speed_mps: 1.0, battery_J: 2500}
zones:
  areas:
    - {name: rubble, reason: collapsed shed, explore_from_edge: true, sensing_range_m: 15,
       xy_m: [[20, 20], [30, 20], [30, 30], [20, 30]]}
return: {to: base, swap_s: 30, capacity: 1}
solver: {work_limit: 2, time_limit_s: 60}
"""


def _run(*args):
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """(mission file, run folder, plan document, robot waiting for the bay, its wait leg)."""
    tmp = tmp_path_factory.mktemp("edge-bays")
    mission = tmp / "edge-bays.yaml"
    mission.write_text(MISSION)
    res = _run("plan", mission, "--out", tmp / "out", "--quiet")
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp / "out" / "plan.json").read_text())
    waits = [(ri, li) for ri, r in enumerate(doc["plan"]["robots"]) for li in r.get("swap_legs", [])
             if li > 0 and r["legs"][li - 1][1] == r["legs"][li - 1][2] == r["legs"][li][1]]
    assert waits, "no robot waits for the bay: the fixture no longer exercises swap bays"
    assert any(r.get("sensed_legs") for r in doc["plan"]["robots"]), "no arrival senses the edge zone"
    return mission, tmp / "out", doc, waits[0]


@pytest.fixture
def plans(run):
    """The shape ``test_plan_tampering.check_all`` reads."""
    mission, _, doc, _ = run
    return {"edge-bays": (mission, doc, T.VALID)}


def test_untouched_plan_is_valid(run, tmp_path):
    mission, _, doc, _ = run
    assert T.validate(mission, doc, tmp_path)[0] == T.VALID


def test_every_scalar_changed(plans, tmp_path):
    _, doc, _ = plans["edge-bays"]
    muts = [("changed", p, T.put(doc, p, T.changed(v))) for p, v in T.leaves(doc) if not T.HISTORY.match(T.dotted(p))]
    T.check_all(plans, tmp_path, "edge-bays", muts, {INVALID, BAD_INPUT})


def test_every_field_removed(plans, tmp_path):
    """Removing ``plan.end_epochs`` of a return plan is named as such (it was blamed on an off_epoch)."""
    _, doc, _ = plans["edge-bays"]
    muts = []
    for path in T.objects(doc):
        for key in T.at(doc, path):
            d = copy.deepcopy(doc)
            del T.at(d, path)[key]
            muts.append(("removed", path + (key,), d))
    T.check_all(plans, tmp_path, "edge-bays", muts, {INVALID, BAD_INPUT})


def test_wrong_types_and_non_numbers(plans, tmp_path):
    _, doc, _ = plans["edge-bays"]
    muts = [("type", p, T.put(doc, p, T.wrong_type(v))) for p, v in T.leaves(doc)]
    numbers = [p for p, v in T.leaves(doc) if isinstance(v, (int, float)) and not isinstance(v, bool)
               and p[:1] == ("plan",)]
    for bad in ("NaN", "-Infinity", str(T.HUGE)):
        muts += [(bad, p, json.dumps(T.put(doc, p, "__B__")).replace('"__B__"', bad)) for p in numbers]
    T.check_all(plans, tmp_path, "edge-bays", muts, {BAD_INPUT})


def _robot_with(doc, key):
    return next(i for i, r in enumerate(doc["plan"]["robots"]) if r.get(key))


def _sensed_cases(doc):
    """(label, robot index, new sensed_legs, field path named) of hand-made tamperings."""
    ri = _robot_with(doc, "sensed_legs")
    other = 1 - ri
    (li, cells), n = doc["plan"]["robots"][ri]["sensed_legs"][0], len(doc["plan"]["robots"][ri]["legs"])
    c = cells[0]
    return [
        ("dropped", ri, [], INVALID), ("moved", ri, [[li + 1, cells]], INVALID),
        ("cell twice", ri, [[li, [c, c]]], INVALID), ("leg twice", ri, [[li, cells], [li, cells]], INVALID),
        ("open cell", ri, [[li, [0]]], INVALID), ("extra cell", ri, [[li, sorted({0, *cells})]], INVALID),
        ("off the grid", ri, [[li, [10**6]]], INVALID), ("past the last leg", ri, [[li, cells], [n, cells]], INVALID),
        ("sensed by both", other, [[li, cells]], INVALID), ("no cells", ri, [[li, []]], BAD_INPUT),
        ("negative leg", other, [[-1, cells]], BAD_INPUT), ("negative cell", ri, [[li, [-5]]], BAD_INPUT),
        ("flat", ri, [li, cells], BAD_INPUT), ("three items", ri, [[li, cells, 3]], BAD_INPUT),
        ("text index", ri, [[str(li), cells]], BAD_INPUT), ("boolean index", ri, [[True, cells]], BAD_INPUT),
        ("null", ri, None, BAD_INPUT),
    ]


@pytest.mark.parametrize("case", range(17))
def test_tampered_sensed_legs_are_refused_naming_the_field(run, tmp_path, case):
    mission, _, doc, _ = run
    label, ri, value, code = _sensed_cases(doc)[case]
    d = copy.deepcopy(doc)
    d["plan"]["robots"][ri]["sensed_legs"] = value
    got, stderr = T.validate(mission, d, tmp_path)
    assert got == code and f"plan.robots.{ri}.sensed_legs" in stderr and "Traceback" not in stderr, (label, stderr)


def _fold_wait_into_swap(d, ri, li):
    """The robot swaps as soon as it is home, while the other robot holds the one bay."""
    r = d["plan"]["robots"][ri]
    wait, swap = r["legs"][li - 1], r["legs"][li]
    r["legs"][li - 1] = [wait[0], wait[1], wait[2], wait[3] + swap[3], False]
    del r["legs"][li]
    r["swap_legs"] = [i if i < li else i - 1 for i in r["swap_legs"]]
    r["sensed_legs"] = [[i if i < li else i - 1, c] for i, c in r.get("sensed_legs", [])] or r.pop("sensed_legs", [])


def _wait_after_swap(d, ri, li):
    """The robot swaps at once and waits after: the same time at the depot, two robots in one bay."""
    r = d["plan"]["robots"][ri]
    wait, swap = r["legs"][li - 1], r["legs"][li]
    r["legs"][li - 1] = [wait[0], wait[1], wait[2], swap[3], False]
    r["legs"][li] = [wait[0] + swap[3], swap[1], swap[2], wait[3], False]
    r["swap_legs"] = [li - 1 if i == li else i for i in r["swap_legs"]]


def _wait_as_swap(d, ri, li):
    d["plan"]["robots"][ri]["swap_legs"] = sorted({li - 1, *d["plan"]["robots"][ri]["swap_legs"]} - {li})


def _swap_twice(d, ri, li):
    d["plan"]["robots"][ri]["swap_legs"] = sorted(d["plan"]["robots"][ri]["swap_legs"] + [li])


def _no_swaps(d, ri, li):
    d["plan"]["robots"][ri]["swap_legs"] = []


def _longer_wait(d, ri, li):
    r = d["plan"]["robots"][ri]
    r["legs"][li - 1][3] += 1
    for g in r["legs"][li:]:
        g[0] += 1


def _end_removed(d, ri, li):
    del d["plan"]["end_epochs"]


BAY_CASES = [  # (tampering, exit code, what the message says: one of)
    (_fold_wait_into_swap, INVALID, ("bay(s) (return.capacity)",)),
    (_wait_after_swap, INVALID, ("bay(s) (return.capacity)",)),
    # a wait shorter than a swap is too short to be one; one as long swaps while the bay is taken
    (_wait_as_swap, INVALID, ("the mission's swap time is", "bay(s) (return.capacity)")),
    (_swap_twice, INVALID, ("swap_legs",)),
    (_no_swaps, INVALID, ("battery_J",)),
    (_longer_wait, INVALID, ("plan.end_epochs is",)),
    (_end_removed, INVALID, ("plan.end_epochs: missing",)),
]


@pytest.mark.parametrize("tamper, code, needle", BAY_CASES, ids=[c[0].__name__.strip("_") for c in BAY_CASES])
def test_tampered_bay_waits_and_swaps_are_refused(run, tmp_path, tamper, code, needle):
    mission, _, doc, (ri, li) = run
    d = copy.deepcopy(doc)
    tamper(d, ri, li)
    got, stderr = T.validate(mission, d, tmp_path)
    assert got == code and any(n in stderr for n in needle) and "Traceback" not in stderr, stderr


@pytest.mark.parametrize("capacity", ["2", None])
def test_the_plan_is_refused_for_the_mission_with_other_bays(run, tmp_path, capacity):
    mission, _, doc, _ = run
    other = tmp_path / "other.yaml"
    text = MISSION.replace("capacity: 1", f"capacity: {capacity}") if capacity else \
        MISSION.replace(", capacity: 1", "")
    other.write_text(text)
    got, stderr = T.validate(other, doc, tmp_path)
    assert got == INVALID and "mission.fingerprint" in stderr, stderr


# --- what the outputs show of it -------------------------------------------------------------------
def test_report_and_exports_follow_swaps_and_edge_sensing(run, tmp_path):
    """The energy a robot has spent counts every battery it emptied (it fell back to zero after each
    swap); the waypoint table names the swaps; an arrival that senses edge cells is an exploration."""
    import csv

    from sarplan.report.samples import robot_samples, spent_J
    from sarplan.report import plan_from_document
    from sarplan.report.document import read_plan_document

    mission, out, _, _ = run
    res = _run("report", out, "--mission", mission, "--quiet")
    assert res.returncode == 0, res.stderr
    plan = plan_from_document(read_plan_document((out / "plan.json").read_text(), "plan.json"))
    sensing = 0
    for route in plan.routes:
        spent = spent_J(route)
        assert spent[-1] == pytest.approx(route.energy_J, abs=1e-6)
        assert (spent[1:] >= spent[:-1] - 1e-9).all()  # no regeneration on flat ground: never falls
        table = list(csv.DictReader((out / "robots" / f"{route.robot_id}.waypoints.csv").open()))
        actions = [row["action"] for row in table[1:1 + len(route.legs)]]  # row 0 is the start
        assert [a == "swap" for a in actions] == [g.swap for g in route.legs] and "swap" in actions
        for g, a in zip(route.legs, actions):
            if g.sensed:
                sensing += 1
                assert a == "explore", (g, a)
    assert sensing > 0
    # the samples every plot and export reads (robot curves, the KML's "kJ spent") end at the plan's energy
    from sarplan.grid import build_grid
    from sarplan.mission import load_mission

    grid, _ = build_grid(load_mission(mission))
    for route in plan.routes:
        rs = robot_samples(route, grid, 10.0, plan.end)
        assert rs.energy_J[-1] == pytest.approx(route.energy_J, abs=1e-6)


def test_simulate_counts_the_energy_of_every_battery(run, tmp_path):
    """Flown as planned (``--nominal``), each robot's energy is near the plan's, swaps and all (it was
    the last battery's drop alone)."""
    mission, out, doc, _ = run
    res = _run("simulate", mission, "--plan", out / "plan.json", "--nominal", "--json", "--quiet")
    assert res.returncode == 0, res.stderr
    robots = json.loads(res.stdout)["runs"][0]["robots"]
    assert len(robots) == 2
    for r in robots:
        assert r["energy_J"] == pytest.approx(r["planned_energy_J"], rel=0.1), r


# --- the most-coverage best effort that meets ERR -------------------------------------------------
def _no_plan(problem, options, progress=None):
    """A solver whose searches all end on their limit without a plan (as the large-area planner did on
    a quarter of Barcelona's buildings searched from their edge)."""
    from sarplan.solvers import SolveOutcome
    from sarplan.types import Status

    return SolveOutcome(Status.TIME_LIMIT, None, None, 0.0, "no plan found in the time limit", "test")


@pytest.mark.parametrize("changes", [{}, {"return": {"to": "base", "swap_s": 30}}])
def test_most_coverage_walks_that_meet_err_answer_and_the_file_validates(tmp_path, changes):
    """When no search finds a plan but the greedy most-coverage walks explore ERR's cells by TRT, those
    walks answer (cut at ERR): the file said 'undecided' beside a best effort exploring more than ERR,
    claiming required_cells above ERR, and ``sarplan validate`` refused the file sarplan had written."""
    import yaml

    from conftest import mission_dict
    from sarplan.fleet import plan_mission
    from sarplan.mission import load_mission
    from sarplan.report import write_outputs

    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(mission_dict(tfs=3, **changes)))
    result = plan_mission(load_mission(path), solver=_no_plan)
    assert result.answer is not None and result.verdict == "feasible" and result.max_coverage is None
    plan = result.answer.outcome.plan
    assert plan.meets_err and plan.done_by(result.mission.trt_epochs)
    assert int(plan.coverage[-1]) == result.answer.problem.required_cells  # cut at ERR, not at the most it covers
    write_outputs(result, tmp_path / "out")
    code, stderr = T.validate(path, json.loads((tmp_path / "out" / "plan.json").read_text()), tmp_path)
    assert code == T.VALID, stderr


# --- the map of a return plan ------------------------------------------------------------------------
def _map_of(mission_file, out):
    import matplotlib

    matplotlib.use("Agg")
    from sarplan.grid import build_grid
    from sarplan.io import read_text_file
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem, fleet_costs
    from sarplan.report.document import read_plan_document
    from sarplan.report.plots import map_figure
    from sarplan.report.samples import document_view

    mission = load_mission(mission_file)
    grid, _ = build_grid(mission)
    full = build_problem(mission, mission.spec.tfs, grid, fleet_costs(mission, grid))
    doc = read_plan_document(read_text_file(out / "plan.json", "plan file"), "plan.json")
    return map_figure(document_view(doc, mission, grid, full.basis_cells, full.costs))


def _legend(fig) -> tuple[list[str], bool]:
    """The map legend's labels, and whether the legend lies wholly below the map (hiding none of it)."""
    fig.canvas.draw()
    ax = fig.axes[0]
    box, area = ax.get_legend().get_window_extent(), ax.get_window_extent()
    return [t.get_text() for t in ax.get_legend().get_texts()], box.y1 <= area.y0


def test_the_map_names_the_depot_and_its_swaps_and_hides_nothing(run, tmp_path):
    mission, out, doc, _ = run
    swaps = sum(len(r.get("swap_legs", [])) for r in doc["plan"]["robots"])
    labels, below = _legend(_map_of(mission, out))
    assert f"the base station is the depot: {swaps} battery swap(s) in all" in labels and below, labels
    # depots of their own are drawn where they are
    two = tmp_path / "two.yaml"
    two.write_text(MISSION.replace("return: {to: base, swap_s: 30, capacity: 1}",
                                   "return: {to: [{cell: [0, 0], capacity: 1}, {cell: [4, 4]}], swap_s: 30}"))
    assert _run("plan", two, "--out", tmp_path / "out", "--quiet").returncode == 0
    fig = _map_of(two, tmp_path / "out")
    labels, below = _legend(fig)
    depot = next(line for line in fig.axes[0].get_lines() if line.get_label().startswith("depot"))
    assert sorted(zip(depot.get_xdata(), depot.get_ydata())) == [(5.0, 5.0), (45.0, 45.0)] and below


def test_commands_refuse_a_tampered_plan_naming_the_file_on_every_line(run, tmp_path):
    """``simulate``, ``report`` and ``physics`` on a plan whose edge sensing was moved to another leg:
    exit 2, every line naming the plan file (simulate named it on the first line only)."""
    import shutil

    mission, out, doc, _ = run
    folder = tmp_path / "run"
    shutil.copytree(out, folder)
    d = copy.deepcopy(doc)
    ri = _robot_with(d, "sensed_legs")
    li, cells = d["plan"]["robots"][ri]["sensed_legs"][0]
    d["plan"]["robots"][ri]["sensed_legs"] = [[li + 1, cells]]
    (folder / "plan.json").write_text(json.dumps(d))
    plan = folder / "plan.json"
    for args in (("simulate", mission, "--plan", plan, "--quiet"), ("report", folder, "--mission", mission, "--quiet"),
                 ("physics", mission, "--plan", plan)):
        res = _run(*args)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert res.returncode == BAD_INPUT and len(lines) >= 2 and "Traceback" not in res.stderr, (args[0], res.stderr)
        assert all(line.startswith(f"error: {plan}: ") for line in lines), (args[0], res.stderr)
        assert f"plan.robots.{ri}.sensed_legs" in res.stderr


def test_a_late_best_effort_prints_no_departure_before_the_turn(tmp_path):
    """ERR only after the TRT: the points of no return past which no robot is back by the TRT say so, instead
    of a 'leave by' step before the robot even gets there."""
    import re

    path = tmp_path / "late.yaml"
    path.write_text(MISSION.replace("trt_s: 1000", "trt_s: 200"))
    res = _run("plan", path, "--quiet")
    text = " ".join(res.stdout.split())
    assert res.returncode == 3, res.stderr
    pairs = re.findall(r"(\d+) epochs in cell \[\d+, \d+\] \(leave by (\d+) epochs\)", text)
    assert pairs and all(int(late) >= int(t) for t, late in pairs), text
    assert "(too late to be back by TRT with the reserve)" in text



def test_the_report_page_slides_to_the_last_return_and_outlines_the_edge_zone(run, browser):
    """The page's slider ended at the mission end, with the robots still out; it now runs to the last
    robot's return (``end_epochs``), the coverage staying the mission's, and the area explored from its
    edge is outlined."""
    from test_report_html import _errors, _slide

    _, out, doc, _ = run
    plan = doc["plan"]
    browser.get((out / "report.html").as_uri())
    assert _errors(browser) == []
    find = lambda i: browser.find_element("id", i)  # noqa: E731
    slider, label = find("time"), find("coverage-label")
    _slide(browser, slider, int(slider.get_attribute("max")))
    assert find("time-label").text == f"t = {plan['end_epochs'] * doc['summary']['step_s']:.1f} s"
    assert int(label.get_attribute("data-step")) == plan["mission_epochs"]
    assert int(label.get_attribute("data-cells")) == plan["coverage"][-1]
    dots = browser.execute_script("return Array.from(document.querySelectorAll('#map circle'))"
                                  ".map(c => [Number(c.getAttribute('cx')), Number(c.getAttribute('cy'))])")
    assert dots and all(abs(x - 5) < 1e-6 and abs(y - 5) < 1e-6 for x, y in dots)  # every robot home at the base
    assert browser.execute_script("return document.querySelectorAll('#map rect.zone-1').length") == 1
    assert "explored from its edge" in browser.find_element("css selector", "p.legend").text


def test_a_large_fleets_map_legend_stays_inside_the_picture(tmp_path):
    """Twelve robots, three kinds of zone, two depots: the legend below the map takes more columns rather
    than running off the bottom of the 800 x 800 picture."""
    path = tmp_path / "many.yaml"
    path.write_text(MISSION.replace("tfs: 2", "tfs: 12").replace("err_percent: 84", "err_percent: 90")
                    .replace("trt_s: 1000", "trt_s: 120").replace("area: {width_m: 50, height_m: 50",
                                                                  "area: {width_m: 100, height_m: 100")
                    .replace("return: {to: base, swap_s: 30, capacity: 1}",
                             "return: {to: [{cell: [0, 0]}, {cell: [9, 9]}], swap_s: 30}")
                    .replace("zones:\n  areas:\n", "zones:\n  areas:\n"
                             "    - {name: s, reason: steps, passable_to: [quadruped], xy_m: [[0, 80], [20, 80], "
                             "[20, 100], [0, 100]]}\n"
                             "    - {name: g, reason: gas, xy_m: [[80, 0], [100, 0], [100, 20], [80, 20]]}\n"))
    res = _run("plan", path, "--out", tmp_path / "out", "--quiet")
    assert res.returncode in (0, 3), res.stderr
    fig = _map_of(path, tmp_path / "out")
    labels, below = _legend(fig)
    box, whole = fig.axes[0].get_legend().get_window_extent(), fig.bbox
    assert len(labels) >= 17 and below
    assert box.y0 >= whole.y0 and box.x0 >= whole.x0 and box.x1 <= whole.x1, (box, whole)
