"""Fleet composition: which of the available robots to send.

Robots are grouped into *classes*: the same cost table (profile figures and speed), start
cell, time free to move and cost per robot. Within a class a robot with more charge
dominates one with less (any plan for the weaker one is a plan for the stronger, which
spends the same energy from a fuller battery above the same reserve), so a composition is
a count per class, sent as the most charged robots of each class: identical robots are
never enumerated as permutations, and robots of one class never as different subsets.

**Bounds prune compositions.** A plan for a composition is one for a larger composition
whose added robots can wait at their start through TRT above their reserve (they wait), so
a composition the lower bound rules out rules out every composition within it that differs
only by such robots (within a class the robots that can wait are the most charged ones: a
count per class, ``CompositionSearch.waitable``). The search bounds the whole pool first,
then, per count vector of the other classes (largest first), bisects the count of the last
class for the largest one the bound rules out; a composition within a ruled-out one is
pruned without being bounded or solved. Any other composition is bounded just before it
would be solved.

**Solves.** Fleet sizes n = 1, 2, ...: every composition of n robots that is neither
pruned nor a superset of a feasible composition is solved. The answer is the least n with
a composition meeting ERR within TRT; among those, the least cost, then the shortest
mission or the least energy (``sizing.prefer``), then the names. With
``sizing.alternatives`` the search goes on to the smallest feasible fleets of the other
compositions (the paper's "1 wheeled robot; 2 quadrupeds" from one mission), which with the
answer form the Pareto table (robots x mission time x energy).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

from sarplan.problem import free_from_steps, member_cost_keys
from sarplan.solvers import SolveOutcome, SolverOptions
from sarplan.solvers.bounds import BoundResult
from sarplan.types import Problem, Status

MAX_COMPOSITIONS = 20_000  # above this many compositions the sizer adds robots in capability order instead
SOLVE_SHARE = 0.5  # share of the time left that the solves of one fleet size may use together
MIN_SOLVE_S = 0.2  # no solve is given less than this
ALTERNATIVE_SOLVE_S = 2.0  # once the answer is known, each further composition (the Pareto table) gets at most this

# statuses of a composition (rows of the table: SOLVED + "bound")
ANSWER, FEASIBLE, INFEASIBLE, UNDECIDED = "answer", "feasible", "infeasible", "undecided"
BOUND, PRUNED, NOT_NEEDED, NOT_REACHED = "bound", "pruned", "not_needed", "not_reached"
SOLVED = (ANSWER, FEASIBLE, INFEASIBLE, UNDECIDED)


@dataclass(frozen=True)
class RobotClass:
    """Interchangeable robots but for their charge: one profile, start, availability and cost."""

    label: str  # the profile name (the type a user reads)
    members: tuple[int, ...]  # indices into mission.fleet, most charge first (then by name)


@dataclass
class CompositionRecord:
    """One composition: how many robots of each class, which robots, and how it ended."""

    counts: tuple[int, ...]
    robots: tuple[int, ...]  # indices into mission.fleet, class by class
    status: str = NOT_REACHED
    problem: Problem | None = None
    outcome: SolveOutcome | None = None
    reason: str = ""
    cost: float = 0.0

    @property
    def size(self) -> int:
        """Robots sent."""
        return sum(self.counts)

    @property
    def energy_J(self) -> float | None:
        """Energy the plan's robots spend in all (None without a plan)."""
        plan = self.outcome.plan if self.outcome else None
        return None if plan is None else float(sum(r.energy_J for r in plan.routes))

    @property
    def mission_epochs(self) -> int | None:
        """The plan's mission time in planning steps (None without a plan)."""
        plan = self.outcome.plan if self.outcome else None
        return None if plan is None else plan.mission_epochs


