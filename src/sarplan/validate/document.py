"""Is a plan file true for a mission? Every claim of plan.json, checked against the mission.

``check_document`` takes a parsed plan file (``sarplan.report.document``), the mission's
problem for the plan's fleet and a way to build it for other fleet sizes, and sorts what
it finds into two lists:

- ``errors``: the file is **invalid** for this mission: it was made for another mission
  (name, grid, or fingerprint of the problem), a route is illegal, or a claim is false
  (mission time, coverage, batteries, energies, status, bound, required cells, fleet
  size, any field of the summary);
- ``shortfalls``: every claim is true but the plan does **not meet the goal**: it explores
  fewer cells than ERR needs (a best effort sarplan wrote) or, when asked, meets ERR after
  the TRT.

What the file records about the run itself (solve times, reasons, notes, the methods of
other fleet sizes) cannot be re-derived; it is checked for type and consistency, and a
fleet size claimed "skipped" must be excluded by the lower bound.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field, fields, is_dataclass, replace

import numpy as np

from sarplan.types import Plan, Problem
from sarplan.validate import TOL_J, ValidationReport, validate_plan

ROUND = 6  # floats enter the fingerprint rounded to 1e-6 of their unit (m, s, J)
NOT_IN_FINGERPRINT = ("horizon_epochs", "required_cells")  # differ between the runs of one mission
# fields added later that enter the fingerprint only when set, so that the plan files of problems
# without them keep their fingerprint (areas explored from their edge, docs/zones.md)
ONLY_WHEN_SET = ("sight", "sensing_range_m")
ENERGY_TOL_J = 2 * TOL_J  # summary energies are written rounded to 1 mJ
FRACTION_TOL = 1e-6  # fractions are written rounded to 6 decimals
MAX_ERRORS = 20  # more than this are counted, not listed


def _check_sensed_legs(pd, err) -> None:
    """``sensed_legs`` (docs/zones.md) name legs of the route, each once, in order; the cells are
    checked against the route by the validator (``validate.edges``)."""
    for ri, r in enumerate(pd.robots):
        idx = [i for i, _ in r.sensed_legs]
        if idx != sorted(set(idx)) or any(i >= len(r.legs) for i in idx):
            err(f"plan.robots.{ri}.sensed_legs: legs {idx[:6]} are not distinct leg indices in order "
                f"(the route has {len(r.legs)} legs)")


def problem_fingerprint(problem: Problem) -> str:
    """``sha256:...`` over everything that determines the problem a plan answers.

    Every field of the Problem is read generically (grid and blocked mask, cost tables of
    every robot type, robots and their figures, TRT, epoch, conventions, return energies),
    except the horizon and the required cells, which differ between the runs of one
    mission (a best effort looks further, or aims lower) and are checked on their own.
    """
    h = hashlib.sha256()
    for f in fields(problem):
        if f.name not in NOT_IN_FINGERPRINT and not _unset(f.name, getattr(problem, f.name)):
            h.update(f.name.encode())
            _feed(h, getattr(problem, f.name))
    return "sha256:" + h.hexdigest()


def _unset(name: str, value) -> bool:
    return value is None and name in ONLY_WHEN_SET


def _feed(h, value) -> None:
    if is_dataclass(value):
        for f in fields(value):
            if not _unset(f.name, getattr(value, f.name)):
                h.update(f.name.encode())
                _feed(h, getattr(value, f.name))
    elif isinstance(value, np.ndarray):
        a = np.round(value, ROUND) + 0.0 if value.dtype.kind == "f" else value  # + 0.0: no -0.0
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    elif isinstance(value, dict):
        h.update(f"{{{len(value)}".encode())
        for k in sorted(value, key=repr):
            h.update(repr(k).encode())
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        h.update(f"[{len(value)}".encode())
        for v in value:
            _feed(h, v)
    elif isinstance(value, float):
        h.update(repr(round(value, ROUND) + 0.0).encode())
    else:
        h.update(repr(value).encode())


@dataclass
class DocumentReport:
    """The verdict on a plan file: invalid (errors), valid but short of the goal, or valid."""

    errors: list[str] = field(default_factory=list)
    shortfalls: list[str] = field(default_factory=list)
    plan_report: ValidationReport | None = None

    @property
    def valid(self) -> bool:
        """Every claim is true and every route legal (the goal may still be missed)."""
        return not self.errors

    @property
    def meets_goal(self) -> bool:
        return self.valid and not self.shortfalls


def check_document(doc, mission, problem: Problem | None, plan: Plan | None, problem_of,
                   require_trt: bool = False) -> DocumentReport:
    """Check every claim of the parsed plan file ``doc`` against ``mission``.

    ``problem`` is the mission's problem for the plan's robots (None when the file holds no
    plan), ``plan`` the file's plan, ``problem_of(robot_ids)`` builds the problem for those
    robots of the fleet (``problem_of(None)``: the whole fleet as listed).
    """
    out = DocumentReport()
    full = problem_of(None)
    if not _same_mission(doc, mission, full.grid, out):
        return out  # another mission: nothing else in the file can be compared
    if doc.mission.fingerprint != problem_fingerprint(full):
        out.errors.append("mission.fingerprint: the plan was made for a different version of this mission "
                          "(grid, obstacles, robots, profiles, ERR/TRT or conventions differ)")
    mission_required = full.required_cells
    s = doc.summary
    from sarplan.report import expected_files

    files = expected_files(plan is not None, full.grid.crs is not None,
                           [r.robot_id for r in plan.routes] if plan is not None else ())
    if list(doc.files) != files:
        out.errors.append(f"files: plan file lists {list(doc.files)}, a run with this answer writes {files}")
    rep = None
    if plan is not None:
        rep = _check_plan(doc.plan, plan, problem, mission_required, s.feasible, out)
        if require_trt and rep is not None and rep.mission_epochs is not None and not rep.meets_trt:
            late = rep.mission_epochs <= problem.trt_epochs  # ERR in time, the robots back too late
            out.shortfalls.append(f"the robots are back at a depot at step {plan.end}, after the TRT of "
                                  f"{problem.trt_epochs} steps" if late else
                                  f"ERR is met at epoch {rep.mission_epochs}, after the TRT of "
                                  f"{problem.trt_epochs} epochs")
    out.plan_report = rep
    _check_max_coverage_plan(doc, s, mission_required, full, problem_of, mission.trt_epochs, out)
    _check_summary(s, doc.plan, plan, rep, mission, full, problem_of, out)
    if plan is None:
        out.shortfalls.append(f"the file holds no plan: {s.reason or 'the run found none'}")
    return out


def _check_max_coverage_plan(doc, s, mission_required: int, full: Problem, problem_of, trt: int,
                             out: DocumentReport) -> None:
    """The most-coverage plan beside an earliest-ERR best effort: legal, true to its own
    claims, and the summary's ``max_coverage`` entry true of it."""
    from sarplan.report import plan_from_document

    pd, mc = doc.max_coverage_plan, s.max_coverage
    beside = not s.feasible and s.best_effort is not None and mc is not None
    if pd is None:
        if beside and mc.fleet_size is not None:
            out.errors.append("summary.max_coverage: a most-coverage plan is claimed, but max_coverage_plan is null")
        return
    if not beside:
        why = ("the answer is feasible (summary.feasible)" if s.feasible else
               "summary.best_effort is missing" if s.best_effort is None else "summary.max_coverage is missing")
        out.errors.append(f"max_coverage_plan: given beside the best effort that meets ERR beyond TRT, but {why}")
        return
    plan = plan_from_document(doc, "max_coverage_plan")
    problem = problem_of([r.robot_id for r in plan.routes], "max_coverage_plan.robots")
    plan = replace(plan, n_explorable=problem.basis_cells)
    own = DocumentReport()
    rep = _check_plan(pd, plan, problem, mission_required, False, own)
    out.errors.extend(re.sub(r"(?<![\w.])plan\.", "max_coverage_plan.", e) for e in own.errors)
    claim = _Claims(out.errors, "summary")
    _check_entry(claim, "max_coverage", mc, full.epoch_s, trt)
    claim.eq("max_coverage.fleet_size", mc.fleet_size, len(full.robots))
    if not own.errors:
        _check_source(claim, "max_coverage", mc, s, pd, plan, rep, full, trt, plan_name="max_coverage_plan")


