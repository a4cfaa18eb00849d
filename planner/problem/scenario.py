"""The problem: robots, obstacles and arena, as a typed, immutable schema.

A :class:`Scenario` is what a scenario YAML file describes. It is the
*problem* of the problem / solve / result trio: :func:`planner.solve` takes
one and returns a :class:`planner.Plan`.

Arrays stored here are read-only; every field is validated once at the
boundary (:func:`load_scenario`, :func:`parse_scenario`) so the rest of the
package works on trusted data. (:meth:`Scenario.from_arrays` trusts its
caller; :func:`check_configurations` checks a scenario built that way.)

The YAML schema (field names are a contract; unknown keys are errors)::

    name: fig6                  # optional, defaults to the file stem
    description: free text      # optional
    robots:                     # required, at least one, order kept everywhere
      - name: r1                # optional, default r1, r2, ...; unique
        start: [0.0, 0.0]       # required, two finite numbers
        goal: [1.0, 2.0]        # required
        radius: 0.1             # optional, >= 0, default 0
        max_speed: 1.0          # optional, > 0, default 1: |v_i| <= max_speed
    obstacles:                  # optional
      - center: [0.5, 0.5]      # a static disk, radius > 0
        radius: 0.2
      - polygon: [[2, 2], [3, 2], [3, 3]]   # simple, >= 3 vertices, any order
    workspace: [xmin, ymin, xmax, ymax]     # optional arena walls
    map: maps/room.map          # optional grid map or occupancy image (planner.problem.maps),
    cell: 1.0                   #   relative to the scenario file; its blocked cells
    origin: [0, 0]              #   become polygons, its border the workspace
    planner:                    # optional
      time_limit: 5.0           # seconds, > 0
      seed: 0                   # integer >= 0
      optimal_only: false       # refuse slower fallback plans
      work_limit: 3000          # optional, units of work (planner.budget)
      portfolio: 1              # optional, candidates on a 2-process pool (planner.portfolio)
    field:                      # optional: the hardware's field rotation
      max_turn_rate: 2.0        # rad/s, > 0 (absent: headings jump)
      initial_heading: 0.0      # radians (absent: the first heading is free; needs max_turn_rate)
      switch_cost: 0.0          # seconds, >= 0, charged per heading switch when plans are ranked

Start and goal configurations must be collision-free (regions are open
sets, so touching is allowed).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Union

import numpy as np
import yaml

from .._arrays import real_array
from .._repr import summary_repr
from .._files import MAX_SCENARIO_BYTES, gc_paused, input_path, read_input_file as _read_regular
from ..errors import InputError, ScenarioError

if TYPE_CHECKING:
    from ..budget import Budget
    from .maps import MapSource

__all__ = [
    "load_scenario",
    "parse_scenario",
    "check_configurations",
    "Robot",
    "DiskObstacle",
    "PolygonObstacle",
    "Obstacle",
    "Workspace",
    "PlannerSettings",
    "FieldSettings",
    "Scenario",
    "Frame",
    "TOUCH_TOL",
]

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


def _frozen_array(values, shape_tail=None) -> np.ndarray:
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
        object.__setattr__(self, "start", _frozen_array(self.start, (2,)))
        object.__setattr__(self, "goal", _frozen_array(self.goal, (2,)))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "max_speed", float(self.max_speed))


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

    @classmethod
    def from_ccw(cls, vertices: np.ndarray) -> "PolygonObstacle":
        """A polygon from vertices (m, 2) already counter-clockwise (a map's
        rectangles, a moved polygon), not reoriented; a read-only float
        array (a view of one made for many polygons) is kept, not copied."""
        v = vertices
        if not (isinstance(v, np.ndarray) and v.dtype == np.float64 and not v.flags.writeable
                and v.ndim == 2 and v.shape[1] == 2):
            v = _frozen_array(v, (2,))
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


def _scene_frame(starts: np.ndarray, goals: np.ndarray, radii: np.ndarray, obstacles, stack=None) -> Frame:
    pts = np.concatenate([starts, goals]).reshape(-1, 2)
    if not len(pts):
        return Frame(_frozen_array([0.0, 0.0]), 1.0, 0.0)
    x, y = pts[:, 0], pts[:, 1]  # column by column: an (N, 2) axis-0 reduction is slow
    lo, hi = np.array([x.min(), y.min()]), np.array([x.max(), y.max()])
    origin = 0.5 * lo + 0.5 * hi  # no overflow near the float range
    r = float(radii.max(initial=0.0))
    with np.errstate(over="ignore"):
        spread = hi - lo
        length = float(np.hypot(*(spread + 2.0 * r)))
        length_of = (f"robots[{int(np.argmax(radii))}].radius"
                     if not 2.0 * r <= float(np.hypot(*spread)) else "robots")
        magnitude, where = float(np.abs(pts).max()), "robots"
        reach = _obstacle_reach(obstacles, origin, stack)
    if len(reach) and reach.max() > magnitude:
        k = int(np.argmax(reach))
        magnitude, where = float(reach.max()), f"obstacles[{k}]"
    if length == 0.0:  # one point robot that does not move: nothing to compare with
        length = 1.0
    return Frame(_frozen_array(origin), length, magnitude, where, length_of)


def _moved_obstacles(obstacles, d: np.ndarray) -> tuple:
    """``obstacles`` moved by ``d``: all polygon vertices in one array (views of it)."""
    out = [DiskObstacle(o.center + d, o.radius) if isinstance(o, DiskObstacle) else None for o in obstacles]
    polys = [k for k, o in enumerate(out) if o is None]
    if polys:
        verts = [obstacles[k].vertices for k in polys]
        moved = np.concatenate(verts) + d
        moved.setflags(write=False)
        ends = np.cumsum([len(v) for v in verts]).tolist()
        for k, poly in zip(polys, PolygonObstacle.views_of(moved, [0] + ends[:-1], ends)):
            out[k] = poly
    return tuple(out)


def _obstacle_reach(obstacles, origin, stack=None) -> np.ndarray:
    """(k,) how far each obstacle reaches from ``origin``: one pass over all
    polygon vertices at once (a map has thousands of polygons; ``stack``:
    :attr:`Scenario.polygon_stack`, made once)."""
    reach = np.empty(len(obstacles))
    if stack is None:
        polys = np.array([k for k, o in enumerate(obstacles) if not isinstance(o, DiskObstacle)], int)
        verts = [obstacles[k].vertices for k in polys]
        sizes = np.fromiter(map(len, verts), dtype=int, count=len(verts))
        stacked = np.concatenate(verts) if verts else np.zeros((0, 2))
    else:
        polys, sizes, stacked = np.asarray(stack[0], int), stack[1], stack[2]
    disk = np.ones(len(obstacles), bool)
    disk[polys] = False
    for k in np.flatnonzero(disk):
        reach[k] = float(np.hypot(*(obstacles[k].center - origin))) + obstacles[k].radius
    if len(polys):
        d = np.hypot(*(stacked - origin).T)
        start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        reach[polys] = np.maximum.reduceat(d, start)
    return reach


def _per_robot(values, name: str, what: str, n: int, *, strict: bool) -> np.ndarray:
    """One finite value >= 0 (> 0 when ``strict``) for all n robots or one
    each, as an (n,) array; errors name ``name`` or ``name[i]``."""
    v = real_array(values, name, ScenarioError)
    try:
        v = np.broadcast_to(v, (n,))
    except ValueError:
        raise ScenarioError(name, f"expected one {what} or {n}, got shape {v.shape}") from None
    bad = np.flatnonzero(~(np.isfinite(v) & ((v > 0) if strict else (v >= 0))))
    if len(bad):
        raise ScenarioError(name if np.ndim(values) == 0 else f"{name}[{bad[0]}]",
                            "must be finite and " + ("> 0" if strict else ">= 0"))
    return v


#: Fields of a Scenario that do not change the scene (see Scenario.with_settings).
_SETTINGS = frozenset({"name", "description", "planner", "field"})
#: Cached properties made from the robots and obstacles only.
_SCENE_ARRAYS = frozenset({"starts", "goals", "radii", "max_speeds", "displacements", "frame",
                           "polygon_stack"})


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
    description: str = ""
    #: None: the heading jumps instantly (the paper's model).
    field: FieldSettings | None = None
    #: Where the obstacles after the listed ones came from, when from a map
    #: (plan files then name the map instead of listing its polygons).
    map_source: "MapSource | None" = None

    __repr__ = summary_repr("name", "n_robots", "obstacles", "workspace", "field")

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @cached_property
    def max_speeds(self) -> np.ndarray:
        """Per-robot speed bounds b_i, shape (n,); pass them to
        :func:`planner.optimal_steps` with :attr:`displacements`."""
        return _frozen_array([r.max_speed for r in self.robots])

    @cached_property
    def frame(self) -> Frame:
        """The scene's reference point and extent (see :class:`Frame`)."""
        return _scene_frame(self.starts, self.goals, self.radii, self.obstacles, self.polygon_stack)

    @property
    def scale(self) -> float:
        """Length scale for tolerances: the scene's extent, ``frame.length``
        (independent of where the scene sits)."""
        return self.frame.length

    def translated(self, offset) -> "Scenario":
        """The same scene moved by ``offset`` (2,): robots, obstacles and walls."""
        d = np.asarray(offset, dtype=float).reshape(2)
        obstacles = _moved_obstacles(self.obstacles, d)
        ws = self.workspace
        if ws is not None:
            ws = Workspace(ws.xmin + d[0], ws.ymin + d[1], ws.xmax + d[0], ws.ymax + d[1])
        moved = self.with_positions(self.starts + d, self.goals + d)
        return Scenario(self.name, moved.robots, obstacles, ws, self.planner, self.description,
                        self.field)

    def with_positions(self, starts, goals) -> "Scenario":
        """The same robots (names, radii) and obstacles with other start and
        goal centres, each (n, 2). Fast for large teams (no per-robot copies).

        Examples
        --------
        >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[1, 0], [4, 0]], radii=0.5)
        >>> sc.with_positions(sc.goals, sc.starts).robots[1].start.tolist()
        [4.0, 0.0]
        """
        starts = _frozen_array(starts).reshape(self.n_robots, 2)
        goals = _frozen_array(goals).reshape(self.n_robots, 2)
        robots = []
        for r, a, b in zip(self.robots, starts, goals):  # rows of read-only arrays stay read-only
            robot = object.__new__(Robot)
            robot.__dict__.update(name=r.name, start=a, goal=b, radius=r.radius,
                                  max_speed=r.max_speed)
            robots.append(robot)
        out = Scenario(self.name, tuple(robots), self.obstacles, self.workspace, self.planner,
                       self.description, self.field, self.map_source)
        out.__dict__.update(starts=starts, goals=goals, radii=self.radii,
                            max_speeds=self.max_speeds)
        if "polygon_stack" in self.__dict__:  # the same obstacles
            out.__dict__["polygon_stack"] = self.polygon_stack
        return out

    def with_settings(self, **changes) -> "Scenario":
        """The same robots, obstacles and walls with other settings (``name``,
        ``description``, ``planner``, ``field``): :func:`dataclasses.replace`
        that keeps the arrays already made from the robots (``starts``,
        ``goals``, ``radii``, ``max_speeds``, ``displacements``, ``frame``), so
        a team of 1e5 robots is not read robot by robot again.

        Examples
        --------
        >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[1, 0], [4, 0]], radii=0.5)
        >>> fast = sc.with_settings(planner=PlannerSettings(time_limit=1.0))
        >>> fast.planner.time_limit, fast.radii is sc.radii
        (1.0, True)
        """
        unknown = sorted(set(changes) - _SETTINGS)
        if unknown:
            raise InputError(f"with_settings: {unknown[0]!r} is not a setting (one of "
                             f"{', '.join(sorted(_SETTINGS))}); robots and obstacles are kept")
        out = replace(self, **changes)
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k in _SCENE_ARRAYS})
        return out

    def centered(self) -> "Scenario":
        """The scene moved so that ``frame.origin`` is at (0, 0): the
        coordinates every check works in. Its frame keeps this scene's extent
        and magnitude. Made once per scenario (it is immutable)."""
        return self._centered

    @cached_property
    def _centered(self) -> "Scenario":
        frame = self.frame
        if not frame.origin.any():
            return self
        local = self.translated(-frame.origin)
        local.__dict__["frame"] = replace(frame, origin=_frozen_array([0.0, 0.0]))
        local.__dict__["_centered"] = local
        return local

    @cached_property
    def starts(self) -> np.ndarray:
        """Start centres, shape (n, 2)."""
        return _frozen_array([r.start for r in self.robots]).reshape(-1, 2)

    @cached_property
    def goals(self) -> np.ndarray:
        """Goal centres, shape (n, 2)."""
        return _frozen_array([r.goal for r in self.robots]).reshape(-1, 2)

    @cached_property
    def radii(self) -> np.ndarray:
        """Robot radii, shape (n,)."""
        return _frozen_array([r.radius for r in self.robots])

    @cached_property
    def displacements(self) -> np.ndarray:
        """z_i = start_i - goal_i, shape (n, 2): the input of the optimal control."""
        return _frozen_array(self.starts - self.goals)

    @cached_property
    def polygon_stack(self) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
        """(ids, sizes, vertices): the indices of the polygon obstacles, their
        vertex counts, and all their vertices stacked (N, 2), read-only. Made
        once (a map's reading seeds it: it has them at hand)."""
        ids = tuple(k for k, o in enumerate(self.obstacles) if isinstance(o, PolygonObstacle))
        verts = [self.obstacles[k].vertices for k in ids]
        sizes = np.fromiter(map(len, verts), dtype=int, count=len(verts))
        stacked = np.concatenate(verts, dtype=float).reshape(-1, 2) if ids else np.zeros((0, 2))
        stacked.setflags(write=False)
        return ids, sizes, stacked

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
        max_speeds=1.0,
        field: FieldSettings | None = None,
    ) -> "Scenario":
        """Build a scenario from arrays (robots named r1, r2, ...).

        ``obstacles`` holds :class:`DiskObstacle` / :class:`PolygonObstacle`
        values; ``workspace`` is a :class:`Workspace` or a 4-sequence;
        ``max_speeds`` a bound for all robots or one per robot (> 0).

        The arguments are checked (numbers, shapes, radii >= 0, a valid
        workspace); the configurations are not (see
        :func:`check_configurations`).

        Raises
        ------
        ScenarioError
            Naming the argument, e.g. ``radii: must be >= 0``.
        """
        starts = _points_arg(starts, "starts")
        goals = _points_arg(goals, "goals")
        if len(goals) != len(starts):
            raise ScenarioError("goals", f"{len(goals)} goals for {len(starts)} starts")
        r = _per_robot(radii, "radii", "radius", len(starts), strict=False)
        b = _per_robot(max_speeds, "max_speeds", "bound", len(starts), strict=True)
        robots = tuple(
            Robot(f"r{i + 1}", s, g, float(q), float(v))
            for i, (s, g, q, v) in enumerate(zip(starts, goals, r, b))
        )
        if isinstance(obstacles, (str, bytes, Mapping)) or not hasattr(obstacles, "__iter__"):
            raise ScenarioError("obstacles", f"expected a sequence of obstacles, got {_kind(obstacles)}")
        obstacles = tuple(obstacles)
        for k, o in enumerate(obstacles):
            if not isinstance(o, (DiskObstacle, PolygonObstacle)):
                raise ScenarioError(f"obstacles[{k}]", f"expected a DiskObstacle or PolygonObstacle, "
                                                       f"got {type(o).__name__}")
        if workspace is not None and not isinstance(workspace, Workspace):
            if isinstance(workspace, (str, bytes)) or not hasattr(workspace, "__len__"):
                raise ScenarioError("workspace", f"expected [xmin, ymin, xmax, ymax], got {_kind(workspace)}")
            workspace = _workspace(list(workspace))
        if not isinstance(name, str):
            raise ScenarioError("name", f"expected a string, got {_kind(name)}")
        if planner is not None and not isinstance(planner, PlannerSettings):
            raise ScenarioError("planner", f"expected PlannerSettings, got {type(planner).__name__}")
        if field is not None and not isinstance(field, FieldSettings):
            raise ScenarioError("field", f"expected FieldSettings, got {type(field).__name__}")
        out = cls(name, robots, obstacles, workspace, planner or PlannerSettings(), field=field)
        # The arrays are at hand: seed the cached properties (same values as the robots').
        out.__dict__.update(starts=_frozen_array(starts), goals=_frozen_array(goals),
                            radii=_frozen_array(r), max_speeds=_frozen_array(b))
        return out


