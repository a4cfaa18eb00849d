"""Start-up outside the clock: import what planning a scene needs, once.

A time limit is about planning, not about the interpreter compiling and
importing numpy, shapely, FCL, OMPL and the package (these machines set
``PYTHONDONTWRITEBYTECODE=1``, so every process compiles the package
again). :func:`planner.solve` and ``planner plan`` call :func:`warm_up`
before their clocks start; the seconds it took are recorded
(``stats.command.startup_s``), not charged to the limit.
"""

from __future__ import annotations

import importlib
import time

__all__ = ["warm_up", "warm_up_reading"]

#: What reading and checking a scenario file needs.
_READING = ("numpy", "yaml", "planner.problem.scenario", "planner.planfile", "planner._atomic")

#: What every plan may need: the planning modules, numpy, yaml, shapely,
#: FCL and OMPL (through their one module each).
_STACK = _READING + ("planner.control.steps",
          "planner.certificate", "planner.coordination.space", "planner.coordination.collision",
          "planner.coordination.search", "planner.solve", "planner.clutter.anytime",
          "planner.clutter.waypoints", "planner.clutter.sweep", "planner.clutter.waves",
          "planner.clutter.roadmap", "planner.clutter.prioritized", "planner.clutter.bounds")
#: What the fallbacks add: scipy's sparse graphs (roadmap, waves) and trees (waves).
_FALLBACKS = ("scipy.sparse.csgraph", "scipy.spatial")
#: Robots (or obstacles x robots) above which the scene's stages use scipy.spatial.
_SPATIAL_ABOVE = 64

_done: set = set()


def _import(names) -> None:
    for name in names:
        if name not in _done:
            importlib.import_module(name)
            _done.add(name)


def warm_up_reading() -> float:
    """Import what reading a scenario file needs (``planner plan`` does this
    before its clock starts, and the rest, :func:`warm_up`, once the file
    is read, so a bad file costs no OMPL); return the seconds it took."""
    t0 = time.perf_counter()
    _import(_READING)
    return time.perf_counter() - t0


def warm_up(scenario=None, *, fallbacks: bool = True) -> float:
    """Import the stack planning ``scenario`` needs (the common stack when
    None; the fallbacks' too unless ``fallbacks`` is False, as with
    ``optimal_only``); return the seconds it took (about 0 once everything
    is imported).

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    t0 = time.perf_counter()
    wanted = list(_STACK) + (list(_FALLBACKS) if fallbacks else [])
    if scenario is not None:
        if scenario.field is not None:
            wanted += ["planner.control.turning", "scipy.optimize"]
        if scenario.n_robots > _SPATIAL_ABOVE or len(scenario.obstacles) > _SPATIAL_ABOVE:
            wanted.append("scipy.spatial")
    _import(wanted)
    if "backends" not in _done:
        from .coordination import collision, search

        collision.load_backend()
        search.load_backend()
        _done.add("backends")
    return time.perf_counter() - t0
