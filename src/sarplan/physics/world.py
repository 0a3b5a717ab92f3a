"""The engine's world in MJCF, generated from the grid: terrain, obstacles and robots.

Frames: the world frame is the grid's local frame (x east, y north, metres from the
area's south-west corner) with z the elevation above the raster's lowest sample. The
elevation raster (``grid.elevation_fine_m`` when present, else ``elevation_m``) becomes a
MuJoCo height field with one vertex per raster sample, at the sample's centre, so the
engine's ground is the planner's bilinear surface between samples. Blocked cells (OSM
buildings, ground outside the area) become static boxes. Robots do not collide with each
other (the plans let two robots share a cell), only with the ground and the obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sarplan.physics.config import EngineConfig
from sarplan.profiles import RobotProfile
from sarplan.types import Grid

GROUND_BIT = 2  # contype/conaffinity bit: robot geoms touch the ground and obstacles only
QUAD_HALF_M = (0.3, 0.12, 0.06)  # Unitree GO1 body, roughly (half sizes)
QUAD_STANCE_M = 0.25  # foot below the body centre
FOOT_RADIUS_M = 0.03
FOOT_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # feet at the body's corners (front/back, left/right)
CASTER_RADIUS_M = 0.04
# the casters hang on springs, so that all four contacts stay on uneven ground (a rigid
# four-point chassis rocks onto three and lifts a driven wheel): about 10 N each on flat
CASTER_SPRING_N_PER_M = 800.0
CASTER_PRELOAD_M = -0.0125  # spring rest position below the mounting point
CASTER_DAMPING = 20.0


@dataclass(frozen=True)
class Terrain:
    """The height field the engine drives on (local frame, z above ``z0``)."""

    heights: np.ndarray  # (rows, cols) elevation samples, rows south first (m)
    spacing_m: float  # distance between samples
    z0: float  # elevation of the lowest sample (world z = elevation - z0)

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear elevation (m, world z) at local points ``xy[..., 2]``."""
        col = xy[..., 0] / self.spacing_m - 0.5
        row = xy[..., 1] / self.spacing_m - 0.5
        z = ndimage.map_coordinates(self.heights, [row.ravel(), col.ravel()], order=1, mode="nearest")
        return z.reshape(xy.shape[:-1]) - self.z0


def terrain_of(grid: Grid, config: EngineConfig, seed: int) -> Terrain:
    """The grid's elevation raster, plus the seeded bumps of ``config.roughness_m``."""
    if grid.elevation_fine_m is not None:
        raster, spacing = np.asarray(grid.elevation_fine_m, float), grid.cell_size_m / grid.samples_per_cell
    else:
        raster, spacing = np.asarray(grid.elevation_m, float), grid.cell_size_m
    if config.roughness_m > 0:
        raster = raster + bumps(raster.shape, spacing, config, seed)
    return Terrain(raster.copy(), float(spacing), float(raster.min()))


def bumps(shape: tuple[int, int], spacing_m: float, config: EngineConfig, seed: int) -> np.ndarray:
    """Seeded smooth random relief: white noise blurred over ``roughness_len_m``, std ``roughness_m``."""
    rng = np.random.default_rng(seed)
    noise = ndimage.gaussian_filter(rng.standard_normal(shape), config.roughness_len_m / spacing_m, mode="wrap")
    return noise * (config.roughness_m / max(float(noise.std()), 1e-12))


def padded(t: Terrain) -> np.ndarray:
    """Heights with one more sample replicated at every edge (the planner samples with
    ``mode="nearest"``): the field then covers the whole area, not only between centres."""
    return np.pad(t.heights, 1, mode="edge")


def _hfield_xml(t: Terrain) -> tuple[str, str]:
    rows, cols = padded(t).shape
    relief = max(float(t.heights.max() - t.z0), 1e-3)
    rx, ry = (cols - 1) * t.spacing_m / 2, (rows - 1) * t.spacing_m / 2
    cx, cy = (cols - 2) * t.spacing_m / 2, (rows - 2) * t.spacing_m / 2
    asset = f'<hfield name="terrain" nrow="{rows}" ncol="{cols}" size="{rx} {ry} {relief} 1.0"/>'
    geom = (f'<geom name="ground" type="hfield" hfield="terrain" pos="{cx} {cy} 0" contype="0" '
            f'conaffinity="{GROUND_BIT}" condim="3"/>')
    return asset, geom


