"""Report stage: the answer as a summary (dict / JSON), plan.json, CSV timelines and a table.

The output files of a run are one set (``write_outputs``): they are all written into a
staging folder inside the output folder and moved into place only when every one of them
was written, plan.json last; files an earlier run left there that the new set does not
have (GeoJSON and GeoTIFFs of a placed mission, paths.csv, plots, report.html and the
per-robot exports in robots/ of a run that had a plan, plan.png of earlier versions) are removed, and plan.json lists the files of its set. A failed or interrupted run
leaves the earlier set as it was. Files get the mode the umask gives (0644 typically).
"""

from __future__ import annotations

import csv
import io
import json
import os
import secrets
import shutil
import tempfile
from pathlib import Path

import numpy as np

from sarplan.errors import InputError
from sarplan.fleet import FleetSizeResult, MissionResult
from sarplan.report.document import SCHEMA_VERSION, PlanDocument
from sarplan.types import Leg, Plan, RobotRoute, SolveInfo, Status

REPORT_FILES = ("coverage.png", "coverage.svg", "map.png", "map.svg", "robot_curves.png", "robot_curves.svg",
                "report.html")  # plots and the HTML report of a run with a plan (sarplan.report.plots, .html)
OUTPUT_FILES = ("plan.json", "paths.csv", "coverage.csv", *REPORT_FILES, "mission.kml", "paths.geojson",
                "cells.geojson", "elevation.tif", "slope.tif")  # every fixed-name file sarplan writes into an output
# folder; a run with a plan also writes per-robot exports into robots/ (sarplan.export.robot_files)
LEGACY_FILES = ("plan.png",)  # written by earlier versions (now map.png and coverage.png): removed as stale
STAGING_PREFIX = ".sarplan-staging-"


ENTRY_FIELDS = ("fleet_size", "robots", "status", "meets_trt", "method", "mission_epochs", "mission_time_s",
                "explored_fraction", "lower_bound_epochs", "lower_bound_s", "gap", "gap_s", "solve_time_s", "energy_J",
                "energy_status", "reason")


def seconds(steps: int | None, step_s: float) -> float | None:
    """Planning steps in seconds (None stays None)."""
    return None if steps is None else steps * step_s


def _fleet_entry(entry: FleetSizeResult, epoch_s: float, trt_epochs: int, required: int) -> dict:
    """One fleet size's record; ``meets_trt``: its plan explores the mission's ``required`` cells by TRT
    (and, with a return section, has every robot back by then)."""
    out, plan = entry.outcome, entry.outcome.plan
    return {
        "fleet_size": entry.fleet_size,
        "robots": entry.robot_ids,
        "status": out.status.value,
        "meets_trt": bool(plan is not None and plan.coverage[-1] >= required and plan.done_by(trt_epochs)),
        "method": out.method,
        "mission_epochs": plan.mission_epochs if plan else None,
        "mission_time_s": plan.mission_epochs * epoch_s if plan else None,
        "explored_fraction": round(plan.explored_fraction, 6) if plan else None,
        "lower_bound_epochs": out.lower_bound_epochs,
        "lower_bound_s": seconds(out.lower_bound_epochs, epoch_s),
        "gap": None if plan is None or out.lower_bound_epochs is None else round(plan.gap(), 6),
        "gap_s": None if plan is None or out.lower_bound_epochs is None else _gap_s(plan.mission_epochs,
                                                                                    out.lower_bound_epochs, epoch_s),
        "solve_time_s": round(out.solve_time_s, 4),
        "energy_J": [round(r.energy_J, 3) for r in plan.routes] if plan else None,
        "energy_status": plan.info.energy_status if plan else None,
        "reason": out.reason,
    }


def _gap_s(mission_steps: int, bound_steps: int, step_s: float) -> float:
    """Proven gap of a mission time to its bound, in seconds."""
    return max(0, mission_steps - bound_steps) * step_s


