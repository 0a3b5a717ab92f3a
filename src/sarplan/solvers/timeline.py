"""Turn robot routes (chains of arcs) into a Plan: who explores what when, coverage, battery.

Shared by every solver so that all of them report the same thing for the same routes.
Rules (the paper's): a robot explores a cell when it arrives in a cell nobody explored
before (sensors on only then); arrivals in the same epoch go to the robot listed first.
An arrival also explores the cells of areas explored from their edge that its cell senses
and nobody explored before (``problem.arrival_explores``, docs/zones.md), paying each one's
exploring energy on arrival.
The battery is recomputed from the route: every epoch pays the base energy, a move's
motion energy is spread evenly over its epochs, exploring pays its energy in the epoch
of arrival. With a ``return`` section (docs/return.md) a robot that is done powers down (no
base energy after its ``off_epoch``), a swap leg pays nothing and leaves the battery full, and
return plans append each robot's way back to a depot after its last useful exploration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sarplan.problem import arrival_explores
from sarplan.types import Leg, Plan, Problem, RobotRoute, SolveInfo

RawLeg = tuple[int, int, int]  # (src, dst, epochs), consecutive from epoch 0
RETURN_ROUNDS = 4  # return plans: rounds of trimming to the last useful cell and heading home


class SwapLeg(tuple):
    """A raw wait leg (depot, depot, steps) that is a battery swap / recharge (docs/return.md)."""

    __slots__ = ()

    def __new__(cls, depot: int, steps: int):
        return super().__new__(cls, (depot, depot, steps))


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
    if problem.returns:
        final, swaps = _homed(problem, raw_routes, first)
    else:
        final, swaps = _settle(problem, raw_routes, first.mission), set()
        if trim and final.meets and not problem.return_to_start:
            trimmed = _settle(problem, _trim(problem, raw_routes, first), final.mission)
            if trimmed.meets and trimmed.mission <= final.mission:
                final = trimmed
    mission = final.mission
    end = max([mission] + [t0 + ep for row in final.timed for t0, _, _, ep in row[-1:]])
    counts = np.bincount(final.explored_epoch[final.explored_epoch >= 0], minlength=mission + 1)
    coverage = np.cumsum(counts)[: mission + 1]
    routes = []
    for ri, robot in enumerate(problem.robots):
        legs = tuple(_leg(final, ri, li, t0, src, dst, ep, mission, (ri, li) in swaps)
                     for li, (t0, src, dst, ep) in enumerate(final.timed[ri]))
        routes.append(_route(problem, robot, legs, end))
    return Plan(
        routes=tuple(routes),
        mission_epochs=mission,
        coverage=coverage,
        explored_epoch=final.explored_epoch,
        n_explorable=problem.basis_cells,
        info=info,
        meets_err=final.meets,
        end_epochs=end if problem.returns else None,
    )


def _leg(done: "_Pass", ri: int, li: int, t0: int, src: int, dst: int, ep: int, mission: int, swap: bool) -> Leg:
    """One leg of the plan: what its arrival explores, when that is by the mission end."""
    senses = done.explores.get((ri, li), mission + 1) <= mission
    own = senses and (ri, li) in done.entered
    return Leg(t0, src, dst, ep, own, swap, done.sensed.get((ri, li), ()) if senses else ())


def _route(problem: Problem, robot, legs: tuple[Leg, ...], end: int) -> RobotRoute:
    """A robot's route with its battery, power-down step and (return plans) points of no return."""
    off = off_epoch(problem, robot, legs)
    full = problem.full_J.get(robot.profile, 0.0)
    battery, spent = _battery(problem.costs[robot.profile], robot.battery_J, legs, end, off, full)
    no_return = points_of_no_return(problem, robot, legs, battery) if problem.returns else ()
    return RobotRoute(robot.robot_id, robot.profile, robot.start_cell, legs, battery, spent, off, no_return)


