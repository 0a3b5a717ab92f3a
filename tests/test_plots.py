"""The plots: expected pixel size, not blank, the robots' colours on the map, SVGs that parse."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from report_runs import shared_run
from sarplan.report.plots import colours

SIZES = {"coverage.png": (450, 800), "map.png": (800, 800), "robot_curves.png": (880, 800)}  # (h, w) pixels


@pytest.mark.parametrize("which", ["placed", "abstract"])
@pytest.mark.parametrize("name", sorted(SIZES))
def test_png_has_its_size_and_is_not_blank(which, name):
    img = mpimg.imread(shared_run(which)[1] / name)[..., :3]
    assert img.shape[:2] == SIZES[name]
    assert img.std() > 0.05  # not one flat colour
    distinct = np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(distinct) > 50


@pytest.mark.parametrize("which", ["placed", "abstract"])
def test_every_robot_is_drawn_on_the_map(which):
    _, out, doc = shared_run(which)
    img = (mpimg.imread(out / "map.png")[..., :3] * 255).astype(int)
    robots = doc["plan"]["robots"]
    for rgb in (colours(len(robots))[:, :3] * 255).astype(int):
        near = np.abs(img - rgb).max(axis=2) <= 12
        assert near.sum() > 200, f"robot colour {rgb} hardly on the map"


@pytest.mark.parametrize("name", ["coverage.svg", "map.svg", "robot_curves.svg"])
def test_svg_parses_and_has_drawing(name):
    root = ET.parse(shared_run("placed")[1] / name).getroot()
    assert root.tag.endswith("svg")
    assert sum(1 for e in root.iter() if e.tag.endswith("path")) > 20


# --- plots of simulated runs (sarplan simulate --out) ------------------------------------
SIM_SIZES = {"sim_energy.png": (450, 800), "sim_coverage.png": (450, 800)}
_SIM: dict[str, object] = {}


def _simulated():
    """(folder, summary.json, plan.json) of three seeded runs of the abstract run's plan."""
    import json
    import tempfile

    from report_runs import sarplan

    if not _SIM:
        mission, out, doc = shared_run("abstract")
        folder = Path(tempfile.mkdtemp(prefix="sarplan-sim-")) / "sim"
        r = sarplan("simulate", mission, "--plan", out / "plan.json", "--runs", 3, "--out", folder)
        assert r.returncode == 0, r.stdout + r.stderr
        _SIM.update(folder=folder, summary=json.loads((folder / "summary.json").read_text()), doc=doc)
    return _SIM["folder"], _SIM["summary"], _SIM["doc"]


@pytest.mark.parametrize("name", sorted(SIM_SIZES))
def test_simulate_writes_its_plots_with_their_size_and_not_blank(name):
    folder, _, _ = _simulated()
    img = mpimg.imread(folder / name)[..., :3]
    assert img.shape[:2] == SIM_SIZES[name]
    assert img.std() > 0.05
    assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
    root = ET.parse(folder / name.replace(".png", ".svg")).getroot()
    assert sum(1 for e in root.iter() if e.tag.endswith("path")) > 20


def _energy_from_csv(path: Path, when: float) -> float:
    """Motion energy (J) of the fleet up to ``when``, read from run_N.csv on its own: per robot,
    each row's power over the time to that robot's next row."""
    import csv

    rows: dict[str, list[tuple[float, float]]] = {}
    for r in csv.DictReader(path.open()):
        rows.setdefault(r["robot"], []).append((float(r["time_s"]), float(r["P_motion_W"])))
    total = 0.0
    for seq in rows.values():
        for (t, p), (t_next, _) in zip(seq, seq[1:] + [(2 * seq[-1][0] - seq[-2][0], 0.0)]):
            if t_next <= when + 1e-9:
                total += p * (t_next - t)
    return total


def test_energy_boxes_draw_the_traces_energy_at_each_share():
    import math

    from sarplan.report.simplots import basis_cells, energy_figure, load_run

    folder, summary, doc = _simulated()
    basis = basis_cells(doc["summary"])
    runs = [load_run(folder, s) for s in summary["runs"]]
    err = doc["summary"]["err_fraction"]
    fig = energy_figure({"m": runs}, {"m": basis}, "t", err)
    medians = sorted(line.get_ydata()[0] for line in fig.axes[0].lines if line.get_gid() == "median")
    assert "(ERR)" in " ".join(t.get_text() for t in fig.axes[0].get_xticklabels())
    expected = []
    for share in sorted(set(range(10, 101, 10)) | {math.floor(100 * err + 1e-9)}):
        need = math.ceil(share / 100 * basis - 1e-9)
        at = [sorted(s["coverage_times_s"])[need - 1] for s in summary["runs"] if len(s["coverage_times_s"]) >= need]
        if at:
            expected.append(np.median([_energy_from_csv(folder / f"run_{s['run']}.csv", t) / 1000
                                       for s, t in zip(summary["runs"], at)]))
    assert len(medians) == len(expected) >= 5
    assert np.allclose(medians, sorted(expected), rtol=1e-4, atol=1e-6)
    assert expected[-1] > expected[0] > 0  # energy grows with the share


