"""Fleet sizing: the paper's Mission Planner (Algorithm 1), with bounds to skip fleet sizes.

Robots join the fleet most capable first (``sizing_order``: what each can explore by TRT
with its speed and battery), whatever order the mission lists them in. For k = 1 .. TFS
the first k whose plan meets ERR within TRT is the answer; robots of that plan that
explore nothing are left at base. Bounds are checked before any solve: the whole fleet
first (so "not even TFS robots can" is said at once), then a bisection finds the smallest
k the bound does not rule out; every smaller k is proven too small without being bounded
one by one (a plan for k robots is one for k + 1 with a robot waiting at its start, so a
bound for more robots is a bound for fewer).

If no k <= TFS meets ERR within TRT the answer is *infeasible* (every size proven too
small) or *undecided* (some size ended at the time limit), with the reason, and the best
efforts of all TFS robots: the earliest they meet ERR beyond TRT (if they can at all), and
the most cells they explore by TRT beside the bound on that number.

The time limit is that of the whole run: each fleet size gets at most ``SIZE_SHARE`` of
what is left (the largest fleet ``LAST_SIZE_SHARE``), the best efforts what remains.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field, replace

import numpy as np

from sarplan.fleet.composition import (MIN_SOLVE_S, SearchContext, can_wait, record_problem,  # MIN_SOLVE_S: no solve
                                       rules_out, search_compositions)  # is given less than this
from sarplan.grid import build_grid
from sarplan.mission import Mission
from sarplan.problem import (build_problem, err_basis_cells, fleet_costs, free_from_steps, member_cost_keys,
                             reachable_cells)
from sarplan.solvers import SolveOutcome, SolverOptions, solve
from sarplan.solvers.bounds import BoundResult, coverage_upper_bound, lower_bound
from sarplan.solvers.constructive import greedy_walks, legs_of
from sarplan.solvers.timeline import assemble_plan, battery_ok
from sarplan.types import ArcCosts, Grid, Plan, Problem, SolveInfo, Status, TerrainReport
from sarplan.validate import validate_plan

SIZE_SHARE = 0.5  # share of the time left that one fleet size may use
LAST_SIZE_SHARE = 0.75  # ... the whole fleet (the rest is for the best efforts)
BEST_EFFORT_SHARE = 0.5  # share of the time left that the most-coverage best effort's solve may use
COVERAGE_RUNS = 64  # greedy runs for the most-coverage best effort
COVERAGE_PROBES = 6  # solves that try to explore more than the greedy runs did


class PlanInvalidError(RuntimeError):
    """A solver produced a plan the independent validator rejects (a bug, never user error)."""


@dataclass
class FleetSizeResult:
    """One fleet size tried: its problem (the robots planned) and how solving it ended."""

    fleet_size: int
    problem: Problem
    outcome: SolveOutcome

    @property
    def robot_ids(self) -> list[str]:
        """The robots of this fleet size, in the order they joined."""
        return [r.robot_id for r in self.problem.robots]


@dataclass
class MissionResult:
    """The Mission Planner's answer and everything tried on the way."""

    mission: Mission
    grid: Grid
    terrain: TerrainReport | None
    tried: list[FleetSizeResult] = field(default_factory=list)
    answer: FleetSizeResult | None = None  # smallest fleet meeting ERR within TRT
    best_effort: FleetSizeResult | None = None  # TFS robots: earliest ERR beyond TRT
    max_coverage: FleetSizeResult | None = None  # TFS robots: most cells explored by TRT
    coverage_bound_cells: int | None = None  # no plan of TFS robots explores more by TRT
    reason: str = ""  # why the mission cannot be met (or is undecided)
    verdict: str = "infeasible"  # feasible | infeasible (proven) | undecided
    minimal_proven: bool = True  # False if a smaller fleet was left undecided
    reachable_cells: int = 0  # explorable cells some robot can reach from its start
    required_cells: int = 0  # cells ERR asks for
    solve_time_s: float = 0.0
    composition: object = None  # the composition search (sarplan.fleet.composition.CompositionSearch), if run
    sizing: "Sizing | None" = None  # the joining order, ERR basis and costs every fleet size shared

    @property
    def feasible(self) -> bool:
        """True when some fleet size meets ERR within TRT."""
        return self.answer is not None

    @property
    def chosen(self) -> FleetSizeResult | None:
        """The plan the outputs show: the answer, else the earliest ERR beyond TRT, else the most coverage."""
        for entry in (self.answer, self.best_effort, self.max_coverage):
            if entry is not None and entry.outcome.plan is not None:
                return entry
        return None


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
        work_limit=s.work_limit,
    )


