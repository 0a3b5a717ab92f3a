"""Shared helpers for the tests: small missions built in code, solved and validated."""

from __future__ import annotations

import contextlib
import copy
import io
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

BASE = {
    "timing": "epochs",
    "area": {"width_m": 50, "height_m": 50},
    "epoch_s": 10,
    "speed_mps": 1.0,
    "err_percent": 75,
    "trt_s": 90,
    "tfs": 10,
    "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
    "battery": {"reserve_percent": 0},
    "conventions": {"moves": "paper", "start_explored": False},
}


def mission_dict(**changes) -> dict:
    """The paper's 50 m wheeled mission as a dict, with top-level fields replaced."""
    d = copy.deepcopy(BASE)
    d.update(copy.deepcopy(changes))
    return d


def make_problem(k: int = 1, horizon: int | None = None, **changes):
    """(mission, problem) for the first k robots of a mission built from BASE."""
    m = parse_mission(mission_dict(**changes))
    grid, _ = build_grid(m)
    return m, build_problem(m, k, grid, horizon_epochs=horizon)


@pytest.fixture
def examples_dir() -> Path:
    return EXAMPLES


def sarplan_in_process(*args, cwd=None) -> subprocess.CompletedProcess:
    """``sarplan ARGS`` run in this process through the CLI's ``main`` (the same exit codes and
    output as the command), for tests that are not about the process boundary: no interpreter
    start-up and imports per run. At least one real subprocess run per command stays elsewhere."""
    from sarplan import cli

    argv, handler = sys.argv, signal.getsignal(signal.SIGINT)
    sys.argv = command = ["sarplan", *map(str, args)]
    out, err = io.StringIO(), io.StringIO()
    code = 0
    try:
        with contextlib.chdir(cwd or "."), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                cli.main()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = argv
        signal.signal(signal.SIGINT, handler)
    return subprocess.CompletedProcess(command, code, out.getvalue(), err.getvalue())


def plan_file(mission_path, out_dir: Path, **option_changes):
    """(result, plan document) of the Mission Planner on a mission file, its plan.json written into
    ``out_dir`` as ``sarplan plan --out`` writes it (the plots, report and exports, which the
    caller does not read, are not drawn). ``option_changes`` replace solver options (work_limit=...)."""
    import json
    from dataclasses import replace

    from sarplan.fleet import options_of, plan_mission
    from sarplan.mission import load_mission
    from sarplan.report import plan_document

    mission = load_mission(mission_path)
    result = plan_mission(mission, replace(options_of(mission), **option_changes))
    doc = plan_document(result)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "plan.json").write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    return result, doc


@pytest.fixture
def serial_runs(monkeypatch):
    """Seeded runs in this process, one after another (``run_many`` with workers=1: the same
    summaries; test_execution checks that the process pool and Dask give the same numbers) rather
    than on a freshly spawned process pool, whose workers each import sarplan anew."""
    import sarplan.execution.batch as batch

    pooled = batch.run_many
    monkeypatch.setattr(batch, "run_many", lambda jobs, scheduler=None, workers=2, cluster=None:
                        pooled(jobs, scheduler, 1, cluster))


def _placeholder_plots(view, folder):
    """``write_plots`` without the drawing: an empty file per plot."""
    if view.samples is None:
        return []
    names = [f"{stem}.{ext}" for stem in ("coverage", "map", "robot_curves") for ext in ("png", "svg")]
    for name in names:
        (Path(folder) / name).write_bytes(b"")
    return names


@contextlib.contextmanager
def plots_skipped():
    """Within it, ``sarplan plan --out`` run in-process writes empty placeholders for its plots (PNG,
    SVG) instead of drawing them, for tests that read none of them (test_plots and test_report_html
    check the real ones): matplotlib takes seconds per run."""
    import sarplan.report.plots as plots

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "write_plots", _placeholder_plots)
        yield


@pytest.fixture
def no_plots():
    """``plots_skipped`` for one test."""
    with plots_skipped():
        yield