def _same_mission(doc, mission, grid, out: DocumentReport) -> bool:
    """Name and grid of the mission: one line each when they differ."""
    g = doc.summary.grid
    ok = True
    for field_name, name in (("mission.name", doc.mission.name), ("summary.mission", doc.summary.mission)):
        if name != mission.spec.name:
            out.errors.append(f"{field_name}: the plan is for mission {name!r}, this mission is {mission.spec.name!r}")
            ok = False
    cells = len(doc.plan.explored_epoch) if doc.plan is not None else g.rows * g.cols
    if (g.rows, g.cols, g.cell_size_m, cells) != (grid.rows, grid.cols, grid.cell_size_m, grid.n_cells):
        out.errors.append(f"summary.grid: grid does not match: plan has {g.rows} x {g.cols} cells of {g.cell_size_m:g} m "
                          f"({cells} cells in its timeline), mission has {grid.rows} x {grid.cols} cells of "
                          f"{grid.cell_size_m:g} m")
        ok = False
    return ok


def _check_plan(pd, plan: Plan, problem: Problem, mission_required: int, feasible: bool,
                out: DocumentReport) -> ValidationReport:
    """The routes (the validator) and the plan block's own claims."""
    err = out.errors.append
    target = pd.required_cells
    best_effort_aim = not feasible and pd.status == "infeasible"
    if target > mission_required or (target < mission_required and not best_effort_aim):
        err(f"plan.required_cells: {target} claimed, the mission's ERR needs {mission_required} (only a best "
            f"effort that cannot reach ERR aims lower; here plan.status is {pd.status!r}, summary.feasible "
            f"is {str(feasible).lower()})")
        target = mission_required
    if pd.fleet_size != len(pd.robots):
        err(f"plan.fleet_size: {pd.fleet_size} claimed, the plan has {len(pd.robots)} robots")
    for ri, r in enumerate(pd.robots):  # swaps name legs of the route, each once, in order
        if list(r.swap_legs) != sorted(set(r.swap_legs)) or any(i >= len(r.legs) for i in r.swap_legs):
            err(f"plan.robots.{ri}.swap_legs: {list(r.swap_legs)[:6]} are not distinct leg indices in order "
                f"(the route has {len(r.legs)} legs)")
    _check_sensed_legs(pd, err)
    rep = validate_plan(replace(problem, required_cells=min(target, mission_required)), plan)
    if rep.shortfalls:  # the plan's own target is not met by its routes: a false claim
        rep.errors.remove(rep.shortfalls[0])
        err(f"plan.required_cells: the plan claims to reach {target} cells, its routes explore {rep.explored_cells}")
    out.errors.extend(rep.errors)
    if rep.errors:
        return rep
    M, lb, meets = plan.mission_epochs, pd.lower_bound_epochs, rep.explored_cells >= mission_required
    if lb is not None and meets and lb > M:
        err(f"plan.lower_bound_epochs: {lb} claimed, above the plan's own mission time of {M} epochs")
    if pd.status == "optimal" and lb != M:
        err(f"plan.status: 'optimal' needs the proven bound to equal the mission time ({M}), the bound is {lb}")
    if pd.status == "feasible" and lb is not None and lb >= M:
        err(f"plan.status: 'feasible' (not proven optimal) with a bound of {lb} epochs = the mission time {M}")
    if pd.status == "infeasible" and meets:
        err(f"plan.status: 'infeasible' but the plan meets ERR ({rep.explored_cells} cells)")
    if not meets:
        out.shortfalls.append(f"ERR not met: {rep.explored_cells} cells explored, {mission_required} required "
                              "(a best effort: valid, but short of the goal)")
    return rep


