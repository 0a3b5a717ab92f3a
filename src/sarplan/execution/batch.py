"""Seeded runs: one function from a picklable job to a picklable summary, run on a local
process pool or an existing Dask cluster (``dask.distributed``), the same numbers for the
same seeds wherever they run. Traces per run: Parquet (pyarrow) and CSV.
"""

from __future__ import annotations

import hashlib
import io
import json
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPLAN_WORK_LIMIT = 2000  # replans are deterministic by default: steps per search (solvers/budget.py)
REPLAN_TIME_S = 5.0  # and never longer than this per replan (a safety cap)
CHUNK_S = 10.0  # the run checks whether anything is left to do this often (simulated s)
END_SLACK = 2.0  # a run stops when nothing is left to do, or at this many TRTs


@dataclass(frozen=True)
class SimJob:
    """One run: the mission file, the plan file's text, the event file's data, a seed."""

    mission_path: str
    plan_json: str
    events: dict | None = None
    seed: int = 0
    run: int = 0
    nominal: bool = False  # no variation at all (events still apply)
    out_dir: str | None = None  # traces written here (run_<n>.parquet / .csv)
    work_limit: int | None = REPLAN_WORK_LIMIT
    replan_time_s: float = REPLAN_TIME_S
    dt_s: float | None = None
    # "file": re-check the plan file as sarplan validate does; "plan": only its plan (legal and true to its
    # claims for the mission), for plans that are not a Mission Planner answer (plan --robust's larger fleets)
    check: str = "file"


def load_inputs(job: SimJob):
    """(mission, problem, plan, event file) of a job."""
    from sarplan.errors import InputError
    from sarplan.execution.events import check_against, parse_events
    from sarplan.grid import build_grid
    from sarplan.mission import load_mission
    from sarplan.problem import fleet_costs
    from sarplan.report.document import read_plan_document
    from sarplan.validate.document import check_plan_file

    mission = load_mission(job.mission_path)
    doc = read_plan_document(job.plan_json, "plan file")
    if doc.plan is None:
        raise InputError("plan file: field 'plan': the file holds no plan to fly")
    grid, _ = build_grid(mission)
    if job.check == "plan":
        plan, problem = _plan_only(doc, mission, grid)
    else:
        rep, plan, problem = check_plan_file(doc, mission, grid, fleet_costs(mission, grid), "plan file")
        if not rep.valid:  # a plan that is not true for this mission is not flown
            raise InputError("\n".join(f"plan file: invalid: {e}" for e in rep.errors[:10]))
    events = parse_events(job.events or {}, "events")
    check_against(events, [r.robot_id for r in plan.routes], grid.rows, grid.cols, "events", grid.blocked)
    return mission, problem, plan, events


def _plan_only(doc, mission, grid):
    """(plan, problem) of a plan document whose plan alone is checked: this mission's, legal, true to its claims."""
    from dataclasses import replace

    from sarplan.errors import InputError
    from sarplan.problem import build_problem, fleet_costs, problem_of_robots
    from sarplan.report import plan_from_document
    from sarplan.validate import validate_plan
    from sarplan.validate.document import problem_fingerprint

    costs = fleet_costs(mission, grid)
    if doc.mission.fingerprint != problem_fingerprint(build_problem(mission, mission.spec.tfs, grid, costs)):
        raise InputError("plan file: invalid: mission.fingerprint: the plan was made for another mission")
    plan = plan_from_document(doc)
    problem = problem_of_robots(mission, grid, costs, [r.robot_id for r in plan.routes], "plan file", "plan.robots")
    plan = replace(plan, n_explorable=problem.basis_cells)
    rep = validate_plan(problem, plan)
    if not rep.ok:
        raise InputError("\n".join(f"plan file: invalid: {e}" for e in rep.errors[:10]))
    return plan, problem