def _points_arg(value, where: str) -> np.ndarray:
    """An (n, 2) array of finite numbers (a library argument)."""
    arr = real_array(value, where, ScenarioError)
    if arr.size == 0:
        return arr.reshape(0, 2)
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ScenarioError(where, f"expected shape (n, 2), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if len(bad):
        raise ScenarioError(f"{where}[{bad[0]}]", "not finite")
    return arr


# ---------------------------------------------------------------------------
# Parsing and validation: YAML text -> mapping -> Scenario.

_TOP_KEYS = ("name", "description", "robots", "obstacles", "workspace", "map", "cell", "origin",
             "planner", "field")
_ROBOT_KEYS = ("name", "start", "goal", "radius", "max_speed")
_FIELD_KEYS = ("max_turn_rate", "initial_heading", "switch_cost")
_DISK_KEYS = ("center", "radius")
_POLYGON_KEYS = ("polygon",)
_PLANNER_KEYS = ("time_limit", "seed", "optimal_only", "work_limit", "portfolio")


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # libyaml: 6x faster
    """``yaml.SafeLoader`` that rejects a key given twice in one mapping, and
    reads ``1e3`` as the number people mean (YAML 1.2; YAML 1.1 wants ``1.0e3``)."""


_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))

_MERGE_TAG = "tag:yaml.org,2002:merge"


