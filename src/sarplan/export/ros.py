"""A robot's route as ROS 2 messages: ``nav_msgs/Path`` (JSON and YAML) and a Nav2 waypoint list.

The path is in the frame ``FRAME_ID`` ("map"): x east, y north (m) from the map origin, the
area's south-west corner, z the cell's elevation (m, the DEM's datum; 0 on an abstract
area). Each pose is stamped with its time from the mission start (``sec``/``nanosec``: add
the launch time) and oriented by the heading of the move that arrives there (a quaternion
about z, ENU yaw as REP 103). One pose per waypoint of ``route_samples``. ``sarplan``
beside ``header``/``poses`` gives the map origin in the planning CRS and in WGS84 lon/lat
(null, with a note, on an abstract area that is not placed on the map).

The Nav2 list has the layout the Nav2 RViz panel saves and loads (``waypoints: {waypoint0:
{pose: [x, y, z], orientation: [x, y, z, w]}}``), one entry per place the robot drives to
(stays in place dropped: a waypoint follower does not keep time), z = 0 for a planar stack.
"""

from __future__ import annotations

import json
import math

import yaml

FRAME_ID = "map"


def _stamp(t_s: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _quaternion(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": round(math.sin(yaw / 2), 9), "w": round(math.cos(yaw / 2), 9)}


def _origin(samples) -> dict:
    """The map origin (the area's south-west corner) in the planning CRS and in lon/lat."""
    x0, y0 = samples.origin_xy
    out = {"crs": samples.crs, "x_m": x0, "y_m": y0, "lon": None, "lat": None}
    if samples.placed:
        from sarplan.terrain.geo import WGS84, transformer

        lon, lat = transformer(samples.crs, WGS84).transform(x0, y0)
        out.update(lon=round(lon, 9), lat=round(lat, 9))
    else:
        out["note"] = "abstract area (not placed on the map): local frame only, no CRS and no lon/lat"
    return out


def path_message(rs, samples) -> dict:
    """``nav_msgs/Path`` of one robot as a dict, with sarplan's map origin beside it."""
    x0, y0 = samples.origin_xy
    poses = [
        {
            "header": {"stamp": _stamp(float(t)), "frame_id": FRAME_ID},
            "pose": {
                "position": {"x": round(float(x - x0), 4), "y": round(float(y - y0), 4), "z": round(float(z), 3)},
                "orientation": _quaternion(float(h)),
            },
        }
        for t, x, y, z, h in zip(rs.time_s, rs.x_m, rs.y_m, rs.elevation_m, rs.heading_rad)
    ]
    return {
        "header": {"stamp": _stamp(0.0), "frame_id": FRAME_ID},
        "poses": poses,
        "sarplan": {
            "robot_id": rs.robot_id,
            "profile": rs.profile,
            "frame": "x east, y north (m) from the map origin; z elevation (m); stamps from the mission start",
            "map_origin": _origin(samples),
            "actions": list(rs.action),
        },
    }


def path_json(message: dict) -> str:
    """A ``path_message`` as JSON text."""
    return json.dumps(message, indent=1, allow_nan=False) + "\n"


def path_yaml(message: dict) -> str:
    """A ``path_message`` as YAML text."""
    return yaml.safe_dump(message, sort_keys=False)


def nav2_waypoints_yaml(rs, samples) -> str:
    """Nav2 waypoint list (RViz panel layout): the places the robot drives to, in order."""
    x0, y0 = samples.origin_xy
    wps = {}
    for k in range(len(rs)):
        if k > 0 and rs.cell[k] == rs.cell[k - 1]:
            continue
        q = _quaternion(float(rs.heading_rad[k]))
        wps[f"waypoint{len(wps)}"] = {
            "pose": [round(float(rs.x_m[k] - x0), 4), round(float(rs.y_m[k] - y0), 4), 0.0],
            "orientation": [q["x"], q["y"], q["z"], q["w"]],
        }
    head = (f"# Nav2 waypoints of {rs.robot_id}: frame '{FRAME_ID}', origin = the area's south-west corner "
            f"{'(' + samples.crs + ')' if samples.placed else '(abstract area: local frame)'}\n")
    return head + yaml.safe_dump({"waypoints": wps}, sort_keys=False)
