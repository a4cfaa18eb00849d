"""Minimum-time, collision-free motion planning for robots that all move in
the same direction at different speeds.

The pipeline, one module per idea, subpackages in the order data flows::

    problem/       scenario (YAML schema), maps (grid maps), generate
    control/       steps (hull) -> plan (controls, legs), cost -> ../result (Plan, Status,
                   Stats) -> turning, replay, export
    coordination/  collision (FCL broad phase) -> space (the tau box) -> search (OMPL)
    optimal        the optimal stage: in-order, repeated in-order, search (solve_optimal)
    fallback/      lattice -> roadmap -> prioritized, bounds, sweep -> driver; waypoints
    pipeline       the driver, solve(): the optimal stage, then the fallbacks
    budget         the time and work limits and their split (warmup: start-up)
    certificate    the independent exact check (with _arcs; no planning code)
    planfile -> render / batch;  closedloop/ feedback, replan (Controller);  cli

``import planner`` is light: the names below are imported from their module
on first use (PEP 562), so ``planner --help`` does not pay for numpy, scipy,
OMPL or Dask.
"""

from importlib import import_module as _import_module

from .errors import (BackendError, DeadlineExceeded, InputError, PlanFileError, PlannerError,
                     ScenarioError)

__version__ = "0.1.0"

# Public name -> the module that defines it, imported on first access.
_LAZY = {
    **dict.fromkeys(("DiskObstacle", "FieldSettings", "PlannerSettings", "PolygonObstacle", "Robot",
                     "Scenario", "Workspace", "load_scenario", "parse_scenario"), "problem.scenario"),
    **dict.fromkeys(("StepPlan", "hull_perimeter_value", "optimal_steps"), "control.steps"),
    **dict.fromkeys(("Controls", "Piece"), "control.plan"),
    **dict.fromkeys(("Plan", "Stats", "Status"), "result"),
    **dict.fromkeys(("CoordinationSpace",), "coordination.space"),
    **dict.fromkeys(("SearchResult", "SearchStatus"), "coordination.search"),  # search() stays in its module
    **dict.fromkeys(("Certificate", "certify"), "certificate"),
    **dict.fromkeys(("Trajectory", "replay"), "control.replay"),
    **dict.fromkeys(("read_plan", "write_controls_csv", "write_plan"), "planfile"),
    **dict.fromkeys(("solve",), "pipeline"),
    **dict.fromkeys(("Disturbance", "SimulationResult", "feedback_control", "simulate"),
                    "closedloop.feedback"),
    **dict.fromkeys(("Command", "Controller"), "closedloop.controller"),
    **dict.fromkeys(("ReplanSettings",), "closedloop.replan"),
    **dict.fromkeys(("generate_family", "generate_scenario"), "problem.generate"),
    **dict.fromkeys(("run_batch", "summarize"), "batch"),
    **dict.fromkeys(("Budget", "DEFAULT_WORK_LIMIT"), "budget"),
}

__all__ = [
    "PlannerError", "InputError", "ScenarioError", "PlanFileError", "BackendError",
    "DeadlineExceeded",
    "Robot", "DiskObstacle", "PolygonObstacle", "Workspace", "PlannerSettings", "FieldSettings",
    "Scenario",
    "StepPlan", "optimal_steps", "hull_perimeter_value",
    "Controls", "Piece", "Plan", "Stats", "Status",
    "CoordinationSpace", "SearchResult", "SearchStatus",
    "load_scenario", "parse_scenario", "certify", "Certificate", "replay", "Trajectory",
    "write_plan", "read_plan", "write_controls_csv", "solve",
    "feedback_control", "simulate", "Disturbance", "SimulationResult",
    "Controller", "Command", "ReplanSettings",
    "generate_scenario", "generate_family", "run_batch", "summarize",
    "Budget", "DEFAULT_WORK_LIMIT",
]


def __getattr__(name: str):
    """``planner.X``: a public name from its module, or a submodule (``planner.render``)."""
    if name in _LAZY:
        value = getattr(_import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    if not name.startswith("__"):
        try:
            return _import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))

