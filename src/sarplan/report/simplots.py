"""Plots of simulated runs (``sarplan simulate --out``), drawn from what the runs write: the
run summaries (summary.json) and the per-run traces (run_N.parquet).

- ``energy_figure``: motion energy the whole fleet has spent (kJ) by the time the explored
  share first reaches 10 %, 20 %, ...: one box per share over the runs, one colour per group
  (one group for a simulate run; flat against uneven terrain in docs/paper.md);
- ``coverage_figure``: explored share over time, planned against executed (every run).

``write_sim_plots(folder, runs, plan_summary)`` writes both (PNG and SVG) and returns their names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sarplan.report.plots import FORMATS, plt, save_figure

SIM_PLOTS = ("sim_energy", "sim_coverage")
SIM_PLOT_FILES = tuple(f"{p}.{f}" for p in SIM_PLOTS for f in FORMATS)
SIM_SIZE_IN = (8.0, 4.5)  # 800 x 450 px
SHARE_STEP_PERCENT = 10  # the explored shares the energy boxes are drawn at
MANY_RUNS = 20  # above this many runs the executed curves are drawn thinner and fainter
GROUP_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


@dataclass(frozen=True)
class SimRun:
    """What the plots read of one run: when each cell's data reached the base, the fleet's motion energy."""

    coverage_times_s: np.ndarray  # sorted
    energy_end_s: np.ndarray  # end of each trace row (s), sorted
    energy_J: np.ndarray  # fleet motion energy spent up to that end


def fleet_motion_energy(trace) -> tuple[np.ndarray, np.ndarray]:
    """(row end times, cumulative motion energy J) of a trace (columns time_s, robot, P_motion_W).

    Each row holds a robot's power over one tick, from its time to the robot's next row."""
    t = np.asarray(trace["time_s"], dtype=float)
    power = np.asarray(trace["P_motion_W"], dtype=float)
    robot = np.asarray(trace["robot"])
    dt = np.zeros_like(t)
    for rid in np.unique(robot):
        k = np.flatnonzero(robot == rid)
        k = k[np.argsort(t[k], kind="stable")]
        d = np.diff(t[k])
        dt[k[:-1]] = d
        dt[k[-1]] = d[-1] if d.size else 0.0
    order = np.argsort(t + dt, kind="stable")
    return (t + dt)[order], np.cumsum(power[order] * dt[order])


def load_run(folder: Path, summary: dict) -> SimRun:
    """A run of ``folder`` (its summary and run_N.parquet)."""
    import pyarrow.parquet as pq

    table = pq.read_table(Path(folder) / f"run_{summary['run']}.parquet", columns=["time_s", "robot", "P_motion_W"])
    ends, energy = fleet_motion_energy(table.to_pydict())
    return SimRun(np.sort(np.asarray(summary["coverage_times_s"], dtype=float)), ends, energy)


def basis_cells(plan_summary: dict) -> int:
    """The cells ERR is a share of (plan.json ``summary``: reachable or explorable)."""
    g = plan_summary["grid"]
    return max(1, int(g["reachable_cells"] if plan_summary["conventions"]["err_of"] == "reachable"
                      else g["explorable_cells"]))


def energy_at_shares(run: SimRun, basis: int, shares: list[int]) -> list[float | None]:
    """Fleet motion energy (J) when the explored share first reaches each share (%); None if never."""
    out = []
    for share in shares:
        need = math.ceil(share / 100 * basis - 1e-9)
        if need > run.coverage_times_s.size:
            out.append(None)
            continue
        when = run.coverage_times_s[need - 1] if need > 0 else 0.0
        k = np.searchsorted(run.energy_end_s, when + 1e-9, side="right")
        out.append(float(run.energy_J[k - 1]) if k > 0 else 0.0)
    return out


def err_share(err_fraction: float) -> int:
    """ERR as a whole percentage (rounded down: the share a run must reach)."""
    return int(math.floor(100 * err_fraction + 1e-9))


def shares_reached(groups: dict[str, list[SimRun]], basis: dict[str, int], extra: tuple[int, ...] = ()) -> list[int]:
    """The shares (every ``SHARE_STEP_PERCENT``, and ``extra`` ones such as ERR) some run of some group reaches."""
    best = max((r.coverage_times_s.size / basis[g] for g, runs in groups.items() for r in runs), default=0.0)
    every = set(range(SHARE_STEP_PERCENT, 101, SHARE_STEP_PERCENT)) | set(extra)
    return sorted(p for p in every if 0 < p <= 100 * best + 1e-9)


def energy_figure(groups: dict[str, list[SimRun]], basis: dict[str, int], title: str, err_fraction: float | None = None):
    """Box plots of the fleet's motion energy (kJ) at each explored share (and at ERR), over the runs, per group."""
    err = err_share(err_fraction) if err_fraction is not None else None
    shares = shares_reached(groups, basis, () if err is None else (err,))
    fig, ax = plt.subplots(figsize=SIM_SIZE_IN)
    n = max(len(groups), 1)
    width = 0.8 / n
    for g, (label, runs) in enumerate(groups.items()):
        per_run = [energy_at_shares(r, basis[label], shares) for r in runs]
        data = [[v[k] / 1000 for v in per_run if v[k] is not None] for k in range(len(shares))]
        pos = [k for k, d in enumerate(data) if d]
        colour = GROUP_COLOURS[g % len(GROUP_COLOURS)]
        if not pos:
            continue
        ax.boxplot([data[k] for k in pos], positions=[k + (g - (n - 1) / 2) * width for k in pos], widths=width * 0.85,
                   patch_artist=True, manage_ticks=False, boxprops={"facecolor": colour, "alpha": 0.5},
                   medianprops={"color": "black", "gid": "median"}, flierprops={"markersize": 3}, label=f"{label} ({len(runs)} runs)")
    ax.set_xticks(range(len(shares)), [f"{s} %" + ("\n(ERR)" if s == err else "") for s in shares])
    ax.set_xlim(-0.6, len(shares) - 0.4)
    ax.set_xlabel("explored share reached (data at the base station)")
    ax.set_ylabel("motion energy spent, whole fleet (kJ)")
    ax.set_ylim(bottom=0)
    ax.set_title(title, fontsize=11)
    ax.grid(alpha=0.3, axis="y")
    if groups:
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def coverage_figure(runs: list[SimRun], summaries: list[dict], basis: int, err_fraction: float, title: str,
                    basis_word: str = "explorable"):
    """Explored share over time: the plan (from the run summary) against every executed run;
    ``basis_word``: what the ``basis`` cells are (reachable or explorable)."""
    fig, ax = plt.subplots(figsize=SIM_SIZE_IN)
    s0 = summaries[0]
    many = len(runs) > MANY_RUNS
    for k, run in enumerate(runs):
        t = np.concatenate(([0.0], run.coverage_times_s))
        ax.step(t, 100 * np.arange(t.size) / basis, where="post", color="tab:orange", lw=0.7 if many else 1.2,
                alpha=0.25 if many else 0.9, zorder=3, label="executed" + (f" ({len(runs)} runs)" if len(runs) > 1
                                                                            else "") if k == 0 else None)
    at = np.asarray(s0["coverage_at_s"], dtype=float)
    ax.step(at, 100 * np.asarray(s0["coverage_planned"]) / basis, where="post", color="tab:blue", lw=3.5, alpha=0.45,
            zorder=2, label="planned")  # wide and pale, under the executed runs
    ax.axhline(100 * err_fraction, color="tab:red", ls="--", lw=1, label=f"ERR {100 * err_fraction:g} %")
    ax.axvline(s0["trt_s"], color="black", ls=":", lw=1, label=f"TRT {s0['trt_s']:g} s")
    ends = [float(r.coverage_times_s[-1]) for r in runs if r.coverage_times_s.size]
    ax.set_xlim(0, max([s0["trt_s"], float(at[-1])] + ends) * 1.03)
    ax.set_ylim(0, 100)
    ax.set_xlabel("time from the mission start (s)")
    ax.set_ylabel(f"explored (% of {basis_word} cells)")
    ax.set_title(title, fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def write_sim_plots(folder: Path | str, summaries: list[dict], plan_summary: dict) -> list[str]:
    """sim_energy and sim_coverage (PNG and SVG) of the runs written into ``folder``; their names.

    ``plan_summary``: the flown plan file's ``summary`` (mission name, ERR, its basis). Failed
    runs are left out; with none left nothing is drawn."""
    folder = Path(folder)
    ok = [s for s in summaries if "error" not in s]
    if not ok:
        return []
    runs = [load_run(folder, s) for s in ok]
    basis = basis_cells(plan_summary)
    name = plan_summary["mission"]
    names = save_figure(energy_figure({name: runs}, {name: basis},
                                      f"{name}: motion energy by explored share, over {len(runs)} runs",
                                      plan_summary["err_fraction"]),
                        folder, "sim_energy")
    names += save_figure(coverage_figure(runs, ok, basis, plan_summary["err_fraction"],
                                         f"{name}: explored share, planned against executed",
                                         plan_summary["conventions"]["err_of"]), folder, "sim_coverage")
    return names


__all__ = ["SIM_PLOT_FILES", "SimRun", "coverage_figure", "energy_figure", "fleet_motion_energy",
           "write_sim_plots"]
