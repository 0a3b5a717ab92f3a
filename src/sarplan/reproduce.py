"""``sarplan reproduce``: re-run the paper's evaluation that sarplan can run, and write docs/paper.md.

Every experiment is a small function that plans (and, where it applies, simulates) the
bundled examples and returns rows of one table: the paper's figure, sarplan's in the
paper's epoch model, sarplan's in continuous timing, the assumptions, and a sentence on
the difference. Nothing here is typed in from the paper but the paper's own figures,
which are quoted beside sarplan's to be compared.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from sarplan.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


@dataclass(frozen=True)
class Row:
    """One line of the table in docs/paper.md."""

    experiment: str
    paper: str
    epochs: str
    continuous: str
    assumptions: str
    difference: str


@dataclass
class Reproduction:
    """What ``reproduce`` found: the rows, the figures written and the time each experiment took."""

    rows: list[Row] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def _example(name: str, timing: str = "epochs", **changes):
    """A bundled example (as written, or its continuous variant), with top-level fields changed."""
    from sarplan.io import load_yaml
    from sarplan.mission import as_continuous, parse_mission

    path = EXAMPLES / f"{name}.yaml"
    if not path.is_file():
        raise InputError(f"{path}: the bundled examples are not here (run sarplan reproduce from a clone of the project)")
    data = {**load_yaml(path, "mission file"), **changes}
    if timing == "continuous":
        data = as_continuous(data)
    return parse_mission(data, source=str(path), base_dir=path.parent)


def _answer(mission) -> tuple[str, object]:
    """'3 robots, 70 s' (or why none) of a mission's fleet sizing, and the result."""
    from sarplan.fleet import plan_mission

    r = plan_mission(mission)
    a = r.chosen
    if not r.feasible or a is None or a.outcome.plan is None:
        return f"none ({r.verdict})", r
    t = a.outcome.plan.mission_epochs * mission.step_s
    return f"{a.fleet_size} robot{'s' if a.fleet_size > 1 else ''}, {t:.0f} s", r


def fleet_sizing() -> list[Row]:
    """The paper's Mission Planning Evaluation: 50 m and 500 m, wheeled and quadruped."""
    cases = (  # label, example, the paper's answer (robots), how the paper states it
        ("50 m x 50 m, wheeled (Fig. 50 m)", "paper-50m-wheeled", 3, "3 robots (90 s TRT)"),
        ("50 m x 50 m, quadruped", "paper-50m-quadruped", 3, "3 robots"),
        ("500 m x 500 m, wheeled", "paper-500m-wheeled", 1, "1 robot"),
        ("500 m x 500 m, quadruped", "paper-500m-quadruped", 2, "2 robots"),
    )
    why = {
        "paper-50m-wheeled": "same fleet; continuous timing gives diagonals their real 14.1 s and explores the start "
                             "cell in one step, not one epoch",
        "paper-50m-quadruped": "as for the wheeled robot: the battery does not bind at this size",
        "paper-500m-wheeled": "the paper's model moves a 50 m cell in one 10 s epoch at 1 m/s; in real time a move "
                              "takes 50 s, and one robot no longer covers 70 % within 1,800 s",
        "paper-500m-quadruped": "five-fold longer moves, and the quadruped's idle power paid for five times longer: "
                                "the battery binds",
    }
    rows = []
    for label, name, paper_robots, paper in cases:
        ep, r_ep = _answer(_example(name))
        co, _ = _answer(_example(name, "continuous"))
        agrees = _robots(r_ep) == paper_robots
        rows.append(Row(label, paper, ep, co, "bundled example; robots at 1 m/s; idle power charged every epoch",
                        ("epochs as the paper; continuous: " if agrees else "") + why[name]))
    return rows


