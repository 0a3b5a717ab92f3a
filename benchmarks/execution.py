"""Execution speed: simulated seconds per wall second, and replan time after a robot loss.

    PYTHONPATH=src python benchmarks/execution.py [--side-m 500] [--robots 10] [--sim-s 600]
    PYTHONPATH=src python benchmarks/execution.py --monte-carlo 100

The second form plans the paper's 50 m example and times N seeded runs of it on the local
process pool (target: 100 runs within 60 s on two cores).

Plans the area with ``--robots`` wheeled robots (continuous timing), flies it for
``--sim-s`` simulated seconds with a robot lost halfway, and prints simulated s per wall s
and the replan's solve time. Target (issue): >= 1000x real time, a replan within 5 s.
"""

from __future__ import annotations

import argparse
import time

from sarplan.execution import Executor, parse_events
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions, solve


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side-m", type=float, default=500.0)
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--sim-s", type=float, default=600.0)
    ap.add_argument("--monte-carlo", type=int, default=0, help="time N runs of the paper's 50 m mission instead")
    a = ap.parse_args()
    if a.monte_carlo:
        return monte_carlo(a.monte_carlo)
    mission = parse_mission({
        "timing": "continuous", "area": {"width_m": a.side_m, "height_m": a.side_m, "cell_size_m": 10},
        "err_percent": 75, "trt_s": 7200, "tfs": a.robots,
        # ample batteries: the benchmark measures speed (2,500 cells with sensing paid for the real
        # crossing time are beyond ten bundled wheeled batteries)
        "fleet": [{"profile": "wheeled", "overrides": {"battery_J": 1e7}}],
        "battery": {"reserve_percent": 0}, "speed_mps": 0.4,
    })
    grid, _ = build_grid(mission)
    problem = build_problem(mission, a.robots, grid)
    plan = solve(problem, SolverOptions(time_limit_s=30, energy_tiebreak=False)).plan
    if plan is None:
        raise SystemExit("no plan for the benchmark's mission within 30 s")
    ex = Executor(problem, plan, mission, replan_options=SolverOptions(time_limit_s=5, energy_tiebreak=False))
    lost = parse_events({"events": [{"time_s": a.sim_s / 2, "kind": "robot_lost", "robot": problem.robots[0].robot_id}]})
    t0 = time.perf_counter()
    ex.advance(a.sim_s, lost.events)
    wall = time.perf_counter() - t0
    solve_s = sum(r["solve_time_s"] for r in ex.replans)
    print(f"{grid.n_cells} cells, {a.robots} robots: {a.sim_s:.0f} simulated s in {wall:.2f} s wall "
          f"({a.sim_s / max(wall - solve_s, 1e-9):.0f}x real time without the replan); replan {solve_s:.2f} s")


def monte_carlo(n: int) -> None:
    """Plan the paper's 50 m example, then time ``n`` seeded runs of it on the process pool."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from sarplan.execution.batch import SimJob, run_many

    mission = Path(__file__).resolve().parents[1] / "examples" / "paper-50m-wheeled.yaml"
    out = Path(tempfile.mkdtemp(prefix="sarplan-mc-"))
    subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(mission), "--out", str(out), "--quiet"],
                   check=True, capture_output=True)
    plan = (out / "plan.json").read_text()
    jobs = [SimJob(str(mission), plan, None, seed=s, run=s) for s in range(n)]
    t0 = time.perf_counter()
    runs = run_many(jobs, workers=2)
    wall = time.perf_counter() - t0
    met = sum(1 for r in runs if r.get("meets_trt"))
    print(f"{n} runs of the paper's 50 m mission on 2 worker processes: {wall:.2f} s wall, {met} met ERR within TRT")


if __name__ == "__main__":
    main()