def _check_summary(s, pd, plan: Plan | None, rep, mission, full: Problem, problem_of, out: DocumentReport) -> None:
    """Every field of the summary block against the mission and the (re-checked) plan."""
    from sarplan.problem import reachable_cells

    spec, grid = mission.spec, full.grid
    claim = _Claims(out.errors, "summary")
    trt, epoch_s = mission.trt_epochs, full.epoch_s  # epoch_s: the planning step (the epoch in epoch timing)
    claim.eq("err_fraction", s.err_fraction, spec.err, tol=FRACTION_TOL)
    claim.eq("trt_epochs", s.trt_epochs, trt)
    claim.eq("trt_s", s.trt_s, trt * epoch_s, tol=1e-9 * trt * epoch_s)
    claim.eq("tfs", s.tfs, spec.tfs)
    claim.eq("timing", s.timing, spec.timing)
    claim.eq("epoch_s", s.epoch_s, spec.epoch_s)
    claim.eq("step_s", s.step_s, epoch_s)
    claim.eq("grid.explorable_cells", s.grid.explorable_cells, int(grid.explorable.sum()))
    claim.eq("grid.blocked_cells", s.grid.blocked_cells, int(grid.blocked.sum()))
    claim.eq("grid.reachable_cells", s.grid.reachable_cells, int(reachable_cells(mission, grid, full.costs).sum()))
    claim.eq("grid.required_cells", s.grid.required_cells, full.required_cells)
    claim.eq("grid.crs", s.grid.crs, grid.crs)
    claim.eq("conventions.moves", s.conventions.moves, spec.conventions.moves)
    claim.eq("conventions.start_explored", s.conventions.start_explored, spec.conventions.start_explored)
    claim.eq("conventions.err_of", s.conventions.err_of, spec.conventions.err_of)
    ok_plan = plan is not None and rep is not None and not rep.errors
    meets_trt = ok_plan and rep.explored_cells >= full.required_cells and plan.done_by(trt)
    claim.eq("feasible", s.feasible, bool(meets_trt) if ok_plan else s.feasible)
    if s.feasible and plan is None:
        out.errors.append("summary.feasible: true, but the file holds no plan")
    basis = full.basis_cells
    if s.feasible and ok_plan:
        M = plan.mission_epochs
        claim.eq("fleet_size", s.fleet_size, plan.fleet_size)
        claim.eq("mission_epochs", s.mission_epochs, M)
        claim.eq("mission_time_s", s.mission_time_s, M * epoch_s, tol=1e-9 * max(1.0, M * epoch_s))
        claim.eq("explored_fraction", s.explored_fraction, round(rep.explored_cells / basis, 6), tol=FRACTION_TOL)
        claim.eq("lower_bound_epochs", s.lower_bound_epochs, pd.lower_bound_epochs, source="plan.lower_bound_epochs")
        _check_seconds(claim, "", s, epoch_s)
        claim.eq("status", s.status, pd.status, source="plan.status")
        claim.eq("method", s.method, pd.method, source="plan.method")
        claim.energies("energy_J", s.energy_J, [r.energy_J for r in plan.routes])
        claim.eq("robots", s.robots, [r.robot_id for r in plan.routes])
    elif not s.feasible:
        for name in ("fleet_size", "mission_epochs", "mission_time_s", "explored_fraction", "lower_bound_epochs",
                     "lower_bound_s", "gap", "gap_s", "method", "energy_J"):
            claim.eq(name, getattr(s, name), None)
        claim.eq("robots", s.robots, [])
    if s.feasible and s.reason:
        out.errors.append(f"summary.reason: a feasible answer gives no reason, found {s.reason[:40]!r}")
    _check_tried(s, pd, plan, rep, ok_plan, full, trt, epoch_s, problem_of, out)


