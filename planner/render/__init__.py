"""Figures and animations of plans: the workspace, the hull, the coordination space.

This package is the only part of the planner that imports matplotlib, and
it does so inside the functions, on an Agg canvas of its own (no pyplot, no
global backend), so ``import planner`` stays light and figures can be made
in any process.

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

The modules, in the order a figure is made: :mod:`.output` (formats, the
output path checked first), :mod:`.canvas` (the Agg canvas, colours, keys),
the views :mod:`.workspace`, :mod:`.hull` and :mod:`.coordination` (with
:mod:`.outlines`, the exact region outlines in a slice), :mod:`.layout` (the
whole figure, written to a file) and :mod:`.movie` (animations). The names
below are the public API; import them from ``planner.render``.
"""

from __future__ import annotations

from .canvas import COSTATE_COLOUR as COSTATE_COLOUR
from .canvas import HEADING_COLOUR as HEADING_COLOUR
from .canvas import KEY_GREY as KEY_GREY
from .canvas import OBSTACLE_COLOUR as OBSTACLE_COLOUR
from .canvas import OBSTACLE_REGION as OBSTACLE_REGION
from .canvas import PATH_COLOUR as PATH_COLOUR
from .canvas import ROBOT_REGION as ROBOT_REGION
from .canvas import WALL_REGION as WALL_REGION
from .coordination import MAX_SLICES as MAX_SLICES
from .coordination import (CoordinationDrawing, CoordinationPanel, RegionDrawing, coordination_panels,
                           coordination_view, draw_coordination, schedule_corners)
from .coordination import coordination_key as coordination_key
from .hull import HullDrawing, draw_hull
from .hull import hull_key as hull_key
from .layout import figure, save_figure
from .movie import MovieInfo, animate
from .movie import movie_times as movie_times
from .outlines import BOUNDARY_POINTS as BOUNDARY_POINTS
from .outlines import RANK_TOL as RANK_TOL
from .outlines import region_boundary
from .output import FIGURE_FORMATS, MOVIE_FORMATS, check_output
from .workspace import WorkspaceDrawing, draw_workspace
from .workspace import workspace_key as workspace_key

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