@dataclass(frozen=True)
class Sizing:
    """What every fleet size shares: the mission, its grid and costs, the joining order."""

    mission: Mission
    grid: Grid
    costs: dict[str, ArcCosts]
    order: tuple[int, ...]
    basis: int
    _built: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def of(cls, mission: Mission, grid: Grid, costs: dict[str, ArcCosts]) -> "Sizing":
        """The Mission Planner's sizing of ``mission`` on ``grid``: its joining order and ERR basis."""
        return cls(mission, grid, costs, sizing_order(mission, grid, costs), err_basis_cells(mission, grid, costs))

    def problem(self, k: int, horizon: int | None = None) -> Problem:
        """The first ``k`` robots of the joining order, planned within ``horizon`` (default TRT);
        built once (for its bound and its solve)."""
        if (k, horizon) not in self._built:
            self._built[k, horizon] = build_problem(self.mission, k, self.grid, self.costs, horizon,
                                                    members=self.order, basis_cells=self.basis)
        return self._built[k, horizon]


def plan_mission(
    mission: Mission, options: SolverOptions | None = None, progress=None, solve_progress=None,
    grid: Grid | None = None, solver=solve,
) -> MissionResult:
    """Run the Mission Planner on a mission: minimum fleet, its plan, every fleet size tried.

    ``progress(k, outcome)`` is called after each fleet size; ``solve_progress(k, elapsed_s,
    incumbent, bound)`` during long solves. ``grid`` replaces the grid the mission describes
    (e.g. one with cells blocked by field reports); ``solver(problem, options, progress=)``
    replaces ``sarplan.solvers.solve`` for the fleet sizes.
    """
    t0 = time.perf_counter()
    options = options or options_of(mission)
    deadline = t0 + options.time_limit_s
    terrain = None
    if grid is None:
        grid, terrain = build_grid(mission)
    costs = fleet_costs(mission, grid)
    sizing = Sizing.of(mission, grid, costs)
    result = MissionResult(mission, grid, terrain, sizing=sizing)
    result.reachable_cells = int(reachable_cells(mission, grid, costs).sum())
    tfs, trt = mission.spec.tfs, mission.trt_epochs
    if _by_composition(mission):
        _plan_by_composition(result, sizing, options, deadline, solver, progress)
        result.solve_time_s = time.perf_counter() - t0
        return result
    screened = screen_by_bound(sizing, tfs, trt)
    for k in range(1, tfs + 1):
        problem = sizing.problem(k)
        result.required_cells = problem.required_cells
        if k in screened:
            out = screened[k]
        else:
            share = LAST_SIZE_SHARE if k == tfs else SIZE_SHARE
            limit = max(MIN_SOLVE_S, share * (deadline - time.perf_counter()))
            tick = (lambda *a, k=k: solve_progress(k, *a)) if solve_progress else None
            out = solver(problem, replace(options, time_limit_s=limit), progress=tick)
            check_plan(problem, out)
        entry = FleetSizeResult(k, problem, out)
        result.tried.append(entry)
        if progress:
            progress(k, out)
        if out.plan is not None and out.plan.done_by(trt):
            result.answer = _without_idle(entry)
            break
        if not _proven_too_small(out, trt):
            result.minimal_proven = False
    if result.answer is None:
        _explain_and_best_efforts(result, sizing, options, deadline, solver)
    result.verdict = "feasible" if result.answer else "infeasible" if result.minimal_proven else "undecided"
    if result.answer is not None and not _interchangeable(sizing.mission):
        result.minimal_proven = False  # only the first k of the joining order were tried
    result.solve_time_s = time.perf_counter() - t0
    return result


