"""Every tuning number of the physics stage, in one place (SI units).

The engine's robot is not the planner's equation: it has wheels, contacts, motors with
torque and power limits and a drive efficiency. ``EngineConfig`` holds those physical
constants; ``ControllerConfig`` the waypoint follower's gains. Defaults are the engine's
reference rover (docs/physics.md, "The engine's robot"): a Leo Rover class, two driven
wheels and two ball casters, with the paper's mass.
"""

from __future__ import annotations

from dataclasses import dataclass

# The paper's flat-ground figure: mu 0.1, m 7.51 kg -> 7.4 J per metre (electrical, measured)
PAPER_MU = 0.1


@dataclass(frozen=True)
class EngineConfig:
    """Physical constants of the engine's world and wheeled robot."""

    timestep_s: float = 0.01  # MuJoCo integration step (0.005 gives the same J/m within 0.05 %; 0.02 is unstable)
    substeps: int = 2  # integration steps per control step (control at 50 Hz)
    wheel_radius_m: float = 0.065  # Leo Rover: 130 mm wheels
    track_m: float = 0.36  # distance between the two driven wheels
    wheelbase_m: float = 0.30  # distance between the two ball casters (front/back)
    wheel_mass_kg: float = 0.35  # each driven wheel (included in the profile's mass)
    caster_mass_kg: float = 0.1  # each caster ball (included in the profile's mass)
    chassis_half_m: tuple[float, float, float] = (0.2, 0.15, 0.05)
    friction: float = 1.0  # tyre-ground sliding friction (tan 45 deg: grips up to 45 deg)
    # drive efficiency: electrical power = wheel shaft power / efficiency (an assumption:
    # brushed DC motors with gearboxes of this size are 70-85 % efficient)
    efficiency: float = 0.8
    # rolling resistance coefficient of the tyres: a torque c_rr * N * r at every wheel
    # and caster, N its measured contact normal force. None: PAPER_MU * efficiency, so that
    # flat ground costs the paper's 7.4 J/m of electrical energy (docs/physics.md).
    rolling_resistance: float | None = None
    torque_limit_Nm: float = 2.0  # each driven wheel, either direction
    # electrical power available to the two drive motors together; None: the profile's
    # motor_power_W (the planner caps its motion power, which is electrical, at it)
    power_limit_W: float | None = None
    regen: bool = False  # a braking motor returns nothing to the battery (profile regen 0)
    roughness_m: float = 0.0  # std of seeded random bumps added to the terrain (0: none)
    roughness_len_m: float = 1.0  # correlation length of the bumps
    obstacle_height_m: float = 3.0  # buildings / blocked cells become boxes this tall
    tilt_check_s: float = 0.5  # tilt beyond the limit for this long stops the robot
    rr_smoothing_radps: float = 0.2  # rolling-resistance torque ramps in over this wheel speed

    @property
    def c_rr(self) -> float:
        """The tyres' rolling resistance coefficient."""
        return PAPER_MU * self.efficiency if self.rolling_resistance is None else self.rolling_resistance


@dataclass(frozen=True)
class ControllerConfig:
    """Waypoint follower: heading first, then speed along the leg."""

    arrive_m: float = 0.15  # a cell centre is reached within this distance
    turn_in_place_rad: float = 0.5  # heading error beyond which the robot turns on the spot
    yaw_gain: float = 2.0  # yaw rate command per rad of heading error (1/s)
    max_yaw_rate: float = 1.0  # rad/s
    speed_kp: float = 0.5  # wheel torque per rad/s of wheel speed error (N m s)
    speed_ki: float = 2.5  # integral gain (N m per rad of accumulated wheel angle error)
    slow_down_m: float = 0.3  # approach: speed ramps down over this distance to the centre
    # wheeled: the commanded forward speed and yaw rate change at most this fast (a step from
    # rest saturates the wheel torque, and on a side slope the unloaded uphill wheel spins)
    max_accel_mps2: float = 0.5
    max_yaw_accel_radps2: float = 2.0
    min_approach_mps: float = 0.08
    leg_timeout_factor: float = 6.0  # a leg taking this times its predicted time (+30 s) fails
    leg_timeout_extra_s: float = 30.0
    # a robot that comes less than stall_m nearer its target in stall_s has stalled (slipping
    # wheels, motors at their limit): the leg is reported, the robot stops
    stall_s: float = 8.0
    stall_m: float = 0.1
    # the quadruped body (no gait simulated): forward / lateral force PI and yaw torque gains
    body_kp: float = 60.0  # N per m/s
    body_ki: float = 120.0  # N per m
    body_yaw_kp: float = 8.0  # N m per rad/s
