"""Ctrl-C stops a run at once (exit 130, "interrupted", no traceback, earlier outputs untouched),
and solving leaves the process's stdout alone (no redirection of fd 1 around HiGHS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from conftest import EXAMPLES, make_problem

STOP_WITHIN_S = 3.0  # from SIGINT to the process's exit


def _long_mission(tmp_path: Path, backend: str) -> Path:
    """10 x 10 cells of the Eixample (OSM buildings), the exact MILP forced: minutes of solving."""
    data = EXAMPLES.parent / "data"
    d = {
        "name": "long-milp",
        "area": {"width_m": 100, "height_m": 100, "centre": {"lat": 41.3838, "lon": 2.1547}},
        "terrain": {"dem": str(data / "barcelona_dem_1arcsec.tif"), "osm": str(data / "barcelona_eixample_2012.osm")},
        "epoch_s": 10, "speed_mps": 1.0, "err_percent": 71, "timing": "epochs", "trt_epochs": 200, "tfs": 2,
        "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
        "start": {"cell": [3, 6]},  # in the largest street network of the clip
        "battery": {"reserve_percent": 10}, "timing": "epochs", "conventions": {"moves": "paper"},
        "solver": {"method": "milp", "backend": backend, "time_limit_s": 600, "energy_tiebreak": False},
    }
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def _earlier_outputs(tmp_path: Path) -> tuple[Path, dict]:
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(EXAMPLES / "paper-50m-wheeled.yaml"),
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out, _snapshot(out)


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


def _interrupt_after(args, delay_s: float):
    proc = subprocess.Popen([sys.executable, "-m", "sarplan.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(delay_s)
    assert proc.poll() is None, "the run ended before it could be interrupted: " + proc.communicate()[1]
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        proc.kill()
    return proc.returncode, stdout, stderr, time.perf_counter() - sent


@pytest.mark.parametrize("backend", ["highs", "cpsat"])
def test_ctrl_c_during_a_solve_stops_the_run_and_keeps_earlier_outputs(tmp_path, backend):
    out, before = _earlier_outputs(tmp_path)
    mission = _long_mission(tmp_path, backend)
    rc, stdout, stderr, took = _interrupt_after(["plan", str(mission), "--out", str(out)], delay_s=5.0)
    assert rc == 130, stderr
    assert took < STOP_WITHIN_S, f"took {took:.1f} s to stop"
    assert "interrupted" in stderr and "Traceback" not in stderr + stdout
    assert "no plan found" not in stderr + stdout  # the solve was not taken for a time limit
    assert _snapshot(out) == before  # same files, same bytes, same mtimes
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging folder left


@pytest.mark.parametrize("delay_s", [0.2, 0.5, 1.2])  # imports, grid, costs (before: interpreter start-up)
def test_ctrl_c_while_starting_up_is_quiet(tmp_path, delay_s):
    mission = _long_mission(tmp_path, "highs")
    rc, stdout, stderr, _ = _interrupt_after(["plan", str(mission)], delay_s=delay_s)
    assert rc == 130, stderr
    assert "Traceback" not in stderr + stdout and "interrupted" in stderr


def test_ctrl_c_in_a_library_solve_raises_keyboard_interrupt_at_once():
    """In-process: HiGHS is interrupted through its callback and KeyboardInterrupt reaches the caller."""
    from sarplan.solvers.backend import solve_milp
    from sarplan.solvers.milp import build_cover_model

    _, p = make_problem(2, horizon=40, area={"width_m": 120, "height_m": 120}, err_percent=95, trt_s=400)
    model = build_cover_model(p, 30, minimise_energy=False).model
    before = signal.getsignal(signal.SIGINT)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        solve_milp(model, "highs", time_limit_s=4.0)
    assert time.perf_counter() - t0 < 1.0 + STOP_WITHIN_S
    assert signal.getsignal(signal.SIGINT) is before  # the solver's handler is gone


SOLVE_WHILE_PRINTING = r"""
import os, sys, threading
sys.path.insert(0, sys.argv[1])
from conftest import make_problem
from sarplan.solvers.backend import prepare_highs, solve_milp
from sarplan.solvers.milp import build_cover_model

prepare_highs()  # the one construction HiGHS prints its banner in: before any other thread runs
_, p = make_problem(2, horizon=12, area={"width_m": 80, "height_m": 80}, err_percent=60, trt_s=400)
model = build_cover_model(p, 9, minimise_energy=False).model
done = threading.Event()
count = [0]

def writer():
    while not done.is_set():
        count[0] += 1
        os.write(1, b"fd-line\n")
        print("py-line", flush=True)

def solver():
    for _ in range(6):
        solve_milp(model, "highs", time_limit_s=0.5)

w = threading.Thread(target=writer)
s = threading.Thread(target=solver)
w.start(); s.start(); s.join(); done.set(); w.join()
sys.stderr.write(f"{count[0]}\n")
"""


def test_a_solve_in_a_thread_does_not_swallow_another_threads_output():
    r = subprocess.run([sys.executable, "-c", SOLVE_WHILE_PRINTING, str(Path(__file__).parent)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    written = int(r.stderr.strip().splitlines()[-1])
    lines = r.stdout.splitlines()
    assert written > 100  # the writer ran during the solves
    assert lines.count("fd-line") == written and lines.count("py-line") == written
    assert "HiGHS" not in r.stdout
