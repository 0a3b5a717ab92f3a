"""Field events and the event file (YAML), validated strictly.

An event file::

    events:
      - {time_s: 30, kind: robot_lost, robot: wheeled-2}
      - {time_s: 10, kind: link_lost, robot: wheeled-1, until_s: 40}
      - {time_s: 20, kind: obstacle, cell: [2, 3], size_m: 1.0}
      - {time_s: 25, kind: battery_drain, robot: wheeled-1, percent: 30}
      - {time_s: 60, kind: robot_online, robot: wheeled-2}
    variation: {speed_percent: 5, power_percent: 5, friction_percent: 10}
    faults: {robot_loss_per_h: 2, link_loss_per_h: 6, link_loss_s: [10, 30]}

``faults`` (random events drawn per seeded run, ``execution/faults.py``) replaces the
mission's ``faults`` block; listed events apply as well.

Kinds: ``robot_lost``, ``battery_depleted``, ``battery_drain`` (its power is ``percent``
higher from then on), ``link_lost`` (until ``until_s``: no upload, no commands),
``obstacle`` (a cell; ``size_m`` at or above ``model.SMALL_OBSTACLE_M`` blocks it, below it
is crossed slower), ``obstacle_cleared`` (a cell an earlier obstacle event named is free again),
``robot_online`` (a lost robot is available again where it stands). A field another kind takes
(``until_s`` on an obstacle) is refused, not ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, Field, ValidationError, model_validator

from sarplan.errors import InputError, format_validation_error
from sarplan.fields import STRICT_CONFIG, Name, Real, Whole
from sarplan.io import load_yaml
from sarplan.mission.schema import FaultRates

MAX_EVENTS = 10_000
MAX_TIME_S = 10 * 24 * 3600.0


class _Strict(BaseModel):
    model_config = STRICT_CONFIG | {"frozen": True}


Time = Real(ge=0, le=MAX_TIME_S)
Percent = Real(ge=0, le=100)


NEEDS = {"robot_lost": ("robot",), "battery_depleted": ("robot",), "battery_drain": ("robot", "percent"),
         "link_lost": ("robot", "until_s"), "obstacle": ("cell", "size_m"), "obstacle_cleared": ("cell",),
         "robot_online": ("robot",)}  # the fields each kind takes (and needs)
NEEDS_ANY = frozenset().union(*NEEDS.values())  # every kind's fields


class Event(_Strict):
    """One field event at ``time_s`` (seconds from the mission start)."""

    time_s: Time
    kind: Literal["robot_lost", "battery_depleted", "battery_drain", "link_lost", "obstacle", "obstacle_cleared",
                  "robot_online"]
    robot: Optional[Name] = None
    until_s: Optional[Time] = None  # link_lost: when the link is back
    cell: Optional[tuple[Whole(ge=0), Whole(ge=0)]] = None  # obstacle, obstacle_cleared: [row, col]
    size_m: Optional[Real(gt=0, le=1000)] = None  # obstacle size
    percent: Optional[Real(gt=0, le=1000)] = None  # battery_drain: extra power, %

    @model_validator(mode="after")
    def _fields_of_kind(self) -> "Event":
        need = NEEDS[self.kind]
        article = "an" if self.kind[0] in "aeiou" else "a"
        for name in need:
            if getattr(self, name) is None:
                raise ValueError(f"{article} {self.kind} event needs '{name}'")
        for name in sorted(NEEDS_ANY - set(need)):  # a field of another kind would be silently ignored
            if getattr(self, name) is not None:
                hint = " (an obstacle_cleared event at a later time_s clears it)" if self.kind == "obstacle" else ""
                raise ValueError(f"'{name}' is not a field of {article} {self.kind} event (it takes "
                                 f"{', '.join(repr(n) for n in need)}){hint}")
        if self.kind == "link_lost" and self.until_s <= self.time_s:
            raise ValueError(f"until_s ({self.until_s:g}) must be after time_s ({self.time_s:g})")
        return self


class Variation(_Strict):
    """Run-to-run variation (+/- percent, uniform, seeded) of speed, power and ground friction."""

    speed_percent: Percent = 0.0
    power_percent: Percent = 0.0
    friction_percent: Percent = 0.0


class EventFile(_Strict):
    events: list[Event] = Field(default_factory=list, max_length=MAX_EVENTS)
    variation: Optional[Variation] = None
    faults: Optional[FaultRates] = None  # random faults per run (replaces the mission's)


def parse_events(data: dict, source: str = "events") -> EventFile:
    """A validated event file; InputError naming the file and field otherwise."""
    try:
        return EventFile.model_validate(data)
    except ValidationError as exc:
        raise InputError(format_validation_error(source, exc)) from None


def load_events(path: str | Path) -> EventFile:
    """Read and validate an event file (YAML)."""
    return parse_events(load_yaml(path, "event file"), str(path))


def check_against(events: EventFile, robot_ids, rows: int, cols: int, source: str, blocked=None) -> None:
    """InputError for an event naming a robot the fleet does not have or a cell outside the grid, and
    for an ``obstacle_cleared`` with no obstacle listed at that cell before it, or at a cell the
    terrain itself blocks (``blocked``: the grid's (rows, cols) mask; a building is not cleared)."""
    fleet = sorted(set(robot_ids))
    found: dict[tuple[int, int], float] = {}  # cell -> earliest obstacle listed there
    for e in events.events:
        if e.kind == "obstacle":
            found[tuple(e.cell)] = min(found.get(tuple(e.cell), e.time_s), e.time_s)
    for i, e in enumerate(events.events):
        check_event(e, fleet, rows, cols, source, f"events.{i}.")
        if e.kind == "obstacle_cleared":
            _check_cleared(e, i, found, blocked, source)


def check_event(e: Event, fleet, rows: int, cols: int, source: str, at: str = "") -> None:
    """InputError for one event naming a robot not in ``fleet`` (the ids, listed in that order in
    the message) or a cell outside the ``rows`` x ``cols`` grid; ``at`` goes before the field's name."""
    if e.robot is not None and e.robot not in fleet:
        raise InputError(f"{source}: field '{at}robot': robot {e.robot!r} is not in the plan's fleet "
                         f"({', '.join(fleet)})")
    if e.cell is not None and not (0 <= e.cell[0] < rows and 0 <= e.cell[1] < cols):
        raise InputError(f"{source}: field '{at}cell': cell {list(e.cell)} is outside the {rows} x {cols} grid")


def _check_cleared(e: Event, i: int, found: dict, blocked, source: str) -> None:
    cell = tuple(e.cell)
    if blocked is not None and bool(blocked[cell]):
        raise InputError(f"{source}: field 'events.{i}.cell': cell {list(cell)} is blocked by the terrain itself "
                         "(a building or impassable ground): only an obstacle event's obstacle can be cleared")
    if cell not in found or found[cell] >= e.time_s:
        raise InputError(f"{source}: field 'events.{i}.cell': no obstacle event at cell {list(cell)} before time_s "
                         f"{e.time_s:g}: an obstacle_cleared clears an obstacle listed earlier")
