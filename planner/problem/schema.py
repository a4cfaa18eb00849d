"""The scenario's typed, immutable schema: robots, obstacles, arena, settings
and the scene's frame (where it sits and how big it is).

These are the values a :class:`~planner.problem.scenario.Scenario` is made
of; the YAML schema is in :mod:`planner.problem.scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from ..errors import ScenarioError

__all__ = ["Robot", "DiskObstacle", "PolygonObstacle", "Obstacle", "Workspace", "PlannerSettings",
           "FieldSettings", "Frame", "TOUCH_TOL", "MAX_COORDINATE", "MIN_LENGTH", "MAX_LENGTH",
           "frozen_array"]

#: Relative tolerance for touching at start and goal (the certificate's
#: default): overlaps up to this times the scene's extent count as touching.
TOUCH_TOL = 1e-9

#: Largest coordinate (and obstacle reach) planned with: the checks square
#: distances, and beyond this the squares overflow float64.
MAX_COORDINATE = 1e150

#: The range of scene extents (:attr:`Frame.length`) planned with. The
#: certificate works in the scene's own units at any scale, but the planners'
#: checks do not: they square distances and multiply the squares (fourth
#: powers), and OMPL and the roadmaps keep absolute tolerances near float64's
#: epsilon. Shipped scenes scaled by 10^k plan as at k = 0 inside this range
#: and lose plans (or, without the certificate, would collide) outside it.
MIN_LENGTH, MAX_LENGTH = 1e-10, 1e40


def frozen_array(values, shape_tail=None) -> np.ndarray:
    arr = np.array(values, dtype=float)
    if shape_tail is not None and arr.shape[-len(shape_tail):] != shape_tail:
        raise ValueError(f"expected shape (..., {shape_tail}), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Robot:
    """A disk robot: ``start`` and ``goal`` centres (2,), ``radius`` >= 0,
    speed bound ``max_speed`` > 0."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    radius: float = 0.0
    max_speed: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "start", frozen_array(self.start, (2,)))
        object.__setattr__(self, "goal", frozen_array(self.goal, (2,)))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "max_speed", float(self.max_speed))


@dataclass(frozen=True)
class DiskObstacle:
    """A static disk: ``center`` (2,), ``radius`` > 0."""

    center: np.ndarray
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "center", frozen_array(self.center, (2,)))
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class PolygonObstacle:
    """A static simple polygon; ``vertices`` (m, 2) stored counter-clockwise."""

    vertices: np.ndarray

    @classmethod
    def from_ccw(cls, vertices: np.ndarray) -> "PolygonObstacle":
        """A polygon from vertices (m, 2) already counter-clockwise (a map's
        rectangles, a moved polygon), not reoriented; a read-only float
        array (a view of one made for many polygons) is kept, not copied."""
        v = vertices
        if not (isinstance(v, np.ndarray) and v.dtype == np.float64 and not v.flags.writeable
                and v.ndim == 2 and v.shape[1] == 2):
            v = frozen_array(v, (2,))
        obj = object.__new__(cls)
        object.__setattr__(obj, "vertices", v)
        return obj

    @classmethod
    def views_of(cls, vertices: np.ndarray, starts, ends) -> list["PolygonObstacle"]:
        """Polygons ``vertices[a:b]`` for ``a, b`` in ``zip(starts, ends)``,
        each a view of ``vertices``, a read-only (N, 2) float array already
        counter-clockwise per polygon (a map's thousands, made at once)."""
        assert vertices.dtype == np.float64 and not vertices.flags.writeable and vertices.ndim == 2
        new = object.__new__
        out = []
        for a, b in zip(starts, ends):
            obj = new(cls)
            obj.__dict__["vertices"] = vertices[a:b]
            out.append(obj)
        return out

    def __post_init__(self):
        v = np.array(self.vertices, dtype=float)
        # Relative to the first vertex: the orientation must not depend on
        # where the polygon sits (and far-out coordinates are refused later).
        with np.errstate(over="ignore", invalid="ignore"):
            x, y = (v - v[0]).T if len(v) else (v[:, 0], v[:, 1])
            signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        if signed_area < 0:
            v = v[::-1]
        object.__setattr__(self, "vertices", frozen_array(v, (2,)))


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
    #: Only an optimal plan is acceptable (no slower waypoint fallback).
    optimal_only: bool = False
    #: Units of work (machine-independent; :mod:`planner.budget`), None: no
    #: work limit. With both limits, whichever is reached first ends the run.
    work_limit: int | None = None
    #: Candidates :func:`planner.portfolio.solve_portfolio` runs on a process
    #: pool (``planner plan`` uses it above 1); 1: a plain :func:`planner.solve`.
    portfolio: int = 1


