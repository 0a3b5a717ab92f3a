"""The ``sarplan`` command line: plan, validate, report, terrain, profiles.

Bad input (mission, profile, plan or terrain files) prints one clear message per
problem, naming the file and the field, and exits with code 2; no traceback. Exit codes
(docs/cli.md): 0 answered / valid, 1 plan invalid, 2 bad input, 3 goal not met,
70 internal error (a bug), 130 interrupted.
"""

from __future__ import annotations

import _signal  # the C module: no imports before the handler is in place
import os
import sys

_sigint_seen = []  # set by the handler: an error that follows a Ctrl-C is the Ctrl-C


def _on_sigint(signum, frame) -> None:
    """Ctrl-C once the CLI runs: remember it, and raise KeyboardInterrupt so cleanups run."""
    _sigint_seen.append(signum)
    raise KeyboardInterrupt


def _interrupted(signum=None, frame=None) -> None:
    """Ctrl-C: say so and end the process at once with 130 (no traceback, outputs untouched).

    ``os._exit``: a solver thread left running in C++ must not be waited for or torn down.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        os.write(2, b"interrupted\n")
    finally:
        os._exit(130)


# The CLI is starting (``python -m sarplan.cli`` or the ``sarplan`` script): a Ctrl-C during
# the imports below ends it quietly too; ``main`` then turns Ctrl-C into KeyboardInterrupt.
if __name__ == "__main__" or os.path.basename(sys.argv[0]) == "sarplan":
    _signal.signal(_signal.SIGINT, _interrupted)

import json  # noqa: E402
import signal  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Optional  # noqa: E402

import typer  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from sarplan.display import markup_safe, printable  # noqa: E402
from sarplan.errors import InputError  # noqa: E402
from sarplan.limits import MAX_SIM_RUNS, MAX_TIME_LIMIT_S, MAX_WORK_LIMIT, MIN_TIME_LIMIT_S  # noqa: E402

EXIT_OK = 0  # plan: a fleet <= TFS meets ERR within TRT; validate: the plan is valid and meets the goal
EXIT_INVALID = 1  # validate: the plan is invalid for the mission (a false claim, an illegal route, another mission)
EXIT_INPUT = 2  # bad input: a file or an option cannot be used (one line per problem)
EXIT_NOT_MET = 3  # plan: no fleet <= TFS meets ERR within TRT; validate: valid, but ERR (or TRT) not met
EXIT_INTERNAL = 70  # internal error: a bug in sarplan (EX_SOFTWARE); SARPLAN_DEBUG=1 shows the traceback
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT)
MAX_LINES = 20  # validate lists at most this many problems, then counts the rest

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Mission planner for multi-robot search and rescue.")
out = Console(highlight=False, emoji=False, width=None if sys.stdout.isatty() else 150)
err = Console(stderr=True, highlight=False, emoji=False, soft_wrap=True)
_u = markup_safe  # every piece of user text (names, paths, notes, reasons) goes through it
PROGRESS_EVERY_S = 2.0  # least time between two progress lines of one solve
HEARTBEAT_S = 10.0  # a line at least this often while a run is busy


def _fmt(v, nd=1):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


@app.command()
def plan(
    mission_file: Path = typer.Argument(..., help="mission YAML file"),
    out_dir: Optional[str] = typer.Option(None, "--out", help="folder for plan.json, paths.csv, coverage.csv"),
    as_json: bool = typer.Option(False, "--json", help="print the answer as one JSON object on stdout, nothing else"),
    time_limit: Optional[float] = typer.Option(
        None, "--time-limit",
        help="wall-clock seconds for the whole run (overrides solver.time_limit_s): each fleet size may use half of "
             "what is left, the whole fleet three quarters, the best efforts the rest; see docs/cli.md"),
    work_limit: Optional[int] = typer.Option(
        None, "--work-limit",
        help="deterministic mode: steps of work per search instead of the wall clock, so the same mission gives "
             "the same plan on any machine (overrides solver.work_limit; --time-limit stays a safety cap)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress lines on stderr"),
    # ---- execution: fleet size under uncertainty (docs/execution.md) ----
    robust: Optional[float] = typer.Option(
        None, "--robust", help="also the least fleet meeting ERR within TRT in at least this %% of --runs seeded "
                               "simulated runs with the mission's fault rates (faults: block)"),
    runs: int = typer.Option(20, "--runs", help="with --robust: seeded runs per fleet size"),
    seed: int = typer.Option(0, "--seed", help="with --robust: seed of the first run (run i uses seed + i)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="with --robust: a Dask scheduler to run on"),
    # ---- end execution ----
) -> None:
    """Find the minimum fleet meeting ERR within TRT, and its plan."""
    from dataclasses import replace

    from sarplan.fleet import options_of, plan_mission
    from sarplan.mission import load_mission
    from sarplan.report import return_facts, summary, write_outputs

    _check_time_limit(time_limit)
    _check_robust(robust, runs)
    mission = load_mission(mission_file)
    options = options_of(mission)
    if time_limit is not None:
        options = replace(options, time_limit_s=time_limit)
    if work_limit is not None:
        if not 1 <= work_limit <= MAX_WORK_LIMIT:
            raise InputError(f"--work-limit: {work_limit} is not a number of steps from 1 to {MAX_WORK_LIMIT:,}")
        options = replace(options, work_limit=work_limit)

    out_path, created = _prepare_out_dir(out_dir) if out_dir is not None else (None, [])
    try:
        with _Progress(quiet, mission.step_s if mission.continuous else None) as shown:
            result = plan_mission(mission, options, progress=shown.size_done, solve_progress=shown.solving)
        s = summary(result)
        written = write_outputs(result, out_path) if out_path is not None else []
        robust_result = _robust(mission_file, result, options, robust, runs, seed, scheduler, quiet)
    except BaseException:
        _remove_empty(created)
        raise
    if robust_result is not None:
        s["robust"] = robust_result.as_dict()
    # ---- plan --json: the return facts the return lines print (docs/cli.md) ----
    facts = return_facts(result)
    if facts is not None:
        s["return"] = facts
    # ---- end plan --json return facts ----
    if as_json:
        sys.stdout.write(json.dumps(s) + "\n")
    else:
        _print_summary(s, written)
        _print_return(result, facts)
        if robust_result is not None:
            _print_robust(s["robust"], s)
    if not result.feasible or (robust_result is not None and robust_result.fleet_size is None):
        raise typer.Exit(EXIT_NOT_MET)


# --- return to base (docs/return.md)
def _clock(t0, seconds: float) -> str:
    """' (18:40)': the wall-clock time ``seconds`` after the mission's ``start_time`` ('' without one)."""
    if t0 is None:
        return ""
    from datetime import timedelta

    t = t0 + timedelta(seconds=seconds)
    return f" ({t:%H:%M}{'' if t.date() == t0.date() else f' on {t:%Y-%m-%d}'})"