def rp_runtime(time_limit_s: float = 120.0) -> list[Row]:
    """The paper's RP runtime for one robot on 50 m (8.81 s), against sarplan's exact path and
    the paper's RP as written, solved by HiGHS here."""
    from sarplan.grid import build_grid
    from sarplan.problem import build_problem
    from sarplan.solvers import SolverOptions, solve

    m = _example("paper-50m-wheeled")
    g, _ = build_grid(m)
    p = build_problem(m, 1, g, horizon_epochs=m.best_effort_horizon_epochs)
    t0 = time.perf_counter()
    fast = solve(p, SolverOptions(energy_tiebreak=False))
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    rp = solve(p, SolverOptions(method="rp", time_limit_s=time_limit_s, energy_tiebreak=False))
    t_rp = time.perf_counter() - t0
    same = fast.plan is not None and rp.plan is not None and fast.plan.mission_epochs == rp.plan.mission_epochs
    return [Row("RP runtime, 1 robot, 50 m", "8.81 s (mean of 100 runs, Windows VM)",
                f"bound + constructive + MILP: {t_fast:.3f} s ({fast.status.value}); the paper's RP with HiGHS: "
                f"{t_rp:.1f} s ({rp.status.value})", "-",
                "one robot, the whole best-effort horizon; this machine, one run each",
                "same optimum from both" if same else "the RP did not finish within its limit here"
                if rp.plan is None else "different mission times: see docs/planner.md")]


def terrain_sizing() -> list[Row]:
    """The paper's Uneven Terrain Evaluation: 5 wheeled robots, flat against uneven terrain."""
    sites = (("terrain: flat", "flat", "3 robots"), ("terrain: uneven A (Tibidabo)", "tibidabo", "5 robots"),
             ("terrain: uneven B (Montserrat)", "montserrat", "5 robots"))
    found = {}
    for _, site, _ in sites:
        name = f"paper-terrain-{site}-wheeled"
        found[site] = {t: _answer(_example(name, t)) for t in ("epochs", "continuous")}
    rows = []
    for label, site, paper in sites:
        (ep, r_ep), (co, r_co) = found[site]["epochs"], found[site]["continuous"]
        if not r_ep.feasible:
            diff = f"not reachable in either timing: {r_ep.reason}"
        elif site == "flat":
            diff = _rounding(r_ep.mission) + (f"; with real times {_robots(r_co)} robots suffice"
                                              if _robots(r_co) < _robots(r_ep) else "")
        else:
            diff = (f"over flat ground: {_robots(r_ep) - _robots(found['flat']['epochs'][1]):+d} robots in epochs, "
                    f"{_robots(r_co) - _robots(found['flat']['continuous'][1]):+d} in continuous timing (a slope slows "
                    "a move by its real share, not by a whole epoch); the paper's own sites are not published")
        rows.append(Row(label, paper, ep, co, "5 robots available, ERR 75 %, TRT 350 s (10 epochs of 35 s), 0.4 m/s, "
                        "real DEMs (docs/terrain-experiment.md)", diff))
    return rows


def _rounding(mission) -> str:
    """What the epoch model does to a flat move of this mission."""
    import math

    cell, v, epoch = mission.cell_size_m, mission.fleet[0].speed_mps, mission.spec.epoch_s
    straight, diagonal = cell / v, math.sqrt(2) * cell / v
    ep = lambda t: math.ceil(t / epoch - 1e-9)  # noqa: E731
    return (f"a flat move takes {straight:.1f} s straight and {diagonal:.1f} s diagonally; the epoch model makes them "
            f"{ep(straight)} and {ep(diagonal)} epochs of {epoch:g} s ({ep(straight) * epoch:g} s and "
            f"{ep(diagonal) * epoch:g} s)")


def _robots(result) -> int:
    return result.chosen.fleet_size if result.feasible and result.chosen else 0


def slope_energy() -> list[Row]:
    """One robot exploring 75 % of each site: motion energy on uneven ground over flat."""
    from sarplan.solvers.timeline import motion_energy

    rows = []
    for robot, speed, paper in (("wheeled", 0.4, "+48 % (+1.4 kJ)"), ("quadruped", 0.7, "+100 % (+26.13 kJ)")):
        figures = {}
        for timing in ("epochs", "continuous"):
            per_site = {}
            for site in ("flat", "tibidabo", "montserrat"):
                m = _example(f"paper-terrain-{site}-wheeled", timing, tfs=1, trt_epochs=200,
                             fleet=[{"profile": robot, "speed_mps": speed}], speed_mps=speed,
                             solver={"time_limit_s": 20})
                _, r = _answer(m)
                e = r.answer or r.best_effort or r.chosen
                per_site[site] = motion_energy(e.problem, e.outcome.plan) if e and e.outcome.plan else None
            flat = per_site["flat"]
            worst = max(v for k, v in per_site.items() if k != "flat" and v is not None)
            figures[timing] = f"+{100 * (worst / flat - 1):.0f} % (+{(worst - flat) / 1000:.2f} kJ)"
        rows.append(Row(f"motion energy on uneven ground, one {robot} robot (worst site)", paper, figures["epochs"],
                        figures["continuous"], "75 % of each 50 m window; slope models of docs/profiles.md",
                        "the paper's sites are not published; ours are real DEM windows (site B the steeper)"))
    return rows