def _construct_unique_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:  # ``<<: *base``: merged keys may be overridden
            continue
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:  # unhashable key; let the base constructor complain
            break
        if dup:
            line = key_node.start_mark.line + 1
            raise ScenarioError(str(key), f"key given twice (line {line})")
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_unique_mapping)


# A fast lane for big teams. libyaml (even through CSafeLoader) builds about
# 25 000 robots a second: 4 s for 10^5. Robot lists written one robot per
# line (``- {name: r1, start: [x, y], goal: [x, y], radius: r}``, as
# ``planner generate`` writes them) or in PyYAML's block style (``- name:
# r1`` then ``  start: [x, y]``, ...) are read here with one regular
# expression per line, into exactly the values YAML gives: numbers written
# plainly (``-12``, ``0.5``, ``1.5e-3``), names that YAML reads as strings.
# Everything else, and any doubt, goes to YAML whole (see _load_yaml).
_NUM = r"-?(?:0|[1-9][0-9]{0,30})(?:\.[0-9]{1,30})?(?:[eE][-+]?[0-9]{1,3})?"
_WORD = r"[A-Za-z_][A-Za-z0-9_-]{0,200}"
_VALUE = rf"\[{_NUM}, {_NUM}\]|{_NUM}|{_WORD}"
_PAIR = rf"(name|start|goal|radius|max_speed): ({_VALUE})"
_FLOW_ROBOT = re.compile(rf"( *)- \{{{_PAIR}((?:, {_PAIR})*)\}}")
_BLOCK_FIRST = re.compile(rf"( *)- {_PAIR}")
_BLOCK_NEXT = re.compile(rf"( *){_PAIR}")
_PAIRS = re.compile(_PAIR)
#: The form ``planner generate`` writes, read with one match.
_GENERATED_ROBOT = re.compile(rf"( *)- \{{name: ({_WORD}), start: \[({_NUM}), ({_NUM})\], "
                              rf"goal: \[({_NUM}), ({_NUM})\], radius: ({_NUM})"
                              rf"(?:, max_speed: ({_NUM}))?\}}")
