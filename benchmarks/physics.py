"""The planner against the MuJoCo engine on the paper's three 50 m sites (docs/physics.md).

  table:     predicted vs measured moving time and motion energy, flat / A Tibidabo /
             B Montserrat, wheeled (bundled and calibrated profile) and quadruped
  figures:   both figures below
  one_robot: docs/img/physics-one-robot.png (speed, elevation, cumulative energy over time,
             flat against uneven, one wheeled robot)
  boxplots:  docs/img/physics-boxplots.png (motion energy over explored %, SEEDS seeded runs
             per terrain) and its data, docs/img/physics-boxplots.json
  redraw:    the box plots again from that JSON file (no engine runs)
  rtf:       the engine's real-time factor for 5 wheeled robots on a 50 m site

Montserrat is not reachable for the wheeled fleet at its 30 deg tilt limit: the bundled
profiles' runs there use ``max_tilt_deg: 35`` and ``max_climb_deg: 35``
(docs/terrain-experiment.md); the calibrated profile keeps the limits measured in the
engine (climb 24.0 deg, tilt 24.5 deg), and its planner keeps it off what is steeper.

Run:  .venv/bin/python benchmarks/physics.py [table] [figures] [one_robot] [boxplots] [redraw] [rtf] [--tiny]
(--tiny: one seed, one lap: a smoke run, not a measurement)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

from sarplan.mission import parse_mission
from sarplan.physics import EngineConfig, run_mission
from sarplan.physics.compare import motion_by_explored
from sarplan.profiles import bundled_profile_path

ROOT = Path(__file__).resolve().parents[1]
SITES = (("flat", "flat"), ("A: Tibidabo", "tibidabo"), ("B: Montserrat", "montserrat"))
STEEP_SITE = {"max_tilt_deg": 35.0, "max_climb_deg": 35.0}  # Montserrat: reachable only so
SEEDS = 5
ROUGHNESS_M = 0.02  # the seeded runs: 2 cm bumps on the DEM (the seed's only effect)
CALIBRATED = str(bundled_profile_path("wheeled-calibrated"))


def mission(site: str, profile: str = "wheeled", speed: float = 0.4, single: bool = False, tfs: int | None = None):
    path = ROOT / "examples" / f"paper-terrain-{site}-wheeled.yaml"
    data = yaml.safe_load(path.read_text())
    member = {"profile": profile, "speed_mps": speed}
    if site == "montserrat" and profile != CALIBRATED:  # the calibrated profile keeps its measured limits
        member["overrides"] = dict(STEEP_SITE)
    data["fleet"] = [member]
    data["speed_mps"] = speed
    if single:  # one robot exploring 75 %, no TRT cap (the paper's one-robot runs)
        data.update(tfs=1, trt_epochs=200, solver={"time_limit_s": 20})
    if tfs is not None:
        data["tfs"] = tfs
    return parse_mission(data, source=str(path), base_dir=path.parent)


def table(tiny: bool) -> None:
    pct = lambda x: "-" if x is None else f"{100 * x:+.1f} %"  # noqa: E731
    print("| robot | terrain | moves | time predicted (s) | measured (s) | error | motion energy predicted (J) | "
          "measured (J) | error | refused |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    robots = (("wheeled", "wheeled", 0.4), ("wheeled, calibrated", CALIBRATED, 0.4), ("quadruped", "quadruped", 0.7))
    for label, profile, speed in robots[1:2] if tiny else robots:
        for site_label, site in SITES[:1] if tiny else SITES:
            m = mission(site, profile, speed, single=True)
            t = run_mission(m.source, mission=m).result.totals()
            print(f"| {label} | {site_label} | {t['moves']} | {t['predicted_moving_s']:.0f} | {t['measured_moving_s']:.0f} | "
                  f"{pct(t['moving_time_error'])} | {t['predicted_motion_J']:,.0f} | {t['measured_motion_J']:,.0f} | "
                  f"{pct(t['motion_energy_error'])} | {len(t['refused'])}: {'; '.join(t['refused'])[:160]} |", flush=True)


def figures(tiny: bool) -> None:
    """Both figures."""
    one_robot(tiny)
    boxplots(tiny)


def one_robot(tiny: bool) -> None:
    """docs/img/physics-one-robot.png: speed, elevation, cumulative energy, flat against site A."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img = ROOT / "docs" / "img"
    img.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for site, colour in (("flat", "tab:red"), ("tibidabo", "tab:blue")):
        m = mission(site, CALIBRATED, single=True)
        res = run_mission(m.source, mission=m).result
        tr = res.outcomes[0].trace.arrays()
        axes[0].plot(tr["t"], tr["speed"], colour, lw=0.8, label=site)
        axes[1].plot(tr["t"], tr["z"], colour, lw=0.8)
        axes[2].plot(tr["t"], tr["motion_J"] / 1000, colour, lw=1.2)
        for t_, _ in res.outcomes[0].trace.explored:
            axes[2].plot(t_, np.interp(t_, tr["t"], tr["motion_J"]) / 1000, "|", color=colour, ms=8)
    axes[0].axhline(0.4, color="grey", ls=":", lw=0.8)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("elevation (m above\nthe site's lowest point)")
    axes[2].set_ylabel("motion energy (kJ)")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(["flat", "A: Tibidabo"])
    axes[0].set_title("One wheeled robot (calibrated profile) in the MuJoCo engine: flat against uneven\n"
                      "(marks: cells explored)")
    fig.tight_layout()
    fig.savefig(img / "physics-one-robot.png", dpi=110)
    plt.close(fig)



