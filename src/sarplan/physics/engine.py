"""The physics engine run: robots follow their legs over the MuJoCo terrain.

Each robot drives its legs in order, departing each at the plan's scheduled time or on
arrival from the previous one, whichever is later (as an executor would). A waypoint
controller turns towards the next cell centre, then drives at the profile's speed.

Wheeled robot (rigid bodies and contacts): two driven wheels with motors (torque limit
per wheel, electrical power limit for both, a drive efficiency) and two ball casters.
Rolling resistance, which MuJoCo does not have, is an explicit torque ``c_rr * N * r``
against the spin of every wheel and caster, ``N`` the contact normal force the engine
measures at that wheel: it is where rolling resistance acts on a real tyre, it follows
the load on each wheel (``cos(theta)`` on a slope, load transfer, bumps), and the motors
must pay it. Electrical power = sum over the motors of max(torque x speed, 0) /
efficiency (no regeneration): integrated over time into the battery.

Quadruped: no gait is simulated. A rigid body on four frictionless feet is pushed along
its track; the engine gives its speed and the slope under it (the body's pitch on its
feet); its power is the profile's slope-table power at that slope and speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sarplan.physics.config import ControllerConfig, EngineConfig
from sarplan.physics.world import (CASTER_RADIUS_M, Terrain, body_xml, ground_frame, set_heights, terrain_of,
                                  wheeled_footprint, wheeled_xml, world_xml)
from sarplan.profiles import RobotProfile, WheeledPhysics
from sarplan.types import Grid

LOG_EVERY_S = 0.1  # trace sample period


@dataclass(frozen=True)
class DriveLeg:
    """One leg to drive: from cell ``src`` to ``dst`` (a wait when equal)."""

    src: int
    dst: int
    depart_s: float  # scheduled departure
    duration_s: float  # scheduled duration (a wait lasts this long)
    explores: bool
    explore_J: float = 0.0  # sensing + transmission energy paid on arrival (planner's figure)
    sensed: tuple[int, ...] = ()  # edge-explored cells the arrival senses besides ``dst`` (docs/zones.md)

    @property
    def explored_cells(self) -> tuple[int, ...]:
        """The cells this leg's arrival explores: ``dst`` when it explores it, then ``sensed``."""
        return ((self.dst,) if self.explores else ()) + self.sensed


@dataclass(frozen=True)
class RobotRun:
    """A robot to drive: its profile, speed, start cell and legs."""

    robot_id: str
    profile: RobotProfile
    speed_mps: float
    start_cell: int
    legs: tuple[DriveLeg, ...]
    battery_J: float


@dataclass
class LegResult:
    """What the engine measured on one leg."""

    index: int
    start_s: float
    end_s: float
    motion_J: float
    status: str = "done"  # done | timeout | stopped: ... | not driven
    max_tilt_deg: float = 0.0
    max_speed_mps: float = 0.0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass
class Trace:
    """One robot's time series (sampled every ``LOG_EVERY_S``)."""

    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    y: list = field(default_factory=list)
    z: list = field(default_factory=list)
    speed: list = field(default_factory=list)
    motion_J: list = field(default_factory=list)  # cumulative
    battery_J: list = field(default_factory=list)
    explored: list = field(default_factory=list)  # (time, cell) of each arrival that explores

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(getattr(self, k)) for k in ("t", "x", "y", "z", "speed", "motion_J", "battery_J")}


@dataclass
class RobotOutcome:
    robot_id: str
    legs: list[LegResult]
    trace: Trace
    motion_J: float
    battery_J: float


