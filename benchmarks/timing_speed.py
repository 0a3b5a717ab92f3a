"""Planner speed in both timings, side by side in one process (docs/timing.md, docs/performance.md).

Each instance is planned in ``timing: epochs`` (10 m cells, 1 m/s, 10 s epochs, physical
moves: a diagonal takes two epochs) and in ``timing: continuous`` (the same cells and speed;
moves take 10 s and 14.1 s, on a 0.25 s planning step). Printed: wall time, mission time
and bound in seconds, the gap, and the ratio of the continuous wall time to the epoch one.

* paper 50 m: the paper's mission, fleet sizing (Algorithm 1), 10 robots available;
* flat 50 x 50 and 100 x 100 cells, 10 robots from one corner, ERR 75 %, ample batteries,
  the large-area planner with the given time limit;
* the Eixample example (500 m of Barcelona, DEM + OSM), 10 robots, fleet sizing (60 s for the run).

Run:  .venv/bin/python benchmarks/timing_speed.py [--time-limit S] [--quick]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import yaml

from sarplan.fleet import plan_mission
from sarplan.grid import build_grid
from sarplan.mission import as_continuous, parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.large import solve_large
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]


def flat(n: int, k: int, timing: str) -> dict:
    """n x n cells of 10 m, k wheeled robots at 1 m/s from the SW corner, ample batteries."""
    need = math.ceil(0.75 * n * n)
    trt_s = 10.0 * (int(need / k * 2.2) + 80)
    d = {"area": {"width_m": 10 * n, "height_m": 10 * n, "cell_size_m": 10}, "err_percent": 75, "tfs": k,
         "speed_mps": 1.0, "timing": timing, "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0,
                                                                                          "battery_J": 1e9}}],
         "battery": {"reserve_percent": 0}}
    if timing == "epochs":
        d.update(trt_epochs=int(trt_s / 10), conventions={"moves": "physical"})
    else:
        d.update(trt_s=trt_s)
    return d


def example(name: str, timing: str) -> tuple[dict, Path]:
    path = ROOT / "examples" / f"{name}.yaml"
    d = yaml.safe_load(path.read_text())
    if timing != d.get("timing", "continuous"):
        if timing == "epochs":
            d["timing"] = "epochs"
            d["trt_epochs"] = int(d.pop("trt_s") / d.get("epoch_s", 10.0))
        else:
            d = as_continuous(d)
    return d, path


def large(data: dict, limit: float) -> tuple[float, float, float, float]:
    """(wall s, mission s, bound s, gap) of the large-area planner on the whole fleet."""
    m = parse_mission(data)
    g, _ = build_grid(m)
    p = build_problem(m, m.spec.tfs, g)
    t0 = time.perf_counter()
    out = solve_large(p, SolverOptions(time_limit_s=limit))
    wall = time.perf_counter() - t0
    assert out.plan is not None and validate_plan(p, out.plan).ok
    M, lb = out.plan.mission_epochs * p.epoch_s, out.lower_bound_epochs * p.epoch_s
    return wall, M, lb, (M - lb) / M


def sizing(data: dict, path: Path, limit: float) -> tuple[float, float, float, float, int]:
    """(wall s, mission s, bound s, gap, robots) of fleet sizing."""
    data = {**data, "solver": {**data.get("solver", {}), "time_limit_s": limit}}
    m = parse_mission(data, source=str(path), base_dir=path.parent)
    t0 = time.perf_counter()
    r = plan_mission(m)
    wall = time.perf_counter() - t0
    a = r.chosen
    if a is None or a.outcome.plan is None:  # undecided with no plan at all within the time limit
        return wall, float("nan"), float("nan"), float("nan"), 0
    plan = a.outcome.plan
    assert validate_plan(a.problem, plan).valid
    M = plan.mission_epochs * m.step_s
    lb = a.outcome.lower_bound_epochs * m.step_s if a.outcome.lower_bound_epochs is not None else float("nan")
    return wall, M, lb, (M - lb) / M, a.fleet_size


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--quick", action="store_true", help="skip 100 x 100 and the Eixample")
    args = ap.parse_args()
    print("| instance | timing | robots | wall (s) | mission (s) | bound (s) | gap | wall continuous / epochs |")
    print("|---|---|---|---|---|---|---|---|")
    cases = [("paper 50 m, sizing", "sizing", "paper-50m-wheeled"), ("flat 50 x 50, k=10", "large", 50)]
    if not args.quick:
        cases += [("flat 100 x 100, k=10", "large", 100), ("Eixample 500 m, sizing", "sizing", "eixample-500m-wheeled")]
    for label, kind, what in cases:
        walls = {}
        for timing in ("epochs", "continuous"):
            if kind == "large":
                wall, M, lb, gap = large(flat(what, 10, timing), args.time_limit)
                k = 10
            else:
                d, path = example(what, timing)
                wall, M, lb, gap, k = sizing(d, path, 60.0)
            walls[timing] = wall
            ratio = f"{walls['continuous'] / walls['epochs']:.2f}" if timing == "continuous" else ""
            print(f"| {label} | {timing} | {k} | {wall:.2f} | {M:.1f} | {lb:.1f} | {100 * gap:.1f} % | {ratio} |",
                  flush=True)


if __name__ == "__main__":
    main()
