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
   battery-bound robots get all the energy a better plan could give them.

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

from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.large.graph import adjacency_cache
from sarplan.solvers.large.partition import capacities, partition, robot_fields, target_cells
from sarplan.solvers.large.walker import walk
from sarplan.solvers.timeline import assemble_plan, battery_ok, plan_energy
from sarplan.types import Plan, Problem, SolveInfo, Status

METHOD = "large:partition+walks"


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
    """Plan a large area: bound, partition + walks, multi-start; same outcome type as ``solve``."""
    from sarplan.solvers import SolveOutcome, SolverOptions

    options = options or SolverOptions()
    t0 = time.perf_counter()
    deadline = t0 + options.time_limit_s
    horizon = problem.horizon_epochs if horizon is None else horizon
    bound = lower_bound(problem, horizon)
    if bound.lower_bound_epochs is None:
        return SolveOutcome(Status.INFEASIBLE, None, None, time.perf_counter() - t0, bound.reason, "bound")
    lb = bound.lower_bound_epochs
    adj = adjacency_cache(problem)
    fields = robot_fields(problem)
    rng = random.Random(options.seed)
    best: Plan | None = None
    best_key = None
    T_plan = min(horizon, int(math.ceil(lb * 1.02)) + 2)
    weights_adj = np.ones(len(problem.robots))
    runs = stale = 0
    max_runs, patience = 200, 12
    configs = _configs()
    last_fail = ""
    while runs < max_runs and stale < patience:
        if time.perf_counter() > deadline - 0.05 or (best is not None and best.mission_epochs <= lb):
            break
        mode, slack, noise, order, diag_w = configs[runs] if runs < len(configs) else (
            rng.choice(("shared", "shared", "region")), rng.choice((0.0, 0.01, 0.03, 1.0, 1.0, 1.0)),
            rng.choice((0.3, 0.5, 1.5)), rng.choice(("shuffle", "fixed")), rng.choice((0.0, 0.25, 0.5, 1.0)))
        runs += 1
        caps = capacities(problem, T_plan, fields) * weights_adj
        target = target_cells(problem, fields, slack)
        owner = partition(problem, fields, target, caps)
        raw = walk(problem, adj, owner, T_plan, horizon, rng, noise, deadline, order, mode == "shared", diag_w)
        if raw is None:
            break
        plan = assemble_plan(problem, raw, SolveInfo(Status.FEASIBLE, METHOD, lb, 0.0))
        stale += 1
        if not plan.meets_err:
            last_fail = "walks did not reach ERR"
        elif not battery_ok(problem, plan):
            last_fail = "battery"
            T_plan = min(horizon, max(T_plan + 1, plan.mission_epochs))
        else:
            key = (plan.mission_epochs, plan_energy(plan))
            if best_key is None or key < best_key:
                if best_key is None or key[0] < best_key[0]:
                    stale = 0
                best, best_key = plan, key
                T_plan = max(lb, best.mission_epochs - 1)
            weights_adj = _retune(problem, plan, owner, weights_adj)
        if progress:
            progress(time.perf_counter() - t0, best.mission_epochs if best else None, lb)
    elapsed = time.perf_counter() - t0
    if best is None:
        reason = f"no plan found in {elapsed:.1f} s ({last_fail or 'time limit'}); mission time is at least {lb} epochs"
        return SolveOutcome(Status.TIME_LIMIT, None, lb, elapsed, reason, METHOD)
    status = Status.OPTIMAL if best.mission_epochs <= lb else Status.FEASIBLE
    reason = "" if status is Status.OPTIMAL else f"heuristic plan; mission time proven >= {lb} epochs"
    info = SolveInfo(status, METHOD, lb, elapsed, reason, "heuristic")
    return SolveOutcome(status, replace(best, info=info), lb, elapsed, reason, METHOD)


def _configs():
    """First candidates: (mode, target slack, noise, robot order, diagonal weight in Warnsdorff's degree)."""
    return [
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