#: Plain words YAML 1.1 reads as booleans or null.
_NOT_STRINGS = frozenset("yes Yes YES no No NO true True TRUE false False FALSE on On ON off Off "
                         "OFF null Null NULL".split())


def _yaml_number(text: str):
    return float(text) if "." in text or "e" in text or "E" in text else int(text)


def _scalar(text: str):
    """The value YAML gives a scalar the fast lane accepts (None: not one)."""
    if text[0] == "[":
        a, b = text[1:-1].split(", ")
        return [_yaml_number(a), _yaml_number(b)]
    if text[0] == "-" or text[0].isdigit():
        return _yaml_number(text)
    return None if text in _NOT_STRINGS else text


def _fast_robots(lines: list[str], first: int):
    """Parse the robot lines after ``robots:`` (line ``first - 1``): returns
    (robots, end), ``end`` the first line after them, or None when a line is
    not one the fast lane reads."""
    robots: list[dict] = []
    indent = None
    k = first
    while k < len(lines):
        line = lines[k]
        if not line.strip() or line.lstrip().startswith("#"):
            k += 1
            continue
        m = _GENERATED_ROBOT.fullmatch(line)
        if m is not None and m.group(2) not in _NOT_STRINGS:
            if indent is None:
                indent = m.group(1)
            if m.group(1) != indent:
                return None
            g = m.groups()
            robot = {"name": g[1], "start": [_yaml_number(g[2]), _yaml_number(g[3])],
                     "goal": [_yaml_number(g[4]), _yaml_number(g[5])], "radius": _yaml_number(g[6])}
            if g[7] is not None:
                robot["max_speed"] = _yaml_number(g[7])
            robots.append(robot)
            k += 1
            continue
        m = _FLOW_ROBOT.fullmatch(line)
        if m is None:
            m = _BLOCK_FIRST.fullmatch(line)
            if m is None:
                if line[0] in " \t-":  # more of the list, in a form not read here
                    return None
                break
            pairs = [m.group(2, 3)]
            while k + 1 < len(lines):
                nxt = _BLOCK_NEXT.fullmatch(lines[k + 1])
                if nxt is None or len(nxt.group(1)) != len(m.group(1)) + 2:
                    break
                pairs.append(nxt.group(2, 3))
                k += 1
        else:
            pairs = [m.group(2, 3)] + _PAIRS.findall(m.group(4))
        if indent is None:
            indent = m.group(1)
        if m.group(1) != indent:
            return None
        robot = {}
        for key, text in pairs:
            value = _scalar(text)
            if key in robot or value is None:  # a key given twice, or not a string
                return None
            robot[key] = value
        robots.append(robot)
        k += 1
    return robots, k


def _load_yaml(text: str):
    """``yaml.load(text, Loader=_UniqueKeyLoader)``, with a top-level
    ``robots:`` list read by the fast lane when it can. The rest of the file
    is still parsed by YAML, with the robot lines blanked (line numbers
    keep) and ``robots:`` given a one-off placeholder; the result is used
    only when that placeholder came back as the top-level block mapping's
    ``robots`` value. Otherwise (or on any error) YAML parses the original
    text, so every message and verdict is YAML's own."""
    lines = text.split("\n")
    heads = [k for k, line in enumerate(lines) if line == "robots:"]
    if len(heads) == 1 and len(lines) > 64:
        fast = _fast_robots(lines, heads[0] + 1)
        if fast is not None and fast[0]:
            robots, end = fast
            token = f"fast_lane_{os.urandom(8).hex()}"
            blanked = lines[:heads[0]] + [f"robots: {token}"] + [""] * (end - heads[0] - 1) + lines[end:]
            try:
                loader = _UniqueKeyLoader("\n".join(blanked))
                try:
                    node = loader.get_single_node()
                    if isinstance(node, yaml.MappingNode) and not node.flow_style:
                        data = loader.construct_document(node)
                        if isinstance(data, dict) and data.get("robots") == token:
                            data["robots"] = robots
                            return data
                finally:
                    loader.dispose()
            except (yaml.YAMLError, ScenarioError, RecursionError, ValueError):
                pass
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def read_input_file(path: Path, error, kind: str, limit: int = MAX_SCENARIO_BYTES) -> bytes:
    """The bytes of an input file; ``error(reason)`` makes the exception
    raised when it is missing, a directory, not a regular file (a device,
    FIFO or socket), larger than ``limit`` bytes or unreadable."""
    kind = kind.removeprefix("an ").removeprefix("a ")
    return _read_regular(os.fspath(path), limit, lambda _where, reason: error(reason), kind)


#: ``budget_for(planner)``: the budget a map is read under, given the
#: scenario's planner settings (see :func:`load_scenario`).
BudgetFor = Callable[["PlannerSettings"], "Budget"]