def summary(result: MissionResult) -> dict:
    """The answer as one JSON-ready dict (what ``sarplan plan --json`` prints).

    Times in seconds (``*_s``) are planning steps times ``step_s``; the ``*_epochs`` fields
    count those steps (epochs in epoch timing)."""
    m = result.mission
    epoch_s, trt = m.step_s, m.trt_epochs
    answer = result.answer
    plan = answer.outcome.plan if answer else None
    grid = result.grid
    out = {
        "mission": m.spec.name,
        "feasible": result.feasible,
        "verdict": result.verdict,
        "fleet_size": answer.fleet_size if answer else None,
        "mission_epochs": plan.mission_epochs if plan else None,
        "mission_time_s": plan.mission_epochs * epoch_s if plan else None,
        "explored_fraction": round(plan.explored_fraction, 6) if plan else None,
        "lower_bound_epochs": answer.outcome.lower_bound_epochs if answer else None,
        "lower_bound_s": seconds(answer.outcome.lower_bound_epochs, epoch_s) if answer else None,
        "gap": round(plan.gap(), 6) if plan and answer.outcome.lower_bound_epochs is not None else None,
        "gap_s": _gap_s(plan.mission_epochs, answer.outcome.lower_bound_epochs, epoch_s)
        if plan and answer.outcome.lower_bound_epochs is not None else None,
        "status": answer.outcome.status.value if answer else result.verdict,
        "method": answer.outcome.method if answer else None,
        "minimal_fleet_proven": result.minimal_proven,
        "reason": result.reason,
        "err_fraction": m.spec.err,
        "trt_epochs": trt,
        "trt_s": trt * epoch_s,
        "tfs": m.spec.tfs,
        "timing": m.spec.timing,
        "epoch_s": m.spec.epoch_s,
        "step_s": epoch_s,
        "grid": {
            "rows": grid.rows,
            "cols": grid.cols,
            "cell_size_m": grid.cell_size_m,
            "explorable_cells": int(grid.explorable.sum()),
            "blocked_cells": int(grid.blocked.sum()),
            "reachable_cells": result.reachable_cells,
            "required_cells": result.required_cells,
            "crs": grid.crs,
        },
        "conventions": {
            "moves": m.spec.conventions.moves,
            "start_explored": m.spec.conventions.start_explored,
            "err_of": m.spec.conventions.err_of,
        },
        "energy_J": [round(r.energy_J, 3) for r in plan.routes] if plan else None,
        "robots": answer.robot_ids if answer else [],
        "per_fleet_size": [_fleet_entry(e, epoch_s, trt, result.required_cells) for e in result.tried],
        "solve_time_s": round(result.solve_time_s, 4),
        "notes": _notes(result),
    }
    if result.composition is not None:
        out["composition"] = composition_summary(result)
    if result.best_effort is not None:
        be = result.best_effort
        out["best_effort"] = {**_fleet_entry(be, epoch_s, trt, result.required_cells), "meets_err": bool(be.outcome.plan.meets_err)}
    if result.max_coverage is not None or result.coverage_bound_cells is not None:
        mc = result.max_coverage
        mp = mc.outcome.plan if mc else None
        basis = max(1, mp.n_explorable if mp else result.required_cells)
        out["max_coverage"] = {
            **(_fleet_entry(mc, epoch_s, trt, result.required_cells) if mc else dict.fromkeys(ENTRY_FIELDS)),
            "explored_cells": int(mp.coverage[-1]) if mp else 0,
            "explored_fraction_by_trt": round(float(mp.coverage[-1]) / basis, 6) if mp else 0.0,
            "bound_cells": result.coverage_bound_cells,
        }
    return out


