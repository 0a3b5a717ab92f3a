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
