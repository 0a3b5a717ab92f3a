"""Fleet sizing: the paper's Mission Planner (Algorithm 1), with bounds to skip fleet sizes.

k = 1 .. TFS: the first k whose plan meets ERR within TRT is the answer. A fleet size
whose lower bound already exceeds TRT is skipped unsolved. If no k <= TFS works, the
answer says why (time, battery, blocked area) and gives the best TFS robots can do:
the earliest they meet ERR beyond TRT (if they can at all), and what they explore by TRT.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field, replace

from sarplan.grid import build_grid
from sarplan.mission import Mission
from sarplan.problem import build_problem, fleet_costs
from sarplan.solvers import SolveOutcome, SolverOptions, solve
from sarplan.solvers.bounds import explain_unreachable, lower_bound
from sarplan.solvers.constructive import greedy_walks
from sarplan.solvers.timeline import assemble_plan, battery_ok
from sarplan.types import Grid, Problem, SolveInfo, Status, TerrainReport
from sarplan.validate import validate_plan


class PlanInvalidError(RuntimeError):
    """A solver produced a plan the independent validator rejects (a bug, never user error)."""


@dataclass
class FleetSizeResult:
    """One fleet size tried: its problem and how solving it ended."""

    fleet_size: int
    problem: Problem
    outcome: SolveOutcome


@dataclass
class MissionResult:
    """The Mission Planner's answer and everything tried on the way."""

    mission: Mission
    grid: Grid
    terrain: TerrainReport | None
    tried: list[FleetSizeResult] = field(default_factory=list)
    answer: FleetSizeResult | None = None  # smallest fleet meeting ERR within TRT
    best_effort: FleetSizeResult | None = None  # when no fleet <= TFS meets TRT
    reason: str = ""  # why the mission cannot be met, when it cannot
    minimal_proven: bool = True  # False if a smaller fleet was left undecided by a time limit
    solve_time_s: float = 0.0

    @property
    def feasible(self) -> bool:
        """True when some fleet size meets ERR within TRT."""
        return self.answer is not None


def options_of(mission: Mission) -> SolverOptions:
    """The solver options a mission file asks for."""
    s = mission.spec.solver
    return SolverOptions(
        method=s.method,
        backend=s.backend,
        time_limit_s=s.time_limit_s,
        energy_tiebreak=s.energy_tiebreak,
        energy_time_limit_s=s.energy_time_limit_s,
        seed=s.seed,
    )


def plan_mission(
    mission: Mission, options: SolverOptions | None = None, progress=None, solve_progress=None
) -> MissionResult:
    """Run the Mission Planner on a mission: minimum fleet, its plan, every fleet size tried.

    ``progress(k, outcome)`` is called after each fleet size; ``solve_progress(k, elapsed_s,
    incumbent, bound)`` during long solves.
    """
    t0 = time.perf_counter()
    options = options or options_of(mission)
    grid, terrain = build_grid(mission)
    costs = fleet_costs(mission, grid)
    trt = mission.trt_epochs
    result = MissionResult(mission, grid, terrain)
    for k in range(1, mission.spec.tfs + 1):
        problem = build_problem(mission, k, grid, costs, horizon_epochs=trt)
        bound = lower_bound(problem)
        if bound.lower_bound_epochs is None:
            out = SolveOutcome(Status.SKIPPED, None, None, 0.0, "bound: " + bound.reason, "bound")
            result.tried.append(FleetSizeResult(k, problem, out))
            if progress:
                progress(k, out)
            continue
        tick = (lambda *a, k=k: solve_progress(k, *a)) if solve_progress else None
        out = solve(problem, options, progress=tick)
        _check(problem, out)
        entry = FleetSizeResult(k, problem, out)
        result.tried.append(entry)
        if progress:
            progress(k, out)
        if out.plan is not None and out.plan.mission_epochs <= trt:
            result.answer = entry
            break
        if out.status is Status.TIME_LIMIT:
            result.minimal_proven = False
    if result.answer is None:
        last = result.tried[-1]
        if last.outcome.status in (Status.TIME_LIMIT, Status.FEASIBLE):
            result.reason = f"undecided with {last.fleet_size} robots: {last.outcome.reason}"
        else:
            result.reason = explain_unreachable(last.problem, trt) or last.outcome.reason
        result.best_effort = _best_effort(mission, grid, costs, options)
    result.solve_time_s = time.perf_counter() - t0
    return result


def _best_effort(mission: Mission, grid: Grid, costs, options: SolverOptions) -> FleetSizeResult:
    """All TFS robots with a longer horizon: the earliest they can meet ERR, if ever."""
    trt = mission.trt_epochs
    horizon = mission.spec.max_horizon_epochs or max(4 * trt, trt + 50)
    problem = build_problem(mission, mission.spec.tfs, grid, costs, horizon_epochs=horizon)
    out = solve(problem, options)
    if out.plan is None:  # ERR out of reach at all: what can the fleet explore by TRT?
        problem, out = _max_coverage(problem, trt, options, out)
    _check(problem, out)
    return FleetSizeResult(mission.spec.tfs, problem, out)


def _max_coverage(problem: Problem, trt: int, options: SolverOptions, failed: SolveOutcome):
    """A plan exploring as much as the fleet can by TRT (its ERR is what it reaches)."""
    wide = replace(problem, required_cells=problem.n_explorable, horizon_epochs=trt)
    raw = greedy_walks(wide, trt, random.Random(options.seed), noise=0.0)
    info = SolveInfo(Status.INFEASIBLE, "constructive (max coverage)", failed.lower_bound_epochs, 0.0, failed.reason)
    probe = assemble_plan(wide, raw, info, trim=False)
    reached = int(probe.coverage[-1])
    if reached == 0:
        return problem, failed
    capped = replace(problem, required_cells=reached, horizon_epochs=trt)
    plan = assemble_plan(capped, raw, info)
    if not battery_ok(capped, plan):
        return problem, failed
    return capped, SolveOutcome(Status.INFEASIBLE, plan, failed.lower_bound_epochs, failed.solve_time_s, failed.reason,
                                "constructive (max coverage)")


def _check(problem: Problem, out: SolveOutcome) -> None:
    if out.plan is None:
        return
    rep = validate_plan(problem, out.plan)
    if not rep.ok:
        raise PlanInvalidError("solver produced an invalid plan:\n" + "\n".join(rep.errors[:10]))


__all__ = ["plan_mission", "MissionResult", "FleetSizeResult", "PlanInvalidError", "options_of"]