# ---- return facts for `sarplan plan --json` (docs/cli.md, docs/return.md) ----
def return_facts(result: MissionResult) -> dict | None:
    """Return plans: what ``sarplan plan`` prints of the way home, as data (the ``return`` object of
    ``sarplan plan --json``; None when the plan shown has no return section). The plan shown is the
    answer, else the best effort (``MissionResult.chosen``); ``plan`` says which. Steps and cells as
    plan.json has them (``end_epochs``, ``off_epoch``, ``swap_legs``, ``no_return``), with seconds
    (``*_s``), wall-clock times (``*_clock``, ISO 8601, with the mission's ``start_time``) and
    ``[row, col]`` cells (``cell_rc``) beside them, as the printed lines give them."""
    chosen = result.chosen
    plan = chosen.outcome.plan if chosen else None
    if plan is None or not chosen.problem.returns:
        return None
    p, m = chosen.problem, result.mission
    which = next((name for name in ("answer", "best_effort", "max_coverage")
                  if getattr(result, name, None) is chosen), "answer")
    capacity = {mm.robot_id: mm.profile.battery_J for mm in m.fleet}
    robots = [_return_of_route(r, p, capacity[r.robot_id], m.spec.start_time) for r in plan.routes]
    end_s = plan.end * p.epoch_s
    return {
        "plan": which,
        "end_epochs": int(plan.end),
        "end_s": end_s,
        "end_clock": _clock_iso(m.spec.start_time, end_s),
        "trt_clock": _clock_iso(m.spec.start_time, p.trt_epochs * p.epoch_s),
        "back_by_trt": plan.end <= p.trt_epochs,
        "min_charge_percent": min(r["end_charge_percent"] for r in robots),
        "swap_count": plan.swaps,
        "robots": robots,
    }


def _return_of_route(r: RobotRoute, p, capacity_J: float, t0) -> dict:
    """One robot's way home: its end charge, power-down step, swaps and points of no return."""
    return {
        "robot_id": r.robot_id,
        "end_battery_J": float(r.battery_J[-1]),
        "end_charge_percent": 100 * float(r.battery_J[-1]) / capacity_J,
        "off_epoch": r.off_epoch,
        "off_s": seconds(r.off_epoch, p.epoch_s),
        "swap_legs": [i for i, g in enumerate(r.legs) if g.swap],
        "swaps": [{"epoch": int(g.start_epoch), "time_s": g.start_epoch * p.epoch_s,
                   "clock": _clock_iso(t0, g.start_epoch * p.epoch_s),
                   "duration_s": g.epochs * p.epoch_s, "cell": int(g.src),
                   "cell_rc": list(p.grid.row_col(g.src))} for g in r.legs if g.swap],
        "no_return": [{"epoch": int(t), "time_s": t * p.epoch_s, "cell": int(c), "cell_rc": list(p.grid.row_col(c)),
                       "latest_epoch": int(late), "latest_s": late * p.epoch_s if late >= t else None,
                       "latest_clock": _clock_iso(t0, late * p.epoch_s) if late >= t else None,
                       "too_late": late < t} for t, c, late in r.no_return],
    }


def _clock_iso(t0, seconds_after: float) -> str | None:
    """The wall-clock time ``seconds_after`` the mission's ``start_time`` (ISO 8601), None without one."""
    if t0 is None:
        return None
    from datetime import timedelta

    return (t0 + timedelta(seconds=seconds_after)).isoformat()
# ---- end return facts ----


def composition_summary(result: MissionResult) -> dict:
    """The composition search (``summary.composition``): the robots to send, the table of the
    compositions solved or ruled out by their own bound, and how many ended which way."""
    from sarplan.fleet import composition as C

    search, m = result.composition, result.mission
    step_s, tfs = m.step_s, len(m.fleet)
    names = lambda idx: [m.fleet[i].robot_id for i in idx]  # noqa: E731
    pareto = search.pareto()
    rows = [{
        "robots": names(r.robots),
        "status": r.status,
        "mission_time_s": None if r.mission_epochs is None else r.mission_epochs * step_s,
        "energy_J": None if r.energy_J is None else round(r.energy_J, 3),
        "cost": r.cost,
        "reserve": tfs - r.size,
        "pareto": r.counts in pareto,
        "reason": r.reason,
    } for r in search.rows]
    return {
        "prefer": search.prefer,
        "classes": [{"type": c.label, "robots": names(c.members)} for c in search.classes],
        "answer": names(search.records[search.answer].robots) if search.answer is not None else None,
        "rows": rows,
        "compositions": len(search.records),
        "bounds": len(search.bounds),
        "solved": search.count(*C.SOLVED),
        "ruled_out_by_bound": search.count(C.BOUND, C.PRUNED),
        "not_needed": search.count(C.NOT_NEEDED),
        "undecided": search.count(C.UNDECIDED),
        "not_reached": search.count(C.NOT_REACHED),
        "minimal_proven": search.minimal_proven,
    }


