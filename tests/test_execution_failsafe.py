"""The lost-link failsafe and failed replans (docs/execution.md): the failsafe books a swap bay and
reads the cost tables rebuilt after obstacles, says so when no open depot can be reached, and
no two robots swap in a bay that holds one; robots held short of an obstacle are planned again."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make_problem
from sarplan.execution import Executor
from sarplan.execution.events import Event
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.homing import home_table

OPTIONS = SolverOptions(work_limit=2000, energy_tiebreak=False)
FAR_S = 1e5  # a link that stays down for the rest of the test


def _mission(count: int, battery_J: float, capacity: int | None = None):
    ret = {"to": "base", "swap_s": 60}
    if capacity is not None:
        ret["capacity"] = capacity
    kw = dict(tfs=count, conventions={"start_explored": False}, timing="continuous", trt_s=2500,
              fleet=[{"profile": "wheeled", "count": count, "overrides": {"max_speed_mps": 1.0, "battery_J": battery_J}}])
    kw["return"] = ret
    m, p = make_problem(count, **kw)
    plan = solve(p, OPTIONS).plan
    assert plan is not None
    return m, p, plan


def _between_legs(ex, r, limit_s: float = 60.0) -> None:
    """Run the clock until ``r`` is in a cell, not on a move nor sensing."""
    end = ex.t + limit_s
    while (r.leg is not None or r.sensing >= 0) and ex.t < end:
        ex.advance(ex.t + ex.dt)
    assert r.leg is None and r.sensing < 0


def _low_battery(ex, r) -> None:
    """Leave ``r`` just the battery to go home now (its way's motion and the base energy until its
    swap, a wait for a bay included, and its reserve): its point of no return is now."""
    from sarplan.execution.state import booked_bays, current_costs, open_depots

    depots = open_depots(ex)
    table = home_table(current_costs(ex)[1][r.key], ex.grid.n_cells, depots)
    now = int(np.floor(ex.t / ex.step_s + 1e-9))
    need = ex._failsafe_need_J(r, table, booked_bays(ex, skip=r), int(table.depot[r.cell]), now, now)
    r.battery_J = need + 5.0


def _far_from_home(ex, p, plan, cells: int = 3) -> None:
    """Run the clock until robot 0 is between legs in a cell at least ``cells`` moves from its depot."""
    table = home_table(p.costs[p.robots[0].profile], p.grid.n_cells, p.depots)
    leg = next(g for g in plan.routes[0].legs if g.src != g.dst and len(table.path(g.dst)) >= cells)
    ex.advance((leg.start_epoch + leg.epochs) * p.epoch_s + 0.5)
    _between_legs(ex, ex.robots[0])


def _swapping(ex, depot: int) -> np.ndarray:
    """Robots in state ``swap`` at ``depot`` at each recorded time."""
    t, cell, state = (np.array(ex.trace[k]) for k in ("time_s", "cell", "state"))
    at = (state == "swap") & (cell == depot)
    times, counts = np.unique(t[at], return_counts=True)
    return counts


def test_the_failsafe_books_a_free_bay_and_no_two_robots_share_one():
    """wheeled-2 loses its link with just its way home in its battery while wheeled-1 is about to
    swap in the base's only bay: it drives home, waits for the bay and swaps after wheeled-1."""
    m, p, plan = _mission(2, 2500.0, capacity=1)
    (depot,) = p.depots
    swap1 = next(g for g in plan.routes[0].legs if g.swap)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    r2 = ex.robots[1]
    ex.advance(swap1.start_epoch * p.epoch_s - 2.0)
    _between_legs(ex, r2)
    ex.on_event(Event(time_s=ex.t, kind="link_lost", robot=r2.rid, until_s=FAR_S))
    booked = next((t.depart_s, t.depart_s + t.planned_s) for t in ex.robots[0].tasks if t.swap)  # wheeled-1's swap
    _low_battery(ex, r2)
    ex.advance(ex.t + 600.0)
    home = next(e for e in ex.events if e["kind"] == "failsafe_home" and e["robot"] == r2.rid)
    assert home["cell"] == list(p.grid.row_col(depot)) and home["time_s"] < booked[1]
    assert home["swap_at_s"] >= booked[1] - 1e-6  # its bay booked after wheeled-1's swap, not across it
    swaps = [(k, t) for k, t in enumerate(ex.trace["time_s"]) if ex.trace["state"][k] == "swap"]
    first = {rid: min(t for k, t in swaps if ex.trace["robot"][k] == rid) for rid in ("wheeled-1", "wheeled-2")}
    assert first["wheeled-1"] < first["wheeled-2"]
    counts = _swapping(ex, depot)
    assert counts.size and counts.max() <= p.bays[depot]
    assert r2.status == "available" and min(b for k, b in enumerate(ex.trace["battery_J"])
                                            if ex.trace["robot"][k] == r2.rid) >= 0.0


