"""Solvers: take a Problem and limits, return the best Plan found and what is proven about it.

``solve`` picks the method. In continuous timing the exact MILP is not used (its proofs
would hold for the travel times rounded up to the step, not for the real ones): plans come
from the constructive and large-area planners, proven against the bound (docs/timing.md). The exact path (``milp``, and ``auto`` where practical):
lower bound, a constructive incumbent, stop at once if it meets the bound, else the
tightened covering MILP for T = bound, bound + 1, ... (each infeasible T raises the
proven bound), then least energy at the optimal T. ``large`` (and ``auto`` on large problems): the large-area planner
(``solvers/large``). ``rp`` solves the paper's RP formulation directly (reference).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from sarplan.solvers.backend import solve_milp
from sarplan.solvers.bounds import bound_or_infeasible, stop_bound
from sarplan.solvers.budget import Budget
from sarplan.solvers.constructive import constructive_plan, legs_of
from sarplan.solvers.large import exact_is_practical, plan_kind, solve_large
from sarplan.solvers.milp import build_cover_model
from sarplan.solvers.timeline import assemble_plan, battery_ok, plan_energy
from sarplan.types import Plan, Problem, SolveInfo, Status

CONSTRUCTIVE_MAX_CELLS = 400  # above this, ``auto`` goes straight to the large-area planner
CONSTRUCTIVE_RUNS = 200  # greedy restarts at most before the exact path
STRICT_SHARE = 0.5  # share of the time left that the strict covering model may use first

# which MILP backends each method can use (checked when a mission is read)
METHOD_BACKENDS = {
    "auto": ("highs", "cpsat"),
    "milp": ("highs", "cpsat"),
    "large": ("highs", "cpsat"),  # the large-area planner solves no MILP; the backend is unused
    "rp": ("highs",),  # the paper's RP has continuous battery variables
}


def method_backend_problem(method: str, backend: str) -> str:
    """Why a method cannot run on a backend ('' when it can)."""
    if method not in METHOD_BACKENDS:
        return f"unknown method {method!r} (one of {', '.join(METHOD_BACKENDS)})"
    if backend not in METHOD_BACKENDS[method]:
        return f"method {method!r} runs on backend {' or '.join(METHOD_BACKENDS[method])}, not {backend!r}"
    return ""


@dataclass(frozen=True)
class SolverOptions:
    """How to solve: method, MILP backend, time limits (s), energy tie-break, seed, threads."""

    method: str = "auto"  # auto | milp | large | rp
    backend: str = "highs"  # highs | cpsat
    time_limit_s: float = 60.0
    energy_tiebreak: bool = True
    energy_time_limit_s: float = 0.3
    seed: int = 0
    threads: int = 2
    work_limit: int | None = None  # deterministic mode: steps per search loop (see solvers/budget.py)


def _spent(options: SolverOptions, budget) -> str:
    """What a search that stopped without a plan was given: its work limit, or its seconds."""
    if budget.deterministic:
        return f"within the work limit ({options.work_limit} steps per search)"
    return f"in {options.time_limit_s:.3g} s"


@dataclass(frozen=True)
class SolveOutcome:
    """Result of solving one fleet size: a plan (if any) and the proven facts.

    The one record of how the solve ended: the plan's ``info`` (what plan.json shows) is made
    from it, so the two can never disagree (only the plan's ``energy_status`` is its own)."""

    status: Status
    plan: Plan | None
    lower_bound_epochs: int | None
    solve_time_s: float
    reason: str = ""
    method: str = ""

    def __post_init__(self) -> None:
        if self.plan is not None:
            info = SolveInfo(self.status, self.method, self.lower_bound_epochs, self.solve_time_s, self.reason,
                             self.plan.info.energy_status)
            if info != self.plan.info:
                object.__setattr__(self, "plan", replace(self.plan, info=info))

    @property
    def gap(self) -> float | None:
        """Relative gap of the plan's mission time to the proven bound (None without either)."""
        if self.plan is None or self.lower_bound_epochs is None:
            return None
        return self.plan.gap()


def solve(
    problem: Problem, options: SolverOptions = SolverOptions(), horizon: int | None = None, progress=None
) -> SolveOutcome:
    """Plan the fleet of ``problem`` to meet ERR as early as possible within ``horizon`` epochs.

    ``method`` ``auto`` takes the exact path where it is practical and the large-area
    planner elsewhere; ``progress(elapsed_s, incumbent_epochs, bound_epochs)`` is called
    as the plan or the bound improve (before every exact step, and by the large-area planner).
    """
    if options.method == "rp":
        from sarplan.solvers.rp import solve_rp

        return solve_rp(problem, options, horizon)
    if options.method == "large" or (options.method == "auto" and problem.n_explorable > CONSTRUCTIVE_MAX_CELLS):
        return solve_large(problem, options, horizon, progress=progress)
    t0 = time.perf_counter()
    budget = Budget.start(options.time_limit_s, options.work_limit)
    deadline = budget.deadline
    horizon = problem.horizon_epochs if horizon is None else horizon
    lb, infeasible = bound_or_infeasible(problem, horizon, t0)
    if infeasible is not None:
        return infeasible
    greedy_s = budget.clock_budget_s(min(0.02 + 0.001 * problem.grid.n_cells, 0.2 * options.time_limit_s))
    stop = stop_bound(problem, horizon, lb)
    best = constructive_plan(problem, horizon, time_budget_s=greedy_s, max_runs=budget.loop_steps(CONSTRUCTIVE_RUNS),
                             stop_at=stop, seed=options.seed)
    method = "bound+constructive"
    upper = best.mission_epochs if best is not None else horizon + 1
    proven = lb
    timed_out = heuristic_only = recheck_failed = False
    if problem.continuous and upper <= stop:
        heuristic_only = True  # the least time the rounded-up model allows: nothing to search for
    elif proven < upper and (not exact_models(problem) or options.method == "auto" and (
            problem.continuous or not exact_is_practical(problem, horizon))):
        # the MILP would not finish, or (continuous timing) would prove only the rounded-up
        # model's infeasibility, not the real one's: improve with the large-area planner instead
        heuristic_only = True
        left = replace(options, time_limit_s=max(0.1, deadline - time.perf_counter()))
        other = solve_large(problem, left, horizon, progress=progress)
        if other.plan is not None and other.plan.mission_epochs < upper:
            best, upper, method = other.plan, other.plan.mission_epochs, f"{method}+{other.method}"
    while proven < upper and proven <= horizon and not heuristic_only:
        if progress:
            progress(time.perf_counter() - t0, None if best is None else best.mission_epochs, proven)
        step = _exact_step(problem, proven, options, budget)
        method = f"bound+constructive+milp:{options.backend}"
        if step == "infeasible":
            proven += 1
            continue
        if isinstance(step, Plan):
            best, upper = step, step.mission_epochs  # feasible at T = proven: optimal
        elif step == "recheck_failed":  # T stays undecided
            recheck_failed = True
        else:
            timed_out = True
        break
    elapsed = time.perf_counter() - t0
    if best is None:
        if proven > horizon:
            reason = f"no plan meets ERR within {horizon} epochs (proven by the MILP: time and battery)"
            return SolveOutcome(Status.INFEASIBLE, None, proven, elapsed, reason, method)
        if recheck_failed:
            reason = (f"the MILP's plan for {proven} epochs failed the battery re-check and no other plan was "
                      f"found; mission time is at least {proven} epochs")
            return SolveOutcome(Status.TIME_LIMIT, None, proven, elapsed, reason, method)
        return SolveOutcome(
            Status.TIME_LIMIT, None, proven, elapsed,
            f"no plan found {_spent(options, budget)}; mission time is at least {problem.span(proven)}", method,
        )
    status = Status.OPTIMAL if best.mission_epochs <= proven else Status.FEASIBLE
    energy_status = "heuristic"
    if budget.deterministic:
        # the energy MILP's root alone can take seconds that no work count bounds: not repeatable
        energy_status = "heuristic (no energy tie-break in deterministic mode)"
    elif (options.energy_tiebreak and exact_models(problem) and time.perf_counter() < deadline
          and exact_is_practical(problem, best.mission_epochs)):
        best, energy_status = _least_energy(problem, best, options, budget)
        method += "+energy"
    elapsed = time.perf_counter() - t0
    reason = ""
    if status is not Status.OPTIMAL:
        why = ("time limit" if timed_out else plan_kind(problem, best, stop) if heuristic_only
               else f"the MILP's plan for {proven} epochs failed the battery re-check" if recheck_failed
               else "not proven")
        reason = f"{why}: mission time proven >= {problem.span(proven)}"
    info = SolveInfo(status, method, proven, elapsed, reason, energy_status)
    return SolveOutcome(status, replace(best, info=info), proven, elapsed, reason, method)


def exact_models(problem: Problem) -> bool:
    """True when the MILP models the problem: they pay the base energy to the end and plan no way
    back, so a mission with a ``return`` section (power down, depots, swaps) is planned without them."""
    return not (problem.power_down or problem.returns)


def _exact_step(problem: Problem, T: int, options: SolverOptions, budget: Budget):
    """Decide whether ERR can be met by epoch ``T``: a Plan, or "infeasible" (proven),
    "recheck_failed" (the relaxation's plan breaks the battery rules, nothing else found)
    or "time_limit".

    Where no battery can bind, one aggregated model is exact. Otherwise the strict model
    (stricter than the rules: its plans always pass the re-check) is tried first with
    ``STRICT_SHARE`` of the time, since it finds plans much faster on some backends
    (CP-SAT); only the relaxation (looser than the rules) can prove infeasibility.
    """
    if budget.seconds_left() <= 0.05:
        return "time_limit"
    cm = build_cover_model(problem, T, minimise_energy=False)
    info = SolveInfo(Status.FEASIBLE, f"milp:{options.backend}", T, 0.0)
    if not cm.aggregated:
        strict = build_cover_model(problem, T, minimise_energy=False, strict=True)
        left = STRICT_SHARE * budget.seconds_left()
        if left > 0.05:
            res = _milp(strict.model, options, budget, left)
            if res.x is not None:
                plan = assemble_plan(problem, strict.routes(res.x, len(problem.robots)), info)
                if _fits(problem, plan, T):
                    return plan
    left = budget.seconds_left()  # building the models counts against the limit
    if left <= 0.05:
        return "time_limit"
    res = _milp(cm.model, options, budget, left)
    if res.status == "infeasible":
        return "infeasible"
    if res.x is None:
        return "time_limit"
    plan = assemble_plan(problem, cm.routes(res.x, len(problem.robots)), info)
    return plan if _fits(problem, plan, T) else "recheck_failed"


def _milp(model, options: SolverOptions, budget: Budget, seconds: float, **kw):
    """One MILP solve: within ``seconds``, and in deterministic mode within a node limit on one thread."""
    if budget.deterministic:
        return solve_milp(model, options.backend, seconds, threads=1, work_limit=budget.steps, **kw)
    return solve_milp(model, options.backend, seconds, threads=options.threads, **kw)


def _fits(problem: Problem, plan: Plan, T: int) -> bool:
    """The plan passes the route re-check and meets ERR by epoch T."""
    return plan.meets_err and plan.mission_epochs <= T and battery_ok(problem, plan)


def _least_energy(problem: Problem, plan: Plan, options: SolverOptions, budget: Budget) -> tuple[Plan, str]:
    """Among plans as fast as ``plan``, the one spending least energy (within the energy time limit)."""
    T = plan.mission_epochs
    t0 = time.perf_counter()
    cm = build_cover_model(problem, T, minimise_energy=True)
    warm = cm.encode(legs_of(plan), problem)
    left = min(budget.clock_budget_s(options.energy_time_limit_s - (time.perf_counter() - t0)), budget.seconds_left())
    if left <= 0.05:
        return plan, "heuristic"
    res = _milp(cm.model, options, budget, left, warm_start=warm, rel_gap=1e-4)
    if res.x is None:
        return plan, "heuristic"
    cand = assemble_plan(problem, cm.routes(res.x, len(problem.robots)), plan.info)
    if cand.meets_err and cand.mission_epochs <= T and battery_ok(problem, cand) and plan_energy(cand) < plan_energy(plan):
        plan = cand
    # the MILP's objective is motion + exploring energy; compare like with like
    base = sum(problem.costs[r.profile].base_epoch_J for r in problem.robots) * plan.mission_epochs
    spent = plan_energy(plan) - base
    if res.bound is None:
        return plan, "time limit"
    gap = max(0.0, (spent - res.bound) / abs(spent)) if spent else 0.0
    return plan, "optimal" if gap <= 1e-4 else f"gap {100 * gap:.1f}%"


__all__ = ["solve", "SolverOptions", "SolveOutcome", "METHOD_BACKENDS", "method_backend_problem"]
