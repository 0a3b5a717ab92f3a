"""Dead ends in the spanning-tree coverage walks: a walk ends in its region's dead end instead of walking back out."""

from __future__ import annotations

import numpy as np
import pytest

from sarplan.solvers.large.darp import mega_layout
from sarplan.solvers.large.stc import _Rotated, _Weaver, region_sequence, stc_cycle
from test_large_partition import _moves, _problem_rect

SEEDS = range(4)  # spanning trees and walking directions


def _dead_end_block():
    """A 4 x 6 open block with a one-cell-wide dead end of 3 cells leaving it downwards (column 2)."""
    blocked = np.ones((7, 6), bool)
    blocked[:4, :] = False
    blocked[4:, 2] = False
    return blocked, (6, 2)


def _side_corridor():
    """A 6 x 6 open block with a one-cell-wide corridor of 4 cells leaving its side (row 2)."""
    blocked = np.ones((6, 10), bool)
    blocked[:, :6] = False
    blocked[2, 6:] = False
    return blocked, (2, 9)


@pytest.mark.parametrize("layout", [_dead_end_block, _side_corridor])
def test_walk_ends_in_the_dead_end(layout):
    """One robot in the corner of a block with a dead end: every walk ends at the dead end's tip (it used to walk
    in and back out, two moves per cell of the dead end), and the best of them takes one move per cell."""
    blocked, tip = layout()
    rows, cols = blocked.shape
    p = _problem_rect(rows, cols, [(0, 0)], blocked)
    owner = np.where(p.grid.explorable, 0, -1)
    cells = set(np.flatnonzero(owner == 0).tolist()) - {p.robots[0].start_cell}
    moves = []
    for seed in SEEDS:
        seq = region_sequence(p, owner, 0, np.random.default_rng(seed))
        assert sorted(seq) == sorted(cells)  # every cell once
        assert divmod(seq[-1], cols) == tip, (seed, divmod(seq[-1], cols))
        moves.append(_moves(p, 0, seq))
    assert min(moves) == len(cells), moves


def test_rotation_keeps_the_walk_and_moves_its_end():
    """A Posa rotation of a walk on a 3 x 3 grid: the same cells, every step between neighbours, the start first,
    the same length, a new end."""
    p = _problem_rect(3, 3, [(0, 0)], np.zeros((3, 3), bool))
    R, C, _ = mega_layout(3, 3)
    weaver = _Weaver(p, p.robots[0], stc_cycle(3, 3, np.zeros(R * C, bool)), np.zeros(9, dtype=np.int64),
                     np.ones(9, dtype=bool), False)
    path = [0, 1, 2, 5, 4, 3, 6, 7, 8]  # a snake; its end 8 is beside 5
    out = [(walk.cells(), cost) for walk, _, cost in weaver._rotations(_Rotated(path, 9), 1, weaver._cost(path))]
    assert out, "the end 8 is beside 5: one rotation"
    for new, cost in out:
        assert new[0] == 0 and sorted(new) == list(range(9)) and new[-1] != 8
        assert cost == weaver._cost(new) == 8.0
        assert all(abs(a - b) in (1, 3) for a, b in zip(new, new[1:]))
    assert [0, 1, 2, 5, 8, 7, 6, 3, 4] in [new for new, _ in out]


def test_rotated_walk_finds_cells_and_positions_after_many_rotations():
    """A walk kept as its rotations' pivots: every cell's position and every position's cell as in the walk
    rotated in full."""
    rng = np.random.default_rng(0)
    base = rng.permutation(40).tolist()
    walk = _Rotated(base, 40)
    for _ in range(12):
        walk = walk.rotate(int(rng.integers(0, 38)))
        cells = walk.cells()
        assert sorted(cells) == list(range(40))
        assert [walk.at(p) for p in range(40)] == cells
        assert [walk.pos(c) for c in cells] == list(range(40))