def _notes(result: MissionResult) -> list[str]:
    """The terrain's notes, and what reachability means for ERR."""
    notes = list(result.terrain.notes) if result.terrain else []
    explorable = int(result.grid.explorable.sum())
    cut_off = explorable - result.reachable_cells
    if cut_off > 0:
        if result.mission.spec.conventions.err_of == "explorable":
            notes.append(f"{cut_off} of {explorable} explorable cells cannot be reached from the start; ERR counts "
                         "them (set conventions.err_of: reachable to count only the cells the fleet can reach)")
        else:
            notes.append(f"{cut_off} of {explorable} explorable cells cannot be reached from the start; ERR is a "
                         f"share of the {result.reachable_cells} reachable ones (conventions.err_of: reachable)")
    return notes + _homeless_note(result)


def _homeless_note(result: MissionResult) -> list[str]:
    """Return plans: the robots that cannot reach any depot from their start (no plan can send them)."""
    from sarplan.solvers.homing import robot_home

    entries = [e for e in (*result.tried, result.best_effort, result.max_coverage) if e is not None]
    robots = {r.robot_id: (e.problem, r) for e in entries for r in e.problem.robots}
    stuck = []
    for rid, (problem, r) in robots.items():
        if problem.returns and problem.depots and not np.isfinite(robot_home(problem, r).steps[r.start_cell]):
            stuck.append(f"{rid} (cell {list(problem.grid.row_col(r.start_cell))})")
    if not stuck:
        return []
    them, names = "it" if len(stuck) == 1 else "them", ", ".join(stuck[:6]) + (" ..." if len(stuck) > 6 else "")
    return [f"return: no depot can be reached from the start of {names} (the way is closed): no plan can send "
            f"{them} and bring {them} back (docs/return.md)"]


def plan_document(result: MissionResult) -> dict:
    """The whole plan (plan.json): the mission it answers, the output set, summary, the chosen
    plan's routes and timelines (schema: ``sarplan.report.document``).

    The chosen plan is the answer; without one, the earliest the whole fleet meets ERR
    beyond TRT, else the plan that explores the most by TRT. The most-coverage plan also goes
    in when it is not the chosen one (``max_coverage_plan``), so that every claim of the
    summary can be checked.
    """
    from sarplan.problem import build_problem
    from sarplan.validate.document import problem_fingerprint

    chosen = result.chosen
    m = result.mission
    costs = result.tried[-1].problem.costs if result.tried else None
    full = build_problem(m, m.spec.tfs, result.grid, costs)
    doc = {
        "schema_version": SCHEMA_VERSION,
        "mission": {"name": m.spec.name, "fingerprint": problem_fingerprint(full)},
        "files": output_names(result),
        "summary": summary(result),
        "plan": None,
        "max_coverage_plan": None,  # the most-coverage plan when it is not the chosen one
    }
    if chosen and chosen.outcome.plan:
        doc["plan"] = plan_to_dict(chosen.outcome.plan, chosen.problem)
    mc = result.max_coverage
    if mc is not None and mc is not chosen and mc.outcome.plan is not None:
        doc["max_coverage_plan"] = plan_to_dict(mc.outcome.plan, mc.problem)
    return doc


def output_names(result: MissionResult) -> list[str]:
    """The files of a run's output set (``OUTPUT_FILES`` order)."""
    chosen = result.chosen
    plan = chosen.outcome.plan if chosen is not None else None
    return expected_files(plan is not None, result.grid.crs is not None,
                          [r.robot_id for r in plan.routes] if plan is not None else ())