def load_scenario(path, *, budget_for: BudgetFor | None = None) -> Scenario:
    """Read and validate a scenario YAML file.

    Parameters
    ----------
    path : str or os.PathLike
    budget_for : callable, optional
        ``budget_for(planner_settings)`` gives the :class:`planner.budget.Budget`
        a ``map`` is read under (``planner plan`` charges reading to its
        limits); reading that reaches its limit gives a scenario whose
        ``map_source.complete`` is False (the listed obstacles alone).

    Returns
    -------
    Scenario
        Named after the file stem unless the file sets ``name``.

    Raises
    ------
    ScenarioError
        One line naming the file or the offending field: a missing, empty,
        binary or non-YAML file, an unknown key, a bad value, or robots that
        overlap at start or goal.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "two.yaml").write_text(
    ...     "robots:\\n  - {start: [0, 0], goal: [1, 0]}\\n  - {start: [0, 1], goal: [1, 1]}\\n")
    >>> sc = load_scenario(d / "two.yaml")
    >>> sc.name, [r.name for r in sc.robots]
    ('two', ['r1', 'r2'])
    """
    where = input_path(path, ScenarioError)
    path = Path(where)
    raw = read_input_file(path, lambda reason: ScenarioError(where, reason), "a scenario file")
    if b"\x00" in raw:
        raise ScenarioError(where, "not a text file (binary data)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(where, "not a text file (not UTF-8)") from None
    if not text.strip():
        raise ScenarioError(where, "file is empty")
    with gc_paused():
        return _parse_text(text, where, path, budget_for)


def _parse_text(text: str, where: str, path: Path, budget_for: BudgetFor | None = None) -> Scenario:
    try:
        data = _load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        if "maximum nesting depth" in problem:  # libyaml's own depth limit
            raise ScenarioError(where, "nested too deeply to be a scenario") from None
        raise ScenarioError(where, f"not valid YAML{at}: {problem}") from None
    except RecursionError:
        raise ScenarioError(where, "nested too deeply to be a scenario") from None
    if data is None:
        raise ScenarioError(where, "file is empty (only comments)")
    if not isinstance(data, Mapping):
        raise ScenarioError(where, f"expected a mapping with a 'robots' list at the top level, "
                                   f"got {_kind(data)}")
    return parse_scenario(data, name=path.stem, base_dir=path.parent, budget_for=budget_for)


def parse_scenario(mapping: Mapping[str, Any], *, name: str = "scenario",
                   base_dir=None, budget_for: BudgetFor | None = None) -> Scenario:
    """Validate a scenario mapping (the content of a YAML file).

    Parameters
    ----------
    mapping : Mapping
        Keys ``robots`` (required), ``name``, ``description``, ``obstacles``,
        ``workspace``, ``planner``; see the schema in the module docstring.
    name : str
        Used when the mapping has no ``name``.
    base_dir : str or os.PathLike, optional
        Folder a relative ``map`` path is read from (default: the current one).
    budget_for : callable, optional
        As in :func:`load_scenario`.

    Raises
    ------
    ScenarioError
        Naming the field, e.g. ``robots[2].radius: must be >= 0``.

    Examples
    --------
    >>> sc = parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 2], "radius": 0.1}],
    ...                      "obstacles": [{"center": [5, 5], "radius": 1}]})
    >>> sc.n_robots, sc.robots[0].name, sc.obstacles[0].radius
    (1, 'r1', 1.0)
    >>> parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 2], "radius": -1}]})
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: robots[0].radius: must be >= 0
    """
    if not isinstance(mapping, Mapping):
        raise ScenarioError("", f"expected a mapping with a 'robots' list at the top level, "
                                f"got {_kind(mapping)}")
    _check_keys(mapping, _TOP_KEYS, "")
    if "name" in mapping:
        name = _string(mapping["name"], "name")
    description = _string(mapping["description"], "description", allow_empty=True) \
        if "description" in mapping else ""
    if "robots" not in mapping:
        raise ScenarioError("robots", "required (a list of at least one robot)")
    fast = _robots_fast(mapping["robots"]) if type(mapping["robots"]) is list else None
    robots, arrays = fast if fast is not None else (_robots(mapping["robots"]), {})
    obstacles = _obstacles(mapping.get("obstacles", []))
    workspace = _workspace(mapping["workspace"]) if mapping.get("workspace") is not None else None
    planner = _planner(mapping.get("planner", {}))
    source = None
    if any(key in mapping for key in ("map", "cell", "origin")):
        from .maps import scenario_map

        budget = None if budget_for is None else budget_for(planner)
        listed = obstacles
        obstacles, workspace, source, stack = scenario_map(mapping, base_dir, obstacles, workspace, budget)
        if stack is not None and not any(isinstance(o, PolygonObstacle) for o in listed):
            arrays = dict(arrays, polygon_stack=(tuple(range(len(listed), len(obstacles))), stack[1], stack[0]))
    field_settings = _field(mapping["field"]) if mapping.get("field") is not None else None
    scenario = Scenario(name, robots, obstacles, workspace, planner, description, field_settings,
                        source)
    scenario.__dict__.update(arrays)  # the cached arrays, when already built
    scenario.frame.check_resolution()  # first: the checks need resolvable coordinates
    check_configurations(scenario)
    return scenario


def check_configurations(scenario: Scenario, *, tol: float = TOUCH_TOL) -> None:
    """Raise :class:`ScenarioError` unless the start and the goal configuration
    are collision-free: robot disks pairwise disjoint, clear of every obstacle
    and inside the workspace (touching within ``tol`` times the scene's extent
    is allowed; regions are open sets). The checks run in coordinates
    relative to the scene's reference point (:attr:`Scenario.frame`)."""
    check_configuration(scenario, scenario.starts, "start", tol=tol)
    check_configuration(scenario, scenario.goals, "goal", tol=tol)


def check_configuration(scenario: Scenario, points, when: str, *, tol: float = TOUCH_TOL) -> None:
    """:func:`check_configurations` for one configuration of the robots,
    ``points`` (n, 2) in the scene's coordinates; ``when`` names it in the
    error (``start``, ``goal``, ``waypoint``).

    Examples
    --------
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[1, 0], [4, 0]], radii=0.5)
    >>> check_configuration(sc, [[0, 0], [2, 0]], "waypoint")  # clear: no error
    >>> try:
    ...     check_configuration(sc, [[0, 0], [0.5, 0]], "waypoint")
    ... except ScenarioError as exc:
    ...     print(exc.field)
    robots[0]
    """
    # relative to the frame's origin, moving only what is checked (not a
    # centred copy of every obstacle: a map has tens of thousands)
    frame = scenario.frame
    pts = frame.local(np.asarray(points, dtype=float).reshape(-1, 2))
    atol = frame.tolerance(tol)
    _check_pairs(scenario, pts, when, atol)
    _check_obstacles(scenario, pts, when, atol, frame.origin)
    _check_walls(scenario, pts, when, atol, frame.origin)


def _overlap(where: str, sentence: str) -> ScenarioError:
    """An error whose message is a whole sentence naming both things."""
    err = ScenarioError("", sentence)
    err.field, err.reason = where, sentence
    return err


def _label(scenario: Scenario, i: int) -> str:
    return f"robots[{i}] ({scenario.robots[i].name})"


#: Up to this many robots the start/goal overlap check tries every pair.
_ALL_PAIRS_UP_TO = 64


def _check_pairs(scenario, pts, when, atol):
    n = len(pts)
    if n < 2:
        return
    radii = scenario.radii
    if n <= _ALL_PAIRS_UP_TO:  # every pair, in the k-d tree's order, without the 0.2 s scipy import
        pairs = np.stack(np.triu_indices(n, 1), axis=1)
    else:
        from scipy.spatial import cKDTree

        reach = 2.0 * float(radii.max()) + atol
        pairs = cKDTree(pts).query_pairs(reach, output_type="ndarray").reshape(-1, 2)
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]  # the first pair in robot order
    if not len(pairs):
        return
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.hypot(*(pts[i] - pts[j]).T) - radii[i] - radii[j]
    bad = np.flatnonzero(gap < -atol)
    if len(bad):
        a, b = int(i[bad[0]]), int(j[bad[0]])
        raise _overlap(f"robots[{a}]", f"{_label(scenario, a)} and {_label(scenario, b)} overlap at {when}")


