"""DARP-method partition and spanning-tree coverage walks of the large-area planner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from sarplan.grid import build_grid, random_blocks
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.large import solve_large
from sarplan.solvers.large.darp import darp_regions, mega_layout
from sarplan.solvers.large.partition import robot_fields, target_cells
from sarplan.solvers.large.stc import darp_stc_routes, region_sequence, stc_cycle, walk_cycle
from sarplan.solvers.timeline import assemble_plan
from sarplan.types import SolveInfo, Status
from sarplan.validate import validate_plan

FOUR = [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
UNIT = 4  # fine cells of a mega-cell: the balance is exact up to one mega-cell


def _problem(n, starts, blocked=None, err=100, battery_J=1e9, charges=None):
    """Flat n x n, one wheeled robot per start, start cells explored at epoch 0, physical moves."""
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)},
              "overrides": {"max_speed_mps": 1.0, "battery_J": battery_J * (charges[i] if charges else 1.0)}}
             for i, s in enumerate(starts)]
    m = parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": err, "timing": "epochs", "trt_epochs": 5000,
        "tfs": len(starts), "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": "physical", "start_explored": True},
    })
    g, _ = build_grid(m)
    if blocked is not None:
        g = replace(g, blocked=blocked)
    need = int(g.explorable.sum())
    return build_problem(m, len(starts), g, horizon_epochs=int(need / len(starts) * 2.5) + 60)


def _distinct(n, k, seed=0, blocked=None):
    rng = np.random.default_rng(seed)
    free = np.argwhere(~blocked) if blocked is not None else np.argwhere(np.ones((n, n), bool))
    return [tuple(int(x) for x in free[i]) for i in rng.choice(len(free), k, replace=False)]


def _obstacles(n, seed=0, share=0.1):
    return random_blocks(n, np.random.default_rng(seed), share)


def _regions(p, capacity=None):
    f = robot_fields(p)
    target = target_cells(p, f, 0.0)
    cap = np.ones(len(p.robots)) if capacity is None else np.asarray(capacity, float)
    return f, target, darp_regions(p, f.epochs_from, target, cap, rng=np.random.default_rng(0))


@pytest.mark.parametrize("case", ["distinct", "obstacles", "capacities", "shared start"])
def test_regions_connected_owned_once_and_balanced(case):
    n, k = 20, 6
    blocked = _obstacles(n) if case == "obstacles" else None
    starts = [(0, 0)] * k if case == "shared start" else _distinct(n, k, 1, blocked)
    p = _problem(n, starts, blocked)
    cap = [1, 1, 2, 2, 3, 3] if case == "capacities" else None
    f, target, reg = _regions(p, cap)
    # every target cell has exactly one owner (a robot), nothing else is owned
    assert (reg.owner[target] >= 0).all() and (reg.owner[~target] == -1).all()
    assert reg.owner.max() < k
    # each region is one 4-connected set of mega-cells holding the robot's seed
    R, C, _ = mega_layout(p.grid.rows, p.grid.cols)
    for r in range(k):
        lab, count = ndimage.label(reg.unit_owner == r, structure=FOUR)
        assert count == 1, (r, count)
        assert reg.unit_owner.flat[reg.seeds[r]] == r
    # balanced: within one mega-cell (plus what the obstacles' partial mega-cells hold) of the capacity share
    want = np.asarray(cap or [1] * k, float)
    share = want / want.sum() * target.sum()
    held = np.bincount(reg.owner[target], minlength=k)
    tol = UNIT + (UNIT if case == "obstacles" else 0)
    if case == "shared start":  # seeds spread around the shared start: the home robot is hemmed in (docs)
        tol = 0.8 * share.max()
    assert np.abs(held - share).max() <= tol, (held, share)


def test_stc_cycle_is_one_hamiltonian_cycle_of_the_full_mega_cells():
    rng = np.random.default_rng(3)
    rows, cols = 14, 18
    R, C, _ = mega_layout(rows, cols)
    for _ in range(5):
        full = rng.random((R, C)) < 0.7
        lab, _ = ndimage.label(full, structure=FOUR)
        full = lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1  # one connected set
        nb = stc_cycle(rows, cols, full.reshape(-1), rng)
        cells = np.flatnonzero(nb[:, 0] >= 0)
        assert cells.size == 4 * full.sum()
        seq = walk_cycle(nb, int(cells[0]))
        assert sorted(seq) == sorted(cells.tolist())  # every fine cell once, one cycle
        ring = seq + seq[:1]
        for a, b in zip(ring, ring[1:]):  # straight steps only
            (ra, ca), (rb, cb) = divmod(a, cols), divmod(b, cols)
            assert abs(ra - rb) + abs(ca - cb) == 1, (a, b)


@pytest.mark.parametrize("case", ["flat", "obstacles", "odd"])
def test_stc_walk_covers_its_region(case):
    n = 21 if case == "odd" else 20
    blocked = _obstacles(n, 2) if case == "obstacles" else None
    p = _problem(n, _distinct(n, 4, 2, blocked), blocked)
    f, target, reg = _regions(p)
    for r, robot in enumerate(p.robots):
        seq = region_sequence(p, reg.owner, r, f.epochs_from[r], np.random.default_rng(r))
        region = set(np.flatnonzero(reg.owner == r).tolist()) - {robot.start_cell}
        assert len(seq) == len(set(seq)) and set(seq) == region
        if case == "flat":  # even grid, no obstacles: the walk loses nothing (one straight move per cell)
            steps = [seq[0]] + seq
            cols = p.grid.cols
            moves = sum(abs(divmod(a, cols)[0] - divmod(b, cols)[0]) + abs(divmod(a, cols)[1] - divmod(b, cols)[1])
                        for a, b in zip([robot.start_cell] + seq, seq))
            assert moves <= len(steps) + 2 * UNIT, (moves, len(seq))


@pytest.mark.parametrize("case", ["distinct", "obstacles", "shared start", "battery"])
def test_darp_stc_plans_validate(case):
    n, k = 20, 5
    blocked = _obstacles(n, 4) if case == "obstacles" else None
    starts = [(0, 0)] * k if case == "shared start" else _distinct(n, k, 4, blocked)
    p = _problem(n, starts, blocked, err=90 if case == "battery" else 100,
                 battery_J=5e4 if case == "battery" else 1e9, charges=[1, 1, 1, 0.5, 0.5] if case == "battery" else None)
    f = robot_fields(p)
    owner, raw = darp_stc_routes(p, f.epochs_from, target_cells(p, f, 0.0), np.ones(k))
    plan = assemble_plan(p, raw, SolveInfo(Status.FEASIBLE, "test", None, 0.0))
    assert plan.meets_err
    if case != "battery":  # the battery is the planner's business (battery_ok); the routes must be well formed
        rep = validate_plan(p, plan)
        assert rep.ok, rep.errors[:3]
    out = solve_large(p, SolverOptions(time_limit_s=4.0))
    assert out.plan is not None, out.reason
    rep = validate_plan(p, out.plan)
    assert rep.ok, rep.errors[:3]


@pytest.mark.parametrize("seed", [0, 1])
def test_distinct_starts_20x20_within_2_percent_of_the_bound(seed):
    """DARP's home ground: 10 robots apart on 20 x 20 cells; DARP reaches the bound (39 moves)."""
    p = _problem(20, _distinct(20, 10, seed))
    out = solve_large(p, SolverOptions(time_limit_s=10.0))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.plan.mission_epochs <= out.lower_bound_epochs * 1.02, (out.plan.mission_epochs, out.lower_bound_epochs)
