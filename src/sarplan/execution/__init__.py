"""Mission Execution: fly a plan in continuous time with field events, and replan online.

``Executor`` (executor.py) is the online API; ``simulate_run`` (batch.py) one seeded run;
``run_many`` N runs on a process pool or a Dask cluster; ``replan_problem`` (state.py) the
planning problem of an executor's state; models and their stated limits in model.py.
"""

from sarplan.execution.events import Event, EventFile, load_events, parse_events
from sarplan.execution.executor import Executor
from sarplan.execution.state import apply_replan, replan_problem

__all__ = ["Event", "EventFile", "Executor", "apply_replan", "load_events", "parse_events", "replan_problem"]
