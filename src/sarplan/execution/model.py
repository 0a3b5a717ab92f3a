"""The kinematic and power models the executor flies a plan with (SI units).

Every tuning figure of execution is named here, with where it comes from. Motion:
the speed on the ground under the robot is the commanded speed, less uphill where the
profile's motor power cannot carry it (``RobotProfile.speed_on_grade``, the planner's own
rule), more downhill up to ``DOWNHILL_SPEED_LIMIT`` times the commanded speed (the paper's
wheeled robot passes its 0.4 m/s when descending), but faster than planned only where that costs
no more per metre (``RobotModel.thrifty``); it changes at most ``ACCEL_MPS2``.
Power: reception always, idle always (a legged robot lying down pays ``idle_down``
instead, and ``flexing_*`` while changing pose), motion power of the profile's model at the
actual speed and grade, sensing and transmission only while a cell not yet explored is
sensed (transmission grows with the distance to the base station as the planner's
``costs.transmit_factor``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sarplan.profiles import RobotProfile, WheeledPhysics

ACCEL_MPS2 = 0.5  # assumption: acceleration and braking limit of both robot types (m/s^2)
DOWNHILL_SPEED_LIMIT = 1.25  # stated safety limit: at most this times the commanded speed downhill
DOWNHILL_GAIN = 2.0  # downhill speed-up per unit of sin(grade) below the limit (assumption)
GRADE_LOOKAHEAD_M = 0.5  # grade under the robot: elevation difference over this distance ahead
CATCH_UP_LIMIT = 1.25  # a robot behind its schedule may run this times its commanded speed (stated limit)
MIN_CREEP_MPS = 0.02  # a robot braking to a stop still creeps this fast (it always arrives)
SMALL_OBSTACLE_M = 0.3  # obstacles below this size are crossed (slower), larger ones block the cell
SMALL_OBSTACLE_SLOWDOWN = 0.5  # speed factor while crossing a cell with a small obstacle
DEFAULT_VARIATION = {"speed_percent": 5.0, "power_percent": 5.0, "friction_percent": 10.0}  # +/- uniform


@dataclass(frozen=True)
class Pose:
    """A legged robot's idle poses (W, s): standing, lying and the transitions between them."""

    idle_up_W: float
    idle_down_W: float
    flex_down_W: float
    flex_up_W: float
    transition_s: float

    @property
    def break_even_s(self) -> float:
        """Shortest idle time for which lying down (down, lie, up) spends less than standing.

        Standing for ``w`` costs ``idle_up w``; lying costs ``flex_down t + idle_down (w - 2t) +
        flex_up t``: equal at ``w = (flex_down + flex_up - 2 idle_down) t / (idle_up - idle_down)``.
        """
        t = self.transition_s
        return (self.flex_down_W + self.flex_up_W - 2.0 * self.idle_down_W) * t / (self.idle_up_W - self.idle_down_W)


def pose_of(profile: RobotProfile) -> Pose | None:
    """The profile's idle poses, or None when it does not give every figure (it never lies down)."""
    c = profile.components_W
    names = ("idle_up", "idle_down", "flexing_down", "flexing_up")
    if profile.pose_transition_s is None or any(n not in c for n in names) or c["idle_up"] <= c["idle_down"]:
        return None
    return Pose(c["idle_up"], c["idle_down"], c["flexing_down"], c["flexing_up"], float(profile.pose_transition_s))


THRIFT_TOLERANCE_J_PER_M = 1e-9  # rounding: a speed costing this much more per metre still counts as no more
MEMO_ENTRIES = 4096  # (grade, speed) results a robot model keeps (cruising repeats the same arguments)