def _check_obstacles(scenario, pts, when, atol, origin):
    """The first obstacle (in order) a robot overlaps, and its first robot;
    polygons through an index (a map has thousands). ``pts`` and the checks
    are relative to ``origin``."""
    radii = scenario.radii
    worst = None  # (obstacle, robot)
    is_disk = np.ones(len(scenario.obstacles), bool)
    is_disk[list(scenario.polygon_stack[0])] = False
    for o in np.flatnonzero(is_disk).tolist():
        obs = scenario.obstacles[o]
        gap = np.hypot(*(pts - (obs.center - origin)).T) - radii - obs.radius
        bad = np.flatnonzero(gap < -atol)
        if len(bad):
            worst = (o, int(bad[0]))
            break
    hit = _polygon_overlaps(scenario, pts, atol, origin)
    if hit is not None and (worst is None or hit < worst):
        worst = hit
    if worst is not None:
        o, i = worst
        raise _overlap(f"robots[{i}]", f"{_label(scenario, i)} and obstacles[{o}] overlap at {when}")


#: Up to this many robot x polygon pairs, polygons whose bounding box is
#: beyond every robot's reach are left out before shapely sees them.
_BOX_PAIRS = 1_000_000


def _polygon_overlaps(scenario, pts, atol, origin):
    """(obstacle, robot) of the first polygon obstacle a robot disk
    overlaps, or None; relative to ``origin``."""
    import shapely

    index, sizes, stacked = scenario.polygon_stack
    if not index or not len(pts):
        return None
    radii = scenario.radii
    reach = float(radii.max()) + atol
    stacked = stacked - origin
    if len(pts) * len(index) <= _BOX_PAIRS:  # a box farther than any robot reaches: left out
        first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        lo = np.stack([np.minimum.reduceat(stacked[:, a], first) for a in (0, 1)], axis=1)
        hi = np.stack([np.maximum.reduceat(stacked[:, a], first) for a in (0, 1)], axis=1)
        gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - hi[None]), 0.0)
        near = np.flatnonzero((np.hypot(gap[..., 0], gap[..., 1]) <= 2.0 * reach).any(axis=0))
        keep = np.repeat(np.isin(np.arange(len(index)), near), sizes)
        index, sizes, stacked = [index[k] for k in near.tolist()], sizes[near], stacked[keep]
        if not index:
            return None
    rings = shapely.linearrings(stacked, indices=np.repeat(np.arange(len(sizes)), sizes))
    polys = shapely.polygons(rings)
    points = shapely.points(pts)
    pi, gi = shapely.STRtree(polys).query(points, predicate="dwithin", distance=reach)
    if not len(pi):
        return None
    # A point robot on an edge touches; one inside (deeper than atol) overlaps.
    core = shapely.buffer(polys[gi], -atol, join_style="mitre") if atol > 0 else polys[gi]
    bad = (shapely.distance(polys[gi], points[pi]) < radii[pi] - atol) | shapely.contains(core, points[pi])
    if not bad.any():
        return None
    o = np.asarray(index)[gi[bad]]
    first = np.lexsort((pi[bad], o))[0]
    return int(o[first]), int(pi[bad][first])


def _check_walls(scenario, pts, when, atol, origin):
    ws = scenario.workspace
    if ws is None:
        return
    ws = Workspace(ws.xmin - origin[0], ws.ymin - origin[1], ws.xmax - origin[0], ws.ymax - origin[1])
    r = scenario.radii
    inside = ((pts[:, 0] - r >= ws.xmin - atol) & (pts[:, 0] + r <= ws.xmax + atol)
              & (pts[:, 1] - r >= ws.ymin - atol) & (pts[:, 1] + r <= ws.ymax + atol))
    bad = np.flatnonzero(~inside)
    if len(bad):
        i = int(bad[0])
        raise _overlap(f"robots[{i}]", f"{_label(scenario, i)} is not inside the workspace at {when}")


def _kind(value) -> str:
    if isinstance(value, np.generic):  # plain numbers in messages, never np.float64(...)
        value = value.item()
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return f"the string {value[:30]!r}"
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {value!r}"[:60]


def _check_keys(mapping: Mapping, allowed, where: str) -> None:
    for key in mapping:
        if key not in allowed:
            at = f"{where}.{key}" if where else str(key)
            raise ScenarioError(at, f"unknown key (allowed: {', '.join(allowed)})")


