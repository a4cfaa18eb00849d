"""Figures and animations of plans: the workspace, the hull, the coordination space.

This is the only module that imports matplotlib, and it does so inside the
functions, on an Agg canvas of its own (no pyplot, no global backend), so
``import planner`` stays light and figures can be made in any process.

Every drawing function returns what it drew as data next to the artists
(:class:`WorkspaceDrawing`, :class:`HullDrawing`, :class:`CoordinationDrawing`),
and every artist carries a ``gid`` naming it (``"path:r1"``, ``"hull"``,
``"headings"``, ``"costates"``, ``"region:robot:0:3"``, ...), so tests can
compare the picture with the plan without looking at pixels.

What is drawn, after the paper's figures:

* workspace (Fig. 1(a), 6(a)): the arena, obstacles (grey), each robot as a
  disk at its start (filled) and goal (outlined), and its replayed path, one
  colour per robot; robots on the hull solid, the others dotted;
* hull (Fig. 1(b), 3(b), 4(b)): conv{+-z_i} with its vertices, the headings
  U_j as arrows on the hull edges they run along (green), the costates p_i
  at the hull robots' z_i (orange), and the motion translated so every goal
  is at the origin;
* coordination space (Fig. 6(b)): the box [0, T_1] x [0, T_2], the exact
  collision regions {tau : |c + M tau| < r} (robot-robot green, robot-obstacle
  yellow, walls grey) and the monotone path (red). For eta > 2 each panel is
  an exact 2-D slice of the box through a corner of the path, spanned by the
  two axes the path turns between, with the other tau_j held at the corner.
"""

from __future__ import annotations

import os
import shutil
import textwrap
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ._arrays import plain as _plain
from ._arrays import read_only as _ro
from ._atomic import write_atomically
from .control.plan import in_order_schedule
from .errors import InputError

__all__ = [
    "FIGURE_FORMATS",
    "MOVIE_FORMATS",
    "WorkspaceDrawing",
    "HullDrawing",
    "RegionDrawing",
    "CoordinationPanel",
    "CoordinationDrawing",
    "MovieInfo",
    "check_output",
    "draw_workspace",
    "draw_hull",
    "draw_coordination",
    "coordination_panels",
    "coordination_view",
    "schedule_corners",
    "region_boundary",
    "figure",
    "save_figure",
    "animate",
]

#: Static figure formats, chosen by the file suffix.
FIGURE_FORMATS = ("png", "svg", "pdf")
#: Movie formats: GIF needs only Pillow; MP4 needs ffmpeg on the PATH.
MOVIE_FORMATS = ("gif", "mp4")

#: Points on each closed region boundary.
BOUNDARY_POINTS = 181
#: A singular value this small relative to the largest makes M rank-deficient.
RANK_TOL = 1e-9
#: At most this many slices are drawn for eta > 2.
MAX_SLICES = 6

ROBOT_REGION = "#7fc97f"  # green, as in Fig. 6(b)
OBSTACLE_REGION = "#f5d742"  # yellow
WALL_REGION = "#bbbbbb"
PATH_COLOUR = "#d62728"  # red
HEADING_COLOUR = "#2ca02c"
COSTATE_COLOUR = "#ff7f0e"
OBSTACLE_COLOUR = "#8c8c8c"


# --------------------------------------------------------------- data drawn
@dataclass(frozen=True, eq=False)
class WorkspaceDrawing:
    """What :func:`draw_workspace` drew.

    ``paths[i]`` is the Line2D of robot i (scenario order); its xy data is
    ``positions[:, i]`` of ``trajectory``. ``starts`` / ``goals`` are the
    patches (or Line2D markers for point robots) of each robot.
    """

    ax: Any
    trajectory: Any
    paths: tuple
    starts: tuple
    goals: tuple
    obstacles: tuple
    walls: Any
    waypoints: tuple = ()
    legend: Any = None


@dataclass(frozen=True, eq=False)
class HullDrawing:
    """What :func:`draw_hull` drew.

    ``hull`` is the Polygon patch of conv{+-z_i} with vertices
    zeta_1..zeta_eta, -zeta_1..-zeta_eta; ``headings`` a Quiver with one
    arrow per step (unit direction U_j times T_j, from the midpoint of the
    edge it runs along); ``costates`` a Quiver with one arrow p_i at each
    hull robot's z_i (z_i / b_i under speed limits; scaled by ``costate_scale``).
    """

    ax: Any
    hull: Any
    vertices: Any
    points: Any
    headings: Any
    costates: Any
    costate_scale: float
    paths: tuple = ()
    legend: Any = None


@dataclass(frozen=True, eq=False)
class RegionDrawing:
    """One collision region as drawn in a coordination panel.

    ``shape`` is ``"ellipse"``, ``"strip"``, ``"all"`` (the slice is inside),
    ``"polygon"`` or ``"halfplane"``. ``outline`` (k, 2) is the filled polygon
    in panel coordinates (clipped to a margin around the box for unbounded
    shapes); ``boundary`` holds the exact boundary curves (each (k, 2)): for
    an elliptic region every point satisfies |c' + M' t| = r.
    """

    region: Any
    shape: str
    outline: np.ndarray
    boundary: tuple
    patch: Any
    c: np.ndarray | None = None
    M: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class CoordinationPanel:
    """A 2-D slice tau = origin + s e_j + t e_k of the coordination box.

    ``axes`` = (j, k); ``origin`` (eta,) with origin[j] = origin[k] = 0;
    ``legs`` the path legs lying in the slice, as (m, 2) corners in (s, t).
    """

    axes: tuple[int, int]
    origin: np.ndarray
    legs: np.ndarray
    kind: str  # "plane" (eta = 2) or "slice"

    def title(self) -> str:
        j, k = self.axes
        if self.kind == "plane":
            return "coordination space [0,T1] x [0,T2]"
        others = [m for m in range(len(self.origin)) if m not in self.axes]
        values = ", ".join(f"{self.origin[m]:.3g}" for m in others)
        names = ",".join(f"{m + 1}" for m in others)
        held = textwrap.fill(f"tau[{names}] = ({values})", 40)  # long for large eta: wrap
        return f"slice (tau{j + 1}, tau{k + 1}) through the path\n{held}"


@dataclass(frozen=True, eq=False)
class CoordinationDrawing:
    """What :func:`draw_coordination` drew: per panel, the box, regions and path."""

    panels: tuple
    axes: tuple
    boxes: tuple
    regions: tuple  # tuple (per panel) of tuples of RegionDrawing
    paths: tuple  # Line2D per panel
    legend: Any = None


@dataclass(frozen=True)
class MovieInfo:
    """A written animation: ``frames`` images at ``fps``, showing ``times``;
    ``positions`` (frames, n, 2) are the robot centres drawn in each frame."""

    path: Path
    frames: int
    fps: float
    times: np.ndarray
    positions: np.ndarray