def off_epoch(problem: Problem, robot, legs) -> int | None:
    """When a robot that is done powers down: the end of its last move, exploration or swap (never
    before a busy robot's leading move ends); None when the problem keeps robots powered."""
    if not problem.power_down:
        return None
    last = robot.free_from
    for leg in legs:
        if leg.src != leg.dst or leg.senses or leg.swap:
            last = max(last, leg.start_epoch + leg.epochs)
    return last


def points_of_no_return(problem: Problem, robot, legs, battery: np.ndarray) -> tuple[tuple[int, int, int], ...]:
    """Per sortie (legs up to a swap, or to the route's end): (step, cell, latest step) where the
    robot turns for a depot (the arrival of the sortie's last exploring leg, else the sortie's
    start) and the last step it could leave that cell and still reach a depot by TRT with its reserve."""
    from sarplan.solvers.homing import latest_departure, robot_home

    table = robot_home(problem, robot)
    out = []
    turn = (0, robot.start_cell)
    for leg in legs:
        end = leg.start_epoch + leg.epochs
        if leg.swap:
            out.append(turn)
            turn = (end, leg.dst)
        elif leg.senses:
            turn = (end, leg.dst)
    out.append(turn)
    return tuple((t, c, latest_departure(table, c, t, float(battery[t]), robot.reserve_J, problem.trt_epochs))
                 for t, c in out)


def _homed(problem: Problem, raw_routes: list[list[RawLeg]], first: "_Pass") -> tuple["_Pass", set]:
    """Return plans: each robot's legs up to its last useful exploration, then its way to the nearest
    depot, waiting there until the last robot is back; re-trimmed while ERR is met earlier.
    Returns the exploring pass of the final routes and the (robot, leg) indices of the swaps."""
    from sarplan.solvers.homing import home_legs, robot_home

    routes, done = raw_routes, first
    for _ in range(RETURN_ROUNDS):
        kept = _trim(problem, routes, done)
        homed = []
        for robot, legs, full in zip(problem.robots, kept, routes):
            legs = list(full[: max(len(legs), len(leading_wait(robot)))])
            here = legs[-1][1] if legs else robot.start_cell
            homed.append(legs + home_legs(problem.costs[robot.profile], robot_home(problem, robot), here))
        result = _explore_pass(problem, homed)
        stable = result.mission >= done.mission or not result.meets
        routes, done = homed, result
        if stable:
            break
    end = max((sum(leg[2] for leg in legs) for legs in routes), default=0)
    padded = [legs + _waits(legs[-1][1] if legs else r.start_cell, end - sum(leg[2] for leg in legs), problem.continuous)
              for r, legs in zip(problem.robots, routes)]
    final = _explore_pass(problem, padded)
    swaps = {(ri, li) for ri, legs in enumerate(padded) for li, leg in enumerate(legs) if isinstance(leg, SwapLeg)}
    return final, swaps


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


