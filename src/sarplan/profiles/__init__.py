"""Robot profiles as data: component powers, battery, mass, speeds and motion-energy model.

Two profiles ship with sarplan (``wheeled`` and ``quadruped``, every figure from the
source paper); users add their own YAML files with the same fields.
"""


from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, Field, StrictStr, ValidationInfo, field_validator, model_validator

from sarplan import limits as L
from sarplan.errors import InputError, format_validation_error
from sarplan.fields import STRICT_CONFIG, Name, Real
from sarplan.io import load_yaml

G = 9.80665  # standard gravity, m/s^2

Power = Real(ge=0, le=L.MAX_POWER_W)
Mass = Real(ge=0, le=L.MAX_MASS_KG)
Speed = Real(ge=L.MIN_SPEED_MPS, le=L.MAX_SPEED_MPS)
SlopeRow = tuple[Real(gt=-90, lt=90), Power]  # (slope deg, power W)
SpeedRow = tuple[Speed, Real(ge=L.MIN_POWER_W, le=L.MAX_POWER_W)]  # (speed m/s, power W): a ratio's denominator


class _Strict(BaseModel):
    model_config = STRICT_CONFIG | {"frozen": True}


class PowerW(_Strict):
    """Electrical powers (W) of the robot's activities."""

    reception: Power = Field(description="cellular reception, always paid")
    transmission: Power = Field(description="transmission while exploring a cell")
    sensing: Power = Field(description="sensors and processing while exploring")
    idle: Power = Field(description="idle power, paid every epoch")


class WheeledPhysics(_Strict):
    """E = (mu m g cos(theta) + m g sin(theta)) * distance / efficiency (paper's wheeled model,
    with the drive's efficiency: the battery pays the wheel work over it)."""

    model: Literal["wheeled_physics"]
    mu: Real(ge=0, le=L.MAX_MU) = Field(description="rolling resistance coefficient")
    regen_efficiency: Real(ge=0, le=1) = 0.0
    # share of the battery's power that reaches the wheels (motors, gears, drivers); 1: the
    # paper's equation as it stands (its mu 0.1 is already the battery's 7.4 J/m on flat)
    efficiency: Real(ge=L.MIN_EFFICIENCY, le=1) = Field(default=1.0, description="motor efficiency")
    # side slopes (roll phi of the ground under the track): None, the paper's equation, which
    # sees only the grade along the track; a number k, the side slope is modelled: rolling
    # resistance on the normal load m g cos(theta) cos(phi), and lateral-slip drag k m g sin^2(phi)
    # (the tyres carry the side force m g sin(phi) at a slip angle proportional to it)
    side_slip: Real(ge=0, le=L.MAX_MU) | None = Field(default=None, description="side-slope drag coefficient")


class SlopeRegression(_Strict):
    """Power is a linear regression of a measured (slope, power) table at one speed."""

    model: Literal["slope_regression"]
    slope_table_deg_W: list[SlopeRow] = Field(min_length=2, max_length=L.MAX_TABLE_ROWS)
    table_speed_mps: Speed
    speed_table_mps_W: list[SpeedRow] | None = Field(default=None, max_length=L.MAX_TABLE_ROWS)

    @field_validator("slope_table_deg_W")
    @classmethod
    def _distinct_slopes(cls, table: list) -> list:
        return _distinct_first_column(table, "slope")

    @field_validator("speed_table_mps_W")
    @classmethod
    def _distinct_speeds(cls, table: list | None) -> list | None:
        if table is not None and len(table) < 2:
            raise ValueError("a speed table needs at least two rows")
        return table if table is None else _distinct_first_column(table, "speed")


def _distinct_first_column(table: list[tuple[float, float]], what: str) -> list[tuple[float, float]]:
    """``table``; ValueError when two abscissae are closer than ``L.MIN_TABLE_SPACING`` (the same
    one given twice, or so close that the line through them is meaningless)."""
    rows = sorted(range(len(table)), key=lambda i: table[i][0])
    for i, j in zip(rows, rows[1:]):
        if table[j][0] - table[i][0] < L.MIN_TABLE_SPACING:
            same = "the same" if table[j][0] == table[i][0] else f"nearly the same (closer than {L.MIN_TABLE_SPACING:g})"
            raise ValueError(f"rows {min(i, j)} and {max(i, j)} give {same} {what} ({table[i][0]:g}, {table[j][0]:g}); "
                             f"give each {what} once")
    return table


