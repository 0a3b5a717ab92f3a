"""sarplan: offline mission planner for multi-robot search-and-rescue area coverage.

The Python API in three calls: ``load_mission`` (validated mission file),
``plan_mission`` (the Mission Planner: minimum fleet and plans) and ``validate_plan``
(the independent validator).
"""

from sarplan.errors import InputError
from sarplan.fleet import MissionResult, plan_mission
from sarplan.mission import load_mission, parse_mission
from sarplan.validate import validate_plan

__version__ = "0.1.0"
__all__ = ["load_mission", "parse_mission", "plan_mission", "validate_plan", "MissionResult", "InputError"]