def _string(value, where: str, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or (not allow_empty and not value.strip()):
        raise ScenarioError(where, f"expected a non-empty string, got {_kind(value)}")
    return value


def _is_real(value) -> bool:
    """An int or float (numpy's too), not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def _is_finite(value) -> bool:
    """A real number (not a bool) that converts to a finite float."""
    if not _is_real(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def _number(value, where: str) -> float:
    if not _is_real(value):
        raise ScenarioError(where, f"expected a number, got {_kind(value)}")
    if not _is_finite(value):
        raise ScenarioError(where, "must be finite")
    return float(value)


def _point(value, where: str) -> np.ndarray:
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise ScenarioError(where, f"expected two finite numbers, got {_kind(value)}")
    return np.array([_number(v, f"{where}[{k}]") for k, v in enumerate(value)], dtype=float)


def _list(value, where: str):
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(where, f"expected a list, got {_kind(value)}")
    return value


#: Exact types the fast path of :func:`_robots` takes as numbers (YAML's and
#: JSON's); anything else (numpy scalars, bools, strings) goes the slow way.
_PLAIN_NUMBERS = (float, int)
_ROBOT_KEY_SET = frozenset(("name", "start", "goal", "radius", "max_speed"))


def _plain_point(p) -> bool:
    return type(p) is list and len(p) == 2 and type(p[0]) in _PLAIN_NUMBERS \
        and type(p[1]) in _PLAIN_NUMBERS


def _robots_fast(items):
    """:func:`_robots` for the common case, vectorized: every robot a dict of
    known keys with plain numbers and a string name or none, all values
    valid. Returns (robots, arrays), or None whenever anything is unusual or
    wrong: :func:`_robots` then finds (and words) the first problem as it
    always has."""
    n = len(items)
    if not n:
        return None
    pts, names, radii, speeds = [], [], [], []
    for i, item in enumerate(items):
        if type(item) is not dict or not item.keys() <= _ROBOT_KEY_SET:
            return None
        start, goal = item.get("start"), item.get("goal")
        if not (_plain_point(start) and _plain_point(goal)):
            return None
        name = item.get("name", None)
        if name is None:
            if "name" in item:
                return None
            name = f"r{i + 1}"
        elif type(name) is not str or not name.strip():
            return None
        radius, speed = item.get("radius", 0.0), item.get("max_speed", 1.0)
        if type(radius) not in _PLAIN_NUMBERS or type(speed) not in _PLAIN_NUMBERS:
            return None
        pts.append(start)
        pts.append(goal)
        names.append(name)
        radii.append(radius)
        speeds.append(speed)
    if len(set(names)) != n:
        return None
    try:
        xy = np.array(pts, dtype=float).reshape(n, 2, 2)
        r, b = np.array(radii, dtype=float), np.array(speeds, dtype=float)
    except OverflowError:  # an integer beyond the float range
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        ok = (np.isfinite(xy).all() and np.isfinite(r).all() and (r >= 0).all()
              and np.isfinite(b).all() and (b > 0).all()
              and np.isfinite(np.abs(xy[:, 0] - xy[:, 1]) / b[:, None]).all())
    if not ok:
        return None
    starts, goals = _frozen_array(xy[:, 0]), _frozen_array(xy[:, 1])
    robots = []
    for name, a, g, q, v in zip(names, starts, goals, r.tolist(), b.tolist()):
        robot = object.__new__(Robot)  # the fields are checked: no __post_init__ copies
        robot.__dict__.update(name=name, start=a, goal=g, radius=q, max_speed=v)
        robots.append(robot)
    return tuple(robots), dict(starts=starts, goals=goals, radii=_frozen_array(r),
                               max_speeds=_frozen_array(b))


def _robots(value) -> tuple[Robot, ...]:
    items = _list(value, "robots")
    if not items:
        raise ScenarioError("robots", "at least one robot is required")
    robots = []
    used: dict[str, int] = {}
    for i, item in enumerate(items):
        where = f"robots[{i}]"
        if not isinstance(item, Mapping):
            raise ScenarioError(where, f"expected a mapping with 'start' and 'goal', got {_kind(item)}")
        _check_keys(item, _ROBOT_KEYS, where)
        for key in ("start", "goal"):
            if key not in item:
                raise ScenarioError(where, f"missing '{key}'")
        name = _string(item["name"], f"{where}.name") if "name" in item else f"r{i + 1}"
        if name in used:
            if "name" in item:
                raise ScenarioError(f"{where}.name", f"{name!r} is already the name of robots[{used[name]}]")
            raise ScenarioError(f"{where}.name", f"the default name {name!r} is taken by "
                                                 f"robots[{used[name]}]; give this robot a name")
        used[name] = i
        radius = _number(item["radius"], f"{where}.radius") if "radius" in item else 0.0
        if radius < 0:
            raise ScenarioError(f"{where}.radius", "must be >= 0")
        max_speed = _number(item["max_speed"], f"{where}.max_speed") if "max_speed" in item else 1.0
        if not max_speed > 0:
            raise ScenarioError(f"{where}.max_speed", "must be > 0")
        reach = np.abs(_point(item["start"], f"{where}.start") - _point(item["goal"], f"{where}.goal"))
        with np.errstate(over="ignore"):
            if not np.isfinite(reach / max_speed).all():
                raise ScenarioError(f"{where}.max_speed", "too small: the travel time overflows")
        robots.append(Robot(name, _point(item["start"], f"{where}.start"),
                            _point(item["goal"], f"{where}.goal"), radius, max_speed))
    return tuple(robots)


def _obstacles(value) -> tuple[Obstacle, ...]:
    if value is None:
        return ()
    items = _list(value, "obstacles")
    out: list[Obstacle] = []
    for o, item in enumerate(items):
        where = f"obstacles[{o}]"
        if not isinstance(item, Mapping):
            raise ScenarioError(where, f"expected a mapping (a disk with 'center' and 'radius', "
                                       f"or a 'polygon'), got {_kind(item)}")
        if "polygon" in item:
            _check_keys(item, _POLYGON_KEYS, where)
            out.append(_polygon(item["polygon"], f"{where}.polygon"))
            continue
        if "center" not in item and "radius" not in item:
            _check_keys(item, _DISK_KEYS + _POLYGON_KEYS, where)
            raise ScenarioError(where, "expected 'center' and 'radius' (a disk) or 'polygon'")
        _check_keys(item, _DISK_KEYS, where)
        for key in _DISK_KEYS:
            if key not in item:
                raise ScenarioError(where, f"missing '{key}'")
        radius = _number(item["radius"], f"{where}.radius")
        if radius <= 0:
            raise ScenarioError(f"{where}.radius", "must be > 0")
        out.append(DiskObstacle(_point(item["center"], f"{where}.center"), radius))
    return tuple(out)


def _polygon(value, where: str) -> PolygonObstacle:
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    pts = _list(value, where)
    if len(pts) < 3:
        raise ScenarioError(where, f"needs at least 3 vertices, got {len(pts)}")
    verts = np.array([_point(p, f"{where}[{k}]") for k, p in enumerate(pts)])
    if len(verts) > 3 and np.array_equal(verts[0], verts[-1]):
        verts = verts[:-1]  # a closed ring, as shapely writes it
    poly = Polygon(verts)
    if not poly.is_valid or len(np.unique(verts, axis=0)) != len(verts):
        reason = explain_validity(poly) if not poly.is_valid else "repeated vertex"
        raise ScenarioError(where, f"not a simple polygon ({reason})")
    if not poly.area > 0:
        raise ScenarioError(where, "not a simple polygon (zero area)")
    return PolygonObstacle(verts)


def _workspace(value) -> Workspace:
    where = "workspace"
    if not (isinstance(value, (list, tuple)) and len(value) == 4):
        raise ScenarioError(where, f"expected four finite numbers [xmin, ymin, xmax, ymax], "
                                   f"got {_kind(value)}")
    xmin, ymin, xmax, ymax = (_number(v, f"{where}[{k}]") for k, v in enumerate(value))
    if not xmin < xmax:
        raise ScenarioError(where, "xmin must be < xmax")
    if not ymin < ymax:
        raise ScenarioError(where, "ymin must be < ymax")
    return Workspace(xmin, ymin, xmax, ymax)


#: Longest time limit honoured (seconds, about 11.6 days); larger ones are
#: capped to it, so every timer and deadline stays in range.
MAX_TIME_LIMIT = 1e6

#: Seeds are integers in [0, SEED_BOUND).
SEED_BOUND = 2 ** 64


def check_time_limit(value, where: str = "planner.time_limit") -> float:
    """A time limit in seconds: a finite number > 0, capped at :data:`MAX_TIME_LIMIT`."""
    t = _number(value, where)
    if not t > 0:
        raise ScenarioError(where, "must be > 0")
    return min(t, MAX_TIME_LIMIT)


#: Work limits are capped to this (units of work, :mod:`planner.budget`).
MAX_WORK_LIMIT = 10 ** 15


def check_work_limit(value, where: str = "planner.work_limit") -> int:
    """A work limit: an integer >= 1 (units of work), capped at :data:`MAX_WORK_LIMIT`."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer (units of work), got {_kind(value)}")
    if value < 1:
        raise ScenarioError(where, "must be >= 1")
    return int(min(value, MAX_WORK_LIMIT))


