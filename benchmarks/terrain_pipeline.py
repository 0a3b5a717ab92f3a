"""Benchmark: real DEM + OSM to a ready Problem (grid, blocked cells, every arc's epochs and energy).

Barcelona DEM clip + Eixample OSM buildings, 10 m cells (100 x 100, 1 km of the
Eixample) and 5 m cells (1,000 x 1,000 = 5 km x 5 km), wheeled robots at 0.4 m/s. Prints a table: time to the
terrain grid, to the arc costs, to the Problem, with cell and arc counts.

Run:  .venv/bin/python benchmarks/terrain_pipeline.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem, fleet_costs

ROOT = Path(__file__).resolve().parents[1]


def mission(cells: int, cell_m: float, lat: float, lon: float):
    side = cells * cell_m
    return parse_mission({
        "area": {"width_m": side, "height_m": side, "centre": {"lat": lat, "lon": lon}, "cell_size_m": cell_m},
        "terrain": {"dem": "data/barcelona_dem_1arcsec.tif", "osm": "data/barcelona_eixample_2012.osm"},
        "epoch_s": 35, "speed_mps": 0.4, "err_percent": 75, "timing": "epochs", "trt_epochs": 100, "tfs": 1,
        "fleet": [{"profile": "wheeled"}],
        "start": {"latlon": [lat, lon]},
    }, source="bench", base_dir=ROOT)


def run(cells: int, cell_m: float, lat: float, lon: float, repeat: int) -> str:
    rows = []
    for _ in range(repeat):
        m = mission(cells, cell_m, lat, lon)
        t0 = time.perf_counter()
        grid, report = build_grid(m)
        t1 = time.perf_counter()
        costs = fleet_costs(m, grid)
        t2 = time.perf_counter()
        problem = build_problem(m, 1, grid, costs)
        t3 = time.perf_counter()
        rows.append((t1 - t0, t2 - t1, t3 - t0))
    g, c, total = (statistics.median(x) for x in zip(*rows))
    arcs = sum(int((a.src != a.dst).sum()) for a in problem.costs.values())
    return (f"| {cells} x {cells} | {cell_m:g} m | {int(grid.blocked.sum()):,} | {report.buildings:,} | {arcs:,} "
            f"| {g:.3f} | {c:.3f} | {total:.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print("| cells | cell | blocked cells | buildings | moves | terrain grid (s) | arc costs (s) | total to Problem (s) |")
    print("|---|---|---|---|---|---|---|---|")
    print(run(100, 10.0, 41.3875, 2.1600, a.repeat))  # 1 km x 1 km of the Eixample
    print(run(1000, 5.0, 41.392, 2.165, max(1, a.repeat - 2)))  # 5 km x 5 km


if __name__ == "__main__":
    main()
