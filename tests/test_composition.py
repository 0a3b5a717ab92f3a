"""Fleet composition: the search against brute force, dominance, bounds that never prune a
feasible composition, independence of the listing order, per-robot charges and availability."""

from __future__ import annotations

import itertools
import json
import random

import pytest
import yaml

from conftest import mission_dict
from sarplan.fleet import options_of, plan_mission
from sarplan.fleet import composition as C
from sarplan.grid import build_grid
from sarplan.mission import parse_mission
from sarplan.problem import build_problem, fleet_costs
from sarplan.solvers import solve

WHEELED = {"profile": "wheeled", "overrides": {"max_speed_mps": 1.0}}
QUADRUPED = {"profile": "quadruped", "overrides": {"max_speed_mps": 1.0}}


def pool(wheeled: list, quadrupeds: list, **changes) -> dict:
    """A 5 x 5 mission (ERR 75 %, TRT 9 epochs: three robots at least) with named robots: (name, charge %)."""
    groups = []
    for base, robots in ((WHEELED, wheeled), (QUADRUPED, quadrupeds)):
        if robots:
            groups.append({**base, "robots": [{"name": n, "charge_percent": c} for n, c in robots]})
    d = mission_dict(tfs=len(wheeled) + len(quadrupeds), fleet=groups, **changes)
    d.setdefault("solver", {"time_limit_s": 120})
    return d


def brute_force(mission) -> dict[frozenset, int | None]:
    """Every subset of the fleet solved on its own: robot names -> mission steps (None: no plan within TRT)."""
    grid, _ = build_grid(mission)
    costs = fleet_costs(mission, grid)
    out = {}
    for n in range(1, len(mission.fleet) + 1):
        for members in itertools.combinations(range(len(mission.fleet)), n):
            problem = build_problem(mission, n, grid, costs, members=members)
            plan = solve(problem, options_of(mission)).plan
            ok = plan is not None and plan.mission_epochs <= mission.trt_epochs
            out[frozenset(mission.fleet[i].robot_id for i in members)] = plan.mission_epochs if ok else None
    return out


def names(mission, robots) -> frozenset:
    return frozenset(mission.fleet[i].robot_id for i in robots)


POOLS = {
    # every robot can wait through TRT: bounds rule out what lies within a ruled-out composition
    "monotone": pool([("w-full", 100), ("w-low", 1)], [("q-a", 100), ("q-b", 100)]),
    # q-low cannot stay powered through TRT: a bound that rules out a composition with it does
    # not rule out the same without it
    "not monotone": pool([("w-full", 100), ("w-low", 1)], [("q-a", 100), ("q-low", 1.5)]),
}


@pytest.mark.parametrize("which", sorted(POOLS))
def test_search_agrees_with_brute_force(which):
    mission = parse_mission(POOLS[which])
    truth = brute_force(mission)
    result = plan_mission(mission)
    search = result.composition
    full = tuple(len(c.members) for c in search.classes)
    assert (search.waitable == full) == (which == "monotone")
    smallest = min(len(s) for s, t in truth.items() if t is not None)
    assert result.answer is not None and len(result.answer.robot_ids) == smallest
    best_time = min(t for s, t in truth.items() if t is not None and len(s) == smallest)
    assert result.answer.outcome.plan.mission_epochs == best_time
    assert search.minimal_proven and result.minimal_proven
    for rec in search.records.values():
        robots = names(mission, rec.robots)
        if rec.status in (C.BOUND, C.PRUNED, C.INFEASIBLE):  # never rules out what brute force finds feasible
            assert truth[robots] is None, (rec.counts, rec.status)
        if rec.status in (C.ANSWER, C.FEASIBLE):
            assert truth[robots] is not None and rec.mission_epochs <= mission.trt_epochs
    # dominance: a subset brute force finds feasible is matched by its composition (most charged robots)
    klass = {mission.fleet[i].robot_id: k for k, c in enumerate(search.classes) for i in c.members}
    for robots, t in truth.items():
        if t is None:
            continue
        counts = tuple(sum(1 for r in robots if klass[r] == k) for k in range(len(search.classes)))
        assert search.records[counts].status in (C.ANSWER, C.FEASIBLE, C.NOT_NEEDED), (robots, counts)
    # the compositions the minimal search solves are the minimal feasible ones of brute force
    minimal = {s for s, t in truth.items() if t is not None and not any(o < s and truth[o] is not None for o in truth)}
    found = {names(mission, r.robots) for r in search.records.values() if r.status in (C.ANSWER, C.FEASIBLE)}
    representatives = {names(mission, r.robots) for r in search.records.values()}
    assert found == {s for s in minimal if s in representatives}


def test_bounds_prune_without_enumerating():
    """Monotone pool: fewer compositions are bounded than there are, and what is pruned is within a ruled-out one."""
    mission = parse_mission(POOLS["monotone"])
    search = plan_mission(mission).composition
    assert len(search.bounds) < len(search.records)
    pruned = [r for r in search.records.values() if r.status == C.PRUNED]
    assert pruned and all(r.counts not in search.bounds or search.bounds[r.counts].lower_bound_epochs is not None
                          for r in pruned)
    assert all(any(search.within(r.counts, t) for t in search.tops) for r in pruned)


