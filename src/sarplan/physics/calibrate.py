"""Fit the planner's wheeled-motion constants to the engine's reference runs.

Reference runs: one robot driving a straight leg up uniform inclines (``REFERENCE_DEG``)
on synthetic height fields. On the steady middle stretch of each the engine measures the
electrical motion energy per metre ``e(theta)`` and the speed ``v(theta)``. Fitted:

- ``e(theta) = m g (a cos theta + b sin theta)`` by least squares of the relative error: ``a`` is the rolling
  resistance the battery sees (tyres and contact losses, over the efficiency) and ``b`` is
  ``1 / efficiency`` (climbing is paid through the motors);
- the motor power limit: the mean electrical power of the runs where the motors could not
  hold the nominal speed.

The profile's wheeled equation ``E = (mu m g cos + m g sin) d / efficiency`` takes the fit
exactly: the robot's real masses, ``efficiency = 1 / b`` and ``mu = a / b``. Its motion
energy and its uphill speed cap (``motor_power_W`` is electrical) are then the engine's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sarplan.physics.config import ControllerConfig, EngineConfig
from sarplan.physics.engine import DriveLeg, Engine, RobotRun
from sarplan import limits as L
from sarplan.profiles import G, RobotProfile, WheeledPhysics
from sarplan.types import Grid

REFERENCE_DEG = (0.0, 5.0, 10.0, 15.0, 20.0)
CELL_M = 2.0
LEG_CELLS = 10  # the reference leg: 20 m
STEADY_SKIP_M = 4.0  # left out at either end of the leg (start-up, approach)
SLOW_SHARE = 0.97  # a run slower than this share of the nominal speed is power limited
CLIMB_LEG_CELLS = 4  # the climbing test: an 8 m leg from rest
CLIMB_TIMEOUT_FACTOR = 3.0  # a climb taking 3x its nominal time (+30 s) fails
CLIMB_SEARCH_DEG = (15.0, 45.0)  # bisection bounds of the steepest climb
CLIMB_TOL_DEG = 0.5


@dataclass(frozen=True)
class ReferenceRun:
    """One steady stretch on an incline."""

    slope_deg: float
    speed_mps: float
    energy_per_m: float  # electrical motion energy (J/m)
    power_W: float  # electrical motion power


@dataclass(frozen=True)
class Fit:
    mu: float  # a / b: the profile's rolling resistance
    efficiency: float  # 1 / b: the profile's motion.efficiency
    rolling_J_per_m: float  # a m g: flat ground (J/m)
    motor_power_W: float | None
    runs: tuple[ReferenceRun, ...]
    max_error: float  # largest relative error of the fitted equation on the runs
    climb_limit_deg: float | None = None  # steepest incline climbed (None: not measured or beyond the search)


def incline_grid(slope_deg: float, cells: int = LEG_CELLS + 2, rows: int = 3, cell_m: float = CELL_M) -> Grid:
    """A uniform incline rising along +x (east): elevation x tan(slope)."""
    x = (np.arange(cells) + 0.5) * cell_m
    z = np.tile(x * np.tan(np.radians(slope_deg)), (rows, 1))
    return Grid(rows, cells, cell_m, z, np.zeros((rows, cells), bool))


def reference_run(profile: RobotProfile, speed_mps: float, slope_deg: float, engine: EngineConfig | None = None,
                  controller: ControllerConfig | None = None, seed: int = 0) -> ReferenceRun:
    """Drive one straight leg up ``slope_deg`` and measure its steady stretch."""
    grid = incline_grid(slope_deg)
    row = grid.rows // 2
    start, end = grid.cell_of(row, 1), grid.cell_of(row, LEG_CELLS + 1)
    length = LEG_CELLS * grid.cell_size_m
    run = RobotRun("ref", profile, speed_mps, start, (DriveLeg(start, end, 0.0, length / speed_mps, False),),
                   profile.battery_J)
    out = Engine(grid, [run], engine, controller, seed).run()[0]
    tr = out.trace.arrays()
    x0 = grid.centres_xy()[start][0]
    s = tr["x"] - x0
    sel = (s >= STEADY_SKIP_M) & (s <= length - STEADY_SKIP_M)
    if sel.sum() < 5:
        raise RuntimeError(f"reference run on {slope_deg:g} deg: the robot did not cover the leg")
    t, e, xs = tr["t"][sel], tr["motion_J"][sel], s[sel]
    cos = np.cos(np.radians(slope_deg))
    dist = (xs[-1] - xs[0]) / cos  # along the slope
    return ReferenceRun(slope_deg, dist / (t[-1] - t[0]), (e[-1] - e[0]) / dist, (e[-1] - e[0]) / (t[-1] - t[0]))


def fit(profile: RobotProfile, runs: list[ReferenceRun], speed_mps: float) -> Fit:
    """The planner's constants that reproduce ``runs`` (see the module docstring)."""
    th = np.radians([r.slope_deg for r in runs])
    mg = profile.total_mass_kg * G
    A = np.column_stack((mg * np.cos(th), mg * np.sin(th)))
    y = np.array([r.energy_per_m for r in runs])
    (a, b), *_ = np.linalg.lstsq(A / y[:, None], np.ones_like(y), rcond=None)  # least relative error
    slow = [r.power_W for r in runs if r.speed_mps < SLOW_SHARE * speed_mps]
    power = float(np.mean(slow)) if slow else None
    pred = A @ np.array([a, b])
    if not 0 < b <= 1 / L.MIN_EFFICIENCY or a < 0:
        raise RuntimeError(f"the reference runs give no physical fit (a {a:.4g}, b {b:.4g}): climbing must cost "
                           "at least the work against gravity")
    eff = min(1.0, 1.0 / b)
    return Fit(float(a * eff), float(eff), float(a * mg), power, tuple(runs), float(np.max(np.abs(pred / y - 1))))


