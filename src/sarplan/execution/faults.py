"""Random field faults: the events of one seeded run, drawn from the rates of a mission or event file.

``faults`` (``mission.schema.FaultRates``) gives per-hour rates and ``[low, high]`` ranges.
Every robot of the plan is lost at an exponentially distributed time (rate
``robot_loss_per_h``; only if before the run's end), drains ``drain_percent`` faster from
the start (uniform in the range), and loses its link as a Poisson process of rate
``link_loss_per_h`` for ``link_loss_s`` each (uniform; a loss starts after the previous one
ended). Obstacles are found as a Poisson process of rate ``obstacle_per_h`` over the area, in
a uniformly drawn explorable cell, of ``obstacle_size_m`` (uniform). The draws have their own
random stream (``FAULT_STREAM``) beside the run's seed, so turning faults on does not change
the speed, power and friction variation of the same seed.
"""

from __future__ import annotations

import numpy as np

from sarplan.execution.events import MAX_TIME_S, Event

FAULT_STREAM = 1  # the faults' random stream: numpy.random.default_rng([seed, FAULT_STREAM])
S_PER_H = 3600.0


def _arrivals(rng: np.random.Generator, rate_per_h: float, span_s: float) -> list[float]:
    """Times (s) of a Poisson process of ``rate_per_h`` within [0, span_s)."""
    if rate_per_h <= 0:
        return []
    out, t = [], 0.0
    while True:
        t += rng.exponential(S_PER_H / rate_per_h)
        if t >= span_s:
            return out
        out.append(t)


def draw_events(faults, robot_ids: list[str], grid, span_s: float, seed: int) -> list[Event]:
    """The random events of one run (seconds from the start, before ``span_s``), sorted by time."""
    rng = np.random.default_rng([seed, FAULT_STREAM])
    events: list[Event] = []
    for rid in robot_ids:  # one robot after the other, each draw in a fixed order: repeatable
        lost = _arrivals(rng, faults.robot_loss_per_h, span_s)[:1]
        events += [Event(time_s=t, kind="robot_lost", robot=rid) for t in lost]
        percent = rng.uniform(*faults.drain_percent)
        if percent > 0:
            events.append(Event(time_s=0.0, kind="battery_drain", robot=rid, percent=percent))
        free = 0.0
        for t in _arrivals(rng, faults.link_loss_per_h, span_s):
            length = rng.uniform(*faults.link_loss_s)
            if t >= free:
                events.append(Event(time_s=t, kind="link_lost", robot=rid, until_s=min(t + length, MAX_TIME_S)))
                free = t + length
    cells = np.flatnonzero(grid.explorable.reshape(-1))
    for t in _arrivals(rng, faults.obstacle_per_h, span_s):
        cell = int(cells[rng.integers(cells.size)]) if cells.size else None
        size = rng.uniform(*faults.obstacle_size_m)
        if cell is not None:
            events.append(Event(time_s=t, kind="obstacle", cell=divmod(cell, grid.cols), size_m=size))
    return sorted(events, key=lambda e: e.time_s)