class _Robot:
    """Controller state and bookkeeping of one robot in the engine."""

    def __init__(self, run: RobotRun, model, centres: np.ndarray, engine: EngineConfig, ctl: ControllerConfig):
        self.run, self.engine, self.ctl = run, engine, ctl
        self.wheeled = isinstance(run.profile.motion, WheeledPhysics)
        self.body = model.body(run.robot_id).id
        self.root = model.joint(f"{run.robot_id}_root").dofadr[0]
        self.centres = centres
        name = run.robot_id
        if self.wheeled:
            self.wq = [model.joint(f"{name}_wheel{i}").qposadr[0] for i in (0, 1)]
            self.wv = [model.joint(f"{name}_wheel{i}").dofadr[0] for i in (0, 1)]
            self.cv = [model.joint(f"{name}_caster{i}").dofadr[0] for i in (0, 1)]
            self.act = [model.actuator(f"{name}_m{i}").id for i in (0, 1)]
            self.integral = np.zeros(2)
            self.cmd = [0.0, 0.0]  # forward speed and yaw rate the wheels are driven at (ramped)
        else:
            self.act = [model.actuator(f"{name}_{a}").id for a in ("fx", "fy", "tz")]
            self.integral = np.zeros(2)
        p = run.profile
        self.power_limit = engine.power_limit_W if engine.power_limit_W is not None else p.motor_power_W
        self.leg = 0
        self.leg_start = None  # time the current leg began (None: not yet)
        self.arrived_at = None  # dwell: time it reached the centre
        self.tilt_since = None
        self.stall_ref = None  # (time, distance to the target) the stall check measures from
        self.results: list[LegResult] = []
        self.cur: LegResult | None = None
        self.motion_J = 0.0
        self.battery_J = run.battery_J
        self.trace = Trace()
        self.done = not run.legs
        self.stopped = ""

    # ---- state ----
    def pose(self, data):
        xpos = data.xpos[self.body]
        R = data.xmat[self.body].reshape(3, 3)
        return xpos, R

    def tilt_deg(self, data) -> float:
        R = data.xmat[self.body].reshape(3, 3)
        return math.degrees(math.acos(max(-1.0, min(1.0, R[2, 2]))))

    def speed(self, data) -> float:
        """Horizontal speed (m/s) of the body (free joint: world-frame linear velocity)."""
        v = data.qvel[self.root:self.root + 2]
        return float(math.hypot(v[0], v[1]))

    def target(self):
        leg = self.run.legs[self.leg]
        return self.centres[leg.dst]


def _ramp(cmd: list, v: float, w: float, dv: float, dw: float) -> tuple[float, float]:
    """Move ``cmd`` (forward speed, yaw rate) towards (v, w) by at most (dv, dw); the new command."""
    cmd[0] += max(-dv, min(dv, v - cmd[0]))
    cmd[1] += max(-dw, min(dw, w - cmd[1]))
    return cmd[0], cmd[1]