def _proven_too_small(e, trt: int) -> bool:
    """The fleet-size record proves its robots cannot meet ERR within TRT."""
    return e.status in ("infeasible", "skipped") or (e.lower_bound_epochs is not None and e.lower_bound_epochs > trt)


def _check_tried(s, pd, plan, rep, ok_plan, full: Problem, trt, epoch_s, problem_of, out) -> None:
    """``per_fleet_size``, the verdict and the best efforts: in order, consistent, and the
    entry the plan comes from agrees with the plan."""
    claim = _Claims(out.errors, "summary")
    tfs = len(full.robots)
    sizes = [e.fleet_size for e in s.per_fleet_size]
    if not sizes or sizes != list(range(1, len(sizes) + 1)) or sizes[-1] > tfs:
        out.errors.append(f"summary.per_fleet_size: fleet sizes {sizes[:12]} are not 1, 2, ... up to at most TFS {tfs}")
        return
    if not s.feasible and sizes[-1] != tfs:
        out.errors.append(f"summary.per_fleet_size: no answer, but only fleet sizes up to {sizes[-1]} of TFS {tfs} tried")
    for i, e in enumerate(s.per_fleet_size):
        where = f"per_fleet_size.{i}"
        _check_entry(claim, where, e, epoch_s, trt)
        if e.robots[: i] != s.per_fleet_size[i - 1].robots if i else False:
            out.errors.append(f"summary.{where}.robots: not the robots of fleet size {i} plus one")
        if e.meets_trt and i < len(sizes) - 1:
            out.errors.append(f"summary.{where}: {e.fleet_size} robots meet ERR within TRT, yet a larger fleet was tried")
    _check_skipped(s, full, trt, problem_of, out)
    before = s.per_fleet_size[:-1] if s.feasible else s.per_fleet_size
    proven = all(_proven_too_small(e, trt) for e in before)
    alike = len({(r.profile, r.start_cell, r.battery_J, r.free_from) for r in full.robots}) == 1
    _check_composition_present(s, full, problem_of, out)
    if s.composition is not None:  # the composition search proves (or not) every smaller composition
        proven = proven and s.composition.minimal_proven
        alike = True
        _check_composition(s, full, problem_of, trt, out)
    claim.eq("minimal_fleet_proven", s.minimal_fleet_proven, proven and (alike or not s.feasible))
    verdict = "feasible" if s.feasible else "infeasible" if proven else "undecided"
    claim.eq("verdict", s.verdict, verdict)
    if not s.feasible:
        claim.eq("status", s.status, verdict)
    last = s.per_fleet_size[-1]
    if s.feasible and not last.meets_trt and s.best_effort is None:
        out.errors.append("summary.per_fleet_size.last: the answer comes from no fleet size tried and no best effort")
    if s.feasible and s.max_coverage is not None:
        out.errors.append("summary.max_coverage: present, but the answer is feasible")
    chosen, where = _source_entry(s)
    if chosen is None:
        if plan is not None:
            out.errors.append("summary.best_effort and summary.max_coverage are both missing, but the file holds a "
                              "plan that no fleet size of the summary made")
        return
    if where != "per_fleet_size.last":
        _check_entry(claim, where, chosen, epoch_s, trt)
        claim.eq(f"{where}.fleet_size", chosen.fleet_size, tfs)
    if plan is None or not ok_plan:
        return
    _check_source(claim, where, chosen, s, pd, plan, rep, full, trt)


def _source_entry(s):
    """The summary entry the file's plan comes from, and its name."""
    if s.feasible:
        if s.per_fleet_size[-1].meets_trt or s.best_effort is None:
            return s.per_fleet_size[-1], "per_fleet_size.last"
        return s.best_effort, "best_effort"
    if s.best_effort is not None:
        return s.best_effort, "best_effort"
    if s.max_coverage is not None and s.max_coverage.fleet_size is not None:
        return s.max_coverage, "max_coverage"
    return None, ""


# --- fleet composition: summary.composition ---
def _composition_classes(full: Problem, costs_of: dict[str, float]) -> list[list[str]]:
    """The pool's classes re-derived from the mission: robots alike but for their charge
    (cost table, start, time free, cost), each most charge first (then by name)."""
    groups: dict[tuple, list] = {}
    for r in full.robots:
        groups.setdefault((r.profile, r.start_cell, r.free_from, costs_of[r.robot_id]), []).append(r)
    return sorted(([r.robot_id for r in sorted(g, key=lambda r: (-r.battery_J, r.robot_id))]
                   for g in groups.values()), key=lambda ids: ids[0])