TOO_LATE = "(too late to be back by TRT with the reserve)"  # a point of no return past its latest departure


def _print_return(result, facts: dict | None) -> None:
    """Return plans: when the robots are back, the charge they keep, and where each turns for home
    (``facts`` from ``report.return_facts``, which ``--json`` prints as its ``return`` object)."""
    if facts is None:
        return
    p = result.chosen.problem
    t0 = result.mission.spec.start_time
    swaps = facts["swap_count"]
    out.print(f"Back at a depot by {p.span(facts['end_epochs'])}{_clock(t0, facts['end_s'])} "
              f"(TRT {p.span(p.trt_epochs)}{_clock(t0, p.trt_epochs * p.epoch_s)}) with "
              f">= {facts['min_charge_percent']:.0f} % charge" + (f", after {swaps} battery swap(s)" if swaps else ""))
    for r in facts["robots"]:
        turns = "; ".join(f"{p.span(n['epoch'])} in cell {n['cell_rc']} "
                          + (TOO_LATE if n["too_late"] else f"(leave by {p.span(n['latest_epoch'])})")
                          for n in r["no_return"])
        out.print(f"  {_u(r['robot_id'])}: turns for home at {turns}")


# ---- execution: plan --robust (docs/execution.md) ----
def _check_robust(robust: float | None, runs: int) -> None:
    """InputError unless --robust is a share in (0, 100] and --runs a count of runs."""
    if robust is None:
        return
    if not 0 < robust <= 100:  # NaN compares false: refused too
        raise InputError(f"--robust: {printable(robust)} is not a percentage of runs above 0 and at most 100")
    _check_runs(runs)


def _check_runs(runs: int) -> None:
    """InputError unless --runs is a count of seeded runs in the accepted range."""
    if not 1 <= runs <= MAX_SIM_RUNS:
        raise InputError(f"--runs: {runs} is not a number of runs from 1 to {MAX_SIM_RUNS:,}")


def _robust(mission_file: Path, result, options, robust, runs: int, seed: int, scheduler, quiet: bool):
    """The robust fleet (``execution.robust``), or None without --robust."""
    if robust is None:
        return None
    from sarplan.execution.robust import robust_fleet

    if not quiet:
        err.print(f"  robust fleet: {runs} seeded runs per fleet size, from the nominal answer up", markup=False)
    return robust_fleet(str(mission_file), result, options, robust, runs, seed, scheduler)


def _print_robust(r: dict, s: dict) -> None:
    if r["note"]:
        out.print(f"note: {_u(r['note'])}")
    for e in r["sizes"]:
        if e["p_meets_trt"] is None:
            out.print(f"  {e['fleet_size']} robots: {_u(e['note'])}")
            continue
        crashed = f", {len(e['failed_runs'])} runs crashed (counted as failed)" if e["failed_runs"] else ""
        out.print(f"  {e['fleet_size']} robots (planned {e['planned_s']:.1f} s): ERR within TRT in "
                  f"{100 * e['p_meets_trt']:.0f} % of {r['runs']} runs, ERR at all in {100 * e['p_meets_err']:.0f} %"
                  f"{crashed}")
    if r["fleet_size"] is None:
        out.print(f"[bold red]Robust:[/bold red] {_u(r['reason'])}")
        return
    nominal = "-" if s["fleet_size"] is None else s["fleet_size"]
    out.print(f"[bold green]Robust:[/bold green] {r['fleet_size']} robot(s) ({_u(', '.join(r['robots']))}) meet ERR "
              f"within TRT in at least {r['percent']:g} % of {r['runs']} seeded runs with the mission's fault rates "
              f"(nominal answer: {nominal})")
# ---- end execution ----


class _Progress:
    """Progress lines on stderr: each fleet size as it ends, a solve's incumbent and bound at
    most every ``PROGRESS_EVERY_S``, and a heartbeat every ``HEARTBEAT_S`` while a step (a
    bound, a MILP) runs without reporting; nothing with ``--quiet``."""

    def __init__(self, quiet: bool, step_s: float | None = None):
        """``step_s``: the planning step in seconds where times read as seconds (continuous timing)."""
        self.quiet, self.k, self.t0, self.step_s = quiet, 1, time.perf_counter(), step_s
        self.last_line, self.last_solve, self.incumbent, self.bound = self.t0, 0.0, None, None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def __enter__(self) -> "_Progress":
        if not self.quiet:
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()

    def _line(self, text: str) -> None:
        self.last_line = time.perf_counter()
        err.print(text, markup=False)

    def size_done(self, k: int, outcome, robots=None) -> None:
        """A fleet size (of the composition search: one composition, its ``robots``) has ended."""
        self.k, self.incumbent, self.bound, self.last_solve = k + 1, None, None, 0.0
        if not self.quiet:
            which = f" ({', '.join(robots)})" if robots else ""
            self._line(f"  fleet size {k}{which}: {outcome.status.value} ({outcome.solve_time_s:.2f} s, {outcome.method})")

    def _time(self, steps) -> str:
        """A count of planning steps as the mission reads times: seconds, or epochs."""
        if steps is None:
            return "-"
        return f"{steps * self.step_s:.1f} s" if self.step_s is not None else f"{steps} epochs"

    def solving(self, k: int, elapsed: float, incumbent, bound) -> None:
        """A solve reports its incumbent (planning steps or None) and proven bound."""
        self.k, self.incumbent, self.bound = k, incumbent, bound
        if self.quiet or elapsed - self.last_solve < PROGRESS_EVERY_S:
            return
        self.last_solve = elapsed
        gap = "-" if incumbent is None else f"{100 * max(0, incumbent - bound) / incumbent:.1f} %"
        self._line(f"    k={k} {elapsed:5.0f} s  incumbent {self._time(incumbent)}  bound {self._time(bound)}  gap {gap}")

    def _beat(self) -> None:
        while not self._stop.wait(1.0):
            now = time.perf_counter()
            if now - self.last_line >= HEARTBEAT_S:
                self._line(self._heartbeat(now - self.t0))

    def _heartbeat(self, elapsed: float) -> str:
        """What is running: a solve that has reported, or work between fleet sizes (bounds, outputs)."""
        if self.incumbent is None and self.bound is None:
            done = f" (fleet size {self.k - 1} done)" if self.k > 1 else ""
            return f"    still working, {elapsed:.0f} s into the run{done}"
        return (f"    fleet size {self.k}: still solving, {elapsed:.0f} s into the run "
                f"(incumbent {self._time(self.incumbent)}, bound {self._time(self.bound)})")


