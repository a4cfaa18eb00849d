"""The certificate's verdict (:class:`Certificate`) and the report that
collects it while the rows are checked (:class:`_Report`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: At most this many violations are spelled out; the rest are counted.
MAX_VIOLATIONS = 50


@dataclass(frozen=True)
class Certificate:
    """Verdict on a control table.

    Attributes
    ----------
    ok : bool
        True when no violation was found.
    violations : tuple of str
        One short sentence each, naming the robots or obstacle and the control
        row (0-based).
    min_clearance : float
        Smallest gap over the whole motion between two robot disks, a robot
        and an obstacle, or a robot and the workspace walls (negative when
        something overlaps; ``inf`` when there is nothing to collide with).
        For teams of more than 512 robots, pairs that cannot touch in a row
        (farther apart across the heading than their radii, or never
        overlapping along it) and pairs of point robots (never closer than
        0) are not measured, nor, when the index of parked robots is used,
        pairs that do not come near each other in a row after the first; so
        a positive value may then overstate the gap. The verdict is exact
        either way.
    goal_error : float
        Largest distance between a robot's final position and its goal.
    work : int
        How many exact robot-pair tests (one pair over one row) were run: a
        deterministic measure of the certificate's work.
    """

    ok: bool
    violations: tuple[str, ...]
    min_clearance: float
    goal_error: float
    work: int = 0

    def __bool__(self) -> bool:
        return self.ok

    def __repr__(self) -> str:  # not the violations in full (the certificate imports no planner helper)
        return (f"Certificate(ok={self.ok}, violations=<{len(self.violations)}>, "
                f"min_clearance={self.min_clearance:.6g}, goal_error={self.goal_error:.6g}, "
                f"work={self.work})")


def _robot_label(scenario, i: int) -> str:
    return f"robots[{i}] ({scenario.robots[i].name})"


class _Report:
    """Collects violations and the running minimum clearance."""

    def __init__(self, unit: float = 1.0):
        self.unit = unit  # the checks' length unit, in the scene's
        self.violations: list[str] = []
        self.hidden = 0
        self.work = 0  # exact robot-pair tests run
        self.min_clearance = np.inf

    def add(self, text: str) -> None:
        if len(self.violations) < MAX_VIOLATIONS:
            self.violations.append(text)
        else:
            self.hidden += 1

    def room(self, count: int) -> int:
        """How many of ``count`` new violations get spelled out; the rest are
        counted as hidden at once (so a crowd costs no string formatting)."""
        keep = max(0, min(count, MAX_VIOLATIONS - len(self.violations)))
        self.hidden += count - keep
        return keep

    def length(self, value) -> float:
        """A length of the checks in the scene's units (for reports)."""
        return float(value) * self.unit

    def clearance(self, value: float) -> None:
        value = float(value)
        # a gap float64 could not compute is no evidence of clearance
        self.min_clearance = min(self.min_clearance, value if value == value else -np.inf)

    def result(self, goal_error: float) -> Certificate:
        v = list(self.violations)
        if self.hidden:
            v.append(f"... and {self.hidden} more violations")
        return Certificate(not v, tuple(v), self.length(self.min_clearance),
                           self.length(goal_error), self.work)