# ------------------------------------------------------------ matplotlib
def _new_figure(figsize):
    """A Figure on its own Agg canvas: no pyplot, no global backend state."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _robot_colours(n: int):
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [cmap(i) for i in range(n)]
    if n <= 20:
        cmap = colormaps["tab20"]
        return [cmap(i) for i in range(n)]
    cmap = colormaps["turbo"]
    return [cmap(x) for x in np.linspace(0.05, 0.95, n)]


# --------------------------------------------------------------- outputs
def check_output(path, formats: Sequence[str] = FIGURE_FORMATS, *,
                 option: str = "path") -> tuple[Path, str]:
    """Validate an output path: its suffix picks the format, its folder must exist.

    Returns ``(path, format)``; raises :class:`InputError` naming ``option``.

    Examples
    --------
    >>> check_output("out.svg")
    (PosixPath('out.svg'), 'svg')
    >>> check_output("out.jpg", option="-o")
    Traceback (most recent call last):
    ...
    planner.errors.InputError: -o: unsupported format '.jpg' (choose .png, .svg, .pdf)
    """
    path = Path(os.fspath(path))
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in formats:
        choices = ", ".join("." + f for f in formats)
        shown = path.suffix or "no suffix"
        raise InputError(f"{option}: unsupported format '{shown}' (choose {choices})"
                         if path.suffix else f"{option}: {path.name!r} has no suffix (choose {choices})")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option}: folder {str(parent)!r} does not exist")
    if path.is_dir():
        raise InputError(f"{option}: {str(path)!r} is a directory")
    if fmt == "mp4" and not _ffmpeg_available():
        raise InputError(f"{option}: writing .mp4 needs ffmpeg, which is not installed; "
                         f"write a .gif instead")
    return path, fmt


def _ffmpeg_available() -> bool:
    return shutil.which("ffmpeg") is not None


# ---------------------------------------------------------------- helpers
def _check_plan(plan):
    from .result import Plan

    if not isinstance(plan, Plan):
        raise InputError(f"plan: expected a Plan, got {type(plan).__name__}")
    return plan


def _replay(plan, dt):
    from .control.replay import replay

    if dt is None:
        dt = plan.cost / 400.0 if plan.cost > 0 else 1.0
    return replay(plan, dt)


def _hull_robot_mask(steps) -> np.ndarray:
    mask = np.zeros(steps.n_robots, dtype=bool)
    mask[np.asarray(steps.hull_robots, dtype=int)] = True
    return mask


def _hull_polygon(steps) -> np.ndarray:
    """Vertices of conv{+-z_i}: zeta_1..zeta_eta, -zeta_1..-zeta_eta, (2 eta, 2)."""
    zeta = np.asarray(steps.zeta, dtype=float).reshape(-1, 2)
    return np.concatenate([zeta, -zeta])


# ------------------------------------------------------------------ keys
# Each view explains its own marks in a legend ("key") below it; the entries
# are proxies styled like what was drawn, and only what the view shows.
KEY_GREY = "#555555"


def _disk_handle(**style):
    """A legend proxy that the key draws as a small disk, styled like ``style``."""
    from matplotlib.patches import Circle

    return Circle((0, 0), 1.0, **style)


def _add_key(ax, entries, *, where=True, ncols: int = 2, title: str | None = None):
    """A legend of ``entries`` [(handle, label)]: below ``ax`` (``where=True``),
    or at the top of the Axes ``where``, which then holds nothing else."""
    from matplotlib.legend_handler import HandlerPatch
    from matplotlib.patches import Circle

    def disk(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
        r = 0.5 * min(width, height) + 1.0
        return Circle((0.5 * width - xdescent, 0.5 * height - ydescent), r)

    from matplotlib.transforms import ScaledTranslation

    handles, labels = zip(*entries)
    # Below the tick labels and the x label: a fixed 38 pt under the axes, whatever its size.
    below = ax.transAxes + ScaledTranslation(0, -38 / 72, ax.figure.dpi_scale_trans)
    place = dict(loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below)
    if where is not True:
        ax, place = where, dict(loc="upper center")
        ax.set_axis_off()
    legend = ax.legend(handles, labels, ncols=ncols, fontsize=7 if ncols > 1 else 8, title=title, title_fontsize=8,
                       frameon=title is not None, handler_map={Circle: HandlerPatch(patch_func=disk)}, **place)
    legend.set_gid("key")
    return legend


def workspace_key(plan) -> list:
    """(handle, label) of every kind of mark :func:`draw_workspace` draws for ``plan``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    sc = plan.scenario
    radii = np.asarray(sc.radii, dtype=float)
    on_hull = _hull_robot_mask(plan.steps)
    entries = []
    if np.any(radii > 0):
        entries += [(_disk_handle(facecolor=KEY_GREY, alpha=0.55, edgecolor=KEY_GREY), "start (filled disk)"),
                    (_disk_handle(facecolor=(0.35, 0.55, 0.95, 0.25), edgecolor=KEY_GREY, linestyle="--"),
                     "goal (dashed disk)")]
    if np.any(radii == 0):
        entries += [(Line2D([], [], marker="o", color=KEY_GREY, linestyle="none", markersize=5),
                     "start (point robot)"),
                    (Line2D([], [], marker="x", color=KEY_GREY, linestyle="none", markersize=5),
                     "goal (point robot)")]
    if np.any(on_hull):
        entries.append((Line2D([], [], color=KEY_GREY, linewidth=1.3), "path: robot on the hull (solid)"))
    if not np.all(on_hull):
        entries.append((Line2D([], [], color=KEY_GREY, linewidth=1.0, linestyle=":"),
                        "path: robot off the hull (dotted)"))
    if sc.obstacles:
        entries.append((Patch(facecolor=OBSTACLE_COLOUR, edgecolor="black", linewidth=0.6), "obstacle"))
    if sc.workspace is not None:
        entries.append((Patch(fill=False, edgecolor="black", linewidth=1.2), "workspace walls"))
    if plan.waypoints:
        entries.append((Line2D([], [], marker="D", color="black", linestyle="none", markersize=3.5),
                        "waypoint (between legs)"))
    return entries


def _scaled(steps) -> str:
    """How the hull view names its points: z_i, or z_i / b_i under speed limits."""
    return "z_i" if steps.max_speeds is None else "z_i / b_i"


