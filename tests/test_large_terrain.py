"""The large-area planner on real terrain at a small size: Eixample slopes and buildings,
batteries, continuous timing; a deterministic work budget gives the same valid plan twice,
the bound's windowed evaluation finds the epoch the whole horizon does, and the DARP
candidates are left out beyond their practical size."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

import sarplan.solvers.large as large
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.bounds import coverage_upper_bound, lower_bound
from sarplan.validate import validate_plan

ROOT = Path(__file__).resolve().parents[1]
CELL_M = 4.0


def _eixample(n: int, k: int, battery_J: float | None = None, seed: int = 0):
    """n x n cells of 4 m in the Eixample, k wheeled robots at distinct street cells, ERR 40 %."""
    ov = {"max_speed_mps": 1.0}
    if battery_J is not None:
        ov["battery_J"] = battery_J
    spec = {
        "area": {"width_m": n * CELL_M, "height_m": n * CELL_M, "centre": {"lat": 41.3838, "lon": 2.1547},
                 "cell_size_m": CELL_M},
        "terrain": {"dem": "data/barcelona_dem_1arcsec.tif", "osm": "data/barcelona_eixample_2012.osm",
                    "allow_partial_osm": True},
        "timing": "continuous", "speed_mps": 1.0, "err_percent": 40, "tfs": k, "trt_s": 2.0 * n * n / k,
        "planning_step_s": CELL_M / 50, "fleet": [{"profile": "wheeled", "overrides": ov}],
        "battery": {"reserve_percent": 10}, "conventions": {"err_of": "reachable"},
    }
    g, _ = build_grid(parse_mission(spec, base_dir=ROOT))
    lab, _ = ndimage.label(~g.blocked)
    free = np.argwhere(lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1)
    starts = free[np.random.default_rng(seed).choice(len(free), k, replace=False)]
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": [int(r), int(c)]}, "overrides": ov}
             for r, c in starts]
    return build_problem(parse_mission({**spec, "fleet": fleet}, base_dir=ROOT), k, g)


@pytest.fixture(scope="module")
def terrain():
    return _eixample(24, 3)


def _legs(plan):
    return [[(leg.start_epoch, leg.src, leg.dst, leg.epochs, leg.explores) for leg in r.legs] for r in plan.routes]


@pytest.mark.parametrize("darp", [True, False])
def test_terrain_plan_is_valid_and_repeats_under_a_work_budget(terrain, darp, monkeypatch):
    if not darp:  # the walks alone (their tie-break noise comes from the seeded generator)
        monkeypatch.setattr(large, "DARP_MAX_CELL_ROBOTS", 0)
    opts = SolverOptions(time_limit_s=300.0, work_limit=12)
    first = large.solve_large(terrain, opts)
    second = large.solve_large(terrain, opts)
    assert first.plan is not None, first.reason
    rep = validate_plan(terrain, first.plan)
    assert rep.ok, rep.errors[:3]
    assert first.lower_bound_epochs <= first.plan.mission_epochs
    assert _legs(first.plan) == _legs(second.plan)
    assert first.plan.mission_epochs == second.plan.mission_epochs


@pytest.mark.parametrize("battery_J", [None, 3_500.0, 2_500.0])
def test_windowed_bound_finds_the_epoch_of_the_whole_horizon(battery_J, monkeypatch):
    # without the path-cover time term, which on this instance reaches the epoch the batteries allow
    import sarplan.solvers.path_cover_bound as path_cover_bound

    monkeypatch.setattr(path_cover_bound, "path_cover_capacity", lambda *a, **kw: None)
    p = _eixample(24, 3, battery_J=battery_J)
    need = p.required_cells
    whole = np.flatnonzero(coverage_upper_bound(p, p.horizon_epochs) >= need)
    time_only = np.flatnonzero(coverage_upper_bound(p, p.horizon_epochs, battery=False) >= need)
    bound = lower_bound(p)
    if battery_J == 2_500.0:  # these batteries cannot pay for ERR at any epoch the time terms allow
        assert whole.size == 0 and bound.lower_bound_epochs is None and "battery" in bound.reason
        return
    assert bound.lower_bound_epochs == int(whole[0])
    if battery_J is not None:  # the batteries bind here: the battery terms decide the bound
        assert bound.lower_bound_epochs > int(time_only[0])


def test_darp_candidates_are_left_out_beyond_their_size(terrain, monkeypatch):
    calls = []
    real = large.darp_stc_routes

    def counted(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(large, "darp_stc_routes", counted)
    opts = SolverOptions(time_limit_s=300.0, work_limit=3)
    large.solve_large(terrain, opts)
    assert calls  # small enough: the DARP candidates run first
    calls.clear()
    monkeypatch.setattr(large, "DARP_MAX_CELL_ROBOTS", terrain.grid.n_cells * len(terrain.robots) - 1)
    out = large.solve_large(terrain, opts)
    assert not calls and out.plan is not None


def test_spanning_tree_cycle_on_a_grid_past_int32_cell_pairs():
    # 256 x 256 cells: cell-pair keys pass 2**31 (scipy's tree indices are int32)
    from sarplan.solvers.large.darp import mega_layout
    from sarplan.solvers.large.stc import stc_cycle, walk_cycle

    R, C, _ = mega_layout(256, 256)
    nb = stc_cycle(256, 256, np.ones(R * C, dtype=bool), np.random.default_rng(0))
    assert len(set(walk_cycle(nb, 0))) == 256 * 256


def test_region_fields_are_exact_where_the_walk_reads_them(terrain, monkeypatch):
    import sarplan.solvers.large.walker as walker
    from sarplan.solvers.large.graph import epochs_field
    from sarplan.solvers.large.partition import capacities, partition, robot_fields, target_cells
    from sarplan.solvers.large.walker import _region_fields

    monkeypatch.setattr(walker, "REGION_REACH", 1)  # a search from one quickest move: the doubling is exercised
    p = terrain
    f = robot_fields(p)
    owner = partition(p, f, target_cells(p, f, 0.0), capacities(p, p.horizon_epochs, f))
    k = len(p.robots)
    # own regions, each robot given its neighbour's (so it starts outside), and one shared region
    for reg in (list(range(k)), [(i + 1) % k for i in range(k)], [0] * k):
        own = owner if reg[1] else np.where(owner >= 0, 0, -1)
        got = _region_fields(p, own, reg, p.horizon_epochs)
        for i, r in enumerate(p.robots):
            full = epochs_field(p.costs[r.profile], p.grid.n_cells, np.flatnonzero(own == reg[i]), reverse=True)
            g = np.asarray(got[i])
            assert np.isfinite(g[r.start_cell])
            assert np.array_equal(g[np.isfinite(g)], full[np.isfinite(g)])
            assert np.all(g[np.isfinite(full) & ~np.isfinite(g)] == np.inf)
            assert np.all(full[~np.isfinite(g)] > g[r.start_cell])  # cut off only beyond where it starts


# --- walks on sloped ground: every candidate by reduced travel times (issue 14) ---

SLOPED_SEEDS = range(4)  # start layouts of the 32 x 32-cell, 4-robot Eixample patch


def test_every_walk_on_sloped_ground_goes_by_reduced_times_and_ends_sooner(monkeypatch):
    problems = [_eixample(32, 4, seed=s) for s in SLOPED_SEEDS]
    real = large.walk
    descents: list[float] = []

    def recorded(*a, **kw):
        descents.append(a[12])  # walker.walk's ``descent``
        return real(*a, **kw)

    monkeypatch.setattr(large, "walk", recorded)
    total, reduced = {}, large.DESCENT
    for descent in (reduced, 0.0):
        monkeypatch.setattr(large, "DESCENT", descent)
        descents.clear()
        total[descent] = 0
        for p in problems:
            out = large.solve_large(p, SolverOptions(time_limit_s=300.0, work_limit=12))
            assert out.plan is not None, out.reason
            assert validate_plan(p, out.plan).ok
            total[descent] += out.plan.mission_epochs
        assert descents and all(d == descent for d in descents)  # every walk candidate, not some
    # measured: 6,368 steps against 6,604 with plain travel times (one layout of four is worse)
    assert total[reduced] < 0.98 * total[0.0]