def _check_time_limit(time_limit: float | None) -> None:
    """InputError unless ``--time-limit`` is a finite number of seconds in the accepted range."""
    if time_limit is None:
        return
    if not MIN_TIME_LIMIT_S <= time_limit <= MAX_TIME_LIMIT_S:  # NaN compares false: refused too
        raise InputError(
            f"--time-limit: {printable(time_limit)} is not a number of seconds from {MIN_TIME_LIMIT_S:g} to "
            f"{MAX_TIME_LIMIT_S:g}"
        )


def _prepare_out_dir(value: str) -> tuple[Path, list[Path]]:
    """The ``--out`` folder, created and proven writable before any solving; the folders it created."""
    if not value.strip():
        raise InputError("--out: the folder name is empty (give a folder, e.g. --out results)")
    path = Path(value)
    missing: list[Path] = []
    try:
        if path.exists() and not path.is_dir():
            raise InputError(f"--out: {path} exists and is not a folder")
        missing = [p for p in [path, *path.parents] if not p.exists()][::-1]
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path, prefix=".sarplan-write-test-"):
            pass
    except OSError as exc:
        _remove_empty(missing)
        raise InputError(f"--out: cannot write into {path}: {exc.strerror or exc}") from None
    return path, missing


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders ``--out`` created (deepest first) if they are still empty."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:
            pass


def _when(s: dict, steps: int | None, seconds: float | None) -> str:
    """A mission time as the mission's timing reads it: '7 epochs = 70 s' or '1234.5 s'."""
    if steps is None:
        return "-"
    return f"{seconds:.1f} s" if s["timing"] == "continuous" else f"{steps} epochs = {seconds:g} s"


def _print_summary(s: dict, written: list[Path]) -> None:
    g = s["grid"]
    cont = s["timing"] == "continuous"
    trt = f"TRT {s['trt_s']:g} s (continuous timing, step {s['step_s']:.3g} s)" if cont else \
        f"TRT {s['trt_epochs']} epochs ({s['trt_s']:g} s)"
    out.print(
        f"[bold]{_u(s['mission'])}[/bold]: {g['rows']} x {g['cols']} cells of {g['cell_size_m']:g} m, "
        f"{g['explorable_cells']} explorable ({g['blocked_cells']} blocked, {g['reachable_cells']} reachable), "
        f"ERR {100 * s['err_fraction']:g} % "
        f"= {g['required_cells']} cells, {trt}, TFS {s['tfs']}"
    )
    _print_composition(s)  # fleet composition: the robots to send, then the table of compositions
    t = Table(title="fleet sizes tried")
    for col in ("robots", "status", "epochs", "time (s)", "explored", "bound" + (" (s)" if cont else ""), "gap",
                "energy per robot (kJ)", "solve (s)", "method"):
        if cont and col == "epochs":
            continue
        t.add_column(col, justify="left" if col in ("status", "method") else "right")
    for e in s["per_fleet_size"]:
        energy = ", ".join(f"{x / 1000:.1f}" for x in e["energy_J"]) if e["energy_J"] else "-"
        t.add_row(
            str(e["fleet_size"]),
            _u(e["status"]) + ("" if e["meets_trt"] or e["mission_epochs"] is None else " > TRT"),
            *([] if cont else [_fmt(e["mission_epochs"])]),
            _fmt(e["mission_time_s"], 1 if cont else 0),
            "-" if e["explored_fraction"] is None else f"{100 * e['explored_fraction']:.1f} %",
            _fmt(e["lower_bound_s"], 1) if cont else _fmt(e["lower_bound_epochs"]),
            "-" if e["gap"] is None else f"{100 * e['gap']:.1f} %",
            energy,
            _fmt(e["solve_time_s"], 2),
            _u(e["method"]),
        )
    out.print(t)
    if s["feasible"]:
        sent = _u(", ".join(s["robots"]))
        out.print(
            f"[bold green]Answer:[/bold green] {s['fleet_size']} robot(s) ({sent}) explore "
            f"{100 * s['explored_fraction']:.1f} % (>= {100 * s['err_fraction']:g} %) in "
            f"{_when(s, s['mission_epochs'], s['mission_time_s'])} (<= TRT {s['trt_s']:g} s); status {_u(s['status'])}"
            + ("" if s["status"] == "optimal" or s["gap_s"] is None else f", within {s['gap_s']:.1f} s of the bound")
            + ("" if s["minimal_fleet_proven"] else " (fewer robots not proven impossible)")
        )
    else:
        if s["verdict"] == "infeasible":
            out.print(f"[bold red]Not reachable[/bold red] with {s['tfs']} robots: {_u(s['reason'])}")
        else:  # the reason begins "undecided with N robots: ..."
            why = _u(s["reason"])
            why = why[len("undecided"):] if why.startswith("undecided") else f": {why}"
            out.print(f"[bold yellow]Undecided[/bold yellow]{why}")
        be = s.get("best_effort")
        if be:
            late = _late(be, s["trt_s"])
            out.print(f"Best with {be['fleet_size']} robots: ERR met in {_when(s, be['mission_epochs'], be['mission_time_s'])}"
                      f"{late}, status {be['status']}"
                      + (" (the least mission time, beyond the TRT)" if late and be["status"] == "optimal" else ""))
        mc = s.get("max_coverage")
        if mc:
            bound = "" if mc["bound_cells"] is None else f"; no plan explores more than {mc['bound_cells']} cells by TRT"
            if mc["fleet_size"] is None:  # no covering plan was found: only the bound is known
                out.print(f"Most by TRT with {s['tfs']} robots: no plan found{bound}")
            else:
                out.print(f"Most by TRT with {s['tfs']} robots: {mc['explored_cells']} cells "
                          f"({100 * mc['explored_fraction_by_trt']:.1f} %){bound}")
    for note in s.get("notes", []):
        out.print(f"note: {_u(note)}")
    _print_written(written)