def hull_key(steps, *, relative_paths: bool = False) -> list:
    """(handle, label) of every kind of mark :func:`draw_hull` draws."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    z = _scaled(steps)
    entries = [(Patch(facecolor=(0.6, 0.75, 0.95, 0.25), edgecolor="#1f4e9c"),
                f"conv{{±{z}}}, z_i = start - goal" + (", b_i = max speed" if z != "z_i" else "")),
               (Line2D([], [], marker="o", color="black", linestyle="none", markersize=3.5), z),
               (Line2D([], [], marker=".", color="black", linestyle="none", markersize=3), f"-{z}")]
    if steps.eta:
        entries += [(Line2D([], [], marker=r"$\rightarrow$", color=HEADING_COLOUR, linestyle="none",
                            markersize=11), "U_j: heading of step j, length T_j"),
                    (Line2D([], [], marker=r"$\rightarrow$", color=COSTATE_COLOUR, linestyle="none",
                            markersize=11), "p_k: costate of hull robot k")]
    if relative_paths:
        rel = "x_i(t) - goal_i" if z == "z_i" else "(x_i(t) - goal_i) / b_i"
        entries.append((Line2D([], [], color=KEY_GREY, linewidth=0.8), f"{rel} (ends at 0)"))
    return entries


def coordination_key(space) -> list:
    """(handle, label) of every kind of mark :func:`draw_coordination` draws for ``space``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    kinds = {region.kind for region in space.regions}
    entries = [(Patch(fill=False, edgecolor="black"), "box: tau_j in [0, T_j]"),
               (Line2D([], [], color=PATH_COLOUR, linewidth=2.0, marker="o", markersize=3, markevery=[0]),
                "monotone path (the schedule) from tau = 0"),
               (Patch(facecolor=ROBOT_REGION, edgecolor="black", linewidth=0.4), "robot-robot collision")]
    if kinds & {"disk", "polygon"}:
        entries.append((Patch(facecolor=OBSTACLE_REGION, edgecolor="black", linewidth=0.4),
                        "robot-obstacle collision"))
    if "wall" in kinds:
        entries.append((Patch(facecolor=WALL_REGION, edgecolor="black", linewidth=0.4), "robot-wall collision"))
    return entries


# ------------------------------------------------------------- workspace
def draw_workspace(ax, plan, *, trajectory=None, dt: float | None = None,
                   labels: bool = True, legend=True) -> WorkspaceDrawing:
    """Draw the arena, obstacles, start and goal disks and each robot's path.

    Parameters
    ----------
    ax : matplotlib Axes
    plan : Plan
    trajectory : Trajectory, optional
        A :func:`planner.control.replay.replay` of ``plan``; made with ``dt`` if absent.
    dt : float, optional
        Replay sample time; default cost / 400.
    labels : bool
        Name the robots at their starts when there are at most 12.
    legend : bool or Axes
        The key (:func:`workspace_key`): below ``ax`` (True), in the Axes
        given (which holds nothing else), or none (False).

    Returns
    -------
    WorkspaceDrawing
        ``paths[i].get_xydata()`` equals ``trajectory.positions[:, i]``;
        ``legend`` is the key (None without one).
    """
    from matplotlib.patches import Circle, Polygon, Rectangle

    plan = _check_plan(plan)
    sc = plan.scenario
    traj = _replay(plan, dt) if trajectory is None else trajectory
    pos = np.asarray(traj.positions, dtype=float)
    n = sc.n_robots
    colours = _robot_colours(n)
    on_hull = _hull_robot_mask(plan.steps)

    walls = None
    if sc.workspace is not None:
        ws = sc.workspace
        walls = Rectangle((ws.xmin, ws.ymin), ws.xmax - ws.xmin, ws.ymax - ws.ymin, fill=False,
                          edgecolor="black", linewidth=1.2, gid="workspace")
        ax.add_patch(walls)
    obstacles = []
    for o, obs in enumerate(sc.obstacles):
        if hasattr(obs, "center"):
            patch = Circle(tuple(obs.center), obs.radius, facecolor=OBSTACLE_COLOUR, edgecolor="black",
                           linewidth=0.6, gid=f"obstacle:{o}")
        else:
            patch = Polygon(np.asarray(obs.vertices), closed=True, facecolor=OBSTACLE_COLOUR,
                            edgecolor="black", linewidth=0.6, gid=f"obstacle:{o}")
        ax.add_patch(patch)
        obstacles.append(patch)

    paths, starts, goals = [], [], []
    for i, robot in enumerate(sc.robots):
        col = colours[i]
        (line,) = ax.plot(pos[:, i, 0], pos[:, i, 1], color=col, linewidth=1.3 if on_hull[i] else 1.0,
                          linestyle="-" if on_hull[i] else ":", gid=f"path:{robot.name}",
                          label=robot.name)
        paths.append(line)
        if robot.radius > 0:
            s = Circle(tuple(robot.start), robot.radius, facecolor=col, alpha=0.55, edgecolor=col,
                       gid=f"start:{robot.name}")
            g = Circle(tuple(robot.goal), robot.radius, facecolor=(0.35, 0.55, 0.95, 0.25), edgecolor=col,
                       linestyle="--", gid=f"goal:{robot.name}")
            ax.add_patch(s)
            ax.add_patch(g)
        else:
            (s,) = ax.plot(*robot.start, "o", color=col, markersize=5, gid=f"start:{robot.name}")
            (g,) = ax.plot(*robot.goal, "x", color=col, markersize=5, gid=f"goal:{robot.name}")
        starts.append(s)
        goals.append(g)
        if labels and n <= 12:
            ax.annotate(robot.name, tuple(robot.start), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    marks = []
    for k, w in enumerate(plan.waypoints):  # waypoint plans: the intermediate configurations
        w = np.asarray(w, dtype=float).reshape(-1, 2)
        (mark,) = ax.plot(w[:, 0], w[:, 1], "D", color="black", markersize=3.5, gid=f"waypoint:{k}")
        marks.append(mark)
    ax.set_aspect("equal")
    _fit_limits(ax, plan, pos)
    ax.set_title(f"workspace: {n} robots, t_f = {plan.cost:.4g} ({plan.status.value})", fontsize=9)
    key = _add_key(ax, workspace_key(plan), where=legend) if legend is not False else None
    return WorkspaceDrawing(ax, traj, tuple(paths), tuple(starts), tuple(goals), tuple(obstacles), walls,
                            tuple(marks), key)


def _fit_limits(ax, plan, pos):
    sc = plan.scenario
    pts = [pos.reshape(-1, 2)] if pos.size else []
    r = float(sc.radii.max()) if sc.n_robots else 0.0
    for obs in sc.obstacles:
        if hasattr(obs, "center"):
            pts.append(np.asarray(obs.center)[None] + obs.radius * np.array([[1, 1], [-1, -1]]))
        else:
            pts.append(np.asarray(obs.vertices))
    if sc.workspace is not None:
        ws = sc.workspace
        pts.append(np.array([[ws.xmin, ws.ymin], [ws.xmax, ws.ymax]]))
    allp = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = allp.min(axis=0) - r, allp.max(axis=0) + r
    pad = 0.04 * max(float(np.max(hi - lo)), 1e-9)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)