def expected_files(has_plan: bool, placed: bool, robot_ids=()) -> list[str]:
    """The output set of a run with (or without) a plan of these robots, on a placed (or abstract) area."""
    from sarplan.export import robot_files

    names = ["plan.json"]
    if has_plan:
        names += ["paths.csv", "coverage.csv", *REPORT_FILES]
    if placed:
        names += (["paths.geojson", "mission.kml"] if has_plan else []) + ["cells.geojson", "elevation.tif", "slope.tif"]
    return [n for n in OUTPUT_FILES if n in names] + (robot_files(robot_ids) if has_plan else [])


def plan_to_dict(plan: Plan, problem) -> dict:
    """A plan as a JSON-ready dict (legs as [start_epoch, src, dst, epochs, explores])."""
    return {
        "fleet_size": plan.fleet_size,
        "mission_epochs": plan.mission_epochs,
        "required_cells": problem.required_cells,
        "status": plan.info.status.value,
        "method": plan.info.method,
        "lower_bound_epochs": plan.info.lower_bound_epochs,
        "energy_status": plan.info.energy_status,
        "coverage": plan.coverage.tolist(),
        "explored_epoch": plan.explored_epoch.tolist(),
        "robots": [
            {
                "robot_id": r.robot_id,
                "profile": r.profile,
                "start_cell": r.start_cell,
                "energy_J": r.energy_J,
                "legs": [[g.start_epoch, g.src, g.dst, g.epochs, g.explores] for g in r.legs],
                "battery_J": r.battery_J.tolist(),
                **_finish_of_route(r),
                **_sensed_of_route(r),
            }
            for r, robot in zip(plan.routes, problem.robots)
        ],
        **({} if plan.end_epochs is None else {"end_epochs": plan.end_epochs}),
    }


def _sensed_of_route(r) -> dict:
    """The edge cells each leg's arrival senses (docs/zones.md), written only where there are some."""
    sensed = [[i, [int(c) for c in g.sensed]] for i, g in enumerate(r.legs) if g.sensed]
    return {"sensed_legs": sensed} if sensed else {}


def _finish_of_route(r) -> dict:
    """The return fields of a robot (docs/return.md), written only where the mission has them."""
    out = {}
    if r.off_epoch is not None:
        out["off_epoch"] = r.off_epoch
    swaps = [i for i, g in enumerate(r.legs) if g.swap]
    if swaps:
        out["swap_legs"] = swaps
    if r.no_return:
        out["no_return"] = [list(p) for p in r.no_return]
    return out


def plan_from_document(doc: PlanDocument, which: str = "plan") -> Plan | None:
    """A plan of a parsed plan file (``sarplan.report.document.read_plan_document``): ``plan``
    or ``max_coverage_plan``; None if the file has none."""
    p = getattr(doc, which)
    if p is None:
        return None
    routes = tuple(
        RobotRoute(
            robot_id=r.robot_id,
            profile=r.profile,
            start_cell=r.start_cell,
            legs=tuple(Leg(*leg, swap=i in set(r.swap_legs), sensed=tuple(dict(r.sensed_legs).get(i, ())))
                       for i, leg in enumerate(r.legs)),
            battery_J=np.asarray(r.battery_J, dtype=float),
            energy_J=float(r.energy_J),
            off_epoch=r.off_epoch,
            no_return=tuple(tuple(q) for q in r.no_return),
        )
        for r in p.robots
    )
    return Plan(
        routes=routes,
        mission_epochs=p.mission_epochs,
        coverage=np.asarray(p.coverage, dtype=np.int64),
        explored_epoch=np.asarray(p.explored_epoch, dtype=np.int64),
        n_explorable=0,
        info=SolveInfo(Status(p.status), p.method, p.lower_bound_epochs, 0.0, energy_status=p.energy_status),
        end_epochs=p.end_epochs,
    )