def boxplots(tiny: bool) -> None:
    """docs/img/physics-boxplots.png (and its data, physics-boxplots.json)."""
    img = ROOT / "docs" / "img"
    data = boxplot_data(tiny)
    write_json(img / "physics-boxplots.json", data)
    draw_boxplots(data, img / "physics-boxplots.png")


BINS = tuple(range(10, 80, 10))  # explored % at which the fleet's motion energy is read
COLOURS = ("tab:green", "tab:blue", "tab:red")  # flat, A, B


def boxplot_data(tiny: bool) -> dict:
    """Per robot and terrain, each seeded run's (explored %, cumulative motion J) at every
    exploring arrival, and what the engine refused or stopped."""
    data = {}
    for label, profile, speed in (("wheeled (calibrated)", CALIBRATED, 0.4), ("quadruped", "quadruped", 0.7)):
        data[label] = {}
        for site_label, site in SITES:
            m = mission(site, profile, speed, single=True)
            runs, refused = [], []
            for seed in range(1 if tiny else SEEDS):
                done = run_mission(m.source, mission=m, seed=seed, engine=EngineConfig(roughness_m=ROUGHNESS_M))
                area = int((~done.problem.grid.blocked).sum())  # explored % of the site, not of a best effort's goal
                runs.append([list(map(float, p)) for p in motion_by_explored(done.result, area)])
                refused += done.result.refused[:1]
            data[label][site_label] = {"runs": runs, "refused": refused}
    return data


def write_json(path: Path, data: dict) -> None:
    import json

    path.write_text(json.dumps(data, indent=0) + "\n")


def _at_bin(points: list, b: float) -> float | None:
    """Cumulative motion energy (kJ) at the first arrival that reaches ``b`` % explored."""
    for pct, joules in points:
        if pct >= b - 1e-9:
            return joules / 1000
    return None