# ------------------------------------------------------------------- hull
def draw_hull(ax, steps, *, relative_paths=None, labels: bool = True, legend=True) -> HullDrawing:
    """Draw the hull view of the paper's Fig. 1(b), 3(b) and 4(b).

    Parameters
    ----------
    ax : matplotlib Axes
    steps : StepPlan
    relative_paths : array (k, n, 2), optional
        Positions minus goals over time (the motion translated so every goal
        is at the origin); drawn thin, one colour per robot.
    labels : bool
        Label U_j and p_k when eta <= 8.

    With per-robot speed limits b_i (``steps.max_speeds``) the hull is
    conv{+-z_i / b_i}, so the points, the relative paths and the costates'
    feet are drawn divided by b_i too, and the key and title say so.
    legend : bool or Axes
        The key (:func:`hull_key`): below ``ax`` (True), in the Axes given,
        or none (False).

    Returns
    -------
    HullDrawing
        ``hull.get_xy()[:-1]`` equals the plan's (zeta, -zeta); the heading
        quiver's ``(U, V)`` are ``T_j * directions``; the costate quiver's
        ``(U, V)`` are ``costate_scale * costates[hull_robots]``.
    """
    from matplotlib.patches import Polygon

    from .control.steps import StepPlan

    if not isinstance(steps, StepPlan):
        raise InputError(f"steps: expected a StepPlan, got {type(steps).__name__}")
    z = np.asarray(steps.displacements, dtype=float).reshape(-1, 2)
    n, eta = steps.n_robots, steps.eta
    b = np.ones(n) if steps.max_speeds is None else np.asarray(steps.max_speeds, dtype=float)
    z = z / b[:, None]  # with speed limits the hull is conv{+-z_i / b_i}: points, paths, costates too
    colours = _robot_colours(n)
    poly = _hull_polygon(steps)
    size = float(np.max(np.hypot(*poly.T))) if len(poly) else 1.0
    size = size if size > 0 else 1.0

    hull = Polygon(poly if len(poly) else np.zeros((1, 2)), closed=True, facecolor=(0.6, 0.75, 0.95, 0.25),
                   edgecolor="#1f4e9c", linewidth=1.2, gid="hull")
    ax.add_patch(hull)
    (vertices,) = ax.plot(poly[:, 0], poly[:, 1], "o", color="#1f4e9c", markersize=4, gid="hull-vertices")
    paths = []
    if relative_paths is not None:
        rel = np.asarray(relative_paths, dtype=float) / b[None, :, None]
        for i in range(n):
            (line,) = ax.plot(rel[:, i, 0], rel[:, i, 1], color=colours[i], linewidth=0.8, alpha=0.8,
                              gid=f"relative-path:{i}")
            paths.append(line)
    (points,) = ax.plot(np.concatenate([z[:, 0], -z[:, 0]]), np.concatenate([z[:, 1], -z[:, 1]]),
                        ".", color="black", markersize=3, gid="points")
    ax.plot(z[:, 0], z[:, 1], "o", markersize=3.5, color="black", gid="z")

    # Headings: along the edge zeta_j -> zeta_{j+1} (-zeta_1 after zeta_eta), length T_j.
    zeta = np.asarray(steps.zeta, dtype=float).reshape(-1, 2)
    nxt = np.concatenate([zeta[1:], -zeta[:1]]) if eta else zeta
    mid = 0.5 * (zeta + nxt)
    d = np.asarray(steps.directions, dtype=float).reshape(-1, 2) * np.asarray(steps.durations)[:, None]
    tail = mid - 0.5 * d
    headings = ax.quiver(tail[:, 0], tail[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy", scale=1,
                         color=HEADING_COLOUR, width=0.006, zorder=4, gid="headings")
    # Costates at the hull robots' z_i, scaled to be visible.
    hr = np.asarray(steps.hull_robots, dtype=int)
    p = np.asarray(steps.costates, dtype=float)[hr].reshape(-1, 2)
    scale = 0.35 * size
    at = z[hr].reshape(-1, 2)
    costates = ax.quiver(at[:, 0], at[:, 1], scale * p[:, 0], scale * p[:, 1], angles="xy", scale_units="xy",
                         scale=1, color=COSTATE_COLOUR, width=0.006, zorder=5, gid="costates")
    if labels and 0 < eta <= 8:
        for j in range(eta):
            ax.annotate(f"U{j + 1}", tuple(mid[j] + 0.5 * d[j]), fontsize=7, color=HEADING_COLOUR)
            ax.annotate(f"p{j + 1}", tuple(at[j] + scale * p[j]), fontsize=7, color=COSTATE_COLOUR)
    ax.set_aspect("equal")
    tips = np.concatenate([poly, z, at + scale * p]) if n else np.zeros((1, 2))
    lim = 1.1 * max(float(np.abs(tips).max()), 1e-9)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.axhline(0, color="0.8", linewidth=0.5, zorder=0)
    ax.axvline(0, color="0.8", linewidth=0.5, zorder=0)
    ax.set_title(f"hull conv{{±{_scaled(steps)}}}: {2 * eta} vertices, eta = {eta}\n"
                 f"perimeter / 4 = {steps.cost:.4g}",
                 fontsize=9)
    key = _add_key(ax, hull_key(steps, relative_paths=bool(paths)), where=legend) if legend is not False else None
    return HullDrawing(ax, hull, vertices, points, headings, costates, scale, tuple(paths), key)


# ---------------------------------------------------- coordination space
def schedule_corners(schedule, eta: int) -> np.ndarray:
    """Corners of the monotone staircase of ``schedule``: (m + 1, eta), from 0 to T.

    Examples
    --------
    >>> from planner.control.plan import Piece
    >>> schedule_corners([Piece(0, 1.0), Piece(1, 2.0), Piece(0, 0.5)], 2).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [1.5, 2.0]]
    """
    tau = np.zeros(eta)
    out = [tau.copy()]
    for piece in schedule:
        tau[int(piece.step)] += float(piece.duration)
        out.append(tau.copy())
    return np.array(out).reshape(-1, eta)


def _legs(corners: np.ndarray):
    """(axis, start, end) of every leg of positive length, same-axis runs merged."""
    legs = []
    for a, b in zip(corners[:-1], corners[1:]):
        moved = np.flatnonzero(b != a)
        if not len(moved):
            continue
        axis = int(moved[0])
        if legs and legs[-1][0] == axis:
            legs[-1] = (axis, legs[-1][1], b)
        else:
            legs.append((axis, a, b))
    return legs


def coordination_panels(eta: int, schedule, *, max_slices: int = MAX_SLICES) -> tuple[CoordinationPanel, ...]:
    """The 2-D panels to draw for a step plan with ``eta`` steps.

    eta = 2: the whole box. eta > 2: for each turn of the path from axis j
    to axis k, the slice through the turning corner spanned by e_j and e_k
    (other coordinates fixed there), with the run of legs that lies in it;
    duplicates merged, at most ``max_slices`` (spread along the path).
    eta < 2: none.
    """
    if eta < 2:
        return ()
    corners = schedule_corners(schedule, eta)
    if eta == 2:
        return (CoordinationPanel((0, 1), np.zeros(2), corners[:, :2].copy(), "plane"),)
    legs = _legs(corners)
    panels, seen = [], set()
    for m in range(len(legs) - 1):
        j, k = legs[m][0], legs[m + 1][0]
        pair = (min(j, k), max(j, k))
        corner = legs[m][2]
        origin = corner.copy()
        origin[list(pair)] = 0.0
        key = (pair, tuple(np.round(origin, 12)))
        if key in seen:
            continue
        seen.add(key)
        lo, hi = m, m + 1
        while lo > 0 and legs[lo - 1][0] in pair:
            lo -= 1
        while hi + 1 < len(legs) and legs[hi + 1][0] in pair:
            hi += 1
        pts = [legs[lo][1]] + [legs[q][2] for q in range(lo, hi + 1)]
        panels.append(CoordinationPanel(pair, origin, np.array(pts)[:, list(pair)], "slice"))
    if len(panels) > max_slices:
        pick = np.unique(np.linspace(0, len(panels) - 1, max_slices).round().astype(int))
        panels = [panels[q] for q in pick]
    return tuple(panels)


def region_boundary(c, M, r, *, points: int = BOUNDARY_POINTS, extent=None):
    """The region {t in R^2 : |c + M t| < r} for a 2x2 ``M``, exactly.

    Returns ``(shape, outline, boundary)``: ``shape`` is ``"ellipse"``
    (M invertible; the outline is the boundary, closed), ``"strip"`` (rank 1:
    between two parallel lines), ``"all"`` or ``"empty"`` (M = 0). Every point
    of each ``boundary`` curve satisfies |c + M t| = r up to rounding.
    Unbounded outlines are clipped to ``extent`` = (xmin, ymin, xmax, ymax).

    Examples
    --------
    >>> shape, outline, (curve,) = region_boundary([0.0, 0.0], [[2.0, 0.0], [0.0, 1.0]], 1.0)
    >>> shape, bool(abs(abs(curve @ [[2.0, 0.0], [0.0, 1.0]]).max(axis=0) - 1).max() < 1e-12)
    ('ellipse', True)
    """
    c = np.asarray(c, dtype=float).reshape(2)
    M = np.asarray(M, dtype=float).reshape(2, 2)
    r = float(r)
    U, S, Vt = np.linalg.svd(M)
    big = float(S[0])
    if big > 0 and S[1] > RANK_TOL * big:
        th = np.linspace(0.0, 2.0 * np.pi, points)
        circle = r * np.stack([np.cos(th), np.sin(th)], axis=1)
        t = np.linalg.solve(M, (circle - c).T).T
        t[-1] = t[0]
        return "ellipse", t, (t,)
    box = _extent_polygon(extent)
    if big == 0.0:
        if c @ c < r * r:
            return "all", box, ()
        return "empty", np.zeros((0, 2)), ()
    u, v = U[:, 0], Vt[0]
    a, b = float(c @ u), float(c @ U[:, 1])
    if abs(b) >= r:
        return "empty", np.zeros((0, 2)), ()
    h = np.sqrt(r * r - b * b)
    with np.errstate(over="ignore"):  # a nearly zero map: the strip spans the box (inf)
        s_lo, s_hi = (-a - h) / big, (-a + h) / big  # strip s_lo < v . t < s_hi
    outline = _clip_halfplane(box, v, s_lo, lower=True)
    outline = _clip_halfplane(outline, v, s_hi, lower=False)
    lines = tuple(line for line in (_line_in(box, v, s_lo), _line_in(box, v, s_hi)) if len(line))
    return "strip", outline, lines


def _extent_polygon(extent) -> np.ndarray:
    if extent is None:
        extent = (-1e3, -1e3, 1e3, 1e3)
    x0, y0, x1, y1 = map(float, extent)
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _clip_halfplane(poly: np.ndarray, v, s, *, lower: bool) -> np.ndarray:
    """Sutherland-Hodgman: keep v.t >= s (lower) or v.t <= s of a convex polygon."""
    if not len(poly):
        return poly
    f = poly @ v - s
    if not lower:
        f = -f
    out = []
    for q in range(len(poly)):
        p0, p1, f0, f1 = poly[q], poly[(q + 1) % len(poly)], f[q], f[(q + 1) % len(poly)]
        if f0 >= 0:
            out.append(p0)
        if (f0 >= 0) != (f1 >= 0):
            out.append(p0 + (p1 - p0) * (f0 / (f0 - f1)))
    return np.array(out).reshape(-1, 2)


def _line_in(box: np.ndarray, v, s) -> np.ndarray:
    """The segment of the line v.t = s inside the convex polygon ``box``."""
    f = box @ v - s
    pts = []
    for q in range(len(box)):
        p0, p1, f0, f1 = box[q], box[(q + 1) % len(box)], f[q], f[(q + 1) % len(box)]
        if f0 == 0:
            pts.append(p0)
        elif (f0 < 0 < f1) or (f1 < 0 < f0):
            pts.append(p0 + (p1 - p0) * (f0 / (f0 - f1)))
    if len(pts) < 2:
        return np.zeros((0, 2))
    pts = np.array(pts)
    d = np.array([-v[1], v[0]])
    proj = pts @ d
    return pts[[int(np.argmin(proj)), int(np.argmax(proj))]]


def _polygon_region_outline(region, origin, axes, extent):
    """(shape, outlines, boundary) in the slice of robot ``region.i`` meeting a
    polygon: the preimage of the polygon grown by the robot radius under
    t -> x. With a full-rank map the outline is that preimage and its points
    are exact boundary points; otherwise the region is a union of strips (or
    all / nothing) and no exact boundary is reported."""
    import shapely
    from shapely.geometry import Polygon as SPolygon, box as sbox

    b = region.b + region.A @ origin
    A = region.A[:, list(axes)]
    grown = SPolygon(region.vertices)
    if region.r > 0:
        grown = grown.buffer(region.r, quad_segs=32)
    U, S, Vt = np.linalg.svd(A)
    if S[0] > 0 and S[1] > RANK_TOL * S[0]:
        ring = np.asarray(grown.exterior.coords)
        t = np.linalg.solve(A, (ring - b).T).T
        return "polygon", [t], (t,)
    ext = sbox(*extent)
    if S[0] == 0:
        inside = grown.covers(shapely.Point(b))
        return ("all", [np.asarray(ext.exterior.coords)[:-1]], ()) if inside else ("empty", [], ())
    # Rank 1: x moves on a line as v.t varies; each piece of that line inside
    # the grown polygon is a strip of the slice.
    u, v = U[:, 0], Vt[0]
    corners = np.asarray(ext.exterior.coords)
    s_all = corners @ v
    line = shapely.LineString([b + S[0] * s_all.min() * u, b + S[0] * s_all.max() * u])
    hit = line.intersection(grown)
    outs = []
    for piece in getattr(hit, "geoms", [hit]):
        coords = np.asarray(shapely.get_coordinates(piece))
        if len(coords) < 2:
            continue
        s = (coords - b) @ u / S[0]
        out = _clip_halfplane(_extent_polygon(extent), v, float(s.min()), lower=True)
        outs.append(_clip_halfplane(out, v, float(s.max()), lower=False))
    return "strip", outs, ()


def _wall_region_outline(region, origin, axes, extent):
    g = float(region.g + region.a @ origin)
    a = np.asarray(region.a, dtype=float)[list(axes)]
    box = _extent_polygon(extent)
    if not np.any(a):
        return ("all", box) if g > 0 else ("empty", np.zeros((0, 2)))
    return "halfplane", _clip_halfplane(box, -a, g, lower=False)  # g + a.t > 0  <=>  -a.t < g


def _panel_regions(ax, space, panel: CoordinationPanel, box_patch):
    """Draw every region's slice in ``panel``; return the RegionDrawings."""
    from matplotlib.patches import Polygon

    j, k = panel.axes
    T = np.asarray(space.bounds, dtype=float)
    W, H = T[j], T[k]
    pad = 0.05 * max(W, H, 1e-12)
    extent = (-pad, -pad, W + pad, H + pad)
    out = []
    for region in space.regions:
        kind = region.kind
        if kind in ("robot", "disk"):
            c = np.asarray(region.c) + np.asarray(region.M) @ panel.origin
            M = np.asarray(region.M)[:, [j, k]]
            shape, outline, boundary = region_boundary(c, M, region.r, extent=extent)
            colour = ROBOT_REGION if kind == "robot" else OBSTACLE_REGION
            gid = f"region:{kind}:{region.i}:{region.k}"
            outlines = [outline]
        elif kind == "polygon":
            shape, outlines, boundary = _polygon_region_outline(region, panel.origin, (j, k), extent)
            c = M = None
            colour, gid = OBSTACLE_REGION, f"region:polygon:{region.i}:{region.k}"
        else:
            shape, outline = _wall_region_outline(region, panel.origin, (j, k), extent)
            c = M = None
            outlines, boundary = [outline], ()
            colour, gid = WALL_REGION, f"region:wall:{region.i}:{region.wall}"
        for outline in outlines:
            if shape == "empty" or len(outline) < 3:
                continue
            lo, hi = outline.min(axis=0), outline.max(axis=0)
            if hi[0] <= extent[0] or hi[1] <= extent[1] or lo[0] >= extent[2] or lo[1] >= extent[3]:
                continue  # wholly outside the box
            patch = Polygon(outline, closed=True, facecolor=colour, edgecolor="black", linewidth=0.4,
                            alpha=0.85, gid=gid, zorder=2)
            ax.add_patch(patch)
            patch.set_clip_path(box_patch)
            out.append(RegionDrawing(region, shape, outline, boundary, patch, c, M))
    return tuple(out)


def draw_coordination(ax_or_axes, space, schedule, *, panels=None, legend=True) -> CoordinationDrawing:
    """Draw the coordination space with its collision regions and the path.

    Parameters
    ----------
    ax_or_axes : Axes or sequence of Axes
        One per panel (see :func:`coordination_panels`); a single Axes
        draws the first panel only.
    space : CoordinationSpace
        From :meth:`planner.coordination.space.CoordinationSpace.from_plan`.
    schedule : sequence of Piece
        The path: pieces of the steps applied in order.
    panels : sequence of CoordinationPanel, optional
        Default ``coordination_panels(space.eta, schedule)``.
    legend : bool or Axes
        The key (:func:`coordination_key`): below the first panel (True), in
        the Axes given, or none (False).

    Returns
    -------
    CoordinationDrawing
        ``paths[q].get_xydata()`` equals ``panels[q].legs``; each elliptic
        region's ``boundary`` satisfies |c + M tau| = r in the slice.
    """
    from matplotlib.patches import Rectangle

    eta = int(space.eta)
    if panels is None:
        panels = coordination_panels(eta, schedule)
    if hasattr(ax_or_axes, "plot"):
        axes = [ax_or_axes]
    else:
        axes = list(np.ravel(ax_or_axes))
    if len(axes) < min(len(panels), 1) or (len(axes) < len(panels) and len(axes) != 1):
        raise InputError(f"ax_or_axes: {len(panels)} panels need as many Axes, got {len(axes)}")
    panels = tuple(panels)[: len(axes)]
    T = np.asarray(space.bounds, dtype=float)
    boxes, regions, paths = [], [], []
    for ax, panel in zip(axes, panels):
        j, k = panel.axes
        box = Rectangle((0, 0), T[j], T[k], fill=False, edgecolor="black", linewidth=1.0, gid="box",
                        zorder=3)
        ax.add_patch(box)
        regions.append(_panel_regions(ax, space, panel, box))
        (line,) = ax.plot(panel.legs[:, 0], panel.legs[:, 1], color=PATH_COLOUR, linewidth=2.0,
                          gid="path", zorder=4)
        ax.plot(*panel.legs[0], "o", color=PATH_COLOUR, markersize=3, zorder=4)
        paths.append(line)
        boxes.append(box)
        # Equal scales as in Fig. 6(b), unless the box is so thin it would vanish.
        equal = max(T[j], T[k]) <= 3 * min(T[j], T[k])
        pad_x = 0.03 * (max(T[j], T[k]) if equal else T[j]) or 1e-12
        pad_y = 0.03 * (max(T[j], T[k]) if equal else T[k]) or 1e-12
        ax.set_xlim(-pad_x, T[j] + pad_x)
        ax.set_ylim(-pad_y, T[k] + pad_y)
        ax.set_aspect("equal" if equal else "auto")
        ax.set_xlabel(f"tau{j + 1}  (T{j + 1} = {T[j]:.3g})", fontsize=8)
        ax.set_ylabel(f"tau{k + 1}  (T{k + 1} = {T[k]:.3g})", fontsize=8)
        ax.set_title(panel.title(), fontsize=9)
    key = None
    if legend is not False and panels:
        key = _add_key(axes[0], coordination_key(space), where=legend)
    return CoordinationDrawing(panels, tuple(axes[: len(panels)]), tuple(boxes), tuple(regions), tuple(paths),
                               key)


def coordination_view(plan, leg: int | None = None):
    """(space, schedule, label) of the coordination view of ``plan``.

    An optimal or not-found plan: the box of ``plan.steps`` and the plan's
    schedule (for not-found plans the in-order schedule, which collides). A
    waypoint plan (``plan.legs``): the box of leg ``leg`` (default 0), from
    its own start and goal configuration, with that leg's schedule.
    """

    from .coordination.space import CoordinationSpace

    plan = _check_plan(plan)
    if not plan.legs:
        if leg not in (None, 0):
            raise InputError(f"leg: the plan has no legs (got {_plain(leg)!r})")
        schedule = plan.schedule or in_order_schedule(plan.steps)
        return CoordinationSpace.from_plan(plan.scenario, plan.steps), tuple(schedule), ""
    leg = 0 if leg is None else leg
    if isinstance(leg, bool) or not isinstance(leg, (int, np.integer)) or not 0 <= leg < len(plan.legs):
        raise InputError(f"leg: expected an integer in [0, {len(plan.legs)}), got {_plain(leg)!r}")
    part = plan.legs[leg]
    sc = plan.scenario
    robots = tuple(replace(r, start=a, goal=b) for r, a, b in zip(sc.robots, part.start, part.goal))
    space = CoordinationSpace.from_plan(replace(sc, robots=robots), part.steps)
    return space, tuple(part.schedule), f"leg {leg + 1}/{len(plan.legs)}: "


# ----------------------------------------------------------- the figure
def figure(plan, *, dt: float | None = None, coordination: bool = True, max_slices: int = MAX_SLICES,
           leg: int | None = None):
    """The whole picture of a plan: workspace, hull and coordination space.

    Parameters
    ----------
    plan : Plan
    dt : float, optional
        Replay sample time for the paths; default cost / 400.
    coordination : bool
        Add the coordination view (eta >= 2).
    max_slices : int
        At most this many slices for eta > 2.
    leg : int, optional
        Waypoint plans: whose coordination space to show (default the first).

    Returns
    -------
    matplotlib.figure.Figure
        With attribute ``drawn``: a dict with keys ``"workspace"``,
        ``"hull"`` and (when drawn) ``"coordination"``.
    """
    plan = _check_plan(plan)
    steps = plan.steps
    traj = _replay(plan, dt)
    panels = ()
    if coordination:
        space, schedule, label = coordination_view(plan, leg)
        panels = coordination_panels(space.eta, schedule, max_slices=max_slices)
    p = len(panels)
    if p <= 1:  # one row of views, each with its key below
        fig = _new_figure((5.0 * (2 + p), 6.0))
        grid = fig.add_gridspec(2, 2 + p, height_ratios=(1.0, 0.2))
        views = [fig.add_subplot(grid[0, q]) for q in range(2 + p)]
        keys = [fig.add_subplot(grid[1, q]) for q in range(2 + p)]
        ws_ax, hull_ax, c_axes, c_key = views[0], views[1], views[2:], keys[2:] or [False]
    else:  # the workspace, the hull and the slices' key panel on top; the slices below
        fig = _new_figure((max(3.6 * p, 15.0), 10.5))
        outer = fig.add_gridspec(2, 1, height_ratios=(1.6, 1.0))
        top = outer[0].subgridspec(2, 3, height_ratios=(1.0, 0.2), width_ratios=(1.0, 1.0, 0.72))
        bottom = outer[1].subgridspec(1, p)
        ws_ax, hull_ax = fig.add_subplot(top[0, 0]), fig.add_subplot(top[0, 1])
        keys = [fig.add_subplot(top[1, 0]), fig.add_subplot(top[1, 1])]
        c_key = [fig.add_subplot(top[:, 2])]
        c_axes = [fig.add_subplot(bottom[q]) for q in range(p)]
    drawn = {"workspace": draw_workspace(ws_ax, plan, trajectory=traj, legend=keys[0])}
    rel = np.asarray(traj.positions, dtype=float) - np.asarray(plan.scenario.goals)[None]
    drawn["hull"] = draw_hull(hull_ax, steps, relative_paths=rel, legend=keys[1])
    if p:
        drawing = draw_coordination(c_axes, space, schedule, panels=panels, legend=c_key[0] if p == 1 else False)
        if p > 1:
            drawing = replace(drawing, legend=_slices_key(c_key[0], space, drawing))
        drawn["coordination"] = drawing
        if label:
            for ax in c_axes:
                ax.set_title(label + ax.get_title(), fontsize=9)
    elif len(keys) > 2:
        keys[2].set_axis_off()
    name = plan.scenario.name
    fig.suptitle(f"{name}: {plan.status.value}, cost {plan.cost:.4g}, lower bound {plan.lower_bound:.4g}",
                 fontsize=10)
    fig.drawn = drawn
    return fig


def _slices_key(ax, space, drawing: CoordinationDrawing):
    """Fill ``ax`` with the key of the slices below it and what a slice is (and
    say so when no slice shows a region); returns the legend."""
    eta, slices = int(space.eta), len(drawing.panels)
    legend = _add_key(ax, coordination_key(space), where=ax, ncols=1, title=f"coordination space, eta = {eta}")
    ax.set_gid("key-panel")
    empty = not any(drawing.regions)
    ax.text(0.5, 0.62, f"The box [0,T1] x ... x [0,T{eta}] has {eta} dimensions.\n"
                      f"Each of the {slices} panels below is the exact\n"
                      "2-D slice through a corner where the path\n"
                      "turns, spanned by the two axes it turns\n"
                      "between; the other tau_j stay at the corner.\n"
                      "A monotone path that avoids every region\n"
                      "is a minimum-time, collision-free schedule."
                      + ("\n\nNo collision region meets these slices." if empty else ""),
            transform=ax.transAxes, ha="center", va="top", fontsize=8, linespacing=1.4, gid="key-text")
    return legend


def save_figure(plan, path, *, dt: float | None = None, dpi: int = 120, coordination: bool = True,
                leg: int | None = None) -> Path:
    """Render ``plan`` with :func:`figure` and write it atomically to ``path``.

    The suffix picks the format (.png, .svg, .pdf). Nothing is written when
    the input is bad (:class:`InputError` naming ``path``).
    """
    path, fmt = check_output(path, FIGURE_FORMATS)
    fig = figure(plan, dt=dt, coordination=coordination, leg=leg)
    write_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi), keep_suffix=True)
    return path