# --- fleet composition: the commander's answer (summary.composition) ---
def _print_composition(s: dict) -> None:
    """'send wheeled-1, quadruped-1; ...' and the table of the compositions tried (docs/fleet.md)."""
    c = s.get("composition")
    if c is None:
        return
    reserve = s["tfs"] - len(s["robots"])
    if s["feasible"]:
        out.print(f"[bold]send {_u(', '.join(s['robots']))}[/bold]; ERR {100 * s['err_fraction']:g} % in "
                  f"{_when(s, s['mission_epochs'], s['mission_time_s'])} (<= TRT {s['trt_s']:g} s), "
                  f"{reserve} robot(s) in reserve" + ("" if c["minimal_proven"] else
                                                     " (fewer robots not proven impossible)"))
    else:
        out.print(f"[bold red]no composition of the {s['tfs']} robots meets ERR within TRT[/bold red]"
                  + ("" if c["minimal_proven"] else " (some undecided)"))
    t = Table(title=f"compositions (least robots, then {c['prefer']}; * on the Pareto front)")
    for col in ("robots", "sent", "status", "time (s)", "energy (kJ)", "cost", "reserve"):
        t.add_column(col, justify="left" if col in ("sent", "status") else "right")
    for r in c["rows"]:
        t.add_row(str(len(r["robots"])), _u(_composition_label(r["robots"], c["classes"])),
                  _u(r["status"]) + (" *" if r["pareto"] else ""), _fmt(r["mission_time_s"], 1),
                  "-" if r["energy_J"] is None else f"{r['energy_J'] / 1000:.1f}", f"{r['cost']:g}", str(r["reserve"]))
    out.print(t)
    out.print(f"{c['compositions']} compositions: {c['solved']} solved ({c['undecided']} of them undecided), "
              f"{c['ruled_out_by_bound']} ruled out by the bound ({c['bounds']} bounds computed), {c['not_needed']} not "
              f"needed (contain a smaller one that meets the goal), {c['not_reached']} not reached in the time limit")


def _composition_label(robots: list[str], classes: list[dict]) -> str:
    """'2 quadruped (quadruped-1, quadruped-2) + 1 wheeled (wheeled-1)'."""
    parts = []
    for k in classes:
        sent = [r for r in k["robots"] if r in robots]
        if sent:
            parts.append(f"{len(sent)} {k['type']} ({', '.join(sent)})")
    return " + ".join(parts)
# --- end fleet composition ---


def _late(entry: dict, trt_s: float) -> str:
    """Why a best effort misses TRT: ERR met after it, or (return plans) the robots back after it."""
    if entry["meets_trt"]:
        return ""
    if entry["mission_time_s"] > trt_s + 1e-9:
        return f" > TRT {trt_s:g} s"
    return f", but the robots are back at a depot only after the TRT of {trt_s:g} s"


def _print_written(written: list[Path]) -> None:
    """One line per file of the run, the per-robot files of robots/ folded into one line."""
    robots = [p for p in written if p.parent.name == "robots"]
    for p in written:
        if p not in robots:
            out.print(f"wrote {_u(str(p))}")
    if robots:
        out.print(f"wrote {_u(str(robots[0].parent))}/: {len(robots)} per-robot files (ROS 2 paths, Nav2 waypoints, "
                  "waypoint tables)")


@app.command()
def validate(
    mission_file: Path = typer.Argument(..., help="mission YAML file the plan was made for"),
    plan_file: Path = typer.Argument(..., help="plan.json written by 'sarplan plan --out'"),
    require_trt: bool = typer.Option(False, "--require-trt", help="also fail when ERR is met after the TRT"),
) -> None:
    """Re-check every claim of a plan file. Exit 0 valid, 1 invalid, 2 bad input, 3 valid but ERR (TRT) not met."""
    from sarplan.grid import build_grid
    from sarplan.io import read_text_file
    from sarplan.mission import load_mission
    from sarplan.problem import fleet_costs
    from sarplan.report.document import read_plan_document
    from sarplan.validate.document import check_plan_file

    mission = load_mission(mission_file)
    doc = read_plan_document(read_text_file(plan_file, "plan file"), str(plan_file))
    grid, _ = build_grid(mission)
    try:  # robots the mission does not have: the plan is not one of this mission's (invalid, not bad input)
        rep, plan, problem = check_plan_file(doc, mission, grid, fleet_costs(mission, grid), str(plan_file),
                                             require_trt)
    except InputError as exc:
        _print_lines("invalid", [line.split(": ", 1)[-1] for line in str(exc).splitlines()])
        raise typer.Exit(EXIT_INVALID) from None
    if not rep.valid:
        _print_lines("invalid", rep.errors)
        raise typer.Exit(EXIT_INVALID)
    if rep.shortfalls:
        _print_lines("valid, goal not met", rep.shortfalls)
        raise typer.Exit(EXIT_NOT_MET)
    pr = rep.plan_report
    out.print(
        f"[green]valid[/green]: {plan.fleet_size} robot{'s' if plan.fleet_size != 1 else ''}, ERR met at "
        f"{problem.span(pr.mission_epochs) if problem.continuous else f'epoch {pr.mission_epochs}'} "
        f"({pr.explored_cells} cells), {'within' if pr.meets_trt else 'beyond'} TRT"
    )


