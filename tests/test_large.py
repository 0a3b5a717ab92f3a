"""The large-area planner: valid plans, valid bounds, battery, blocked cells, mixed fleets."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem
from sarplan.solvers import SolverOptions, solve
from sarplan.solvers.bounds import lower_bound
from sarplan.solvers.large import exact_is_practical, solve_large
from sarplan.types import Status
from sarplan.validate import validate_plan

FAST = SolverOptions(time_limit_s=5.0)


def _problem(n, k, battery_J=None, err=75, fleet=None, horizon=None, moves="physical", blocked=None, **spec):
    ov = {"max_speed_mps": 1.0}
    if battery_J is not None:
        ov["battery_J"] = battery_J
    data = {
        "area": {"width_m": 10 * n, "height_m": 10 * n}, "err_percent": err, "timing": "epochs", "trt_epochs": 2000, "tfs": k,
        "fleet": fleet or [{"profile": "wheeled", "overrides": ov}], "battery": {"reserve_percent": 0},
        "conventions": {"moves": moves}, **spec,
    }
    m = parse_mission(data)
    g, _ = build_grid(m)
    if blocked is not None:
        b = np.zeros((g.rows, g.cols), dtype=bool)
        for r, c in blocked:
            b[r, c] = True
        g = replace(g, blocked=b)
    return build_problem(m, k, g, horizon_epochs=horizon or int(err / 100 * n * n / k * 2.5) + 40)


def _check(problem, out):
    assert out.plan is not None, out.reason
    rep = validate_plan(problem, out.plan)
    assert rep.ok, rep.errors[:5]
    assert out.lower_bound_epochs is not None and out.lower_bound_epochs <= out.plan.mission_epochs
    assert (out.status is Status.OPTIMAL) == (out.plan.mission_epochs == out.lower_bound_epochs)
    return out.plan


@pytest.mark.parametrize("k", [1, 3, 10])
def test_plans_validate_on_a_large_flat_area(k):
    p = _problem(30, k, battery_J=1e8)
    out = solve_large(p, FAST)
    plan = _check(p, out)
    assert plan.mission_epochs <= 1.1 * out.lower_bound_epochs + 3


def test_bound_never_above_what_the_exact_solver_proves():
    for k, moves in ((1, "physical"), (2, "physical"), (3, "paper")):
        p = _problem(6, k, battery_J=1e8, moves=moves, horizon=40)
        exact = solve(p, SolverOptions(time_limit_s=20))
        assert exact.status is Status.OPTIMAL
        large = solve_large(p, FAST)
        _check(p, large)
        assert large.lower_bound_epochs <= exact.plan.mission_epochs <= large.plan.mission_epochs


def test_battery_binding_changes_the_answer():
    ample = _problem(20, 4, battery_J=1e8)
    out_a = solve_large(ample, FAST)
    _check(ample, out_a)
    # a battery 4 % above a perfect plan's need: wasteful moves and far cells no longer fit
    c = next(iter(ample.costs.values()))
    lb = lower_bound(ample).lower_bound_epochs
    per = -(-ample.required_cells // 4)
    ex = np.sort(c.explore_J[ample.grid.explorable])[: ample.required_cells].sum() / 4
    tight_J = 1.04 * (lb * c.base_epoch_J + per * 74.0 + ex)
    tight = _problem(20, 4, battery_J=tight_J)
    assert not validate_plan(tight, out_a.plan).ok  # the ample plan does not fit these batteries
    out_t = solve_large(tight, FAST)
    plan = _check(tight, out_t)
    for route, robot in zip(plan.routes, tight.robots):
        assert route.battery_J.min() >= robot.reserve_J - 1e-6
    # at a third of that battery ERR is out of reach and the bound says so
    weak = _problem(20, 4, battery_J=tight_J / 3)
    out_w = solve_large(weak, FAST)
    assert out_w.status is Status.INFEASIBLE and out_w.plan is None
    assert "battery" in out_w.reason


def test_infeasible_for_battery_gets_a_reason_not_a_crash():
    p = _problem(50, 2)  # two 72 kJ wheeled robots cannot explore 75 % of 2,500 cells
    out = solve_large(p, FAST)
    assert out.status is Status.INFEASIBLE
    assert out.reason.startswith("battery")


def test_blocked_cells_are_avoided_and_not_counted():
    # two walls with gaps at opposite ends: ERR needs cells east of the second wall, so the
    # robots (starting in the south-west corner) must pass both wall ends
    wall = [(r, 10) for r in range(0, 18)] + [(r, 5) for r in range(4, 20)]
    p = _problem(20, 3, battery_J=1e8, blocked=wall)
    assert p.n_explorable == 400 - len(set(wall))
    assert p.required_cells > 20 * 10 - 18 - 16  # more than the cells west of the second wall
    out = solve_large(p, FAST)
    plan = _check(p, out)
    blocked = p.grid.blocked
    cols = p.grid.cols
    east = 0
    for route in plan.routes:
        for leg in route.legs:
            (r0, c0), (r1, c1) = divmod(leg.src, cols), divmod(leg.dst, cols)
            assert not blocked[r1, c1] and max(abs(r1 - r0), abs(c1 - c0)) <= 1
            if r0 != r1 and c0 != c1:  # a diagonal cuts no blocked corner
                assert not blocked[r0, c1] and not blocked[r1, c0], (leg.src, leg.dst)
            east += leg.explores and c1 > 10
    assert east > 0


def test_heterogeneous_fleet_with_other_starts_and_profiles():
    fleet = [
        {"profile": "wheeled", "count": 2, "overrides": {"max_speed_mps": 1.0, "battery_J": 1e7}},
        {"profile": "quadruped", "count": 1, "speed_mps": 0.7, "start": {"cell": [19, 19]},
         "overrides": {"battery_J": 1e8}},
        {"profile": "wheeled", "count": 1, "speed_mps": 0.4, "start": {"cell": [0, 19]},
         "overrides": {"battery_J": 1e7}},
    ]
    p = _problem(20, 4, fleet=fleet, horizon=300)
    assert len(p.costs) == 3 and len({r.start_cell for r in p.robots}) == 3
    out = solve_large(p, FAST)
    plan = _check(p, out)
    assert all(any(leg.explores for leg in r.legs) for r in plan.routes)


def test_progress_reports_the_search():
    """(elapsed, incumbent, bound): elapsed grows, the incumbent only improves and ends as the plan.

    Ten robots: the local search after the multi-start improves the plan here, so its
    progress lines count too."""
    p = _problem(30, 10, battery_J=1e8)
    seen = []
    t0 = time.perf_counter()
    out = solve_large(p, SolverOptions(time_limit_s=5.0), progress=lambda *a: seen.append(a))
    wall = time.perf_counter() - t0
    plan = _check(p, out)
    assert seen and all(len(a) == 3 for a in seen)
    elapsed = [a[0] for a in seen]
    assert elapsed == sorted(elapsed) and 0 <= elapsed[0] and elapsed[-1] <= wall
    assert {a[2] for a in seen} == {out.lower_bound_epochs}
    incumbents = [a[1] for a in seen if a[1] is not None]
    assert incumbents == sorted(incumbents, reverse=True) and incumbents[-1] == plan.mission_epochs
    assert min(incumbents) >= out.lower_bound_epochs


def test_exact_is_practical_picks_small_problems():
    assert exact_is_practical(_problem(5, 3, horizon=20))
    assert not exact_is_practical(_problem(50, 10, battery_J=1e8))


def _hilly(p, seed=0, relief=3.0):
    """The same problem on a random hilly surface: motion energies and epochs from real slopes."""

    rng = np.random.default_rng(seed)
    return rng.uniform(0, relief, (p.grid.rows, p.grid.cols))


@pytest.mark.parametrize("case", ["blocked", "battery", "start-explored"])
def test_strengthened_bound_never_above_the_exact_optimum(case):
    """Potential-priced energy bounds, fleet time and slot fan-out: never above the MILP optimum."""
    n, k = 5, 2
    if case == "blocked":
        p = _problem(n, k, battery_J=1e8, horizon=40, blocked=[(1, 1), (1, 2), (1, 3), (3, 1), (3, 2), (3, 3)])
    elif case == "start-explored":
        p = _problem(n, k, battery_J=1e8, horizon=40, conventions={"moves": "physical", "start_explored": True})
    else:
        p = _problem(n, k, battery_J=1e8, horizon=40)
        # a battery that binds: a little more than the base energy of the time bound plus the cells
        c = next(iter(p.costs.values()))
        lb_t = lower_bound(p).lower_bound_epochs
        cells = np.sort(c.explore_J[p.grid.explorable])[: p.required_cells].sum() / k
        moving = c.src != c.dst
        per = -(-p.required_cells // k)
        B = 1.02 * (lb_t * c.base_epoch_J + cells + per * float(np.median(c.energy_J[moving])))
        p = replace(p, robots=tuple(replace(r, battery_J=B) for r in p.robots))
    lb = lower_bound(p)
    exact = solve(p, SolverOptions(method="milp", time_limit_s=20))
    assert exact.status is Status.OPTIMAL, exact.reason  # every case has a plan: the comparison runs
    # the bound must not exceed the optimum, nor call it infeasible
    assert lb.lower_bound_epochs is not None and lb.lower_bound_epochs <= exact.plan.mission_epochs


def test_potential_bound_proves_the_eixample_battery_case():
    """A DSM street network with 10 % reserve: 6 wheeled robots cannot meet ERR 60 % (battery)."""
    from pathlib import Path

    from sarplan.io import load_yaml
    from sarplan.mission import parse_mission
    from sarplan.problem import fleet_costs

    path = Path(__file__).resolve().parents[1] / "examples" / "eixample-500m-wheeled.yaml"
    data = {**load_yaml(path, "mission file"), "timing": "epochs", "trt_epochs": 400}
    del data["trt_s"]
    m = parse_mission(data, str(path), path.parent)
    g, _ = build_grid(m)
    costs = fleet_costs(m, g)
    out = lower_bound(build_problem(m, 6, g, costs, horizon_epochs=m.trt_epochs))
    assert out.lower_bound_epochs is None and out.reason.startswith("battery")
    assert lower_bound(build_problem(m, 7, g, costs, horizon_epochs=m.trt_epochs)).lower_bound_epochs is not None


def test_no_plan_yet_keeps_trying_until_the_time_limit():
    """Without a valid plan the search does not give up early, and says why it failed."""
    ample = _problem(20, 4, battery_J=1e8)
    c = next(iter(ample.costs.values()))
    lb = lower_bound(ample).lower_bound_epochs
    per = -(-ample.required_cells // 4)
    ex = np.sort(c.explore_J[ample.grid.explorable])[: ample.required_cells].sum() / 4
    # just above what the bound allows, far below what walks need: no plan, but not provable
    B = 1.0 * (lb * c.base_epoch_J + per * 74.0 + ex)
    p = replace(ample, robots=tuple(replace(r, battery_J=B) for r in ample.robots))
    assert lower_bound(p).lower_bound_epochs is not None  # the bound cannot prove it (2 % less and it does)
    t0 = time.perf_counter()
    out = solve_large(p, SolverOptions(time_limit_s=2.0))
    wall = time.perf_counter() - t0
    assert out.status is Status.TIME_LIMIT and out.plan is None, out.status
    assert 1.8 <= wall < 2.0 + 2.0  # it uses the time it has, and stops by the wall clock
    assert "battery" in out.reason and out.lower_bound_epochs == lb


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_energy_bound_admits_a_plan_with_exactly_its_own_battery(seed):
    """Hilly terrain (downhill moves cost no motion energy), blocked cells: a plan's own energy suffices.

    Every robot gets exactly the energy its route spends: the plan stays valid, so the
    bound (potential-priced cells, fleet and per robot) must allow its mission time.
    """
    m = parse_mission({
        "area": {"width_m": 120, "height_m": 120}, "err_percent": 75, "timing": "epochs", "trt_epochs": 2000, "tfs": 3,
        "fleet": [{"profile": "wheeled", "overrides": {"max_speed_mps": 1.0, "battery_J": 1e8}}],
        "battery": {"reserve_percent": 0}, "conventions": {"moves": "physical"},
    })
    g, _ = build_grid(m)
    rng = np.random.default_rng(seed)
    blocked = np.zeros((g.rows, g.cols), dtype=bool)
    blocked[rng.integers(1, g.rows, 8), rng.integers(1, g.cols, 8)] = True
    g = replace(g, elevation_m=rng.uniform(0, 4.0, (g.rows, g.cols)), elevation_fine_m=None, samples_per_cell=1,
                blocked=blocked)
    p = build_problem(m, 3, g, horizon_epochs=200)
    c = next(iter(p.costs.values()))
    assert float(c.energy_J[c.src != c.dst].min()) == 0.0  # some downhill moves are free
    out = solve_large(p, FAST)
    plan = _check(p, out)
    own = replace(p, robots=tuple(replace(r, battery_J=route.energy_J + 1e-6) for r, route in zip(p.robots, plan.routes)))
    from sarplan.solvers.timeline import assemble_plan

    raw = [[(leg.src, leg.dst, leg.epochs) for leg in r.legs] for r in plan.routes]
    again = assemble_plan(own, raw, plan.info, trim=False)
    assert again.mission_epochs == plan.mission_epochs and validate_plan(own, again).ok
    lb = lower_bound(own)
    assert lb.lower_bound_epochs is not None and lb.lower_bound_epochs <= plan.mission_epochs
