"""The walker's reduced travel times on sloped ground (``walker.walk``'s ``descent``): a descent
is charged the climb it makes necessary later; on flat ground the walks are those of before."""

from __future__ import annotations

import random

import numpy as np

from sarplan.solvers.bounds import _profile_prices
from sarplan.solvers.large.graph import adjacency_cache
from sarplan.solvers.large.partition import capacities, partition, robot_fields, target_cells
from sarplan.solvers.large.walker import walk
from sarplan.solvers.timeline import assemble_plan
from sarplan.types import SolveInfo, Status

from test_bound_terrain import _tilted

STARTS = ([(0, 0), (4, 5)], [(2, 2)], [(0, 5), (4, 0), (2, 2)])


def _walks(p, descent: float):
    adj, fields, T = adjacency_cache(p), robot_fields(p), p.horizon_epochs
    owner = partition(p, fields, target_cells(p, fields, 1.0), capacities(p, T, fields))
    return walk(p, adj, owner, T, T, random.Random(0), 0.3, shared=True, descent=descent)


def _slower_entries(p, legs) -> float:
    """Steps of the exploring moves beyond their cells' quickest entries (bound durations)."""
    plan = assemble_plan(p, legs, SolveInfo(Status.FEASIBLE, "test", 0, 0.0))
    c = next(iter(p.costs.values()))
    quick = _profile_prices(p, c)[1]
    return sum(float(c.bound_durations[c.index[(g.src, g.dst)]] - quick[g.dst])
               for r in plan.routes for g in r.legs if g.explores and g.src != g.dst)


def test_reduced_times_enter_sloped_cells_more_quickly():
    plain = with_descent = 0.0
    for grade in (0.05, 0.1):
        for starts in STARTS:
            p = _tilted(starts, grade, width_m=80, height_m=60, timing="continuous")
            plain += _slower_entries(p, _walks(p, 0.0))
            with_descent += _slower_entries(p, _walks(p, 1.0))
    assert with_descent < 0.95 * plain  # measured: 2,351 steps against 2,706


def test_flat_ground_draws_the_candidates_as_before(monkeypatch):
    import sys
    from pathlib import Path

    import sarplan.solvers.large as large
    from sarplan.solvers import SolverOptions

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    p, _, _ = instance(20, 4, "corner", True)  # flat; the multi-start runs past its first candidates
    assert not np.any(p.grid.elevation_m)
    real = large.walk
    runs = []

    def recorded(*a, **kw):
        runs[-1].append((a[3], a[6], a[8], a[9], a[10], a[12]))  # T_plan, noise, order, shared, diagonal, descent
        return real(*a, **kw)

    monkeypatch.setattr(large, "walk", recorded)
    for descent in (large.DESCENT, 0.0):
        monkeypatch.setattr(large, "DESCENT", descent)
        runs.append([])
        large.solve_large(p, SolverOptions(time_limit_s=300, work_limit=20))
    assert len(runs[0]) > len(large._configs())  # past the first candidates: their parameters are drawn
    assert runs[0] == runs[1] and all(r[-1] == 0.0 for r in runs[0])
