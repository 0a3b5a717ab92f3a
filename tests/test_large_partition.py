"""DARP-method partition and spanning-tree coverage walks of the large-area planner."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from sarplan.grid import build_grid, random_blocks
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.large import solve_large
from sarplan.solvers.large.darp import balance, darp_regions, fan_out, fine_connected, mega_layout
from sarplan.solvers.large.polish import polish
from sarplan.solvers.large.partition import robot_fields, target_cells
from sarplan.solvers.large.stc import (RouteFinder, darp_stc_routes, region_sequence, sequence_legs, stc_cycle,
                                      _Weaver, walk_cycle, walk_steps)
from sarplan.solvers.timeline import assemble_plan, battery_ok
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
    return f, target, darp_regions(p, f.epochs_from, target, cap)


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
    tol = UNIT + (UNIT if case == "obstacles" else 0)  # shared starts too: sectors, then balanced transfers
    assert np.abs(held - share).max() <= tol, (held, share)
    # and one piece at cell level: no region's walk has to jump across blocked cells between its parts
    for r in range(k):
        _, count = ndimage.label((reg.owner == r).reshape(n, n), structure=FOUR)
        assert count == 1, (r, count)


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
        seq = region_sequence(p, reg.owner, r, np.random.default_rng(r))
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
    if case == "battery":  # routes cut where the battery runs out: paid for, ERR is the search's business
        assert battery_ok(p, plan)
    else:
        assert plan.meets_err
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


def test_fine_connected_gives_away_pieces_cut_off_by_blocked_cells():
    """Two mega-cells that touch only across blocked cells: the far piece goes to the region it touches."""
    # 4 x 6 fine cells; region 0 = columns 0-1 and the isolated cell (0, 3); region 1 = the rest
    owner = np.array([[0, 0, -1, 0, 1, 1],
                      [0, 0, -1, -1, 1, 1],
                      [0, 0, 1, 1, 1, 1],
                      [0, 0, 1, 1, 1, 1]]).reshape(-1)
    out = fine_connected(owner, 4, 6, [np.array([0]), np.array([5])]).reshape(4, 6)
    assert out[0, 3] == 1  # cut off from region 0's home piece, touching region 1
    assert (out[:, :2] == 0).all() and (out == -1).sum() == 3
    for r in (0, 1):
        assert ndimage.label(out == r, structure=FOUR)[1] == 1


def test_balance_reaches_the_shares_with_additive_offsets():
    """Three robots on a line of 30 unit-weight cells, shares 5 / 10 / 15: offsets move the borders."""
    pos = np.arange(30, dtype=float)
    seeds = np.array([0.0, 10.0, 29.0])
    cost = np.abs(pos[None, :] - seeds[:, None])
    a, _, worst = balance(cost, np.ones(30), np.array([5.0, 10.0, 15.0]), tolerance=0.5)
    assert worst <= 0.5 and np.bincount(a, minlength=3).tolist() == [5, 10, 15]
    for r in range(3):  # additive offsets keep each region one interval
        idx = np.flatnonzero(a == r)
        assert idx.max() - idx.min() + 1 == idx.size


def _moves(p, r, seq):
    legs = sequence_legs(p, r, seq, RouteFinder(p.costs[p.robots[r].profile], p.grid.n_cells))
    return sum(leg[2] for leg in legs)


def test_leftover_cells_in_pairs_and_split_components_are_woven_in_without_loss():
    """One robot on 10 x 8 cells whose first row is blocked and with a wall cutting the full mega-cells
    into two components joined only through partly blocked mega-cells: one move per cell, no jumps."""
    n_rows, n_cols = 10, 8
    blocked = np.zeros((n_rows, n_cols), bool)
    blocked[0, :] = True  # mega row 0 keeps one free row: pairs of leftover cells along the cycle below
    blocked[5, 2:] = True  # mega row 2 is partial: the full mega-cells above and below are two components
    p = _problem_rect(n_rows, n_cols, [(7, 3)], blocked)
    owner = np.where(p.grid.explorable, 0, -1)
    seq = region_sequence(p, owner, 0, np.random.default_rng(0))
    assert sorted(seq) == sorted(set(np.flatnonzero(owner == 0).tolist()) - {p.robots[0].start_cell})
    assert _moves(p, 0, seq) == len(seq)


def _problem_rect(rows, cols, starts, blocked):
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)},
              "overrides": {"max_speed_mps": 1.0, "battery_J": 1e9}} for s in starts]
    m = parse_mission({
        "area": {"width_m": 10 * cols, "height_m": 10 * rows}, "err_percent": 100, "timing": "epochs",
        "trt_epochs": 5000, "tfs": len(starts), "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": "physical", "start_explored": True},
    })
    g, _ = build_grid(m)
    g = replace(g, blocked=blocked)
    return build_problem(m, len(starts), g, horizon_epochs=int(g.explorable.sum()) * 3 + 60)


@pytest.mark.parametrize("seed", range(6))
def test_walks_in_obstacle_regions_lose_little(seed):
    """20 x 20 with 10 % blocks, 4 robots: every region walked in at most 15 % more moves than it has
    cells (the walks used to jump between pieces of a region: up to 50 % more). What is left: a lone
    leftover cell costs one extra move, a dead end behind a one-cell passage a walk back (docs)."""
    n = 20
    blocked = _obstacles(n, seed)
    p = _problem(n, _distinct(n, 4, seed, blocked), blocked)
    f, target, reg = _regions(p)
    for r in range(4):
        seq = region_sequence(p, reg.owner, r, np.random.default_rng(r))
        assert _moves(p, r, seq) <= 1.15 * len(seq) + 1, (r, _moves(p, r, seq), len(seq))


def test_100x100_runs_within_a_work_budget_near_the_bound():
    """100 x 100 cells, 10 % blocked, 4 robots apart, two candidates (work_limit): a valid plan within 5 %."""
    n = 100
    blocked = _obstacles(n, 0)
    p = _problem(n, _distinct(n, 4, 0, blocked), blocked)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.plan.mission_epochs <= 1.05 * out.lower_bound_epochs, (out.plan.mission_epochs, out.lower_bound_epochs)


def test_fan_out_sends_robots_of_a_shared_start_to_their_own_sectors_along_quickest_routes():
    """Four robots in the corner of an open 20 x 20 grid, the ring fan-out: each goes to a distinct cell of its
    own sector on one ring around the start, along a quickest route, the robots apart as soon as the grid has
    room (the opening, the default mode, is tested in test_corner_starts.py)."""
    p = _problem(20, [(0, 0)] * 4)
    f, target, reg = _regions(p)
    launches, owner = fan_out(p, f.epochs_from, reg.owner, "ring")
    cells = [ln.start for ln in launches]
    field = f.epochs_from[0]
    ring = field[launches[0].start]
    assert len(set(cells)) == 4 and (field[cells] == ring).all()  # distinct cells, one ring
    costs = p.costs[p.robots[0].profile]
    for r, ln in enumerate(launches):
        assert reg.owner[ln.start] == r and owner[ln.start] == r  # in its own sector, where its walk starts
        route = [p.robots[r].start_cell] + ln.prefix
        assert ln.prefix[-1] == ln.start
        assert sum(costs.epochs[costs.index[(a, b)]] for a, b in zip(route, route[1:])) == ring  # quickest
        assert (owner[ln.prefix[:-1]] == -1).all()  # explored on the way: in nobody's region
    for t in range(1, int(ring) + 1):  # fanned out: as many distinct cells at every step as the grid has there
        at = {ln.prefix[t - 1] for ln in launches}
        assert len(at) == min(4, int((f.epochs_from[0] == t).sum())), (t, at)


def test_polish_moves_detour_cells_to_walks_that_pass_them():
    """Two robots side by side on a 4 x 4 grid: robot 0 visits cell (0, 2) by a spur out of its column and back,
    robot 1's walk jumps over it; polish gives the cell to robot 1 (no extra move) and saves robot 0 two."""
    n = 4
    p = _problem_rect(n, n, [(0, 0), (1, 3)], np.zeros((n, n), bool))
    c = lambda r, k: r * n + k  # noqa: E731
    seqs = [[c(0, 1), c(0, 2), c(1, 1), c(1, 0), c(2, 0), c(2, 1), c(3, 1), c(3, 0)],
            [c(0, 3), c(1, 2), c(2, 2), c(2, 3), c(3, 3), c(3, 2)]]
    before = [walk_steps(p, i, s) for i, s in enumerate(seqs)]
    out = polish(p, seqs)
    after = [walk_steps(p, i, s) for i, s in enumerate(out)]
    assert sorted(out[0] + out[1]) == sorted(seqs[0] + seqs[1])  # the same cells, each once
    assert sum(after) <= sum(before) - 2 and max(after) <= max(before), (before, after)
    assert c(0, 2) in out[1]


