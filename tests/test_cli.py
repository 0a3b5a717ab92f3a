"""The command line: plan, validate, profiles; JSON output; files; exit codes."""

import csv
import json
import re
import subprocess
import sys

import pytest

from conftest import EXAMPLES, sarplan_in_process

EX = str(EXAMPLES / "paper-50m-wheeled.yaml")


def run(*args, input=None):
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *args], capture_output=True, text=True, input=input)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    r = run("plan", EX, "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), out


def test_plan_json_has_the_answer_and_nothing_else_on_stdout(planned):
    s, _ = planned
    assert s["fleet_size"] == 3 and s["feasible"] is True
    assert s["mission_epochs"] <= 9 and s["mission_time_s"] == s["mission_epochs"] * 10
    assert s["explored_fraction"] >= 0.75
    for e in s["per_fleet_size"]:
        assert {"fleet_size", "status", "mission_epochs", "lower_bound_epochs", "gap", "solve_time_s", "energy_J"} <= set(e)
    assert [e["status"] for e in s["per_fleet_size"]] == ["skipped", "skipped", "optimal"]


def test_output_files(planned):
    s, out = planned
    doc = json.loads((out / "plan.json").read_text())
    assert doc["schema_version"] == "sarplan.plan/3" and len(doc["plan"]["robots"]) == 3
    rows = list(csv.DictReader((out / "paths.csv").open()))
    assert set(rows[0]) == {"robot", "epoch", "time_s", "x_m", "y_m", "cell", "battery_J", "explored_fraction"}
    assert {r["robot"] for r in rows} == {"wheeled-1", "wheeled-2", "wheeled-3"}
    for robot in ("wheeled-1", "wheeled-2", "wheeled-3"):  # 5 x 5 cells of 10 m, cell = row * 5 + col
        mine = [r for r in rows if r["robot"] == robot]
        assert [int(r["epoch"]) for r in mine] == list(range(s["mission_epochs"] + 1))
        assert [float(r["time_s"]) for r in mine] == [10.0 * int(r["epoch"]) for r in mine]
        for r in mine:
            row, col = divmod(int(r["cell"]), 5)
            assert (float(r["x_m"]), float(r["y_m"])) == ((col + 0.5) * 10, (row + 0.5) * 10)  # x east, y north
        battery = [float(r["battery_J"]) for r in mine]
        assert battery == sorted(battery, reverse=True) and battery[-1] > 0
        explored = [float(r["explored_fraction"]) for r in mine]
        assert explored == sorted(explored) and explored[-1] >= 0.75
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cov = list(csv.DictReader((out / "coverage.csv").open()))
    assert int(cov[-1]["explored_cells"]) >= 19 and int(cov[-1]["epoch"]) == s["mission_epochs"]


def test_validate_accepts_the_plan_and_rejects_a_tampered_one(planned, tmp_path):
    _, out = planned
    ok = run("validate", EX, str(out / "plan.json"))
    assert ok.returncode == 0, ok.stderr
    assert sarplan_in_process("validate", EX, out / "plan.json", "--require-trt").returncode == 0
    strict = tmp_path / "short-trt.yaml"
    strict.write_text((EXAMPLES / "paper-50m-wheeled.yaml").read_text().replace("trt_s: 90", "trt_s: 60"))
    late = sarplan_in_process("validate", strict, out / "plan.json", "--require-trt")
    # a plan file belongs to its mission: another TRT is another mission (exit 1, the field named);
    # a valid plan meeting ERR after the TRT (exit 3) is in test_plan_tampering.py
    assert late.returncode == 1 and "summary.trt_s" in late.stderr and "fingerprint" in late.stderr
    doc = json.loads((out / "plan.json").read_text())
    doc["plan"]["robots"][0]["legs"][0][2] = 24  # teleport to the far corner
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    r = run("validate", EX, str(bad))
    assert r.returncode == 1 and "invalid" in r.stderr


def test_table_output_and_profiles():
    r = run("plan", EX)
    assert r.returncode == 0 and "Answer" in r.stdout and "3 robot" in r.stdout
    p = run("profiles")
    assert p.returncode == 0 and "wheeled" in p.stdout and "quadruped" in p.stdout


@pytest.mark.parametrize(
    "content, message",
    [
        ("area: {width_m: 50, height_m: 50}\nerr_percent: 75\ntrt_s: 90\ntfs: 0\nfleet: [{profile: wheeled}]\n",
         r"m\.yaml: field 'tfs': .*greater than or equal to 1"),
        ("area: {width_m: 50}\n", r"m\.yaml: field 'area': give width_m and height_m"),
        ("just a string\n", r"m\.yaml: mission file must be a YAML mapping"),
    ],
)
def test_bad_mission_exits_2_without_traceback(tmp_path, content, message):
    f = tmp_path / "m.yaml"
    f.write_text(content)
    r = run("plan", str(f))
    assert r.returncode == 2
    assert re.search(message, r.stderr), r.stderr  # the file, the field and the reason
    assert "Traceback" not in r.stderr + r.stdout


def test_missing_files_and_bad_plan_exit_2(tmp_path):
    r = run("plan", str(tmp_path / "none.yaml"))
    assert r.returncode == 2 and f"{tmp_path / 'none.yaml'}: cannot read" in r.stderr and "Traceback" not in r.stderr
    junk = tmp_path / "plan.json"
    junk.write_text("{not json")
    r = run("validate", EX, str(junk))
    assert r.returncode == 2 and str(junk) in r.stderr and "not valid JSON" in r.stderr


def test_failed_run_leaves_earlier_outputs_intact(planned, tmp_path):
    """A mission that reads well and fails in the run (its DEM is missing), after --out was
    prepared: the earlier outputs stay byte for byte, nothing is added, and a folder the
    run created is not left behind."""
    _, out = planned
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    f = tmp_path / "m.yaml"
    text = (EXAMPLES / "paper-terrain-tibidabo-wheeled.yaml").read_text()
    f.write_text(text.replace("../data/barcelona_dem_1arcsec.tif", "nowhere.tif"))
    r = run("plan", str(f), "--out", str(out))
    assert r.returncode == 2 and f"{tmp_path / 'nowhere.tif'}: field 'terrain.dem': file not found" in r.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    r = run("plan", str(f), "--out", str(tmp_path / "new" / "deeper"))
    assert r.returncode == 2 and "file not found" in r.stderr
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("args", [(), ("plan",), ("plan", EX, "--bogus"), ("plan", EX, "--time-limit", "abc")])
def test_usage_errors_exit_2_without_traceback(args):
    r = run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr


def test_a_plan_naming_robots_the_mission_lacks_is_invalid(planned, tmp_path):
    _, out = planned
    doc = json.loads((out / "plan.json").read_text())
    doc["plan"]["robots"][0]["robot_id"] = "ghost-1"
    bad = tmp_path / "ghost.json"
    bad.write_text(json.dumps(doc))
    r = run("validate", EX, str(bad))
    assert r.returncode == 1 and "plan.robots.0" in r.stderr and "ghost-1" in r.stderr and "Traceback" not in r.stderr


def test_profiles_lists_the_tilt_limit_beside_the_climb_limit(tmp_path):
    # the limits a robot is planned with, along its track and sideways, are both shown
    rover = tmp_path / "rover.yaml"
    rover.write_text("name: rover\nkind: wheeled\nbattery_J: 100000\nmass_kg: 10\npayload_kg: 1.5\n"
                     "max_speed_mps: 0.8\npower_W: {reception: 4.0, transmission: 5.0, sensing: 15.0, idle: 1.0}\n"
                     "motion: {model: wheeled_physics, mu: 0.08}\nmax_climb_deg: 25\nmax_tilt_deg: 20\n")
    p = subprocess.run([sys.executable, "-m", "sarplan.cli", "profiles", str(rover)], capture_output=True,
                       text=True, env={**__import__("os").environ, "COLUMNS": "250"})
    assert p.returncode == 0, p.stderr
    assert "tilt" in p.stdout
    (row,) = [line for line in p.stdout.splitlines() if "rover" in line]
    assert re.search(r"25 / 20", row), row


def test_profiles_refuses_a_body_limit_below_the_tilt_limit_with_exit_2(tmp_path):
    rover = tmp_path / "rover.yaml"
    rover.write_text("name: rover\nkind: wheeled\nbattery_J: 100000\nmass_kg: 10\n"
                     "max_speed_mps: 0.8\npower_W: {reception: 4.0, transmission: 5.0, sensing: 15.0, idle: 1.0}\n"
                     "motion: {model: wheeled_physics, mu: 0.08}\nmax_tilt_deg: 20\nmax_attitude_deg: 10\n")
    p = subprocess.run([sys.executable, "-m", "sarplan.cli", "profiles", str(rover)], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "rover.yaml" in p.stderr and "max_attitude_deg" in p.stderr and "max_tilt_deg" in p.stderr, p.stderr

def test_best_effort_line_says_an_optimum_beyond_trt_misses_it(tmp_path):
    # TFS 2 cannot meet the paper's TRT of 90 s; the best effort (10 epochs, proven least) is
    # "optimal" only as the least mission time: the line a user reads must say it misses TRT
    m = tmp_path / "late.yaml"
    m.write_text(re.sub(r"(?m)^tfs: .*$", "tfs: 2", (EXAMPLES / "paper-50m-wheeled.yaml").read_text()))
    r = run("plan", str(m), "--quiet")
    assert r.returncode == 3, r.stderr
    (line,) = [x for x in r.stdout.splitlines() if x.startswith("Best with")]
    assert "> TRT 90 s" in line and "beyond the TRT" in line, line
