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
    ub = np.minimum(fan, per_robot)
    if battery:
        ub = np.minimum(ub, _fleet_energy_capacity(problem, T))
    return at0 + ub


def _fleet_energy_capacity(problem: Problem, T: np.ndarray) -> np.ndarray:
    """Most cells the whole fleet's batteries can explore by ``T`` (cells are explored once).

    Every robot spends on motion and exploring at most ``B - reserve - T * base``. The
    ``N`` cells the fleet explores are distinct, so their exploring energies add up to at
    least the ``N`` cheapest (per cell, the cheapest over the fleet's cost tables); each
    is entered by a moving arc (>= the fleet's cheapest move) except at most one wait per
    distinct start cell (only an unexplored start can be explored by waiting). So ``N``
    cells cost at least ``sum_{N cheapest} explore + max(N - s, 0) * move_min``, which the
    summed spare energy must pay. Valid; it binds when exploring costs vary and the
    per-robot bound lets every robot take the same cheap cells.
    """
    explorable = problem.grid.explorable
    ex = np.full(int(explorable.sum()), np.inf)
    move_min = np.inf
    for key in {r.profile for r in problem.robots}:
        c = problem.costs[key]
        ex = np.minimum(ex, c.explore_J[explorable])
        moving = c.src != c.dst
        move_min = min(move_min, float(c.energy_J[moving].min()) if moving.any() else 0.0)
    ex = np.sort(ex)
    s = 0 if problem.start_explored else len({r.start_cell for r in problem.robots})
    n = np.arange(ex.size + 1)
    need_J = np.concatenate([[0.0], np.cumsum(ex)]) + np.maximum(n - s, 0) * move_min
    spare = np.zeros(T.size)
    for r in problem.robots:
        c = problem.costs[r.profile]
        spare += np.maximum(r.battery_J - r.reserve_J - T * c.base_epoch_J, 0.0)
    return np.searchsorted(need_J, spare + 1e-9, side="right") - 1.0


def _robot_capacity(problem: Problem, robot, T: np.ndarray, battery: bool) -> np.ndarray:
    """Most cells ``robot`` can explore in a mission of ``T`` epochs (per epoch of ``T``).

    Time: at most one new cell per quickest move (every arc takes >= 1 epoch). Battery: the robot
    pays ``T * base`` whatever it does; the cells it explores are distinct, so their
    exploring energies add up to at least the sum of the ``n`` cheapest ones of its cost
    table; and each explored cell but (possibly) its start cell is entered by a moving arc
    costing at least the cheapest move (a wait can only explore the cell the robot stands
    in, which it already explored on arrival unless it is the unexplored start). Hence
    ``n`` cells need ``sum_{n cheapest} explore + max(n - 1, 0) * move_min`` (``n *
    move_min`` when the start counts as explored at epoch 0), and the capacity is the
    largest ``n`` that ``B - reserve - T * base`` pays. Valid, and tighter than charging
    every cell the single cheapest exploring energy when exploring costs vary (the
    transmission power grows with the distance to the base station).
    """
    costs = problem.costs[robot.profile]
    moving = costs.src != costs.dst
    # time: every new cell but an unexplored start (explored by a one-epoch wait) is entered by
    # a moving arc of at least the quickest move's epochs (5 epochs for 50 m cells at 1 m/s)
    e_min = int(costs.epochs[moving].min()) if moving.any() else 1
    cap = np.floor(T / e_min)
    if not problem.start_explored:
        cap = np.maximum(cap, np.where(T >= 1, 1 + np.floor(np.maximum(T - 1, 0) / e_min), 0))
    if not battery:
        return cap
    move_min = float(costs.energy_J[moving].min()) if moving.any() else 0.0
    explorable = problem.grid.explorable
    ex = np.sort(costs.explore_J[explorable])
    n = np.arange(ex.size + 1)
    moves = n.astype(float) if problem.start_explored else np.maximum(n - 1, 0).astype(float)
    need_J = np.concatenate([[0.0], np.cumsum(ex)]) + moves * move_min  # energy of n cells, increasing in n
    avail = robot.battery_J - robot.reserve_J - T * costs.base_epoch_J
    by_energy = np.searchsorted(need_J, avail + 1e-9, side="right") - 1.0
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