def test_planned_against_executed_draws_the_plan_and_every_run():
    from sarplan.report.simplots import basis_cells, coverage_figure, load_run

    folder, summary, doc = _simulated()
    basis = basis_cells(doc["summary"])
    runs = [load_run(folder, s) for s in summary["runs"]]
    fig = coverage_figure(runs, summary["runs"], basis, doc["summary"]["err_fraction"], "t")
    lines = {tuple(np.round(line.get_ydata(), 9)): line for line in fig.axes[0].lines}
    planned = 100 * np.asarray(summary["runs"][0]["coverage_planned"]) / basis
    assert tuple(np.round(planned, 9)) in lines
    plan_cov = doc["plan"]["coverage"]
    assert planned[-1] == pytest.approx(100 * plan_cov[-1] / basis)  # the plan's own end coverage
    steps = [line for line in fig.axes[0].lines if line.get_label() != "planned" and len(line.get_xdata()) > 2]
    for s in summary["runs"]:
        t = [0.0] + sorted(s["coverage_times_s"])
        assert any(np.allclose(line.get_xdata(), t) for line in steps), f"run {s['run']} not drawn"


# --- one map plot, one coverage plot (no plan.png) ---------------------------------------
def _view(which: str):
    """The run view of a shared run, read back from its plan.json (as ``sarplan report`` does)."""
    from sarplan.grid import build_grid
    from sarplan.io import read_text_file
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem, fleet_costs
    from sarplan.report.document import read_plan_document
    from sarplan.report.samples import document_view

    mission_file, out, _ = shared_run(which)
    mission = load_mission(mission_file)
    grid, _ = build_grid(mission)
    full = build_problem(mission, mission.spec.tfs, grid, fleet_costs(mission, grid))
    doc = read_plan_document(read_text_file(out / "plan.json", "plan file"), "plan.json")
    return document_view(doc, mission, grid, full.basis_cells, full.costs)


def test_a_run_writes_no_plan_png_and_removes_an_old_one(tmp_path):
    from report_runs import sarplan

    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.png").write_bytes(b"\x89PNG an earlier version's picture")
    r = sarplan("plan", shared_run("abstract")[0], "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert not (out / "plan.png").exists()
    assert {"map.png", "coverage.png"} <= {p.name for p in out.iterdir()}
    assert "plan.png" not in shared_run("placed")[2]["files"]


@pytest.mark.parametrize("which", ["placed", "abstract"])
def test_map_tints_each_cell_by_the_time_it_is_explored(which):
    from sarplan.report.plots import EXPLORED_CMAP, map_figure

    view = _view(which)
    _, _, doc = shared_run(which)
    fig = map_figure(view)
    tinted = [im for im in fig.axes[0].get_images() if im.get_cmap().name == EXPLORED_CMAP]
    assert len(tinted) == 1
    drawn = np.ma.filled(tinted[0].get_array().astype(float), np.nan).reshape(-1)
    explored = np.asarray(doc["plan"]["explored_epoch"])
    expected = np.where(explored >= 0, explored * doc["summary"]["step_s"], np.nan)
    assert np.allclose(drawn, expected, equal_nan=True)
    assert any(ax.get_ylabel().startswith("time the cell is explored") for ax in fig.axes[1:])  # its colour bar


def test_map_marks_the_cells_no_robot_can_reach():
    from sarplan.report.plots import map_figure

    view = _view("placed")
    g = shared_run("placed")[2]["summary"]["grid"]
    assert g["explorable_cells"] > g["reachable_cells"]  # the run has cells cut off by buildings
    fig = map_figure(view)
    masks = [im for im in fig.axes[0].get_images() if im.get_cmap().name == "unreachable" and
             np.isfinite(np.ma.filled(im.get_array().astype(float), np.nan)).sum()
             == g["explorable_cells"] - g["reachable_cells"]]
    assert masks, "the unreachable cells are not drawn"
    assert "cannot be reached" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def test_best_effort_without_a_bound_says_so_in_words(monkeypatch):
    # the most cells 2 robots explore with 400 J batteries: a plan, but no bound;
    # the plots' titles must say so and never print Python's None
    from conftest import mission_dict
    from sarplan.fleet import plan_mission
    from sarplan.mission import parse_mission
    from sarplan.report.plots import coverage_figure, map_figure
    from sarplan.report.samples import run_view
    from sarplan.solvers import SolverOptions

    fleet = [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 400}}]
    r = plan_mission(parse_mission(mission_dict(tfs=2, fleet=fleet)), SolverOptions(time_limit_s=10, work_limit=5))
    assert r.chosen is r.max_coverage and r.chosen.outcome.lower_bound_epochs is None
    view = run_view(r)
    cov = coverage_figure(view)
    titles = [cov.axes[0].get_title(), map_figure(view).axes[0].get_title()]
    k = r.chosen.fleet_size
    shown = [t.get_text() for t in cov.axes[0].get_legend().get_texts() if "(shown plan)" in t.get_text()]
    assert shown == [f"{k} robots, most explored by TRT (shown plan)"]
    assert f"{k} robots (" not in _footnote(cov).partition("no plan with")[2]  # drawn, so not "no plan"
    assert not any("None" in t for t in titles), titles
    assert "best effort" in titles[1]
    bound = r.coverage_bound_cells
    assert (f"no plan explores more than {bound} cells by TRT" if bound is not None else "no proven bound") in titles[0]