def paths_csv(plan: Plan, grid, step_s: float, per_step: bool = True) -> str:
    """robot, epoch, time_s, x_m, y_m, cell, battery_J, explored_fraction: a row per step
    (positions interpolated in moves) or, with ``per_step`` false (continuous timing), a row
    per leg departure; and one at the mission end. ``epoch`` counts planning steps."""
    centres = grid.centres_xy() + np.asarray(grid.origin_xy)
    explored_at = plan.coverage / max(plan.n_explorable, 1)
    # return plans: routes run past the mission end (the way back), coverage stays at its end value
    explored_at = np.concatenate([explored_at, np.full(plan.end - plan.mission_epochs, explored_at[-1])])
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["robot", "epoch", "time_s", "x_m", "y_m", "cell", "battery_J", "explored_fraction"])
    for r in plan.routes:
        for leg in r.legs:
            for k in range(leg.epochs if per_step else 1):
                t = leg.start_epoch + k
                f = k / leg.epochs
                xy = centres[leg.src] * (1 - f) + centres[leg.dst] * f
                cell = leg.src if k == 0 else -1  # -1: between cells
                w.writerow([r.robot_id, t, f"{t * step_s:g}", f"{xy[0]:.3f}", f"{xy[1]:.3f}", cell,
                            f"{r.battery_J[t]:.3f}", f"{explored_at[t]:.6f}"])
        t = plan.end
        end = r.end_cell
        xy = centres[end]
        w.writerow([r.robot_id, t, f"{t * step_s:g}", f"{xy[0]:.3f}", f"{xy[1]:.3f}", end,
                    f"{r.battery_J[t]:.3f}", f"{explored_at[t]:.6f}"])
    return buf.getvalue()


def report_steps(plan: Plan, step_s: float, report_s: float) -> np.ndarray:
    """The planning steps at which coverage is reported: every ``report_s`` seconds and the mission end."""
    every = max(1, int(round(report_s / step_s)))
    steps = np.arange(0, plan.mission_epochs + 1, every)
    return steps if steps[-1] == plan.mission_epochs else np.append(steps, plan.mission_epochs)


def coverage_csv(plan: Plan, step_s: float, report_s: float | None = None) -> str:
    """epoch, time_s, explored_cells, explored_fraction: per reporting step (``report_s``,
    default every planning step) and at the mission end; ``epoch`` counts planning steps."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["epoch", "time_s", "explored_cells", "explored_fraction"])
    for t in report_steps(plan, step_s, report_s or step_s).tolist():
        c = int(plan.coverage[t])
        w.writerow([t, f"{t * step_s:g}", c, f"{c / max(plan.n_explorable, 1):.6f}"])
    return buf.getvalue()


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename.

    The file gets the mode the umask gives (like ``open``), not the 0600 of ``mkstemp``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(tmp, "x", newline="", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def paths_geojson(plan: Plan, grid, epoch_s: float) -> dict:
    """One WGS84 LineString per robot; each vertex's epoch, time and battery in properties."""
    from sarplan.terrain.geo import local_to_lonlat

    centres = grid.centres_xy()
    feats = []
    for r in plan.routes:
        cells = r.cells
        epochs = [0] + [leg.start_epoch + leg.epochs for leg in r.legs]
        lonlat = local_to_lonlat(grid, centres[cells])
        coords = [[round(float(x), 8), round(float(y), 8)] for x, y in lonlat]
        if len(coords) == 1:  # a LineString needs two positions: the robot never moved
            coords = coords * 2
            epochs = epochs * 2
        feats.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "robot": r.robot_id,
                "profile": r.profile,
                "epoch": epochs,
                "time_s": [e * epoch_s for e in epochs],
                "battery_J": [round(float(r.battery_J[e]), 3) for e in epochs],
                "energy_J": round(r.energy_J, 3),
            },
        })
    return {"type": "FeatureCollection", "features": feats}