# -------------------------------------------------------------- animation
def movie_times(cost: float, frames: int) -> np.ndarray:
    """The ``frames`` times a movie of a plan of duration ``cost`` shows: evenly
    spaced from 0 to ``cost`` (all 0 for a plan with nothing to do).

    Examples
    --------
    >>> movie_times(2.0, 5).tolist()
    [0.0, 0.5, 1.0, 1.5, 2.0]
    """
    return np.linspace(0.0, float(cost), int(frames))


def _positions_at(traj, times: np.ndarray) -> np.ndarray:
    """Positions (k, n, 2) at ``times``, interpolated between the samples of
    ``traj``: exact, since every robot moves on a straight line between the
    control-row boundaries, which the replay always samples."""
    t = np.asarray(traj.times, dtype=float)
    pos = np.asarray(traj.positions, dtype=float)
    if len(t) == 1:
        return np.repeat(pos[:1], len(times), axis=0)
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    w = ((times - t[k]) / (t[k + 1] - t[k]))[:, None, None]
    return pos[k] + w * (pos[k + 1] - pos[k])


@dataclass(frozen=True, eq=False)
class _MovieScene:
    """One figure of a movie: the static workspace, and the artists a frame moves."""

    fig: Any
    bodies: Any  # one EllipseCollection: a disk per robot, drawn in one call
    arrow: Any  # the current heading
    text: Any  # time, heading, control row and frame number
    times: np.ndarray
    positions: np.ndarray  # (frames, n, 2), where the bodies go
    headings: np.ndarray  # (frames,) current heading (nan with no controls)
    rows: np.ndarray  # (frames,) current control row

    @property
    def moving(self) -> tuple:
        return (self.bodies, self.arrow, self.text)

    def centres(self) -> np.ndarray:
        """(n, 2): where the robot artists are now."""
        return np.array(self.bodies.get_offsets(), dtype=float).reshape(-1, 2)

    def update(self, f: int) -> tuple:
        """Move the artists to frame ``f``; returns them."""
        self.bodies.set_offsets(self.positions[f])
        head = f"frame {f + 1}/{len(self.times)}   t = {self.times[f]:.4g}"
        if np.isfinite(self.headings[f]):
            h, span = float(self.headings[f]), _span(self.arrow.axes)
            self.arrow.set_UVC([0.08 * span * np.cos(h)], [0.08 * span * np.sin(h)])
            head += f"\nheading U = {np.degrees(h):.1f} deg, control row {self.rows[f] + 1}"
        self.text.set_text(head)
        return self.moving


