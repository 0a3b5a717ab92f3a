"""``sarplan reproduce``: re-run the paper's evaluation that sarplan can run, and write docs/paper.md.

Every experiment is a small function that plans (and, where it applies, simulates) the
bundled examples and returns rows of one table: the paper's figure, sarplan's in the
paper's epoch model, sarplan's in continuous timing, the assumptions, and a sentence on
the difference; it also draws its pictures (``Figures``: PNGs in docs/figures, linked
from the page). Nothing here is typed in from the paper but the paper's own figures,
which are quoted beside sarplan's to be compared.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sarplan.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
FIGURES_DIR = "figures"  # the pictures go here, beside the page written
SIM_RUNS = 8  # seeded executor runs per terrain for the motion-energy boxes
SIM_SEED = 0  # seed of the first of them


@dataclass(frozen=True)
class Row:
    """One line of the table in docs/paper.md."""

    experiment: str
    paper: str
    epochs: str
    continuous: str
    assumptions: str
    difference: str


@dataclass(frozen=True)
class Picture:
    """A figure written for the page: the experiment, the PNG and what it shows."""

    experiment: str
    path: Path
    caption: str


@dataclass
class Figures:
    """Where the experiments' pictures go (PNG, ``folder``); with no folder they are not drawn."""

    folder: Path | None = None
    experiment: str = ""
    written: list[Picture] = field(default_factory=list)

    @property
    def wanted(self) -> bool:
        return self.folder is not None

    def add(self, fig, stem: str, caption: str) -> None:
        """Write ``fig`` as ``stem``.png and remember it with its caption."""
        from sarplan.report.plots import DPI, plt

        if self.folder is None:
            plt.close(fig)
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{stem}.png"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        self.written.append(Picture(self.experiment, path, caption))


@dataclass
class Reproduction:
    """What ``reproduce`` found: the rows, the figures written and the time each experiment took."""

    rows: list[Row] = field(default_factory=list)
    figures: list[Picture] = field(default_factory=list)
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


def _coverage(figs: Figures, result, stem: str, caption: str) -> None:
    """The coverage plot of a run (every fleet size tried with a plan)."""
    if figs.wanted:
        from sarplan.report.plots import coverage_figure
        from sarplan.report.samples import run_view

        figs.add(coverage_figure(run_view(result)), stem, caption)


def fleet_sizing(figs: Figures = Figures()) -> list[Row]:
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
        co, r_co = _answer(_example(name, "continuous"))
        for timing, r in (("epochs", r_ep), ("continuous", r_co)):
            _coverage(figs, r, f"coverage-{name}-{timing}", f"{label}, {timing} timing: explored area over time "
                      f"(the paper's \"Percentage of Explored Area per Time Epoch\")")
        agrees = _robots(r_ep) == paper_robots
        rows.append(Row(label, paper, ep, co, "bundled example; robots at 1 m/s; idle power charged every epoch",
                        ("epochs as the paper; continuous: " if agrees else "") + why[name]))
    return rows


def rp_runtime(figs: Figures = Figures(), time_limit_s: float = 120.0) -> list[Row]:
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


def terrain_sizing(figs: Figures = Figures()) -> list[Row]:
    """The paper's Uneven Terrain Evaluation: 5 wheeled robots, flat against uneven terrain."""
    sites = (("terrain: flat", "flat", "3 robots"), ("terrain: uneven A (Tibidabo)", "tibidabo", "5 robots"),
             ("terrain: uneven B (Montserrat)", "montserrat", "5 robots"))
    found = {}
    for _, site, _ in sites:
        name = f"paper-terrain-{site}-wheeled"
        found[site] = {t: _answer(_example(name, t)) for t in ("epochs", "continuous")}
        r = found[site]["epochs"][1]
        _coverage(figs, r, f"coverage-{name}", f"{site}: five wheeled robots available, epoch timing: explored area "
                  "over time (the paper's flat against uneven terrain figure)")
        if figs.wanted and site == "tibidabo" and r.chosen is not None and r.chosen.outcome.plan is not None:
            from sarplan.report.plots import map_figure
            from sarplan.report.samples import run_view

            figs.add(map_figure(run_view(r)), f"map-{name}", "uneven site A (Tibidabo), epoch timing: the paths over "
                     "the terrain, cells tinted by the time they are explored")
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


def slope_energy(figs: Figures = Figures()) -> list[Row]:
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
                e = r.chosen
                per_site[site] = motion_energy(e.problem, e.outcome.plan) if e and e.outcome.plan else None
                if figs.wanted and timing == "epochs" and site != "montserrat" and r.chosen is not None:
                    from dataclasses import replace

                    from sarplan.report.plots import curves_figure
                    from sarplan.report.samples import run_view

                    view = run_view(r)  # titled by what it shows, not by the example it was changed from
                    view = replace(view, summary={**view.summary, "mission": f"one {robot} robot, {site} ground"})
                    figs.add(curves_figure(view), f"robot-{robot}-{site}",
                             f"one {robot} robot on {site} ground (epoch timing): speed, elevation, energy and battery "
                             "over time (the paper's single-robot terrain figure)")
            flat = per_site["flat"]
            worst = max(v for k, v in per_site.items() if k != "flat" and v is not None)
            figures[timing] = f"+{100 * (worst / flat - 1):.0f} % (+{(worst - flat) / 1000:.2f} kJ)"
        rows.append(Row(f"motion energy on uneven ground, one {robot} robot (worst site)", paper, figures["epochs"],
                        figures["continuous"], "75 % of each 50 m window; slope models of docs/profiles.md",
                        "the paper's sites are not published; ours are real DEM windows (site B the steeper)"))
    return rows