def write_outputs(result: MissionResult, out_dir: Path | str, draw=None) -> list[Path]:
    """Write a run's output set into ``out_dir``: plan.json, paths.csv, coverage.csv,
    the plots (PNG and SVG), report.html and the per-robot exports (robots/); on a
    placed area also paths.geojson, mission.kml, cells.geojson (WGS84) and elevation.tif /
    slope.tif (planning CRS). Returns the paths written (docs/reports.md).

    All files are written into a staging folder inside ``out_dir`` first and moved into
    place only when all were written (plan.json last); sarplan's files from an earlier run
    that are not in the new set are removed; other files in the folder are left alone. On
    any failure the earlier set stays as it was. ``draw(view, folder)`` writes the plots,
    report.html and exports (default ``sarplan.report.html.write_report``). An empty path is
    refused (``InputError``): it would mean the current folder.
    """
    if out_dir is None or not str(out_dir).strip():
        raise InputError("--out: the output folder is an empty path (give a folder, e.g. --out out/mission)")
    out_dir = Path(out_dir)
    names = output_names(result)
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_dir))
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot create the output folder: {exc.strerror or exc}") from None
    done = False
    try:
        _write_set(result, stage, names, draw)
        from sarplan.solvers.backend import sigint_stops

        with sigint_stops():  # Ctrl-C waits for the set to be in place (milliseconds), then stops the run
            _move_into_place(stage, out_dir, names)
        done = True
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot write the outputs: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if created and not done and not any(out_dir.iterdir()):
            out_dir.rmdir()
    return [out_dir / n for n in names]


def _write_set(result: MissionResult, stage: Path, names: list[str], draw) -> None:
    """Every file of the set into the (private, empty) staging folder."""
    m = result.mission
    epoch_s = m.step_s
    grid = result.grid
    chosen = result.chosen
    plan = chosen.outcome.plan if chosen else None
    texts = {"plan.json": json.dumps(plan_document(result), indent=1, allow_nan=False)}
    if plan is not None:
        texts["paths.csv"] = paths_csv(plan, grid, epoch_s, per_step=not m.continuous)
        texts["coverage.csv"] = coverage_csv(plan, epoch_s, m.spec.epoch_s)
    if grid.crs is not None:
        from sarplan.terrain.export import cells_geojson

        texts["cells.geojson"] = json.dumps(cells_geojson(grid, plan.explored_epoch if plan else None, epoch_s),
                                            allow_nan=False)
        if plan is not None:
            texts["paths.geojson"] = json.dumps(paths_geojson(plan, grid, epoch_s), allow_nan=False)
    for name, text in texts.items():
        with open(stage / name, "x", newline="", encoding="utf-8") as fh:
            fh.write(text)
    if grid.crs is not None:
        from sarplan.terrain.export import write_terrain_geotiffs

        write_terrain_geotiffs(grid, stage)
    if plan is not None:
        from sarplan.report.samples import run_view

        if draw is None:
            from sarplan.report.html import write_report as draw
        draw(run_view(result), stage)
    missing = [n for n in names if not (stage / n).is_file()]
    if missing:
        raise RuntimeError(f"output set incomplete: {', '.join(missing)} not written")


def _move_into_place(stage: Path, out_dir: Path, names: list[str]) -> None:
    """Rename the staged files over the old ones, remove stale ones, plan.json last."""
    from sarplan.export import ROBOT_DIR, ROBOT_SUFFIXES

    for name in names:
        if name != "plan.json":
            (out_dir / name).parent.mkdir(exist_ok=True)
            os.replace(stage / name, out_dir / name)
    for name in OUTPUT_FILES + LEGACY_FILES:
        if name not in names:
            (out_dir / name).unlink(missing_ok=True)
    robots = out_dir / ROBOT_DIR
    if robots.is_dir():  # per-robot exports of an earlier run (other robots) go too
        for old in robots.iterdir():
            if old.name.endswith(ROBOT_SUFFIXES) and f"{ROBOT_DIR}/{old.name}" not in names:
                old.unlink(missing_ok=True)
        if not any(robots.iterdir()):
            robots.rmdir()
    os.replace(stage / "plan.json", out_dir / "plan.json")
