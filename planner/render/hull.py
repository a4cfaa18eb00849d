"""The hull view (the paper's Fig. 1(b), 3(b), 4(b)): conv{+-z_i} with its
vertices, the headings U_j on its edges and the hull robots' costates p_i."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.steps import StepPlan
from ..errors import InputError
from .canvas import COSTATE_COLOUR, HEADING_COLOUR, KEY_GREY, _add_key, _robot_colours

__all__ = ["HullDrawing", "hull_key", "draw_hull"]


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


def _hull_polygon(steps) -> np.ndarray:
    """Vertices of conv{+-z_i}: zeta_1..zeta_eta, -zeta_1..-zeta_eta, (2 eta, 2)."""
    zeta = np.asarray(steps.zeta, dtype=float).reshape(-1, 2)
    return np.concatenate([zeta, -zeta])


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