def sizing_order(mission: Mission, grid: Grid, costs: dict[str, ArcCosts]) -> tuple[int, ...]:
    """Order in which robots join the fleet: most cells it could explore by TRT first
    (``robot_capacity``). Ties go by the robot's figures and start, never by where the
    mission lists it."""
    keys = member_cost_keys(mission)

    def start_of(i: int) -> str:
        return mission.fleet[i].start.model_dump_json()

    return tuple(sorted(range(len(mission.fleet)),
                        key=lambda i: (-round(robot_capacity(mission, costs, i), 6), keys[i], start_of(i), i)))


def robot_capacity(mission: Mission, costs: dict[str, ArcCosts], i: int) -> float:
    """Cells robot ``i`` of the fleet could explore by TRT, roughly: the smaller of its time (TRT
    over its typical move's epochs) and its battery (its charge above the reserve, after the
    base energy of TRT epochs, over a typical cell's motion and exploring energy)."""
    spec, trt = mission.spec, mission.trt_epochs
    member, c = mission.fleet[i], costs[member_cost_keys(mission)[i]]
    moving = c.src != c.dst
    if not moving.any():
        return 0.0
    epochs = float(np.median(c.epochs[moving]))
    per_cell = float(np.median(c.energy_J[moving])) + float(np.median(c.explore_J)) + 1e-9
    charge = member.charge_J - member.profile.battery_J * spec.battery.reserve_percent / 100.0
    by_battery = max(0.0, charge - trt * c.base_epoch_J) / per_cell
    return min(trt / epochs, by_battery)


def screen_by_bound(sizing: Sizing, tfs: int, trt: int, bound_of=lower_bound) -> dict[int, SolveOutcome]:
    """Fleet sizes a lower bound proves unable to meet ERR within TRT, as SKIPPED outcomes.

    The whole fleet is bounded first. Where every robot can afford to wait at its start
    through TRT, a bound for j robots is one for every k < j (pad a k-robot plan with
    waiting robots), so a bisection over k needs about log2(TFS) bounds; otherwise every
    size is bounded on its own. ``bound_of(problem)`` computes one bound (``lower_bound``).
    """
    evaluated: dict[int, tuple[BoundResult, float]] = {}

    def bound(k: int) -> BoundResult:
        t = time.perf_counter()
        b = bound_of(sizing.problem(k))
        evaluated[k] = (b, time.perf_counter() - t)
        return b

    if bound(tfs).lower_bound_epochs is None:
        lo = tfs + 1
    elif all(can_wait(sizing.problem(tfs), trt)):  # every robot can wait: pad with waiting robots
        lo, hi = 1, tfs
        while lo < hi:
            mid = (lo + hi) // 2
            lo, hi = (mid + 1, hi) if bound(mid).lower_bound_epochs is None else (lo, mid)
    else:
        lo = next((k for k in range(1, tfs + 1) if bound(k).lower_bound_epochs is not None), tfs + 1)
    out = {}
    for k in range(1, min(lo, tfs + 1)):
        j = min(j for j, (b, _) in evaluated.items() if j >= k and b.lower_bound_epochs is None)
        b, spent = evaluated[j]
        why = b.reason if j == k else f"the bound rules out {j} robots ({b.reason}), so fewer cannot do it"
        out[k] = SolveOutcome(Status.SKIPPED, None, None, spent if j == k else 0.0, "bound: " + why, "bound")
    return out


def _interchangeable(mission: Mission, cost: bool = False) -> bool:
    """True when every robot of the fleet has the same figures, start, charge and availability
    (any k of them are alike), and with ``cost`` the same cost."""
    alike = {(m.start.model_dump_json(), m.charge_J, free_from_steps(mission, m), m.cost if cost else 0)
             for m in mission.fleet}
    return len(set(member_cost_keys(mission))) == 1 and len(alike) == 1


