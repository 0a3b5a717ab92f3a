"""The plots: expected pixel size, not blank, the robots' colours on the map, SVGs that parse."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import matplotlib.image as mpimg
import numpy as np
import pytest

from report_runs import shared_run
from sarplan.report.plots import colours

SIZES = {"coverage.png": (450, 800), "map.png": (800, 800), "robot_curves.png": (880, 800)}  # (h, w) pixels


@pytest.mark.parametrize("which", ["placed", "abstract"])
@pytest.mark.parametrize("name", sorted(SIZES))
def test_png_has_its_size_and_is_not_blank(which, name):
    img = mpimg.imread(shared_run(which)[1] / name)[..., :3]
    assert img.shape[:2] == SIZES[name]
    assert img.std() > 0.05  # not one flat colour
    distinct = np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(distinct) > 50


@pytest.mark.parametrize("which", ["placed", "abstract"])
def test_every_robot_is_drawn_on_the_map(which):
    _, out, doc = shared_run(which)
    img = (mpimg.imread(out / "map.png")[..., :3] * 255).astype(int)
    robots = doc["plan"]["robots"]
    for rgb in (colours(len(robots))[:, :3] * 255).astype(int):
        near = np.abs(img - rgb).max(axis=2) <= 12
        assert near.sum() > 200, f"robot colour {rgb} hardly on the map"


@pytest.mark.parametrize("name", ["coverage.svg", "map.svg", "robot_curves.svg"])
def test_svg_parses_and_has_drawing(name):
    root = ET.parse(shared_run("placed")[1] / name).getroot()
    assert root.tag.endswith("svg")
    assert sum(1 for e in root.iter() if e.tag.endswith("path")) > 20
