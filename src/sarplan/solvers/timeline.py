"""Turn robot routes (chains of arcs) into a Plan: who explores what when, coverage, battery.

Shared by every solver so that all of them report the same thing for the same routes.
Rules (the paper's): a robot explores a cell when it arrives in a cell nobody explored
before (sensors on only then); arrivals in the same epoch go to the robot listed first.
The battery is recomputed from the route: every epoch pays the base energy, a move's
motion energy is spread evenly over its epochs, exploring pays its energy in the epoch
of arrival.
"""

from __future__ import annotations

import numpy as np

from sarplan.types import Leg, Plan, Problem, RobotRoute, SolveInfo

RawLeg = tuple[int, int, int]  # (src, dst, epochs), consecutive from epoch 0


def explored_at_start(problem: Problem) -> list[bool]:
    """Per cell, explored at epoch 0: the robots' start cells under ``start_explored``."""
    explored = [False] * problem.grid.n_cells
    if problem.start_explored:
        explorable = problem.grid.explorable
        for r in problem.robots:
            explored[r.start_cell] = bool(explorable[r.start_cell])
    return explored


def assemble_plan(problem: Problem, raw_routes: list[list[RawLeg]], info: SolveInfo, trim: bool = True) -> Plan:
    """Build the Plan of the given routes, cut at the epoch where ERR is first met.

    With ``trim``, moves that cannot help (arrivals in the last epoch beyond what ERR
    needs, and each robot's moves after its last useful exploration) become waits.
    """
    explores, explored_epoch, timed, mission, meets = _explore_pass(problem, raw_routes)
    if trim and meets and not problem.return_to_start:
        trimmed = _trim(problem, raw_routes, explores, explored_epoch, mission)
        again = _explore_pass(problem, trimmed)
        if again[4] and again[3] == mission:
            explores, explored_epoch, timed, mission, meets = again
    counts = np.bincount(explored_epoch[explored_epoch >= 0], minlength=mission + 1)
    coverage = np.cumsum(counts)[: mission + 1]
    routes = []
    for ri, robot in enumerate(problem.robots):
        costs = problem.costs[robot.profile]
        index = costs.index
        legs: list[Leg] = []
        for li, (t0, src, dst, ep) in enumerate(timed[ri]):
            if t0 + ep > mission:
                break
            legs.append(Leg(t0, src, dst, ep, (ri, li) in explores))
        t = legs[-1].start_epoch + legs[-1].epochs if legs else 0
        here = legs[-1].dst if legs else robot.start_cell
        while t < mission:  # wait out the rest of the mission
            legs.append(Leg(t, here, here, 1, False))
            t += 1
        battery = np.empty(mission + 1)
        battery[0] = robot.battery_J
        spend = np.full(mission, costs.base_epoch_J)
        for leg in legs:
            a = index[(leg.src, leg.dst)]
            spend[leg.start_epoch : leg.start_epoch + leg.epochs] += costs.energy_J[a] / leg.epochs
            if leg.explores:
                spend[leg.start_epoch + leg.epochs - 1] += costs.explore_J[leg.dst]
        battery[1:] = robot.battery_J - np.cumsum(spend)
        routes.append(
            RobotRoute(
                robot_id=robot.robot_id,
                profile=robot.profile,
                start_cell=robot.start_cell,
                legs=tuple(legs),
                battery_J=battery,
                energy_J=float(spend.sum()),
            )
        )
    return Plan(
        routes=tuple(routes),
        mission_epochs=mission,
        coverage=coverage,
        explored_epoch=explored_epoch,
        n_explorable=problem.n_explorable,
        info=info,
        meets_err=meets,
    )


def plan_energy(plan: Plan) -> float:
    """Total energy (J) the fleet spends over the mission."""
    return float(sum(r.energy_J for r in plan.routes))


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


def _explore_pass(problem: Problem, raw_routes: list[list[RawLeg]]):
    """Who explores what when (first arrival wins), and the epoch ERR is first met."""
    grid = problem.grid
    explorable = grid.explorable
    explored_epoch = np.full(grid.n_cells, -1, dtype=np.int64)
    if problem.start_explored:
        for r in problem.robots:
            explored_epoch[r.start_cell] = 0
    arrivals = []  # (epoch, robot index, leg index, dst)
    timed: list[list[tuple[int, int, int, int]]] = []
    for ri, legs in enumerate(raw_routes):
        t = 0
        row = []
        for li, (src, dst, ep) in enumerate(legs):
            row.append((t, src, dst, ep))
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
    return explores, explored_epoch, timed, mission, meets


def _trim(problem, raw_routes, explores, explored_epoch, mission) -> list[list[RawLeg]]:
    """Drop moves that do not help meet ERR by ``mission``."""
    before = int(((explored_epoch >= 0) & (explored_epoch < mission)).sum())
    needed_last = problem.required_cells - before
    last_useful: dict[int, int] = {}
    kept_last = 0
    for (ri, li), t in sorted(explores.items(), key=lambda kv: (kv[1], kv[0])):
        if t < mission or (t == mission and kept_last < needed_last):
            kept_last += t == mission
            last_useful[ri] = max(last_useful.get(ri, -1), li)
    return [list(legs[: last_useful.get(ri, -1) + 1]) for ri, legs in enumerate(raw_routes)]