def test_a_swap_waits_for_a_busy_bay_whoever_booked_it():
    """The executor's own rule: a robot whose planned swap finds the bay busy (here another robot
    was put on the bay first) waits for it, and the event list says so."""
    m, p, plan = _mission(2, 2500.0, capacity=1)
    (depot,) = p.depots
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    swap1 = next(g for g in plan.routes[0].legs if g.swap)
    ex.advance(swap1.start_epoch * p.epoch_s - 1.0)
    other = ex.robots[1]
    other.cell, other.leg, other.tasks = depot, None, type(other.tasks)()  # swapping in the one bay when wheeled-1 comes
    other.swap_end_s = other.bay_until_s = ex.t + 30.0
    other.swap_J = other.battery_J
    ex.advance(ex.t + 120.0)
    assert any(e["kind"] == "bay_wait" and e["robot"] == "wheeled-1" for e in ex.events)
    assert _swapping(ex, depot).max() <= 1


def _out_of_link_far_from_home():
    """(mission, problem, plan, executor, robot): one robot far from home, its link lost until FAR_S."""
    m, p, plan = _mission(1, 3500.0)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    r = ex.robots[0]
    _far_from_home(ex, p, plan)
    ex.on_event(Event(time_s=ex.t, kind="link_lost", robot=r.rid, until_s=FAR_S))
    return m, p, plan, ex, r


def test_the_failsafe_way_home_avoids_a_cell_an_obstacle_blocked():
    """The way home reads the tables rebuilt after the obstacle: the robot goes round the blocked
    cell that the mission's tables would drive it through."""
    m, p, plan, ex, r = _out_of_link_far_from_home()
    (depot,) = p.depots
    way = home_table(p.costs[r.key], p.grid.n_cells, p.depots).path(r.cell)
    assert len(way) >= 2, way
    blocked = way[0]
    ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=p.grid.row_col(blocked), size_m=1.0))
    _low_battery(ex, r)
    when = ex.t
    ex.advance(ex.t + 600.0)
    assert any(e["kind"] == "failsafe_home" for e in ex.events)
    t, cell, robot = (np.array(ex.trace[k]) for k in ("time_s", "cell", "robot"))
    assert not np.any((t > when) & (cell == blocked)), "drove into the blocked cell"
    assert r.cell == depot and "swap" in set(np.array(ex.trace["state"])[t > when])


def test_a_robot_no_open_depot_can_be_reached_from_says_so_once():
    m, p, plan, ex, r = _out_of_link_far_from_home()
    row, col = p.grid.row_col(r.cell)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            rr, cc = row + dr, col + dc
            if (dr or dc) and 0 <= rr < p.grid.rows and 0 <= cc < p.grid.cols:
                ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=(rr, cc), size_m=1.0))
    ex.advance(ex.t + 60.0)
    notes = [e for e in ex.events if e["kind"] == "failsafe_no_depot"]
    assert len(notes) == 1 and notes[0]["robot"] == r.rid and "no open depot can be reached" in notes[0]["reason"]
    assert notes[0]["cell"] == [row, col]
    assert not any(e["kind"] == "failsafe_home" for e in ex.events)


def test_every_depot_blocked_is_said_in_the_failsafes_event():
    m, p, plan, ex, r = _out_of_link_far_from_home()
    (depot,) = p.depots
    ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=p.grid.row_col(depot), size_m=1.0))
    ex.advance(ex.t + 30.0)
    notes = [e for e in ex.events if e["kind"] == "failsafe_no_depot"]
    assert len(notes) == 1 and "every depot is blocked" in notes[0]["reason"]