class Engine:
    """A MuJoCo world of one grid and the robots to drive on it."""

    def __init__(self, grid: Grid, runs: list[RobotRun], engine: EngineConfig | None = None,
                 controller: ControllerConfig | None = None, seed: int = 0, terrain: Terrain | None = None):
        self.cfg = engine or EngineConfig()
        self.ctl = controller or ControllerConfig()
        self.grid = grid
        self.centres = grid.centres_xy()  # once: the control path reads it every step
        self.terrain = terrain or terrain_of(grid, self.cfg, seed)
        parts = []
        for run in runs:
            xy = self.centres[run.start_cell]
            yaw = self._first_heading(run)
            if isinstance(run.profile.motion, WheeledPhysics):
                frame = ground_frame(self.terrain, xy, yaw, wheeled_footprint(self.cfg))
                parts.append(wheeled_xml(run.robot_id, run.profile, self.cfg, xy, frame))
            else:
                parts.append(body_xml(run.robot_id, run.profile, xy, ground_frame(self.terrain, xy, yaw)))
        self.xml = world_xml(grid, self.terrain, parts, self.cfg)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        set_heights(self.model, self.terrain)
        self.data = mujoco.MjData(self.model)
        self.robots = [_Robot(r, self.model, self.centres, self.cfg, self.ctl) for r in runs]
        self._wheel_of_geom = self._contact_map()
        mujoco.mj_forward(self.model, self.data)
        self.settle()

    def _first_heading(self, run: RobotRun) -> float:
        """Start facing the first move."""
        c = self.centres
        for leg in run.legs:
            if leg.dst != leg.src:
                d = c[leg.dst] - c[leg.src]
                return float(math.atan2(d[1], d[0]))
        return 0.0

    def _contact_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per geom id: the first dof of its wheel or caster joint (-1: none), the joint's dof
        count and the rolling radius (rolling resistance)."""
        n = self.model.ngeom
        dof, ndof, radius = np.full(n, -1), np.zeros(n, dtype=int), np.zeros(n)
        for rb in self.robots:
            if not rb.wheeled:
                continue
            name = rb.run.robot_id
            for k in (0, 1):
                for part, adr, nd, rad in (("wheel", rb.wv[k], 1, self.cfg.wheel_radius_m),
                                           ("caster", rb.cv[k], 3, CASTER_RADIUS_M)):
                    g = self.model.geom(f"{name}_{part}{k}").id
                    dof[g], ndof[g], radius[g] = adr, nd, rad
        return dof, ndof, radius

    def settle(self, seconds: float = 0.5) -> None:
        """Let the robots come to rest on the ground before the clock starts, their controllers
        holding them (wheels braked, legged bodies in stance)."""
        dt = self.cfg.timestep_s * self.cfg.substeps
        for _ in range(int(seconds / dt)):
            for rb in self.robots:
                self._hold(rb, dt)
            self._rolling_resistance()
            mujoco.mj_step(self.model, self.data, nstep=self.cfg.substeps)
        for rb in self.robots:
            rb.integral[:] = 0.0
        self.data.time = 0.0

    # ---- forces ----
    def _rolling_resistance(self) -> None:
        """qfrc_applied on every wheel and caster: c_rr * N * r against its spin.

        N is the contact's normal force of the last step (elliptic cones: the first
        constraint row of a contact is its normal force)."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        if d.ncon == 0:
            return
        dof_of, ndof_of, rad_of = self._wheel_of_geom
        geoms = d.contact.geom[: d.ncon]
        g = np.where(dof_of[geoms[:, 0]] >= 0, geoms[:, 0], geoms[:, 1])
        hit = dof_of[g] >= 0
        if not hit.any():
            return
        normal = np.maximum(d.efc_force[d.contact.efc_address[: d.ncon][hit]], 0.0)
        torque = self.cfg.c_rr * normal * rad_of[g[hit]]
        dof, n = dof_of[g[hit]], ndof_of[g[hit]]
        for k in (1, 3):  # wheel hinges (1 dof) and caster balls (3 dofs), vectorised
            sel = n == k
            if sel.any():
                idx = dof[sel][:, None] + np.arange(k)
                w = d.qvel[idx]
                speed = np.maximum(np.sqrt((w * w).sum(axis=1)), self.cfg.rr_smoothing_radps)
                np.add.at(d.qfrc_applied, idx, -(torque[sel] / speed)[:, None] * w)

    # ---- control ----
    def _command(self, rb: _Robot, t: float) -> tuple[float, float, float]:
        """(forward speed, yaw rate, distance left) the waypoint follower asks for now."""
        xpos, R = rb.pose(self.data)
        tgt = rb.target()
        dx, dy = tgt[0] - xpos[0], tgt[1] - xpos[1]
        dist = math.hypot(dx, dy)
        heading = math.atan2(R[1, 0], R[0, 0])
        err = (math.atan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi
        c = self.ctl
        yaw_rate = max(-c.max_yaw_rate, min(c.max_yaw_rate, c.yaw_gain * err))
        v = rb.run.speed_mps
        if not rb.wheeled:  # the profile's motor model caps the quadruped's speed on the slope under it
            v = float(rb.run.profile.speed_on_grade(self._pitch(R), v))
        if abs(err) > c.turn_in_place_rad:
            v = 0.0
        else:
            v *= math.cos(err)
            if dist < c.slow_down_m and not self._keeps_going(rb, t):
                v = min(v, max(c.min_approach_mps, v * dist / c.slow_down_m))
        return v, yaw_rate, dist

    def _keeps_going(self, rb: _Robot, t: float) -> bool:
        """True when the next leg goes on in nearly the same direction at once (no need to slow)."""
        i = rb.leg + 1
        if i >= len(rb.run.legs):
            return False
        cur, nxt = rb.run.legs[rb.leg], rb.run.legs[i]
        if nxt.src == nxt.dst or nxt.depart_s > t + self.ctl.slow_down_m / max(rb.run.speed_mps, 1e-3) \
                or rb.run.profile.dwell_s > 0:
            return False
        c = self.centres
        u, w = c[cur.dst] - c[cur.src], c[nxt.dst] - c[cur.dst]
        turn = math.atan2(u[0] * w[1] - u[1] * w[0], float(u @ w))
        return abs(turn) < self.ctl.turn_in_place_rad

    @staticmethod
    def _pitch(R) -> float:
        """Grade (rad) of the body's heading: the slope under it along its track."""
        return math.atan2(R[2, 0], math.hypot(R[0, 0], R[1, 0]))

    def _drive_wheels(self, rb: _Robot, v: float, yaw_rate: float, dt: float) -> None:
        """PI wheel-speed loop; torques clipped to the torque limit, then scaled to the power limit.

        Plain floats (two wheels): small numpy arrays cost more than the arithmetic here."""
        d, e, c = self.data, self.cfg, self.ctl
        v, yaw_rate = _ramp(rb.cmd, v, yaw_rate, c.max_accel_mps2 * dt, c.max_yaw_accel_radps2 * dt)
        r, lim, half = e.wheel_radius_m, e.torque_limit_Nm, yaw_rate * e.track_m / 2
        # wheel0 is the left one (+y): a positive (counter-clockwise) yaw rate slows it
        have = (float(d.qvel[rb.wv[0]]), float(d.qvel[rb.wv[1]]))
        err = ((v - half) / r - have[0], (v + half) / r - have[1])
        integ = rb.integral
        tau, out = [0.0, 0.0], [0.0, 0.0]
        for k in (0, 1):
            integ[k] += err[k] * dt
            tau[k] = c.speed_kp * err[k] + c.speed_ki * integ[k]
            out[k] = min(lim, max(-lim, tau[k]))
        power = (max(out[0] * have[0], 0.0) + max(out[1] * have[1], 0.0)) / e.efficiency
        if rb.power_limit is not None and power > rb.power_limit:
            scale = rb.power_limit / power
            out = [u * scale if u * w > 0 else u for u, w in zip(out, have)]
        for k in (0, 1):
            if abs(out[k] - tau[k]) > 1e-9:
                integ[k] -= err[k] * dt  # anti-windup
            d.ctrl[rb.act[k]] = out[k]

    def _drive_body(self, rb: _Robot, v: float, yaw_rate: float, dt: float) -> None:
        d, c = self.data, self.ctl
        R = d.xmat[rb.body].reshape(3, 3)
        lin = d.qvel[rb.root:rb.root + 3]  # world frame
        yaw_now = float((R @ d.qvel[rb.root + 3:rb.root + 6])[2])  # free joint: angular velocity in the body frame
        err = np.array([v - float(R[:, 0] @ lin), -float(R[:, 1] @ lin)])
        rb.integral += err * dt
        fx, fy = c.body_kp * err + c.body_ki * rb.integral
        # feed-forward: the share of its weight along the ground (frictionless feet slide), held
        # by the stance as a legged robot's controller holds its speed
        weight = float(self.model.body_subtreemass[rb.body]) * -self.model.opt.gravity[2]
        fx, fy = fx + weight * R[2, 0], fy + weight * R[2, 1]
        d.ctrl[rb.act[0]], d.ctrl[rb.act[1]] = fx, fy
        d.ctrl[rb.act[2]] = c.body_yaw_kp * (yaw_rate - yaw_now)

    def _hold(self, rb: _Robot, dt: float) -> None:
        (self._drive_wheels if rb.wheeled else self._drive_body)(rb, 0.0, 0.0, dt)

    # ---- the run ----
    def run(self, max_time_s: float | None = None) -> list[RobotOutcome]:
        """Drive every robot through its legs; returns what was measured."""
        dt = self.cfg.timestep_s * self.cfg.substeps
        horizon = max_time_s if max_time_s is not None else self._horizon()
        next_log = 0.0
        prev_q = self._wheel_angles()
        while self.data.time < horizon and not all(rb.done for rb in self.robots):
            t = self.data.time
            for rb in self.robots:
                self._control(rb, t, dt)
            self._rolling_resistance()
            mujoco.mj_step(self.model, self.data, nstep=self.cfg.substeps)
            q = self._wheel_angles()
            for i, rb in enumerate(self.robots):
                self._account(rb, dt, q[i] - prev_q[i])
            prev_q = q
            if self.data.time >= next_log:
                self._log()
                next_log += LOG_EVERY_S
        for rb in self.robots:
            self._finish(rb, "not driven (engine horizon reached)")
        self._log()
        return [RobotOutcome(rb.run.robot_id, rb.results, rb.trace, rb.motion_J, rb.battery_J) for rb in self.robots]

    def _horizon(self) -> float:
        end = 0.0
        for rb in self.robots:
            for leg in rb.run.legs:
                end = max(end, leg.depart_s + leg.duration_s)
        return self.ctl.leg_timeout_factor * end + 10 * self.ctl.leg_timeout_extra_s

    def _wheel_angles(self) -> list[np.ndarray]:
        q = self.data.qpos
        return [np.array([q[a] for a in rb.wq]) if rb.wheeled else np.zeros(2) for rb in self.robots]

    def _control(self, rb: _Robot, t: float, dt: float) -> None:
        if rb.done:
            self._hold(rb, dt)
            return
        leg = rb.run.legs[rb.leg]
        if rb.leg_start is None:
            if t + 1e-9 < leg.depart_s:
                self._hold(rb, dt)
                return
            self._begin(rb, t)
        if leg.src == leg.dst:
            self._hold(rb, dt)
            if t >= rb.leg_start + leg.duration_s - 1e-9:
                self._end_leg(rb, t, "done")
            return
        if rb.arrived_at is not None:  # dwelling at the centre, sensors on
            self._hold(rb, dt)
            if t >= rb.arrived_at + rb.run.profile.dwell_s - 1e-9:
                self._end_leg(rb, t, "done")
            return
        v, w, dist = self._command(rb, t)
        if dist < self.ctl.arrive_m:
            rb.arrived_at = t
            self._hold(rb, dt)
            if rb.run.profile.dwell_s <= 0:
                self._end_leg(rb, t, "done")
            return
        if self._stalled(rb, t, dist):
            self._end_leg(rb, t, f"stalled: less than {self.ctl.stall_m:g} m gained in {self.ctl.stall_s:g} s "
                                 f"({dist:.1f} m to go; wheels slipping or motors at their limit)")
            self._finish(rb, "not driven (a leg before stalled)")
            return
        if t - rb.leg_start > self.ctl.leg_timeout_factor * max(leg.duration_s, 1.0) + self.ctl.leg_timeout_extra_s:
            self._end_leg(rb, t, "timeout")
            self._finish(rb, "not driven (a leg before timed out)")
            return
        (self._drive_wheels if rb.wheeled else self._drive_body)(rb, v, w, dt)

    def _stalled(self, rb: _Robot, t: float, dist: float) -> bool:
        """True when the robot has not come ``stall_m`` nearer its target in ``stall_s``."""
        if rb.stall_ref is None or t - rb.stall_ref[0] >= self.ctl.stall_s:
            stuck = rb.stall_ref is not None and rb.stall_ref[1] - dist < self.ctl.stall_m
            rb.stall_ref = (t, dist)
            return stuck
        return False

    def _begin(self, rb: _Robot, t: float) -> None:
        rb.stall_ref = None
        rb.leg_start = t
        rb.arrived_at = None
        rb.cur = LegResult(rb.leg, t, t, 0.0)
        rb.integral[:] = 0.0 if rb.run.legs[rb.leg].src == rb.run.legs[rb.leg].dst else rb.integral

    def _end_leg(self, rb: _Robot, t: float, status: str) -> None:
        leg = rb.run.legs[rb.leg]
        rb.cur.end_s, rb.cur.status = t, status
        rb.results.append(rb.cur)
        if status == "done" and leg.explored_cells:
            rb.trace.explored.extend((t, c) for c in leg.explored_cells)
            rb.battery_J -= leg.explore_J
        rb.leg += 1
        rb.leg_start, rb.cur, rb.arrived_at = None, None, None
        if rb.leg >= len(rb.run.legs):
            rb.done = True

    def _finish(self, rb: _Robot, status: str, rest: str | None = None) -> None:
        """Mark the leg being driven ``status`` and every leg after it ``rest`` (default the same):
        the robot stops where it is."""
        if rb.cur is not None:
            rb.cur.end_s, rb.cur.status = self.data.time, status
            rb.results.append(rb.cur)
            rb.cur = None
            rb.leg += 1
        for i in range(rb.leg, len(rb.run.legs)):
            rb.results.append(LegResult(i, self.data.time, self.data.time, 0.0, rest or status))
        rb.leg = len(rb.run.legs)
        rb.done = True

    def _account(self, rb: _Robot, dt: float, dq: np.ndarray) -> None:
        """Energy of the last control step into the robot's totals and battery; tilt and speed checks."""
        p = rb.run.profile
        moving = rb.cur is not None and rb.run.legs[rb.cur.index].src != rb.run.legs[rb.cur.index].dst
        if rb.wheeled:
            work = np.array([self.data.ctrl[a] for a in rb.act]) * dq
            joules = (work if self.cfg.regen else np.maximum(work, 0.0)).sum() / self.cfg.efficiency
        elif moving:
            R = self.data.xmat[rb.body].reshape(3, 3)
            joules = float(p.motion_power_W(self._pitch(R), rb.speed(self.data))) * dt
        else:
            joules = 0.0
        rb.motion_J += joules
        rb.battery_J -= joules + (p.power_W.reception + p.power_W.idle) * dt
        if rb.cur is None:
            return
        rb.cur.motion_J += joules
        tilt = rb.tilt_deg(self.data)
        rb.cur.max_tilt_deg = max(rb.cur.max_tilt_deg, tilt)
        rb.cur.max_speed_mps = max(rb.cur.max_speed_mps, rb.speed(self.data))
        if tilt > p.attitude_limit_deg:
            rb.tilt_since = self.data.time if rb.tilt_since is None else rb.tilt_since
            if self.data.time - rb.tilt_since >= self.cfg.tilt_check_s:
                self._finish(rb, f"stopped: tilt {tilt:.1f} deg > limit {p.attitude_limit_deg:g} deg",
                             "not driven (a leg before stopped)")
        else:
            rb.tilt_since = None

    def _log(self) -> None:
        t = self.data.time
        for rb in self.robots:
            x, _ = rb.pose(self.data)
            tr = rb.trace
            tr.t.append(t)
            tr.x.append(float(x[0]))
            tr.y.append(float(x[1]))
            tr.z.append(float(x[2]))
            tr.speed.append(rb.speed(self.data))
            tr.motion_J.append(rb.motion_J)
            tr.battery_J.append(rb.battery_J)
