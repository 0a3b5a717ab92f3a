"""The plan file (plan.json) as a strict schema: every field sarplan writes, and nothing else.

``read_plan_document`` parses a plan file against this schema: an unknown key at any
level (a typo such as ``energy_j``), a missing field, a wrong type (``true`` is not 1,
``"no"`` is not false), NaN or an infinity, an integer beyond 64 bits are each reported
as ``file: field 'a.b.c': reason`` and raise ``InputError`` (exit code 2). Whether the
values are *true* for a mission is the validator's job (``sarplan.validate.document``).

Keep this schema in step with ``plan_document`` / ``summary`` / ``plan_to_dict``: a field
written there and missing here makes every plan file invalid (the tests catch it).
"""

from __future__ import annotations

import json
from typing import Annotated, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr, ValidationError

from sarplan.errors import InputError

SCHEMA_VERSION = "sarplan.plan/3"
MAX_LINES = 20  # at most this many problems are listed, then a count of the rest

Int = Annotated[StrictInt, Field(ge=0, le=2**63 - 1)]  # counts, cells, epochs: 0 .. int64
PosInt = Annotated[StrictInt, Field(ge=1, le=2**63 - 1)]
MAX_MAGNITUDE = 1e18  # no energy (J), time (s) or length (m) of a plan comes near this
Num = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]  # finite
NonNeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_MAGNITUDE)]
Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
PlanStatus = Literal["optimal", "feasible", "infeasible"]  # statuses a solve that has a plan can end with
AnyStatus = Literal["optimal", "feasible", "infeasible", "time_limit", "skipped"]


class _Doc(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class MissionDoc(_Doc):
    """Which mission the plan answers: its name and a fingerprint of its problem."""

    name: StrictStr
    fingerprint: Annotated[StrictStr, Field(pattern=r"^sha256:[0-9a-f]{64}$")]


class GridDoc(_Doc):
    rows: PosInt
    cols: PosInt
    cell_size_m: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=MAX_MAGNITUDE)]
    explorable_cells: Int
    blocked_cells: Int
    reachable_cells: Int
    required_cells: Int
    crs: Optional[StrictStr]


class ConventionsDoc(_Doc):
    moves: Literal["paper", "physical"]
    start_explored: StrictBool
    err_of: Literal["explorable", "reachable"]


class FleetEntryDoc(_Doc):
    """One fleet size tried (``summary.per_fleet_size``)."""

    fleet_size: PosInt
    robots: list[StrictStr]
    status: AnyStatus
    meets_trt: StrictBool
    method: StrictStr
    mission_epochs: Optional[Int]
    mission_time_s: Optional[NonNeg]
    explored_fraction: Optional[Fraction]
    lower_bound_epochs: Optional[Int]
    lower_bound_s: Optional[NonNeg]
    gap: Optional[Fraction]
    gap_s: Optional[NonNeg]
    solve_time_s: NonNeg
    energy_J: Optional[list[NonNeg]]
    energy_status: Optional[StrictStr]
    reason: StrictStr


class BestEffortDoc(FleetEntryDoc):
    """All TFS robots with a longer horizon: the earliest they meet ERR beyond TRT."""

    meets_err: StrictBool


class MaxCoverageDoc(_Doc):
    """All TFS robots: the most cells they explore by TRT, and the bound on that number
    (the fleet-size fields are null when no plan explores anything)."""

    fleet_size: Optional[PosInt]
    robots: Optional[list[StrictStr]]
    status: Optional[AnyStatus]
    meets_trt: Optional[StrictBool]
    method: Optional[StrictStr]
    mission_epochs: Optional[Int]
    mission_time_s: Optional[NonNeg]
    explored_fraction: Optional[Fraction]
    lower_bound_epochs: Optional[Int]
    lower_bound_s: Optional[NonNeg]
    gap: Optional[Fraction]
    gap_s: Optional[NonNeg]
    solve_time_s: Optional[NonNeg]
    energy_J: Optional[list[NonNeg]]
    energy_status: Optional[StrictStr]
    reason: Optional[StrictStr]
    explored_cells: Int
    explored_fraction_by_trt: Fraction
    bound_cells: Optional[Int]


