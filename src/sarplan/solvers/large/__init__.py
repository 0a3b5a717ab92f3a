"""The large-area planner: thousands of cells, up to tens of robots, with a proven bound.

``solve_large`` has the contract of ``sarplan.solvers.solve``: a valid lower bound on the
mission time first (``bounds.lower_bound``; INFEASIBLE with its reason when the bound
already proves ERR out of reach: battery, time or blocked area), then plans built by

1. an energy- and time-aware **partition** (``partition``): the cheapest cells to explore
   (ERR needs only part of the area, so the far / uphill / costly ones are left out),
   shared between robots in proportion to what each can explore in the planned mission
   length (time left and battery after base energy), by capacity-weighted Voronoi regions
   between start cells and angular sectors between robots sharing a start;
2. **region-guided covering walks** (``walker``), simulated for the whole fleet epoch by
   epoch: Warnsdorff sweeps inside each region, exploring on the way in, quickest routes
   to holes, helping neighbours when done, every move paid from a hard battery budget;
3. a **multi-start search** over the partition's parameters (slack of the target set,
   capacity weights re-tuned from the last plan's per-robot finish times, sector order,
   tie-break noise), with the planned mission length tightened to the incumbent so that
   battery-bound robots get all the energy a better plan could give them; while no valid
   plan exists it keeps trying, more diversely, until the time limit, and says why it failed;
4. **local search** (``improve``) on the best plan: 2-opt on each robot's sequence of explored
   cells, relocation and exchange of cells away from the robots that finish last, energy-
   and battery-checked, every improvement re-assembled and re-checked.

Every candidate goes through ``assemble_plan`` (the shared timeline rules) and
``battery_ok``; the best (earliest ERR, then least energy) is returned with the bound and
status OPTIMAL only when it meets the bound. ``progress(elapsed_s, incumbent, bound)`` is
called after every candidate; ``options.time_limit_s`` is honoured.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import replace

import numpy as np

from sarplan.solvers.bounds import bound_or_infeasible, climb_terms, stop_bound
from sarplan.solvers.budget import Budget
from sarplan.solvers.large.graph import adjacency_cache
from sarplan.solvers.large.partition import capacities, partition, robot_fields, target_cells
from sarplan.solvers.large.improve import improve_plan
from sarplan.solvers.large.stc import darp_stc_routes
from sarplan.solvers.large.walker import walk
from sarplan.solvers.timeline import assemble_plan, battery_ok, plan_energy
from sarplan.types import Plan, Problem, SolveInfo, Status

METHOD = "large:partition+walks"
MAX_CANDIDATES = 200  # multi-start candidates at most
PATIENCE = 12  # candidates without a better plan before the multi-start stops
# a better plan resets the patience only when it gains at least this many quickest moves
# (one epoch in epoch timing; in continuous timing gains of a few steps do not keep it going)
PATIENCE_GAIN_MOVES = 0.5
# within 3 % (+1 step) of the bound: stop after 2 candidates without a better plan (measured on
# the 24 DARP-ground instances of benchmarks/darp_compare.py: the same makespans as at 1 %, in
# 1.5 to 4 x less time on the obstacle instances; docs/performance.md), after 1 where every cell
# must be explored (there the third candidate, a walk, never won; where ERR leaves cells out the
# walks choose which and may: tests/test_deterministic.py's 30 x 30 cells, ERR 50 %, one move)
CLOSE_GAP, CLOSE_PATIENCE, CLOSE_PATIENCE_ALL = 0.03, 2, 1
# the DARP candidates' work (its rebalancing relabels regions over the grid for every robot) grows
# with cells x robots, and it cannot stop at the deadline: measured (one run, cProfile) 2 s a
# candidate at 128 x 128 cells with 25 robots, 85 s at 256 x 256 with 100 (2-core machine under
# load); beyond this size the walks get the time instead
DARP_MAX_CELL_ROBOTS = 1_000_000
# on sloped ground every walk candidate walks by reduced travel times, a descent charged this multiple
# of the median half climbing penalty (walker.walk's ``descent``; 64 x 64 cells of the Eixample with 8
# robots, 18 start seeds, 20 candidates, and 128 x 128 with 25, 3 seeds: 0.5 did better than 0.25, 0.75
# and 1, and reduced times in every candidate did better than in every other one, docs/performance.md)
DESCENT = 0.5


def exact_is_practical(problem: Problem, horizon: int | None = None) -> bool:
    """True when the exact covering MILP is expected to finish (small grids, few robots, short horizons).

    Measured (issue 2): the MILP proves 10 x 10 cells with 2-4 robots in seconds, but finds
    nothing on 15 x 15 within minutes; its size grows with cells x robots x horizon.
    """
    horizon = problem.horizon_epochs if horizon is None else horizon
    cells = problem.n_explorable
    size = cells * max(1, len(problem.robots)) * max(1, horizon)
    return cells <= 144 and size <= 150_000


def solve_large(problem: Problem, options=None, horizon: int | None = None, progress=None):
    """Plan a large area: bound, partition + walks, multi-start, local search; same outcome as ``solve``."""
    from sarplan.solvers import SolveOutcome, SolverOptions

    options = options or SolverOptions()
    t0 = time.perf_counter()
    budget = Budget.start(options.time_limit_s, options.work_limit)
    deadline = budget.deadline
    horizon = problem.horizon_epochs if horizon is None else horizon
    lb, infeasible = bound_or_infeasible(problem, horizon, t0)
    if infeasible is not None:
        return infeasible
    stop = stop_bound(problem, horizon, lb)
    gain = max(1, int(PATIENCE_GAIN_MOVES * quickest_move_steps(problem)))
    adj = adjacency_cache(problem)
    fields = robot_fields(problem)
    rng = random.Random(options.seed)
    best: Plan | None = None
    best_key = None
    T_first = min(horizon, int(math.ceil(lb * 1.02)) + 2)
    T_plan = T_first
    weights_adj = np.ones(len(problem.robots))
    runs = stale = 0
    max_runs, patience = budget.loop_steps(MAX_CANDIDATES), PATIENCE
    close = CLOSE_PATIENCE_ALL if problem.required_cells >= problem.n_explorable else CLOSE_PATIENCE
    configs = [c for c in _configs() if c[0] != "darp" or darp_practical(problem)]
    fails = _Failures(problem.required_cells, problem.span)
    sloped = bool(problem.robots) and climb_terms(problem, problem.costs[problem.robots[0].profile])[1] > 0
    # multi-start: until the bound is met, or (once a plan exists) patience runs out; while no
    # plan exists it keeps trying, with ever more diverse configurations, until the time limit
    while not budget.over(runs, margin_s=0.05):
        if best is not None and (best.mission_epochs <= stop or stale >= patience or runs >= max_runs):
            break
        if best is not None and stale >= close and best.mission_epochs <= stop * (1 + CLOSE_GAP) + 1:
            break
        if runs < len(configs):
            mode, slack, noise, order, diag_w = configs[runs]
        else:
            mode, slack, noise, order, diag_w = (
                rng.choice(("shared", "shared", "region") if best is not None else ("shared", "region")),
                rng.choice((0.0, 0.01, 0.03, 1.0, 1.0, 1.0) if best is not None else (0.0, 0.01, 0.03, 0.1, 0.3, 1.0)),
                rng.choice((0.3, 0.5, 1.5)), rng.choice(("shuffle", "fixed")), rng.choice((0.0, 0.25, 0.5, 1.0)))
            if best is None and runs >= len(configs) + 4 and rng.random() < 0.5:
                # no plan yet: sample the planned length over [lb, horizon] (more spare energy
                # for short ones, no battery surprise for long ones), low values more often
                T_plan = min(horizon, lb + int((horizon - lb) * rng.random() ** 2))
                weights_adj = np.exp(np.array([rng.uniform(-0.4, 0.4) for _ in problem.robots]))
        descent = DESCENT if sloped else 0.0
        runs += 1
        caps = capacities(problem, T_plan, fields) * weights_adj
        target = target_cells(problem, fields, slack)
        stats: dict = {}
        if mode == "darp":  # balanced connected regions (DARP's method, by capacity) walked by STC
            owner, raw = darp_stc_routes(problem, fields.epochs_from, target, caps, rng.randrange(2**31))
        else:
            owner = partition(problem, fields, target, caps)
            raw = walk(problem, adj, owner, T_plan, horizon, rng, noise, deadline, order, mode == "shared", diag_w, stats,
                       descent)
        if raw is None:
            break
        plan = assemble_plan(problem, raw, SolveInfo(Status.FEASIBLE, METHOD, lb, 0.0))
        if best is not None:
            stale += 1
        if not plan.meets_err:
            fails.walks(stats, T_plan, horizon)
        elif not battery_ok(problem, plan):
            fails.battery(plan.mission_epochs, T_plan)
            if mode != "darp":  # its walks do not budget for T_plan: its length says nothing about the walks'
                T_plan = min(horizon, max(T_plan + 1, plan.mission_epochs))
        else:
            key = (plan.mission_epochs, plan_energy(plan))
            if best_key is None or key < best_key:
                if best_key is None or key[0] <= best_key[0] - gain:
                    stale = 0
                best, best_key = plan, key
                T_plan = max(lb, best.mission_epochs - 1)
            if mode != "darp":  # its regions are not the walks' partition: their finish times say nothing of it
                weights_adj = _retune(problem, plan, owner, weights_adj)
        if progress:
            progress(time.perf_counter() - t0, best.mission_epochs if best else None, lb)
    if best is not None and best.mission_epochs > stop and not budget.over(margin_s=0.1):
        tick = (lambda m: progress(time.perf_counter() - t0, m, lb)) if progress else None
        best = improve_plan(problem, best, stop, budget, rng, progress=tick)
    elapsed = time.perf_counter() - t0
    if best is None:
        reason = f"no plan found in {elapsed:.1f} s ({runs} candidates; {fails.why()}); mission time is at least {problem.span(lb)}"
        return SolveOutcome(Status.TIME_LIMIT, None, lb, elapsed, reason, METHOD)
    status = Status.OPTIMAL if best.mission_epochs <= lb else Status.FEASIBLE
    reason = "" if status is Status.OPTIMAL else f"{plan_kind(problem, best, stop)}; mission time proven >= {problem.span(lb)}"
    info = SolveInfo(status, METHOD, lb, elapsed, reason, "heuristic")
    return SolveOutcome(status, replace(best, info=info), lb, elapsed, reason, METHOD)


def darp_practical(problem: Problem) -> bool:
    """True when the DARP candidates fit a large-area search (cells x robots, see DARP_MAX_CELL_ROBOTS)."""
    return problem.grid.n_cells * len(problem.robots) <= DARP_MAX_CELL_ROBOTS


def quickest_move_steps(problem: Problem) -> int:
    """Steps of the quickest move of any robot (1 in the paper's epochs)."""
    return min(problem.costs[r.profile].quickest_steps for r in problem.robots)


def plan_kind(problem: Problem, plan: Plan, stop: int) -> str:
    """How good a plan that is not proven optimal is known to be (for its reason)."""
    if problem.continuous and plan.mission_epochs <= stop:
        return (f"the least mission time with every move rounded up to the {problem.epoch_s:.3g} s planning step "
                "(rounding may cost up to a step per move)")
    return "heuristic plan"


class _Failures:
    """Why the candidates failed, for a precise reason when no plan is found."""

    def __init__(self, need: int, span=lambda steps: f"{steps:g} epochs"):
        self.need = need
        self.span = span  # steps as the user reads them (``Problem.span``)
        self.most = -1  # most cells explored by a failed walk
        self.most_T = 0
        self.stuck = 0  # failed walks in which some robot ran out of its battery budget
        self.short = 0  # failed walks that ran out of horizon (or of reachable cells)
        self.over = 0  # walks that met ERR later than planned, so their batteries fell short
        self.horizon = 0

    def walks(self, stats: dict, T_plan: int, horizon: int) -> None:
        self.horizon = horizon
        got = int(stats.get("explored", 0))
        if got > self.most:
            self.most, self.most_T = got, T_plan
        if stats.get("battery_stuck", 0):
            self.stuck += 1
        else:
            self.short += 1

    def battery(self, mission: int, T_plan: int) -> None:
        self.over += 1

    def why(self) -> str:
        parts = []
        if self.stuck:
            parts.append(
                f"battery: in {self.stuck} walks robots ran out of battery before ERR; the best explored "
                f"{self.most} of {self.need} cells (batteries budgeted for a {self.span(self.most_T)} mission)")
        if self.short:
            parts.append(f"time: {self.short} walks did not reach ERR within {self.span(self.horizon)}")
        if self.over:
            parts.append(f"battery: {self.over} walks met ERR only after the batteries fell below the reserve")
        return "; ".join(parts) or "time limit"


def _configs():
    """First candidates: (mode, target slack, noise, robot order, diagonal weight in Warnsdorff's degree)."""
    return [
        ("darp", 0.0, 0.0, "fixed", 0.0),
        ("darp", 0.03, 0.0, "fixed", 0.0),  # 3 % more cells (for routes cut by their batteries), its own trees
        ("shared", 1.0, 0.3, "shuffle", 0.25),
        ("region", 1.0, 0.3, "shuffle", 0.25),
        ("shared", 0.02, 0.3, "shuffle", 0.25),
        ("region", 0.02, 0.3, "fixed", 0.25),
        ("shared", 1.0, 1.5, "shuffle", 0.0),
        ("shared", 1.0, 0.5, "fixed", 0.5),
    ]


def _retune(problem: Problem, plan: Plan, owner: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Shift region weight from robots that finished their region late to those that idled."""
    k = len(problem.robots)
    M = plan.mission_epochs
    busy = np.zeros(k)
    for i, route in enumerate(plan.routes):
        last = max((leg.start_epoch + leg.epochs for leg in route.legs if leg.explores), default=0)
        busy[i] = last
    if M <= 0:
        return w
    idle = (M - busy) / M  # fraction of the mission a robot had nothing useful left to do
    return np.clip(w * (1.0 + 0.5 * idle - 0.5 * idle.mean()), 0.2, 5.0)


__all__ = ["solve_large", "exact_is_practical"]