def break_even(figs: Figures = Figures()) -> list[Row]:
    """The quadruped's idle break-even between standing and lying, from its profile's figures."""
    from sarplan.execution.model import pose_of
    from sarplan.profiles import load_profile

    pose = pose_of(load_profile("quadruped"))
    got = "-" if pose is None else f"{pose.break_even_s:.2f} s"
    return [Row("quadruped: lie down when idle longer than", "2.14 s", got, got,
                "idle up / down, flexing up / down (paper's table) and a 1 s pose change",
                "computed from the profile's figures, not typed in")]


def execution(figs: Figures = Figures()) -> list[Row]:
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
                "10 s epoch for 14.1 m), above the wheeled motor limit; both lose time to acceleration ramps")] + \
        execution_terrain(figs)


def _simulate(name: str, runs: int, folder: Path):
    """Plan the bundled example ``name`` and fly its plan ``runs`` times (seeded, with the default
    run-to-run variation) as ``sarplan simulate`` does: (run summaries, runs read back, plan summary)."""
    import json

    from sarplan.execution.batch import SimJob, run_many
    from sarplan.fleet import plan_mission
    from sarplan.report import plan_document
    from sarplan.report.simplots import load_run

    result = plan_mission(_example(name))
    doc = plan_document(result)
    if doc["plan"] is None:
        return [], [], doc["summary"]
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps(doc)
    jobs = [SimJob(str(EXAMPLES / f"{name}.yaml"), text, None, SIM_SEED + i, i, False, str(folder)) for i in range(runs)]
    summaries = [s for s in run_many(jobs) if "error" not in s]
    return summaries, [load_run(folder, s) for s in summaries], doc["summary"]


def _median_energy_at_err(runs, summary) -> float | None:
    """Median over runs of the fleet's motion energy (J) when ERR is met."""
    from sarplan.report.simplots import basis_cells, energy_at_shares, err_share

    basis = basis_cells(summary)
    share = err_share(summary["err_fraction"])
    got = [v for r in runs for v in energy_at_shares(r, basis, [share]) if v is not None]
    return float(np.median(got)) if got else None


def execution_terrain(figs: Figures = Figures(), runs: int = SIM_RUNS) -> list[Row]:
    """Flat against uneven terrain flown in the executor, seeded runs with variation: the fleet's
    motion energy by explored share (box plots over runs) and planned against executed coverage."""
    import tempfile

    from sarplan.report.simplots import basis_cells, coverage_figure, energy_figure

    sites = {"flat": "paper-terrain-flat-wheeled", "uneven A (Tibidabo)": "paper-terrain-tibidabo-wheeled"}
    flown = {}
    with tempfile.TemporaryDirectory(prefix="sarplan-reproduce-") as tmp:
        for label, name in sites.items():
            flown[label] = _simulate(name, runs, Path(tmp) / name)
    if figs.wanted and all(f[1] for f in flown.values()):
        figs.add(energy_figure({k: f[1] for k, f in flown.items()}, {k: basis_cells(f[2]) for k, f in flown.items()},
                               f"motion energy by explored share, flat against uneven, {runs} runs each",
                               next(iter(flown.values()))[2]["err_fraction"]),
                 "sim-energy-flat-uneven", f"flat against uneven terrain, the planned fleet flown {runs} times each "
                 "(executor, seeded variation): the fleet's motion energy when the explored share (data at the base) "
                 "first reaches each 10 %: box plots over the runs")
        for label, (summaries, done, s) in flown.items():
            name = sites[label]
            figs.add(coverage_figure(done, summaries, basis_cells(s), s["err_fraction"],
                                     f"{label}: explored share, planned against executed", s["conventions"]["err_of"]),
                     f"sim-coverage-{name}", f"{label}: the plan's explored share against each of the {runs} runs "
                     "flown in the executor")
    cells = {}
    for label, (summaries, done, s) in flown.items():
        e = _median_energy_at_err(done, s)
        finish = [x["completion_s"] for x in summaries if x["completion_s"] is not None]
        cells[label] = ("no plan" if not summaries else
                        f"{s['fleet_size']} robots: ERR met in {len(finish)} of {len(summaries)} runs, median "
                        f"{np.median(finish):.0f} s; motion energy at ERR {e / 1000:.2f} kJ (median)"
                        if finish and e is not None else f"ERR not met in {len(summaries)} runs")
    return [Row(f"flat against uneven terrain flown, {runs} seeded runs each (executor)",
                "similar explored-area trend on both terrains; uneven costs more energy and time (Gazebo)",
                "; ".join(f"{k}: {v}" for k, v in cells.items()), "-",
                "the epoch-timing plans of the terrain rows, flown with the default run-to-run variation of speed, "
                "power and friction (docs/execution.md)",
                "box plots in the figures below; the paper's Gazebo numbers per run are not published")]


