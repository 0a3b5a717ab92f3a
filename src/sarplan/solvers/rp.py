"""The paper's RP, built as the paper states it (the reference and the fallback).

Over a horizon H (the TRT, or longer for a best effort), per robot r:
- l[r, t, c]: robot r in cell c at epoch t. The paper's product l[r,t,a,b] * l[r,t+1,a',b']
  is linearised exactly with arc variables x[r, a, t] (one per move and departure epoch,
  with flow conservation), so l is the sum of arcs arriving in (c, t);
- e[t, c]: cell c explored by epoch t, with the paper's (eq:const3) e_t <= e_{t-1} + sum_r l,
  (eq:const4) e_t >= e_{t-1} and (eq:const5) |R| e_t >= sum_r l;
- d[t]: ERR not yet met at t, with (eq:act_d) sum_c e[t, c] >= required (1 - d_t), the
  final coverage (eq:exp_final) and the objective min sum_t d_t (= mission epochs);
- the mission so far (``Problem.explored_at_start``: cells explored before fix e[0]; a robot
  busy until ``free_from`` leaves its start cell no earlier, as in the covering MILP);
- b[r, t]: battery, (eq:const9a) with its products linearised: w[r, t, c] >= l[r, t, c] -
  e[t-1, c] books the exploring energy when r enters an unexplored cell.
Fixes over the paper, as the design asks: base (reception + idle) energy is paid every
epoch of the mission (b_{t+1} pays base * d_t: once ERR is met robots wait for free); a
move may span several epochs (its motion energy is spread over them); the reserve is
b >= reserve, and with return-to-start the final battery keeps the way back. The solver's b is not the reported battery: every plan is
re-assembled from its routes and its battery recomputed.
"""

from __future__ import annotations

import math
import time

import numpy as np

from sarplan.problem import sensed_cells
from sarplan.solvers.backend import MilpModel, solve_milp
from sarplan.solvers.milp import CoverModel, add_flow_unit
from sarplan.solvers.timeline import assemble_plan, battery_ok
from sarplan.types import Problem, SolveInfo, Status


