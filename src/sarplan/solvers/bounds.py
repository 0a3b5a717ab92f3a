"""Valid lower bounds on the mission time, and the reason a mission cannot be met.

Coverage by epoch T can be no more than
    min over t <= T of ( |cells any robot can reach by t| + sum_r n_r(T) - n_r(t) ... )
which we bound, more simply and still validly, by
    UB(T) = explored at 0 + min( min_t ( |R(t)| + k (T - t) ),  sum_r n_r(T) )
where R(t) is the set of explorable cells some robot can reach by epoch t (each robot
explores at most one new cell per epoch, since every arc takes at least one epoch), and
n_r(T) is what robot r's battery allows: T epochs of base energy, and per explored cell
at least the cheapest exploring energy plus the cheapest move. The lower bound is the
first T with UB(T) >= required cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sarplan.costs import epochs_from
from sarplan.types import Problem


@dataclass(frozen=True)
class BoundResult:
    lower_bound_epochs: int | None  # None: not reachable within the horizon
    reason: str  # why not reachable ("" when reachable)
    ub_coverage: np.ndarray  # coverage upper bound at each epoch 0..horizon


def coverage_upper_bound(problem: Problem, horizon: int, battery: bool = True) -> np.ndarray:
    """UB on explored cells at each epoch 0..horizon."""
    grid = problem.grid
    explorable = grid.explorable
    T = np.arange(horizon + 1)
    starts = {r.start_cell for r in problem.robots}
    at0 = sum(1 for s in starts if explorable[s]) if problem.start_explored else 0
    # earliest epoch at which any robot can be in each cell (a wait explores the start cell)
    first = np.full(grid.n_cells, np.inf)
    for r in problem.robots:
        d = epochs_from(problem.costs[r.profile], grid.n_cells, r.start_cell)
        d[r.start_cell] = 0 if problem.start_explored else 1
        first = np.minimum(first, d)
    if problem.start_explored:
        first[list(starts)] = np.inf  # already counted in at0
    first = first[explorable]
    reach = np.searchsorted(np.sort(first[np.isfinite(first)]), T, side="right")
    k = len(problem.robots)
    # min over t <= T of reach(t) + k (T - t)
    fan = np.minimum.accumulate(reach - k * T) + k * T
    per_robot = np.zeros(horizon + 1)
    for r in problem.robots:
        per_robot += _robot_capacity(problem, r, T, battery)
    return at0 + np.minimum(fan, per_robot)


def _robot_capacity(problem: Problem, robot, T: np.ndarray, battery: bool) -> np.ndarray:
    costs = problem.costs[robot.profile]
    cap = T.astype(float)
    if not battery:
        return cap
    moving = costs.src != costs.dst
    move_min = float(costs.energy_J[moving].min()) if moving.any() else 0.0
    explorable = problem.grid.explorable
    explore_min = float(costs.explore_J[explorable].min())
    avail = robot.battery_J - robot.reserve_J - T * costs.base_epoch_J
    per_cell = explore_min + move_min
    if per_cell <= 0:
        by_energy = np.where(avail >= 0, np.inf, -np.inf)
    else:
        by_energy = np.floor(avail / per_cell + 1e-9)
        if not problem.start_explored:  # staying put explores the start with no motion energy
            stay = 1 + np.floor((avail - costs.explore_J[robot.start_cell]) / per_cell + 1e-9)
            by_energy = np.maximum(by_energy, np.where(avail >= costs.explore_J[robot.start_cell], stay, -1))
    # a robot that cannot even pay its base energy makes the whole mission of length T impossible
    return np.where(avail < 0, -np.inf, np.minimum(cap, np.maximum(by_energy, 0)))


def lower_bound(problem: Problem, horizon: int | None = None) -> BoundResult:
    """First epoch at which coverage could reach the required cells, with the reason if never."""
    horizon = problem.horizon_epochs if horizon is None else horizon
    ub = coverage_upper_bound(problem, horizon)
    hit = np.flatnonzero(ub >= problem.required_cells)
    if hit.size:
        return BoundResult(int(hit[0]), "", ub)
    return BoundResult(None, explain_unreachable(problem, horizon), ub)


def explain_unreachable(problem: Problem, horizon: int) -> str:
    """Why the required coverage cannot be reached by ``horizon`` epochs: blocked, time, battery."""
    need = problem.required_cells
    grid = problem.grid
    reachable = np.zeros(grid.n_cells, dtype=bool)
    for r in problem.robots:
        reachable |= np.isfinite(epochs_from(problem.costs[r.profile], grid.n_cells, r.start_cell))
        reachable[r.start_cell] = True
    n_reach = int((reachable & grid.explorable).sum())
    if n_reach < need:
        return (
            f"blocked area: only {n_reach} of {problem.n_explorable} explorable cells can be "
            f"reached from the start (ERR needs {need})"
        )
    no_batt = coverage_upper_bound(problem, horizon, battery=False)
    with_batt = coverage_upper_bound(problem, horizon, battery=True)
    best_time = int(max(no_batt[-1], 0))
    if no_batt[-1] >= need > with_batt[-1]:
        return (
            f"battery: the batteries allow at most {int(max(with_batt.max(), 0))} explored cells "
            f"(ERR needs {need}) within {horizon} epochs"
        )
    if with_batt[-1] < no_batt[-1]:
        return (
            f"time and battery: at most {best_time} cells in {horizon} epochs even with unlimited "
            f"battery, fewer with the real batteries (ERR needs {need})"
        )
    return f"time: at most {best_time} cells can be explored in {horizon} epochs (ERR needs {need})"
