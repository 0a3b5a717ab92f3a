"""Benchmark: how much of fleet sizing the bounds cost (issue "Right answers", item 9).

For a mission with TFS robots, the bounds before any solve: one bound per fleet size
k = 1 .. TFS (the sizing loop as it was, the baseline), against ``screen_by_bound`` (the
whole fleet first, then a bisection), run in the same process on the same problems.
Prints, per mission: bounds computed, seconds, the ratio, and that both agree on the
smallest fleet size the bound does not rule out.

Run:  .venv/bin/python benchmarks/fleet_screening.py [--tfs 30]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import yaml

from sarplan.fleet import Sizing, screen_by_bound
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import fleet_costs
from sarplan.solvers.bounds import lower_bound

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ("paper-50m-wheeled", "battery-binds-wheeled", "paper-500m-quadruped", "eixample-500m-wheeled")


def _sizing(name: str, tfs: int) -> Sizing:
    path = ROOT / "examples" / f"{name}.yaml"
    data = yaml.safe_load(path.read_text())
    data["tfs"] = tfs
    m = parse_mission(data, source=str(path), base_dir=path.parent)
    grid, _ = build_grid(m)
    costs = fleet_costs(m, grid)
    return Sizing.of(m, grid, costs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tfs", type=int, default=30)
    args = ap.parse_args()
    print(f"{'mission':28} {'TFS':>4} {'baseline bounds':>15} {'s':>7} {'screen bounds':>13} {'s':>7} "
          f"{'ratio':>6} {'first k left':>12}")
    for name in EXAMPLES:
        sz = _sizing(name, args.tfs)
        trt = sz.mission.trt_epochs
        sz.problem(1)  # warm the caches shared by both
        fresh = replace(sz)  # each side builds its own problems (a Sizing keeps those it built)
        t = time.perf_counter()
        every = [lower_bound(fresh.problem(k)).lower_bound_epochs for k in range(1, args.tfs + 1)]
        base_s = time.perf_counter() - t
        first_base = next((k for k, b in enumerate(every, 1) if b is not None), None)
        calls = []

        def counted(problem):
            calls.append(len(problem.robots))
            return lower_bound(problem)

        t = time.perf_counter()
        skipped = screen_by_bound(replace(sz), args.tfs, trt, bound_of=counted)
        screen_s = time.perf_counter() - t
        bounded = len(calls)
        first = next((k for k in range(1, args.tfs + 1) if k not in skipped), None)
        assert first == first_base, (name, first, first_base)
        print(f"{name:28} {args.tfs:>4} {args.tfs:>15} {base_s:>7.2f} {bounded:>13} {screen_s:>7.2f} "
              f"{base_s / max(screen_s, 1e-9):>6.1f} {str(first):>12}")


if __name__ == "__main__":
    main()