@app.command()
def report(
    run_dir: Path = typer.Argument(..., help="output folder of a finished 'sarplan plan --out' run (holds plan.json)"),
    mission_file: Path = typer.Option(..., "--mission", help="mission YAML file the run planned"),
    as_json: bool = typer.Option(False, "--json", help="print what was written as one JSON object on stdout"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress on stderr"),
) -> None:
    """Re-render the plots, report.html and exports of a finished run from its plan.json (docs/reports.md)."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from sarplan.report.html import rerender

    if quiet:
        names = rerender(run_dir, mission_file)
    else:
        with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), console=err,
                      transient=not err.is_terminal) as bar:
            task = bar.add_task("reading the run", total=None)
            names = rerender(run_dir, mission_file, progress=lambda label: bar.update(task, description=label))
    written = [str(run_dir / n) for n in names]
    if as_json:
        sys.stdout.write(json.dumps({"run": str(run_dir), "written": written}) + "\n")
    else:
        for p in written:
            out.print(f"wrote {_u(p)}")


def _print_lines(label: str, lines: list[str]) -> None:
    for line in lines[:MAX_LINES]:
        err.print(f"{label}: {line}", markup=False)
    if len(lines) > MAX_LINES:
        err.print(f"{label}: ... and {len(lines) - MAX_LINES} more", markup=False)


@app.command()
def terrain(
    mission_file: Path = typer.Argument(..., help="mission YAML file"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON object"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for elevation.tif, slope.tif, cells.geojson, grid.png"),
) -> None:
    """Pre-flight check: the grid, start and base station, reachable cells, impassable moves."""
    from sarplan.grid import build_grid
    from sarplan.mission import load_mission
    from sarplan.terrain.preflight import preflight, write_preflight

    mission = load_mission(mission_file)
    grid, report = build_grid(mission)
    s = preflight(mission, grid, report)
    written = write_preflight(mission, grid, s, out_dir) if out_dir is not None else []
    s.pop("_masks")
    s["written"] = [str(p) for p in written]
    if as_json:
        sys.stdout.write(json.dumps(s) + "\n")
        return
    _print_terrain(mission.spec.name, s)


def _print_terrain(name: str, s: dict) -> None:
    e, sl, r = s["elevation_m"], s["slope_deg"], s["reachable"]
    out.print(f"[bold]{_u(name)}[/bold]: {s['rows']} x {s['cols']} cells of {s['cell_size_m']:g} m "
              f"in {_u(s['planning_crs'] or 'an unplaced local frame')}")
    out.print(f"explorable {s['explorable_cells']}, blocked by obstacles {s['blocked']['obstacle']}, "
              f"outside the area {s['blocked']['outside']}")
    starts = ", ".join(f"{st['field']} {st['cell']}" for st in s["starts"])
    bs = s["base_station"]
    out.print(f"start: {_u(starts)} (free); base station: "
              + _u(f"cell {bs['cell']} ({bs['note']})" if bs["cell"] else bs["note"]))
    per = ", ".join(f"{k} {v}" for k, v in r["per_robot_type"].items())
    out.print(f"reachable from the start(s): {r['from_any_start']} of {r['explorable_cells']} explorable cells "
              f"({_u(per)})")
    out.print(f"elevation {_fmt(e['min'])} .. {_fmt(e['max'])} m (relief {_fmt(e['relief'])} m over cell means, "
              f"{_fmt(e['fine_relief'])} m over the fine samples)")
    out.print(f"slope mean {_fmt(sl['mean'])} deg, 95 % {_fmt(sl['p95'])} deg, max {_fmt(sl['max'])} deg")
    for prof, m in s["impassable_moves"].items():
        out.print(f"{_u(prof)}: {m['moves'] - m['passable']} of {m['moves']} moves impassable: {m['blocked_cells']} "
                  f"blocked cells, {m['too_steep_along_track']} steeper than {m['max_climb_deg']:g} deg along the track, "
                  f"{m['too_steep_sideways']} on ground steeper than {m['max_tilt_deg']:g} deg (sideways)")
    for key, mv in s["moves"].items():
        steps = (f"{mv['multi_epoch_arcs']} take more than one epoch (up to {mv['epochs_max']})"
                 if s.get("timing") == "epochs" else "")
        times = f"travel {_fmt(mv['travel_s_min'], 1)} .. {_fmt(mv['travel_s_max'], 1)} s (mean {_fmt(mv['travel_s_mean'], 1)} s)"
        out.print(f"{_u(key)}: {mv['arcs']} passable moves, {times}{', ' + steps if steps else ''}, "
                  f"{_fmt(mv['motion_J_per_m_mean'], 2)} J/m on average")
    for t in s["datum_transformations"]:
        acc = "accuracy not stated" if t["accuracy_m"] is None else f"stated accuracy {t['accuracy_m']:g} m"
        out.print(f"{_u(t['input'])}: {_u(t['from'])} -> {_u(t['to'])}: {_u(t['description'])} ({acc})")
    if s["dem"]["path"]:
        out.print(f"DEM {_u(s['dem']['path'])} ({_u(s['dem']['crs'])}), {s['dem']['voids_filled']} void samples filled")
    if s["osm"]["path"]:
        out.print(f"OSM {_u(s['osm']['path'])}: {s['osm']['buildings']} buildings in the area")
    for note in s["notes"]:
        out.print(f"note: {_u(note)}")
    for p in s["written"]:
        out.print(f"wrote {_u(p)}")


@app.command()
def profiles(
    profile_file: Optional[list[Path]] = typer.Argument(None, help="extra profile YAML files to show"),
) -> None:
    """List the bundled robot profiles (and any given files) with their figures."""
    from sarplan.profiles import BUNDLED, load_profile

    profs = [load_profile(n) for n in BUNDLED] + [load_profile(p) for p in (profile_file or [])]
    t = Table(title="robot profiles")
    for col in ("name", "kind", "battery (kJ)", "mass (kg)", "max speed (m/s)", "RX (W)", "TX (W)", "sensing (W)",
                "idle (W)", "motion model", "J per flat m at 1 m/s", "max climb / tilt (deg)"):
        t.add_column(col, overflow="fold" if col == "name" else "ellipsis")
    for p in profs:
        m = p.motion
        if m.model == "wheeled_physics":
            model = f"wheeled physics, mu {m.mu:g}" + (f", efficiency {m.efficiency:g}" if m.efficiency != 1 else "") \
                + (f", regen {m.regen_efficiency:g}" if m.regen_efficiency else "") \
                + (f", side slip {m.side_slip:g}" if m.side_slip is not None else "")
        else:
            a, b = p.slope_fit()
            model = f"slope regression {a:.1f} + {b:.2f}/deg W"
        flat = float(p.motion_energy_J(1.0, 0.0, 1.0))
        t.add_row(_u(p.name), _u(p.kind), f"{p.battery_J / 1000:g}", f"{p.mass_kg:g} + {p.payload_kg:g}", f"{p.max_speed_mps:g}",
                  f"{p.power_W.reception:g}", f"{p.power_W.transmission:g}", f"{p.power_W.sensing:g}",
                  f"{p.power_W.idle:g}", model, f"{flat:.2f}", f"{p.max_climb_deg:g} / {p.tilt_limit_deg:g}")
    out.print(t)


@app.command()
def simulate(
    mission_file: Path = typer.Argument(..., help="mission YAML file"),
    plan_file: Optional[Path] = typer.Option(None, "--plan", help="plan.json to fly (default: plan the mission first)"),
    events_file: Optional[Path] = typer.Option(None, "--events", help="event file (YAML): faults, obstacles, variation"),
    runs: int = typer.Option(1, "--runs", help="number of seeded runs (Monte Carlo)"),
    seed: int = typer.Option(0, "--seed", help="seed of the first run (run i uses seed + i)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for traces (Parquet, CSV) and summary.json"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout, nothing else"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a Dask scheduler to run on"),
    nominal: bool = typer.Option(False, "--nominal", help="no run-to-run variation of speed, power and friction"),
    engine: str = typer.Option("model", "--engine", help="motion and energy: model (the cost tables' equations) "
                               "or mujoco (rigid-body physics, docs/physics.md)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress on stderr"),
) -> None:
    """Fly a plan in a simulated mission with faults, replanning online; planned against executed."""
    if engine != "model":  # the physics engine's block (docs/physics.md)
        _simulate_in_engine(engine, mission_file, plan_file, events_file, runs, seed, out_dir, as_json, scheduler, nominal,
                            quiet)
        return
    from sarplan.execution.batch import SimJob, aggregate, load_inputs, run_many, summary_json
    from sarplan.io import load_yaml, read_text_file

    _check_runs(runs)
    events = load_yaml(events_file, "event file") if events_file is not None else None
    if events is not None:
        from sarplan.execution.events import parse_events

        parse_events(events, str(events_file))  # bad event files are refused before any planning
    if plan_file is not None:
        plan_json = read_text_file(plan_file, "plan file")
    else:
        from sarplan.fleet import options_of, plan_mission
        from sarplan.mission import load_mission
        from sarplan.report import plan_document

        mission = load_mission(mission_file)
        plan_json = json.dumps(plan_document(plan_mission(mission, options_of(mission))))
    jobs = [SimJob(str(mission_file), plan_json, events, seed + i, i, nominal, str(out_dir) if out_dir else None)
            for i in range(runs)]
    try:
        load_inputs(jobs[0])  # bad input is reported here, once, naming the file and field
    except InputError as exc:
        raise InputError(_name_sources(str(exc), {"events:": f"{events_file}:",
                                                  "plan file:": f"{plan_file or 'plan'}:"})) from None
    with _busy(f"flying {runs} run{'s' if runs > 1 else ''}", quiet):  # progress on stderr (see _busy)
        summaries = run_many(jobs, scheduler)
    agg = aggregate(summaries)
    text = summary_json(summaries, agg)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "summary.json").write_text(text + "\n")
        # -- plots of the runs (sarplan.report.simplots): motion energy boxes, planned against executed --
        from sarplan.report.simplots import write_sim_plots

        write_sim_plots(out_dir, summaries, json.loads(plan_json)["summary"])
        # -- end plots --
    if as_json:
        sys.stdout.write(json.dumps({"aggregate": agg, "runs": summaries}, sort_keys=True, default=str) + "\n")
        return
    _print_simulation(summaries, agg, out_dir)


def _name_sources(text: str, names: dict[str, str]) -> str:
    """Every line of an error that starts with a placeholder (``plan file:``) names the real file."""
    def one(line: str) -> str:
        return next((names[k] + line[len(k):] for k in names if line.startswith(k)), line)

    return "\n".join(one(line) for line in text.splitlines())


def _executor_event(e: dict) -> str | None:
    """A line for an event the executor added that a commander must see (docs/execution.md), else None."""
    at, who, cell = f"at {e['time_s']:.1f} s", e.get("robot", ""), e.get("cell")
    if e["kind"] == "failsafe_home":
        return f"{who} out of link {at}: failsafe home to depot cell {cell}, swap at {e['swap_at_s']:.1f} s"
    if e["kind"] == "failsafe_no_depot":
        return f"{who} out of link {at} in cell {cell}: its failsafe cannot take it home: {e['reason']}"
    if e["kind"] == "no_way_home":
        return f"{who} {at}: no way home from cell {cell}: {e['reason']}"
    if e["kind"] == "bay_wait":
        return f"{who} {at}: every swap bay of depot cell {cell} is busy: it waits"
    return None


def _print_simulation(summaries: list[dict], agg: dict, out_dir) -> None:
    for s in summaries:
        if "error" in s:
            out.print(f"run {s['run']} (seed {s['seed']}): failed: {_u(s['error'])}")
            continue
        done = "ERR not met" if s["completion_s"] is None else f"ERR met at {s['completion_s']:.1f} s"
        out.print(f"run {s['run']} (seed {s['seed']}): {done} (planned {s['planned_completion_s']:.1f} s, "
                  f"TRT {s['trt_s']:.0f} s), {s['explored_cells']} cells explored ({s['required_cells']} required)")
        at = s["coverage_at_s"]
        every = f"every {at[1] - at[0]:g} s" if len(at) > 2 else "at the start and end"
        out.print(f"  cells explored {every} to the planned end, planned:  {s['coverage_planned']}")
        out.print(f"  cells explored {every} to the planned end, executed: {s['coverage_executed']}")
        for r in s["robots"]:
            out.print(f"  {_u(r['robot'])}: {r['status']}, energy {r['energy_J'] / 1000:.2f} kJ "
                      f"(planned {r['planned_energy_J'] / 1000:.2f} kJ)")
        if s["robots_lost"]:
            out.print(f"  robots lost: {_u(', '.join(s['robots_lost']))}")
        for line in filter(None, map(_executor_event, s["events"])):  # execution: what the robots did on their own
            out.print(f"  {_u(line)}")
        for rp, secs in zip(s["replans"], s["replan_solve_times_s"]):
            out.print(f"  replan at {rp['time_s']:.1f} s ({_u(rp['trigger'])}): {rp['status']} in {secs:.2f} s, "
                      f"{len(rp['owners'])} cells owned, {len(rp['unassigned'])} not"
                      + (f"; {_u(rp['message'])}" if rp["message"] else ""))
    if len(summaries) > 1:
        c = agg["completion_s"]
        out.print(f"{agg['runs']} runs: ERR met in {100 * agg['p_meets_err']:.0f} %, within TRT in "
                  f"{100 * agg['p_meets_trt']:.0f} %" + (f"; completion {c['min']:.1f} / {c['mean']:.1f} / {c['max']:.1f} s "
                                                         "(min / mean / max)" if c else ""))
    if out_dir is not None:
        out.print(f"wrote {_u(str(out_dir))}/summary.json and a trace per run (run_N.parquet, run_N.csv)")


@app.command()
def reproduce(
    out_file: Path = typer.Option(Path("docs/paper.md"), "--out", help="the page to write (figures go to figures/ beside it)"),
    only: Optional[str] = typer.Option(None, "--only", help="comma-separated experiments (default: all)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress on stderr"),
    as_json: bool = typer.Option(False, "--json", help="print what was found and written as one JSON object on stdout"),
) -> None:
    """Re-run the paper's evaluation that sarplan can run and write the comparison page (docs/paper.md)."""
    from dataclasses import asdict

    from rich.progress import Progress

    from sarplan import reproduce as rep
    from sarplan.report import write_atomic

    names = [n.strip() for n in only.split(",") if n.strip()] if only else None
    with Progress(console=err, disable=quiet, transient=True) as bar:
        task = bar.add_task("reproducing", total=len(names or rep.EXPERIMENTS))

        def step(name: str, done: int) -> None:
            bar.update(task, description=f"experiment {name}", completed=done)

        result = rep.run(names, progress=step, figures_dir=out_file.parent / rep.FIGURES_DIR)
        bar.update(task, completed=len(names or rep.EXPERIMENTS))
    try:
        write_atomic(out_file, rep.markdown(result, out_file.parent))
    except OSError as exc:
        raise InputError(f"--out {out_file}: cannot write: {exc.strerror or exc}") from None
    if as_json:
        sys.stdout.write(json.dumps({"page": str(out_file), "rows": [asdict(r) for r in result.rows],
                                     "figures": [str(p.path) for p in result.figures],
                                     "seconds": result.seconds}) + "\n")
        return
    for r in result.rows:
        out.print(f"{_u(r.experiment)}: paper {_u(r.paper)}; epochs {_u(r.epochs)}; continuous {_u(r.continuous)}")
    out.print(f"wrote {_u(str(out_file))} and {len(result.figures)} figures in {_u(str(out_file.parent / rep.FIGURES_DIR))}")


# ---- physics: drive plans in the MuJoCo engine (docs/physics.md) ----
@app.command()
def physics(
    target: str = typer.Argument(..., help="mission YAML file (with --calibrate: a robot profile, name or YAML file)"),
    plan_file: Optional[Path] = typer.Option(None, "--plan", help="plan.json to drive (default: plan the mission first)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for physics.json and physics_legs.csv "
                                           "(with --calibrate: the profile YAML file to write)"),
    as_json: bool = typer.Option(False, "--json", help="print the mission totals as one JSON object"),
    seed: int = typer.Option(0, "--seed", min=0, help="seed of the terrain's random bumps (with --roughness)"),
    roughness: float = typer.Option(0.0, "--roughness", min=0.0, max=0.5, help="std (m) of seeded bumps added to the DEM"),
    calibrate: bool = typer.Option(False, "--calibrate", help="fit the profile's motion constants to reference runs"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress on stderr"),
) -> None:
    """Drive the plan in the MuJoCo engine: predicted against measured time and motion energy, per leg and mission."""
    from sarplan.physics import EngineConfig

    engine = EngineConfig(roughness_m=roughness)
    if calibrate:
        _physics_calibrate(target, out_dir, engine, as_json, quiet)
        return
    _drive_in_engine(target, plan_file, seed, engine, out_dir, as_json, quiet)


def _drive_in_engine(mission_file, plan_file, seed: int, engine, out_dir, as_json: bool, quiet: bool) -> None:
    """Drive a plan (or the mission's own) in the MuJoCo engine and report it; exit 3 when a leg is refused."""
    from sarplan.physics import run_mission, write_result

    if plan_file is not None and not plan_file.is_file():
        raise InputError(f"--plan: no such plan file: {plan_file}")
    with _busy("driving the plan in the MuJoCo engine", quiet):  # progress on stderr (see _busy)
        res = run_mission(mission_file, plan_file, seed=seed, engine=engine).result
    written = write_result(res, out_dir) if out_dir is not None else []
    tot = res.totals()
    if as_json:
        sys.stdout.write(json.dumps(tot, default=float) + "\n")
    else:
        _print_physics(res, tot, written)
    if res.refused:
        raise typer.Exit(EXIT_NOT_MET)


def _print_physics(res, tot: dict, written: list[Path]) -> None:
    pct = lambda x: "-" if x is None else f"{100 * x:+.1f} %"  # noqa: E731
    t = Table(title="planner against the MuJoCo engine")
    for col in ("robot", "legs", "time predicted (s)", "measured (s)", "error", "energy predicted (J)", "measured (J)",
                "error"):
        t.add_column(col)
    for rid in dict.fromkeys(r.robot_id for r in res.legs):
        rows = [r for r in res.legs if r.robot_id == rid and r.src != r.dst and r.status == "done"]
        ps, ms = sum(r.predicted_s for r in rows), sum(r.measured_s for r in rows)
        pj, mj = sum(r.predicted_J for r in rows), sum(r.measured_J for r in rows)
        t.add_row(_u(rid), str(len(rows)), f"{ps:.1f}", f"{ms:.1f}", pct((ms - ps) / ps if ps else None),
                  f"{pj:.0f}", f"{mj:.0f}", pct((mj - pj) / pj if pj else None))
    t.add_row("all", str(tot["moves"]), f"{tot['predicted_moving_s']:.1f}", f"{tot['measured_moving_s']:.1f}",
              pct(tot["moving_time_error"]), f"{tot['predicted_motion_J']:.0f}", f"{tot['measured_motion_J']:.0f}",
              pct(tot["motion_energy_error"]))
    out.print(t)
    m = tot["measured_mission_s"]
    out.print(f"ERR met: planned at {tot['predicted_mission_s']:.1f} s, in the engine at "
              f"{'never' if m is None else f'{m:.1f} s'} ({pct(tot['mission_time_error'])})")
    for line in res.refused:
        err.print(f"refused: {line}", markup=False)
    for p in written:
        out.print(f"wrote {_u(p)}")


def _check_out_file(path: Path, option: str) -> None:
    """InputError unless ``path`` can be written as a file: not a folder, in a folder that exists or can be made
    and that we may write into."""
    if str(path).strip() == "":
        raise InputError(f"{option}: the file name is empty")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, give a file name (e.g. {path / 'profile.yaml'})")
    folder = next((q for q in [path.parent, *path.parent.parents] if q.exists()), Path("."))
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: cannot write into {folder}")


def _physics_calibrate(target: str, out_file: Optional[Path], engine, as_json: bool, quiet: bool = False) -> None:
    from sarplan.physics.calibrate import calibrate, write_calibrated
    from sarplan.profiles import load_profile

    profile = load_profile(target)
    path = out_file or Path(f"{profile.name}-calibrated.yaml")
    _check_out_file(path, "--out")  # before the minutes of reference runs, not after
    try:
        with _busy("calibrating against reference runs in the MuJoCo engine", quiet):
            fit = calibrate(profile, engine=engine)
    except ValueError as exc:
        raise InputError(f"{target}: {exc}") from None
    try:
        write_calibrated(profile, fit, engine, target, path)
    except OSError as exc:
        raise InputError(f"--out {path}: cannot write: {exc.strerror or exc}") from None
    if as_json:
        sys.stdout.write(json.dumps({"profile": str(path), "mu": fit.mu, "efficiency": fit.efficiency,
                                     "flat_J_per_m": fit.rolling_J_per_m, "motor_power_W": fit.motor_power_W,
                                     "max_error": fit.max_error, "climb_limit_deg": fit.climb_limit_deg,
                                     "side_slip": fit.side_slip, "tilt_limit_deg": fit.tilt_limit_deg,
                                     "attitude_limit_deg": fit.attitude_limit_deg,
                                     "move_overhead_s": fit.move_overhead_s}) + "\n")
        return
    for r in fit.runs:
        out.print(f"{r.slope_deg:5.1f} deg: {r.speed_mps:.3f} m/s, {r.energy_per_m:.2f} J/m, {r.power_W:.2f} W")
    out.print(f"fit: flat {fit.rolling_J_per_m:.3f} J/m, efficiency {fit.efficiency:.3f}, motor power "
              f"{'-' if fit.motor_power_W is None else f'{fit.motor_power_W:.2f} W'}, largest error "
              f"{100 * fit.max_error:.2f} %")
    out.print("steepest climb from rest: " + ("beyond the search" if fit.climb_limit_deg is None
                                               else f"{fit.climb_limit_deg:.1f} deg"))
    for r in fit.side_runs:
        out.print(f"{r.slope_deg:5.1f} deg side slope: {r.speed_mps:.3f} m/s, {r.energy_per_m:.2f} J/m")
    out.print(f"side slip {fit.side_slip:.4f}; steepest side slope driven and turned on: "
              + ("beyond the search" if fit.tilt_limit_deg is None else f"{fit.tilt_limit_deg:.1f} deg")
              + f" (body within {fit.attitude_limit_deg:g} deg); start-stop overhead {fit.move_overhead_s:.2f} s per move")
    out.print(f"wrote {_u(path)}")
def _simulate_in_engine(engine: str, mission_file: Path, plan_file, events_file, runs: int, seed: int, out_dir,
                        as_json: bool, scheduler, nominal: bool, quiet: bool = False) -> None:
    """``sarplan simulate --engine mujoco``: the plan driven in the MuJoCo engine (``Engine(grid, runs).run()``),
    each robot's motion and energy the engine's; reported as ``sarplan physics`` does."""
    if engine != "mujoco":
        raise InputError(f"--engine: {engine!r} is not an engine: give model or mujoco")
    unsupported = [name for name, given in (("--events", events_file is not None), ("--runs", runs != 1),
                                            ("--scheduler", scheduler is not None), ("--nominal", nominal)) if given]
    if unsupported:
        raise InputError(f"--engine mujoco: {', '.join(unsupported)} not supported (the engine drives one plan "
                         "without faults or replanning; --seed sets its terrain bumps' seed)")
    _drive_in_engine(mission_file, plan_file, seed, None, out_dir, as_json, quiet)
# ---- end physics ----


# ---- progress while a long step runs (simulate, physics) ----
@contextmanager
def _busy(label: str, quiet: bool):
    """A spinner with the elapsed time on stderr while a long step runs; nothing with ``--quiet``.

    Transient (gone when the step ends) and shown only where stderr is a terminal; nothing
    is printed inside it, so stdout keeps only what the command prints after (one object
    with ``--json``)."""
    if quiet:
        yield
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), console=err,
                  transient=True, redirect_stdout=False, redirect_stderr=False) as bar:
        bar.add_task(label, total=None)
        yield
