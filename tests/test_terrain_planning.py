"""Terrain in the plan: speed caps, transmission energy, examples where terrain changes the answer."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import EXAMPLES, sarplan_in_process
from sarplan.costs import transmit_factor
from sarplan.fleet import plan_mission
from sarplan.grid import flat_grid
from sarplan.mission import load_mission, parse_mission
from sarplan.profiles import G, load_profile
from sarplan.validate import validate_plan


def test_wheeled_speed_is_capped_by_motor_power_uphill():
    w = load_profile("wheeled")
    theta = np.radians([0.0, 17.0, -10.0])
    v = w.speed_on_grade(theta, 0.4)
    force17 = 7.51 * G * (0.1 * np.cos(theta[1]) + np.sin(theta[1]))
    assert v[0] == 0.4 and v[2] == 0.4
    assert v[1] == pytest.approx(8.0 / force17)
    assert float(w.motion_power_W(theta[1], v[1])) == pytest.approx(8.0)


def test_quadruped_speed_cap_inverts_the_speed_table():
    q = load_profile("quadruped").model_copy(update={"motor_power_W": 100.0})
    a, b = q.slope_fit()
    v = float(q.speed_on_grade(np.radians(11.0), 1.0))
    assert v < 1.0
    assert float(q.motion_power_W(np.radians(11.0), v)) == pytest.approx(100.0, rel=1e-6)


def test_transmission_grows_beyond_the_reference_distance():
    g = flat_grid(1000, 10, 10)  # one row of 100 cells
    f = transmit_factor(g, (5.0, 5.0), reference_m=100.0, exponent=2.0, radiated_share=0.5, max_factor=3.0)
    d = np.abs(g.centres_xy()[:, 0] - 5.0)
    assert np.all(f[d <= 100] == 1.0)
    i = int(np.argmin(np.abs(d - 200)))
    assert f[i] == pytest.approx(0.5 + 0.5 * (d[i] / 100) ** 2)
    assert f.max() == 3.0 and np.all(np.diff(f) >= 0)


@pytest.fixture(scope="module")
def terrain_results():
    out = {}
    for site in ("flat", "montserrat"):
        path = EXAMPLES / f"paper-terrain-{site}-wheeled.yaml"
        doc = yaml.safe_load(path.read_text())
        # Montserrat's side slopes exceed the bundled 30 deg tilt limit (not reachable, see
        # docs/terrain-experiment.md): plan it for a robot that stands on 35 deg
        doc["fleet"][0]["overrides"] = {"max_tilt_deg": 35.0}
        r = plan_mission(parse_mission(doc, str(path), EXAMPLES))
        assert r.feasible
        assert validate_plan(r.answer.problem, r.answer.outcome.plan).ok
        out[site] = r
    return out


def test_steep_real_terrain_needs_more_robots_than_flat(terrain_results):
    flat, steep = terrain_results["flat"], terrain_results["montserrat"]
    assert flat.answer.fleet_size == 3
    assert steep.answer.fleet_size > flat.answer.fleet_size
    costs = next(iter(steep.answer.problem.costs.values()))
    moving = costs.src != costs.dst
    assert (costs.epochs[moving] > 1).any()  # slopes make moves span several epochs
    flat_costs = next(iter(flat.answer.problem.costs.values()))
    assert costs.energy_J[moving].mean() > flat_costs.energy_J[flat_costs.src != flat_costs.dst].mean()


def test_montserrat_side_slopes_cut_off_cells_for_the_bundled_wheeled_robot():
    r = plan_mission(load_mission(EXAMPLES / "paper-terrain-montserrat-wheeled.yaml"))
    assert not r.feasible and "only 25 of 36 explorable cells can be reached" in r.reason


def test_placed_area_writes_geojson_and_geotiffs(tmp_path, no_plots):
    mission = EXAMPLES / "paper-terrain-tibidabo-wheeled.yaml"
    r = sarplan_in_process("plan", mission, "--out", tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    paths = json.loads((tmp_path / "paths.geojson").read_text())
    assert len(paths["features"]) == json.loads(r.stdout)["fleet_size"]
    for feat in paths["features"]:
        lon, lat = np.array(feat["geometry"]["coordinates"]).T
        assert np.all(np.abs(lat - 41.4245) < 0.001) and np.all(np.abs(lon - 2.1135) < 0.001)
        assert len(feat["properties"]["battery_J"]) == len(feat["geometry"]["coordinates"])
    cells = json.loads((tmp_path / "cells.geojson").read_text())
    assert len(cells["features"]) == 36
    assert (tmp_path / "elevation.tif").exists() and (tmp_path / "slope.tif").exists()
    v = sarplan_in_process("validate", mission, tmp_path / "plan.json")
    assert v.returncode == 0, v.stderr


def test_terrain_command_and_bad_dem(tmp_path):
    mission = EXAMPLES / "paper-terrain-montserrat-wheeled.yaml"
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "terrain", str(mission), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["rows"] == 6 and 25 < s["elevation_m"]["fine_relief"] < 35
    bad = tmp_path / "m.yaml"
    bad.write_text(mission.read_text().replace("../data/montserrat_icgc_dem_5m.tif", "nowhere.tif"))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{tmp_path / 'nowhere.tif'}: field 'terrain.dem': file not found" in r.stderr, r.stderr


@pytest.mark.parametrize(
    "area, message",
    [
        ("  width_m: 50\n  height_m: 50\n  centre: {lat: 41.0, lon: 2.1135}\n",  # far south of the clip
         r"data/barcelona_dem_1arcsec\.tif: field 'terrain\.dem': the DEM does not cover the area at all"),
        ("  polygon: [[2.113, 41.424], [2.114, 41.425], [2.114, 41.424], [2.113, 41.425]]\n",
         r"m\.yaml: field 'area\.polygon': the polygon is not valid \(Self-intersection"),
    ],
)
def test_bad_terrain_input_exits_2(tmp_path, area, message):
    text = (EXAMPLES / "paper-terrain-tibidabo-wheeled.yaml").read_text()
    start = text.index("area:\n") + len("area:\n")
    end = text.index("terrain:")
    text = text[:start] + area + text[end:]
    text = text.replace("../data/", str(EXAMPLES.parent / "data") + "/")
    f = tmp_path / "m.yaml"
    f.write_text(text)
    r = sarplan_in_process("plan", f)  # test_terrain_command_and_bad_dem runs the command itself
    assert r.returncode == 2, r.stdout + r.stderr
    assert re.search(message, r.stderr) and "Traceback" not in r.stderr, r.stderr  # file, field and reason