class RobotProfile(_Strict):
    """A robot type: what it weighs, carries, spends and how fast it may go."""

    name: Name
    kind: Literal["wheeled", "quadruped", "other"] = "other"
    description: StrictStr = Field(default="", max_length=10_000)
    battery_J: Real(gt=0, le=L.MAX_ENERGY_J)
    mass_kg: Real(gt=0, le=L.MAX_MASS_KG)
    payload_kg: Mass = 0.0
    max_speed_mps: Speed
    power_W: PowerW
    motion: WheeledPhysics | SlopeRegression = Field(discriminator="model")
    max_climb_deg: Real(gt=0, le=60) = 20.0
    # steepest ground it can stand on in any heading (side slope / stand-on limit); None: max_climb_deg
    max_tilt_deg: Real(gt=0, le=60) | None = None
    # steepest the robot's body may tilt (from level, any direction) while it drives or turns:
    # its tipping/attitude limit, which the physics engine enforces; None: the tilt limit
    max_attitude_deg: Real(gt=0, le=90) | None = None
    # mechanical/electrical power available for motion: caps the speed uphill (None: no cap)
    motor_power_W: Real(ge=L.MIN_POWER_W, le=L.MAX_POWER_W) | None = None
    # continuous timing: a scan stop at every cell centre reached (s), sensors on (docs/timing.md)
    dwell_s: Real(ge=0, le=L.MAX_DWELL_S) = 0.0
    # time (s) a move from rest to rest takes beyond its travel at speed (speeding up, slowing
    # down to the cell centre): added to every move's duration; the continuous-timing bound
    # does not assume it (a move that goes straight on without stopping does not pay it); 0: none
    move_overhead_s: Real(ge=0, le=L.MAX_DWELL_S) = 0.0
    components_W: dict[StrictStr, Power] = Field(default_factory=dict, max_length=L.MAX_TABLE_ROWS)
    # time (s) to lie down or to stand up (legged robots; execution: break-even of lying down when idle)
    pose_transition_s: Real(ge=0, le=60) | None = None

    @model_validator(mode="after")
    def _speed_table_can_be_inverted(self) -> "RobotProfile":
        m = self.motion
        if self.motor_power_W is not None and isinstance(m, SlopeRegression) and m.speed_table_mps_W:
            rows = sorted(m.speed_table_mps_W)
            for (v0, p0), (v1, p1) in zip(rows, rows[1:]):
                if p1 <= p0:
                    raise ValueError(
                        f"motion.speed_table_mps_W: the power at {v1:g} m/s ({p1:g} W) is not above the power at "
                        f"{v0:g} m/s ({p0:g} W); with motor_power_W the power must grow with the speed"
                    )
        return self

    @field_validator("max_attitude_deg")
    @classmethod
    def _attitude_above_ground(cls, v, info: ValidationInfo):
        tilt, climb = info.data.get("max_tilt_deg"), info.data.get("max_climb_deg")
        name, limit = ("max_tilt_deg", tilt) if tilt is not None else ("max_climb_deg", climb)
        if v is not None and limit is not None and v < limit:
            raise ValueError(f"{v:g} deg is below {name} ({limit:g} deg): on ground the robot may drive on, "
                             f"its body tilts at least as much as the ground")
        return v

    @property
    def tilt_limit_deg(self) -> float:
        """Steepest ground (deg, full gradient) the robot can stand on: ``max_tilt_deg`` or the climb limit."""
        return self.max_climb_deg if self.max_tilt_deg is None else self.max_tilt_deg

    @property
    def attitude_limit_deg(self) -> float:
        """Steepest body tilt (deg) allowed while driving: ``max_attitude_deg`` or the tilt limit."""
        return self.tilt_limit_deg if self.max_attitude_deg is None else self.max_attitude_deg

    @property
    def total_mass_kg(self) -> float:
        """Robot plus payload mass (kg)."""
        return self.mass_kg + self.payload_kg

    def slope_fit(self) -> tuple[float, float]:
        """(intercept W, slope W/deg) of the least-squares line through the slope table."""
        if not isinstance(self.motion, SlopeRegression):
            raise TypeError(f"profile {self.name!r} has no slope table")
        return _line_fit(tuple(map(tuple, self.motion.slope_table_deg_W)))

    def motion_energy_J(self, length_m, grade_rad, speed_mps, cross_rad=0.0) -> np.ndarray:
        """Motion energy (J) to travel ``length_m`` on a constant ``grade_rad`` at ``speed_mps``,
        across a side slope of ``cross_rad`` (the ground's roll under the track).

        Wheeled: (mu m g cos + m g sin) * length / efficiency (with ``side_slip`` k set:
        mu m g cos cos(cross) + m g sin + k m g sin^2(cross)), recovered downhill only with
        ``regen_efficiency`` (a share of the mechanical work gravity gives back). Slope
        regression: P(theta) * f(v) * length / v.
        Vectorised over all arguments.
        """
        length = np.asarray(length_m, dtype=float)
        v = np.asarray(speed_mps, dtype=float)
        work = self.motion_power_W(grade_rad, v, cross_rad) * length / v
        if isinstance(self.motion, WheeledPhysics):
            return np.where(work >= 0, work, self.motion.regen_efficiency * work)
        return work

    def motion_power_W(self, grade_rad, speed_mps, cross_rad=0.0) -> np.ndarray:
        """Motion power (W) at ``speed_mps`` on ``grade_rad`` across a side slope of ``cross_rad`` (vectorised).

        Wheeled: the battery's power, wheel power / ``efficiency``, where the wheels must push;
        negative where gravity outweighs rolling resistance: the mechanical power gravity gives
        back (``regen_efficiency`` says what share of it reaches the battery). With ``side_slip``
        set, the side slope ``cross_rad`` enters (``motion_energy_J``); otherwise, and for a
        slope-regression profile, it is ignored."""
        theta = np.asarray(grade_rad, dtype=float)
        v = np.asarray(speed_mps, dtype=float)
        m = self.motion
        if isinstance(m, WheeledPhysics):
            if m.side_slip is not None:
                phi = np.asarray(cross_rad, dtype=float)
                force = m.mu * np.cos(theta) * np.cos(phi) + np.sin(theta) + m.side_slip * np.sin(phi) ** 2
            else:
                force = m.mu * np.cos(theta) + np.sin(theta)
            wheel = self.total_mass_kg * G * force * v
            return np.where(wheel > 0, wheel / m.efficiency, wheel)
        return self._slope_power(theta) * self._speed_factor(v)

    def _slope_power(self, theta: np.ndarray) -> np.ndarray:
        """Regression power at the table speed. Downhill beyond the steepest measured slope it
        stays at that slope's value (extrapolating a line down to zero power is not physical);
        uphill the line is extrapolated, which grows the cost."""
        intercept, per_deg = self.slope_fit()
        lowest = min(s for s, _ in self.motion.slope_table_deg_W)
        deg = np.maximum(np.degrees(theta), lowest)
        return np.maximum(intercept + per_deg * deg, 0.0)

    def speed_on_grade(self, grade_rad, speed_mps: float, cross_rad=0.0) -> np.ndarray:
        """Speed (m/s) the motors allow on ``grade_rad`` (across ``cross_rad``): the nominal speed, or less uphill.

        With ``motor_power_W`` set, the speed is the largest v <= ``speed_mps`` whose motion
        power fits in it (the paper's Gazebo runs show this slow-down on slopes), and at
        least ``limits.MIN_SPEED_MPS`` (so that every travel time is finite).
        """
        theta = np.asarray(grade_rad, dtype=float)
        v = np.full(np.broadcast_shapes(theta.shape, np.shape(cross_rad)), float(speed_mps))
        if self.motor_power_W is None:
            return v
        need = self.motion_power_W(theta, v, cross_rad)
        over = need > self.motor_power_W
        if not over.any():
            return v
        m = self.motion
        if isinstance(m, WheeledPhysics):  # power = force * v
            force = need / v
            return np.where(over, np.maximum(self.motor_power_W / np.maximum(force, 1e-12), L.MIN_SPEED_MPS), v)
        # power = P(theta) * f(v) with f increasing: invert f on the speed table
        p_theta = np.maximum(self._slope_power(theta), 1e-12)
        factor = self.motor_power_W / p_theta
        table = np.asarray(sorted(m.speed_table_mps_W or [(m.table_speed_mps, 1.0)]), dtype=float)
        ref = np.interp(m.table_speed_mps, table[:, 0], table[:, 1])
        speeds = np.concatenate([[0.0], table[:, 0]])
        factors = np.concatenate([[0.0], table[:, 1] / ref])
        capped = np.interp(factor, factors, speeds)
        return np.where(over, np.clip(capped, L.MIN_SPEED_MPS, v), v)  # never 0: travel times stay finite

    def _speed_factor(self, speed_mps) -> np.ndarray | float:
        """Walking power at ``speed_mps`` relative to the slope table's speed (1 if no table).

        Below the table's slowest speed the power falls linearly to 0 at rest, the same line
        ``speed_on_grade`` inverts (holding the slowest row's power down to rest would make a
        robot speeding up from rest pay that power at a creep: far more per metre than at speed)."""
        m = self.motion
        assert isinstance(m, SlopeRegression)
        if m.speed_table_mps_W is None:
            return np.ones_like(np.asarray(speed_mps, dtype=float))
        table = np.asarray(sorted(m.speed_table_mps_W), dtype=float)
        if table[0, 0] > 0:
            table = np.vstack([[0.0, 0.0], table])
        at = np.interp(speed_mps, table[:, 0], table[:, 1])
        ref = np.interp(m.table_speed_mps, table[:, 0], table[:, 1])
        return at / ref


