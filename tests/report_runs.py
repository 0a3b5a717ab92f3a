"""Two small runs planned once for the report and export tests: a continuous mission with
buildings on the bundled Eixample DEM (placed) and the paper's 50 m example (abstract)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PLACED = {
    "name": "eixample-small", "timing": "continuous",
    "area": {"width_m": 120, "height_m": 120, "centre": {"lat": 41.3838, "lon": 2.1530}},
    "terrain": {"dem": str(ROOT / "data/barcelona_dem_1arcsec.tif"),
                "osm": str(ROOT / "data/barcelona_eixample_2012.osm")},
    "epoch_s": 10, "speed_mps": 1.0, "err_percent": 60, "trt_s": 600, "tfs": 3,
    "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
    "start": {"cell": [0, 1]}, "battery": {"reserve_percent": 10}, "solver": {"time_limit_s": 10},
    "conventions": {"err_of": "reachable"},
}


def sarplan(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sarplan.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def plan_run(folder: Path, mission: dict | Path) -> tuple[Path, Path, dict]:
    """(mission file, output folder, plan.json) of ``sarplan plan MISSION --out``."""
    folder.mkdir(parents=True, exist_ok=True)
    if isinstance(mission, dict):
        path = folder / "mission.yaml"
        path.write_text(yaml.safe_dump(mission))
    else:
        path = mission
    out = folder / "out"
    r = sarplan("plan", path, "--out", out, "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    return path, out, json.loads((out / "plan.json").read_text())


_RUNS: dict[str, tuple[Path, Path, dict]] = {}


def shared_run(which: str) -> tuple[Path, Path, dict]:
    """The placed or the abstract run, planned once per test session (do not change its files)."""
    import tempfile

    if which not in _RUNS:
        base = Path(tempfile.mkdtemp(prefix=f"sarplan-report-{which}-"))
        _RUNS[which] = plan_run(base, PLACED if which == "placed" else ROOT / "examples/paper-50m-wheeled.yaml")
    return _RUNS[which]