def _check_composition(s, full: Problem, problem_of, trt: int, out) -> None:
    """The composition block: its classes, that each row sends the most charged robots of each
    class, that rows said ruled out by the bound are, the answer (fewest robots, then the
    preference), the Pareto flags, and that every smaller composition is proven impossible
    when it claims so."""
    from sarplan.solvers.bounds import lower_bound

    c, err = s.composition, out.errors.append
    costs_of = problem_of.costs_of
    classes = _composition_classes(full, costs_of)
    if sorted(sorted(k.robots) for k in c.classes) != sorted(sorted(k) for k in classes) or any(
            list(k.robots) not in classes for k in c.classes):
        err(f"summary.composition.classes: the mission's robots alike but for their charge are {classes[:4]}")
        return
    for i, k in enumerate(c.classes):
        if k.type != problem_of.types_of[k.robots[0]]:
            err(f"summary.composition.classes.{i}.type: {k.type!r} claimed, its robots are "
                f"{problem_of.types_of[k.robots[0]]!r}")
    _check_composition_counts(c, classes, err)
    counts_of = _counts_reader(classes)
    rows = []
    for i, row in enumerate(c.rows):
        where = f"summary.composition.rows.{i}"
        counts = counts_of(row.robots)
        if counts is None:
            err(f"{where}.robots: not the most charged robots of each class ({row.robots[:6]})")
            continue
        if row.reserve != len(full.robots) - len(row.robots):
            err(f"{where}.reserve: {row.reserve} claimed, {len(full.robots) - len(row.robots)} robots stay at base")
        if abs(row.cost - sum(costs_of[r] for r in row.robots)) > 1e-9 * max(1.0, row.cost):
            err(f"{where}.cost: {row.cost:g} claimed, its robots cost {sum(costs_of[r] for r in row.robots):g}")
        has_plan = row.status in ("answer", "feasible")
        if (row.mission_time_s is not None) != has_plan or (row.energy_J is not None) != has_plan:
            err(f"{where}: a mission time and an energy are given exactly for a composition meeting the goal")
            continue
        lb = lower_bound(problem_of(row.robots, f"{where}.robots")).lower_bound_epochs
        if (row.status == "bound") != (lb is None):  # a composition is solved only when its bound allows it
            err(f"{where}.status: {row.status!r}, but the lower bound {'does not rule' if lb is not None else 'rules'} "
                f"out {row.robots[:6]}")
        elif has_plan and not lb * full.epoch_s - 1e-6 <= row.mission_time_s <= trt * full.epoch_s + 1e-6:
            err(f"{where}.mission_time_s: {row.mission_time_s:g} s, outside its lower bound "
                f"{lb * full.epoch_s:g} s .. TRT {trt * full.epoch_s:g} s")
        rows.append((counts, row))
    _check_composition_answer(s, c, rows, err)
    proof = _composition_proof(rows, classes, full, trt)
    if c.minimal_proven != (proof == ""):
        err(f"summary.composition.minimal_proven: plan file says {str(c.minimal_proven).lower()}, "
            + (proof if proof else "every smaller composition is covered by one proven impossible"))


def _check_composition_present(s, full: Problem, problem_of, out) -> None:
    """A composition block exactly when the fleet's robots are not all alike (figures, start,
    charge, time free, cost) and their compositions are not too many to search."""
    import math

    from sarplan.fleet.composition import MAX_COMPOSITIONS

    classes = _composition_classes(full, problem_of.costs_of)
    alike = len({(r.profile, r.start_cell, r.battery_J, r.free_from, problem_of.costs_of[r.robot_id])
                 for r in full.robots}) == 1
    searched = not alike and math.prod(len(k) + 1 for k in classes) - 1 <= MAX_COMPOSITIONS
    if searched and s.composition is None:
        out.errors.append("summary.composition: missing, but the fleet's robots are not all alike: the sizer "
                          "searches their compositions")
    elif not searched and s.composition is not None:
        out.errors.append("summary.composition: given, but the fleet is sized by joining order (its robots are "
                          "all alike, or too many compositions)")


def _check_composition_counts(c, classes, err) -> None:
    """The search's counts: as many compositions as the classes give, as many solved and
    undecided as the rows say, every composition counted once."""
    import math

    total = math.prod(len(k) + 1 for k in classes) - 1
    solved = sum(1 for r in c.rows if r.status != "bound")
    for name, claimed, true in (("compositions", c.compositions, total), ("solved", c.solved, solved),
                                ("undecided", c.undecided, sum(1 for r in c.rows if r.status == "undecided"))):
        if claimed != true:
            err(f"summary.composition.{name}: plan file says {claimed}, the true value is {true}")
    parts = c.solved + c.ruled_out_by_bound + c.not_needed + c.not_reached
    if parts != c.compositions:
        err(f"summary.composition.ruled_out_by_bound: solved, ruled out, not needed and not reached add up to "
            f"{parts}, not the {c.compositions} compositions (not_needed {c.not_needed}, not_reached {c.not_reached})")
    if c.ruled_out_by_bound < len(c.rows) - solved or c.bounds < len(c.rows) - solved:
        err(f"summary.composition.ruled_out_by_bound: {c.ruled_out_by_bound} (from {c.bounds} bounds), fewer than "
            f"the {len(c.rows) - solved} rows ruled out by their bound")


