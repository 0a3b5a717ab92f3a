"""Costs: arcs, epochs per move mode, blocked cells, energy from slopes."""

from dataclasses import replace

import numpy as np
import pytest

from sarplan.costs import arc_costs
from sarplan.grid import flat_grid
from sarplan.profiles import G, load_profile

W = load_profile("wheeled").model_copy(update={"max_speed_mps": 1.0})


def test_arc_counts_and_epochs_by_mode():
    g = flat_grid(30, 30, 10)  # 3 x 3
    paper = arc_costs(g, W, 1.0, 10, "paper")
    phys = arc_costs(g, W, 1.0, 10, "physical")
    moves = (paper.src != paper.dst).sum()
    assert moves == 2 * (2 * 3 * 2 + 2 * 2 * 2)  # 12 orthogonal + 8 diagonal pairs, both ways
    assert (paper.src == paper.dst).sum() == 9
    assert set(paper.epochs.tolist()) == {1}
    diag = phys.length_m > 10.5
    assert set(phys.epochs[diag].tolist()) == {2}  # 14.1 m at 1 m/s in 10 s epochs
    assert set(phys.epochs[(phys.length_m > 0) & ~diag].tolist()) == {1}
    assert phys.energy_J[~diag & (phys.length_m > 0)] == pytest.approx(10 * 0.1 * 7.51 * G)


def test_blocked_cells_and_corner_cutting():
    g = flat_grid(30, 30, 10)
    blocked = np.zeros((3, 3), bool)
    blocked[1, 0] = True  # west middle
    g = replace(g, blocked=blocked)
    c = arc_costs(g, W, 1.0, 10)
    pairs = set(zip(c.src.tolist(), c.dst.tolist()))
    assert all(3 not in p for p in pairs)
    assert (0, 4) not in pairs  # diagonal (0,0)->(1,1) brushes the blocked (1,0)
    assert (0, 1) in pairs


def test_energy_follows_a_synthetic_slope():
    g = flat_grid(30, 30, 10)
    grade = 0.05  # elevation rises 5 m per 100 m northwards
    yy = (np.arange(3) + 0.5) * 10
    g = replace(g, elevation_m=np.repeat((grade * yy)[:, None], 3, axis=1))
    c = arc_costs(g, W, 1.0, 10)
    north = [a for a, (s, d) in enumerate(zip(c.src, c.dst)) if d - s == 3]
    south = [a for a, (s, d) in enumerate(zip(c.src, c.dst)) if d - s == -3]
    m = 7.51
    assert c.energy_J[north] == pytest.approx(m * G * (0.1 * 10 + 10 * grade), rel=1e-9)
    assert c.energy_J[south] == pytest.approx(m * G * (0.1 * 10 - 10 * grade), rel=1e-9)


def test_too_steep_arcs_are_impassable():
    g = flat_grid(30, 30, 10)
    yy = (np.arange(3) + 0.5) * 10
    g = replace(g, elevation_m=np.repeat((0.6 * yy)[:, None], 3, axis=1))  # 31 deg
    c = arc_costs(g, W, 1.0, 10)
    assert not any(abs(int(d) - int(s)) == 3 for s, d in zip(c.src, c.dst))
    assert any(abs(int(d) - int(s)) == 1 for s, d in zip(c.src, c.dst))  # east-west stays flat


def test_per_epoch_and_exploring_energy():
    c = arc_costs(flat_grid(30, 30, 10), W, 1.0, 10)
    assert c.base_epoch_J == pytest.approx((4.00 + 0.29) * 10)
    assert c.explore_J == pytest.approx(np.full(9, (12.00 + 4.95) * 10))