def test_an_obstacle_on_a_failsafe_way_home_sends_it_round():
    """An obstacle found ahead on a robot's failsafe way home (the replan, which plans the others,
    finds a plan): the robot drops that way and finds another on the rebuilt tables."""
    m, p, plan = _mission(2, 2500.0)
    (depot,) = p.depots
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    r2 = ex.robots[1]
    table = home_table(p.costs[r2.key], p.grid.n_cells, p.depots)
    leg = next(g for g in plan.routes[1].legs if g.src != g.dst and len(table.path(g.dst)) >= 4)
    ex.advance((leg.start_epoch + leg.epochs) * p.epoch_s + 0.5)
    _between_legs(ex, r2)
    ex.on_event(Event(time_s=ex.t, kind="link_lost", robot=r2.rid, until_s=FAR_S))
    _low_battery(ex, r2)
    ex.advance(ex.t + ex.dt)
    assert r2.failsafe and len(r2.tasks) >= 3 and r2.tasks[-1].swap
    ahead = r2.tasks[-3].dst  # the last cell before the depot, beyond the move under way
    assert ahead != depot and ahead != r2.cell and ahead != r2.leg.dst
    when = ex.t
    ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=p.grid.row_col(ahead), size_m=1.0))
    assert ex.replans[-1]["status"] in ("optimal", "feasible"), ex.replans[-1]
    ex.advance(ex.t + 300.0)
    t, cell, robot, state = (np.array(ex.trace[k]) for k in ("time_s", "cell", "robot", "state"))
    mine = (robot == r2.rid) & (t > when)
    assert not np.any(mine & (cell == ahead)), "drove into the blocked cell"
    assert r2.cell == depot and "swap" in set(state[mine]) and r2.status == "available"


# --- after a failed replan: robots held short of an obstacle are planned again
def _depot_blocked(ex, p, plan):
    """Block the only depot while robot 0 is out before its swap: the replan finds no plan."""
    (depot,) = p.depots
    swap = next(g for g in plan.routes[0].legs if g.swap)
    ex.advance(swap.start_epoch * p.epoch_s - 60.0)
    ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=p.grid.row_col(depot), size_m=1.0))
    failed = ex.replans[-1]
    assert failed["status"] == "infeasible" and "every depot is blocked" in failed["message"]
    return depot, failed


def test_an_obstacle_cleared_plans_the_held_robots_again():
    m, p, plan = _mission(1, 3500.0)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    depot, failed = _depot_blocked(ex, p, plan)
    ex.advance(ex.t + 20.0)
    ex.on_event(Event(time_s=ex.t, kind="obstacle_cleared", cell=p.grid.row_col(depot)))
    again = ex.replans[-1]
    assert again["trigger"] == f"obstacle cleared at cell {list(p.grid.row_col(depot))}"
    assert again["status"] in ("optimal", "feasible") and again["robots"] == ["wheeled-1"]
    assert ex.retry_at_s is None  # a plan ends the retries
    ex.advance(ex.t + 900.0)
    r = ex.robots[0]
    assert r.status == "available" and r.cell == depot and ex.completion_s() is not None


def test_after_a_failed_replan_the_task_planner_tries_again_later():
    """No event comes: the task planner tries again REPLAN_RETRY_S after, then twice as long after,
    and the run is not over while it is to try again."""
    from sarplan.execution.executor import REPLAN_RETRY_GROWTH, REPLAN_RETRY_S

    m, p, plan = _mission(1, 3500.0)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    _, failed = _depot_blocked(ex, p, plan)
    assert failed["retry_at_s"] == pytest.approx(failed["time_s"] + REPLAN_RETRY_S)
    assert not ex.done()
    ex.advance(failed["time_s"] + REPLAN_RETRY_S * (1 + REPLAN_RETRY_GROWTH) + 1.0)
    retries = [e for e in ex.replans if e["trigger"].startswith("retry")]
    assert [e["time_s"] for e in retries] == pytest.approx(
        [failed["time_s"] + REPLAN_RETRY_S, failed["time_s"] + REPLAN_RETRY_S * (1 + REPLAN_RETRY_GROWTH)], abs=ex.dt)
    assert all(e["status"] == "infeasible" for e in retries)


def test_link_back_plans_a_robot_held_short_of_an_obstacle_again():
    """The robot held short after the failed replan loses its link and gets it back once the depot is
    clear: the link-back replan plans it and it goes home."""
    m, p, plan = _mission(1, 3500.0)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    depot, failed = _depot_blocked(ex, p, plan)
    ex.on_event(Event(time_s=ex.t, kind="link_lost", robot="wheeled-1", until_s=ex.t + 30.0))
    ex.blocked[depot] = False  # cleared while the robot was out of link (the replan then had nobody to plan)
    ex.advance(ex.t + 31.0)
    back = next(e for e in ex.replans if e["trigger"] == "link_back wheeled-1")
    assert back["status"] in ("optimal", "feasible")
    ex.advance(ex.t + 900.0)
    assert ex.robots[0].cell == depot and ex.robots[0].status == "available"


