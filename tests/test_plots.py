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
    fig = energy_figure({"m": runs}, {"m": basis}, "t")
    medians = sorted(line.get_ydata()[0] for line in fig.axes[0].lines if line.get_gid() == "median")
    expected = []
    for share in range(10, 101, 10):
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
