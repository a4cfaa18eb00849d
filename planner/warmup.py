"""Start-up outside the clock: import what planning a scene needs, once.

A time limit is about planning, not about the interpreter compiling and
importing numpy, shapely, FCL, OMPL, scipy and the package (these machines
set ``PYTHONDONTWRITEBYTECODE=1``, so every process compiles the package
again). What a stage needs is imported before that stage's clock runs:
reading and the in-order certificate before :func:`planner.solve` and
``planner plan`` start their clocks; the search's stack (OMPL, FCL) and the
fallbacks' (scipy's graphs and trees) only when the plan gets that far, with
the budget's deadline postponed by the seconds the import took
(:meth:`planner.budget.Budget.postpone`). A plan of the in-order schedule
never pays for OMPL. The seconds are recorded (``stats.startup_s``,
``stats.command.startup_s``), not charged to the limit.
"""

from __future__ import annotations

import enum
import importlib
import time

from .budget import not_planning

__all__ = ["Stack", "warm_up", "warm_up_reading", "warm_up_stack"]


class Stack(str, enum.Enum):
    """What one stage of planning imports."""

    READING = "reading"  #: reading and checking a scenario file, writing a plan file
    CORE = "core"  #: the optimal steps and the in-order certificate
    SEARCH = "search"  #: the coordination space, FCL and OMPL
    FALLBACKS = "fallbacks"  #: roadmap, waves, sweep, waypoints; scipy's graphs and trees
    TURNING = "turning"  #: a field's rotations: scipy's LP solver
    LARGE = "large"  #: big scenes' hulls and trees (scipy.spatial)


_MODULES = {
    Stack.READING: ("numpy", "yaml", "planner.problem.scenario", "planner.planfile", "planner._atomic"),
    # planner.pipeline imports every planner module a stage runs (the search's
    # and the fallbacks' too); their libraries load with their stack.
    Stack.CORE: ("numpy.ma", "planner.control.steps", "planner.certificate", "planner.optimal",
                 "planner.pipeline"),  # numpy.ma: checking arrays
    Stack.SEARCH: ("planner.coordination.space", "planner.coordination.collision",
                   "planner.coordination.search"),
    Stack.FALLBACKS: ("scipy.sparse.csgraph", "scipy.spatial"),
    Stack.TURNING: ("planner.control.turning", "scipy.optimize"),
    Stack.LARGE: ("scipy.spatial",),
}
#: The modules whose compiled binding (FCL, OMPL) the search stack loads.
_BACKENDS = ("planner.coordination.collision", "planner.coordination.search")
#: Robots or obstacles above which the core stages use scipy.spatial.
_LARGE_ABOVE = 64

_done: set = set()


def warm_up_stack(*stacks: Stack) -> float:
    """Import ``stacks`` (each once per process); the seconds it took."""
    t0 = time.perf_counter()
    for stack in stacks:
        if stack in _done:
            continue
        for name in _MODULES[stack]:
            importlib.import_module(name)
        if stack is Stack.SEARCH:  # the bindings, through their one module each
            for name in _BACKENDS:
                importlib.import_module(name).load_backend()
        _done.add(stack)
    not_planning()  # a benchmark's gaps between deadline checks leave imports out
    return time.perf_counter() - t0


def warm_up_reading() -> float:
    """Import what reading a scenario file needs (``planner plan`` does this
    before its clock starts); the seconds it took."""
    return warm_up_stack(Stack.READING)


def warm_up(scenario=None) -> float:
    """Import what planning ``scenario`` needs before its first stage: the
    reading and core stacks, a field's LP solver, a big scene's trees
    (everything, as for the tests' session, when ``scenario`` is None); the
    seconds it took.

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    if scenario is None:
        return warm_up_stack(*Stack)
    stacks = [Stack.READING, Stack.CORE]
    if scenario.field is not None and scenario.field.turning:  # the LP solver
        stacks.append(Stack.TURNING)
    if max(scenario.n_robots, len(scenario.obstacles)) > _LARGE_ABOVE:
        stacks.append(Stack.LARGE)
    return warm_up_stack(*stacks)
