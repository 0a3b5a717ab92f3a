"""Benchmark: the fleet composition search (issue "Which robots to send", Speed).

Two pools of wheeled robots and quadrupeds with mixed charges (100 %, 90 %, 75 %, 60 %, ...):

* ``500m``: the paper's 500 m area (examples/paper-500m-wheeled.yaml, 10 x 10 cells of 50 m,
  epoch timing), a pool of 4 + 4; target under 10 s.
* ``50x50``: the same area at 10 m cells (50 x 50 cells), continuous timing, TRT 30 min,
  ERR 10 %, a pool of 10 + 10; target under 60 s.

Prints per case: the robots sent, the compositions of the pool, how many were solved, ruled
out by the bound (and how many bounds that took), not needed (they contain a smaller one
that meets the goal), undecided and not reached, and the wall time of the whole run.

Run:  PYTHONPATH=src .venv/bin/python benchmarks/composition.py [--case 500m|50x50|all] [--pool N]
(``--pool 2`` is a quick check that it runs: 2 + 2 robots.)
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import yaml

from sarplan.fleet import composition as C
from sarplan.fleet import plan_mission
from sarplan.mission import parse_mission

ROOT = Path(__file__).resolve().parents[1]
CASES = {"500m": 4, "50x50": 10}  # robots of each type in the pool
CHARGES = (100, 90, 75, 60)  # percent, repeated over each type's robots
TIME_LIMIT_S = 600.0  # a cap for the whole run (the targets are far below)


def _group(profile: str, n: int, speed: dict) -> dict:
    robots = [{"name": f"{profile}-{i + 1}", "charge_percent": CHARGES[i % len(CHARGES)]} for i in range(n)]
    return {"profile": profile, "robots": robots, **speed}


def mission(case: str, n: int):
    """The case's mission with a pool of ``n`` robots of each type."""
    data = yaml.safe_load((ROOT / "examples" / "paper-500m-wheeled.yaml").read_text())
    data = copy.deepcopy(data)
    if case == "500m":
        speed = {"overrides": {"max_speed_mps": 1.0}}
        fleet = [_group("wheeled", n, speed), _group("quadruped", n, speed)]
    else:  # 50 x 50 cells of 10 m, continuous timing: each robot at its own top speed
        data.update(timing="continuous", trt_s=1800.0, err_percent=10)
        data["area"]["cell_size_m"] = 10
        for key in ("trt_epochs", "epoch_s", "speed_mps"):
            data.pop(key, None)
        data["conventions"].pop("moves", None)
        fleet = [_group("wheeled", n, {"speed_mps": 0.4}), _group("quadruped", n, {"speed_mps": 0.7})]
    data.update(name=f"composition-{case}", tfs=2 * n, fleet=fleet)
    data["solver"] = {"time_limit_s": TIME_LIMIT_S}
    return parse_mission(data, source=f"benchmark {case}")


def run(case: str, n: int) -> None:
    m = mission(case, n)
    t0 = time.perf_counter()
    result = plan_mission(m)
    wall = time.perf_counter() - t0
    s = result.composition
    sent = ", ".join(result.answer.robot_ids) if result.answer else f"none ({result.verdict})"
    print(f"{case}: pool {n} + {n}, {result.grid.rows} x {result.grid.cols} cells: send {sent}")
    print(f"  {len(s.records)} compositions: {s.count(*C.SOLVED)} solved, {s.count(C.BOUND, C.PRUNED)} ruled out by "
          f"the bound ({len(s.bounds)} bounds, {s.bound_time_s:.2f} s), {s.count(C.NOT_NEEDED)} not needed, "
          f"{s.count(C.UNDECIDED)} undecided, {s.count(C.NOT_REACHED)} not reached")
    print(f"  minimal fleet proven: {result.minimal_proven}; wall time {wall:.2f} s (target "
          f"{'10' if case == '500m' else '60'} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=[*CASES, "all"], default="all")
    ap.add_argument("--pool", type=int, default=None, help="robots of each type (default: 4 for 500m, 10 for 50x50)")
    args = ap.parse_args()
    for case in CASES if args.case == "all" else [args.case]:
        run(case, args.pool or CASES[case])


if __name__ == "__main__":
    main()
