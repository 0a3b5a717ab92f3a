"""Exports of a plan that robots and field tools load, each a small module over ``route_samples``.

- ``kml``: ``mission.kml`` for Google Earth (placed areas only): one folder per robot with
  its timed track, the area outline, the blocked cells, start and base station;
- ``ros``: per robot a ROS 2 ``nav_msgs/Path``-shaped JSON and YAML, and a Nav2 waypoint list;
- ``table``: per robot a printable waypoint table (CSV).

``export_texts(view)`` returns every export of a run as {file name: text}; per-robot files
live in ``robots/`` and are named by ``robot_stems``. Times are seconds from the mission
start (planning steps x the planning step); KML needs calendar times and starts the
mission at ``MISSION_T0`` unless given another start.
"""

from __future__ import annotations

import re
from datetime import datetime, timezone

MISSION_T0 = datetime(2000, 1, 1, tzinfo=timezone.utc)  # nominal mission start of KML times (documented)
ROBOT_DIR = "robots"
ROBOT_SUFFIXES = (".path.json", ".path.yaml", ".nav2.yaml", ".waypoints.csv")  # per-robot files, in this order
KML_NAME = "mission.kml"
SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def robot_stems(robot_ids) -> list[str]:
    """A file-name stem per robot id: unsafe characters become '_', clashes get '-2', '-3'..."""
    stems: list[str] = []
    for rid in robot_ids:
        base = SAFE.sub("_", rid).strip("._-") or "robot"
        stem, k = base, 1
        while stem in stems:
            k += 1
            stem = f"{base}-{k}"
        stems.append(stem)
    return stems


def robot_files(robot_ids) -> list[str]:
    """The per-robot export files of a plan with these robots (paths inside the output folder)."""
    return [f"{ROBOT_DIR}/{stem}{suffix}" for stem in robot_stems(robot_ids) for suffix in ROBOT_SUFFIXES]


def export_texts(view, t0: datetime = MISSION_T0) -> dict[str, str]:
    """Every export of a run with a plan: {name in the output folder: text} (empty without a plan)."""
    from sarplan.export import kml, ros, table

    if view.samples is None:
        return {}
    texts: dict[str, str] = {}
    for stem, rs in zip(robot_stems(r.robot_id for r in view.samples.robots), view.samples.robots):
        info = view.robots.get(rs.robot_id)
        message = ros.path_message(rs, view.samples)
        texts[f"{ROBOT_DIR}/{stem}.path.json"] = ros.path_json(message)
        texts[f"{ROBOT_DIR}/{stem}.path.yaml"] = ros.path_yaml(message)
        texts[f"{ROBOT_DIR}/{stem}.nav2.yaml"] = ros.nav2_waypoints_yaml(rs, view.samples)
        texts[f"{ROBOT_DIR}/{stem}.waypoints.csv"] = table.waypoints_csv(rs, info)
    if view.samples.placed:
        texts[KML_NAME] = kml.mission_kml(view, t0)
    return texts
