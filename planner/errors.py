"""The one exception tree of the package.

Every error the library raises on purpose derives from :class:`PlannerError`,
and each also derives from the builtin it refines, so ``except ValueError``
keeps working for callers who do not know this package.
"""

from __future__ import annotations

__all__ = [
    "PlannerError",
    "InputError",
    "ScenarioError",
    "PlanFileError",
    "BackendError",
    "DeadlineExceeded",
]


class PlannerError(Exception):
    """Root of every error raised by :mod:`planner`."""


class InputError(PlannerError, ValueError):
    """An argument passed to a library function is malformed.

    The message names the offending item, for example ``displacements[3]:
    not finite``.
    """


class ScenarioError(InputError):
    """A scenario file or mapping is invalid.

    ``field`` is the path of the offending entry (``robots[2].radius``) and
    ``reason`` what is wrong with it; ``str(error)`` joins the two into the
    one line the command-line tool prints.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)


class PlanFileError(InputError):
    """A plan file cannot be read back (missing field, wrong shape)."""


class BackendError(PlannerError, RuntimeError):
    """OMPL or FCL misbehaved in a way the planner could not recover from."""


class DeadlineExceeded(PlannerError, TimeoutError):
    """A stage ran out of time (see :mod:`planner.deadline`).

    ``stage`` names it (a :class:`planner.deadline.Stage`).
    """

    def __init__(self, stage):
        self.stage = stage
        super().__init__(f"the {getattr(stage, 'value', stage)} ran out of time")