def climbs(profile: RobotProfile, speed_mps: float, slope_deg: float, engine: EngineConfig | None = None) -> bool:
    """True when the robot drives a straight ``CLIMB_LEG_CELLS`` leg up ``slope_deg`` from rest
    (its own slope limits lifted: the engine's traction, torque and power decide)."""
    free = profile.model_copy(update={"max_climb_deg": 60.0, "max_tilt_deg": 60.0})
    grid = incline_grid(slope_deg, cells=CLIMB_LEG_CELLS + 2)
    row = grid.rows // 2
    start, end = grid.cell_of(row, 1), grid.cell_of(row, CLIMB_LEG_CELLS + 1)
    length = CLIMB_LEG_CELLS * grid.cell_size_m
    run = RobotRun("ref", free, speed_mps, start, (DriveLeg(start, end, 0.0, length / speed_mps, False),), 1e9)
    ctl = ControllerConfig(leg_timeout_factor=CLIMB_TIMEOUT_FACTOR)
    return Engine(grid, [run], engine, ctl).run()[0].legs[0].status == "done"


def climb_limit(profile: RobotProfile, speed_mps: float, engine: EngineConfig | None = None,
                lo: float = CLIMB_SEARCH_DEG[0], hi: float = CLIMB_SEARCH_DEG[1]) -> float | None:
    """Steepest incline (deg, to ``CLIMB_TOL_DEG``) the robot climbs in the engine (bisection);
    None when it climbs ``hi``. ``lo`` must be climbable (else ValueError)."""
    if not climbs(profile, speed_mps, lo, engine):
        raise ValueError(f"profile {profile.name!r}: the engine's robot does not climb {lo:g} deg")
    if climbs(profile, speed_mps, hi, engine):
        return None
    while hi - lo > CLIMB_TOL_DEG:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if climbs(profile, speed_mps, mid, engine) else (lo, mid)
    return lo