def test_after_err_is_met_a_robot_goes_home_round_an_obstacle_on_its_way():
    """ERR met, the robots heading home: an obstacle on a robot's way home needs no replan, yet the
    robot goes round it on the rebuilt tables (it drove into it, and then held short of it)."""
    m, p, plan = _mission(1, 90000.0)
    (depot,) = p.depots
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    r = ex.robots[0]
    ex.advance(plan.mission_epochs * p.epoch_s + 0.5)
    _between_legs(ex, r)
    moves = [t for t in r.tasks if t.src != t.dst]
    assert len(moves) >= 2, "the way home is too short for the test"
    ahead = moves[0].dst
    assert ahead != depot
    when = ex.t
    ex.on_event(Event(time_s=ex.t, kind="obstacle", cell=p.grid.row_col(ahead), size_m=1.0))
    assert ex.replans[-1]["status"] == "not needed"
    ex.advance(ex.t + 300.0)
    t, cell = np.array(ex.trace["time_s"]), np.array(ex.trace["cell"])
    assert not np.any((t > when) & (cell == ahead)), "drove into the blocked cell"
    assert r.cell == depot


def test_simulate_prints_what_the_failsafe_did(tmp_path):
    """`sarplan simulate` says when a robot out of link went home on its own, and when it could not."""
    import json

    import yaml

    from conftest import mission_dict, plan_file, sarplan_in_process

    d = mission_dict(tfs=1, trt_s=2500, timing="continuous", conventions={"start_explored": False},
                     fleet=[{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 3500.0}}])
    d["return"] = {"to": "base", "swap_s": 60}
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(d))
    plan_file(mission, tmp_path, work_limit=2000)
    home, stuck = tmp_path / "home.yaml", tmp_path / "stuck.yaml"
    home.write_text(yaml.safe_dump({"events": [{"time_s": 20, "kind": "link_lost", "robot": "wheeled-1",
                                                "until_s": 3000}]}))
    stuck.write_text(yaml.safe_dump({"events": [{"time_s": 20, "kind": "link_lost", "robot": "wheeled-1",
                                                 "until_s": 3000},
                                                {"time_s": 21, "kind": "obstacle", "cell": [0, 0], "size_m": 1.0}]}))
    args = ("simulate", mission, "--plan", tmp_path / "plan.json", "--nominal", "--quiet", "--events")
    res = sarplan_in_process(*args, home)
    assert res.returncode == 0, res.stderr
    assert "wheeled-1 out of link at" in res.stdout and "failsafe home to depot cell [0, 0], swap at" in res.stdout
    res = sarplan_in_process(*args, stuck)
    assert res.returncode == 0, res.stderr
    assert "its failsafe cannot take it home: every depot is blocked by an obstacle" in res.stdout
    doc = json.loads(sarplan_in_process(*args, stuck, "--json").stdout)
    assert [e["kind"] for e in doc["runs"][0]["events"]].count("failsafe_no_depot") == 1


def test_a_replan_during_a_swap_starts_the_robot_full_when_the_swap_ends():
    """A robot replanned while its battery is being swapped is busy until the swap ends and has the
    full battery then (it was planned free at once, on the charge it came home with)."""
    from sarplan.execution.state import replan_problem

    m, p, plan = _mission(1, 3500.0)
    swap = next(g for g in plan.routes[0].legs if g.swap)
    ex = Executor(p, plan, m, replan_options=OPTIONS)
    ex.advance(swap.start_epoch * p.epoch_s + 10.0)
    r = ex.robots[0]
    assert r.swap_end_s > ex.t and r.battery_J < p.full_J[r.key]
    problem, now, _ = replan_problem(ex)
    spec = problem.robots[0]
    assert spec.battery_J == pytest.approx(p.full_J[r.key])
    assert (now + spec.free_from) * p.epoch_s >= r.swap_end_s - 1e-9
    from sarplan.validate import validate_plan

    out = solve(problem, OPTIONS)
    assert out.plan is not None and validate_plan(problem, out.plan).ok  # the replan's plan is a true plan
