"""Exports loaded back by independent readers: KML (xml.etree), the ROS 2 paths (json, yaml),
the Nav2 list, the waypoint tables (csv) and the GeoJSON, checked against plan.json."""

from __future__ import annotations

import csv
import json
from datetime import datetime, timedelta
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from pyproj import Transformer
from shapely.geometry import Point, Polygon

from report_runs import sarplan, shared_run

KML = "{http://www.opengis.net/kml/2.2}"
GX = "{http://www.google.com/kml/ext/2.2}"


@pytest.fixture(scope="module")
def placed():
    return shared_run("placed")


@pytest.fixture(scope="module")
def abstract():
    return shared_run("abstract")


def _waypoints(robot: dict, mission_steps: int) -> list[int]:
    """Steps of a robot's waypoints read from plan.json: the start, every leg's arrival, the mission end."""
    steps = [0] + [leg[0] + leg[3] for leg in robot["legs"]]
    return steps + ([mission_steps] if steps[-1] < mission_steps else [])


def _area(doc: dict) -> Polygon:
    """The area in lon/lat, from the planning CRS and the grid of plan.json (independent of the exporters)."""
    g = doc["summary"]["grid"]
    cells = json.loads((doc["_out"] / "cells.geojson").read_text())["features"]
    xs = [c for f in cells for ring in f["geometry"]["coordinates"] for c in ring]
    lon, lat = np.array(xs).T
    assert len(cells) == g["rows"] * g["cols"]
    pad = 1e-7
    return Polygon([(lon.min() - pad, lat.min() - pad), (lon.max() + pad, lat.min() - pad),
                    (lon.max() + pad, lat.max() + pad), (lon.min() - pad, lat.max() + pad)])


def _doc(run) -> dict:
    doc = dict(run[2])
    doc["_out"] = run[1]
    return doc


def test_kml_has_a_folder_per_robot_with_timed_tracks_inside_the_area(placed):
    doc = _doc(placed)
    area = _area(doc)
    root = ET.parse(placed[1] / "mission.kml").getroot()
    folders = {f.findtext(f"{KML}name"): f for f in root.iter(f"{KML}Folder")}
    robots = doc["plan"]["robots"]
    assert set(folders) == {"area"} | {r["robot_id"] for r in robots}
    step_s = doc["summary"]["step_s"]
    blocked = [Polygon([tuple(map(float, c.split(",")[:2])) for c in p.findtext(f".//{KML}outerBoundaryIs//{KML}coordinates").split()])
               for p in folders["area"].iter(f"{KML}Placemark") if (p.findtext(f"{KML}name") or "").startswith("blocked")]
    assert blocked, "the area's blocked cells are in the KML"
    for r in robots:
        tracks = list(folders[r["robot_id"]].iter(f"{GX}Track"))
        assert len(tracks) == 1
        whens = [w.text for w in tracks[0].iter(f"{KML}when")]
        coords = [tuple(map(float, c.text.split())) for c in tracks[0].iter(f"{GX}coord")]
        steps = _waypoints(r, doc["plan"]["mission_epochs"])
        assert len(whens) == len(coords) == len(steps)
        times = [datetime.fromisoformat(w) for w in whens]  # xsd:dateTime, UTC ("Z" or "+00:00")
        assert all(t.utcoffset() == timedelta(0) for t in times)
        assert times == sorted(times) and len(set(times)) == len(times)
        assert times[-1] - times[0] == timedelta(microseconds=int(round(steps[-1] * step_s * 1e6)))
        for lon, lat, _ in coords:
            assert area.contains(Point(lon, lat))
            assert not any(b.contains(Point(lon, lat)) for b in blocked), "a robot drives through a building"


def test_kml_area_folder_holds_the_outline_blocked_cells_start_and_base(placed):
    doc = _doc(placed)
    area = _area(doc)
    root = ET.parse(placed[1] / "mission.kml").getroot()
    assert root.tag == f"{KML}kml"
    folder = next(f for f in root.iter(f"{KML}Folder") if f.findtext(f"{KML}name") == "area")
    marks = list(folder.iter(f"{KML}Placemark"))
    names = [m.findtext(f"{KML}name") for m in marks]
    blocked = [m for m in marks if m.findtext(f"{KML}name").startswith("blocked")]
    cells = json.loads((placed[1] / "cells.geojson").read_text())["features"]
    assert doc["summary"]["grid"]["blocked_cells"] > 0 and len(blocked) >= 1
    total = sum(Polygon([tuple(map(float, c.split(",")[:2])) for c in
                         m.findtext(f".//{KML}outerBoundaryIs//{KML}coordinates").split()]).area for m in blocked)
    one_cell = np.mean([Polygon(f["geometry"]["coordinates"][0]).area for f in cells])
    assert total == pytest.approx(doc["summary"]["grid"]["blocked_cells"] * one_cell, rel=0.02)  # every blocked cell
    assert names.count("start") == 1 and names.count("base station") == 1
    assert len(marks) == 1 + len(blocked) + 2  # the outline, the blocked polygons, start, base station
    for m in marks:
        if m.find(f"{KML}Point") is not None:
            lon, lat = map(float, m.findtext(f".//{KML}coordinates").split(",")[:2])
            assert area.contains(Point(lon, lat))
    for r in doc["plan"]["robots"]:
        robot = next(f for f in root.iter(f"{KML}Folder") if f.findtext(f"{KML}name") == r["robot_id"])
        assert len(list(robot.iter(f"{KML}Placemark"))) == 1


