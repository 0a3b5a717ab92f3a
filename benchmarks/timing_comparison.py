"""Every bundled example planned in both timings, side by side (docs/timing.md).

``timing: epochs`` is the paper's model (every move a whole number of epochs); ``timing:
continuous`` gives every move its real travel time (rounded up to a planning step of
1/40 of the quickest move). The continuous variant of an epoch example keeps its area, cell
size, fleet, ERR and TRT in seconds; only the timing changes (and the paper's ``moves``
rule, which continuous timing does not have, is dropped).

Besides the answers, the table shows each plan's wall time per planned second of work, and
checks every plan with the independent validator. A second table re-runs the continuous
missions with the planning step halved and doubled (the answer should not move).

Run:  .venv/bin/python benchmarks/timing_comparison.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import yaml

from sarplan.fleet import plan_mission
from sarplan.mission import as_continuous, parse_mission
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ("paper-50m-wheeled", "paper-50m-quadruped", "paper-500m-wheeled", "paper-500m-quadruped",
            "battery-binds-wheeled", "paper-terrain-flat-wheeled", "paper-terrain-tibidabo-wheeled",
            "paper-terrain-montserrat-wheeled")


def load(name: str, timing: str, step_factor: float | None = None):
    """The example as written (``epochs``) or its continuous variant (optionally with the step scaled)."""
    path = ROOT / "examples" / f"{name}.yaml"
    data = yaml.safe_load(path.read_text())
    if timing == "continuous":
        data = as_continuous(data)
    m = parse_mission(data, source=str(path), base_dir=path.parent)
    if step_factor is not None:
        data["planning_step_s"] = m.step_s * step_factor
        m = parse_mission(data, source=str(path), base_dir=path.parent)
    return m


def run(m) -> dict:
    """Plan, validate, and the figures of the answer (or of the best effort)."""
    t0 = time.perf_counter()
    r = plan_mission(m)
    wall = time.perf_counter() - t0
    pick = r.chosen
    plan = pick.outcome.plan if pick else None
    if plan is not None:
        rep = validate_plan(pick.problem, plan)
        assert rep.valid, rep.errors[:3]
    step = m.step_s
    return {
        "verdict": r.verdict,
        "robots": pick.fleet_size if pick else None,
        "time_s": plan.mission_epochs * step if plan else None,
        "bound_s": pick.outcome.lower_bound_epochs * step if pick and pick.outcome.lower_bound_epochs is not None
        else None,
        "status": pick.outcome.status.value if pick else "-",
        "energy_kJ": sum(x.energy_J for x in plan.routes) / 1000 if plan else None,
        "wall_s": wall,
    }


def fmt(x, nd=0) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the 50 m examples")
    args = ap.parse_args()
    names = EXAMPLES[:2] if args.quick else EXAMPLES
    print("| example | timing | verdict | robots | mission time (s) | bound (s) | status | energy (kJ) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        for timing in ("epochs", "continuous"):
            m = load(name, timing)
            o = run(m)
            print(f"| {name} | {timing} | {o['verdict']} | {fmt(o['robots'])} | {fmt(o['time_s'], 1)} | "
                  f"{fmt(o['bound_s'], 1)} | {o['status']} | {fmt(o['energy_kJ'], 2)} | {o['wall_s']:.2f} |")
    print("\nContinuous timing with the planning step halved and doubled:\n")
    print("| example | step (s) | robots | mission time (s) | change |")
    print("|---|---|---|---|---|")
    for name in names:
        ref = None
        for factor in (1.0, 0.5, 2.0):
            m = load(name, "continuous", factor)
            o = run(m)
            ref = o if ref is None else ref
            change = "-" if o["time_s"] is None or ref["time_s"] is None else \
                f"{100 * (o['time_s'] - ref['time_s']) / ref['time_s']:+.2f} %"
            print(f"| {name} | {m.step_s:.3g} | {fmt(o['robots'])} | {fmt(o['time_s'], 1)} | {change} |")


if __name__ == "__main__":
    main()