def build_rp(problem: Problem, H: int) -> tuple[MilpModel, CoverModel, np.ndarray]:
    """The paper's RP over horizon H; returns the model, a route reader and the d variables."""
    grid = problem.grid
    n = grid.n_cells
    m = MilpModel()
    R = len(problem.robots)
    cells = np.flatnonzero(grid.explorable)
    pos = np.full(n, -1)
    pos[cells] = np.arange(cells.size)
    nc = cells.size
    units, arrivals = [], []
    for i in range(R):
        u, arc_dst, arc_t = add_flow_unit(m, problem, [i], H, energy_cost=False)
        units.append(u)
        # an arrival explores its cell and the edge cells it senses (docs/zones.md): l[r, t, c]
        # below reads the arrivals at every cell that explores c
        idx, seen = sensed_cells(problem.sight, arc_dst)
        arrivals.append((seen, arc_t[idx], u.var[idx], arc_dst, arc_t))
    # e[t, c] for t = 0..H over explorable cells, laid out t-major
    e = m.add_vars((H + 1) * nc, 0, 1, 0.0, True).reshape(H + 1, nc)
    # explored at epoch 0: cells explored before (mid-mission) and, by convention, start cells
    at0 = problem.explored_at_start[cells].astype(float)
    m.add_rows(np.arange(nc), e[0], np.ones(nc), at0, at0, nc)
    # visits: sum_r l[r, t, c] as triplets (row = (t-1)*nc + pos[c])
    vis_rows, vis_cols = [], []
    for seen, seen_t, seen_var, _, _ in arrivals:
        ok = pos[seen] >= 0
        vis_rows.append((seen_t[ok] - 1) * nc + pos[seen][ok])
        vis_cols.append(seen_var[ok])
    vis_rows = np.concatenate(vis_rows)
    vis_cols = np.concatenate(vis_cols)
    nrow = H * nc
    tt = np.arange(1, H + 1)
    cur = e[tt].ravel()
    prev = e[tt - 1].ravel()
    ones = np.ones(nrow)
    # (3) e_t - e_{t-1} - sum_r l <= 0
    m.add_rows(np.concatenate([np.arange(nrow), np.arange(nrow), vis_rows]),
               np.concatenate([cur, prev, vis_cols]),
               np.concatenate([ones, -ones, -np.ones(vis_rows.size)]), -np.inf, 0.0, nrow)
    # (4) e_t - e_{t-1} >= 0
    m.add_rows(np.concatenate([np.arange(nrow), np.arange(nrow)]), np.concatenate([cur, prev]),
               np.concatenate([ones, -ones]), 0.0, np.inf, nrow)
    # (5) |R| e_t - sum_r l >= 0
    m.add_rows(np.concatenate([np.arange(nrow), vis_rows]), np.concatenate([cur, vis_cols]),
               np.concatenate([R * ones, -np.ones(vis_rows.size)]), 0.0, np.inf, nrow)
    # d_t and (act_d): sum_c e[t, c] + required d_t >= required; objective sum d_t
    need = float(problem.required_cells)
    d = m.add_vars(H + 1, 0, 1, 1.0, True)
    rows = np.concatenate([np.repeat(np.arange(H + 1), nc), np.arange(H + 1)])
    m.add_rows(rows, np.concatenate([e.ravel(), d]), np.concatenate([np.ones(e.size), np.full(H + 1, need)]),
               need, np.inf, H + 1)
    # (exp_final)
    m.add_rows(np.zeros(nc), e[H], np.ones(nc), need, np.inf, 1)
    # once ERR is met robots stop (a move departing at t needs d_t = 1): the plan ends
    # where the mission ends, so its last battery and position are the mission's
    for u in units:
        moving = np.flatnonzero(u.costs.src[u.arc] != u.costs.dst[u.arc])
        m.add_rows(np.concatenate([np.arange(moving.size)] * 2), np.concatenate([u.var[moving], d[u.t[moving]]]),
                   np.concatenate([np.ones(moving.size), -np.ones(moving.size)]), -np.inf, 0.0, moving.size)
    # battery (9a): b[r, t+1] = b[r, t] - base d_t - motion(moves under way in epoch t)
    #                            - sum_c w[r, t+1, c] explore_c
    # Base energy is paid while the mission runs (d_t = 1): after ERR is met robots wait for
    # free, so a long horizon does not drain batteries that the mission itself does not.
    from sarplan.problem import return_energy

    for u, (seen, seen_t, seen_var, arc_dst, arc_t), robot in zip(units, arrivals, problem.robots):
        costs = u.costs
        b = m.add_vars(H + 1, robot.reserve_J, np.inf, 0.0, False)
        ok = pos[seen] >= 0
        w = m.add_vars(int(ok.sum()), 0.0, 1.0, 0.0, False)
        # w >= l - e_{t-1}: w - x + e[t-1, c] >= 0 (one w per arrival arc-time variable)
        k = w.size
        m.add_rows(np.concatenate([np.arange(k)] * 3),
                   np.concatenate([w, seen_var[ok], e[seen_t[ok] - 1, pos[seen][ok]]]),
                   np.concatenate([np.ones(k), -np.ones(k), np.ones(k)]), 0.0, np.inf, k)
        m.add_rows(np.zeros(1), b[:1], np.ones(1), robot.battery_J, robot.battery_J, 1)
        # a move's motion energy is spread evenly over the epochs it takes (as the validator does)
        ep = costs.epochs[u.arc]
        rep = np.repeat(np.arange(u.var.size), ep)
        step = np.concatenate([np.arange(k_) for k_ in ep]) if ep.size else np.zeros(0, np.int64)
        motion_t = u.t[rep] + step
        motion_v = (costs.energy_J[u.arc] / ep)[rep]
        m.add_rows(
            np.concatenate([np.arange(H), np.arange(H), motion_t, seen_t[ok] - 1, np.arange(H)]),
            np.concatenate([b[1:], b[:-1], u.var[rep], w, d[:H]]),
            np.concatenate([np.ones(H), -np.ones(H), motion_v, costs.explore_J[seen[ok]],
                            np.full(H, costs.base_epoch_J)]),
            0.0, 0.0, H,
        )
        back = return_energy(problem, robot)
        if back is not None:  # keep the energy back to the start from where the robot ends
            final = arc_t == H
            ret = np.where(np.isfinite(back[arc_dst[final]]), back[arc_dst[final]], 1e12)
            m.add_rows(np.zeros(1 + int(final.sum())), np.concatenate([b[H:], u.var[final]]),
                       np.concatenate([np.ones(1), -ret]), robot.reserve_J, np.inf, 1)
    cover = CoverModel(m, units, np.full(n, -1), H, aggregated=False)
    return m, cover, d


def solve_rp(problem: Problem, options, horizon: int | None = None):
    """Solve the paper's RP with HiGHS; mission epochs = sum of d_t."""
    from sarplan.solvers import SolveOutcome

    if options.backend != "highs":
        raise ValueError("the rp reference formulation has continuous battery variables: use backend highs")
    t0 = time.perf_counter()
    H = problem.horizon_epochs if horizon is None else horizon
    m, cover, d = build_rp(problem, H)
    res = solve_milp(m, "highs", options.time_limit_s, threads=options.threads)
    elapsed = time.perf_counter() - t0
    if res.status == "infeasible":
        reason = f"RP infeasible: no plan meets ERR within {H} epochs with the batteries given"
        return SolveOutcome(Status.INFEASIBLE, None, None, elapsed, reason, "rp:highs")
    bound = None if res.bound is None else int(math.ceil(res.bound - 1e-6))
    if res.x is None:
        return SolveOutcome(Status.TIME_LIMIT, None, bound, elapsed, "RP: no plan within the time limit", "rp:highs")
    status = Status.OPTIMAL if res.status == "optimal" else Status.FEASIBLE
    if status is Status.OPTIMAL:
        bound = int(round(res.objective))
    info = SolveInfo(status, "rp:highs", bound, elapsed, "", "not optimised (paper objective)")
    plan = assemble_plan(problem, cover.routes(res.x, len(problem.robots)), info, trim=False)
    if not plan.meets_err or not battery_ok(problem, plan):
        why = "ERR" if not plan.meets_err else "battery"
        return SolveOutcome(Status.TIME_LIMIT, None, bound, elapsed,
                            f"the RP's solution failed the route re-check ({why}); nothing else proven", "rp:highs")
    return SolveOutcome(status, plan, bound, elapsed, "", "rp:highs")
