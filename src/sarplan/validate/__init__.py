"""The independent validator: re-checks a plan against its problem, knowing no solver.

It recomputes everything from the routes alone: legal moves (multi-epoch ones
included; in continuous timing each move's duration is its travel time rounded up to the
planning step), one position per robot at every epoch (contiguous legs from its start),
who explores what and when (the paper's rule: sensors on when entering a cell nobody
explored before), coverage per epoch, the epoch ERR is met, and every robot's battery
(base energy every epoch, motion energy of each move spread over its epochs,
exploring energy on arrival), which must never fall below the reserve (nor below the
reserve plus the return energy at the end, when the mission asks), and that no robot
enters a zone its type may not enter (``_check_zones``). With a ``return`` section
(docs/return.md): nothing but waits after a robot's ``off_epoch`` and no base energy charged
after it, swaps only at a depot, at least the swap time long, the battery full after them and
reset nowhere else, nothing explored after the mission end, every robot at a depot at the end
(``meets_trt`` also needs it there by TRT), each point of no return the one its route and
battery give and no depot swapping more robots at once than its bays (``return.capacity``). Every number must be
finite: NaN or an infinity anywhere in a plan is an error (comparisons are written so that
NaN fails them).

A plan whose claims are all true but which explores fewer cells than ERR needs is
*valid* and *short of the goal*: the report lists that in ``shortfalls`` (and, as before,
in ``errors``, so ``ok`` stays "valid and meets ERR"). Checking a whole plan file against
a mission is ``sarplan.validate.document``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sarplan.problem import arrival_explores
from sarplan.types import Plan, Problem
from sarplan.validate.edges import check_edge_claim, check_sensed_fields, geometric_sight

TOL_J = 1e-3


@dataclass
class ValidationReport:
    """What the validator found; ``ok`` only when there are no errors."""

    errors: list[str] = field(default_factory=list)
    shortfalls: list[str] = field(default_factory=list)  # valid, but the goal is not met (also in errors)
    mission_epochs: int | None = None
    explored_cells: int = 0
    meets_err: bool = False
    meets_trt: bool = False

    @property
    def ok(self) -> bool:
        """True when the plan passed every check and meets ERR."""
        return not self.errors

    @property
    def valid(self) -> bool:
        """True when every claim of the plan is true and its routes legal (ERR may be missed)."""
        return len(self.errors) == len(self.shortfalls)


def validate_plan(problem: Problem, plan: Plan) -> ValidationReport:
    """Check ``plan`` against ``problem``; every problem found is listed in the report.

    Each message starts with the field of the plan file it is about (``plan.robots.0.legs.3``,
    ``plan.coverage.5``), followed by the reason.
    """
    rep = ValidationReport()
    err = rep.errors.append
    M = plan.mission_epochs
    if len(plan.routes) != len(problem.robots):
        err(f"plan.robots: plan has {len(plan.routes)} routes for {len(problem.robots)} robots")
        return rep
    if M < 0:
        err(f"plan.mission_epochs: negative ({M})")
        return rep
    _check_finish(problem, plan, err)
    if rep.errors:
        return rep
    arrivals = _check_routes(problem, plan, err)
    _check_zones(problem, plan, err)
    check_sensed_fields(problem, plan, err)
    if rep.errors:
        return rep
    _check_exploration(problem, plan, arrivals, rep)
    _check_batteries(problem, plan, err)
    if problem.returns:
        _check_return(problem, plan, rep)
    return rep


def _check_finish(problem: Problem, plan: Plan, err) -> None:
    """0. the plan's end and power-down steps are the kind the mission allows (docs/return.md)."""
    if plan.end_epochs is not None and not problem.returns:
        err(f"plan.end_epochs: {plan.end_epochs} given, but the mission has no return: routes end at the mission end")
    elif plan.end_epochs is None and problem.returns:
        err("plan.end_epochs: missing: the mission brings every robot back to a depot, so the plan must say "
            "when the last one is back")
        return
    if plan.end < plan.mission_epochs:
        err(f"plan.end_epochs: {plan.end} is before the mission end {plan.mission_epochs}")
    for ri, route in enumerate(plan.routes):
        if route.off_epoch is not None and not problem.power_down:
            err(f"plan.robots.{ri}.off_epoch: {route.robot_id}: powers down at step {route.off_epoch}, but the "
                "mission keeps robots powered (return.power_down is off or there is no return section)")
        elif route.off_epoch is None and problem.power_down:
            err(f"plan.robots.{ri}.off_epoch: {route.robot_id}: missing: the mission powers robots down when they "
                "are done, so the plan must say when")
        elif route.off_epoch is not None and not problem.robots[ri].free_from <= route.off_epoch <= plan.end:
            err(f"plan.robots.{ri}.off_epoch: {route.robot_id}: step {route.off_epoch} is outside the plan after "
                f"the robot is free ({problem.robots[ri].free_from} .. {plan.end})")
        if route.no_return and not problem.returns:
            err(f"plan.robots.{ri}.no_return: {route.robot_id}: points of no return given, but the mission has no "
                "return to base")