def test_ros_paths_have_one_stamped_pose_per_waypoint(placed):
    doc = placed[2]
    out = placed[1]
    step_s = doc["summary"]["step_s"]
    assert step_s != doc["summary"]["epoch_s"]  # continuous: stamps must use the planning step
    for r in doc["plan"]["robots"]:
        msg = json.loads((out / f"robots/{r['robot_id']}.path.json").read_text())
        assert yaml.safe_load((out / f"robots/{r['robot_id']}.path.yaml").read_text()) == msg
        assert msg["header"]["frame_id"] == "map"
        steps = _waypoints(r, doc["plan"]["mission_epochs"])
        poses = msg["poses"]
        assert len(poses) == len(steps)
        stamps = [p["header"]["stamp"]["sec"] + p["header"]["stamp"]["nanosec"] / 1e9 for p in poses]
        assert np.all(np.diff(stamps) > 0)
        assert stamps == pytest.approx([s * step_s for s in steps], abs=1e-6)
        for p in poses:
            q = p["pose"]["orientation"]
            assert q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1, abs=1e-6)
        g = doc["summary"]["grid"]
        size = g["cell_size_m"]
        for p, cell in zip(poses, [r["start_cell"]] + [leg[2] for leg in r["legs"]]):
            row, col = divmod(cell, g["cols"])
            assert (p["pose"]["position"]["x"], p["pose"]["position"]["y"]) == \
                pytest.approx(((col + 0.5) * size, (row + 0.5) * size))
        origin = msg["sarplan"]["map_origin"]
        assert origin["crs"] == g["crs"]
        x, y = Transformer.from_crs("EPSG:4326", g["crs"], always_xy=True).transform(origin["lon"], origin["lat"])
        assert (x, y) == pytest.approx((origin["x_m"], origin["y_m"]), abs=0.01)


def test_nav2_list_and_waypoint_table_follow_the_route(placed):
    doc, out = placed[2], placed[1]
    for r in doc["plan"]["robots"]:
        cells = [r["start_cell"]] + [leg[2] for leg in r["legs"]]
        distinct = [c for k, c in enumerate(cells) if k == 0 or c != cells[k - 1]]
        wps = yaml.safe_load((out / f"robots/{r['robot_id']}.nav2.yaml").read_text())["waypoints"]
        assert list(wps) == [f"waypoint{k}" for k in range(len(distinct))]
        rows = list(csv.DictReader((out / f"robots/{r['robot_id']}.waypoints.csv").open()))
        steps = _waypoints(r, doc["plan"]["mission_epochs"])
        assert len(rows) == len(steps)
        assert [float(row["battery_J"]) for row in rows] == pytest.approx([r["battery_J"][s] for s in steps], abs=0.06)
        expl = [row["action"] == "explore" for row in rows[1:len(r["legs"]) + 1]]
        assert expl == [leg[4] for leg in r["legs"]]
        assert all(10 <= float(row["battery_percent"]) <= 100 for row in rows)  # reserve 10 % kept
        assert rows[0]["time"] == "0:00:00.0" and {"lat", "lon"} <= set(rows[0])


def test_paths_geojson_lies_inside_the_area(placed):
    doc = _doc(placed)
    area = _area(doc)
    feats = json.loads((placed[1] / "paths.geojson").read_text())["features"]
    assert len(feats) == len(doc["plan"]["robots"])
    for f in feats:
        assert f["geometry"]["type"] == "LineString"
        assert all(area.contains(Point(*c)) for c in f["geometry"]["coordinates"])


def test_abstract_area_has_local_ros_paths_and_no_lonlat(abstract):
    doc, out = abstract[2], abstract[1]
    assert doc["summary"]["grid"]["crs"] is None
    assert not (out / "mission.kml").exists() and "mission.kml" not in doc["files"]
    for r in doc["plan"]["robots"]:
        msg = json.loads((out / f"robots/{r['robot_id']}.path.json").read_text())
        origin = msg["sarplan"]["map_origin"]
        assert origin["lon"] is None and origin["crs"] is None and "abstract" in origin["note"]
        assert len(msg["poses"]) == len(_waypoints(r, doc["plan"]["mission_epochs"]))
        header = (out / f"robots/{r['robot_id']}.waypoints.csv").read_text().splitlines()[0].split(",")
        assert "lat" not in header and "lon" not in header and "battery_J" in header


def test_plan_json_lists_the_exports_and_validates(placed):
    path, out, doc = placed
    listed = set(doc["files"])
    on_disk = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert listed == on_disk
    r = sarplan("validate", path, out / "plan.json")
    assert r.returncode == 0, r.stdout + r.stderr
    doc2 = json.loads((out / "plan.json").read_text())
    doc2["files"] = [f for f in doc2["files"] if not f.endswith(".nav2.yaml")]
    edited = out.parent / "edited.json"
    edited.write_text(json.dumps(doc2))
    r = sarplan("validate", path, edited)
    assert r.returncode == 1 and "files:" in r.stderr
