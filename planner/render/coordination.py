"""The coordination-space view (the paper's Fig. 6(b)): the box
[0, T_1] x [0, T_2], the exact collision regions in it and the monotone
path; for eta > 2 exact 2-D slices through the corners where the path turns."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._arrays import plain as _plain
from ..control.plan import in_order_schedule
from ..coordination.space import CoordinationSpace
from ..errors import InputError
from .canvas import OBSTACLE_REGION, PATH_COLOUR, ROBOT_REGION, WALL_REGION, _add_key, _check_plan
from .outlines import _polygon_region_outline, _wall_region_outline, region_boundary

__all__ = ["RegionDrawing", "CoordinationPanel", "CoordinationDrawing", "MAX_SLICES", "coordination_key",
           "schedule_corners", "coordination_panels", "draw_coordination", "coordination_view"]

#: At most this many slices are drawn for eta > 2.
MAX_SLICES = 6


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
    legs: list[tuple[int, np.ndarray, np.ndarray]] = []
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
