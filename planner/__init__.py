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
from .coordination import CoordinationSpace
from .search import SearchResult, SearchStatus  # the function stays planner.search.search
from .scenario import load_scenario, parse_scenario
from .certificate import Certificate, certify
from .replay import Trajectory, replay
from .planfile import read_plan, write_controls_csv, write_plan
from .solve import solve
from .feedback import Disturbance, SimulationResult, feedback_control, simulate
from .generate import generate_family, generate_scenario
from .batch import run_batch, summarize

__all__ = [
    "PlannerError", "InputError", "ScenarioError", "PlanFileError", "BackendError",
    "Robot", "DiskObstacle", "PolygonObstacle", "Workspace", "PlannerSettings", "Scenario",
    "StepPlan", "optimal_steps", "hull_perimeter_value",
    "Controls", "Piece", "Plan", "Stats", "Status",
    "CoordinationSpace", "SearchResult", "SearchStatus",
    "load_scenario", "parse_scenario", "certify", "Certificate", "replay", "Trajectory",
    "write_plan", "read_plan", "write_controls_csv", "solve",
    "feedback_control", "simulate", "Disturbance", "SimulationResult",
    "generate_scenario", "generate_family", "run_batch", "summarize",
]
__version__ = "0.1.0"
