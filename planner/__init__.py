"""Minimum-time, collision-free motion planning for robots that all move in
the same direction at different speeds.

The pipeline, one module per idea in the order data flows::

    scenario -> steps (hull) -> coordination -> search (OMPL) + collision (FCL)
      -> solve -> certificate / replay -> planfile -> render / batch

``import planner`` is light: the names below are imported from their module
on first use (PEP 562), so ``planner --help`` does not pay for numpy, scipy,
OMPL or Dask.
"""

import sys as _sys
import types as _types
from importlib import import_module as _import_module

from .errors import BackendError, InputError, PlanFileError, PlannerError, ScenarioError

__version__ = "0.1.0"

# Public name -> the module that defines it, imported on first access.
_LAZY = {
    **dict.fromkeys(("DiskObstacle", "FieldSettings", "PlannerSettings", "PolygonObstacle", "Robot",
                     "Scenario", "Workspace", "load_scenario", "parse_scenario"), "scenario"),
    **dict.fromkeys(("StepPlan", "hull_perimeter_value", "optimal_steps"), "steps"),
    **dict.fromkeys(("Controls", "Piece", "Plan", "Stats", "Status"), "plan"),
    **dict.fromkeys(("CoordinationSpace",), "coordination"),
    **dict.fromkeys(("SearchResult", "SearchStatus"), "search"),  # the function stays planner.search.search
    **dict.fromkeys(("Certificate", "certify"), "certificate"),
    **dict.fromkeys(("Trajectory", "replay"), "replay"),
    **dict.fromkeys(("read_plan", "write_controls_csv", "write_plan"), "planfile"),
    **dict.fromkeys(("solve",), "solve"),
    **dict.fromkeys(("Disturbance", "SimulationResult", "feedback_control", "simulate"), "feedback"),
    **dict.fromkeys(("generate_family", "generate_scenario"), "generate"),
    **dict.fromkeys(("run_batch", "summarize"), "batch"),
}

__all__ = [
    "PlannerError", "InputError", "ScenarioError", "PlanFileError", "BackendError",
    "Robot", "DiskObstacle", "PolygonObstacle", "Workspace", "PlannerSettings", "FieldSettings",
    "Scenario",
    "StepPlan", "optimal_steps", "hull_perimeter_value",
    "Controls", "Piece", "Plan", "Stats", "Status",
    "CoordinationSpace", "SearchResult", "SearchStatus",
    "load_scenario", "parse_scenario", "certify", "Certificate", "replay", "Trajectory",
    "write_plan", "read_plan", "write_controls_csv", "solve",
    "feedback_control", "simulate", "Disturbance", "SimulationResult",
    "generate_scenario", "generate_family", "run_batch", "summarize",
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


class _Package(_types.ModuleType):
    def __setattr__(self, name, value):
        # Importing the submodule planner.solve binds it here as ``solve``;
        # keep planner.solve (and planner.replay) the function, as it always was.
        if isinstance(value, _types.ModuleType) and _LAZY.get(name) == name:
            value = getattr(value, name)
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