@dataclass(frozen=True)
class FieldSettings:
    """The driving field's rotation limit (Sec. V-2 of the paper) and what a
    heading switch costs.

    ``max_turn_rate`` W > 0 rad/s bounds |u'| (None: the heading jumps, as in
    the paper); ``initial_heading`` is the field's heading at t = 0 (None:
    free, the first row needs no rotation); ``switch_cost`` S >= 0 seconds
    is added per heading switch when plans are ranked
    (:mod:`planner.control.cost`). A field with only ``switch_cost`` changes
    which plan is chosen, not what a plan may do: its headings still jump.
    """

    max_turn_rate: float | None = None
    initial_heading: float | None = None
    switch_cost: float = 0.0

    @property
    def turning(self) -> bool:
        """True when the turn rate is bounded (rotations take time)."""
        return self.max_turn_rate is not None


@dataclass(frozen=True)
class Frame:
    """Where a scene sits and how big it is.

    Every check of the package works in coordinates relative to ``origin``
    (the centre of the box around all starts and goals), with tolerances
    relative to ``length`` (the diagonal of the box around the robot disks at
    start and goal: displacements, spread and radii), so no verdict depends
    on where the scene sits. ``magnitude`` is the largest coordinate float64
    must resolve: the absolute start and goal coordinates (what the file
    gives) and the obstacles' reach from ``origin``; ``magnitude_of`` names
    what attains it.

    Examples
    --------
    >>> from planner.problem.scenario import Scenario
    >>> sc = Scenario.from_arrays([[1e6, 0.0]], [[1e6 + 3.0, 4.0]])
    >>> f = sc.frame
    >>> f.origin.tolist(), f.length, f.local(sc.goals).tolist()
    ([1000001.5, 2.0], 5.0, [[1.5, 2.0]])
    """

    origin: np.ndarray
    length: float
    magnitude: float
    magnitude_of: str = "robots"
    length_of: str = "robots"  #: what sets ``length``: the robots' spread, or a radius

    def local(self, points) -> np.ndarray:
        """``points`` (..., 2) relative to ``origin``."""
        return np.asarray(points, dtype=float) - self.origin

    def tolerance(self, rel: float = TOUCH_TOL) -> float:
        """An absolute tolerance: ``rel`` times the scene's extent."""
        return float(rel) * self.length

    @property
    def resolution(self) -> float:
        """Spacing of float64 numbers at ``magnitude``: the finest detail the
        scene's coordinates can carry."""
        return float(np.spacing(self.magnitude))

    def check_resolution(self, rel: float = TOUCH_TOL) -> None:
        """Raise :class:`ScenarioError` when float64 cannot resolve the scene
        to ``rel`` times its extent (say, a scene of extent 6 placed at 1e9,
        where neighbouring numbers are 1.2e-7 apart), or when its extent is
        outside [``MIN_LENGTH``, ``MAX_LENGTH``], where the planners' checks
        no longer hold (a scene of extent 1e-200, say, whose squared
        distances underflow)."""
        if not MIN_LENGTH <= self.length <= MAX_LENGTH:  # also NaN
            side = "below" if self.length < MIN_LENGTH else "beyond"
            raise ScenarioError(self.length_of, (
                f"the scene's extent ({self.length:.3g}) is {side} what the planners' checks "
                f"resolve in float64 ({MIN_LENGTH:g} to {MAX_LENGTH:g}: they square distances "
                f"and keep absolute tolerances); express the scene in other units"))
        if not self.magnitude <= MAX_COORDINATE:  # also NaN: an overflowing distance
            raise ScenarioError(self.magnitude_of, f"coordinates beyond {MAX_COORDINATE:g} (here "
                                                   f"{self.magnitude:.3g}): the squared distances "
                                                   f"of the checks would overflow float64")
        if self.resolution > self.tolerance(rel):
            raise ScenarioError(self.magnitude_of, (
                f"coordinates near {self.magnitude:.3g} are resolved by float64 only to "
                f"{self.resolution:.2g}, coarser than the touching tolerance "
                f"{self.tolerance(rel):.2g} ({rel:g} x the scene's extent {self.length:.4g}); "
                f"move the scene nearer the origin (subtract a reference point)"))