class CompositionRowDoc(_Doc):
    """One composition solved or ruled out by its own bound (``summary.composition.rows``)."""

    robots: list[StrictStr]
    status: Literal["answer", "feasible", "infeasible", "undecided", "bound"]
    mission_time_s: Optional[NonNeg]
    energy_J: Optional[NonNeg]
    cost: NonNeg
    reserve: Int  # robots of the pool left at base
    pareto: StrictBool
    reason: StrictStr


class CompositionClassDoc(_Doc):
    type: StrictStr
    robots: list[StrictStr]  # most charge first


class CompositionDoc(_Doc):
    """The composition search: which robots to send and what was proven of the others."""

    prefer: Literal["time", "energy"]
    classes: list[CompositionClassDoc]
    answer: Optional[list[StrictStr]]
    rows: list[CompositionRowDoc]
    compositions: Int
    bounds: Int
    solved: Int
    ruled_out_by_bound: Int
    not_needed: Int
    undecided: Int
    not_reached: Int
    minimal_proven: StrictBool


class SummaryDoc(_Doc):
    """The answer (what ``sarplan plan --json`` prints)."""

    mission: StrictStr
    feasible: StrictBool
    verdict: Literal["feasible", "infeasible", "undecided"]
    fleet_size: Optional[PosInt]
    mission_epochs: Optional[Int]
    mission_time_s: Optional[NonNeg]
    explored_fraction: Optional[Fraction]
    lower_bound_epochs: Optional[Int]
    lower_bound_s: Optional[NonNeg]
    gap: Optional[Fraction]
    gap_s: Optional[NonNeg]
    status: Literal["optimal", "feasible", "infeasible", "time_limit", "skipped", "undecided"]
    method: Optional[StrictStr]
    minimal_fleet_proven: StrictBool
    reason: StrictStr
    err_fraction: Fraction
    trt_epochs: PosInt
    trt_s: NonNeg
    tfs: PosInt
    timing: Literal["continuous", "epochs"]
    epoch_s: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=MAX_MAGNITUDE)]
    step_s: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=MAX_MAGNITUDE)]
    grid: GridDoc
    conventions: ConventionsDoc
    energy_J: Optional[list[NonNeg]]
    robots: list[StrictStr]
    per_fleet_size: list[FleetEntryDoc]
    solve_time_s: NonNeg
    notes: list[StrictStr]
    best_effort: Optional[BestEffortDoc] = None
    max_coverage: Optional[MaxCoverageDoc] = None
    composition: Optional[CompositionDoc] = None  # present when the fleet's robots are not all alike


Leg = tuple[Int, Int, Int, PosInt, StrictBool]  # start_epoch, from_cell, to_cell, epochs, explores


class RobotDoc(_Doc):
    robot_id: StrictStr
    profile: StrictStr
    start_cell: Int
    energy_J: Num
    legs: list[Leg]
    battery_J: list[Num]
    # return section (docs/return.md); absent where the mission has none
    off_epoch: Optional[Int] = None  # step from which the robot is powered down
    swap_legs: list[Int] = []  # indices of the legs that are battery swaps at a depot
    no_return: list[tuple[Int, Int, Annotated[StrictInt, Field(ge=-1, le=2**63 - 1)]]] = []  # step, cell, latest step
    # areas explored from their edge (docs/zones.md): [leg index, [edge cells its arrival senses]]
    sensed_legs: list[tuple[Int, Annotated[list[Int], Field(min_length=1)]]] = []


