"""The :class:`Scenario`: a whole planning problem, its arrays made once, and
:meth:`Scenario.from_arrays` for callers with arrays at hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Mapping

import numpy as np

from .._arrays import real_array
from .._checks import check_number, kind as _kind
from .._repr import summary_repr
from ..errors import InputError, ScenarioError
from .blocks import parse_workspace as _workspace
from .maps import MapSource
from .schema import (DiskObstacle, FieldSettings, Frame, Obstacle, PlannerSettings, PolygonObstacle, Robot,
                     Workspace, frozen_array as _frozen_array)

__all__ = ["Scenario"]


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
    out: list[Obstacle | None] = [DiskObstacle(o.center + d, o.radius) if isinstance(o, DiskObstacle)
                                  else None for o in obstacles]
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
    if len(bad):  # the first bad one, worded as every number check words it
        where = name if np.ndim(values) == 0 else f"{name}[{bad[0]}]"
        check_number(v[bad[0]], where, minimum=0, strict=strict)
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
    map_source: MapSource | None = None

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
        polys = [(k, o.vertices) for k, o in enumerate(self.obstacles) if isinstance(o, PolygonObstacle)]
        ids, verts = tuple(k for k, _ in polys), [v for _, v in polys]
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
            Naming the argument, e.g. ``radii: must be a finite number >= 0, got float -1.0``.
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