def break_even() -> list[Row]:
    """The quadruped's idle break-even between standing and lying, from its profile's figures."""
    from sarplan.execution.model import pose_of
    from sarplan.profiles import load_profile

    pose = pose_of(load_profile("quadruped"))
    got = "-" if pose is None else f"{pose.break_even_s:.2f} s"
    return [Row("quadruped: lie down when idle longer than", "2.14 s", got, got,
                "idle up / down, flexing up / down (paper's table) and a 1 s pose change",
                "computed from the profile's figures, not typed in")]


def execution() -> list[Row]:
    """The plan flown in the executor with no faults: does it finish on time?"""
    from sarplan.execution import Executor
    from sarplan.fleet import plan_mission

    out, late = {}, {}
    for timing in ("epochs", "continuous"):
        m = _example("paper-50m-wheeled", timing)
        a = plan_mission(m).answer
        ex = Executor(a.problem, a.outcome.plan, m)
        ex.advance(3 * a.problem.trt_epochs * a.problem.epoch_s)
        done = ex.completion_s()
        planned = a.outcome.plan.mission_epochs * a.problem.epoch_s
        out[timing] = f"planned {planned:.0f} s, flown {'-' if done is None else f'{done:.0f} s'}"
        if done is not None:
            late[timing] = done - planned
    why = "; ".join(f"{t}: {d:+.0f} s" for t, d in late.items())
    return [Row("paper 50 m plan flown without faults (executor)", "- (Gazebo, not reported for 50 m)",
                out["epochs"], out["continuous"], "kinematic executor: motor limit, 0.5 m/s^2, "
                "data counted when uploaded (docs/execution.md)",
                f"flown against planned, {why}: the epoch plan asks for 1.41 m/s on a paper-model diagonal (one "
                "10 s epoch for 14.1 m), above the wheeled motor limit; both lose time to acceleration ramps")]


EXPERIMENTS = {
    "fleet-sizing": fleet_sizing,
    "rp-runtime": rp_runtime,
    "terrain": terrain_sizing,
    "slope-energy": slope_energy,
    "break-even": break_even,
    "execution": execution,
}


def run(only: list[str] | None = None, progress=None) -> Reproduction:
    """Run the experiments (all, or those named in ``only``); ``progress(name, done)`` before each."""
    names = list(EXPERIMENTS) if not only else only
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise InputError(f"--only: unknown experiment {unknown[0]!r} (one of {', '.join(EXPERIMENTS)})")
    result = Reproduction()
    for done, name in enumerate(names):
        if progress:
            progress(name, done)
        t0 = time.perf_counter()
        result.rows.extend(EXPERIMENTS[name]())
        result.seconds[name] = time.perf_counter() - t0
    return result


def markdown(result: Reproduction) -> str:
    """docs/paper.md: the table and how it was made."""
    lines = [
        "# The paper's evaluation, reproduced",
        "",
        "Written by `sarplan reproduce` (do not edit by hand: run it again). Each row re-runs one",
        "experiment of the paper's evaluation on the bundled examples, in the paper's epoch model",
        "(`timing: epochs`) and in continuous timing (every move its real travel time,",
        "[timing.md](timing.md)). The paper's figures are quoted from its text.",
        "",
        "| experiment | paper | sarplan, epochs | sarplan, continuous | assumptions | difference |",
        "|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        lines.append(f"| {r.experiment} | {r.paper} | {r.epochs} | {r.continuous} | {r.assumptions} | {r.difference} |")
    lines += ["", "Time per experiment on this run: " + ", ".join(f"{k} {v:.1f} s" for k, v in result.seconds.items())
              + ".", ""]
    return "\n".join(lines)
