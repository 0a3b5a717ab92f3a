"""Turn robot routes (chains of arcs) into a Plan: who explores what when, coverage, battery.

Shared by every solver so that all of them report the same thing for the same routes.
Rules (the paper's): a robot explores a cell when it arrives in a cell nobody explored
before (sensors on only then); arrivals in the same epoch go to the robot listed first.
The battery is recomputed from the route: every epoch pays the base energy, a move's
motion energy is spread evenly over its epochs, exploring pays its energy in the epoch
of arrival.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sarplan.types import Leg, Plan, Problem, RobotRoute, SolveInfo

RawLeg = tuple[int, int, int]  # (src, dst, epochs), consecutive from epoch 0


def explored_at_start(problem: Problem) -> list[bool]:
    """Per cell, explored at step 0 (``Problem.explored_at_start``: cells explored before, start cells
    under ``start_explored``)."""
    return problem.explored_at_start.tolist()


def leading_wait(robot) -> list[RawLeg]:
    """The wait leg a robot busy until ``free_from`` starts its route with (empty when free at 0)."""
    return [(robot.start_cell, robot.start_cell, robot.free_from)] if robot.free_from > 0 else []


def assemble_plan(problem: Problem, raw_routes: list[list[RawLeg]], info: SolveInfo, trim: bool = True) -> Plan:
    """Build the Plan of the given routes, cut at the epoch where ERR is first met.

    With ``trim``, moves that cannot help (arrivals in the last epoch beyond what ERR
    needs, and each robot's moves after its last useful exploration) become waits.
    Who explores what is always decided on the final legs (after cutting at the mission
    end and padding with waits), so a padded wait in an unexplored start cell, or a move
    dropped at the mission end, can never leave a cell entered but not explored.
    """
    raw_routes = [_merge_lead(r, legs) for r, legs in zip(problem.robots, raw_routes)]
    first = _explore_pass(problem, raw_routes)
    final = _settle(problem, raw_routes, first.mission)
    if trim and final.meets and not problem.return_to_start:
        trimmed = _settle(problem, _trim(problem, raw_routes, first), final.mission)
        if trimmed.meets and trimmed.mission <= final.mission:
            final = trimmed
    mission = final.mission
    counts = np.bincount(final.explored_epoch[final.explored_epoch >= 0], minlength=mission + 1)
    coverage = np.cumsum(counts)[: mission + 1]
    routes = []
    for ri, robot in enumerate(problem.robots):
        legs = tuple(Leg(t0, src, dst, ep, (ri, li) in final.explores) for li, (t0, src, dst, ep) in enumerate(final.timed[ri]))
        battery, spent = _battery(problem.costs[robot.profile], robot.battery_J, legs, mission)
        routes.append(RobotRoute(robot.robot_id, robot.profile, robot.start_cell, legs, battery, spent))
    return Plan(
        routes=tuple(routes),
        mission_epochs=mission,
        coverage=coverage,
        explored_epoch=final.explored_epoch,
        n_explorable=problem.basis_cells,
        info=info,
        meets_err=final.meets,
    )


def _merge_lead(robot, legs: list[RawLeg]) -> list[RawLeg]:
    """A busy robot's first ``free_from`` steps of waiting in its start cell as one leg (a solver
    may give them as one-step waits, the MILP does): it explores nothing before it is free."""
    f = robot.free_from
    if f <= 0:
        return list(legs)
    steps = i = 0
    while i < len(legs) and steps < f and legs[i][0] == legs[i][1] == robot.start_cell:
        steps += legs[i][2]
        i += 1
    if steps < f:
        return list(legs)  # not a route of this robot's state: the validator says why
    head = [(robot.start_cell, robot.start_cell, f)]
    rest = [(robot.start_cell, robot.start_cell, steps - f)] if steps > f else []
    return head + rest + list(legs[i:])


def _battery(costs, start_J: float, legs: tuple[Leg, ...], mission: int) -> tuple[np.ndarray, float]:
    """State of charge at each epoch 0..mission and the energy spent, recomputed from the legs."""
    index = costs.index
    spend = np.full(mission, costs.base_epoch_J)
    for leg in legs:
        a = index[(leg.src, leg.dst)]
        spend[leg.start_epoch : leg.start_epoch + leg.epochs] += costs.energy_J[a] / leg.epochs
        if leg.explores:
            spend[leg.start_epoch + leg.epochs - 1] += costs.explore_J[leg.dst]
    battery = np.empty(mission + 1)
    battery[0] = start_J
    battery[1:] = start_J - np.cumsum(spend)
    return battery, float(spend.sum())


def _fit(problem: Problem, raw_routes: list[list[RawLeg]], mission: int) -> list[list[RawLeg]]:
    """Each route cut to the legs that end by ``mission`` and padded with waits up to it."""
    fitted = []
    for robot, legs in zip(problem.robots, raw_routes):
        out, t, here = [], 0, robot.start_cell
        for src, dst, ep in legs:
            if t + ep > mission:
                break
            out.append((src, dst, ep))
            t, here = t + ep, dst
        if t == 0 and robot.free_from > 0 and mission > 0:  # a busy robot cut before it moves: its leading wait
            out, t = [(here, here, min(robot.free_from, mission))], min(robot.free_from, mission)
        out.extend(_waits(here, mission - t, problem.continuous))
        fitted.append(out)
    return fitted


def _waits(cell: int, steps: int, long: bool) -> list[RawLeg]:
    """``steps`` of waiting in ``cell``: one-step waits, or (``long``, continuous timing) a
    one-step wait (which explores an unexplored start as before) and one wait for the rest."""
    if steps <= 0:
        return []
    if not long:
        return [(cell, cell, 1)] * steps
    return [(cell, cell, 1)] + ([(cell, cell, steps - 1)] if steps > 1 else [])


def _settle(problem: Problem, raw_routes: list[list[RawLeg]], mission: int) -> "_Pass":
    """The exploring pass on the routes fitted to ``mission``, re-fitted while ERR is met earlier.

    Fitting keeps every arrival up to ``mission`` and only adds waits, so coverage can only
    grow and the mission only shorten; each round shortens it, so this ends.
    """
    while True:
        fitted = _fit(problem, raw_routes, mission)
        result = _explore_pass(problem, fitted)
        if not result.meets or result.mission >= mission:
            return result
        raw_routes, mission = fitted, result.mission


def plan_energy(plan: Plan) -> float:
    """Total energy (J) the fleet spends over the mission."""
    return float(sum(r.energy_J for r in plan.routes))


def motion_energy(problem: Problem, plan: Plan) -> float:
    """Motion energy (J) of the fleet's moves, without base, sensing and transmission."""
    total = 0.0
    for robot, route in zip(problem.robots, plan.routes):
        c = problem.costs[robot.profile]
        total += sum(float(c.energy_J[c.index[(leg.src, leg.dst)]]) for leg in route.legs)
    return total


