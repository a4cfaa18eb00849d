"""What every view draws with: an Agg canvas of its own, the colours, the key
(legend) below a view, and the plan's replay that the views share.

matplotlib is imported inside the functions, so importing this is light.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..control.replay import replay
from ..result import Plan

ROBOT_REGION = "#7fc97f"  # green, as in Fig. 6(b)
OBSTACLE_REGION = "#f5d742"  # yellow
WALL_REGION = "#bbbbbb"
PATH_COLOUR = "#d62728"  # red
HEADING_COLOUR = "#2ca02c"
COSTATE_COLOUR = "#ff7f0e"
OBSTACLE_COLOUR = "#8c8c8c"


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


def _check_plan(plan):
    if not isinstance(plan, Plan):
        raise InputError(f"plan: expected a Plan, got {type(plan).__name__}")
    return plan


def _replay(plan, dt):
    if dt is None:
        dt = plan.cost / 400.0 if plan.cost > 0 else 1.0
    return replay(plan, dt)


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
