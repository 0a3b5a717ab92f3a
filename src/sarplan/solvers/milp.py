"""The tightened RP: a time-expanded covering MILP for a fixed mission length T.

Robots move on a time-expanded graph: variable x[u, a, t] is how many robots of unit u
take arc a departing at epoch t (arriving at t + epochs[a] <= T). A unit is a single
robot, or, where no battery can bind, every robot of one profile and start cell (one
integer flow: this removes the robot symmetry that makes the paper's RP slow). Arc-time
variables exist only where the robot can already be (earliest-arrival pruning).

z[c] (binary) says cell c is explored by T; the coverage row asks sum z >= required.
With energy in play, a visit forces z (the paper's rule: a robot senses every cell it
enters first). Where a battery can bind, robots are modelled one by one: v[u, c] says
robot u pays for exploring c (exactly one payer per explored cell, and only a visitor),
and the battery row holds every robot's whole-mission energy: motion of its arcs (signed,
so regeneration counts), T epochs of base energy, the cells it pays for, and the return
energy of its final cell. Reality is stricter (the first visitor pays; the battery must
hold at every epoch), so this per-robot model is a relaxation: an infeasible T is a
proof, and a solution is only a candidate until its routes pass the re-check.

An arrival explores its cell and the cells of areas explored from their edge that the cell
senses (``Problem.sight``, docs/zones.md): every row that reads "arrivals at c" reads the
arrivals at the cells that explore c (``sensed_cells``), so a footprint cell is covered,
and paid for, without being entered.

Minimum mission time comes from solving this for T = lower bound, +1, ... (each T
infeasible raises the proven bound); least energy at that T is the second objective.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sarplan.costs import epochs_from
from sarplan.problem import return_energy, sensed_cells
from sarplan.solvers.backend import MilpModel
from sarplan.solvers.timeline import RawLeg
from sarplan.types import ArcCosts, Problem


@dataclass
class _Unit:
    robots: list[int]  # indices into problem.robots
    costs: ArcCosts
    start: int
    arc: np.ndarray  # per variable: arc index
    t: np.ndarray  # per variable: departure epoch
    var: np.ndarray  # variable indices
    first_var: np.ndarray  # per arc: index into unit vars of departure at earliest[src]
    count: np.ndarray  # per arc: number of departure epochs
    earliest: np.ndarray  # per cell: earliest epoch the unit can be there
    dep: np.ndarray  # per arc: earliest departure epoch (a busy robot moves from ``free_from`` on)
    v: np.ndarray | None = None  # per cell: v variable or -1


@dataclass
class CoverModel:
    """A built model and what is needed to read routes back from a solution."""

    model: MilpModel
    units: list[_Unit]
    z: np.ndarray  # per cell: z variable or -1
    T: int
    aggregated: bool  # True: the model is exact; False: a relaxation (see build_cover_model)

    def routes(self, x: np.ndarray, n_robots: int) -> list[list[RawLeg]]:
        """Robot routes from a solution vector (integer flows decomposed into paths)."""
        out: list[list[RawLeg]] = [[] for _ in range(n_robots)]
        for u in self.units:
            flow = np.rint(x[u.var]).astype(np.int64)
            by_node: dict[tuple[int, int], list[int]] = {}
            for j in np.flatnonzero(flow > 0):
                by_node.setdefault((int(u.costs.src[u.arc[j]]), int(u.t[j])), []).append(int(j))
            for r in u.robots:
                cell, t = u.start, 0
                while t < self.T:
                    options = by_node.get((cell, t), [])
                    j = next((j for j in options if flow[j] > 0), None)
                    if j is None:  # cannot happen for a flow-conserving solution
                        raise RuntimeError(f"broken flow at cell {cell}, epoch {t}")
                    flow[j] -= 1
                    a = u.arc[j]
                    dst, ep = int(u.costs.dst[a]), int(u.costs.epochs[a])
                    out[r].append((cell, dst, ep))
                    cell, t = dst, t + ep
        return out

    def encode(self, raw_routes: list[list[RawLeg]], problem: Problem) -> np.ndarray | None:
        """Solution vector of given routes (padded with waits to T), or None if they do not fit."""
        x = np.zeros(self.model.n_cols)
        visited = np.zeros(problem.grid.n_cells, dtype=bool)
        for u in self.units:
            index = u.costs.index
            for r in u.robots:
                t, cell = 0, problem.robots[r].start_cell
                legs = list(raw_routes[r])
                pad = [(None, None, 1)] * max(0, self.T - sum(leg[2] for leg in legs))
                for src, dst, ep in legs + pad:
                    src = cell if src is None else src
                    dst = cell if dst is None else dst
                    a = index.get((src, dst))
                    off = t - u.dep[a] if a is not None else -1
                    if a is None or t + ep > self.T or not (0 <= off < u.count[a]):
                        return None
                    x[u.var[u.first_var[a] + off]] += 1
                    seen = sensed_cells(problem.sight, [dst])[1]
                    if u.v is not None:
                        x[u.v[seen[u.v[seen] >= 0]]] = 1
                    visited[seen] = True
                    t, cell = t + ep, dst
        has_z = self.z >= 0
        x[self.z[has_z]] = visited[has_z]
        return x


def battery_can_bind(problem: Problem, T: int) -> bool:
    """False when no robot could drain its battery below reserve within T epochs whatever it does."""
    for r in problem.robots:
        c = problem.costs[r.profile]
        senses = 1 + (problem.sight.widest if problem.sight is not None else 0)  # cells one arrival explores
        per_epoch = c.base_epoch_J + float((c.energy_J / c.epochs).max(initial=0.0)) + senses * float(c.explore_J.max())
        back = return_energy(problem, r)
        ret = float(np.nanmax(np.where(np.isfinite(back), back, np.nan))) if back is not None else 0.0
        if r.battery_J - r.reserve_J - ret < per_epoch * T:
            return True
    return False


def add_flow_unit(m: MilpModel, problem: Problem, members: list[int], T: int, energy_cost: bool):
    """Arc-time flow variables and conservation rows for robots ``members`` (same profile and start).

    Returns the unit and, per variable, its arrival cell and arrival epoch.
    """
    n = problem.grid.n_cells
    robot = problem.robots[members[0]]
    costs = problem.costs[robot.profile]
    earliest = epochs_from(costs, n, robot.start_cell) + robot.free_from  # busy until free_from
    earliest[robot.start_cell] = 0
    e_src = earliest[costs.src]
    # a busy robot waits in its start cell until free_from: its moves out of it depart then at the earliest
    e_src = np.where((costs.src == robot.start_cell) & (costs.src != costs.dst), np.maximum(e_src, robot.free_from), e_src)
    count = np.where(np.isfinite(e_src), T - costs.epochs - e_src + 1, 0)
    count = np.maximum(count, 0).astype(np.int64)
    arc = np.repeat(np.arange(costs.n_arcs), count)
    starts = np.cumsum(count) - count
    offs = np.arange(arc.size) - np.repeat(starts, count)
    t = (np.repeat(np.nan_to_num(e_src, posinf=0).astype(np.int64), count) + offs).astype(np.int64)
    cost = costs.energy_J[arc] if energy_cost else 0.0
    var = m.add_vars(arc.size, 0, len(members), cost, True)
    first_var = np.where(count > 0, starts, -1)
    u = _Unit(
        members, costs, robot.start_cell, arc, t, var, first_var, count,
        np.nan_to_num(earliest, posinf=10**9).astype(np.int64),
        np.nan_to_num(e_src, posinf=10**9).astype(np.int64),
    )
    # flow conservation at nodes (cell, epoch) with epoch < T
    arr_t = t + costs.epochs[arc]
    out_node = costs.src[arc] * (T + 1) + t
    in_node = costs.dst[arc] * (T + 1) + arr_t
    keep_in = arr_t < T
    nodes = np.concatenate([out_node, in_node[keep_in]])
    vals = np.concatenate([-np.ones(arc.size), np.ones(int(keep_in.sum()))])
    cols = np.concatenate([var, var[keep_in]])
    uniq, row = np.unique(nodes, return_inverse=True)
    rhs = np.where(uniq == robot.start_cell * (T + 1), -float(len(members)), 0.0)
    m.add_rows(row, cols, vals, rhs, rhs, uniq.size)
    return u, costs.dst[arc], arr_t


def build_cover_model(problem: Problem, T: int, minimise_energy: bool, strict: bool = False) -> CoverModel:
    """The covering MILP for mission length T (feasibility, or least energy when asked).

    Where batteries can bind, the default model is a relaxation (its infeasibility proves
    T impossible). ``strict`` makes it a restriction instead: every robot pays for every
    cell it enters and no regeneration is credited, so each of its solutions survives the
    route re-check (used to find a plan when a relaxed solution does not).
    """
    grid = problem.grid
    n = grid.n_cells
    m = MilpModel()
    binds = battery_can_bind(problem, T)
    explore_tables = {tuple(problem.costs[r.profile].explore_J) for r in problem.robots}
    aggregated = not binds and len(explore_tables) == 1
    exact_visits = minimise_energy or binds

    groups: dict[tuple[str, int], list[int]] = {}
    for i, r in enumerate(problem.robots):
        key = (r.profile, r.start_cell, r.free_from) if aggregated else (r.profile, i, 0)
        groups.setdefault(key, []).append(i)

    cover = grid.explorable & ~problem.explored_at_start
    at0 = int(problem.explored_at_start.sum())

    units: list[_Unit] = []
    arr_blocks = []  # (unit, var idx, cell explored, arrival epoch): one per cell an arrival explores
    moves = []  # (var idx, arrival cell, arrival epoch) per unit: the arcs themselves (battery rows)
    for members in groups.values():
        u, arr_cell, arr_t = add_flow_unit(m, problem, members, T, minimise_energy)
        units.append(u)
        moves.append((u.var, arr_cell, arr_t))
        idx, seen = sensed_cells(problem.sight, arr_cell)
        arr_blocks.append((u, u.var[idx], seen, arr_t[idx]))

    # z: explored by T
    reach = np.zeros(n, dtype=bool)
    for u, var, dst, _ in arr_blocks:
        reach[dst] = True
    zc = np.flatnonzero(cover & reach)
    z = np.full(n, -1, dtype=np.int64)
    zcost = problem.costs[problem.robots[0].profile].explore_J[zc] if (minimise_energy and aggregated) else 0.0
    z[zc] = m.add_vars(zc.size, 0, 1, zcost, True)
    need = problem.required_cells - at0
    m.add_rows(np.zeros(zc.size), z[zc], np.ones(zc.size), need, np.inf, 1)

    if aggregated:
        # z_c <= total arrivals at c
        rows, cols, vals = [np.arange(zc.size)], [z[zc]], [np.ones(zc.size)]
        pos = np.full(n, -1)
        pos[zc] = np.arange(zc.size)
        for u, var, dst, _ in arr_blocks:
            ok = pos[dst] >= 0
            rows.append(pos[dst][ok])
            cols.append(var[ok])
            vals.append(-np.ones(int(ok.sum())))
        m.add_rows(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), -np.inf, 0.0, zc.size)
        if exact_visits:  # arrivals at (c, t) <= robots * z_c
            for u, var, dst, arr_t in arr_blocks:
                ok = pos[dst] >= 0
                node = dst[ok] * (T + 1) + arr_t[ok]
                uniq, row = np.unique(node, return_inverse=True)
                cells = uniq // (T + 1)
                k = len(u.robots)
                m.add_rows(
                    np.concatenate([row, np.arange(uniq.size)]),
                    np.concatenate([var[ok], z[cells]]),
                    np.concatenate([np.ones(int(ok.sum())), -k * np.ones(uniq.size)]),
                    -np.inf, 0.0, uniq.size,
                )
    else:
        # per robot: v[u, c] = "robot u pays for exploring c"; one payer per explored cell
        # (z_c = sum_u v[u, c]), only a robot that enters c can pay, and entering an
        # unexplored cell explores it (arrival => z_c). In reality the first to arrive pays;
        # letting any visitor pay makes this a relaxation, so an infeasible T is a proof.
        zrows, zcols, zvals = [np.arange(zc.size)], [z[zc]], [np.ones(zc.size)]
        pos = np.full(n, -1)
        pos[zc] = np.arange(zc.size)
        for (u, var, dst, arr_t), (arc_var, arc_dst, arc_t) in zip(arr_blocks, moves):
            ok = pos[dst] >= 0
            cells = np.unique(dst[ok])
            ecost = u.costs.explore_J[cells] if minimise_energy else 0.0
            u.v = np.full(n, -1, dtype=np.int64)
            u.v[cells] = m.add_vars(cells.size, 0, 1, ecost, True)
            vpos = np.full(n, -1)
            vpos[cells] = np.arange(cells.size)
            m.add_rows(  # v <= arrivals: no payer without a visit
                np.concatenate([np.arange(cells.size), vpos[dst[ok]]]),
                np.concatenate([u.v[cells], var[ok]]),
                np.concatenate([np.ones(cells.size), -np.ones(int(ok.sum()))]),
                -np.inf, 0.0, cells.size,
            )
            if exact_visits or strict:  # arrival at (c, t) => c explored (strict: => u pays)
                node = dst[ok] * (T + 1) + arr_t[ok]
                uniq, row = np.unique(node, return_inverse=True)
                target = u.v[uniq // (T + 1)] if strict else z[uniq // (T + 1)]
                m.add_rows(
                    np.concatenate([row, np.arange(uniq.size)]),
                    np.concatenate([var[ok], target]),
                    np.concatenate([np.ones(int(ok.sum())), -np.ones(uniq.size)]),
                    -np.inf, 0.0, uniq.size,
                )
            zrows.append(pos[cells])
            zcols.append(u.v[cells])
            zvals.append(-np.ones(cells.size))
            if binds:
                # whole-mission energy <= what the battery holds above the reserve. Motion
                # energies keep their sign (regeneration included): the per-epoch battery
                # implies this row, so it stays a relaxation; routes are re-checked.
                robot = problem.robots[u.robots[0]]
                back = return_energy(problem, robot)
                coef = u.costs.energy_J[u.arc].copy()
                if strict:
                    coef = np.maximum(coef, 0.0)  # no credit for regeneration
                if back is not None:
                    ret = np.where(np.isfinite(back[arc_dst]), back[arc_dst], 1e12)
                    coef = coef + np.where(arc_t == T, ret, 0.0)
                cap = robot.battery_J - robot.reserve_J - T * u.costs.base_epoch_J
                m.add_rows(
                    np.zeros(arc_var.size + cells.size),
                    np.concatenate([arc_var, u.v[cells]]),
                    np.concatenate([coef, u.costs.explore_J[cells]]),
                    -np.inf, cap, 1,
                )
        lo = -np.inf if strict else 0.0  # strict: z_c <= sum_u v; relaxed: exactly one payer
        m.add_rows(np.concatenate(zrows), np.concatenate(zcols), np.concatenate(zvals), lo, 0.0, zc.size)
    return CoverModel(m, units, z, T, aggregated)
