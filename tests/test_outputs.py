"""The output files of a run are one set: written together, stale ones removed, a failure
mid-way leaves the earlier set intact, normal file modes, GeoTIFFs included."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import EXAMPLES, mission_dict
from sarplan.fleet import plan_mission
from sarplan.mission import load_mission, parse_mission
from sarplan.export import robot_files
from sarplan.report import OUTPUT_FILES, REPORT_FILES, write_outputs

PLACED = EXAMPLES / "paper-terrain-tibidabo-wheeled.yaml"  # a placed area: GeoJSON and GeoTIFFs too


@pytest.fixture(scope="module")
def placed_result():
    return plan_mission(load_mission(PLACED))


@pytest.fixture(scope="module")
def abstract_result():
    return plan_mission(load_mission(EXAMPLES / "paper-50m-wheeled.yaml"))


@pytest.fixture(scope="module")
def no_plan_result():
    """A run that finds no plan at all (the start cell is walled in by a tiny battery)."""
    d = mission_dict(tfs=1, fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 50}}])
    result = plan_mission(parse_mission(d))
    chosen = result.answer or result.best_effort
    assert chosen is None or chosen.outcome.plan is None  # the fixture really has no plan
    return result


def _files(folder: Path) -> list[Path]:
    """Every file under ``folder`` (the per-robot exports live in robots/)."""
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns) for p in _files(folder)}


def _sarplan_files(folder: Path) -> set[str]:
    names = {str(p.relative_to(folder)) for p in _files(folder)}
    return {n for n in names if n in OUTPUT_FILES or n.startswith("robots/")}


def _robot_files(result) -> set[str]:
    return set(robot_files(r.robot_id for r in result.chosen.outcome.plan.routes))


def test_placed_run_writes_the_whole_set_listed_in_plan_json(placed_result, tmp_path):
    written = write_outputs(placed_result, tmp_path)
    names = {str(p.relative_to(tmp_path)) for p in written}
    assert names == set(OUTPUT_FILES) | _robot_files(placed_result)
    assert _sarplan_files(tmp_path) == names and len(_files(tmp_path)) == len(names)  # no staging left
    assert {p.name for p in tmp_path.iterdir()} == set(OUTPUT_FILES) | {"robots"}
    assert set(json.loads((tmp_path / "plan.json").read_text())["files"]) == names


def test_stale_files_of_an_earlier_run_are_removed(placed_result, abstract_result, no_plan_result, tmp_path):
    (tmp_path / "notes.txt").write_text("the user's own file")
    write_outputs(placed_result, tmp_path)
    write_outputs(abstract_result, tmp_path)  # an unplaced mission: no GeoJSON, no GeoTIFFs
    assert _sarplan_files(tmp_path) == {"plan.json", "paths.csv", "coverage.csv", *REPORT_FILES} | \
        _robot_files(abstract_result)  # the placed run's robot files (other robots) are gone too
    write_outputs(no_plan_result, tmp_path)  # no plan: no paths.csv, coverage.csv, plots
    assert _sarplan_files(tmp_path) == {"plan.json"}
    assert json.loads((tmp_path / "plan.json").read_text())["files"] == ["plan.json"]
    assert (tmp_path / "notes.txt").read_text() == "the user's own file"  # not ours: left alone


def _broken_figure(view, folder):
    (Path(folder) / "map.png").write_bytes(b"half a png")
    raise RuntimeError("the figure failed")


def test_failure_mid_way_leaves_the_earlier_set_intact(placed_result, abstract_result, tmp_path):
    write_outputs(placed_result, tmp_path)
    before = _snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="the figure failed"):
        write_outputs(abstract_result, tmp_path, draw=_broken_figure)  # after plan.json, CSVs, GeoTIFFs
    assert _snapshot(tmp_path) == before  # same files, bytes and mtimes; no staging folder left


def test_failure_into_a_new_folder_leaves_nothing(abstract_result, tmp_path):
    out = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError):
        write_outputs(abstract_result, out, draw=_broken_figure)
    assert not out.exists()


def test_files_get_the_mode_of_the_umask(placed_result, tmp_path):
    old = os.umask(0o022)
    try:
        write_outputs(placed_result, tmp_path)
    finally:
        os.umask(old)
    modes = {str(p.relative_to(tmp_path)): stat.S_IMODE(p.stat().st_mode) for p in _files(tmp_path)}
    assert modes == {name: 0o644 for name in set(OUTPUT_FILES) | _robot_files(placed_result)}, modes


def test_geotiffs_are_part_of_the_set_and_readable(placed_result, tmp_path):
    import rasterio

    write_outputs(placed_result, tmp_path)
    for name in ("elevation.tif", "slope.tif"):
        with rasterio.open(tmp_path / name) as src:
            assert (src.width, src.height) == (placed_result.grid.cols, placed_result.grid.rows)
            assert src.crs is not None


@pytest.mark.parametrize("path", ["", "   "])
def test_empty_output_path_is_refused(abstract_result, path, tmp_path, monkeypatch):
    from sarplan.errors import InputError

    monkeypatch.chdir(tmp_path)  # were it accepted, it would write here
    with pytest.raises(InputError, match="--out"):
        write_outputs(abstract_result, path)
    assert not list(tmp_path.iterdir())


def test_plan_run_that_finds_no_plan_exits_3_and_leaves_only_its_plan_json(tmp_path):
    out = tmp_path / "out"
    ok = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(EXAMPLES / "paper-50m-wheeled.yaml"),
                         "--out", str(out)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    import yaml

    m = tmp_path / "none.yaml"
    m.write_text(yaml.safe_dump(mission_dict(
        tfs=1, fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 50}}])))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(m), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 3, r.stderr  # goal not met
    assert _sarplan_files(out) == {"plan.json"}  # the earlier paths.csv, coverage.csv, plots are gone