def _battery(costs, start_J: float, legs: tuple[Leg, ...], mission: int, off: int | None = None,
             full_J: float = 0.0) -> tuple[np.ndarray, float]:
    """State of charge at each step 0..mission and the energy spent, recomputed from the legs.

    The base energy is paid up to ``off`` (the power-down step; None: to the end) and not during
    a swap; a swap leaves the battery at ``full_J`` when it ends."""
    index = costs.index
    spend = np.full(mission, costs.base_epoch_J)
    if off is not None:
        spend[off:] = 0.0
    for leg in legs:
        a = index[(leg.src, leg.dst)]
        if leg.swap:
            spend[leg.start_epoch : leg.start_epoch + leg.epochs] = 0.0
            continue
        spend[leg.start_epoch : leg.start_epoch + leg.epochs] += costs.energy_J[a] / leg.epochs
        if leg.explores:
            spend[leg.start_epoch + leg.epochs - 1] += costs.explore_J[leg.dst]
        if leg.sensed:  # edge cells sensed from ``dst``: each its own exploring energy
            spend[leg.start_epoch + leg.epochs - 1] += float(costs.explore_J[list(leg.sensed)].sum())
    battery = np.empty(mission + 1)
    battery[0] = start_J
    battery[1:] = start_J - np.cumsum(spend)
    for leg in legs:
        if leg.swap:
            e = leg.start_epoch + leg.epochs
            battery[e:] += full_J - battery[e]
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
    """True when every robot stays above its reserve (and keeps its return energy); return plans
    also end by the horizon, at depots, with no depot swapping more robots at once than its bays."""
    from sarplan.problem import return_energy
    from sarplan.solvers.homing import bays_ok

    if problem.returns and (plan.end > problem.horizon_epochs or not bays_ok(problem, plan.routes)):
        return False
    for robot, route in zip(problem.robots, plan.routes):
        if route.battery_J.min() < robot.reserve_J - 1e-6:
            return False
        if problem.returns and route.end_cell not in problem.depots:
            return False
        back = return_energy(problem, robot)
        if back is not None:
            if route.battery_J[-1] - back[route.end_cell] < robot.reserve_J - 1e-6:
                return False
    return True


@dataclass(frozen=True)
class _Pass:
    """Result of one exploring pass over a set of routes."""

    explores: dict[tuple[int, int], int]  # (robot, leg) -> epoch its arrival explores something
    explored_epoch: np.ndarray  # (n_cells,) epoch explored, -1 if never (or after the mission)
    timed: list[list[tuple[int, int, int, int]]]  # per robot: (start epoch, src, dst, epochs)
    mission: int  # first epoch ERR is met, or the longest route when it is never met
    meets: bool
    entered: frozenset = frozenset()  # (robot, leg) whose arrival explores its own cell
    sensed: dict = field(default_factory=dict)  # (robot, leg) -> edge cells its arrival explores (docs/zones.md)

    def cells_of(self, key: tuple[int, int]) -> int:
        """How many cells the arrival of leg ``key`` explores."""
        return int(key in self.entered) + len(self.sensed.get(key, ()))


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
    entered, sensed = set(), {}
    explored = explored_epoch >= 0
    for t, ri, li, dst in arrivals:
        own, edge = arrival_explores(problem.sight, explorable, explored, dst)
        if own or edge:
            cells = ([dst] if own else []) + list(edge)
            explored_epoch[cells] = t
            explored[cells] = True
            explores[(ri, li)] = t
            if own:
                entered.add((ri, li))
            if edge:
                sensed[(ri, li)] = edge
    horizon = max((sum(leg[2] for leg in legs) for legs in raw_routes), default=0)
    counts = np.bincount(explored_epoch[explored_epoch >= 0], minlength=horizon + 1)
    coverage = np.cumsum(counts)[: horizon + 1]
    reached = np.flatnonzero(coverage >= problem.required_cells)
    meets = reached.size > 0
    mission = int(reached[0]) if meets else horizon
    explored_epoch[explored_epoch > mission] = -1
    return _Pass(explores, explored_epoch, timed, mission, meets, frozenset(entered), sensed)


def _trim(problem: Problem, raw_routes: list[list[RawLeg]], done: _Pass) -> list[list[RawLeg]]:
    """Each robot's legs up to its last exploration that helps meet ERR by ``done.mission``."""
    mission = done.mission
    before = int(((done.explored_epoch >= 0) & (done.explored_epoch < mission)).sum())
    needed_last = problem.required_cells - before
    last_useful: dict[int, int] = {}
    kept_last = 0
    for (ri, li), t in sorted(done.explores.items(), key=lambda kv: (kv[1], kv[0])):
        if t < mission or (t == mission and kept_last < needed_last):
            kept_last += done.cells_of((ri, li)) if t == mission else 0
            last_useful[ri] = max(last_useful.get(ri, -1), li)
    return [list(legs[: last_useful.get(ri, -1) + 1]) for ri, legs in enumerate(raw_routes)]
