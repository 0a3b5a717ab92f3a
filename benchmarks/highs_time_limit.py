"""Does a solve keep to its time limit? Wall time of ``solve`` and of each HiGHS call on a
10 x 10 urban mission (100 m x 100 m of the Eixample with its OSM buildings).

    PYTHONPATH=src .venv/bin/python benchmarks/highs_time_limit.py --limit 4.87 --robots 2 3

Prints, per fleet size: the limit given, the wall time of ``solve`` (bound, constructive,
MILP, energy stage), and for every HiGHS call the limit it was given and the wall time it
took (model hand-over included). Numbers go to docs/cli.md ("Time limits").
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import ndimage

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem, fleet_costs
from sarplan.solvers import SolverOptions, backend, solve

ROOT = Path(__file__).resolve().parents[1]
MISSION = {
    "name": "eixample-100m-wheeled",
    "area": {"width_m": 100, "height_m": 100, "centre": {"lat": 41.3838, "lon": 2.1547}},
    "terrain": {"dem": str(ROOT / "data/barcelona_dem_1arcsec.tif"), "osm": str(ROOT / "data/barcelona_eixample_2012.osm")},
    "epoch_s": 10, "speed_mps": 1.0, "err_percent": 90, "timing": "epochs", "trt_epochs": 200, "tfs": 4,
    "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}],
    "start": {"cell": [0, 0]}, "battery": {"reserve_percent": 10},
    "conventions": {"moves": "paper"},
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=4.87)
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--method", default="milp", choices=("milp", "rp", "auto"))
    ap.add_argument("--moves", default="paper", choices=("paper", "physical"))
    ap.add_argument("--err", type=float, default=90.0, help="ERR, percent of the street cells reachable from the start")
    args = ap.parse_args()
    grid, _ = build_grid(parse_mission(MISSION))
    labels, _n = ndimage.label(~grid.blocked, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel())[1:]
    street = np.flatnonzero(labels.ravel() == 1 + int(np.argmax(sizes)))  # the largest connected street network
    err = args.err * street.size / int(grid.explorable.sum())
    spec = dict(MISSION, start={"cell": list(divmod(int(street[0]), grid.cols))}, err_percent=err, conventions={"moves": args.moves})
    mission = parse_mission(spec)
    costs = fleet_costs(mission, grid)
    print(f"{grid.rows} x {grid.cols} cells, {int(grid.blocked.sum())} blocked, {street.size} street cells reachable, "
          f"ERR {err:.1f} % of the explorable cells")
    calls = []
    inner = backend.solve_milp

    def timed(model, backend_name="highs", time_limit_s=60.0, **kw):
        t0 = time.perf_counter()
        res = inner(model, backend_name, time_limit_s, **kw)
        calls.append((time_limit_s, time.perf_counter() - t0, res.status, model.n_cols))
        return res

    import sarplan.solvers as solvers_pkg
    import sarplan.solvers.rp as rp

    solvers_pkg.solve_milp = rp.solve_milp = timed  # a benchmark may instrument; tests use options
    for k in args.robots:
        problem = build_problem(mission, k, grid, costs)
        calls.clear()
        opts = SolverOptions(method=args.method, time_limit_s=args.limit)
        t0 = time.perf_counter()
        out = solve(replace(problem), opts)
        wall = time.perf_counter() - t0
        print(f"robots {k}: limit {args.limit:.2f} s, solve took {wall:.2f} s ({100 * (wall / args.limit - 1):+.0f} %), "
              f"status {out.status.value} {out.reason[:80]}, epochs {out.plan.mission_epochs if out.plan else '-'}")
        for lim, took, st, ncol in calls:
            print(f"    HiGHS call: given {lim:.2f} s, took {took:.2f} s, {st}, {ncol} columns")


if __name__ == "__main__":
    main()
