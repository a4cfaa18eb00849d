"""The workspace view (the paper's Fig. 1(a), 6(a)): the arena, obstacles,
each robot's start and goal disks and its replayed path."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .canvas import KEY_GREY, OBSTACLE_COLOUR, _add_key, _check_plan, _disk_handle, _replay, _robot_colours

__all__ = ["WorkspaceDrawing", "workspace_key", "draw_workspace"]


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


def _hull_robot_mask(steps) -> np.ndarray:
    mask = np.zeros(steps.n_robots, dtype=bool)
    mask[np.asarray(steps.hull_robots, dtype=int)] = True
    return mask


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
        patch: Any  # a Circle or a Polygon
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