# --- fleet composition (sarplan.fleet.composition): which robots to send ---
def _by_composition(mission: Mission) -> bool:
    """The composition search sizes every fleet whose robots are not all alike (and not too many
    compositions: then robots join in capability order, ``sizing_order``)."""
    from sarplan.fleet.composition import MAX_COMPOSITIONS, composition_count, robot_classes

    return not _interchangeable(mission, cost=True) and composition_count(robot_classes(mission)) <= MAX_COMPOSITIONS


def _plan_by_composition(result: MissionResult, sizing: Sizing, options: SolverOptions, deadline: float,
                         solver, progress) -> None:
    """Fill ``result`` from the composition search: the answer, and the fleet sizes leading to it."""
    mission, trt = sizing.mission, sizing.mission.trt_epochs

    def problem_of(members: tuple[int, ...]) -> Problem:
        return build_problem(mission, len(members), sizing.grid, sizing.costs, members=members,
                             basis_cells=sizing.basis)

    ctx = SearchContext(problem_of, lower_bound, solver, check_plan, options, deadline, trt,
                        alternatives=mission.spec.sizing.alternatives, progress=progress,
                        capacity=lambda i: robot_capacity(mission, sizing.costs, i))
    search = search_compositions(mission, ctx)
    result.composition = search
    full = tuple(len(c.members) for c in search.classes)
    result.required_cells = record_problem(search.records[full], problem_of).required_cells
    target = search.answer if search.answer is not None else full
    result.tried = _chain(search, target, ctx)
    search.forget_unsolved_problems()
    chain_proven = all(_proven_too_small(e.outcome, trt) for e in result.tried[:-1 if search.answer else None])
    result.minimal_proven = chain_proven and search.minimal_proven
    if search.answer is not None:  # (found by the search, or by the fleet sizes of the whole pool)
        result.answer = _without_idle(result.tried[-1])
    else:
        order = tuple(i for c in search.classes for i in c.members)
        _explain_and_best_efforts(result, replace(sizing, order=order), options, deadline, solver)
    result.verdict = "feasible" if result.answer else "infeasible" if result.minimal_proven else "undecided"


def _chain(search, target: tuple[int, ...], ctx: SearchContext) -> list[FleetSizeResult]:
    """Fleet sizes 1 .. |target|, each the previous plus one robot of ``target`` (class by class,
    most charge first): every one a composition of the search, with its own outcome; one never
    solved nor ruled out by its own bound is bounded (and solved if the bound does not rule it out)."""
    klass = {i: k for k, c in enumerate(search.classes) for i in c.members}
    out, counts = [], [0] * len(target)
    for i in search.records[target].robots:  # most capable first, each class most charged first
        counts[klass[i]] += 1
        rec = search.records[tuple(counts)]
        problem = record_problem(rec, ctx.problem_of)
        if rec.outcome is None and rules_out(search, ctx, rec.counts):
            b = search.bounds[rec.counts]
            rec.status, rec.reason = "bound", b.reason
            rec.outcome = SolveOutcome(Status.SKIPPED, None, None, 0.0, "bound: " + b.reason, "bound")
        elif rec.outcome is None:
            limit = max(MIN_SOLVE_S, SIZE_SHARE * (ctx.deadline - time.perf_counter()))
            rec.outcome = ctx.solver(problem, replace(ctx.options, time_limit_s=limit))
            ctx.check(problem, rec.outcome)
        out.append(FleetSizeResult(rec.size, problem, rec.outcome))
        plan = rec.outcome.plan
        if plan is not None and plan.done_by(ctx.trt):  # the search ran out of time before this one
            if search.answer is None:
                search.answer, rec.status, rec.reason = rec.counts, "answer", ""
            break
    return out


# --- end fleet composition ---


def _proven_too_small(out: SolveOutcome, trt: int) -> bool:
    """True when the outcome proves its fleet cannot meet ERR within TRT."""
    if out.status in (Status.INFEASIBLE, Status.SKIPPED):
        return True
    return out.lower_bound_epochs is not None and out.lower_bound_epochs > trt


