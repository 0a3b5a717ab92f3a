"""Benchmark of the Mission Planner core (issue: the Mission Planner, end to end).

Prints three tables:
1. the paper's 50 m x 50 m instance (5 x 5 cells, paper moves) with 1..4 robots: time to
   a proven-optimal mission time (median of --repeat runs), with and without the energy
   tie-break, and the ratio to the paper's 8.81 s; with --rp also the paper's own RP
   formulation solved by HiGHS in the same process (the baseline);
2. the whole fleet sizing (Algorithm 1) of both bundled examples;
3. larger grids (7 x 7, 10 x 10, 15 x 15 cells) with 2 and 4 robots: time, proven or gap;
4. the covering MILP alone (no constructive incumbent) on 5 x 5 to 10 x 10 cells.

Run:  .venv/bin/python benchmarks/mission_planner.py [--repeat 5] [--rp]
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

from sarplan.fleet import options_of, plan_mission
from sarplan.grid import build_grid
from sarplan.mission import load_mission, parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions, solve
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]
PAPER_RP_S = 8.81


def _mission(n: int, moves: str = "paper"):
    return parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": 75, "trt_s": 90, "tfs": 10,
        "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
        "battery": {"reserve_percent": 0}, "conventions": {"moves": moves},
    })


def _timed(problem, options, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = solve(problem, options)
        times.append(time.perf_counter() - t0)
        assert out.plan is None or validate_plan(problem, out.plan).ok
    return statistics.median(times), out


def table_paper(repeat: int, with_rp: bool) -> None:
    m = load_mission(ROOT / "examples" / "paper-50m-wheeled.yaml")
    grid, _ = build_grid(m)
    print("\n## Paper instance: 50 m x 50 m, 5 x 5 cells, paper moves, ERR 75 %\n")
    head = "| robots | epochs | proven | time, no energy stage (s) | x faster than 8.81 s | time with energy stage (s) | energy status |"
    if with_rp:
        head += " paper RP, HiGHS (s) | RP epochs |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for k in (1, 2, 3, 4):
        horizon = 20 if k == 1 else 12
        p = build_problem(m, k, grid, horizon_epochs=horizon)
        t_fast, fast = _timed(p, SolverOptions(energy_tiebreak=False), repeat)
        t_en, en = _timed(p, SolverOptions(), repeat)
        row = (f"| {k} | {fast.plan.mission_epochs} | {fast.status.value} | {t_fast:.4f} | {PAPER_RP_S / t_fast:,.0f} "
               f"| {t_en:.3f} | {en.plan.info.energy_status} |")
        if with_rp:
            t_rp, rp = _timed(p, SolverOptions(method="rp", time_limit_s=120), 1)
            row += f" {t_rp:.1f} ({rp.status.value}) | {rp.plan.mission_epochs if rp.plan else '-'} |"
        print(row)


def table_fleet(repeat: int) -> None:
    print("\n## Whole fleet sizing (Algorithm 1) of the bundled examples\n")
    print("| example | answer | epochs | fleet sizes solved | time, no energy stage (s) | time with energy stage (s) |")
    print("|---|---|---|---|---|---|")
    for name in ("paper-50m-wheeled", "paper-50m-quadruped"):
        m = load_mission(ROOT / "examples" / f"{name}.yaml")
        res = {}
        for label, opts in (("fast", replace(options_of(m), energy_tiebreak=False)), ("energy", options_of(m))):
            ts = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                r = plan_mission(m, opts)
                ts.append(time.perf_counter() - t0)
            res[label] = (statistics.median(ts), r)
        r = res["fast"][1]
        solved = sum(1 for e in r.tried if e.outcome.status.value != "skipped")
        print(f"| {name} | {r.answer.fleet_size} | {r.answer.outcome.plan.mission_epochs} | {solved} of {len(r.tried)} "
              f"| {res['fast'][0]:.4f} | {res['energy'][0]:.3f} |")


def table_grids(time_limit: float) -> None:
    print(f"\n## Larger grids (ERR 75 %, no TRT cap; time limit {time_limit:g} s)\n")
    print("| cells | moves | robots | epochs | lower bound | status | gap | time (s) | method |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in (7, 10, 15):
        for moves in ("paper", "physical"):
            m = _mission(n, moves)
            grid, _ = build_grid(m)
            for k in (2, 4):
                p = build_problem(m, k, grid, horizon_epochs=400)
                t0 = time.perf_counter()
                out = solve(p, SolverOptions(time_limit_s=time_limit, energy_tiebreak=False))
                dt = time.perf_counter() - t0
                assert validate_plan(p, out.plan).ok
                gap = out.plan.gap()
                print(f"| {n} x {n} | {moves} | {k} | {out.plan.mission_epochs} | {out.lower_bound_epochs} | "
                      f"{out.status.value} | {100 * gap:.1f} % | {dt:.3f} | {out.method} |")


def table_milp_alone(time_limit: float) -> None:
    """The covering MILP with no constructive incumbent: what the exact formulation proves by itself."""
    from unittest import mock

    print(f"\n## The covering MILP alone (no constructive incumbent; paper moves; time limit {time_limit:g} s)\n")
    print("| cells | robots | epochs | lower bound | status | time (s) | method |")
    print("|---|---|---|---|---|---|---|")
    for n in (5, 7, 10):
        m = _mission(n, "paper")
        grid, _ = build_grid(m)
        for k in (2, 4):
            p = build_problem(m, k, grid, horizon_epochs=400)
            with mock.patch("sarplan.solvers.constructive_plan", lambda *a, **kw: None):
                t0 = time.perf_counter()
                out = solve(p, SolverOptions(method="milp", time_limit_s=time_limit, energy_tiebreak=False))
                dt = time.perf_counter() - t0
            assert out.plan is None or validate_plan(p, out.plan).ok
            ep = out.plan.mission_epochs if out.plan else "-"
            print(f"| {n} x {n} | {k} | {ep} | {out.lower_bound_epochs} | {out.status.value} | {dt:.2f} | {out.method} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rp", action="store_true", help="also solve the paper's RP formulation (slow)")
    ap.add_argument("--time-limit", type=float, default=60.0)
    a = ap.parse_args()
    table_paper(a.repeat, a.rp)
    table_fleet(a.repeat)
    table_grids(a.time_limit)
    table_milp_alone(a.time_limit)


if __name__ == "__main__":
    main()