def draw_boxplots(data: dict, path: Path) -> None:
    """Box plots of motion energy over explored %, one panel per robot, one colour per terrain;
    every run's value drawn as a dot, and where runs stopped, said so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    rng = np.random.default_rng(0)  # dot jitter only
    for ax, (label, sites) in zip(axes, data.items()):
        for k, (site_label, d) in enumerate(sites.items()):
            c = COLOURS[k]
            per_bin = [[v for v in (_at_bin(r, b) for r in d["runs"]) if v is not None] for b in BINS]
            pos = np.arange(len(BINS)) * 4 + k
            keep = [i for i, v in enumerate(per_bin) if v]
            if keep:
                ax.boxplot([per_bin[i] for i in keep], positions=pos[keep], widths=0.8, showfliers=False,
                           boxprops={"color": c}, whiskerprops={"color": c}, capprops={"color": c},
                           medianprops={"color": c, "lw": 2})
            for i in keep:
                ax.plot(pos[i] + rng.uniform(-0.25, 0.25, len(per_bin[i])), per_bin[i], ".", color=c, ms=4)
            reached = max((r[-1][0] for r in d["runs"] if r), default=0.0)
            note = f"{site_label}" + (f" (stopped at {reached:.0f} %: {_why(d['refused'][0])})" if d["refused"] else
                                      f" (no move within its limits: {reached:.0f} %, its start cell)"
                                      if reached < BINS[0] else "")
            ax.plot([], [], color=c, lw=2, marker=".", label=note)
        ax.set_xticks(np.arange(len(BINS)) * 4 + 1, [f"{b}" for b in BINS])
        ax.set_xlabel("explored area (%)")
        ax.set_ylabel("motion energy (kJ)")
        n = len(next(iter(sites.values()))["runs"])
        ax.set_title(f"{label}: {n} seeded runs per terrain ({100 * ROUGHNESS_M:g} cm bumps), MuJoCo engine")
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _why(refused: str) -> str:
    return "stalled" if "stalled" in refused else "tilt limit" if "tilt" in refused else \
        "leg refused" if "not driven" in refused else "stopped"


RTF_ROBOTS = 5
RTF_LAPS = 3  # each robot drives its row there and back this many times (--tiny: 1)


def rtf_runs(grid, profile, laps: int) -> list:
    """RTF_ROBOTS robots, robot k driving row k of the site east and back ``laps`` times, legs
    back to back (the engine's load of a fleet covering the site; no planner in the timing)."""
    from sarplan.physics.engine import DriveLeg, RobotRun

    runs = []
    step = grid.cell_size_m / 0.4
    for k in range(RTF_ROBOTS):
        row = [grid.cell_of(k, c) for c in range(grid.cols)]
        cells = [row[0]] + (row[1:] + row[-2::-1]) * laps
        legs = tuple(DriveLeg(a, b, i * step, step, False) for i, (a, b) in enumerate(zip(cells, cells[1:])))
        runs.append(RobotRun(f"wheeled-{k + 1}", profile, 0.4, cells[0], legs, profile.battery_J))
    return runs


def rtf(tiny: bool) -> None:
    """Real-time factor of the engine alone (world built, then driven) for 5 wheeled robots on site A."""
    from sarplan.grid import build_grid
    from sarplan.physics.engine import Engine
    from sarplan.profiles import load_profile

    m = mission("tibidabo")
    grid, _ = build_grid(m)
    profile = load_profile(CALIBRATED).model_copy(update={"max_tilt_deg": 60.0, "max_climb_deg": 60.0})
    t0 = time.perf_counter()
    engine = Engine(grid, rtf_runs(grid, profile, 1 if tiny else RTF_LAPS))
    built = time.perf_counter() - t0
    out = engine.run()
    wall = time.perf_counter() - t0
    sim = float(engine.data.time)
    legs = [leg for o in out for leg in o.legs]
    done = sum(leg.status == "done" for leg in legs)
    print(f"{len(out)} robots on site A ({grid.rows} x {grid.cols} cells of {grid.cell_size_m:.1f} m), {done} of "
          f"{len(legs)} legs driven: {sim:.0f} s simulated in {wall:.1f} s wall ({built:.2f} s building the world), "
          f"real-time factor {sim / wall:.0f}x{' (tiny run: not a measurement)' if tiny else ''}")


def redraw(tiny: bool) -> None:
    """The box plots again from docs/img/physics-boxplots.json (no engine runs)."""
    import json

    img = ROOT / "docs" / "img"
    draw_boxplots(json.loads((img / "physics-boxplots.json").read_text()), img / "physics-boxplots.png")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    tiny = "--tiny" in sys.argv
    for name in args or ("table", "figures", "rtf"):
        {"table": table, "figures": figures, "one_robot": one_robot, "boxplots": boxplots, "redraw": redraw,
         "rtf": rtf}[name](tiny)