def test_identical_robots_are_not_enumerated_as_permutations():
    """Four wheeled robots alike but for their charge are one class: 4 compositions, not 15 subsets."""
    d = pool([("w1", 100), ("w2", 60), ("w3", 60), ("w4", 100)], [])
    search = plan_mission(parse_mission(d)).composition
    assert len(search.classes) == 1 and len(search.records) == 4
    mission = parse_mission(d)
    assert [mission.fleet[i].robot_id for i in search.classes[0].members] == ["w1", "w4", "w2", "w3"]


def test_answer_does_not_depend_on_listing_order():
    d = POOLS["monotone"]
    base = plan_mission(parse_mission(d))
    rng = random.Random(3)
    for _ in range(2):
        shuffled = json.loads(json.dumps(d))
        rng.shuffle(shuffled["fleet"])
        for g in shuffled["fleet"]:
            rng.shuffle(g["robots"])
        other = plan_mission(parse_mission(shuffled))
        assert other.answer.robot_ids == base.answer.robot_ids
        table = lambda r: {(tuple(sorted(r.mission.fleet[i].robot_id for i in rec.robots)), rec.status,  # noqa: E731
                            rec.mission_epochs) for rec in r.composition.records.values()}
        assert table(other) == table(base)


@pytest.mark.parametrize("prefer, sent", [("time", {"quadruped-1", "quadruped-2"}),
                                           ("energy", {"quadruped-1", "wheeled-1"})])
def test_prefer_time_or_energy(prefer, sent):
    """Two robots either way: quadrupeds are quicker, a wheeled robot spends less."""
    d = mission_dict(timing="continuous", tfs=6, trt_s=150, err_percent=60, conventions={"start_explored": False},
                     area={"width_m": 50, "height_m": 50, "cell_size_m": 10}, sizing={"prefer": prefer},
                     fleet=[{"profile": "wheeled", "count": 3, "speed_mps": 0.4},
                            {"profile": "quadruped", "count": 3, "speed_mps": 0.7}])
    result = plan_mission(parse_mission(d))
    assert set(result.answer.robot_ids) == sent


def test_cost_per_type_comes_before_the_preference():
    d = pool([("w-a", 100), ("w-b", 100), ("w-c", 100)], [("q-a", 100), ("q-b", 100), ("q-c", 100)])
    d["sizing"] = {"prefer": "energy", "alternatives": False}
    assert set(plan_mission(parse_mission(d)).answer.robot_ids) == {"w-a", "w-b", "w-c"}  # far less energy
    d["fleet"][0]["cost"] = 10.0  # wheeled robots now cost more than quadrupeds
    assert set(plan_mission(parse_mission(d)).answer.robot_ids) == {"q-a", "q-b", "q-c"}


def test_paper_500m_answers_from_one_mission(examples_dir):
    """Both types available: 1 wheeled robot is the answer, 2 quadrupeds the quadrupeds' least fleet."""
    d = yaml.safe_load((examples_dir / "paper-500m-wheeled.yaml").read_text())
    d["tfs"] = 8
    d["fleet"] = [{**WHEELED, "count": 4}, {**QUADRUPED, "count": 4}]
    result = plan_mission(parse_mission(d))
    search = result.composition
    assert result.answer.robot_ids == ["wheeled-1"]
    by_robots = {tuple(result.mission.fleet[i].robot_id for i in r.robots): r for r in search.records.values()}
    assert by_robots[("quadruped-1",)].status in (C.BOUND, C.INFEASIBLE)
    assert by_robots[("quadruped-1", "quadruped-2")].status == C.FEASIBLE
    assert search.pareto() == {by_robots[("wheeled-1",)].counts, by_robots[("quadruped-1", "quadruped-2")].counts}


def test_robots_alike_but_for_their_cost_send_the_cheap_ones():
    d = pool([], [])
    d.update(tfs=6, fleet=[{**WHEELED, "cost": 5.0, "robots": [{"name": f"dear-{i}"} for i in range(3)]},
                           {**WHEELED, "robots": [{"name": f"cheap-{i}"} for i in range(3)]}])
    d["sizing"] = {"alternatives": False}
    result = plan_mission(parse_mission(d))
    assert result.composition is not None
    assert sorted(result.answer.robot_ids) == ["cheap-0", "cheap-1", "cheap-2"]


def test_compositions_after_the_answer_get_only_a_short_look():
    # the paper's 500 m area with 2 + 2 robots: 1 wheeled answers, and the quadrupeds' least fleet
    # (a larger one) is a Pareto row found after it. Such rows get at most ALTERNATIVE_SOLVE_S
    # each, so one hard alternative cannot hold the answer back for the run's whole limit
    from conftest import EXAMPLES

    data = yaml.safe_load((EXAMPLES / "paper-500m-wheeled.yaml").read_text())
    speed = {"overrides": {"max_speed_mps": 1.0}}
    data.update(tfs=4, fleet=[{"profile": "wheeled", "count": 2, **speed}, {"profile": "quadruped", "count": 2, **speed}])
    data["solver"] = {"time_limit_s": 60}
    m = parse_mission(data, base_dir=EXAMPLES)
    limits = []

    def solver(problem, options, *a, **k):
        limits.append((len(problem.robots), options.time_limit_s))
        return solve(problem, options, *a, **k)

    result = plan_mission(m, solver=solver)
    n = result.answer.fleet_size
    after = [t for size, t in limits if size > n]
    assert n == 1 and after, "the search solved no alternative larger than the answer"
    assert max(after) <= C.ALTERNATIVE_SOLVE_S
    assert max(t for size, t in limits if size <= n) > C.ALTERNATIVE_SOLVE_S  # the answer's own solves get more