# ---- end progress ----


def main() -> None:
    """Entry point: exit codes 0 / 1 / 2 / 3 as the commands set them, 70 for a bug, 130 for Ctrl-C."""
    signal.signal(signal.SIGINT, _on_sigint)  # from here on Ctrl-C raises KeyboardInterrupt
    try:
        rc = app(standalone_mode=False)
        if rc == EXIT_INTERRUPTED:  # typer turns KeyboardInterrupt into Exit(130), silently
            _interrupted()
        sys.exit(rc if isinstance(rc, int) else 0)
    except KeyboardInterrupt:
        _interrupted()
    except InputError as exc:
        for line in str(exc).splitlines():
            err.print(f"error: {printable(line)}", markup=False)
        sys.exit(EXIT_INPUT)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except Exception as exc:  # usage errors (click's, or the copy typer ships) carry their own exit code
        if type(exc).__name__ == "Abort" or _sigint_seen:  # click's form of a KeyboardInterrupt, or an
            _interrupted()  # error raised by a library that a KeyboardInterrupt broke mid-call
        if hasattr(exc, "exit_code") and hasattr(exc, "show"):
            exc.show()
            sys.exit(exc.exit_code)
        if os.environ.get("SARPLAN_DEBUG"):
            raise
        err.print(f"internal error (a bug in sarplan, please report it): {type(exc).__name__}: {printable(exc)} "
                  "(set SARPLAN_DEBUG=1 for the traceback)", markup=False)
        sys.exit(EXIT_INTERNAL)


if __name__ == "__main__":
    main()