def _without_idle(entry: FleetSizeResult) -> FleetSizeResult:
    """The answer without the robots that explore nothing (they stay at base)."""
    plan, problem = entry.outcome.plan, entry.problem
    busy = [i for i, r in enumerate(plan.routes) if any(leg.senses for leg in r.legs)]
    if len(busy) in (0, len(plan.routes)):
        return entry
    sub = replace(problem, robots=tuple(problem.robots[i] for i in busy))
    raw = legs_of(plan)
    kept = assemble_plan(sub, [raw[i] for i in busy], plan.info)
    if kept.mission_epochs != plan.mission_epochs or not kept.meets_err or not battery_ok(sub, kept):
        return entry
    out = replace(entry.outcome, plan=kept)
    check_plan(sub, out)
    return FleetSizeResult(len(busy), sub, out)


def _explain_and_best_efforts(result: MissionResult, sizing: Sizing, options: SolverOptions, deadline: float,
                              solver=solve) -> None:
    """Why no fleet size met the goal, and what all TFS robots can do instead."""
    mission, last = sizing.mission, result.tried[-1]
    tfs, trt = mission.spec.tfs, mission.trt_epochs
    if result.minimal_proven:
        result.reason = last.outcome.reason.removeprefix("bound: ")
    else:
        undecided = [e.fleet_size for e in result.tried if not _proven_too_small(e.outcome, trt)]
        result.reason = (f"undecided with {', '.join(map(str, undecided))} robots: no plan within TRT was found and none was "
                         f"proven impossible ({last.outcome.reason})")
    horizon = mission.best_effort_horizon_epochs
    problem = sizing.problem(tfs, horizon)
    left = max(MIN_SOLVE_S, BEST_EFFORT_SHARE * (deadline - time.perf_counter()))
    out = solver(problem, replace(options, time_limit_s=left, energy_tiebreak=False))
    check_plan(problem, out)
    if out.plan is not None:
        result.best_effort = FleetSizeResult(tfs, problem, out)
        if out.plan.done_by(trt):  # the sizing loop ran out of time; this plan answers
            _answered_by(result, result.best_effort, trt)
            return
    result.max_coverage, result.coverage_bound_cells = most_coverage(sizing.problem(tfs), options, deadline, solver)
    found = _coverage_meets_err(sizing.problem(tfs), result.max_coverage, options.seed)
    if found is not None:  # the most-coverage walks meet ERR by TRT where the searches found nothing: they answer
        result.best_effort, result.max_coverage, result.coverage_bound_cells = found, None, None
        _answered_by(result, found, trt)


def _answered_by(result: MissionResult, entry: FleetSizeResult, trt: int) -> None:
    """A best effort answers after all: every fleet size tried before the last one proven too small
    proves the fleet minimal (and, from the composition search, its own proof)."""
    result.answer, result.reason = _without_idle(entry), ""
    result.minimal_proven = all(_proven_too_small(e.outcome, trt) for e in result.tried[:-1]) and \
        (result.composition is None or result.composition.minimal_proven)


def _coverage_meets_err(problem: Problem, most: FleetSizeResult | None, seed: int) -> FleetSizeResult | None:
    """When the most-coverage plan explores ERR's cells by the horizon (TRT), a plan of the mission cut at ERR
    (a most-coverage plan must not claim more cells than ERR needs): its own routes re-assembled, else the
    greedy covering walks that found it, replayed as ``_greedy_coverage`` drew them."""
    if most is None or int(most.outcome.plan.coverage[-1]) < problem.required_cells:
        return None
    info = SolveInfo(Status.FEASIBLE, "constructive", None, 0.0)
    for raw in _covering_routes(problem, most.outcome.plan, seed):
        plan = assemble_plan(problem, raw, info)
        if plan.meets_err and plan.done_by(problem.horizon_epochs) and battery_ok(problem, plan):
            bound = lower_bound(problem).lower_bound_epochs
            status = Status.OPTIMAL if bound == plan.mission_epochs else Status.FEASIBLE
            reason = f"covering walks; mission time is at least {problem.span(bound)}" \
                if status is Status.FEASIBLE and bound is not None else ""
            out = SolveOutcome(status, plan, bound, 0.0, reason, "constructive")
            check_plan(problem, out)
            return FleetSizeResult(len(problem.robots), problem, out)
    return None


