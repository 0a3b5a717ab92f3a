"""The independent validator: re-checks a plan against its problem, knowing no solver.

It recomputes everything from the routes alone: legal moves (multi-epoch ones
included; in continuous timing each move's duration is its travel time rounded up to the
planning step), one position per robot at every epoch (contiguous legs from its start),
who explores what and when (the paper's rule: sensors on when entering a cell nobody
explored before), coverage per epoch, the epoch ERR is met, and every robot's battery
(base energy every epoch, motion energy of each move spread over its epochs,
exploring energy on arrival), which must never fall below the reserve (nor below the
reserve plus the return energy at the end, when the mission asks). Every number must be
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

from sarplan.types import Plan, Problem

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
    arrivals = _check_routes(problem, plan, err)
    if rep.errors:
        return rep
    _check_exploration(problem, plan, arrivals, rep)
    _check_batteries(problem, plan, err)
    return rep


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
            elif leg.explores:
                err(f"{where}: explores, but the robot is busy until step {robot.free_from}")
        if t != M:
            err(f"{at}.legs: {name}: route ends at epoch {t}, plan.mission_epochs is {M}")
    return arrivals


def _span(problem: Problem, steps: int) -> str:
    return f"{steps} steps ({steps * problem.epoch_s:.3f} s)" if problem.continuous else f"{steps} epochs"


def _rounds_up(leg, costs, a: int, step_s: float) -> bool:
    """Continuous timing: a moving leg lasts its travel time rounded up to the step."""
    travel = float(costs.travel_s[a])
    return travel - 1e-6 <= leg.epochs * step_s < travel + step_s + 1e-6


def _check_exploration(problem: Problem, plan: Plan, arrivals: list, rep: ValidationReport) -> None:
    """2. exploration: first arrival in a never-explored cell explores it, nothing else does."""
    err = rep.errors.append
    n, M = problem.grid.n_cells, plan.mission_epochs
    explorable = problem.grid.explorable
    when = np.full(n, -1, dtype=np.int64)
    when[problem.explored_at_start] = 0  # explored before the plan starts (and starts under start_explored)
    for t, ri, li, cell, flagged in sorted(arrivals):
        fresh = explorable[cell] and when[cell] < 0
        where = f"plan.robots.{ri}.legs.{li}.4: {problem.robots[ri].robot_id} leg {li}"
        if flagged and not fresh:
            err(f"{where}: explores cell {cell}, which is "
                f"{'not explorable' if not explorable[cell] else f'explored at epoch {when[cell]}'}")
        if fresh and not flagged:
            err(f"{where}: enters unexplored cell {cell} without exploring it")
        if fresh:
            when[cell] = t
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
        spend = np.full(M, costs.base_epoch_J)
        for leg in route.legs:
            per = float(energy[costs.index[(leg.src, leg.dst)]]) / leg.epochs
            spend[leg.start_epoch : leg.start_epoch + leg.epochs] += per
            if leg.explores:
                spend[leg.start_epoch + leg.epochs - 1] += costs.explore_J[leg.dst]
        battery = robot.battery_J - np.concatenate([[0.0], np.cumsum(spend)])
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
                err(f"{at}.battery_J.{M}: {robot.robot_id}: ends with {battery[-1]:.0f} J, needs {back[end]:.0f} J "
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