@pytest.mark.parametrize("robots, bound, reached", [(6, 134, 135), (4, 202, 203)])
def test_obstacle_instance_within_a_deterministic_work_budget_stays_near_the_bound(robots, bound, reached):
    """30 x 30 cells, 10 % blocked, robots apart, two candidates (work_limit: the same plan on any machine):
    as near the bound as the DARP-method candidate with untangled and polished walks, ended in their dead
    ends, gets (6 robots: 135 moves against 134, 139 before the walks ended in dead ends; 4 robots: 203
    against 202, the colour term's bound (201 without it), 207 before)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    p, _, _ = instance(30, robots, "distinct", True)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs == bound
    assert out.plan.mission_epochs <= reached, out.plan.mission_epochs


def test_corner_start_within_a_deterministic_work_budget_stays_near_the_bound():
    """30 x 30 open cells, 4 robots sharing the corner, two candidates: the fanned-out DARP candidate gets within
    one move of the bound (227 against 226)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    p, _, _ = instance(30, 4, "corner", False)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.plan.mission_epochs <= out.lower_bound_epochs + 1, (out.plan.mission_epochs, out.lower_bound_epochs)


def test_untangle_reverses_the_part_of_a_walk_that_a_jump_leaves_behind():
    """A walk along a 1 x 6 strip that jumps ahead and walks back: reversing its tail removes the jump."""
    p = _problem_rect(1, 6, [(0, 0)], np.zeros((1, 6), bool))
    R, C, _ = mega_layout(1, 6)
    todo = np.ones(6, dtype=bool)
    weaver = _Weaver(p, p.robots[0], stc_cycle(1, 6, np.zeros(R * C, bool)), np.zeros(6, dtype=np.int64), todo, False)
    assert weaver._untangle([1, 2, 5, 4, 3]) == [1, 2, 3, 4, 5]  # 5 moves, not 7