def _covering_routes(problem: Problem, plan: Plan, seed: int):
    """Raw routes to cut at ERR: the plan's own, then the greedy walks of ``_greedy_coverage`` in its order."""
    yield legs_of(plan)
    wide = replace(problem, required_cells=max(1, int(coverage_upper_bound(problem, problem.horizon_epochs).max())))
    rng = random.Random(seed)
    for run in range(COVERAGE_RUNS):
        yield greedy_walks(wide, problem.horizon_epochs, rng, noise=0.0 if run == 0 else 1.0)


def most_coverage(problem: Problem, options: SolverOptions, deadline: float,
                  solver=solve) -> tuple[FleetSizeResult | None, int]:
    """The plan exploring the most cells by the horizon, and a proven bound on that number.

    Greedy covering walks aimed at every reachable cell give a first plan; solves asking
    for more cells (bisection between it and the bound) improve it while time is left, and
    each one proven infeasible lowers the bound.
    """
    horizon = problem.horizon_epochs
    # a plan ends when its last cell is explored, so it may end before the horizon (and pay
    # less base energy): the bound is the largest over every possible end
    ub = int(coverage_upper_bound(problem, horizon).max())
    best_plan, best_n = _greedy_coverage(problem, ub, options.seed)
    lo, hi = best_n, ub
    for _ in range(COVERAGE_PROBES):
        left = deadline - time.perf_counter()
        if lo >= hi or left < MIN_SOLVE_S:
            break
        mid = (lo + hi + 1) // 2
        ask = replace(problem, required_cells=mid)
        out = solver(ask, replace(options, time_limit_s=max(MIN_SOLVE_S, left / 3), energy_tiebreak=False))
        if out.plan is not None:
            check_plan(ask, out)
            best_plan, lo = out.plan, int(out.plan.coverage[-1])
        elif out.status is Status.INFEASIBLE:
            hi = mid - 1
        else:
            break
    if best_plan is None:
        return None, hi
    capped = replace(problem, required_cells=int(best_plan.coverage[-1]))
    reason = f"at most {hi} cells can be explored by {problem.span(horizon)} (bound)"
    info = SolveInfo(Status.INFEASIBLE, "most coverage", None, 0.0, reason, best_plan.info.energy_status)
    out = SolveOutcome(Status.INFEASIBLE, replace(best_plan, info=info), None, 0.0, reason, "most coverage")
    check_plan(capped, out)
    return FleetSizeResult(len(problem.robots), capped, out), hi


def _greedy_coverage(problem: Problem, target: int, seed: int) -> tuple[Plan | None, int]:
    """Best of several greedy runs aimed at ``target`` cells: (plan cut to what it explores, cells)."""
    horizon = problem.horizon_epochs
    wide = replace(problem, required_cells=max(1, target))
    rng = random.Random(seed)
    best, best_n = None, 0
    info = SolveInfo(Status.INFEASIBLE, "most coverage", None, 0.0)
    for run in range(COVERAGE_RUNS):
        raw = greedy_walks(wide, horizon, rng, noise=0.0 if run == 0 else 1.0)
        probe = assemble_plan(wide, raw, info, trim=False).coverage
        reached = int(probe[min(horizon, probe.size - 1)])  # what is explored by the horizon
        if reached <= best_n:
            continue
        capped = replace(problem, required_cells=reached)
        plan = assemble_plan(capped, raw, info)
        if plan.meets_err and battery_ok(capped, plan):
            best, best_n = plan, reached
        if best_n >= target:
            break
    return best, best_n


def check_plan(problem: Problem, out: SolveOutcome) -> None:
    """Raise PlanInvalidError when the outcome's plan fails the independent validator."""
    if out.plan is None:
        return
    rep = validate_plan(problem, out.plan)
    if not rep.ok:
        raise PlanInvalidError("solver produced an invalid plan:\n" + "\n".join(rep.errors[:10]))


__all__ = ["plan_mission", "MissionResult", "FleetSizeResult", "PlanInvalidError", "Sizing", "check_plan", "options_of",
           "sizing_order", "screen_by_bound", "most_coverage"]
