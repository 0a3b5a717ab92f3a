"""A robot's waypoints as a table a person prints: time, place, elevation, action, battery left.

Columns: waypoint, time_s, time (h:mm:ss), lat, lon (WGS84 degrees; left out on an abstract
area, which is not placed on the map), x_m, y_m (planning CRS), elevation_m, action
(start, move, explore, wait, swap), battery_J and battery_percent (of the full battery) on
arrival, reserve_percent (the charge the plan keeps).
"""

from __future__ import annotations

import csv
import io


def clock(t_s: float) -> str:
    """Seconds as h:mm:ss.s (tenths)."""
    h, rest = divmod(round(float(t_s), 1), 3600)
    m, s = divmod(rest, 60)
    return f"{int(h)}:{int(m):02d}:{s:04.1f}"


def waypoints_csv(rs, info=None) -> str:
    """One robot's waypoint table (CSV); ``info``: its battery figures (``RobotInfo``) for percentages."""
    placed = rs.lon is not None
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["waypoint", "time_s", "time"] + (["lat", "lon"] if placed else []) +
               ["x_m", "y_m", "elevation_m", "action", "battery_J", "battery_percent", "reserve_percent"])
    cap = info.capacity_J if info else None
    for k in range(len(rs)):
        row = [k, f"{rs.time_s[k]:.3f}", clock(float(rs.time_s[k]))]
        if placed:
            row += [f"{rs.lat[k]:.7f}", f"{rs.lon[k]:.7f}"]
        row += [f"{rs.x_m[k]:.2f}", f"{rs.y_m[k]:.2f}", f"{rs.elevation_m[k]:.1f}", rs.action[k],
                f"{rs.battery_J[k]:.1f}",
                f"{100 * rs.battery_J[k] / cap:.1f}" if cap else "",
                f"{100 * info.reserve_J / cap:.1f}" if cap else ""]
        w.writerow(row)
    return buf.getvalue()
