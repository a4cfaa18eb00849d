"""Minimum-time, collision-free motion planning for robots that all move in
the same direction at different speeds.

The pipeline, one module per idea in the order data flows::

    scenario -> steps (hull) -> coordination -> search (OMPL) + collision (FCL)
      -> solve -> certificate / replay -> planfile -> render / batch
"""

from .errors import BackendError, InputError, PlanFileError, PlannerError, ScenarioError
from .scenario import (
    DiskObstacle,
    PlannerSettings,
    PolygonObstacle,
    Robot,
    Scenario,
    Workspace,
)
from .steps import StepPlan, hull_perimeter_value, optimal_steps
from .plan import Controls, Piece, Plan, Stats, Status

__all__ = [
    "PlannerError", "InputError", "ScenarioError", "PlanFileError", "BackendError",
    "Robot", "DiskObstacle", "PolygonObstacle", "Workspace", "PlannerSettings", "Scenario",
    "StepPlan", "optimal_steps", "hull_perimeter_value",
    "Controls", "Piece", "Plan", "Stats", "Status",
]
__version__ = "0.1.0"