def simulate_run(job: SimJob) -> dict:
    """Fly one run; a picklable (JSON) summary. A run that fails is reported with its seed."""
    try:
        return _simulate(job)
    except Exception as exc:  # one crashed run must not lose the others
        return {"run": job.run, "seed": job.seed, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


def _simulate(job: SimJob) -> dict:
    from sarplan.execution.executor import DT_S, Executor
    from sarplan.execution.model import DEFAULT_VARIATION
    from sarplan.solvers import SolverOptions

    mission, problem, plan, events = load_inputs(job)
    if job.nominal:
        variation = {}
    elif events.variation is not None:
        variation = events.variation.model_dump()
    else:
        variation = DEFAULT_VARIATION
    options = SolverOptions(time_limit_s=job.replan_time_s, work_limit=job.work_limit, energy_tiebreak=False)
    ex = Executor(problem, plan, mission, variation, job.seed, job.dt_s or DT_S, options)
    end = END_SLACK * max(problem.trt_epochs, plan.mission_epochs) * problem.epoch_s
    queue = sorted(events.events + _drawn(job, mission, problem, events, end), key=lambda e: e.time_s)
    while ex.t < end - 1e-9:
        nxt = min(ex.t + CHUNK_S, end)
        chunk = [e for e in queue if e.time_s < nxt - 1e-9 or nxt >= end]
        queue = queue[len(chunk):]
        ex.advance(nxt, chunk)
        if ex.done() and not queue:
            break
    table = trace_table(ex)
    csv_text = trace_csv(table)
    digest = hashlib.sha256(csv_text.encode()).hexdigest()
    if job.out_dir:
        write_trace(table, csv_text, Path(job.out_dir), job.run)
    return summarise(ex, problem, plan, job, digest, mission.spec.epoch_s)


def _drawn(job: SimJob, mission, problem, events, span_s: float) -> list:
    """The run's random faults: the event file's rates, else the mission's (none without either)."""
    from sarplan.execution.faults import draw_events

    rates = events.faults or mission.spec.faults
    if rates is None:
        return []
    return draw_events(rates, [r.robot_id for r in problem.robots], problem.grid, span_s, job.seed)


def summarise(ex, problem, plan, job: SimJob, digest: str, report_s: float | None = None) -> dict:
    """Planned against executed, and what happened (replan solve times apart: wall-clock).

    Coverage is given at every ``report_s`` (the mission's ``epoch_s``: the epoch in epoch
    timing, the reporting step in continuous timing) and at the planned mission end."""
    from sarplan.report import report_steps

    step = problem.epoch_s
    tr = ex.trace
    robots = []
    for spec, route, r in zip(problem.robots, plan.routes, ex.robots):
        robots.append({"robot": r.rid, "status": r.status, "planned_energy_J": round(float(route.energy_J), 3),
                       "energy_J": round(float(spec.battery_J - r.battery_J + r.swapped_in_J), 3),
                       "cells_after_online": r.cells_after_online})
    times = ex.coverage_times()
    steps = report_steps(plan, step, report_s or step)
    executed = np.searchsorted(times, steps * step + 1e-9, side="right")
    completion = ex.completion_s()
    return {
        "run": job.run, "seed": job.seed,
        "planned_completion_s": plan.mission_epochs * step,
        "completion_s": completion,
        "trt_s": problem.trt_epochs * step,
        "meets_err": completion is not None,
        "meets_trt": completion is not None and completion <= problem.trt_epochs * step + 1e-9,
        "required_cells": int(ex.required),
        "explored_cells": int(times.size),
        "coverage_at_s": [round(float(t), 6) for t in steps * step],
        "coverage_planned": [int(plan.coverage[t]) for t in steps],
        "coverage_executed": [int(c) for c in executed],
        "coverage_times_s": [round(float(t), 6) for t in times],
        "robots": robots,
        "robots_lost": [r.rid for r in ex.robots if r.status != "available"],
        "events": ex.events,
        "replans": [{k: v for k, v in rp.items() if k != "solve_time_s"} for rp in ex.replans],
        "replan_solve_times_s": [round(rp["solve_time_s"], 4) for rp in ex.replans],  # wall clock: not repeatable
        "simulated_s": round(ex.t, 6),
        "trace_rows": len(tr["time_s"]),
        "trace_sha256": digest,
    }


def trace_table(ex):
    """The run's per-robot time series as a pyarrow table (columns ``Executor.trace_columns``)."""
    import pyarrow as pa

    trace = ex.trace
    return pa.table({c: trace[c] for c in ex.trace_columns})


def trace_csv(table) -> str:
    """CSV text of a trace table (fixed number formats: the same run gives the same bytes)."""
    cols = table.column_names
    data = [table.column(c).to_pylist() for c in cols]
    out = io.StringIO()
    out.write(",".join(cols) + "\n")
    for row in zip(*data):
        out.write(",".join(f"{v:.6f}" if isinstance(v, float) else "" if v is None else str(v) for v in row) + "\n")
    return out.getvalue()


def write_trace(table, csv_text: str, out_dir: Path, run: int) -> list[Path]:
    """run_<n>.parquet (of ``table``) and run_<n>.csv (``csv_text``: ``trace_csv(table)``) in ``out_dir``."""
    import pyarrow.parquet as pq

    out_dir.mkdir(parents=True, exist_ok=True)
    pq_path, csv_path = out_dir / f"run_{run}.parquet", out_dir / f"run_{run}.csv"
    pq.write_table(table, pq_path)
    csv_path.write_text(csv_text)
    return [pq_path, csv_path]


def run_many(jobs: list[SimJob], scheduler: str | None = None, workers: int = 2, cluster=None) -> list[dict]:
    """Every job through ``simulate_run``: on a Dask cluster (``scheduler`` address, or a ``cluster``
    object) or a local process pool; summaries in job order."""
    if scheduler or cluster is not None:
        from distributed import Client

        with Client(cluster if cluster is not None else scheduler) as client:
            futures = client.map(simulate_run, jobs, pure=False)
            return client.gather(futures)
    if len(jobs) == 1 or workers <= 1:
        return [simulate_run(j) for j in jobs]
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(simulate_run, jobs))


def aggregate(summaries: list[dict]) -> dict:
    """Distributions over runs: completion time, coverage reached, energy per robot, share meeting ERR/TRT."""
    ok = [s for s in summaries if "error" not in s]
    done = [s["completion_s"] for s in ok if s["completion_s"] is not None]
    energy: dict[str, list[float]] = {}
    for s in ok:
        for r in s["robots"]:
            energy.setdefault(r["robot"], []).append(r["energy_J"])
    stats = lambda v: ({"min": min(v), "mean": float(np.mean(v)), "max": max(v)} if v else None)  # noqa: E731
    return {
        "runs": len(summaries), "failed": [{"run": s["run"], "seed": s["seed"], "error": s["error"]}
                                           for s in summaries if "error" in s],
        "completion_s": stats(done),
        "explored_fraction": stats([s["explored_cells"] / max(s["required_cells"], 1) for s in ok]),
        "p_meets_err": len(done) / max(len(ok), 1),
        "p_meets_trt": sum(s["meets_trt"] for s in ok) / max(len(ok), 1),
        "energy_J": {k: stats(v) for k, v in energy.items()},
    }


def summary_json(summaries: list[dict], agg: dict) -> str:
    return json.dumps({"aggregate": agg, "runs": summaries}, indent=1, sort_keys=True, default=str)
