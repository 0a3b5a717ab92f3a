"""``sarplan reproduce``: the paper's experiments re-run into one table (docs/paper.md)."""

from __future__ import annotations

import subprocess
import sys

from sarplan import reproduce


def test_fleet_sizing_and_break_even_reproduce_the_paper():
    result = reproduce.run(["fleet-sizing", "break-even"])
    rows = {r.experiment: r for r in result.rows}
    assert rows["50 m x 50 m, wheeled (Fig. 50 m)"].epochs.startswith("3 robots")
    assert rows["500 m x 500 m, wheeled"].epochs.startswith("1 robot,")
    assert rows["500 m x 500 m, quadruped"].epochs.startswith("2 robots")
    assert rows["quadruped: lie down when idle longer than"].epochs == "2.14 s"
    page = reproduce.markdown(result)
    assert page.count("\n| ") == len(result.rows) + 1  # header + one line per row
    assert "| 500 m x 500 m, quadruped | 2 robots | 2 robots, 350 s | 4 robots, 900 s |" in page


def test_cli_writes_the_page_and_refuses_an_unknown_experiment(tmp_path):
    out = tmp_path / "paper.md"
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "reproduce", "--only", "break-even", "--out", str(out),
                        "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "2.14 s" in out.read_text() and "wrote" in r.stdout
    bad = subprocess.run([sys.executable, "-m", "sarplan.cli", "reproduce", "--only", "gazebo", "--out", str(out)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--only: unknown experiment 'gazebo'" in bad.stderr and "Traceback" not in bad.stderr


def test_experiments_write_their_figures_and_the_page_links_them(tmp_path):
    import matplotlib.image as mpimg
    import numpy as np

    figures = tmp_path / "figures"
    result = reproduce.run(["fleet-sizing", "break-even"], figures_dir=figures)
    stems = {p.path.stem for p in result.figures}
    for name in ("paper-50m-wheeled", "paper-50m-quadruped", "paper-500m-wheeled", "paper-500m-quadruped"):
        assert {f"coverage-{name}-epochs", f"coverage-{name}-continuous"} <= stems
    assert {p.name for p in figures.iterdir()} == {p.path.name for p in result.figures}
    page = reproduce.markdown(result, tmp_path)
    links = [line.split("](", 1)[1].rstrip(")") for line in page.splitlines() if line.startswith("![")]
    assert sorted(links) == sorted(f"figures/{p.path.name}" for p in result.figures)  # relative to the page
    for link in links:
        img = mpimg.imread(tmp_path / link)[..., :3]
        assert img.shape[:2] == (450, 800) and img.std() > 0.05
        assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
    assert "## Figures" in page and "### fleet-sizing" in page
    assert "### break-even" not in page  # an experiment without pictures gets no heading


def test_flat_against_uneven_is_flown_and_drawn(tmp_path, serial_runs):
    figs = reproduce.Figures(tmp_path)
    figs.experiment = "execution"
    rows = reproduce.execution_terrain(figs, runs=2)
    assert len(rows) == 1 and "flat: 3 robots: ERR met in 2 of 2 runs" in rows[0].epochs
    assert "uneven A (Tibidabo)" in rows[0].epochs
    assert {p.path.name for p in figs.written} == {"sim-energy-flat-uneven.png",
                                                     "sim-coverage-paper-terrain-flat-wheeled.png",
                                                     "sim-coverage-paper-terrain-tibidabo-wheeled.png"}
    assert all(p.path.stat().st_size > 10_000 for p in figs.written)


def test_without_a_figures_folder_nothing_is_drawn(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = reproduce.run(["fleet-sizing"])
    assert result.figures == [] and not list(tmp_path.iterdir())
    assert "## Figures" not in reproduce.markdown(result)


# --- progress on stderr, --quiet, --json: the long commands --------------------------------
def _cli(*args, terminal: bool = False):
    import os

    env = {**os.environ, "FORCE_COLOR": "1", "TTY_COMPATIBLE": "1"} if terminal else None
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=600)


def test_reproduce_shows_progress_quiet_silences_it_json_prints_one_object(tmp_path):
    import json

    out = tmp_path / "paper.md"
    shown = _cli("reproduce", "--only", "break-even,fleet-sizing", "--out", out, terminal=True)
    assert shown.returncode == 0, shown.stderr
    assert "experiment" in shown.stderr  # the bar, on stderr
    assert "experiment" not in shown.stdout
    quiet = _cli("reproduce", "--only", "break-even", "--out", out, "--quiet", "--json", terminal=True)
    assert quiet.returncode == 0 and quiet.stderr == ""
    doc = json.loads(quiet.stdout)  # the whole of stdout is one object
    assert quiet.stdout.count("\n") == 1 and doc["page"] == str(out)
    assert doc["rows"][0]["epochs"] == "2.14 s" and doc["figures"] == []


def test_plan_progress_goes_to_stderr_and_json_keeps_stdout_to_one_object(tmp_path):
    import json

    from conftest import EXAMPLES

    loud = _cli("plan", EXAMPLES / "paper-50m-wheeled.yaml", "--json")
    assert loud.returncode == 0, loud.stderr
    assert "fleet size" in loud.stderr
    assert json.loads(loud.stdout)["fleet_size"] == 3 and loud.stdout.count("\n") == 1
    quiet = _cli("plan", EXAMPLES / "paper-50m-wheeled.yaml", "--json", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "" and json.loads(quiet.stdout)["fleet_size"] == 3


def _plan_file(tmp_path):
    from conftest import EXAMPLES, plan_file

    out = tmp_path / "run"
    assert plan_file(EXAMPLES / "paper-50m-wheeled.yaml", out)[0].feasible
    return EXAMPLES / "paper-50m-wheeled.yaml", out / "plan.json"


def test_simulate_and_physics_show_progress_quiet_silences_it_json_prints_one_object(tmp_path):
    import json

    mission, plan = _plan_file(tmp_path)
    # the progress is the same for any number of runs: shown for one run (no process pool to start);
    # --quiet with two runs on the pool and their plots written, so nothing of those reaches stderr either
    for cmd, label, extra, quiet_extra in (("simulate", "flying 1 run", ["--runs", 1],
                                            ["--runs", 2, "--out", tmp_path / "sim"]),
                                           ("physics", "driving the plan", [], [])):
        shown = _cli(cmd, mission, "--plan", plan, "--json", *extra, terminal=True)
        assert shown.returncode == 0, shown.stderr
        assert label in shown.stderr, f"{cmd}: no progress on stderr"
        json.loads(shown.stdout)  # still one object on stdout, the progress went to stderr
        quiet = _cli(cmd, mission, "--plan", plan, "--json", "--quiet", *quiet_extra, terminal=True)
        assert quiet.returncode == 0 and quiet.stderr == "", f"{cmd} --quiet: {quiet.stderr!r}"
        assert quiet.stdout.count("\n") == 1 and isinstance(json.loads(quiet.stdout), dict)


def test_physics_row_gives_each_site_its_errors_or_where_it_stopped(monkeypatch):
    # the engine's totals as sarplan physics reports them: errors per site, or the refusal
    from types import SimpleNamespace

    import sarplan.physics as physics

    def fake_run(source, mission=None):
        steep = "montserrat" in str(source)
        totals = {"moves": 5, "moving_time_error": 0.027, "motion_energy_error": -0.039,
                  "refused": ["leg 6: tilt 35.2 deg > limit 35 deg"] if steep else []}
        return SimpleNamespace(result=SimpleNamespace(totals=lambda: totals))

    monkeypatch.setattr(physics, "run_mission", fake_run)
    rows = reproduce.physics_check()
    assert len(rows) == 2
    cells = rows[0].epochs.split("; ")
    assert cells[0] == "flat: time +2.7 %, energy -3.9 %"
    assert cells[2] == "montserrat: stopped after 5 moves (leg 6: tilt 35.2 deg > limit 35 deg)"
