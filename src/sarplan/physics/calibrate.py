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

Side slopes (``SIDE_DEG``): a straight leg along the contour of ground rising across it.
What the engine spends beyond the fitted equation (which sees no grade along the track)
is fitted as ``side_slip m g sin^2(phi) / efficiency`` (least squares): the tyres carry
the side force at a slip angle proportional to it, and holding the line costs its product.

Tilt limit: the steepest side slope on which the robot drives along the contour and turns
on the spot to drive back (both ways), its body never past its attitude limit and no leg
stalled (a scan in steps of ``TILT_TOL_DEG``). Turning on the spot, the robot faces up and down
the slope: beyond its climbing traction its driven wheels slip and it slides.
"""

from __future__ import annotations

import math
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
CLIMB_SEARCH_DEG = (15.0, 45.0)  # scan bounds of the steepest climb
CLIMB_TOL_DEG = 0.5
SIDE_DEG = (10.0, 15.0, 20.0, 25.0)  # side slopes of the side-slip reference runs
TILT_SEARCH_DEG = (10.0, 40.0)  # scan bounds of the tilt limit
TILT_TOL_DEG = 0.5
TURN_CELLS = (1, 2, 3, 2, 1, 2)  # the turning test: columns driven along the contour, reversing twice
TURN_EVERY_S = 8.0  # the turning test: a leg departs every 8 s (2 m at 0.4 m/s and a turn)


@dataclass(frozen=True)
class ReferenceRun:
    """One steady stretch on an incline."""

    slope_deg: float
    speed_mps: float
    energy_per_m: float  # electrical motion energy (J/m)
    power_W: float  # electrical motion power
    leg_s: float = 0.0  # the whole leg, from rest to rest at the far cell centre


@dataclass(frozen=True)
class Fit:
    mu: float  # a / b: the profile's rolling resistance
    efficiency: float  # 1 / b: the profile's motion.efficiency
    rolling_J_per_m: float  # a m g: flat ground (J/m)
    motor_power_W: float | None
    runs: tuple[ReferenceRun, ...]
    max_error: float  # largest relative error of the fitted equation on the runs
    climb_limit_deg: float | None = None  # steepest incline climbed (None: not measured or beyond the search)
    side_slip: float = 0.0  # side-slope drag coefficient (profile motion.side_slip)
    side_runs: tuple[ReferenceRun, ...] = ()  # along the contour of side slopes (slope_deg: the side slope)
    tilt_limit_deg: float | None = None  # steepest side slope driven and turned on (None: beyond the search)
    move_overhead_s: float = 0.0  # the flat leg from rest to rest beyond its length at speed
    attitude_limit_deg: float | None = None  # the body tilt the tilt limit was measured against


def incline_grid(slope_deg: float, cells: int = LEG_CELLS + 2, rows: int = 3, cell_m: float = CELL_M) -> Grid:
    """A uniform incline rising along +x (east): elevation x tan(slope)."""
    x = (np.arange(cells) + 0.5) * cell_m
    z = np.tile(x * np.tan(np.radians(slope_deg)), (rows, 1))
    return Grid(rows, cells, cell_m, z, np.zeros((rows, cells), bool))


def side_slope_grid(slope_deg: float, cells: int = LEG_CELLS + 2, rows: int = 3, cell_m: float = CELL_M) -> Grid:
    """Ground rising north (+y) at ``slope_deg``: every east-west move runs along the contour."""
    y = (np.arange(rows) + 0.5) * cell_m
    z = np.tile((y * np.tan(np.radians(slope_deg)))[:, None], (1, cells))
    return Grid(rows, cells, cell_m, z, np.zeros((rows, cells), bool))


def reference_run(profile: RobotProfile, speed_mps: float, slope_deg: float, engine: EngineConfig | None = None,
                  controller: ControllerConfig | None = None, seed: int = 0, side: bool = False) -> ReferenceRun:
    """Drive one straight leg east, up ``slope_deg`` (or, with ``side``, along the contour of
    a ``slope_deg`` side slope), and measure its steady stretch."""
    grid = side_slope_grid(slope_deg) if side else incline_grid(slope_deg)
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
    cos = 1.0 if side else np.cos(np.radians(slope_deg))
    dist = (xs[-1] - xs[0]) / cos  # along the slope
    return ReferenceRun(slope_deg, dist / (t[-1] - t[0]), (e[-1] - e[0]) / dist, (e[-1] - e[0]) / (t[-1] - t[0]),
                        out.legs[0].duration_s)


def fit_side_slip(profile: RobotProfile, runs: list[ReferenceRun]) -> float:
    """``side_slip`` k (least squares, at least 0) such that ``profile``'s J/m along the contour
    (rolling resistance on the normal load, k = 0) plus ``k m g sin^2(phi) / efficiency`` is
    what the engine spent along each side slope phi."""
    phi = np.radians([r.slope_deg for r in runs])
    base = profile.model_copy(update={"motion": profile.motion.model_copy(update={"side_slip": 0.0})})
    rolling = np.array([float(base.motion_energy_J(1.0, 0.0, r.speed_mps, p)) for r, p in zip(runs, phi)])
    extra = np.array([r.energy_per_m for r in runs]) - rolling
    per_k = profile.total_mass_kg * G * np.sin(phi) ** 2 / profile.motion.efficiency
    return max(0.0, float((extra * per_k).sum() / (per_k * per_k).sum()))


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
    """Steepest incline (deg) up to which the robot climbs every one of ``lo``, ``lo +
    CLIMB_TOL_DEG``, ... in the engine; None when it climbs them all up to ``hi``. ``lo`` must
    be climbable (else ValueError)."""
    limit = _last_passing(lambda d: climbs(profile, speed_mps, d, engine), lo, hi, CLIMB_TOL_DEG)
    if limit is not None and limit < lo:
        raise ValueError(f"profile {profile.name!r}: the engine's robot does not climb {lo:g} deg")
    return limit


def _last_passing(passes, lo: float, hi: float, step: float) -> float | None:
    """The last of ``lo, lo + step, ... <= hi`` before the first that fails ``passes`` (``lo -
    step`` when ``lo`` fails); None when none fails. A scan, not a bisection: near the limit
    the outcome is not monotone (wheel slip), and the scan gives the same answer for any
    ``lo`` on the same grid."""
    for k in range(int(math.floor((hi - lo) / step + 1e-9)) + 1):
        if not passes(lo + k * step):
            return lo + (k - 1) * step
    return None


def turns(profile: RobotProfile, speed_mps: float, slope_deg: float, engine: EngineConfig | None = None) -> bool:
    """True when the robot drives along the contour of a ``slope_deg`` side slope, turning on
    the spot to reverse twice (``TURN_CELLS``), every leg done: no stall, and its body never
    past ``profile.attitude_limit_deg`` (the engine stops it there). Its ground limits are
    lifted, so that the engine, not the profile, decides."""
    free = profile.model_copy(update={"max_climb_deg": 60.0, "max_tilt_deg": 60.0,
                                      "max_attitude_deg": profile.attitude_limit_deg})
    grid = side_slope_grid(slope_deg, cells=max(TURN_CELLS) + 2)
    cells = [grid.cell_of(1, c) for c in TURN_CELLS]
    legs = tuple(DriveLeg(a, b, i * TURN_EVERY_S, grid.cell_size_m / speed_mps, False)
                 for i, (a, b) in enumerate(zip(cells, cells[1:])))
    out = Engine(grid, [RobotRun("ref", free, speed_mps, cells[0], legs, 1e9)], engine).run()[0]
    return all(leg.status == "done" for leg in out.legs)


def tilt_limit(profile: RobotProfile, speed_mps: float, engine: EngineConfig | None = None,
               lo: float = TILT_SEARCH_DEG[0], hi: float = TILT_SEARCH_DEG[1]) -> float | None:
    """Steepest side slope (deg) up to which the robot drives and turns on every one of ``lo``,
    ``lo + TILT_TOL_DEG``, ... in the engine (``turns``); None when it manages them all up to
    ``hi``. ``lo`` must pass (else ValueError)."""
    limit = _last_passing(lambda d: turns(profile, speed_mps, d, engine), lo, hi, TILT_TOL_DEG)
    if limit is not None and limit < lo:
        raise ValueError(f"profile {profile.name!r}: the engine's robot cannot drive and turn on a {lo:g} deg "
                         "side slope")
    return limit


def calibrate(profile: RobotProfile, speed_mps: float | None = None, engine: EngineConfig | None = None,
              slopes=REFERENCE_DEG, side_slopes=SIDE_DEG) -> Fit:
    """Reference runs on ``slopes``, the fit of the planner's constants to them, the side-slip
    drag fitted on ``side_slopes``, the steepest incline the robot climbs and the steepest
    side slope it drives and turns on."""
    if not isinstance(profile.motion, WheeledPhysics):
        raise ValueError(f"profile {profile.name!r}: only a wheeled profile (motion model wheeled_physics) has "
                         "physical constants to fit; a quadruped's power is its slope table")
    v = speed_mps or profile.max_speed_mps
    f = fit(profile, [reference_run(profile, v, s, engine) for s in slopes], v)
    fitted = profile.model_copy(update={"motion": profile.motion.model_copy(
        update={"mu": f.mu, "efficiency": f.efficiency})})
    side = [reference_run(profile, v, s, engine, side=True) for s in side_slopes]
    flat = min(f.runs, key=lambda r: abs(r.slope_deg))
    overhead = max(0.0, flat.leg_s - LEG_CELLS * CELL_M / (v * np.cos(np.radians(flat.slope_deg))))
    return replace(f, climb_limit_deg=climb_limit(profile, v, engine), side_slip=fit_side_slip(fitted, side),
                   move_overhead_s=float(overhead),
                   side_runs=tuple(side), tilt_limit_deg=tilt_limit(profile, v, engine),
                   attitude_limit_deg=profile.attitude_limit_deg)


def calibrated_yaml(profile: RobotProfile, f: Fit, engine: EngineConfig, source: str) -> str:
    """The profile with the fitted constants, as YAML with provenance comments."""
    import yaml

    data = profile.model_dump(mode="json", exclude_none=True)
    data["name"] = f"{profile.name}-calibrated"
    data["description"] = f"{profile.description} (motion constants fitted to the MuJoCo engine)".strip()
    data["motion"]["mu"] = round(f.mu, 5)
    data["motion"]["efficiency"] = round(f.efficiency, 4)
    data["motion"]["side_slip"] = round(f.side_slip, 4)
    data["move_overhead_s"] = round(f.move_overhead_s, 2)
    if f.motor_power_W is not None:
        data["motor_power_W"] = round(f.motor_power_W, 3)
    if f.climb_limit_deg is not None and f.climb_limit_deg < profile.max_climb_deg:
        data["max_climb_deg"] = round(f.climb_limit_deg, 1)
    if f.tilt_limit_deg is not None and f.tilt_limit_deg < profile.tilt_limit_deg:
        data["max_tilt_deg"] = round(f.tilt_limit_deg, 1)
        data["max_attitude_deg"] = round(f.attitude_limit_deg, 1)
    data = {k: data[k] for k in RobotProfile.model_fields if k in data}  # in the schema's order
    runs = "\n".join(f"#   {r.slope_deg:4.1f} deg: {r.speed_mps:.3f} m/s, {r.energy_per_m:.3f} J/m, {r.power_W:.2f} W"
                     for r in f.runs)
    side = "\n".join(f"#   {r.slope_deg:4.1f} deg: {r.speed_mps:.3f} m/s, {r.energy_per_m:.3f} J/m" for r in f.side_runs)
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
# Along the contour of side slopes (speed, electrical motion energy per metre):
{side}
# motion.side_slip: what they cost beyond rolling resistance on the normal load (m g cos(phi)),
# fitted as side_slip m g sin^2(phi) / efficiency (lateral tyre slip; least squares).
# max_tilt_deg: {_tilt_note(profile, f)}
# move_overhead_s: the flat {LEG_CELLS * CELL_M:g} m leg from rest to rest took {f.move_overhead_s:.2f} s more than its
# length at {f.runs[0].speed_mps:.1f} m/s (speeding up, slowing down to the centre); turning on the spot is not in it.
"""
    return head + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def _climb_note(profile: RobotProfile, f: Fit) -> str:
    if f.climb_limit_deg is None:
        return f"the engine's robot climbs {CLIMB_SEARCH_DEG[1]:g} deg: kept from the profile"
    if f.climb_limit_deg >= profile.max_climb_deg:
        return f"the engine's robot climbs {f.climb_limit_deg:.1f} deg from rest: the profile's figure is kept"
    return (f"the steepest incline up to which the engine's robot climbs every one from rest ({f.climb_limit_deg:.1f} "
            f"deg,\n# in steps of {CLIMB_TOL_DEG:g} deg; steeper, its driven wheels slip: traction, not torque or power)")


def _tilt_note(profile: RobotProfile, f: Fit) -> str:
    if f.tilt_limit_deg is None:
        return f"the engine's robot drives and turns on a {TILT_SEARCH_DEG[1]:g} deg side slope: kept from the profile"
    if f.tilt_limit_deg >= profile.tilt_limit_deg:
        return (f"the engine's robot drives and turns on {f.tilt_limit_deg:.1f} deg side slopes: the profile's "
                "figure is kept")
    return (f"the steepest side slope on which the engine's robot drives along the contour and turns on\n# the "
            f"spot to reverse ({f.tilt_limit_deg:.1f} deg, every one up to it in steps of {TILT_TOL_DEG:g} deg), its body within max_attitude_deg "
            f"{f.attitude_limit_deg:g}\n# (the profile's tilt limit); steeper, facing up or down the slope its driven "
            "wheels slip and it slides")


def write_calibrated(profile: RobotProfile, f: Fit, engine: EngineConfig, source: str, path: Path) -> Path:
    """Write the calibrated profile; it loads back through the profile schema."""
    from sarplan.profiles import load_profile
    from sarplan.report import write_atomic

    write_atomic(path, calibrated_yaml(profile, f, engine, source))
    load_profile(path)  # the file must be a valid profile
    return path