# --- coverage plots: every fleet size tried, or said plainly --------------------------------
def _footnote(fig) -> str:
    return " ".join(t.get_text() for t in fig.texts)


def test_rerendered_coverage_marks_a_fleet_size_whose_curve_plan_json_lacks():
    import dataclasses

    from sarplan.report.plots import coverage_figure

    view = _view("abstract")
    s = view.summary
    shown = next(e for e in s["per_fleet_size"] if e["mission_time_s"] is not None)
    other = {**shown, "fleet_size": shown["fleet_size"] + 1, "mission_time_s": shown["mission_time_s"] - 10,
             "explored_fraction": 0.8}  # a larger fleet tried whose plan plan.json does not hold
    view = dataclasses.replace(view, summary={**s, "per_fleet_size": s["per_fleet_size"] + [other]})
    fig = coverage_figure(view)
    marks = [ln for ln in fig.axes[0].lines if ln.get_label().startswith(f"{other['fleet_size']} robots")]
    assert len(marks) == 1 and marks[0].get_label().endswith("end only")
    assert (marks[0].get_xdata()[0], marks[0].get_ydata()[0]) == pytest.approx((other["mission_time_s"], 80.0))
    note = _footnote(fig)
    assert "the plans plan.json holds" in note and f"{other['fleet_size']} robots" in note and "not stored" in note


def test_coverage_footnote_names_the_fleet_sizes_without_a_plan():
    from sarplan.report.plots import coverage_figure

    view = _view("abstract")
    none = [e["fleet_size"] for e in view.summary["per_fleet_size"] if e["mission_time_s"] is None]
    assert none  # the paper's 50 m example rules out 1 and 2 robots
    note = _footnote(coverage_figure(view))
    assert "every fleet size tried that has a plan" in note
    for k in none:
        assert f"{k} robot" in note.split("no plan with", 1)[1]


@pytest.mark.parametrize("which", ["placed", "abstract"])
def test_robot_curves_legend_covers_no_line_and_the_reserve_shows_only_when_kept(which):
    from sarplan.report.plots import curves_figure

    view = _view(which)
    fig = curves_figure(view)
    fig.canvas.draw()
    speed = fig.axes[0]
    box = speed.get_legend().get_window_extent()
    for line in speed.lines:
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        vx, vy = np.repeat(x, 2)[:-1], np.repeat(y, 2)[1:]  # the drawn steps ("pre": up to the new value first)
        f = np.linspace(0, 1, 40)[:, None]  # points along every segment, not only the corners
        px = (vx[:-1] + f * np.diff(vx)).ravel()
        py = (vy[:-1] + f * np.diff(vy)).ravel()
        xy = speed.transData.transform(np.column_stack((px, py)))
        inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
        assert not inside.any(), f"the legend hides part of {line.get_label()}"
    kept = any(i.reserve_J > 0 for i in view.robots.values())
    battery = fig.axes[3].get_legend()
    assert (battery is not None and "reserve" in [t.get_text() for t in battery.get_texts()]) == kept