@dataclass
class CompositionSearch:
    """Every composition of the pool and what the search proved about it."""

    classes: tuple[RobotClass, ...]
    prefer: str
    waitable: tuple[int, ...]  # per class: its most charged robots that can wait through TRT
    records: dict[tuple[int, ...], CompositionRecord] = field(default_factory=dict)
    bounds: dict[tuple[int, ...], BoundResult] = field(default_factory=dict)
    tops: list[tuple[int, ...]] = field(default_factory=list)  # compositions ruled out by their own bound
    answer: tuple[int, ...] | None = None
    bound_time_s: float = 0.0

    def within(self, counts: tuple[int, ...], top: tuple[int, ...]) -> bool:
        """True when ``counts`` sends at most as many robots of each class as ``top``."""
        return all(c <= t for c, t in zip(counts, top))

    def covers(self, top: tuple[int, ...], counts: tuple[int, ...]) -> bool:
        """True when ``top`` is ``counts`` plus robots that can wait through TRT (infeasible
        ``top`` then means infeasible ``counts``)."""
        return all(c == t or (c < t <= w) for c, t, w in zip(counts, top, self.waitable))

    def pruned(self, counts: tuple[int, ...]) -> bool:
        """Ruled out by a bound: its own, or that of a composition covering it."""
        return any(self.covers(t, counts) for t in self.tops)

    def of_size(self, n: int) -> list[CompositionRecord]:
        """The compositions of ``n`` robots, least cost first, then in class order."""
        return sorted((r for r in self.records.values() if r.size == n), key=lambda r: (r.cost, r.counts[::-1]))

    @property
    def rows(self) -> list[CompositionRecord]:
        """The table: every composition solved or ruled out by its own bound, fewest robots first."""
        shown = [r for r in self.records.values() if r.status in SOLVED or r.status == BOUND]
        return sorted(shown, key=lambda r: (r.size, r.counts[::-1]))

    def count(self, *statuses: str) -> int:
        """Compositions with one of these statuses."""
        return sum(1 for r in self.records.values() if r.status in statuses)

    @property
    def minimal_proven(self) -> bool:
        """Every composition of fewer robots than the answer (of any size without one) is proven
        impossible: ruled out by a bound or a solve, or covered by one that is."""
        limit = self.records[self.answer].size if self.answer is not None else math.inf
        proven = [r.counts for r in self.records.values() if r.status in (INFEASIBLE, BOUND)]
        return all(any(self.covers(p, r.counts) for p in proven) for r in self.records.values() if r.size < limit)

    def pareto(self) -> set[tuple[int, ...]]:
        """Feasible compositions no other feasible one beats in robots, mission time and energy at once."""
        feas = [r for r in self.records.values() if r.status in (ANSWER, FEASIBLE)]
        key = {r.counts: (r.size, r.mission_epochs, r.energy_J) for r in feas}

        def beaten(a):
            return any(all(x <= y for x, y in zip(key[b], key[a])) and key[b] != key[a] for b in key)

        return {c for c in key if not beaten(c)}

    def forget_unsolved_problems(self) -> None:
        """Drop the problems built only for a bound (a composition never solved keeps none)."""
        for r in self.records.values():
            if r.outcome is None:
                r.problem = None


def robot_classes(mission) -> tuple[RobotClass, ...]:
    """The pool's classes, in an order that does not depend on how the fleet is listed."""
    keys = member_cost_keys(mission)
    groups: dict[tuple, list[int]] = {}
    for i, m in enumerate(mission.fleet):
        sig = (m.profile.name, keys[i], m.start.model_dump_json(), free_from_steps(mission, m), m.cost)
        groups.setdefault(sig, []).append(i)
    out = []
    for sig in sorted(groups):
        members = sorted(groups[sig], key=lambda i: (-mission.fleet[i].charge_J, mission.fleet[i].robot_id))
        out.append(RobotClass(sig[0], tuple(members)))
    return tuple(out)


def composition_count(classes: tuple[RobotClass, ...]) -> int:
    """Compositions of the pool (count vectors but the empty one)."""
    return math.prod(len(c.members) + 1 for c in classes) - 1