def calibrate(profile: RobotProfile, speed_mps: float | None = None, engine: EngineConfig | None = None,
              slopes=REFERENCE_DEG) -> Fit:
    """Reference runs on ``slopes``, the fit of the planner's constants to them, and the
    steepest incline the robot climbs."""
    if not isinstance(profile.motion, WheeledPhysics):
        raise ValueError(f"profile {profile.name!r}: only a wheeled profile (motion model wheeled_physics) has "
                         "physical constants to fit; a quadruped's power is its slope table")
    v = speed_mps or profile.max_speed_mps
    f = fit(profile, [reference_run(profile, v, s, engine) for s in slopes], v)
    return replace(f, climb_limit_deg=climb_limit(profile, v, engine))


def calibrated_yaml(profile: RobotProfile, f: Fit, engine: EngineConfig, source: str) -> str:
    """The profile with the fitted constants, as YAML with provenance comments."""
    import yaml

    data = profile.model_dump(mode="json", exclude_none=True)
    data["name"] = f"{profile.name}-calibrated"
    data["description"] = f"{profile.description} (motion constants fitted to the MuJoCo engine)".strip()
    data["motion"]["mu"] = round(f.mu, 5)
    data["motion"]["efficiency"] = round(f.efficiency, 4)
    if f.motor_power_W is not None:
        data["motor_power_W"] = round(f.motor_power_W, 3)
    if f.climb_limit_deg is not None and f.climb_limit_deg < profile.max_climb_deg:
        data["max_climb_deg"] = round(f.climb_limit_deg, 1)
    runs = "\n".join(f"#   {r.slope_deg:4.1f} deg: {r.speed_mps:.3f} m/s, {r.energy_per_m:.3f} J/m, {r.power_W:.2f} W"
                     for r in f.runs)
    head = f"""# {data['name']}: the '{profile.name}' profile ({source}) with its motion constants fitted to
# reference runs in sarplan's MuJoCo engine (`sarplan physics {profile.name} --calibrate`,
# docs/physics.md). Engine: drive efficiency {engine.efficiency:g} (an assumption), tyre rolling
# resistance {engine.c_rr:.4f}, wheel torque limit {engine.torque_limit_Nm:g} N m, electrical power limit
# {engine.power_limit_W if engine.power_limit_W is not None else profile.motor_power_W:g} W.
# Steady stretches measured (speed, electrical motion energy per metre, power):
{runs}
# Fit: e(theta) = m g (a cos + b sin), m = {profile.total_mass_kg:g} kg: flat ground {f.rolling_J_per_m:.3f} J/m,
# b = {1 / f.efficiency:.4f}; largest error of the fit on the runs {100 * f.max_error:.2f} %.
# Written as motion.efficiency = 1 / b and mu = a / b with the robot's real masses: the
# planner's E = (mu m g cos + m g sin) d / efficiency is then the engine's e(theta) exactly.
# motor_power_W: mean electrical motion power of the runs the power limit slowed
# ({'none slowed: kept from the profile' if f.motor_power_W is None else 'measured'}).
# max_climb_deg: {_climb_note(profile, f)}
"""
    return head + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def _climb_note(profile: RobotProfile, f: Fit) -> str:
    if f.climb_limit_deg is None:
        return f"the engine's robot climbs {CLIMB_SEARCH_DEG[1]:g} deg: kept from the profile"
    if f.climb_limit_deg >= profile.max_climb_deg:
        return f"the engine's robot climbs {f.climb_limit_deg:.1f} deg from rest: the profile's figure is kept"
    return (f"the steepest incline the engine's robot climbs from rest ({f.climb_limit_deg:.1f} deg, "
            f"measured to {CLIMB_TOL_DEG:g} deg;\n# steeper, its driven wheels slip: traction, not torque or power)")


def write_calibrated(profile: RobotProfile, f: Fit, engine: EngineConfig, source: str, path: Path) -> Path:
    """Write the calibrated profile; it loads back through the profile schema."""
    from sarplan.profiles import load_profile
    from sarplan.report import write_atomic

    write_atomic(path, calibrated_yaml(profile, f, engine, source))
    load_profile(path)  # the file must be a valid profile
    return path
