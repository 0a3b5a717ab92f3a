"""Problem from any state: cells explored before, robots busy until a later step.

Planning from the middle of a mission is the ordinary planner on an ordinary problem: the
state lives in ``Problem.explored_before`` and ``RobotSpec.free_from`` and every solver, the
bound and the validator read it from there.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sarplan.solvers import SolverOptions, _exact_step, solve
from sarplan.solvers.bounds import coverage_upper_bound, lower_bound
from sarplan.solvers.budget import Budget
from sarplan.validate import validate_plan

from conftest import make_problem

DET = SolverOptions(work_limit=2000, energy_tiebreak=False)


def _state(problem, explored=(), free_from=0):
    mask = np.zeros(problem.grid.n_cells, dtype=bool)
    mask[list(explored)] = True
    robots = tuple(dataclasses.replace(r, free_from=free_from) for r in problem.robots)
    return dataclasses.replace(problem, explored_before=mask, robots=robots)


@pytest.mark.parametrize("method", ["auto", "large", "rp"])
def test_plans_only_the_cells_not_yet_explored(method):
    _, p = make_problem(3)
    q = _state(p, explored=range(10))
    out = solve(q, dataclasses.replace(DET, method=method))
    plan = out.plan
    assert plan is not None and validate_plan(q, plan).ok
    assert plan.coverage[0] == 10  # the explored cells count from step 0
    explored_by_plan = {leg.dst for r in plan.routes for leg in r.legs if leg.explores}
    assert not explored_by_plan & set(range(10))  # nothing explored twice
    assert len(explored_by_plan) == q.required_cells - 10
    assert plan.mission_epochs < solve(p, DET).plan.mission_epochs  # less left to do: sooner


def test_bound_counts_the_explored_cells():
    _, p = make_problem(3)
    q = _state(p, explored=range(10))
    ub_p, ub_q = coverage_upper_bound(p, 9), coverage_upper_bound(q, 9)
    assert ub_q[0] == 10 and ub_p[0] == 0
    # every later step: at most the explored cells plus what the fleet could add by then
    assert np.all(ub_q <= ub_p + 10)
    assert lower_bound(q).lower_bound_epochs <= lower_bound(p).lower_bound_epochs
    # the bound is below every plan's time
    assert lower_bound(q).lower_bound_epochs <= solve(q, DET).plan.mission_epochs


def test_busy_robots_start_with_a_wait_and_the_bound_knows():
    _, p = make_problem(3)
    q = _state(p, explored=range(10))
    busy = _state(p, explored=range(10), free_from=3)
    assert lower_bound(busy).lower_bound_epochs >= lower_bound(q).lower_bound_epochs + 2
    for method in ("auto", "large", "rp"):
        plan = solve(busy, dataclasses.replace(DET, method=method)).plan
        assert plan is not None and validate_plan(busy, plan).ok, method
        for route in plan.routes:
            first = route.legs[0]
            assert first.src == first.dst == route.start_cell and first.epochs >= 3
            assert all(leg.start_epoch >= 3 for leg in route.legs[1:])
        assert plan.mission_epochs >= lower_bound(busy).lower_bound_epochs


def test_milp_honours_the_busy_time():
    _, p = make_problem(3)
    busy = _state(p, explored=range(10), free_from=3)
    T = solve(busy, DET).plan.mission_epochs
    plan = _exact_step(busy, T, DET, Budget.start(20.0, None))
    assert not isinstance(plan, str) and validate_plan(busy, plan).ok
    assert all(leg.src == leg.dst for r in plan.routes for leg in r.legs if leg.start_epoch < 3)
    assert _exact_step(busy, lower_bound(busy).lower_bound_epochs - 1, DET, Budget.start(20.0, None)) == "infeasible"


def test_validator_rejects_moving_while_busy_and_exploring_an_explored_cell():
    _, p = make_problem(3)
    plan = solve(p, DET).plan
    busy = _state(p, free_from=2)
    assert any("busy until step 2" in e for e in validate_plan(busy, plan).errors)
    first = next(leg.dst for r in plan.routes for leg in r.legs if leg.explores)
    before = _state(p, explored=[first])
    assert any(f"explores cell {first}" in e for e in validate_plan(before, plan).errors)


def test_rp_reads_the_mission_so_far():
    """The paper's RP on a mid-mission problem proves the same optimum as the exact path."""
    _, p = make_problem(3)
    q = _state(p, explored=range(10), free_from=1)
    exact = solve(q, DET)
    rp = solve(q, dataclasses.replace(DET, method="rp", time_limit_s=60.0))
    assert exact.status.value == rp.status.value == "optimal"
    assert rp.plan.mission_epochs == rp.lower_bound_epochs == exact.plan.mission_epochs
    assert validate_plan(q, rp.plan).ok


