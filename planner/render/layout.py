"""The whole picture of a plan: the workspace, hull and coordination views laid
out on one figure, with their keys, and written to a file."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import write_atomically
from .canvas import _add_key, _check_plan, _new_figure, _replay
from .coordination import (MAX_SLICES, CoordinationDrawing, CoordinationPanel, coordination_key,
                           coordination_panels, coordination_view, draw_coordination)
from .hull import draw_hull
from .output import FIGURE_FORMATS, check_output
from .workspace import draw_workspace

__all__ = ["figure", "save_figure"]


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
    panels: tuple[CoordinationPanel, ...] = ()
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
    drawn: dict[str, Any] = {"workspace": draw_workspace(ws_ax, plan, trajectory=traj, legend=keys[0])}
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