@lru_cache(maxsize=256)
def _line_fit(table: tuple[tuple[float, float], ...]) -> tuple[float, float]:
    """(intercept, slope) of the least-squares line through ``table`` (cached: the physics
    engine asks for it at every control step)."""
    xy = np.asarray(table, dtype=float)
    x, y = xy[:, 0], xy[:, 1]  # distinct abscissae (validated): the line is well defined
    dx = x - x.mean()
    slope = float((dx * (y - y.mean())).sum() / (dx * dx).sum())
    return float(y.mean() - slope * x.mean()), slope


BUNDLED = ("wheeled", "quadruped", "wheeled-calibrated")  # names a mission may give as fleet.N.profile
_MOTION_MODELS = frozenset({"wheeled_physics", "slope_regression"})  # tags of the motion union


def bundled_profile_path(name: str) -> Path:
    """Path of a bundled profile's YAML file."""
    return Path(str(resources.files("sarplan.profiles") / "data" / f"{name}.yaml"))


def load_profile(name_or_path: str | Path, base_dir: Path | None = None, referrer: str = "") -> RobotProfile:
    """Load a bundled profile by name, or a user profile from a YAML file.

    ``referrer`` (e.g. "mission.yaml: field 'fleet.0.profile'") is where the name was given;
    it starts the message when the profile cannot be found and ends it when the file is bad.
    """
    if str(name_or_path) in BUNDLED:
        path = bundled_profile_path(str(name_or_path))
    else:
        path = Path(name_or_path)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not _is_file(path):
            where = f"{referrer}: " if referrer else ""
            raise InputError(
                f"{where}robot profile {str(name_or_path)!r}: not a bundled profile "
                f"({', '.join(BUNDLED)}) and no such file: {path}"
            )
    try:
        return parse_profile(load_yaml(path, "robot profile"), source=str(path))
    except InputError as exc:
        if not referrer:
            raise
        raise InputError(f"{exc}\n{referrer}: the robot profile {path} is not valid (see above)") from None


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:  # e.g. a name too long for the file system
        return False


def parse_profile(data: dict, source: str = "profile", prefix: str = "") -> RobotProfile:
    """Validate a profile mapping; errors name the source and the field (after ``prefix``)."""
    from pydantic import ValidationError

    try:
        return RobotProfile.model_validate(data)
    except ValidationError as exc:
        raise InputError(format_validation_error(source, exc, prefix, _MOTION_MODELS)) from None