def battery_ok(problem: Problem, plan: Plan) -> bool:
    """True when every robot stays above its reserve (and keeps its return energy)."""
    from sarplan.problem import return_energy

    for robot, route in zip(problem.robots, plan.routes):
        if route.battery_J.min() < robot.reserve_J - 1e-6:
            return False
        back = return_energy(problem, robot)
        if back is not None:
            if route.battery_J[-1] - back[route.end_cell] < robot.reserve_J - 1e-6:
                return False
    return True


@dataclass(frozen=True)
class _Pass:
    """Result of one exploring pass over a set of routes."""

    explores: dict[tuple[int, int], int]  # (robot, leg) -> epoch it explores its arrival cell
    explored_epoch: np.ndarray  # (n_cells,) epoch explored, -1 if never (or after the mission)
    timed: list[list[tuple[int, int, int, int]]]  # per robot: (start epoch, src, dst, epochs)
    mission: int  # first epoch ERR is met, or the longest route when it is never met
    meets: bool


def _explore_pass(problem: Problem, raw_routes: list[list[RawLeg]]) -> _Pass:
    """Who explores what when (first arrival wins, ties to the robot listed first), and when ERR is met."""
    grid = problem.grid
    explorable = grid.explorable
    explored_epoch = np.full(grid.n_cells, -1, dtype=np.int64)
    for cell, done in enumerate(explored_at_start(problem)):
        if done:
            explored_epoch[cell] = 0
    arrivals = []  # (epoch, robot index, leg index, dst)
    timed: list[list[tuple[int, int, int, int]]] = []
    for ri, legs in enumerate(raw_routes):
        t = 0
        row = []
        for li, (src, dst, ep) in enumerate(legs):
            row.append((t, src, dst, ep))
            if t + ep >= problem.robots[ri].free_from or src != dst:  # a busy robot explores nothing
                arrivals.append((t + ep, ri, li, dst))
            t += ep
        timed.append(row)
    arrivals.sort()
    explores: dict[tuple[int, int], int] = {}
    for t, ri, li, dst in arrivals:
        if explorable[dst] and explored_epoch[dst] < 0:
            explored_epoch[dst] = t
            explores[(ri, li)] = t
    horizon = max((sum(leg[2] for leg in legs) for legs in raw_routes), default=0)
    counts = np.bincount(explored_epoch[explored_epoch >= 0], minlength=horizon + 1)
    coverage = np.cumsum(counts)[: horizon + 1]
    reached = np.flatnonzero(coverage >= problem.required_cells)
    meets = reached.size > 0
    mission = int(reached[0]) if meets else horizon
    explored_epoch[explored_epoch > mission] = -1
    return _Pass(explores, explored_epoch, timed, mission, meets)


def _trim(problem: Problem, raw_routes: list[list[RawLeg]], done: _Pass) -> list[list[RawLeg]]:
    """Each robot's legs up to its last exploration that helps meet ERR by ``done.mission``."""
    mission = done.mission
    before = int(((done.explored_epoch >= 0) & (done.explored_epoch < mission)).sum())
    needed_last = problem.required_cells - before
    last_useful: dict[int, int] = {}
    kept_last = 0
    for (ri, li), t in sorted(done.explores.items(), key=lambda kv: (kv[1], kv[0])):
        if t < mission or (t == mission and kept_last < needed_last):
            kept_last += t == mission
            last_useful[ri] = max(last_useful.get(ri, -1), li)
    return [list(legs[: last_useful.get(ri, -1) + 1]) for ri, legs in enumerate(raw_routes)]