def _counts_reader(classes: list[list[str]]):
    """robots -> count per class, or None when they are not the most charged of each class."""
    def counts(robots):
        got = set(robots)
        if len(got) != len(robots):
            return None
        out = tuple(sum(1 for r in k if r in got) for k in classes)
        return out if got == {r for k, n in zip(classes, out) for r in k[:n]} and sum(out) else None
    return counts


def _check_composition_answer(s, c, rows, err) -> None:
    """The answer row: the summary's robots, fewest robots, then cost and the preference; the Pareto flags."""
    feas = [(k, r) for k, r in rows if r.status in ("answer", "feasible")]
    answers = [(k, r) for k, r in rows if r.status == "answer"]
    # feasible without an answer row: the search ran out of time and the whole fleet's best effort answers
    from_best_effort = s.feasible and c.answer is None and s.best_effort is not None
    if len(answers) != (1 if s.feasible and not from_best_effort else 0) or (
            c.answer is not None and not s.feasible) or (s.feasible and c.answer is None and not from_best_effort):
        err(f"summary.composition.answer: {len(answers)} answer rows and answer {c.answer!r} for a "
            f"{'feasible' if s.feasible else 'not feasible'} summary")
        return
    if answers:
        _, a = answers[0]
        if list(a.robots) != list(c.answer) or not set(s.robots) <= set(a.robots):
            err(f"summary.composition.answer: {c.answer[:6]} is not the answer row's robots, or does not hold "
                f"summary.robots {s.robots[:6]}")
        if s.mission_time_s is not None and abs(a.mission_time_s - s.mission_time_s) > 1e-6 * max(1.0, a.mission_time_s):
            err(f"summary.composition.answer: mission time {a.mission_time_s:g} s, the summary says {s.mission_time_s:g} s")
        spent = sum(s.energy_J or [])  # the robots sent; robots left at base spent nothing on the plan's routes
        if a.energy_J < spent - ENERGY_TOL_J * len(a.robots) or (
                len(s.robots) == len(a.robots) and a.energy_J > spent + ENERGY_TOL_J * len(a.robots)):
            err(f"summary.composition.answer: energy {a.energy_J:g} J, the plan's robots spend {spent:g} J")
        pick = (lambda r: (r.cost, r.mission_time_s, r.energy_J)) if c.prefer == "time" else (
            lambda r: (r.cost, r.energy_J, r.mission_time_s))
        better = [r for _, r in feas if len(r.robots) < len(a.robots) or (
            len(r.robots) == len(a.robots) and pick(r) < pick(a))]
        if better:
            err(f"summary.composition.answer: {better[0].robots[:6]} also meets the goal with fewer robots, or as "
                f"many and a better {c.prefer} (or cost)")
    key = {i: (len(r.robots), r.mission_time_s, r.energy_J) for i, (_, r) in enumerate(feas)}
    for i, (_, r) in enumerate(feas):
        beaten = any(all(x <= y for x, y in zip(key[j], key[i])) and key[j] != key[i] for j in key)
        if r.pareto == beaten:
            err(f"summary.composition.rows: {r.robots[:6]} pareto {str(r.pareto).lower()}, but it is "
                f"{'' if beaten else 'not '}beaten in robots, time and energy at once")
    for _, r in rows:
        if r.pareto and r.status not in ("answer", "feasible"):
            err(f"summary.composition.rows: {r.robots[:6]} on the Pareto front without meeting the goal")


def _composition_proof(rows, classes, full: Problem, trt: int) -> str:
    """'' when every composition of fewer robots than the answer (all, without one) is covered
    by a row proven impossible: the same, or it plus robots that can wait at their start
    through TRT (a plan for it would be one for the row, the added robots waiting); else the
    first composition that is not."""
    import itertools

    proven = [k for k, r in rows if r.status in ("bound", "infeasible")]
    by_id = {r.robot_id: r for r in full.robots}
    waits = lambda r: r.battery_J - r.reserve_J >= trt * full.costs[r.profile].base_epoch_J  # noqa: E731
    waitable = [next((i for i, rid in enumerate(k) if not waits(by_id[rid])), len(k)) for k in classes]
    answer = next((k for k, r in rows if r.status == "answer"), None)
    limit = sum(answer) - 1 if answer is not None else len(full.robots)
    for counts in itertools.product(*(range(len(k) + 1) for k in classes)):
        if not 1 <= sum(counts) <= limit:
            continue
        if not any(all(x == t or x < t <= w for x, t, w in zip(counts, p, waitable)) for p in proven):
            return f"but the composition {counts} (per class) is not covered by one proven impossible"
    return ""


# --- end fleet composition ---


