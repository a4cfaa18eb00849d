"""The problem: robots, obstacles and arena, as a typed, immutable schema.

A :class:`Scenario` is what a scenario YAML file describes. It is the
*problem* of the problem / solve / result trio: :func:`planner.solve` takes
one and returns a :class:`planner.Plan`.

Arrays stored here are read-only; every field is validated once at the
boundary (:func:`load_scenario`, :func:`parse_scenario`,
:meth:`Scenario.from_arrays`) so the rest of the package works on trusted data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

__all__ = [
    "Robot",
    "DiskObstacle",
    "PolygonObstacle",
    "Obstacle",
    "Workspace",
    "PlannerSettings",
    "Scenario",
]


def _frozen_array(values, shape_tail=None) -> np.ndarray:
    arr = np.array(values, dtype=float)
    if shape_tail is not None and arr.shape[-len(shape_tail):] != shape_tail:
        raise ValueError(f"expected shape (..., {shape_tail}), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Robot:
    """A disk robot: ``start`` and ``goal`` centres (2,), ``radius`` >= 0."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    radius: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "start", _frozen_array(self.start, (2,)))
        object.__setattr__(self, "goal", _frozen_array(self.goal, (2,)))
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class DiskObstacle:
    """A static disk: ``center`` (2,), ``radius`` > 0."""

    center: np.ndarray
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "center", _frozen_array(self.center, (2,)))
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class PolygonObstacle:
    """A static simple polygon; ``vertices`` (m, 2) stored counter-clockwise."""

    vertices: np.ndarray

    def __post_init__(self):
        v = np.array(self.vertices, dtype=float)
        x, y = v[:, 0], v[:, 1]
        signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        if signed_area < 0:
            v = v[::-1]
        object.__setattr__(self, "vertices", _frozen_array(v, (2,)))


Obstacle = Union[DiskObstacle, PolygonObstacle]


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned arena walls; robots' disks must stay inside."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (self.xmin, self.ymin, self.xmax, self.ymax)


@dataclass(frozen=True)
class PlannerSettings:
    """Search settings carried by the scenario (overridable on the CLI)."""

    time_limit: float = 5.0
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    """A whole planning problem.

    Robots keep the order of the scenario file everywhere in the package.
    """

    name: str
    robots: tuple[Robot, ...]
    obstacles: tuple[Obstacle, ...] = ()
    workspace: Workspace | None = None
    planner: PlannerSettings = field(default_factory=PlannerSettings)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def starts(self) -> np.ndarray:
        """Start centres, shape (n, 2)."""
        return _frozen_array([r.start for r in self.robots]).reshape(-1, 2)

    @property
    def goals(self) -> np.ndarray:
        """Goal centres, shape (n, 2)."""
        return _frozen_array([r.goal for r in self.robots]).reshape(-1, 2)

    @property
    def radii(self) -> np.ndarray:
        """Robot radii, shape (n,)."""
        return _frozen_array([r.radius for r in self.robots])

    @property
    def displacements(self) -> np.ndarray:
        """z_i = start_i - goal_i, shape (n, 2): the input of the optimal control."""
        return _frozen_array(self.starts - self.goals)

    @property
    def disk_obstacles(self) -> tuple[DiskObstacle, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, DiskObstacle))

    @property
    def polygon_obstacles(self) -> tuple[PolygonObstacle, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, PolygonObstacle))

    @classmethod
    def from_arrays(
        cls,
        starts,
        goals,
        radii=0.0,
        obstacles=(),
        workspace=None,
        name: str = "scenario",
        planner: PlannerSettings | None = None,
    ) -> "Scenario":
        """Build a scenario from arrays (robots named r1, r2, ...).

        ``obstacles`` holds :class:`DiskObstacle` / :class:`PolygonObstacle`
        values; ``workspace`` is a :class:`Workspace` or a 4-sequence.
        """
        starts = np.asarray(starts, dtype=float).reshape(-1, 2)
        goals = np.asarray(goals, dtype=float).reshape(-1, 2)
        radii = np.broadcast_to(np.asarray(radii, dtype=float), (len(starts),))
        robots = tuple(
            Robot(f"r{i + 1}", s, g, float(r)) for i, (s, g, r) in enumerate(zip(starts, goals, radii))
        )
        if workspace is not None and not isinstance(workspace, Workspace):
            workspace = Workspace(*map(float, workspace))
        return cls(name, robots, tuple(obstacles), workspace, planner or PlannerSettings())