PHYSICS_SITES = ("flat", "tibidabo", "montserrat")  # the paper's flat site and its uneven sites A and B
STEEP_SITE_TILT_DEG = 35.0  # site B is reachable only with this tilt limit (docs/physics.md)


def _physics_member(profile: str, speed: float, site: str, calibrated: bool) -> dict:
    """One robot of the physics check; on site B an uncalibrated robot's tilt limit raised (a
    calibrated one keeps the limits measured in the engine)."""
    member = {"profile": profile, "speed_mps": speed}
    if site == "montserrat" and not calibrated:
        member["overrides"] = {"max_tilt_deg": STEEP_SITE_TILT_DEG, "max_climb_deg": STEEP_SITE_TILT_DEG}
    return member


def physics_check(figs: Figures = Figures()) -> list[Row]:
    """The planner's moving time and motion energy against the MuJoCo engine: one robot exploring
    75 % of each site, as `sarplan physics` drives it (epoch plans)."""
    from sarplan.physics import run_mission
    from sarplan.profiles import bundled_profile_path

    pct = lambda x: "-" if x is None else f"{100 * x:+.1f} %"  # noqa: E731
    rows = []
    for label, profile, speed in (("wheeled robot, calibrated profile", str(bundled_profile_path("wheeled-calibrated")),
                                   0.4), ("quadruped (terrain-following body)", "quadruped", 0.7)):
        cells = []
        for site in PHYSICS_SITES:
            member = _physics_member(profile, speed, site, calibrated=profile != "quadruped")
            m = _example(f"paper-terrain-{site}-wheeled", "epochs", tfs=1, trt_epochs=200, fleet=[member],
                         speed_mps=speed, solver={"time_limit_s": 20})
            t = run_mission(m.source, mission=m).result.totals()
            if t["refused"]:
                cells.append(f"{site}: stopped after {t['moves']} moves ({t['refused'][0]})")
            elif not t["moves"]:
                cells.append(f"{site}: no move within the robot's limits (the planner keeps it off)")
            else:
                cells.append(f"{site}: time {pct(t['moving_time_error'])}, energy {pct(t['motion_energy_error'])}")
        rows.append(Row(f"planner against physics (MuJoCo), {label}", "- (Gazebo; per-move errors not reported)",
                        "; ".join(cells), "not run (the engine drives the epoch plans)",
                        "error = (engine - planner) / planner, moving legs only; docs/physics.md",
                        "goal within 5 %; the calibrated wheeled profile charges starting and stopping, "
                        "not turning on the spot"))
    return rows


EXPERIMENTS = {
    "fleet-sizing": fleet_sizing,
    "rp-runtime": rp_runtime,
    "terrain": terrain_sizing,
    "slope-energy": slope_energy,
    "break-even": break_even,
    "execution": execution,
    "physics": physics_check,
}


def run(only: list[str] | None = None, progress=None, figures_dir: Path | None = None) -> Reproduction:
    """Run the experiments (all, or those named in ``only``); ``progress(name, done)`` before each.

    With ``figures_dir`` each experiment also writes its pictures there (PNG)."""
    names = list(EXPERIMENTS) if not only else only
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise InputError(f"--only: unknown experiment {unknown[0]!r} (one of {', '.join(EXPERIMENTS)})")
    result = Reproduction()
    figs = Figures(Path(figures_dir) if figures_dir is not None else None)
    for done, name in enumerate(names):
        if progress:
            progress(name, done)
        t0 = time.perf_counter()
        figs.experiment = name
        result.rows.extend(EXPERIMENTS[name](figs))
        result.seconds[name] = time.perf_counter() - t0
    result.figures = list(figs.written)
    return result


def markdown(result: Reproduction, page_dir: Path | None = None) -> str:
    """docs/paper.md: the table, the figures (linked relative to ``page_dir``, the page's folder)
    and how it was made."""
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
    lines += _figure_lines(result, page_dir)
    lines += ["", "Time per experiment on this run: " + ", ".join(f"{k} {v:.1f} s" for k, v in result.seconds.items())
              + ".", ""]
    return "\n".join(lines)


def _figure_lines(result: Reproduction, page_dir: Path | None) -> list[str]:
    """The figures section: per experiment, each picture with its caption."""
    if not result.figures:
        return []
    lines = ["", "## Figures", "", "Drawn by the same run (PNG; the plots of docs/reports.md)."]
    for name in dict.fromkeys(p.experiment for p in result.figures):
        lines += ["", f"### {name}"]
        for p in (p for p in result.figures if p.experiment == name):
            link = p.path.relative_to(page_dir).as_posix() if page_dir is not None and p.path.is_relative_to(page_dir) \
                else p.path.as_posix()
            lines += ["", f"![{p.path.stem}]({link})", "", f"*{p.caption[0].upper()}{p.caption[1:]}.*"]
    return lines