def _check_source(claim, where, chosen, s, pd, plan, rep, full: Problem, trt, plan_name: str = "plan") -> None:
    """The entry the plan comes from: same mission time and figures; an answer may leave robots
    that explore nothing at base (its robots are a subset of the entry's)."""
    M, basis = plan.mission_epochs, full.basis_cells
    ids = [r.robot_id for r in plan.routes]
    if not set(ids) <= set(chosen.robots):
        claim.errors.append(f"summary.{where}.robots: the plan's robots {ids[:6]} are not among them")
        return
    if ids != [rid for rid in chosen.robots if rid in ids]:
        claim.errors.append(f"{plan_name}.robots: the robots {ids[:6]} are not in the order they joined the fleet "
                            f"(summary.{where}.robots)")
    if not s.feasible:
        claim.eq(f"{where}.robots", chosen.robots, ids)
    claim.eq(f"{where}.status", chosen.status, pd.status, source=f"{plan_name}.status")
    claim.eq(f"{where}.method", chosen.method, pd.method, source=f"{plan_name}.method")
    claim.eq(f"{where}.mission_epochs", chosen.mission_epochs, M)
    claim.eq(f"{where}.explored_fraction", chosen.explored_fraction, round(rep.explored_cells / basis, 6),
             tol=FRACTION_TOL)
    claim.eq(f"{where}.lower_bound_epochs", chosen.lower_bound_epochs, pd.lower_bound_epochs,
             source=f"{plan_name}.lower_bound_epochs")
    claim.eq(f"{where}.energy_status", chosen.energy_status, pd.energy_status, source=f"{plan_name}.energy_status")
    at = {rid: i for i, rid in enumerate(chosen.robots)}
    if chosen.energy_J is None or len(chosen.energy_J) != len(chosen.robots):
        claim.errors.append(f"summary.{where}.energy_J: one energy per robot expected")
    else:
        claim.energies(f"{where}.energy_J", [chosen.energy_J[at[i]] for i in ids], [r.energy_J for r in plan.routes])
    meets = rep.explored_cells >= full.required_cells
    claim.eq(f"{where}.meets_trt", chosen.meets_trt, bool(meets and plan.done_by(trt)))
    if where == "best_effort":
        claim.eq(f"{where}.meets_err", chosen.meets_err, bool(meets))
    if where == "max_coverage":
        claim.eq(f"{where}.explored_cells", chosen.explored_cells, rep.explored_cells)
        claim.eq(f"{where}.explored_fraction_by_trt", chosen.explored_fraction_by_trt,
                 round(rep.explored_cells / max(1, basis), 6), tol=FRACTION_TOL)
        _check_coverage_bound(claim, where, chosen.bound_cells, rep.explored_cells, full, trt)
        if M > trt:
            claim.errors.append(f"summary.{where}: the plan ends at epoch {M}, after the TRT of {trt} epochs")


def _check_coverage_bound(claim, where: str, bound: int | None, explored: int, full: Problem, trt: int) -> None:
    """The most-coverage bound lies between what the plan explores and the lower bound's own
    coverage bound (the planner may prove less with its solves; it can never prove more)."""
    from sarplan.solvers.bounds import coverage_upper_bound

    if bound is None:
        return
    cap = int(coverage_upper_bound(replace(full, horizon_epochs=trt), trt).max())
    if not explored <= bound <= cap:
        claim.errors.append(f"summary.{where}.bound_cells: {bound} claimed, but it lies between the {explored} cells "
                            f"the plan explores and the coverage bound of {cap} cells by TRT")


def _check_skipped(s, full: Problem, trt: int, problem_of, out) -> None:
    """Fleet sizes claimed "skipped": the largest one's own bound must exclude it; smaller ones
    are its prefixes, excluded with it when every robot can wait at its start through TRT
    (a plan for fewer robots is one for more with robots waiting), else bounded one by one."""
    from sarplan.solvers.bounds import lower_bound

    skipped = [(i, e) for i, e in enumerate(s.per_fleet_size) if e.status == "skipped"]
    if not skipped:
        return
    i_max, top = skipped[-1]
    top_problem = problem_of(top.robots)
    if lower_bound(top_problem).lower_bound_epochs is not None:
        out.errors.append(f"summary.per_fleet_size.{i_max}.status: 'skipped', but the lower bound does not exclude "
                          f"{top.fleet_size} robots")
        return
    can_pad = all(r.battery_J - r.reserve_J >= trt * top_problem.costs[r.profile].base_epoch_J
                  for r in top_problem.robots)
    for i, e in skipped[:-1]:
        if e.robots != top.robots[: len(e.robots)]:
            out.errors.append(f"summary.per_fleet_size.{i}.robots: a skipped size must be the first robots of "
                              f"fleet size {top.fleet_size}")
        elif not can_pad and lower_bound(problem_of(e.robots)).lower_bound_epochs is not None:
            out.errors.append(f"summary.per_fleet_size.{i}.status: 'skipped', but the lower bound does not exclude "
                              f"{e.fleet_size} robots")