@dataclass(frozen=True)
class SearchContext:
    """What the search needs from the sizer: problems, solving, checking, the clock."""

    problem_of: Callable[[tuple[int, ...]], Problem]  # fleet indices -> the problem for them (within TRT)
    bound_of: Callable[[Problem], BoundResult]
    solver: Callable
    check: Callable[[Problem, SolveOutcome], None]  # raises if a solver's plan is invalid
    options: SolverOptions
    deadline: float
    trt: int
    alternatives: bool = True
    progress: Callable | None = None  # progress(n, outcome, robots=names) after each solve
    capacity: Callable[[int], float] = lambda i: 0.0  # a fleet index -> cells it could explore by TRT


def search_compositions(mission, ctx: SearchContext) -> CompositionSearch:
    """Bound, prune and solve the compositions of the mission's fleet (module docstring)."""
    classes = robot_classes(mission)
    s = CompositionSearch(classes, mission.spec.sizing.prefer, waitable=())
    order = _joining_order(classes, ctx.capacity)
    for counts in itertools.product(*(range(len(c.members) + 1) for c in classes)):
        if sum(counts):
            chosen = {i for c, k in zip(classes, counts) for i in c.members[:k]}
            robots = tuple(i for i in order if i in chosen)
            s.records[counts] = CompositionRecord(counts, robots, cost=sum(mission.fleet[i].cost for i in robots))
    full = tuple(len(c.members) for c in classes)
    s.waitable = _waitable(classes, s.records[full].robots, record_problem(s.records[full], ctx.problem_of), ctx.trt)
    t0 = time.perf_counter()
    _bound_phase(s, ctx, full)
    s.bound_time_s = time.perf_counter() - t0
    for r in s.records.values():
        if s.pruned(r.counts):
            own = s.bounds.get(r.counts)
            r.status = BOUND if own is not None and own.lower_bound_epochs is None else PRUNED
            r.reason = own.reason if r.status == BOUND else "lies within a composition the bound rules out"
    _solve_phase(s, ctx, sum(full))
    return s


def _joining_order(classes: tuple[RobotClass, ...], capacity) -> list[int]:
    """The pool's robots most capable first (as the planners get them), each class's in its
    charge order (so that every first few of a composition's robots are a composition)."""
    key = {i: (-round(capacity(i), 6), k, pos) for k, c in enumerate(classes) for pos, i in enumerate(c.members)}
    order = sorted(key, key=key.get)
    slots = {k: iter(c.members) for k, c in enumerate(classes)}
    return [next(slots[key[i][1]]) for i in order]


def record_problem(r: CompositionRecord, problem_of: Callable[[tuple[int, ...]], Problem]) -> Problem:
    """The composition's problem within TRT, built once for its bound and its solve."""
    if r.problem is None:
        r.problem = problem_of(r.robots)
    return r.problem


def rules_out(s: CompositionSearch, ctx: SearchContext, counts: tuple[int, ...]) -> bool:
    """Bound one composition (once, the context's bound of its problem); True when the bound rules it out."""
    if counts not in s.bounds:
        s.bounds[counts] = ctx.bound_of(record_problem(s.records[counts], ctx.problem_of))
        if s.bounds[counts].lower_bound_epochs is None:
            s.tops.append(counts)
    return s.bounds[counts].lower_bound_epochs is None


def _bound_phase(s: CompositionSearch, ctx: SearchContext, full: tuple[int, ...]) -> None:
    """Rule out compositions by the bound, bounding as few as the covering allows."""
    if rules_out(s, ctx, full):
        return
    last = full[-1]
    heads = sorted(itertools.product(*(range(n + 1) for n in full[:-1])), reverse=True)
    for head in heads:
        known = max((c for c in range(last + 1) if sum(head) + c and s.pruned(head + (c,))), default=-1)
        lo, hi = known + 1, last
        while lo <= hi:  # the largest count of the last class the bound rules out
            mid = (lo + hi) // 2
            if sum(head) + mid == 0:
                lo = mid + 1
            elif rules_out(s, ctx, head + (mid,)):
                lo = mid + 1
            else:
                hi = mid - 1