#: Most candidates one portfolio may run (:mod:`planner.portfolio`).
MAX_CANDIDATES = 64


def check_portfolio(value, where: str = "planner.portfolio") -> int:
    """A number of portfolio candidates: an integer in [1, MAX_CANDIDATES] (1: none)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer (candidates), got {_kind(value)}")
    if not 1 <= value <= MAX_CANDIDATES:
        raise ScenarioError(where, f"must be in [1, {MAX_CANDIDATES}]")
    return int(value)


def check_seed(value, where: str = "planner.seed") -> int:
    """A random seed: an integer in [0, 2**64)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer, got {_kind(value)}")
    if value < 0:
        raise ScenarioError(where, "must be >= 0")
    if value >= SEED_BOUND:
        raise ScenarioError(where, "must be < 2**64")
    return int(value)


def check_flag(value, where: str) -> bool:
    """A true / false option (a bool, not a string or a number)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ScenarioError(where, f"expected true or false, got {_kind(value)}")
    return bool(value)


def _planner(value) -> PlannerSettings:
    if value is None:
        return PlannerSettings()
    if not isinstance(value, Mapping):
        raise ScenarioError("planner", f"expected a mapping, got {_kind(value)}")
    _check_keys(value, _PLANNER_KEYS, "planner")
    defaults = PlannerSettings()
    time_limit = check_time_limit(value["time_limit"]) if "time_limit" in value else defaults.time_limit
    seed = check_seed(value["seed"]) if "seed" in value else defaults.seed
    optimal_only = check_flag(value.get("optimal_only", defaults.optimal_only), "planner.optimal_only")
    work_limit = None if value.get("work_limit") is None else check_work_limit(value["work_limit"])
    portfolio = check_portfolio(value["portfolio"]) if "portfolio" in value else defaults.portfolio
    return PlannerSettings(time_limit, seed, optimal_only, work_limit, portfolio)


def _field(value) -> FieldSettings:
    if not isinstance(value, Mapping):
        raise ScenarioError("field", f"expected a mapping, got {_kind(value)}")
    _check_keys(value, _FIELD_KEYS, "field")
    if value.get("max_turn_rate") is None and value.get("switch_cost") is None:
        raise ScenarioError("field", "missing 'max_turn_rate' (rad/s) or 'switch_cost' (s)")
    rate = value.get("max_turn_rate")
    if rate is not None:
        rate = _number(rate, "field.max_turn_rate")
        if not rate > 0:
            raise ScenarioError("field.max_turn_rate", "must be > 0")
    heading = value.get("initial_heading")
    if heading is not None:
        if rate is None:
            raise ScenarioError("field.initial_heading", "needs field.max_turn_rate (without a "
                                "turn rate the heading jumps)")
        heading = _number(heading, "field.initial_heading")
    return FieldSettings(rate, heading, check_switch_cost(value.get("switch_cost", 0.0),
                                                          "field.switch_cost"))


def check_switch_cost(value, where: str = "switch_cost") -> float:
    """Seconds per heading switch: a finite number >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0:
        raise ScenarioError(where, f"expected a finite number >= 0 (seconds), got {value!r}")
    return float(value)