def _check_entry(claim, where: str, e, epoch_s: float, trt: int) -> None:
    """One fleet size's record: derived fields agree with each other."""
    has_plan = e.mission_epochs is not None
    if len(e.robots) != e.fleet_size or len(set(e.robots)) != len(e.robots):
        claim.errors.append(f"summary.{where}.robots: {len(e.robots)} distinct robots expected, one per robot of "
                            f"fleet size {e.fleet_size}")
    for name in ("mission_time_s", "explored_fraction", "energy_J", "energy_status"):
        if (getattr(e, name) is not None) != has_plan:
            claim.errors.append(f"summary.{where}.{name}: {'missing' if has_plan else 'given'} for a fleet size "
                                f"{'with' if has_plan else 'without'} a plan")
    if (e.gap is not None) != (has_plan and e.lower_bound_epochs is not None):
        claim.errors.append(f"summary.{where}.gap: a gap is given exactly when there are a plan and a bound")
    if e.meets_trt and (not has_plan or e.mission_epochs > trt):
        claim.errors.append(f"summary.{where}.meets_trt: true, but the fleet size has no plan within TRT")
    _check_seconds(claim, f"{where}.", e, epoch_s)
    if has_plan:
        claim.eq(f"{where}.mission_time_s", e.mission_time_s, e.mission_epochs * epoch_s,
                 tol=1e-9 * max(1.0, e.mission_epochs * epoch_s))
        if e.status in ("skipped", "time_limit"):
            claim.errors.append(f"summary.{where}.status: {e.status!r} for a fleet size with a plan")
    elif e.status in ("optimal", "feasible"):
        claim.errors.append(f"summary.{where}.status: {e.status!r} for a fleet size without a plan")
    if (e.status == "skipped") != (e.method == "bound") or (e.status == "skipped" and e.lower_bound_epochs is not None):
        claim.errors.append(f"summary.{where}: a fleet size skipped by the bound has method 'bound' and no "
                            f"bound in epochs (found {e.method!r}, {e.lower_bound_epochs})")


def _check_seconds(claim, where: str, e, step_s: float) -> None:
    """The bound and gap of a record in seconds, and its relative gap, agree with its steps."""
    lb, M = e.lower_bound_epochs, e.mission_epochs
    claim.eq(f"{where}lower_bound_s", e.lower_bound_s, None if lb is None else lb * step_s,
             tol=1e-9 * max(1.0, (lb or 0) * step_s))
    has_gap = lb is not None and M is not None
    claim.eq(f"{where}gap", e.gap, _gap(M, lb) if has_gap else None, tol=FRACTION_TOL)
    claim.eq(f"{where}gap_s", e.gap_s, max(0, M - lb) * step_s if has_gap else None,
             tol=1e-9 * max(1.0, (M or 0) * step_s))


def _gap(M: int, lb: int) -> float:
    return 0.0 if M <= 0 else round(max(0.0, (M - lb) / M), 6)


@dataclass
class _Claims:
    """Compare a claimed value with the true one; one error line per false claim."""

    errors: list[str]
    prefix: str

    def eq(self, name: str, claimed, actual, tol: float = 0.0, source: str = "") -> None:
        """``source``: the other field of the file ``actual`` comes from (neither can be re-derived)."""
        if not _same(claimed, actual, tol):
            truth = f"{source} says" if source else "the true value is"
            self.errors.append(f"{self.prefix}.{name}: plan file says {_show(claimed)}, {truth} {_show(actual)}")

    def energies(self, name: str, claimed, actual: list[float]) -> None:
        if claimed is None or len(claimed) != len(actual) or any(
                not abs(c - a) <= ENERGY_TOL_J for c, a in zip(claimed, actual)):
            self.errors.append(f"{self.prefix}.{name}: plan file says {_show(claimed)}, the routes spend "
                               f"{_show([round(a, 3) for a in actual])}")


def _same(claimed, actual, tol: float) -> bool:
    """Equal (numbers within ``tol``; true is not 1, 1 is not None)."""
    def numeric(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if numeric(claimed) and numeric(actual):
        return abs(claimed - actual) <= tol
    return type(claimed) is type(actual) and claimed == actual


def _show(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def check_plan_file(doc, mission, grid, costs, source: str, require_trt: bool = False):
    """Everything ``sarplan validate`` checks of a parsed plan file, for a mission on its grid:
    (report, the file's plan, its problem). A robot the mission does not have raises
    ``InputError`` naming ``source`` and the field (the plan is not this mission's)."""
    from sarplan.problem import build_problem, problem_of_robots
    from sarplan.report import plan_from_document

    built = {}

    def problem_of(ids=None, field: str = "summary.per_fleet_size.robots"):
        """The mission's problem for these robot ids (None: the whole fleet as listed)."""
        key = None if ids is None else tuple(ids)
        if key not in built:
            built[key] = (build_problem(mission, mission.spec.tfs, grid, costs) if key is None else
                          problem_of_robots(mission, grid, costs, key, source, field))
        return built[key]

    problem_of.costs_of = {m.robot_id: m.cost for m in mission.fleet}  # fleet.N.cost per robot (composition)
    problem_of.types_of = {m.robot_id: m.profile.name for m in mission.fleet}
    plan = plan_from_document(doc)
    problem = None
    if plan is not None:
        problem = problem_of([r.robot_id for r in plan.routes], "plan.robots")
        plan = replace(plan, n_explorable=problem.basis_cells)
    return check_document(doc, mission, problem, plan, problem_of, require_trt=require_trt), plan, problem