class PlanDoc(_Doc):
    """The chosen plan: routes, coverage and what was proven about it."""

    fleet_size: PosInt
    mission_epochs: Int
    required_cells: Int
    status: PlanStatus
    method: StrictStr
    lower_bound_epochs: Optional[Int]
    energy_status: StrictStr
    coverage: list[Int]
    explored_epoch: list[Annotated[StrictInt, Field(ge=-1, le=2**63 - 1)]]
    robots: list[RobotDoc]
    end_epochs: Optional[Int] = None  # return plans: the step every robot is back at a depot


FixedName = Literal["plan.json", "paths.csv", "coverage.csv", "coverage.png", "coverage.svg", "map.png",
                    "map.svg", "robot_curves.png", "robot_curves.svg", "report.html", "mission.kml", "paths.geojson",
                    "cells.geojson", "elevation.tif", "slope.tif"]
RobotFile = Annotated[StrictStr, Field(pattern=r"^robots/[A-Za-z0-9][A-Za-z0-9._-]*\.(path\.json|path\.yaml|nav2\.yaml|waypoints\.csv)$")]
OutputName = Union[FixedName, RobotFile]  # fixed names, and per-robot exports (sarplan.export.robot_files)


class PlanDocument(_Doc):
    """The whole plan file."""

    schema_version: Literal["sarplan.plan/3"]
    mission: MissionDoc
    files: list[OutputName]  # the output set this file belongs to (written together)
    summary: SummaryDoc
    plan: Optional[PlanDoc]
    max_coverage_plan: Optional[PlanDoc]  # the most-coverage best effort when it is not ``plan``


class _Pairs(dict):
    """A JSON object that remembers the first key given twice in it."""

    duplicate: str | None = None

    @classmethod
    def of(cls, pairs: list) -> "_Pairs":
        d = cls()
        for key, value in pairs:
            if key in d and d.duplicate is None:
                d.duplicate = key
            d[key] = value
        return d


def _first_duplicate(node, where: str = "") -> str | None:
    """Dotted path of the first key given twice anywhere in a parsed JSON document."""
    if isinstance(node, _Pairs) and node.duplicate is not None:
        return where + node.duplicate
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        found = _first_duplicate(value, f"{where}{key}.")
        if found:
            return found
    return None


def read_plan_document(text: str, source: str) -> PlanDocument:
    """Parse a plan file's text; InputError (one line per problem, field named) if it is not one."""
    try:
        raw = json.loads(text, object_pairs_hook=_Pairs.of)
        twice = _first_duplicate(raw)
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON: {exc}") from None
    except RecursionError:
        raise InputError(f"{source}: not valid JSON: nested too deeply") from None
    if twice:
        raise InputError(f"{source}: field '{twice}': given twice in one object (JSON readers disagree on "
                         "which counts); give each field once")
    if not isinstance(raw, dict):
        raise InputError(f"{source}: not a sarplan plan file (expected a JSON object)")
    version = raw.get("schema_version")
    if version != SCHEMA_VERSION:
        hint = " (written by an older sarplan: plan the mission again)" if version in ("sarplan.plan/1", "sarplan.plan/2") else ""
        raise InputError(f"{source}: field 'schema_version': expected {SCHEMA_VERSION!r}, found "
                         f"{json.dumps(version)[:60]}{hint}")
    try:
        return PlanDocument.model_validate_json(text)
    except ValidationError as exc:
        raise InputError(_format(source, exc)) from None


def _format(source: str, exc: ValidationError) -> str:
    lines = []
    for e in exc.errors(include_url=False):
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        if e["type"] == "extra_forbidden":
            msg = "unknown field (not part of a sarplan plan file; check the spelling)"
        elif e["type"] == "missing":
            msg = "missing"
        else:
            found = json.dumps(e.get("input"), default=str)
            msg = f"{e['msg'].replace('Input should be', 'expected')}, found {found[:40]}"
        lines.append(f"{source}: field '{loc}': {msg}")
    if len(lines) > MAX_LINES:
        lines = lines[:MAX_LINES] + [f"{source}: ... and {len(lines) - MAX_LINES} more problems"]
    return "\n".join(lines)