def _check_leg_finish(problem: Problem, robot, route, leg, where: str, err) -> None:
    """A swap is a wait at a depot of at least the swap time; a powered-down robot only waits."""
    if leg.swap:
        if problem.swap_steps is None:
            err(f"{where}: a battery swap, but the mission allows none (return.swap_s)")
        elif leg.src != leg.dst or leg.src not in problem.depots:
            err(f"{where}: a battery swap away from a depot (cells {leg.src} -> {leg.dst}; depots "
                f"{list(problem.depots)[:6]})")
        elif leg.epochs < problem.swap_steps:
            err(f"{where}: the swap takes {_span(problem, leg.epochs)}, the mission's swap time is "
                f"{_span(problem, problem.swap_steps)}")
    off = route.off_epoch
    if off is not None and leg.start_epoch + leg.epochs > off and (leg.src != leg.dst or leg.senses or leg.swap):
        err(f"{where}: {robot.robot_id} is powered down from step {off}, but this leg "
            f"{'explores' if leg.senses else 'swaps its battery' if leg.swap else 'moves'} until step "
            f"{leg.start_epoch + leg.epochs}")


def _check_return(problem: Problem, plan: Plan, rep: ValidationReport) -> None:
    """5. return plans: every robot ends at a depot (by TRT for ``meets_trt``), and each point of
    no return is the one its route and battery give (``solvers.homing``)."""
    from sarplan.solvers.homing import latest_departure, robot_home

    err = rep.errors.append
    for ri, (robot, route) in enumerate(zip(problem.robots, plan.routes)):
        at = f"plan.robots.{ri}"
        if route.end_cell not in problem.depots:
            err(f"{at}.legs: {robot.robot_id} ends in cell {route.end_cell}, not at a depot "
                f"({', '.join(map(str, problem.depots[:6]))})")
            continue
        table = robot_home(problem, robot)
        turns, turn = [], (0, robot.start_cell)
        for leg in route.legs:
            if leg.swap:
                turns.append(turn)
                turn = (leg.start_epoch + leg.epochs, leg.dst)
            elif leg.senses:
                turn = (leg.start_epoch + leg.epochs, leg.dst)
        turns.append(turn)
        battery = np.asarray(route.battery_J, dtype=float)
        want = [(t, c, latest_departure(table, c, t, float(battery[t]), robot.reserve_J, problem.trt_epochs))
                for t, c in turns]
        claimed = [tuple(int(v) for v in p) for p in route.no_return]
        if claimed != want:
            err(f"{at}.no_return: {robot.robot_id}: points of no return {claimed[:3]} claimed, route and battery "
                f"give {want[:3]} (step, cell, latest step to leave)")
    _check_bays(problem, plan, err)
    rep.meets_trt = rep.meets_trt and plan.done_by(problem.trt_epochs)


def _check_bays(problem: Problem, plan: Plan, err) -> None:
    """5b. no depot has more robots swapping at one instant than its swap bays (``return.capacity``):
    at the start of each swap leg, the swap legs under way at that depot, from the routes."""
    swaps = [(leg.start_epoch, leg.start_epoch + leg.epochs, ri, li, leg.src)
             for ri, route in enumerate(plan.routes) for li, leg in enumerate(route.legs)
             if leg.swap and leg.src in problem.bays]
    for t, _, ri, li, depot in sorted(swaps):
        busy = [problem.robots[rj].robot_id for s, e, rj, _, d in swaps if d == depot and s <= t < e]
        if len(busy) > problem.bays[depot]:
            err(f"plan.robots.{ri}.legs.{li}: {len(busy)} robots swap at depot cell {depot} at step {t} "
                f"({', '.join(busy[:6])}), it has {problem.bays[depot]} bay(s) (return.capacity)")
            return