def _mid_mission_150m():
    _, p = make_problem(4, area={"width_m": 150, "height_m": 150}, trt_s=900, err_percent=90)
    mask = np.zeros(p.grid.n_cells, dtype=bool)
    mask[: p.grid.n_cells // 4] = True
    return _state(p, explored=np.flatnonzero(mask), free_from=2)


@pytest.mark.parametrize("work", [1, 20])
def test_large_planner_plans_from_the_middle_of_a_mission_at_any_budget(work):
    q = _mid_mission_150m()
    out = solve(q, dataclasses.replace(DET, method="large", work_limit=work))
    assert out.plan is not None and validate_plan(q, out.plan).ok, validate_plan(q, out.plan).errors[:3]


def test_darp_walks_wait_while_a_robot_is_busy():
    """The DARP candidate's routes, as they are, keep the busy time (no later stage repairs them)."""
    from sarplan.solvers.large.partition import capacities, robot_fields, target_cells
    from sarplan.solvers.large.stc import darp_stc_routes
    from sarplan.solvers.timeline import assemble_plan
    from sarplan.types import SolveInfo, Status

    q = _mid_mission_150m()
    fields = robot_fields(q)
    _, raw = darp_stc_routes(q, fields.epochs_from, target_cells(q, fields, 0.0), capacities(q, 80, fields), 0)
    plan = assemble_plan(q, raw, SolveInfo(Status.FEASIBLE, "darp", None, 0.0))
    assert not [e for e in validate_plan(q, plan).errors if "busy" in e]


def test_large_planner_local_search_runs_on_a_mid_mission_problem(monkeypatch):
    import sarplan.solvers.large as large

    q = _mid_mission_150m()
    seen = []
    real = large.improve_plan

    def spy(problem, plan, *a, **kw):
        better = real(problem, plan, *a, **kw)
        seen.append((plan.mission_epochs, better.mission_epochs))
        return better

    monkeypatch.setattr(large, "improve_plan", spy)
    out = solve(q, dataclasses.replace(DET, method="large", work_limit=20))
    assert seen and seen[0][1] <= seen[0][0]
    assert validate_plan(q, out.plan).ok and out.plan.mission_epochs == seen[0][1]


def test_one_record_of_a_solve_the_plan_info_is_the_outcome_s():
    """The outcome is the one record of how a solve ended: the plan's info cannot say otherwise."""
    from sarplan.solvers import SolveOutcome
    from sarplan.types import Status

    _, p = make_problem(3)
    out = solve(p, DET)
    assert (out.plan.info.status, out.plan.info.method, out.plan.info.lower_bound_epochs) == \
        (out.status, out.method, out.lower_bound_epochs)
    other = SolveOutcome(Status.FEASIBLE, out.plan, out.lower_bound_epochs - 1, 1.5, "not proven", "hand-made")
    info = other.plan.info
    assert (info.status, info.method, info.lower_bound_epochs, info.solve_time_s, info.reason) == \
        (Status.FEASIBLE, "hand-made", out.lower_bound_epochs - 1, 1.5, "not proven")
    assert info.energy_status == out.plan.info.energy_status  # the plan's own
    assert dataclasses.replace(other, status=Status.OPTIMAL).plan.info.status is Status.OPTIMAL
