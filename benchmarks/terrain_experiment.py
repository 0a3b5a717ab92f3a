"""The paper's "Uneven Terrain Evaluation", reproduced on real terrain.

1. Fleet sizing of 5 wheeled robots (ERR 75 %, TRT 10 epochs of 35 s, 0.4 m/s) on flat
   ground, the Tibidabo window (uneven terrain A) and the Montserrat window (B), from the
   bundled examples. The paper reports 3 robots on flat ground and 5 on uneven ground.
2. One robot exploring 75 % of each window (no TRT cap): motion energy of its plan and
   its increase over flat ground, wheeled (0.4 m/s) and quadruped (0.7 m/s). The paper
   reports about +48 % (+1.4 kJ) for the wheeled robot and +100 % (+26.13 kJ) for the
   quadruped in the worst case.

With ``--timing continuous`` the same missions are planned in continuous timing (every
move its real travel time; the cells and the TRT in seconds kept): what flat against
uneven looks like without the epoch rounding (docs/timing.md).

Run:  .venv/bin/python benchmarks/terrain_experiment.py [--timing epochs|continuous]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from sarplan.fleet import plan_mission
from sarplan.mission import as_continuous, parse_mission
from sarplan.solvers.timeline import motion_energy
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]

TIMING = "epochs"
SITES = (("flat", "flat"), ("A: Tibidabo", "tibidabo"), ("B: Montserrat", "montserrat"))


def load(site: str, **changes):
    path = ROOT / "examples" / f"paper-terrain-{site}-wheeled.yaml"
    data = yaml.safe_load(path.read_text())
    data.update(changes)
    if TIMING == "continuous":
        data = as_continuous(data)
    return parse_mission(data, source=str(path), base_dir=path.parent)


def main() -> None:
    global TIMING
    ap = argparse.ArgumentParser()
    ap.add_argument("--timing", choices=("epochs", "continuous"), default="epochs")
    TIMING = ap.parse_args().timing
    unit = "steps of 35 s (epochs)" if TIMING == "epochs" else "planning steps"
    print(f"## Fleet sizing, 5 wheeled robots, ERR 75 %, TRT 350 s, {TIMING} timing (times in {unit})\n")
    print("| terrain | answer (robots) | mission time | proven bound | per fleet size (status, time) | paper |")
    print("|---|---|---|---|---|---|")
    for label, site in SITES:
        r = plan_mission(load(site))
        a = r.chosen
        assert validate_plan(a.problem, a.outcome.plan).valid
        step = a.problem.epoch_s
        sec = lambda steps: "-" if steps is None else f"{steps * step:.0f} s"  # noqa: E731
        tried = "; ".join(f"{e.fleet_size}: {e.outcome.status.value}"
                          + (f" {sec(e.outcome.plan.mission_epochs)}" if e.outcome.plan else "") for e in r.tried)
        paper = "3" if site == "flat" else "5"
        answer = a.fleet_size if r.feasible else f"none ({r.verdict})"
        print(f"| {label} | {answer} | {sec(a.outcome.plan.mission_epochs)} | {sec(a.outcome.lower_bound_epochs)} | "
              f"{tried} | {paper} |")

    print("\n## One robot exploring 75 %: motion energy of the plan\n")
    print("| robot | terrain | mission time | motion energy (J) | increase over flat | paper (worst case) |")
    print("|---|---|---|---|---|---|")
    for robot, speed, paper in (("wheeled", 0.4, "+48 % (+1.4 kJ)"), ("quadruped", 0.7, "+100 % (+26.13 kJ)")):
        flat = None
        for label, site in SITES:
            m = load(site, tfs=1, trt_epochs=200, timing="epochs", fleet=[{"profile": robot, "speed_mps": speed}], speed_mps=speed,
                     solver={"time_limit_s": 30})
            r = plan_mission(m)
            e = r.answer or r.best_effort or r.chosen
            plan = e.outcome.plan if e else None
            if plan is None:
                print(f"| {robot} | {label} | - | - | no plan: {r.reason[:80]} | - |")
                continue
            assert validate_plan(e.problem, plan).valid
            mj = motion_energy(e.problem, plan)
            flat = mj if flat is None else flat
            inc = "-" if site == "flat" else f"{100 * (mj / flat - 1):+.0f} % ({(mj - flat) / 1000:+.2f} kJ)"
            print(f"| {robot} | {label} | {plan.mission_epochs * m.step_s:.0f} s | {mj:,.0f} | {inc} | "
                  f"{paper if site != 'flat' else '-'} |")


if __name__ == "__main__":
    main()