def _check_routes(problem: Problem, plan: Plan, err) -> list:
    """1. routes: contiguous legal legs from the start cell to epoch M; returns the arrivals."""
    n = problem.grid.n_cells
    blocked = problem.grid.blocked.reshape(-1)
    M = plan.mission_epochs
    arrivals = []  # (epoch, robot, leg, cell, flagged)
    for ri, (robot, route) in enumerate(zip(problem.robots, plan.routes)):
        name, at = robot.robot_id, f"plan.robots.{ri}"
        if route.robot_id != robot.robot_id:
            err(f"{at}.robot_id: route {ri} is for {route.robot_id!r}, expected {name!r}")
        if route.profile != robot.profile:
            err(f"{at}.profile: {name}: route is for robot type {route.profile!r}, the robot is {robot.profile!r}")
        if route.start_cell != robot.start_cell:
            err(f"{at}.start_cell: {name}: route starts in cell {route.start_cell}, the robot starts in "
                f"{robot.start_cell}")
        costs = problem.costs[robot.profile] if robot.profile in problem.costs else None
        arcs = costs.index if costs is not None else {}
        t, here = 0, robot.start_cell
        for li, leg in enumerate(route.legs):
            where = f"{at}.legs.{li}: {name} leg {li} (epoch {leg.start_epoch})"
            if leg.start_epoch != t:
                err(f"{where}: starts at epoch {leg.start_epoch}, robot is free at {t}")
            busy_until = min(robot.free_from, plan.mission_epochs)  # a plan may end before the robot is free
            if leg.start_epoch < busy_until and not (leg.src == leg.dst and leg.start_epoch + leg.epochs >= busy_until):
                err(f"{where}: the robot is busy until step {robot.free_from}: its route must start with a "
                    f"wait of that long in cell {robot.start_cell}")
            if leg.src != here:
                err(f"{where}: departs cell {leg.src} but the robot is in cell {here}")
            _check_leg_finish(problem, robot, route, leg, where, err)
            if not (0 <= leg.dst < n) or blocked[leg.dst]:
                err(f"{where}: cell {leg.dst} is outside the grid or blocked")
            a = arcs.get((leg.src, leg.dst))
            if a is None:
                err(f"{where}: {leg.src} -> {leg.dst} is not a legal move")
            elif leg.src == leg.dst and leg.epochs >= 1:
                pass  # a wait: any whole number of steps
            elif int(costs.epochs[a]) != leg.epochs:
                err(f"{where}: {leg.src} -> {leg.dst} takes {_span(problem, int(costs.epochs[a]))}, plan says "
                    f"{_span(problem, leg.epochs)}")
            elif problem.continuous and costs.travel_s is not None and not _rounds_up(leg, costs, a, problem.epoch_s):
                err(f"{where}: {leg.src} -> {leg.dst} takes {leg.epochs * problem.epoch_s:.3f} s in the plan, its travel "
                    f"time {float(costs.travel_s[a]):.3f} s rounded up to the {problem.epoch_s:g} s step is not that")
            t, here = leg.start_epoch + leg.epochs, leg.dst
            if t >= robot.free_from or leg.src != leg.dst:  # a robot still busy explores nothing
                arrivals.append((t, ri, li, leg.dst, leg.explores))
            elif leg.senses:
                err(f"{where}: explores, but the robot is busy until step {robot.free_from}")
        if t != plan.end:
            what = "plan.end_epochs" if plan.end_epochs is not None else "plan.mission_epochs"
            err(f"{at}.legs: {name}: route ends at epoch {t}, {what} is {plan.end}")
    return arrivals


def _check_zones(problem: Problem, plan: Plan, err) -> None:
    """1b. zones (docs/zones.md): no robot is ever in a cell of a zone its type may not enter,
    nor drives through the zone itself: every segment between the cell centres of a leg (the
    path it drives), and its start point, is tested against the zone's geometry (interiors
    meet), independently of the raster the planners used."""
    zones = problem.grid.zones
    if not zones:
        return
    import shapely

    n, centres = problem.grid.n_cells, problem.grid.centres_xy()
    geoms = [shapely.from_wkb(z.geometry_wkb) for z in zones]
    for ri, (robot, route) in enumerate(zip(problem.robots, plan.routes)):
        costs = problem.costs.get(robot.profile)
        name, kind = (costs.profile, costs.kind) if costs is not None else (robot.profile, "")
        cells = np.asarray(route.cells, dtype=np.int64)
        if cells.size == 0 or cells.min() < 0 or cells.max() >= n:
            continue  # reported by the route checks
        for z, g in zip(zones, geoms):
            if z.admits(name, kind):
                continue
            bad = z.cells.reshape(-1)[cells].copy()
            bad[1:] |= _enters(g, centres[cells])
            for i in np.flatnonzero(bad)[:3]:
                what = f"starts in cell {cells[0]}" if i == 0 else f"leg {i - 1} {cells[i - 1]} -> {cells[i]}"
                at = f"plan.robots.{ri}" + ("" if i == 0 else f".legs.{i - 1}")
                who = "no robot" if z.no_go else "only " + ", ".join(z.passable_to)
                err(f"{at}: {robot.robot_id} ({kind or name}) {what}: {'in' if i == 0 else 'enters'} zone {z.name!r} "
                    f"({z.reason}), "
                    f"which {who} may enter")


