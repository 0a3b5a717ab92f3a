"""The executor: flies a plan in continuous time, takes field events, replans online.

``Executor(problem, plan, mission)``: ``on_event(event)`` applies a field event now,
``advance(to_time_s)`` moves the clock in ticks of ``dt_s``, ``state()`` tells where every
robot is. Robots keep the plan's schedule: a move departs at its planned time (or on
arrival, when late) and runs at the commanded speed within the motion limits of
``model``; a cell counts for the mission when its data reached the base station.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from sarplan.costs import roll_angle, sample_elevation, transmit_factor
from sarplan.execution import model as M
from sarplan.execution.events import Event, check_event
from sarplan.execution.state import open_depots
from sarplan.problem import arrival_explores, base_station_xy, member_cost_keys
from sarplan.solvers.homing import home_legs, home_table
from sarplan.types import Plan, Problem

DT_S = 0.25  # simulation tick (s)
BEST_EFFORT_TRT = 2.0  # a replan that cannot meet ERR within TRT plans the earliest end within this many TRTs more


def BEST_EFFORT_STEPS(problem) -> int:  # noqa: N802 - a named tuning rule
    return int(BEST_EFFORT_TRT * max(problem.trt_epochs + 1, 1))

EPS = 1e-9
# after a replan that found no plan (robots hold, short of obstacles), the task planner tries again this
# long after, the wait doubling while it keeps failing, up to the end of the best-effort horizon
REPLAN_RETRY_S = 60.0
REPLAN_RETRY_GROWTH = 2.0
FAILSAFE_LEAD_S = 30.0  # a robot out of link leaves for its depot this long before its point of no return
TRACE_COLUMNS = ("time_s", "robot", "x_m", "y_m", "elevation_m", "speed_mps", "cell", "state", "P_rx_W", "P_tx_W",
                 "P_sensing_W", "P_idle_W", "P_motion_W", "P_total_W", "battery_J")
PLACED_COLUMNS = ("lon_deg", "lat_deg")  # WGS84, where the area is placed on the map (the grid has a CRS)
# the sensing payload's parts (the paper's GO1 breakdown table: profile ``components_W`` keys) and
# their trace columns: P_sensing_W split in the table's proportions, where a profile gives them
SENSING_PARTS = (("cameras_and_nano", "P_sensing_cameras_W"), ("lidar_3d_and_slam", "P_sensing_lidar_slam_W"),
                 ("human_recognition", "P_sensing_recognition_W"))
ROW_COLUMNS = ("time_s", "robot", "x_m", "y_m", "speed_mps", "cell", "state", "P_rx_W", "P_tx_W", "P_sensing_W",
               "P_idle_W", "P_motion_W", "P_total_W", "battery_J")  # what a tick records (elevation: from x, y)


@dataclass
class Task:
    """One planned leg in absolute time: move to ``dst`` (or sense in place when src == dst)."""

    src: int
    dst: int
    depart_s: float
    planned_s: float
    swap: bool = False  # a battery swap at a depot (the plan's swap leg): off while it lasts, then full
    waited: bool = False  # a swap that found every bay of its depot busy (said once in the events)


@dataclass
class Robot:
    rid: str
    key: str  # cost table
    model: M.RobotModel
    cell: int
    x: float
    y: float
    battery_J: float
    reserve_J: float
    tasks: deque = field(default_factory=deque)
    leg: Task | None = None
    along_m: float = 0.0
    length_m: float = 0.0
    ux: float = 0.0  # unit direction of the current move
    uy: float = 0.0
    v: float = 0.0
    v_cmd: float = 0.0
    status: str = "available"  # available | lost | depleted
    sensing: int = -1  # cell being sensed (data on its way or held)
    # what that sensing explores, delivered with it: the cell itself (first, where it explores it) and
    # the cells of areas explored from their edge it senses from there (docs/zones.md)
    sensed: tuple[int, ...] = ()
    sense_left_s: float = 0.0
    offline_s: float = 0.0  # seconds of the current cell sensed with the link down (that data is held)
    held: list = field(default_factory=list)  # (cell, upload seconds) sensed with the link down
    upload_left_s: float = 0.0
    pose: str = "up"  # up | to_down | down | to_up
    pose_left_s: float = 0.0
    drain: float = 1.0
    link_down_until: float = -1.0
    link_was_down: bool = False
    sense_scale: float = 1.0  # sensing power factor of a sense-in-place shorter than the sensing time
    sense_from_start: bool = False  # a late move's sensing, fitted to the time left (sensors on from its start)
    back_online_s: float = -1.0  # when it came back (robot_online), -1: never lost and back
    cells_after_online: int = 0  # cells whose data it delivered after coming back
    off_s: float = math.inf  # the plan's power-down time (off_epoch): once done, it pays nothing
    swap_end_s: float = -1.0  # end of the battery swap under way (-1: none)
    swap_J: float = 0.0  # charge when that swap ends
    bay_until_s: float = -1.0  # end of its last swap: its bay is busy until then (kept after the swap ends)
    swapped_in_J: float = 0.0  # charge the swaps so far added (energy spent = start - now + this)
    sided: bool = False  # its profile models side slopes (motion.side_slip): the ground's roll is sampled
    failsafe: bool = False  # out of link and on its own way to a depot (``_failsafe``)
    stranded: str = ""  # why its failsafe cannot take it home (said once in the events), "" when it can

    @property
    def active(self) -> bool:
        return self.status == "available"


class Executor:
    """Fly ``plan`` (made for ``problem`` of ``mission``) and keep it right with field events."""

    def __init__(self, problem: Problem, plan: Plan, mission, variation: dict | None = None, seed: int = 0,
                 dt_s: float = DT_S, replan_options=None, lie_down: bool = True, record: bool = True):
        from sarplan.solvers import SolverOptions

        self.problem, self.plan, self.mission = problem, plan, mission
        self.grid = problem.grid
        self.step_s = problem.epoch_s
        self.dt = dt_s
        self.t = 0.0
        self.record = record
        self.options = replan_options or SolverOptions(time_limit_s=2.0, energy_tiebreak=False)
        self.rng = np.random.default_rng(seed)
        self.centres = self.grid.centres_xy()
        radio = mission.spec.radio
        self.tx = transmit_factor(self.grid, base_station_xy(mission, self.grid), radio.reference_distance_m,
                                  radio.path_loss_exponent, radio.radiated_share, radio.max_factor)
        self.blocked = self.grid.blocked.reshape(-1).copy()
        self.slow = np.zeros(self.grid.n_cells, dtype=bool)
        self.uploaded = np.full(self.grid.n_cells, -1.0)  # time the cell's data reached the base, -1: not yet
        self.uploaded_by: dict[int, str] = {}
        self.deliveries: list[tuple[int, str, float]] = []
        self.sensed_at = np.full(self.grid.n_cells, -1.0)  # time it was sensed
        at_start = problem.explored_at_start  # the mission's convention: start cells explored at 0
        self.uploaded[at_start] = self.sensed_at[at_start] = 0.0
        self.required = problem.required_cells  # ERR's cells (fewer when obstacles block some)
        self.claimed: dict[int, str] = {}  # cell -> robot sensing (or about to) it
        self.events: list[dict] = []
        self.replans: list[dict] = []
        self._rows: list[tuple] = []  # one per robot and tick (ROW_COLUMNS); ``trace`` gives the columns
        self._columns: dict[str, list] | None = None
        raster = self.grid.elevation_fine_m if self.grid.elevation_fine_m is not None else self.grid.elevation_m
        self._level = not np.any(raster)  # ground at 0 m everywhere: no elevation to sample (as sample_elevation)
        self.lost_cells: dict[str, list[int]] = {}
        self.retry_at_s: float | None = None  # when the task planner tries again after a failed replan
        self._retry_gap_s = REPLAN_RETRY_S
        self.robots = self._robots(variation or {}, lie_down)
        self._shares = self._part_shares()  # the profiles' sensing breakdowns (fixed for the run)
        for robot, route in zip(self.robots, plan.routes):
            robot.tasks.extend(self._tasks(route.legs, 0))
            robot.off_s = route.off_epoch * self.step_s if route.off_epoch is not None else math.inf

    # --- set-up
    def _robots(self, variation: dict, lie_down: bool) -> list[Robot]:
        fleet = {m.robot_id: (m, key) for m, key in zip(self.mission.fleet, member_cost_keys(self.mission))}
        out = []
        for spec in self.problem.robots:
            member, key = fleet[spec.robot_id]
            f = {k: 1.0 + self.rng.uniform(-1, 1) * variation.get(f"{k}_percent", 0.0) / 100.0
                 for k in ("speed", "power", "friction")}
            model = M.RobotModel(M.varied_profile(member.profile, f["friction"]), member.speed_mps * f["speed"],
                                 f["power"], lie_down)
            x, y = self.centres[spec.start_cell]
            out.append(Robot(spec.robot_id, key, model, spec.start_cell, float(x), float(y), spec.battery_J,
                             spec.reserve_J, sided=getattr(model.profile.motion, "side_slip", None) is not None))
        return out

    def _tasks(self, legs, offset_step: int) -> list[Task]:
        """Plan legs as tasks: every move, and the waits that explore (sense in place)."""
        out = []
        for leg in legs:
            if leg.src != leg.dst or leg.senses or leg.swap:
                depart = (offset_step + leg.start_epoch) * self.step_s
                out.append(Task(leg.src, leg.dst, depart, leg.epochs * self.step_s, leg.swap))
        return out

    # --- the online API
    def state(self) -> dict:
        """Where every robot is and what the mission has explored, now."""
        return {
            "time_s": self.t,
            "explored_cells": int((self.uploaded >= 0).sum()),
            "required_cells": self.required,
            "robots": [{"robot": r.rid, "status": r.status, "cell": r.cell, "x_m": r.x, "y_m": r.y,
                        "battery_J": r.battery_J, "speed_mps": r.v, "link": self.link_up(r),
                        "held_cells": [c for c, _ in r.held], "tasks_left": len(r.tasks) + (r.leg is not None)}
                       for r in self.robots],
        }

    def advance(self, to_time_s: float, scheduled: list[Event] | None = None) -> None:
        """Run the clock to ``to_time_s``; ``scheduled`` events (sorted by time) are applied as their time comes."""
        queue = deque(sorted(scheduled or [], key=lambda e: e.time_s))
        while self.t < to_time_s - EPS:
            while queue and queue[0].time_s <= self.t + EPS:
                self.on_event(queue.popleft())
            self._tick(min(self.dt, to_time_s - self.t))
        while queue and queue[0].time_s <= self.t + EPS:
            self.on_event(queue.popleft())

    def on_event(self, e: Event) -> None:
        """Apply a field event at the current time; replan when it makes the plan wrong. InputError
        (field named) for an event naming a robot the fleet does not have or a cell off the grid."""
        robot = next((r for r in self.robots if r.rid == e.robot), None) if e.robot else None
        check_event(e, [r.rid for r in self.robots], self.grid.rows, self.grid.cols, "event")  # as a file's are
        self.events.append({"time_s": self.t, "kind": e.kind, "robot": e.robot or "",
                            "cell": list(e.cell) if e.cell else None})
        if e.kind in ("robot_lost", "battery_depleted"):
            self._lose(robot, "lost" if e.kind == "robot_lost" else "depleted")
            self.replan(f"{e.kind} {robot.rid}")
        elif e.kind == "battery_drain":
            robot.drain *= 1.0 + e.percent / 100.0
        elif e.kind == "link_lost":
            robot.link_down_until = max(robot.link_down_until, e.until_s)
            robot.link_was_down = True
            self.replan(f"link_lost {robot.rid}")  # it finishes its leg, then holds until the link is back
        elif e.kind == "robot_online":
            if robot.status != "available":
                robot.status, robot.back_online_s = "available", self.t
                robot.x, robot.y = (float(c) for c in self.centres[robot.cell])  # found at its last cell
                self.replan(f"robot_online {robot.rid}")
        elif e.kind == "obstacle":
            cell = self.grid.cell_of(*e.cell)
            if e.size_m < M.SMALL_OBSTACLE_M:
                self.slow[cell] = True
            elif not self.blocked[cell]:
                self.blocked[cell] = True
                self._reroute_failsafes()
                self.replan(f"obstacle at cell {list(e.cell)}")
        elif e.kind == "obstacle_cleared":
            self._clear(self.grid.cell_of(*e.cell), list(e.cell))

    def _clear(self, cell: int, rc: list) -> None:
        """An obstacle is gone: the cell is crossed at full speed, and one that blocked it is free again
        (the tables are rebuilt, ERR's cells recounted) and the robots are planned again. A cell the
        terrain blocks stays blocked (the event file is checked for it)."""
        self.slow[cell] = False
        if self.blocked[cell] and not self.problem.grid.blocked.reshape(-1)[cell]:
            self.blocked[cell] = False
            self.replan(f"obstacle cleared at cell {rc}")

    def _follows_tasks(self, r: Robot) -> bool:
        """It starts its next task when due: commandable, or out of link on its failsafe's way home."""
        return self.commandable(r) or (r.active and r.failsafe)

    def _failsafe(self, r: Robot) -> None:
        """Return plans with swaps: a robot out of link that holds (it cannot be given tasks) goes to
        its nearest open depot on its own and swaps once its point of no return is FAILSAFE_LEAD_S
        away, as a real robot's return-to-home failsafe does; it waits there until the link is back.
        Its way home reads the cost tables rebuilt after obstacles (``state.current_costs``); it books
        a swap bay as the replan's sorties do (``state.booked_bays``), waiting for the first free one,
        and keeps the battery for that wait; a robot no open depot can be reached from says so."""
        from sarplan.execution.state import booked_bays, current_costs

        p = self.problem
        if (r.failsafe and r.tasks) or not p.returns or p.swap_steps is None:
            return
        r.failsafe = False  # (on its way home it is never here between tasks; after its swap it holds again)
        depots = open_depots(self)
        costs = current_costs(self)[1][r.key]
        table, why = self._way_home(costs, depots, r.cell, "no open depot can be reached from its cell")
        if why:
            self._note_stranded(r, why)
            return
        now = int(math.floor(self.t / self.step_s + EPS))
        lead = int(math.ceil(FAILSAFE_LEAD_S / self.step_s))
        depot, way = int(table.depot[r.cell]), int(table.steps[r.cell])
        bays = booked_bays(self, skip=r)
        if r.battery_J >= self._failsafe_need_J(r, table, bays, depot, now, now + lead):
            return  # it may still hold FAILSAFE_LEAD_S and then go (the need only grows with the departure)
        arrive = now + way
        swap_at = bays.first_free(depot, arrive, p.swap_steps)
        tasks, depart = self._home_tasks(costs, table, r.cell, self.t)
        depart += (swap_at - arrive) * self.step_s
        tasks.append(Task(depot, depot, depart, p.swap_steps * self.step_s, True))
        r.tasks, r.failsafe = deque(tasks), True
        self.events.append({"time_s": self.t, "kind": "failsafe_home", "robot": r.rid,
                            "cell": list(self.grid.row_col(depot)), "swap_at_s": depart})

    def _reroute_failsafes(self) -> None:
        """A robot on its failsafe's way home whose way enters a cell now blocked drops it: it finishes
        its move and finds its way again on the rebuilt tables (the replan does not plan it: no link)."""
        for r in self.robots:
            if r.active and r.failsafe and any(self.blocked[t.dst] for t in r.tasks):
                r.tasks.clear()
                r.failsafe = False

    def _failsafe_need_J(self, r: Robot, table, bays, depot: int, now: int, leave: int) -> float:
        """Battery a robot at step ``now`` needs to leave for ``depot`` at step ``leave``, drive home,
        wait (powered) for a free swap bay and keep its reserve: the way's motion, the exploring of the
        fresh cells it may sense on the way (as the planners budget it) and the base energy until its
        swap starts (held here or at the depot, the same). It never falls as ``leave`` grows (a later
        arrival finds no earlier bay), so the point of no return is where it first exceeds the battery."""
        swap_at = bays.first_free(depot, leave + int(table.steps[r.cell]), self.problem.swap_steps)
        way_J = float(table.motion_J[r.cell] + table.explore_J[r.cell])
        return r.reserve_J + way_J + table.base_epoch_J * (swap_at - now)

    def _note_stranded(self, r: Robot, why: str) -> None:
        """The event list says (once per reason while its link is down) that the failsafe cannot take it home."""
        if r.stranded == why:
            return
        r.stranded = why
        self.events.append({"time_s": self.t, "kind": "failsafe_no_depot", "robot": r.rid,
                            "cell": list(self.grid.row_col(r.cell)), "reason": why})

    def link_up(self, r: Robot) -> bool:
        return self.t >= r.link_down_until - EPS

    def commandable(self, r: Robot) -> bool:
        """Available and reachable by the task planner (its link is up)."""
        return r.active and self.link_up(r)

    # --- simulation
    def _tick(self, dt: float) -> None:
        for r in self.robots:
            if r.active:
                self._step_robot(r, dt)
        self.t += dt
        for r in self.robots:
            if r.active and r.link_was_down and self.link_up(r):
                self.events.append({"time_s": self.t, "kind": "link_back", "robot": r.rid, "cell": None})
                r.link_was_down = r.failsafe = False
                r.stranded = ""
                self.replan(f"link_back {r.rid}")
        if self.retry_at_s is not None and self.t >= self.retry_at_s - EPS:
            self.replan("retry: the last replan found no plan")

    def _bay_free(self, r: Robot, swap: Task) -> bool:
        """A swap starts only in a free bay of its depot (``Problem.bays``): a robot that finds every
        bay busy (a late arrival, a failsafe's or a replan's swap it did not know of) waits, powered,
        and the event list says so once."""
        cap = self.problem.bays.get(swap.src)
        if cap is None:
            return True
        busy = sum(1 for o in self.robots
                   if o is not r and o.active and o.cell == swap.src and o.bay_until_s > self.t + EPS)
        if busy < cap:
            return True
        if not swap.waited:
            swap.waited = True
            self.events.append({"time_s": self.t, "kind": "bay_wait", "robot": r.rid,
                                "cell": list(self.grid.row_col(swap.src))})
        return False

    def _resting(self, r: Robot, dt: float) -> bool:
        """Powered down: during a battery swap (full when it ends), or once done after the plan's off time."""
        if r.swap_end_s >= 0:
            label = "swap"
            if self.t + dt >= r.swap_end_s - EPS:
                r.swapped_in_J += r.swap_J - r.battery_J
                r.battery_J, r.swap_end_s = r.swap_J, -1.0
        elif self.t >= r.off_s - EPS and r.leg is None and not r.tasks and r.sensing < 0 and r.upload_left_s <= 0:
            label = "off"
        else:
            return False
        if self.record:  # powered down: no power drawn
            self._rows.append((self.t, r.rid, r.x, r.y, r.v, r.cell, label, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, r.battery_J))
        return True

    def _step_robot(self, r: Robot, dt: float) -> None:
        if self._resting(r, dt):
            return
        if r.leg is None and r.sensing < 0 and not self.link_up(r):
            self._failsafe(r)
        if r.leg is None and r.sensing < 0 and r.tasks and self._follows_tasks(r) and r.pose == "up":
            nxt = r.tasks[0]
            rolling = r.v > 0 and nxt.src != nxt.dst and nxt.depart_s <= self.t + r.v / M.ACCEL_MPS2
            due = nxt.depart_s <= self.t + EPS or rolling  # a move due within a ramp's time: roll on, no stop
            if due and (not nxt.swap or self._bay_free(r, nxt)):
                self._start(r, r.tasks.popleft())
                if r.swap_end_s >= 0 and self._resting(r, dt):
                    return
        self._pose(r, dt)
        if r.leg is not None and r.leg.src != r.leg.dst:
            grade, cross, share = self._move(r, dt)
        else:  # standing at its cell (held: sensing, a pose, a wait): it has stopped, no motion power
            grade, cross, share = 0.0, 0.0, 0.0
            r.v = 0.0
        p = r.model.power_factor * r.drain
        prof = r.model.profile.power_W
        sensing = r.sensing >= 0 and (r.leg is None or r.leg.src == r.leg.dst or self._in_window(r))
        link = self.link_up(r)
        uploading = r.upload_left_s > 0 and link  # held data goes up alongside any streaming
        here = r.sensing if r.sensing >= 0 else r.cell
        # the tick its sensing ends is charged for the share of it still sensed (as a move's arrival tick)
        s_share = r.sense_scale * min(1.0, max(r.sense_left_s, 0.0) / dt) if sensing else 0.0
        rx = prof.reception * p
        tx = prof.transmission * p * (float(self.tx[here]) * s_share * link + float(self.tx[r.cell]) * uploading)
        sense = prof.sensing * p * s_share if sensing else 0.0
        idle = self._idle_W(r) * p
        motion = r.model.motion_W(grade, r.v, cross) * r.drain * share
        total = rx + tx + sense + idle + motion
        if self.record:
            self._rows.append((self.t, r.rid, r.x, r.y, r.v, r.cell, self._state_name(r), rx, tx, sense, idle, motion,
                               total, r.battery_J))
        r.battery_J -= total * dt
        if uploading:
            self._upload(r, dt)
        if sensing:
            if not link:
                r.offline_s += dt
            self._sense(r, dt)
        if r.battery_J <= 0.0:
            r.battery_J = max(r.battery_J, 0.0)
            self.events.append({"time_s": self.t + dt, "kind": "battery_depleted", "robot": r.rid, "cell": None})
            self._lose(r, "depleted")
            self.replan(f"battery_depleted {r.rid}")

    @property
    def trace(self) -> dict[str, list]:
        """The per-robot time series so far, by column (``trace_columns``); elevation sampled from x, y,
        lon/lat (WGS84) from x, y in the grid's CRS where the area is placed."""
        if self._columns is None or len(self._columns["time_s"]) != len(self._rows):
            cols = dict(zip(ROW_COLUMNS, (list(c) for c in zip(*self._rows)))) if self._rows else \
                {c: [] for c in ROW_COLUMNS}
            if self._level or not self._rows:
                cols["elevation_m"] = [0.0] * len(self._rows)
            else:
                xy = np.column_stack((cols["x_m"], cols["y_m"]))
                cols["elevation_m"] = [float(z) for z in sample_elevation(self.grid, xy)]
            if self.grid.crs is not None:
                from sarplan.terrain.geo import local_to_lonlat

                ll = local_to_lonlat(self.grid, np.column_stack((cols["x_m"], cols["y_m"])))
                cols["lon_deg"], cols["lat_deg"] = ll[:, 0].tolist(), ll[:, 1].tolist()
            cols.update(self._sensing_parts(cols))
            self._columns = {c: cols[c] for c in self.trace_columns}
        return self._columns

    def _part_shares(self) -> dict[str, tuple[float, ...]]:
        """Per robot with a sensing breakdown in its profile: each part's share of its sensing power."""
        out = {}
        for r in self.robots:
            parts = r.model.profile.components_W
            if all(k in parts for k, _ in SENSING_PARTS):
                total = sum(parts[k] for k, _ in SENSING_PARTS)
                out[r.rid] = tuple(parts[k] / total for k, _ in SENSING_PARTS) if total > 0 else (0.0,) * 3
        return out

    def _sensing_parts(self, cols: dict[str, list]) -> dict[str, list]:
        """The sensing power per payload part (None for a robot whose profile has no breakdown)."""
        shares = self._shares
        if not shares:
            return {}
        out = {}
        for j, (_, name) in enumerate(SENSING_PARTS):
            out[name] = [None if rid not in shares else p * shares[rid][j]
                         for rid, p in zip(cols["robot"], cols["P_sensing_W"])]
        return out

    @property
    def trace_columns(self) -> tuple[str, ...]:
        """The trace's columns: ``TRACE_COLUMNS``, lon/lat after x, y where the area is placed, and the
        sensing power per payload part after P_sensing_W where a robot's profile breaks it down."""
        cols = TRACE_COLUMNS
        if self._shares:
            at = cols.index("P_sensing_W") + 1
            cols = cols[:at] + tuple(name for _, name in SENSING_PARTS) + cols[at:]
        if self.grid.crs is None:
            return cols
        at = cols.index("y_m") + 1
        return cols[:at] + PLACED_COLUMNS + cols[at:]

    def _state_name(self, r: Robot) -> str:
        if r.leg is not None and r.leg.src != r.leg.dst:
            return "moving"
        if r.sensing >= 0:
            return "sensing"
        if r.pose != "up":
            return f"pose:{r.pose}"
        return "idle" if self.link_up(r) else "no_link"

    def _start(self, r: Robot, task: Task) -> None:
        """Begin a task: decide (now) whether it senses its cell: only one nobody explored or claimed."""
        if task.swap:  # off on the charger (or while the battery is changed) for the planned time
            r.swap_end_s, r.swap_J = self.t + task.planned_s, self.problem.full_J.get(r.key, r.battery_J)
            r.bay_until_s = r.swap_end_s
            return
        r.leg = task
        target = task.dst
        fresh, edge = self._explores(target)
        r.sense_scale, r.sense_from_start = 1.0, False
        senses = fresh or bool(edge)  # the robot senses on this arrival
        if senses:
            cells = ((target,) if fresh else ()) + edge
            self.claimed.update((c, r.rid) for c in cells)
            r.sensed = cells
            r.sensing, r.sense_left_s, r.offline_s = target, sum(self._sense_s(r, c) for c in cells), 0.0
        if task.src == task.dst:
            if senses and task.planned_s < r.sense_left_s:
                # sensing in place (the start cell) takes the planned wait, as the planner models it,
                # with the planned sensing energy: the sensors' power scaled to fit (a stated simplification)
                r.sense_scale, r.sense_left_s = r.sense_left_s / task.planned_s, task.planned_s
            r.leg = None if not senses else task
            return
        delta = self.centres[task.dst] - self.centres[task.src]
        r.length_m = float(np.hypot(*delta))
        r.ux, r.uy = (float(c) for c in delta / max(r.length_m, EPS))
        r.along_m = 0.0
        r.v_cmd = max(r.model.speed_mps, r.length_m / max(task.planned_s, EPS) * r.model.speed_mps
                      / self._nominal_speed(r)) if not self.problem.continuous else r.model.speed_mps
        if self.slow[task.dst]:
            r.v_cmd *= M.SMALL_OBSTACLE_SLOWDOWN
        if senses:
            self._fit_sensing(r, task)

    def _nominal_speed(self, r: Robot) -> float:
        member = next(m for m in self.mission.fleet if m.robot_id == r.rid)
        return member.speed_mps

    def _explores(self, cell: int) -> tuple[bool, tuple[int, ...]]:
        """What an arrival in ``cell`` explores now (``problem.arrival_explores``, docs/zones.md): the
        cell itself, and the cells of areas explored from their edge it senses, where nobody has
        sensed, delivered or claimed them and no obstacle blocks them."""
        explored = (self.uploaded >= 0) | (self.sensed_at >= 0) | self.blocked
        own, edge = arrival_explores(self.problem.sight, self.grid.explorable, explored, cell)
        return own and cell not in self.claimed, tuple(e for e in edge if e not in self.claimed)

    def _sense_s(self, r: Robot, cell: int) -> float:
        """Sensing time of a cell: as planned (the planner's exploring energy over its powers)."""
        p = r.model.profile.power_W
        return float(self.problem.costs[r.key].explore_J[cell] / (p.sensing + p.transmission * self.tx[cell]))

    def _in_window(self, r: Robot) -> bool:
        """Moving into a cell it explores: sensors on for the last ``sense_s`` of the move at cruise speed
        (from the start of a late move whose sensing was fitted to the time left, ``_fit_sensing``)."""
        return r.sense_from_start or (r.length_m - r.along_m) / max(r.v_cmd, EPS) <= r.sense_left_s + EPS

    def _fit_sensing(self, r: Robot, task: Task) -> None:
        """A move that departs late (a ramp from rest: an epoch-timed plan leaves no slack for it) with
        less time left to its planned arrival than its sensing takes senses from its start, in the time
        left (at least the move at ``CATCH_UP_LIMIT``), with the planned sensing energy: the sensors'
        power scaled to fit, as a sense-in-place shorter than its sensing time. Otherwise a chain of
        exploring moves would stay as late as its first ramp (each cell's sensing holding the robot).
        Called once ``_start`` has set the move's ``length_m``."""
        left = task.depart_s + task.planned_s - self.t
        if left >= r.sense_left_s - EPS:
            return
        fit = max(left, r.length_m / (M.CATCH_UP_LIMIT * r.model.speed_mps), self.dt)
        if fit < r.sense_left_s:
            r.sense_scale, r.sense_left_s, r.sense_from_start = r.sense_left_s / fit, fit, True

    def _move(self, r: Robot, dt: float) -> tuple[float, float, float]:
        """Advance along the leg; returns the grade and the side slope (rad) under the robot and the
        share of ``dt`` it moved (less than 1 in the tick it arrives: it is charged for that share).

        Behind schedule it runs faster (``CATCH_UP_LIMIT``), but never to arrive before the sensing
        of its destination ends (it could not leave before then: it would stand at the centre), and
        never faster than planned where that costs more per metre (``RobotModel.thrifty``)."""
        leg = r.leg
        grade, cross = (0.0, 0.0) if self._level else self._slope(r)
        left = r.length_m - r.along_m
        due = leg.depart_s + leg.planned_s - self.t  # time left to arrive as planned
        if r.sensing == leg.dst:
            due = max(due, r.sense_left_s)
        v_want = min(max(r.v_cmd, left / due) if due > EPS else math.inf, M.CATCH_UP_LIMIT * r.v_cmd)
        v_max = r.model.thrifty(grade, r.model.speed_limit(grade, v_want, cross), r.v_cmd, cross)
        nxt = r.tasks[0] if r.tasks else None
        arrive = self.t + left / max(r.v, r.v_cmd)
        goes_on = nxt is not None and nxt.src != nxt.dst and nxt.depart_s <= arrive + r.v_cmd / M.ACCEL_MPS2 + EPS
        if not goes_on:
            v_max = min(v_max, math.sqrt(2 * M.ACCEL_MPS2 * max(left, 0.0)))
        r.v = max(min(v_max, r.v + M.ACCEL_MPS2 * dt), r.v - M.ACCEL_MPS2 * dt, M.MIN_CREEP_MPS)
        share = min(1.0, max(left, 0.0) / (r.v * dt))
        r.along_m += r.v * dt
        if r.along_m >= r.length_m - EPS:
            r.x, r.y = (float(c) for c in self.centres[leg.dst])
            r.cell = leg.dst
            r.leg = None
            if not goes_on:
                r.v = 0.0
        else:
            sx, sy = self.centres[leg.src]
            r.x, r.y = float(sx + r.ux * r.along_m), float(sy + r.uy * r.along_m)
        return grade, cross, share

    def _slope(self, r: Robot) -> tuple[float, float]:
        """Grade (rad) under the robot, the DEM's rise over ``GRADE_LOOKAHEAD_M`` ahead along its
        move, and, for a profile that models side slopes (``motion.side_slip``), the ground's roll
        under it (``costs.roll_angle`` of the rise across the move over the same distance)."""
        h = M.GRADE_LOOKAHEAD_M
        pts = [[r.x, r.y], [r.x + r.ux * h, r.y + r.uy * h]]
        if r.sided:  # a point either side of the robot, h apart, across its heading
            pts += [[r.x + r.uy * h / 2, r.y - r.ux * h / 2], [r.x - r.uy * h / 2, r.y + r.ux * h / 2]]
        z = sample_elevation(self.grid, np.array(pts))
        grade = math.atan2(float(z[1] - z[0]), h)
        if not r.sided:
            return grade, 0.0
        along, across = float(z[1] - z[0]) / h, float(z[2] - z[3]) / h
        gx, gy = along * r.ux + across * r.uy, along * r.uy - across * r.ux
        return grade, float(roll_angle(np.array(gx), np.array(gy), (r.ux, r.uy)))

    def _sense(self, r: Robot, dt: float) -> None:
        r.sense_left_s -= dt
        if r.sense_left_s > EPS:
            return
        cells = list(r.sensed)
        r.sensing, r.sensed = -1, ()
        self.sensed_at[cells] = self.t + dt
        if r.leg is not None and r.leg.src == r.leg.dst:
            r.leg = None
        offline, r.offline_s = r.offline_s, 0.0
        for cell in cells:
            if offline <= EPS:  # streamed to the base as it was sensed
                self._count(r, cell, self.t + dt)
            else:  # what was sensed with the link down is sent when the link is up (as long as it took, at TX power)
                r.held.append((cell, offline * r.sense_scale / len(cells)))
                if len(r.held) == 1:
                    r.upload_left_s = r.held[0][1]

    def _upload(self, r: Robot, dt: float) -> None:
        r.upload_left_s -= dt
        if r.upload_left_s > EPS:
            return
        cell, _ = r.held.pop(0)
        self._count(r, cell, self.t + dt)
        r.upload_left_s = r.held[0][1] if r.held else 0.0

    def _count(self, r: Robot, cell: int, when: float) -> None:
        """The cell's data reached the base station: it counts for the mission (once)."""
        if self.claimed.get(cell) == r.rid:
            del self.claimed[cell]
        self.deliveries.append((cell, r.rid, when))  # every delivery, to check none is of a counted cell
        if self.uploaded[cell] < 0:
            self.uploaded[cell] = when
            self.uploaded_by[cell] = r.rid
            if r.back_online_s >= 0:
                r.cells_after_online += 1

    def _idle_W(self, r: Robot) -> float:
        pose = r.model.pose
        if pose is None or r.pose == "up":
            return r.model.profile.power_W.idle
        return {"to_down": pose.flex_down_W, "down": pose.idle_down_W, "to_up": pose.flex_up_W}[r.pose]

    def _pose(self, r: Robot, dt: float) -> None:
        """A legged robot lies down for an idle time longer than its break-even and stands up in time."""
        pose = r.model.pose
        if pose is None:
            return
        idle = r.leg is None and r.sensing < 0 and r.upload_left_s <= 0
        nxt = r.tasks[0].depart_s if (r.tasks and self._follows_tasks(r)) else math.inf
        if r.pose == "up" and idle and nxt - self.t >= pose.break_even_s:
            r.pose, r.pose_left_s = "to_down", pose.transition_s
        elif r.pose == "down" and nxt - self.t <= pose.transition_s + EPS:
            r.pose, r.pose_left_s = "to_up", pose.transition_s
        elif r.pose in ("to_down", "to_up"):
            r.pose_left_s -= dt
            if r.pose_left_s <= EPS:
                r.pose = "down" if r.pose == "to_down" else "up"

    def _lose(self, r: Robot, status: str) -> None:
        """The robot is out: its claims are released and data it still held is lost."""
        r.status = status
        r.v = 0.0
        r.leg, r.sensing, r.sensed, r.upload_left_s = None, -1, (), 0.0
        r.held.clear()
        for c in [c for c, who in self.claimed.items() if who == r.rid]:
            del self.claimed[c]
        self.lost_cells[r.rid] = [t.dst for t in r.tasks if self.uploaded[t.dst] < 0 and self.grid.explorable[t.dst]]
        r.tasks.clear()

    # --- online task planner
    def replan(self, trigger: str) -> dict:
        """Replan the required cells still unexplored for the robots still available (see ``state.py``)."""
        from sarplan.execution.state import apply_replan, replan_problem
        from sarplan.solvers import solve

        t0 = time.perf_counter()
        pending = self._pending_cells()
        built = replan_problem(self)
        entry = {"time_s": self.t, "trigger": trigger, "robots": [], "status": "", "solve_time_s": 0.0,
                 "owners": {}, "unassigned": {}, "message": ""}
        if built is None:
            entry["status"], entry["message"] = "not needed", "ERR is already met (or about to be) with the data in hand"
            self._schedule_retry(False)
            self._home_around_obstacles(self._stop_short_of_obstacles())
            self.replans.append(entry)
            return entry
        problem, now_step, members = built
        self.required = problem.required_cells
        entry["robots"] = [self.robots[i].rid for i in members]
        if not members:
            out = None
            entry["status"], entry["message"] = "no robots", "no robot is available: ERR cannot be met"
        elif self.problem.returns and not problem.depots:
            out = None
            entry["status"] = "infeasible"
            entry["message"] = "every depot is blocked by an obstacle: no robot can be brought back"
        else:
            out = solve(problem, self.options)
            if out.plan is None:  # ERR not within TRT: say so, and still plan the earliest completion
                left = f" ({problem.span(problem.horizon_epochs)} left)" if out.method == "bound" else ""
                entry["message"] = f"ERR can no longer be met within TRT: {out.reason}{left}"
                longer = replace(problem, horizon_epochs=problem.horizon_epochs + BEST_EFFORT_STEPS(problem))
                late = solve(longer, self.options)
                if late.plan is not None:
                    out, problem = late, longer
                    entry["best_effort"] = True
            entry["status"] = out.status.value
            entry["bound_s"] = None if out.lower_bound_epochs is None else (now_step + out.lower_bound_epochs) * self.step_s
            if out.plan is not None:
                apply_replan(self, problem, out.plan, now_step, members)
                entry["planned_end_s"] = (now_step + out.plan.mission_epochs) * self.step_s
            elif not entry["message"]:
                entry["message"] = f"ERR can no longer be met within TRT: {out.reason}"
        if out is None or out.plan is None:
            self._stop_short_of_obstacles()
        self._schedule_retry(out is None or out.plan is None)
        if self.retry_at_s is not None:
            entry["retry_at_s"] = self.retry_at_s
        entry["solve_time_s"] = time.perf_counter() - t0
        self._account(entry, pending, out)
        self.replans.append(entry)
        return entry

    def _schedule_retry(self, failed: bool) -> None:
        """After a replan with no plan and a robot the task planner can command, try again later
        (``REPLAN_RETRY_S``, growing while it fails) until the best-effort horizon ends; a plan, or
        a replan not needed, ends the retries. Any event's replan comes first when it comes earlier."""
        horizon_s = (self.problem.trt_epochs + BEST_EFFORT_STEPS(self.problem)) * self.step_s
        if not failed or not any(self.commandable(r) for r in self.robots) or self.t >= horizon_s:
            self.retry_at_s, self._retry_gap_s = None, REPLAN_RETRY_S
            return
        gap = self._retry_gap_s
        self.retry_at_s = min(self.t + gap, horizon_s)
        self._retry_gap_s = gap * REPLAN_RETRY_GROWTH

    def _stop_short_of_obstacles(self) -> list[Robot]:
        """No new plan: every robot keeps its tasks only up to the first that enters a cell an obstacle
        has blocked since (it holds there instead of driving into it, or swapping at a blocked depot).
        Returns the robots whose tasks were cut."""
        out = []
        for r in self.robots:
            cut = next((k for k, t in enumerate(r.tasks) if self.blocked[t.dst]), None)
            if cut is not None:
                r.tasks = deque(list(r.tasks)[:cut])
                out.append(r)
        return out

    def _home_around_obstacles(self, cut: list[Robot]) -> None:
        """ERR met (no replan needed), return plans: a commandable robot whose way home an obstacle cut
        goes on home around it, on the rebuilt tables, after the tasks it kept; one no open depot can
        be reached from says so (``no_way_home``) and holds."""
        from sarplan.execution.state import current_costs

        if not self.problem.returns:
            return
        depots = open_depots(self)
        costs = current_costs(self)[1]
        for r in cut:
            if not self.commandable(r):
                continue  # out of link: its failsafe, if any, takes it home
            last = r.tasks[-1] if r.tasks else r.leg
            here = last.dst if last is not None else r.cell
            depart = max(self.t, last.depart_s + last.planned_s) if last is not None else self.t
            table, why = self._way_home(costs[r.key], depots, here, "no open depot can be reached")
            if why:
                self.events.append({"time_s": self.t, "kind": "no_way_home", "robot": r.rid,
                                    "cell": list(self.grid.row_col(here)), "reason": why})
                continue
            r.tasks.extend(self._home_tasks(costs[r.key], table, here, depart)[0])

    def _way_home(self, costs, depots, here: int, unreachable: str):
        """The home table on the open ``depots`` and why ``here`` has no way home ('' when it has one;
        ``unreachable`` is the caller's wording when no open depot can be reached)."""
        table = home_table(costs, self.grid.n_cells, depots) if depots else None
        if table is None:
            return None, "every depot is blocked by an obstacle"
        return table, "" if np.isfinite(table.steps[here]) else unreachable

    def _home_tasks(self, costs, table, here: int, depart: float) -> tuple[list[Task], float]:
        """The moves home from ``here`` on ``table`` as tasks, the first departing at ``depart``,
        and when the last one ends."""
        tasks = []
        for src, dst, steps in home_legs(costs, table, here):
            tasks.append(Task(src, dst, depart, steps * self.step_s))
            depart += steps * self.step_s
        return tasks, depart

    def _pending_cells(self) -> set[int]:
        """Cells some plan still means to explore (lost robots' included) and nobody has yet."""
        cells = {t.dst for r in self.robots for t in r.tasks}
        for lost in self.lost_cells.values():
            cells |= set(lost)
        return {c for c in cells if self.grid.explorable[c] and self.uploaded[c] < 0 and self.sensed_at[c] < 0}

    def _account(self, entry: dict, pending: set[int], out) -> None:
        """Every pending cell: owned by an available robot, or why not (the replan never drops a cell silently)."""
        owner = {c: who for c, who in self.claimed.items()}
        for r in self.robots:
            if r.active:
                for t in r.tasks:
                    owner.setdefault(t.dst, r.rid)
        for c in sorted(pending):
            if c in owner and not self.blocked[c]:
                entry["owners"][int(c)] = owner[c]
            elif self.blocked[c]:
                entry["unassigned"][int(c)] = "unreachable: blocked by an obstacle"
            elif out is None or out.plan is None:
                entry["unassigned"][int(c)] = "unreachable: " + (entry["message"] or "no plan")
            else:
                entry["unassigned"][int(c)] = "not needed: the new plan meets ERR with other cells"

    # --- results
    def done(self) -> bool:
        """Nothing left to do: no robot has a task, a move, a cell to sense or data to send, and the task
        planner is not to try again after a failed replan."""
        busy = any(r.active and (r.tasks or r.leg or r.sensing >= 0 or r.held) for r in self.robots)
        return not busy and self.retry_at_s is None

    def coverage_times(self) -> np.ndarray:
        """Sorted times (s) at which cells reached the base station."""
        return np.sort(self.uploaded[self.uploaded >= 0])

    def completion_s(self) -> float | None:
        """When ERR was met (data at the base), or None."""
        times = self.coverage_times()
        need = self.required
        return float(times[need - 1]) if need <= times.size and need > 0 else (0.0 if need <= 0 else None)