def _solve_phase(s: CompositionSearch, ctx: SearchContext, pool: int) -> None:
    """Solve fleet sizes 1, 2, ...: the least one with a feasible composition is the answer."""
    feasible: list[tuple[int, ...]] = []
    for n in range(1, pool + 1):
        if s.answer is not None and not ctx.alternatives:
            break
        todo = []
        for r in s.of_size(n):
            if r.status in (BOUND, PRUNED):
                continue
            if any(s.within(f, r.counts) for f in feasible):
                r.status, r.reason = NOT_NEEDED, "contains a smaller composition that meets the goal"
            elif rules_out(s, ctx, r.counts):
                r.status, r.reason = BOUND, s.bounds[r.counts].reason
            else:
                todo.append(r)
        out_of_time = False
        for j, r in enumerate(todo):
            left = ctx.deadline - time.perf_counter()
            if left < MIN_SOLVE_S:
                out_of_time = True  # the rest stay not_reached
                break
            limit = max(MIN_SOLVE_S, SOLVE_SHARE * left / (len(todo) - j))
            if s.answer is not None:  # the answer stands: the Pareto table's rows are worth only a short look
                limit = min(limit, ALTERNATIVE_SOLVE_S)
            _solve_one(s, ctx, r, limit)
            if r.status == FEASIBLE:
                feasible.append(r.counts)
        best = [r for r in todo if r.status == FEASIBLE]
        if s.answer is None and best:
            s.answer = min(best, key=lambda r: _preference(_names(r), r, s.prefer)).counts
            s.records[s.answer].status = ANSWER
        if out_of_time:
            return


def _names(r: CompositionRecord) -> tuple[str, ...]:
    """The robot names of a solved composition, sorted (the last tie-break)."""
    return tuple(sorted(rb.robot_id for rb in r.problem.robots))


def _preference(names: tuple[str, ...], r: CompositionRecord, prefer: str) -> tuple:
    """Order among feasible compositions of one size: cost, then time or energy, then the other, then names."""
    t, e = r.mission_epochs, round(r.energy_J, 3)
    return (r.cost, t, e, names) if prefer == "time" else (r.cost, e, t, names)


def _solve_one(s: CompositionSearch, ctx: SearchContext, r: CompositionRecord, limit: float) -> None:
    """Solve one composition within ``limit`` seconds and record how it ended."""
    record_problem(r, ctx.problem_of)
    out = ctx.solver(r.problem, replace(ctx.options, time_limit_s=limit))
    ctx.check(r.problem, out)
    r.outcome = out
    plan = out.plan
    if plan is not None and plan.done_by(ctx.trt):
        r.status = FEASIBLE
    elif out.status in (Status.INFEASIBLE, Status.SKIPPED) or (
            out.lower_bound_epochs is not None and out.lower_bound_epochs > ctx.trt):
        r.status, r.reason = INFEASIBLE, out.reason or "proven unable to meet ERR within TRT"
    else:
        r.status, r.reason = UNDECIDED, out.reason or "no plan within TRT found, none proven impossible"
    if ctx.progress:
        ctx.progress(r.size, out, robots=[rb.robot_id for rb in r.problem.robots])


def _waitable(classes: tuple[RobotClass, ...], robots: tuple[int, ...], full: Problem, trt: int) -> tuple[int, ...]:
    """Per class, how many of its most charged robots can stay powered at their start through
    TRT above their reserve (``full``: the problem of the whole pool, its robots ``robots``)."""
    can = dict(zip(robots, can_wait(full, trt)))
    return tuple(next((p for p, i in enumerate(c.members) if not can[i]), len(c.members)) for c in classes)


def can_wait(problem: Problem, trt: int) -> tuple[bool, ...]:
    """Per robot of ``problem``: True when it can stay powered at its start for ``trt`` epochs above its reserve."""
    return tuple(r.battery_J - r.reserve_J >= trt * problem.costs[r.profile].base_epoch_J for r in problem.robots)


__all__ = ["RobotClass", "CompositionRecord", "CompositionSearch", "SearchContext", "robot_classes",
           "search_compositions", "composition_count", "record_problem", "rules_out", "can_wait", "MAX_COMPOSITIONS"]