def _enters(geom, xy: np.ndarray) -> np.ndarray:
    """Bool per segment ``xy[i] -> xy[i + 1]``: it meets the interior of ``geom``."""
    import shapely

    a, b = xy[:-1], xy[1:]
    moving = np.any(a != b, axis=1)
    segs = np.empty(len(a), dtype=object)
    if moving.any():
        segs[moving] = shapely.linestrings(np.stack([a[moving], b[moving]], axis=1))
    if (~moving).any():
        segs[~moving] = shapely.points(a[~moving])
    return shapely.relate_pattern(segs, geom, "T********").astype(bool) if len(segs) else np.zeros(0, bool)


def _span(problem: Problem, steps: int) -> str:
    return f"{steps} steps ({steps * problem.epoch_s:.3f} s)" if problem.continuous else f"{steps} epochs"


def _rounds_up(leg, costs, a: int, step_s: float) -> bool:
    """Continuous timing: a moving leg lasts its travel time rounded up to the step."""
    travel = float(costs.travel_s[a])
    return travel - 1e-6 <= leg.epochs * step_s < travel + step_s + 1e-6


def _check_exploration(problem: Problem, plan: Plan, arrivals: list, rep: ValidationReport) -> None:
    """2. exploration: first arrival in a never-explored cell explores it, nothing else does; an
    arrival also explores the unexplored edge cells its cell senses (``validate.edges``: the
    relation recomputed from the zones' geometry)."""
    err = rep.errors.append
    n, M = problem.grid.n_cells, plan.mission_epochs
    explorable = problem.grid.explorable
    sight = geometric_sight(problem)
    when = np.full(n, -1, dtype=np.int64)
    when[problem.explored_at_start] = 0  # explored before the plan starts (and starts under start_explored)
    seen = when >= 0
    for t, ri, li, cell, flagged in sorted(arrivals):
        fresh, edge = arrival_explores(sight, explorable, seen, cell)
        where = f"plan.robots.{ri}.legs.{li}.4: {problem.robots[ri].robot_id} leg {li}"
        check_edge_claim(plan.routes[ri].legs[li], edge,
                         f"plan.robots.{ri}.sensed_legs: {problem.robots[ri].robot_id} leg {li}", t > M, err)
        if t > M:  # on the way back after the mission end: sensors off
            if flagged:
                err(f"{where}: explores cell {cell} at step {t}, after the mission end at {M}")
            continue
        if flagged and not fresh:
            err(f"{where}: explores cell {cell}, which is "
                f"{'not explorable' if not explorable[cell] else f'explored at epoch {when[cell]}'}")
        if fresh and not flagged:
            err(f"{where}: enters unexplored cell {cell} without exploring it")
        if fresh:
            when[cell] = t
            seen[cell] = True
        when[list(edge)] = t
        seen[list(edge)] = True
    done = when[(when >= 0) & (when <= M)]
    coverage = np.cumsum(np.bincount(done, minlength=M + 1))[: M + 1].astype(np.int64)
    rep.explored_cells = int(coverage[-1])
    reached = np.flatnonzero(coverage >= problem.required_cells)
    rep.meets_err = reached.size > 0
    rep.mission_epochs = int(reached[0]) if reached.size else None
    if not rep.meets_err:
        rep.shortfalls.append(f"plan.coverage: ERR not met: {coverage[-1]} cells explored, "
                              f"{problem.required_cells} required")
        err(rep.shortfalls[-1])
    elif rep.mission_epochs != M:
        err(f"plan.mission_epochs: ERR is met at epoch {rep.mission_epochs}, plan claims {M}")
    _same_array(plan.coverage, coverage, "plan.coverage", "coverage per epoch differs from the one recomputed "
                "from the routes", "epoch", err)
    _same_array(plan.explored_epoch, when, "plan.explored_epoch", "epochs at which cells are explored differ "
                "from the routes", "cell", err)
    rep.meets_trt = M <= problem.trt_epochs