@dataclass(frozen=True)
class RobotModel:
    """One robot as flown: its (possibly varied) profile, commanded speed and power factor.

    ``speed_limit``, ``motion_W`` and ``thrifty``'s planned speed remember their results for the
    exact arguments (a robot cruising on even ground asks the same question every tick): the same
    numbers, faster."""

    profile: RobotProfile
    speed_mps: float  # commanded cruise speed
    power_factor: float = 1.0  # every component's power times this (seeded variation, drain)
    lie_down: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "_pose", pose_of(self.profile) if self.lie_down else None)
        object.__setattr__(self, "_memo", {})

    @property
    def pose(self) -> Pose | None:
        return self._pose

    def _remember(self, key, compute):
        memo = self._memo
        if key not in memo:
            if len(memo) >= MEMO_ENTRIES:
                memo.clear()
            memo[key] = compute()
        return memo[key]

    def speed_limit(self, grade_rad: float, v_cmd: float, cross_rad: float = 0.0) -> float:
        """Highest speed on ``grade_rad`` across a side slope of ``cross_rad``: motor-limited
        uphill, faster downhill up to the safety limit."""
        return self._remember(("v", grade_rad, v_cmd, cross_rad), lambda: self._speed_limit(grade_rad, v_cmd, cross_rad))

    def _speed_limit(self, grade_rad: float, v_cmd: float, cross_rad: float) -> float:
        if grade_rad >= 0:
            return self._planned(grade_rad, v_cmd, cross_rad)
        return min(v_cmd * (1.0 + DOWNHILL_GAIN * np.sin(-grade_rad)), DOWNHILL_SPEED_LIMIT * v_cmd)

    def thrifty(self, grade_rad: float, v: float, v_cmd: float, cross_rad: float = 0.0) -> float:
        """``v``, or the planned speed on this grade (``speed_on_grade`` of ``v_cmd``, what the
        planner's energy assumes) where running at ``v`` would cost more per metre than it, counting
        the power the robot pays every second anyway (reception and idle): a robot goes faster than
        planned (catching up, downhill) only where that spends no more per metre than planned, so
        that it reaches its next wait or swap on time with no more spent than the plan. Wheeled
        motion costs the same per metre at any speed (always ``v``); so does the GO1 between 0.7 and
        1.25 m/s once its 96 W of reception and idle are counted."""
        planned = self._remember(("S", grade_rad, v_cmd, cross_rad), lambda: self._planned(grade_rad, v_cmd, cross_rad))
        if v <= planned:
            return v
        p = self.profile.power_W
        base_W = (p.reception + p.idle) * self.power_factor
        per_metre = lambda s: (self.motion_W(grade_rad, s, cross_rad) + base_W) / s  # noqa: E731
        return v if per_metre(v) <= per_metre(planned) + THRIFT_TOLERANCE_J_PER_M else planned

    def _planned(self, grade_rad: float, v_cmd: float, cross_rad: float) -> float:
        """The planner's speed on this grade (``RobotProfile.speed_on_grade`` of ``v_cmd``)."""
        return float(self.profile.speed_on_grade(np.array([grade_rad]), v_cmd, np.array([cross_rad]))[0])

    def motion_W(self, grade_rad: float, v: float, cross_rad: float = 0.0) -> float:
        """Motion power at speed ``v`` on ``grade_rad`` across a side slope of ``cross_rad`` (no
        regeneration unless the profile has it)."""
        return self._remember(("P", grade_rad, v, cross_rad), lambda: self._motion_W(grade_rad, v, cross_rad))

    def _motion_W(self, grade_rad: float, v: float, cross_rad: float) -> float:
        if v <= 0:
            return 0.0
        p = float(self.profile.motion_power_W(np.array([grade_rad]), np.array([v]), np.array([cross_rad]))[0])
        if p < 0:
            m = self.profile.motion
            p = m.regen_efficiency * p if isinstance(m, WheeledPhysics) else 0.0
        return p * self.power_factor


def varied_profile(profile: RobotProfile, friction_factor: float) -> RobotProfile:
    """The profile with its ground friction scaled: rolling resistance (wheeled) or the slope
    table's powers (legged: the closest figure the profile has)."""
    m = profile.motion
    if friction_factor == 1.0:
        return profile
    if isinstance(m, WheeledPhysics):
        return profile.model_copy(update={"motion": m.model_copy(update={"mu": m.mu * friction_factor})})
    table = [(s, p * friction_factor) for s, p in m.slope_table_deg_W]
    return profile.model_copy(update={"motion": m.model_copy(update={"slope_table_deg_W": table})})