def _movie_scene(plan, frames: int, dpi: int) -> _MovieScene:
    """Build the one figure every frame of a movie of ``plan`` reuses."""
    from matplotlib.collections import EllipseCollection
    from matplotlib.lines import Line2D

    traj = _replay(plan, None)
    times = movie_times(plan.cost, frames)
    pos = _positions_at(traj, times)
    sc, ctl = plan.scenario, plan.controls
    fig = _new_figure((5.5, 6.2))
    fig.set_dpi(dpi)
    view, key = fig.subplots(2, 1, height_ratios=(1.0, 0.13))
    draw_workspace(view, plan, trajectory=traj, labels=False, legend=False)
    for line in view.get_lines():
        if (line.get_gid() or "").startswith("path:"):
            line.set_alpha(0.35)
    colours = _robot_colours(sc.n_robots)
    span = _span(view)
    r_vis = np.where(sc.radii > 0, sc.radii, 0.012 * span)
    bodies = EllipseCollection(2 * r_vis, 2 * r_vis, np.zeros(sc.n_robots), units="xy", offsets=pos[0],
                               offset_transform=view.transData, facecolors=colours, edgecolors="black",
                               linewidths=0.5, zorder=6, gid="robots")
    view.add_collection(bodies, autolim=False)
    x0, x1 = view.get_xlim()
    y0, y1 = view.get_ylim()
    arrow = view.quiver([x1 - 0.1 * span], [y1 - 0.1 * span], [0.0], [0.0], angles="xy", scale_units="xy",
                        scale=1, color=HEADING_COLOUR, width=0.012, zorder=7, gid="heading")
    text = view.text(x0 + 0.02 * span, y1 - 0.02 * span, "", fontsize=8, zorder=7, va="top", gid="clock")
    _add_key(key, [(_disk_handle(facecolor=KEY_GREY, edgecolor="black", linewidth=0.5), "robot, now"),
                   (Line2D([], [], color=KEY_GREY, alpha=0.6), "its path (dotted: off the hull)"),
                   (Line2D([], [], marker=r"$\rightarrow$", color=HEADING_COLOUR, linestyle="none",
                           markersize=11), "current heading U (top right)")], where=key, ncols=3)
    if len(ctl):
        starts = np.asarray(ctl.start_times, dtype=float)
        rows = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(ctl) - 1)
        headings = np.asarray(ctl.headings, dtype=float)[rows]
    else:
        rows, headings = np.zeros(len(times), dtype=int), np.full(len(times), np.nan)
    return _MovieScene(fig, bodies, arrow, text, times, pos, headings, rows)