def _obstacles_xml(grid: Grid, t: Terrain, config: EngineConfig) -> str:
    """One static box per blocked cell, standing on the cell's highest ground."""
    half = grid.cell_size_m / 2
    out = []
    for r, c in zip(*np.nonzero(grid.blocked)):
        centre = np.array([(c + 0.5) * grid.cell_size_m, (r + 0.5) * grid.cell_size_m])
        corners = centre + half * np.array([[-1, -1], [-1, 1], [1, -1], [1, 1], [0, 0]])
        top = float(t.height_at(corners).max()) + config.obstacle_height_m
        out.append(f'<geom name="block_{r}_{c}" type="box" pos="{centre[0]} {centre[1]} {top / 2 - 1}" '
                   f'size="{half} {half} {top / 2 + 1}" contype="0" conaffinity="{GROUND_BIT}" rgba=".5 .4 .4 1"/>')
    return "\n".join(out)


def wheeled_footprint(config: EngineConfig) -> tuple[float, float]:
    """Half the wheelbase and half the track: where the rover touches the ground."""
    return config.wheelbase_m / 2, config.track_m / 2


def wheeled_xml(name: str, profile: RobotProfile, config: EngineConfig, xy,
                frame: tuple[np.ndarray, np.ndarray, float]) -> tuple[str, str]:
    """(body, actuators) of a two-wheel differential rover with two ball casters, placed
    parallel to the ground under it (``frame``, from ``ground_frame`` on its footprint).

    The masses of wheels and casters come out of the profile's total mass, so the whole
    robot weighs exactly ``profile.total_mass_kg``.
    """
    hx, hy, hz = config.chassis_half_m
    r = config.wheel_radius_m
    wz = -hz + 0.01  # wheel centre below the chassis centre
    cz = wz - r + CASTER_RADIUS_M  # caster centres: their bottoms level with the wheels'
    total = profile.total_mass_kg
    chassis = total - 2 * config.wheel_mass_kg - 2 * config.caster_mass_kg
    if chassis <= 0:
        raise ValueError(f"profile {profile.name!r}: total mass {profile.total_mass_kg} kg is less than the wheels'")
    fr = f'friction="{config.friction} 0.005 0.0001"'
    g = f'contype="{GROUND_BIT}" conaffinity="0" condim="3" {fr}'
    wheels = "".join(
        f'<body name="{name}_wheel{i}" pos="0 {side * config.track_m / 2} {wz}">'
        f'<joint name="{name}_wheel{i}" type="hinge" axis="0 1 0" armature="0.002" damping="0.0"/>'
        f'<geom name="{name}_wheel{i}" type="sphere" size="{r}" mass="{config.wheel_mass_kg}" {g} rgba=".1 .1 .1 1"/>'
        f"</body>"
        for i, side in ((0, 1), (1, -1))  # wheel0 left (+y), wheel1 right
    )
    casters = "".join(
        f'<body name="{name}_caster{i}" pos="{sx * config.wheelbase_m / 2} 0 {cz}">'
        f'<joint name="{name}_susp{i}" type="slide" axis="0 0 1" stiffness="{CASTER_SPRING_N_PER_M}" '
        f'springref="{CASTER_PRELOAD_M}" damping="{CASTER_DAMPING}" limited="true" range="-0.04 0.04"/>'
        f'<joint name="{name}_caster{i}" type="ball" armature="0.0005"/>'
        f'<geom name="{name}_caster{i}" type="sphere" size="{CASTER_RADIUS_M}" mass="{config.caster_mass_kg}" {g}/>'
        f"</body>"
        for i, sx in ((0, 1), (1, -1))
    )
    x, y, h = frame
    pos = np.array([xy[0], xy[1], h]) + cross3(x, y) * (r - wz + 0.01)
    axes = " ".join(f"{v:.6f}" for v in (*x, *y))
    body = (f'<body name="{name}" pos="{pos[0]} {pos[1]} {pos[2]}" xyaxes="{axes}">'
            f'<freejoint name="{name}_root"/>'
            f'<geom name="{name}_chassis" type="box" size="{hx} {hy} {hz}" mass="{chassis}" '
            f'contype="{GROUND_BIT}" conaffinity="0" rgba=".9 .6 .1 1"/>'
            f"{wheels}{casters}</body>")
    lim = config.torque_limit_Nm
    act = "".join(f'<motor name="{name}_m{i}" joint="{name}_wheel{i}" ctrllimited="true" ctrlrange="{-lim} {lim}"/>'
                  for i in (0, 1))
    return body, act


def cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs tens of microseconds on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def ground_frame(terrain: Terrain, xy, yaw: float, half_m: tuple[float, float] = QUAD_HALF_M[:2]
                 ) -> tuple[np.ndarray, np.ndarray, float]:
    """(x axis, y axis, ground height) of the plane through the ground under a robot's four
    contacts at ``xy`` heading ``yaw``, at +-``half_m`` along and across it (least squares;
    closed form for a rectangle): x along the heading in the plane, z its normal."""
    hx, hy = half_m
    c, s = math.cos(yaw), math.sin(yaw)
    x0, y0 = float(xy[0]), float(xy[1])
    pts = np.array([(x0 + sx * hx * c - sy * hy * s, y0 + sx * hx * s + sy * hy * c) for sx, sy in FOOT_SIGNS])
    z = terrain.height_at(pts)  # front-left, front-right, back-left, back-right
    along = float(z[0] + z[1] - z[2] - z[3]) / (4 * hx)  # grade along the heading
    across = float(z[0] + z[2] - z[1] - z[3]) / (4 * hy)  # grade to the left
    k = 1.0 / math.sqrt(1.0 + along * along)
    x = np.array([c * k, s * k, along * k])
    n = np.array([across * s - along * c, -along * s - across * c, 1.0])  # (-grad z, 1)
    n /= math.sqrt(float(n @ n))
    return x, cross3(n, x), float(z.mean())


def body_xml(name: str, profile: RobotProfile, xy, frame: tuple[np.ndarray, np.ndarray, float]) -> tuple[str, str]:
    """(body, actuators) of a terrain-following legged body: no legs, no gait.

    A rigid box on four frictionless feet (``priority`` 1: their condim 1 wins over the
    ground's), placed parallel to the ground under it (``frame``, from ``ground_frame``) and
    pushed at its centre of mass by a force along its heading, and a sideways force and yaw
    torque that keep it on its track; its feet follow the ground, so its attitude is the
    ground's. Pushed at the centre of mass, the force holding it on a side slope makes no
    tipping moment: the body does not test how steep a slope the robot can stand on (its
    legs would decide that); the profile's ``max_tilt_deg`` does, before every leg. Gravity
    acts on the profile's whole mass. Its power comes from the profile's slope table
    (``sarplan.physics.engine``), not from these forces.
    """
    hx, hy, hz = QUAD_HALF_M
    feet = "".join(
        f'<geom name="{name}_foot{i}" type="sphere" size="{FOOT_RADIUS_M}" pos="{sx * hx} {sy * hy} {-QUAD_STANCE_M}" '
        f'mass="0.01" contype="{GROUND_BIT}" conaffinity="0" condim="1" priority="1"/>'
        for i, (sx, sy) in enumerate(FOOT_SIGNS)
    )
    x, y, h = frame
    pos = np.array([xy[0], xy[1], h]) + np.cross(x, y) * (QUAD_STANCE_M + FOOT_RADIUS_M + 0.005)
    axes = " ".join(f"{v:.6f}" for v in (*x, *y))
    body = (f'<body name="{name}" pos="{pos[0]} {pos[1]} {pos[2]}" xyaxes="{axes}">'
            f'<freejoint name="{name}_root"/>'
            f'<geom name="{name}_chassis" type="box" size="{hx} {hy} {hz}" mass="{profile.total_mass_kg - 0.04}" '
            f'contype="{GROUND_BIT}" conaffinity="0" rgba=".2 .4 .9 1"/>'
            f'<site name="{name}_site" pos="0 0 0"/>{feet}</body>')  # pushed at its centre of mass
    gears = {"fx": "1 0 0 0 0 0", "fy": "0 1 0 0 0 0", "tz": "0 0 0 0 0 1"}
    act = "".join(f'<motor name="{name}_{k}" site="{name}_site" gear="{g}" ctrllimited="false"/>' for k, g in gears.items())
    return body, act


def world_xml(grid: Grid, terrain: Terrain, robots: list[tuple[str, str]], config: EngineConfig) -> str:
    """The whole MJCF document: options, height field, obstacles and the robots' (body, actuators)."""
    asset, ground = _hfield_xml(terrain)
    bodies = "\n".join(b for b, _ in robots)
    acts = "\n".join(a for _, a in robots)
    return f"""<mujoco model="sarplan">
<option timestep="{config.timestep_s}" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.80665"/>
<asset>{asset}</asset>
<worldbody>
{ground}
{_obstacles_xml(grid, terrain, config)}
{bodies}
</worldbody>
<actuator>{acts}</actuator>
</mujoco>"""


def set_heights(model, terrain: Terrain) -> None:
    """Fill the compiled model's height field with the terrain (MuJoCo stores it 0..1, rows from -y)."""
    h = padded(terrain) - terrain.z0
    relief = max(float(h.max()), 1e-3)
    model.hfield_data[:] = (h / relief).ravel()
