"""The replanning problem of an executor's state, and putting a new plan into the executor.

Replanning is the ordinary planner on an ordinary ``Problem``: step 0 is the next planning
step after now; cells whose data reached the base, or that a robot has sensed or is about to
sense, are ``explored_before``; each robot still available and reachable (link up) starts in
the cell it is in or will reach, with the battery it has left less what its current move
still costs (a robot swapping: the charge after the swap), busy (``free_from``) until it gets
there (or its swap ends); required cells as the mission's;
horizon = TRT minus now. Cells newly blocked by obstacles are blocked in the grid and the
cost tables are rebuilt for it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from sarplan.costs import energy_to_reach
from sarplan.problem import fleet_costs, required_cells
from sarplan.solvers.homing import Bays
from sarplan.types import Leg, Problem, RobotSpec


def replan_problem(ex) -> tuple[Problem, int, list[int]] | None:
    """(problem, the step it starts at, indices of the executor's robots planned), or None when the
    cells in hand already meet ERR."""
    p = ex.problem
    step = ex.step_s
    now_step = int(math.ceil(ex.t / step - 1e-9))
    grid, costs = current_costs(ex)
    explored = (ex.uploaded >= 0) | (ex.sensed_at >= 0)
    explored[list(ex.claimed)] = True
    explored &= grid.explorable
    need = _required(ex, grid)
    if int(explored.sum()) >= need:
        return None
    members, robots = [], []
    for i, r in enumerate(ex.robots):
        if not ex.commandable(r):
            continue
        cell, busy_s, still_J = _where_free(ex, r, costs)
        free_from = max(0, int(math.ceil((ex.t + busy_s) / step - 1e-9)) - now_step)
        members.append(i)
        battery = r.swap_J if r.swap_end_s >= 0 else r.battery_J  # mid-swap: the charge it will have
        robots.append(RobotSpec(r.rid, r.key, cell, max(battery - still_J, 0.0), r.reserve_J, free_from))
    horizon = max(p.trt_epochs - now_step, 0)
    depots = open_depots(ex)
    problem = replace(p, grid=grid, robots=tuple(robots), costs=costs, required_cells=need, horizon_epochs=horizon,
                      trt_epochs=horizon, explored_before=explored, return_J=_return_tables(ex, robots, costs),
                      depots=depots, bays={d: n for d, n in p.bays.items() if d in depots})
    return problem, now_step, members


def open_depots(ex) -> tuple[int, ...]:
    """The mission's depots that no obstacle has blocked (a blocked one can neither be reached nor swap)."""
    return tuple(d for d in ex.problem.depots if not ex.blocked[d])


def current_costs(ex):
    """(grid, cost tables) with the obstacles found so far: the plan's when none, else rebuilt once
    per set of blocked cells and kept (the replan and the failsafe's way home read the same tables)."""
    grid = ex.problem.grid
    if not (ex.blocked & ~grid.blocked.reshape(-1)).any():
        return grid, ex.problem.costs
    key = ex.blocked.tobytes()
    cached = getattr(ex, "_costs_cache", None)
    if cached is not None and cached[0] == key:
        return cached[1], cached[2]
    grid = replace(grid, blocked=ex.blocked.reshape(grid.rows, grid.cols).copy())
    costs = fleet_costs(ex.mission, grid)
    ex._costs_cache = (key, grid, costs)
    return grid, costs


def booked_bays(ex, skip=None) -> Bays:
    """The swap bays (``Problem.bays``) booked, in planning steps, by the swaps the executor knows
    will happen: those under way and those queued by robots that follow their tasks (commandable,
    or on a failsafe's way home), ``skip`` apart. The replan's rule (``homing.Bays``). Ask it about
    open depots (``open_depots``): a blocked one's bookings are kept but mean nothing."""
    bays, step = Bays(ex.problem), ex.step_s
    if not bays.capacity:  # no depot with a limit: nothing to book
        return bays
    for r in ex.robots:
        if r is skip or not r.active:
            continue
        if r.swap_end_s >= 0:
            _book(bays, r.cell, ex.t, r.swap_end_s, step)
        if ex._follows_tasks(r):
            for t in r.tasks:
                if t.swap:
                    _book(bays, t.src, t.depart_s, t.depart_s + t.planned_s, step)
    return bays


def _book(bays: Bays, depot: int, start_s: float, end_s: float, step: float) -> None:
    first = int(math.floor(start_s / step + 1e-9))
    bays.book(depot, first, max(1, int(math.ceil(end_s / step - 1e-9)) - first))


def _required(ex, grid) -> int:
    """Cells ERR needs: the mission's share of the explorable cells (fewer when obstacles block some)."""
    p = ex.problem
    if ex.blocked.sum() == p.grid.blocked.sum():
        return p.required_cells
    return required_cells(ex.mission.spec.err, int(grid.explorable.sum()))


def _where_free(ex, r, costs) -> tuple[int, float, float]:
    """(cell it will be in, seconds until it is free there, energy its current activity still costs)."""
    busy, still = 0.0, 0.0
    cell = r.cell
    if r.leg is not None and r.leg.src != r.leg.dst:
        left = r.length_m - r.along_m
        busy = left / max(r.v_cmd, 1e-9)
        a = costs[r.key].index.get((r.leg.src, r.leg.dst))
        if a is not None:
            still += float(costs[r.key].energy_J[a]) * left / max(r.length_m, 1e-9)
        cell = r.leg.dst
    if r.sensing >= 0:
        busy = max(busy, r.sense_left_s)
        still += float(costs[r.key].explore_J[r.sensing]) * r.sense_left_s / max(ex._sense_s(r, r.sensing), 1e-9)
    pose = r.model.pose
    if pose is not None and r.pose != "up":
        busy += pose.transition_s
    if r.swap_end_s >= 0:  # a battery swap under way: off until it ends (the replan reads the charge after it)
        busy = max(busy, r.swap_end_s - ex.t)
    return cell, busy, still


def _return_tables(ex, robots, costs) -> dict:
    """Return-to-start energy keyed by the replanned start cells, to the robots' original starts."""
    if not ex.problem.return_to_start:
        return {}
    start = {s.robot_id: s.start_cell for s in ex.problem.robots}
    return {f"{r.profile}#{r.start_cell}": energy_to_reach(costs[r.profile], ex.grid.n_cells, start[r.robot_id])
            for r in robots}


def apply_replan(ex, problem: Problem, plan, now_step: int, members: list[int]) -> None:
    """Give each planned robot its new legs (after its leading wait) in place of what it had left."""
    for i, route in zip(members, plan.routes):
        r = ex.robots[i]
        spec = problem.robots[members.index(i)]
        legs = list(route.legs)
        if spec.free_from > 0 and legs and legs[0].src == legs[0].dst and legs[0].start_epoch == 0:
            legs = legs[1:]  # the busy time: the robot finishes what it is doing
        legs = [leg for leg in legs if not (leg.src == leg.dst and not leg.senses and not leg.swap)]
        r.tasks.clear()
        r.tasks.extend(ex._tasks(legs, now_step))
        r.off_s = (now_step + route.off_epoch) * ex.step_s if route.off_epoch is not None else math.inf


__all__ = ["replan_problem", "apply_replan", "open_depots", "current_costs", "booked_bays"]