def _gif_frames(scene: _MovieScene):
    """Every frame as a palette image, and the robot centres drawn in each: the
    static part is drawn once and restored for each frame, and only the moving
    artists are drawn again."""
    from PIL import Image

    canvas = scene.fig.canvas
    for artist in scene.moving:
        artist.set_animated(True)  # left out of the full draw: the background
    canvas.draw()
    background = canvas.copy_from_bbox(scene.fig.bbox)
    size = canvas.get_width_height()
    frames, palette, drawn = [], None, np.zeros_like(scene.positions)
    for f in range(len(scene.times)):
        canvas.restore_region(background)
        for artist in scene.update(f):
            scene.fig.draw_artist(artist)
        drawn[f] = scene.centres()
        rgb = Image.frombuffer("RGBA", size, canvas.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")
        if palette is None:  # one palette, from the first frame, which shows every colour
            palette = rgb.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    for artist in scene.moving:
        artist.set_animated(False)
    return frames, drawn


def _save_gif(frames: list, path, fps: float) -> None:
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                   duration=max(int(round(1000.0 / fps)), 1), loop=0)


def animate(plan, path, *, fps: float = 20.0, frames: int = 80, dpi: int = 90) -> MovieInfo:
    """Write a movie of the robots moving, with the current heading shown.

    The figure is drawn once; each frame moves only the robots, the heading
    arrow and the clock (blitting), so a GIF costs milliseconds a frame.

    Parameters
    ----------
    plan : Plan
    path : str or os.PathLike
        ``.gif`` (Pillow, always available) or ``.mp4`` (needs ffmpeg; its
        writer redraws every frame).
    fps : float
        Frames per second of the movie (> 0).
    frames : int
        Number of frames (>= 2), at the times :func:`movie_times` (evenly
        spaced from 0 to the plan's cost).
    dpi : int

    Returns
    -------
    MovieInfo
        ``frames`` images (exactly the number asked for, also for a plan
        of zero duration), at ``times``; ``positions[f]`` (n, 2) are the
        robot centres drawn in frame f, read back from the artists.
    """
    plan = _check_plan(plan)
    path, fmt = check_output(path, MOVIE_FORMATS)
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not np.isfinite(fps) or fps <= 0:
        raise InputError(f"fps: must be a number > 0, got {_plain(fps)!r}")
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise InputError(f"frames: must be an integer >= 2, got {_plain(frames)!r}")
    scene = _movie_scene(plan, int(frames), dpi)
    if fmt == "gif":
        images, drawn = _gif_frames(scene)
        write_atomically(path, lambda tmp: _save_gif(images, tmp, fps), keep_suffix=True)
    else:
        drawn = _write_redrawing(scene, path, _ffmpeg_writer(fps), dpi)
    return MovieInfo(path, len(scene.times), float(fps), _ro(scene.times), _ro(drawn))


def _ffmpeg_writer(fps: float):
    from matplotlib.animation import FFMpegWriter

    return FFMpegWriter(fps=fps)


def _write_redrawing(scene: _MovieScene, path, writer, dpi: int) -> np.ndarray:
    """Write the movie through matplotlib's ``writer``, which redraws the whole
    figure for every frame (what MP4 needs; GIFs are blitted instead).
    Returns the robot centres drawn in each frame."""
    from matplotlib.animation import FuncAnimation

    drawn = np.zeros_like(scene.positions)

    def frame(f):
        moved = scene.update(f)
        drawn[f] = scene.centres()
        return moved

    anim = FuncAnimation(scene.fig, frame, frames=len(scene.times), blit=False, repeat=False)
    write_atomically(path, lambda tmp: anim.save(tmp, writer=writer, dpi=dpi), keep_suffix=True)
    return drawn


def _span(ax) -> float:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    return float(max(x1 - x0, y1 - y0))
