"""Fine-grid cycles of the large-area planner (``factor``): walks over partly blocked mega-cells."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sarplan.grid import build_grid, random_blocks
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions
from sarplan.solvers.large import solve_large
from sarplan.solvers.large.factor import region_cycles, walk_path
from sarplan.solvers.large.graph import arc_table
from sarplan.solvers.large.stc import region_sequence, walk_cycle, walk_steps
from sarplan.validate import validate_plan


def _problem(n, starts, blocked):
    """Flat n x n, one wheeled robot per start, start cells explored at epoch 0, physical moves."""
    fleet = [{"profile": "wheeled", "count": 1, "start": {"cell": list(s)}, "overrides": {"max_speed_mps": 1.0}}
             for s in starts]
    m = parse_mission({
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": 100, "timing": "epochs", "trt_epochs": 5000,
        "tfs": len(starts), "fleet": fleet, "battery": {"reserve_percent": 0},
        "conventions": {"moves": "physical", "start_explored": True},
    })
    g, _ = build_grid(m)
    return build_problem(m, len(starts), replace(g, blocked=blocked))


def _cycles(p, mask, start):
    table = arc_table(p.costs[p.robots[0].profile], p.grid.n_cells, p.grid.cols)
    return region_cycles(p.grid.rows, p.grid.cols, mask, table, start, np.random.default_rng(0))


def _four_adjacent(a, b, cols):
    return abs(a - b) == cols or (abs(a - b) == 1 and a // cols == b // cols)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_region_cycles_are_cycles_of_grid_neighbours_and_one_path_from_the_start(seed):
    """On a 16 x 16 grid with 10 % of its cells blocked in random blocks: every labelled piece is a cycle
    (or, for the start's, a path from the start) of 4-neighbours inside the region, each cell on one piece."""
    n = 16
    blocked = random_blocks(n, np.random.default_rng(seed), 0.1)
    free = np.flatnonzero(~blocked.reshape(-1))
    start = int(free[0])
    p = _problem(n, [divmod(start, n)], blocked)
    mask = ~blocked.reshape(-1)
    nb, comp = _cycles(p, mask, start)
    assert comp[start] > 0
    seen = np.zeros(n * n, dtype=bool)
    for label in range(1, comp.max() + 1):
        cells = np.flatnonzero(comp == label)
        first = start if label == comp[start] else int(cells[0])
        seq = walk_path(nb, first) if label == comp[start] else walk_cycle(nb, first)
        assert sorted(seq) == cells.tolist()  # the piece visits each of its cells once
        closing = [] if label == comp[start] else [(seq[-1], seq[0])]
        assert all(_four_adjacent(a, b, n) for a, b in list(zip(seq, seq[1:])) + closing)
        seen[cells] = True
    assert mask[seen].all()
    assert (mask & ~seen).sum() <= 0.05 * mask.sum()  # nearly every cell on a piece


def test_a_region_with_lone_cells_is_walked_without_a_lost_move():
    """6 x 6 cells, (0, 2) and (4, 1) blocked: two mega-cells keep three of their four cells, which the
    spanning-tree cycles of the full mega-cells leave to be woven in one by one (36 moves: 3 lost); the
    fine-grid cycles take them in: one move per cell."""
    n = 6
    blocked = np.zeros((n, n), dtype=bool)
    blocked[0, 2] = blocked[4, 1] = True
    p = _problem(n, [(0, 0)], blocked)
    owner = np.where(blocked.reshape(-1), -1, 0)
    for rng in [None] + [np.random.default_rng(seed) for seed in range(6)]:  # any tie-breaks
        seq = region_sequence(p, owner, 0, rng)
        assert sorted(seq) == sorted(set(np.flatnonzero(owner == 0).tolist()) - {0})
        assert walk_steps(p, 0, seq) == len(seq)  # 33 cells after the start, 33 moves


def test_obstacle_instance_under_a_deterministic_work_budget_reaches_the_bound():
    """20 x 20 cells, 10 % blocked, 4 robots apart, two candidates (work_limit: the same plan on any machine):
    89 moves, the bound (91 when partly blocked mega-cells were woven in cell by cell)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from darp_compare import instance

    p, _, _ = instance(20, 4, "distinct", True)
    out = solve_large(p, SolverOptions(time_limit_s=120.0, work_limit=2))
    assert out.plan is not None and validate_plan(p, out.plan).ok
    assert out.lower_bound_epochs == 89
    assert out.plan.mission_epochs <= 89, out.plan.mission_epochs
