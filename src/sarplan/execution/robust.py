"""Fleet size under uncertainty: the least fleet that meets ERR within TRT in at least P % of N
seeded runs with the mission's fault rates (``sarplan plan --robust P --runs N``).

From the nominal answer (``fleet.plan_mission``) upwards, each fleet size is planned as the
Mission Planner plans it (the first k robots of its joining order, the mission's solver
options) and flown N times through the ordinary batch path (``batch.run_many``: a local
process pool, or a Dask cluster), seeds S .. S + N - 1, each run with its own random faults
(``faults.draw_events``) and speed, power and friction variation. A run that crashes counts
as a run that failed. The first size whose share of runs meeting ERR within TRT reaches P %
is the answer.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

SHARE_EPS = 1e-12  # the share of runs compares with P / 100 up to rounding


@dataclass
class RobustResult:
    """The robust fleet (None when no size up to TFS reaches P %) and every size flown."""

    percent: float
    runs: int
    seed: int
    fleet_size: int | None = None
    robots: list[str] = field(default_factory=list)
    sizes: list[dict] = field(default_factory=list)
    reason: str = ""
    note: str = ""

    def as_dict(self) -> dict:
        return {"percent": self.percent, "runs": self.runs, "seed": self.seed, "fleet_size": self.fleet_size,
                "robots": self.robots, "sizes": self.sizes, "reason": self.reason, "note": self.note}


def robust_fleet(mission_path: str, nominal, options, percent: float, runs: int, seed: int = 0,
                 scheduler: str | None = None, workers: int = 2) -> RobustResult:
    """The least fleet meeting ERR within TRT in at least ``percent`` % of ``runs`` seeded runs."""
    out = RobustResult(percent, runs, seed)
    if nominal.mission.spec.faults is None:
        out.note = "the mission gives no fault rates (faults:): the runs differ only in speed, power and friction"
    if nominal.answer is None:
        out.reason = "no fleet up to TFS meets ERR within TRT even without faults"
        return out
    mission = nominal.mission
    for k in range(nominal.answer.fleet_size, mission.spec.tfs + 1):
        if k == nominal.answer.fleet_size:
            entry = nominal.answer
        else:
            entry = _plan_size(nominal.sizing, k, options)  # the sizer's joining order, ERR basis and costs
        if entry is None:
            out.sizes.append({"fleet_size": k, "robots": [], "planned_s": None, "p_meets_trt": None,
                              "p_meets_err": None, "failed_runs": [], "note": "no plan within TRT was found"})
            continue
        row = _fly(mission_path, nominal, entry, options, runs, seed, scheduler, workers)
        out.sizes.append(row)
        if row["p_meets_trt"] + SHARE_EPS >= percent / 100.0:
            out.fleet_size, out.robots = entry.fleet_size, entry.robot_ids
            return out
    out.reason = f"no fleet up to TFS ({mission.spec.tfs}) meets ERR within TRT in {percent:g} % of {runs} runs"
    return out


def _plan_size(sizing, k: int, options):
    """The Mission Planner's plan for the first ``k`` robots of its joining order, if it meets TRT."""
    from sarplan.fleet import FleetSizeResult, check_plan
    from sarplan.solvers import solve

    problem = sizing.problem(k)
    solved = solve(problem, options)
    check_plan(problem, solved)
    if solved.plan is None or not solved.plan.done_by(sizing.mission.trt_epochs):
        return None
    return FleetSizeResult(k, problem, solved)


def plan_json_of(nominal, entry) -> str:
    """plan.json text of one fleet size's plan (the form ``sarplan simulate --plan`` flies)."""
    from sarplan.fleet import MissionResult
    from sarplan.report import plan_document

    if entry is nominal.answer:
        return json.dumps(plan_document(nominal))
    one = MissionResult(nominal.mission, nominal.grid, nominal.terrain, tried=[entry], answer=entry,
                        verdict="feasible", minimal_proven=False, reachable_cells=nominal.reachable_cells,
                        required_cells=nominal.required_cells)
    return json.dumps(plan_document(one))


def _fly(mission_path: str, nominal, entry, options, runs: int, seed: int, scheduler, workers) -> dict:
    """N seeded runs of one fleet size's plan: the shares meeting ERR and ERR within TRT."""
    from sarplan.execution.batch import REPLAN_WORK_LIMIT, SimJob, run_many

    plan_json = plan_json_of(nominal, entry)
    work = options.work_limit or REPLAN_WORK_LIMIT
    check = "file" if entry is nominal.answer else "plan"  # a larger fleet's plan is not a Mission Planner answer
    jobs = [SimJob(mission_path, plan_json, None, seed + i, i, work_limit=work, check=check) for i in range(runs)]
    summaries = run_many(jobs, scheduler, workers)
    ok = [s for s in summaries if "error" not in s]
    step = entry.problem.epoch_s
    return {
        "fleet_size": entry.fleet_size, "robots": entry.robot_ids,
        "planned_s": entry.outcome.plan.mission_epochs * step,
        "p_meets_trt": sum(s["meets_trt"] for s in ok) / runs,  # a crashed run is a run that failed
        "p_meets_err": sum(s["meets_err"] for s in ok) / runs,
        "failed_runs": [{"run": s["run"], "seed": s["seed"], "error": s["error"]} for s in summaries if "error" in s],
        "note": "",
    }