def _same_array(claimed, actual: np.ndarray, field: str, what: str, index: str, err) -> None:
    claimed = np.asarray(claimed)
    if claimed.shape != actual.shape:
        err(f"{field}: {what} ({claimed.size} values, expected {actual.size})")
        return
    bad = np.flatnonzero(~(claimed == actual))  # NaN differs from everything
    if bad.size:
        i = int(bad[0])
        err(f"{field}.{i}: {what} (first at {index} {i}: plan says {claimed[i]}, routes give {actual[i]})")


def _check_batteries(problem: Problem, plan: Plan, err) -> None:
    """3. battery, recomputed from the route (NaN and infinities are errors, never within tolerance)."""
    M = plan.mission_epochs
    for ri, (robot, route) in enumerate(zip(problem.robots, plan.routes)):
        at = f"plan.robots.{ri}"
        if not _finite(route, at, err):
            continue
        costs = problem.costs[robot.profile]
        energy = costs.energy_J
        spend = np.full(plan.end, costs.base_epoch_J)
        if route.off_epoch is not None:
            spend[route.off_epoch:] = 0.0  # powered down: pays nothing
        for leg in route.legs:
            if leg.swap:  # off on the charger / while the battery is changed
                spend[leg.start_epoch : leg.start_epoch + leg.epochs] = 0.0
                continue
            per = float(energy[costs.index[(leg.src, leg.dst)]]) / leg.epochs
            spend[leg.start_epoch : leg.start_epoch + leg.epochs] += per
            if leg.explores:
                spend[leg.start_epoch + leg.epochs - 1] += costs.explore_J[leg.dst]
            if leg.sensed:  # edge cells sensed on arrival: each its own exploring energy (docs/zones.md)
                spend[leg.start_epoch + leg.epochs - 1] += float(costs.explore_J[list(leg.sensed)].sum())
        battery = robot.battery_J - np.concatenate([[0.0], np.cumsum(spend)])
        for leg in route.legs:  # a swap ends with a full battery (only there: checked in the routes)
            if leg.swap:
                e = leg.start_epoch + leg.epochs
                battery[e:] += problem.full_J.get(robot.profile, 0.0) - battery[e]
        claimed = np.asarray(route.battery_J, dtype=float)
        if claimed.shape != battery.shape:
            err(f"{at}.battery_J: {robot.robot_id}: battery per epoch differs from the one recomputed from the "
                f"route ({claimed.size} values, expected {battery.size})")
        else:
            bad = np.flatnonzero(~(np.abs(claimed - battery) <= TOL_J))
            if bad.size:
                t = int(bad[0])
                err(f"{at}.battery_J.{t}: {robot.robot_id}: battery per epoch differs from the one recomputed "
                    f"from the route (first at epoch {t}: plan says {claimed[t]:.3f} J, route gives {battery[t]:.3f} J)")
        if not abs(route.energy_J - spend.sum()) <= TOL_J:
            err(f"{at}.energy_J: {robot.robot_id}: energy {route.energy_J:.1f} J claimed, route spends "
                f"{spend.sum():.1f} J")
        low = int(np.argmin(battery))
        if not battery[low] >= robot.reserve_J - TOL_J:
            err(f"{at}.battery_J.{low}: {robot.robot_id}: battery {battery[low]:.0f} J at epoch {low} is below "
                f"the reserve {robot.reserve_J:.0f} J")
        if problem.return_to_start:
            from sarplan.problem import return_energy  # the Problem's own lookup of the return tables

            back = return_energy(problem, robot)
            end = route.legs[-1].dst if route.legs else robot.start_cell
            if not battery[-1] - back[end] >= robot.reserve_J - TOL_J:
                err(f"{at}.battery_J.{plan.end}: {robot.robot_id}: ends with {battery[-1]:.0f} J, needs {back[end]:.0f} J "
                    f"to get back plus the reserve {robot.reserve_J:.0f} J")


def _finite(route, at: str, err) -> bool:
    """The route's battery and energy figures are finite numbers (NaN fails every comparison)."""
    battery = np.asarray(route.battery_J, dtype=float)
    if battery.size and not np.isfinite(battery).all():
        t = int(np.flatnonzero(~np.isfinite(battery))[0])
        err(f"{at}.battery_J.{t}: {route.robot_id}: battery at epoch {t} is {battery[t]} (not a finite number)")
        return False
    if not np.isfinite(route.energy_J):
        err(f"{at}.energy_J: {route.robot_id}: energy {route.energy_J} J (not a finite number)")
        return False
    return True
