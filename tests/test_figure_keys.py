"""Every figure explains its marks: each view has a key whose entries are
exactly the kinds of marks it drew, styled like them, and the layout puts
the views, their keys and (eta > 2) the slices' key panel where they belong.
Data, not pixels."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from planner import render
from planner.coordination.space import CoordinationSpace
from planner.problem.scenario import load_scenario
from planner import solve

from conftest import SCENARIOS_DIR, work_limits

pytestmark = pytest.mark.xdist_group("figure-keys")  # one worker solves and draws the plans once


@pytest.fixture(scope="module")
def plans():
    return {name: solve(load_scenario(SCENARIOS_DIR / f"{name}.yaml"), **work_limits())
            for name in ("fig6", "fig4", "walled", "polygons")}


@pytest.fixture(scope="module")
def figures(plans):
    """``render.figure`` of each plan, drawn on first use and read by every
    test that asks for it (0.1-0.4 s a figure)."""
    drawn: dict = {}

    def figure(name):
        if name not in drawn:
            drawn[name] = render.figure(plans[name])
        return drawn[name]

    return figure


def _labels(legend) -> list[str]:
    return [t.get_text() for t in legend.get_texts()]


def _handles(entries, legend) -> dict:
    """label -> proxy handle of a key, checking the legend shows exactly ``entries``."""
    assert _labels(legend) == [label for _, label in entries]
    return {label: handle for handle, label in entries}


@pytest.mark.parametrize("name", ["fig6", "fig4", "walled", "polygons"])
def test_workspace_key_lists_what_was_drawn(plans, figures, name):
    plan = plans[name]
    fig = figures(name)
    ws = fig.drawn["workspace"]
    labels = _labels(ws.legend)
    assert ws.legend.get_gid() == "key" and labels == [label for _, label in render.workspace_key(plan)]
    dotted = [line for line in ws.paths if line.get_linestyle() == ":"]
    solid = [line for line in ws.paths if line.get_linestyle() == "-"]
    assert ("path: robot off the hull (dotted)" in labels) == bool(dotted)
    assert ("path: robot on the hull (solid)" in labels) == bool(solid)
    radii = plan.scenario.radii
    assert ("start (filled disk)" in labels) == bool(np.any(radii > 0))
    assert ("goal (dashed disk)" in labels) == bool(np.any(radii > 0))
    assert ("start (point robot)" in labels) == bool(np.any(radii == 0))
    assert ("obstacle" in labels) == bool(plan.scenario.obstacles)
    assert ("workspace walls" in labels) == (plan.scenario.workspace is not None)
    # The proxies look like the marks: dotted is dotted, the goal disk dashed.
    handles = _handles(render.workspace_key(plan), ws.legend)
    if dotted:
        assert handles["path: robot off the hull (dotted)"].get_linestyle() == ":"
    if "goal (dashed disk)" in handles:
        goal = next(g for g, r in zip(ws.goals, plan.scenario.robots) if r.radius > 0)
        assert handles["goal (dashed disk)"].get_linestyle() == goal.get_linestyle() == "--"
    if "obstacle" in handles:
        assert to_rgb(handles["obstacle"].get_facecolor()) == to_rgb(ws.obstacles[0].get_facecolor())


def test_hull_key_names_headings_costates_and_paths(plans, figures):
    fig = figures("fig6")
    hull = fig.drawn["hull"]
    labels = _labels(hull.legend)
    assert labels[0].startswith("conv{±z_i}") and "z_i" in labels and "-z_i" in labels
    assert "U_j: heading of step j, length T_j" in labels
    assert "p_k: costate of hull robot k" in labels
    assert "x_i(t) - goal_i (ends at 0)" in labels
    handles = _handles(render.hull_key(plans["fig6"].steps, relative_paths=True), hull.legend)
    assert to_rgb(handles["U_j: heading of step j, length T_j"].get_color()) == to_rgb(hull.headings.get_facecolor()[0])
    assert to_rgb(handles["p_k: costate of hull robot k"].get_color()) == to_rgb(hull.costates.get_facecolor()[0])


@pytest.mark.parametrize("name", ["fig6", "walled", "polygons"])
def test_coordination_key_colours_are_the_regions(plans, figures, name):
    plan = plans[name]
    fig = figures(name)
    drawing = fig.drawn["coordination"]
    space, _, _ = render.coordination_view(plan)
    kinds = {region.kind for region in space.regions}
    handles = _handles(render.coordination_key(space), drawing.legend)
    assert "monotone path (the schedule) from tau = 0" in handles
    assert to_rgb(handles["monotone path (the schedule) from tau = 0"].get_color()) == \
        to_rgb(drawing.paths[0].get_color())
    assert to_rgb(handles["robot-robot collision"].get_facecolor()) == to_rgb(render.ROBOT_REGION)
    assert ("robot-obstacle collision" in handles) == bool(kinds & {"disk", "polygon"})
    assert ("robot-wall collision" in handles) == ("wall" in kinds)
    # Each drawn region's colour is the one its key entry shows.
    colour_of = {"robot": "robot-robot collision", "disk": "robot-obstacle collision",
                 "polygon": "robot-obstacle collision", "wall": "robot-wall collision"}
    for regions in drawing.regions:
        for rd in regions:
            assert to_rgb(rd.patch.get_facecolor()) == to_rgb(handles[colour_of[rd.region.kind]].get_facecolor())


def test_eta_2_is_one_row_of_views_over_their_keys(figures):
    fig = figures("fig6")
    drawn = fig.drawn
    views = [drawn["workspace"].ax, drawn["hull"].ax, drawn["coordination"].axes[0]]
    keys = [d.legend.axes for d in (drawn["workspace"], drawn["hull"], drawn["coordination"])]
    assert len(fig.axes) == 6 and set(views + keys) == set(fig.axes)
    fig.canvas.draw()
    for view, key in zip(views, keys):
        v, k = view.get_position(), key.get_position()
        assert not key.axison and k.y1 <= v.y0 + 1e-9  # the key sits below its view
        assert k.x0 < 0.5 * (v.x0 + v.x1) < k.x1
    xs = [v.get_position().x0 for v in views]
    assert xs == sorted(xs)  # workspace, hull, coordination from left to right


@pytest.mark.slow
def test_eta_above_2_fills_the_top_row_with_the_slices_key(plans, figures):
    plan = plans["fig4"]
    assert plan.steps.eta == 6
    fig = figures("fig4")
    drawn = fig.drawn
    coord = drawn["coordination"]
    p = len(coord.panels)
    assert p >= 2
    panel = coord.legend.axes
    assert panel.get_gid() == "key-panel" and not panel.axison
    assert len(fig.axes) == 2 + 2 + 1 + p  # workspace, hull, their keys, the key panel, the slices
    assert _labels(coord.legend) == [label for _, label in render.coordination_key(
        CoordinationSpace.from_plan(plan.scenario, plan.steps))]
    text = [t.get_text() for t in panel.texts if t.get_gid() == "key-text"]
    assert len(text) == 1 and f"{p} panels below" in text[0] and "2-D slice" in text[0]
    # fig4's robots are points: no slice shows a region, and the panel says so.
    assert not any(coord.regions) and "No collision region meets these slices" in text[0]
    fig.canvas.draw()
    ws, hull, key = (a.get_position() for a in (drawn["workspace"].ax, drawn["hull"].ax, panel))
    slices = [a.get_position() for a in coord.axes]
    assert ws.x1 <= hull.x0 and hull.x1 <= key.x0  # one top row: workspace, hull, key panel
    assert key.y1 > hull.y0 and key.y0 < hull.y1
    assert all(s.y1 < min(ws.y0, hull.y0) for s in slices)  # the slices below, in one row
    assert max(s.y0 for s in slices) < min(s.y1 for s in slices)  # one row: a common height
    assert all(a.x1 <= b.x0 for a, b in zip(slices, slices[1:]))
    # No slice has a key of its own; the views above each have theirs.
    assert all(a.get_legend() is None for a in coord.axes)
    assert drawn["workspace"].legend is not None and drawn["hull"].legend is not None


def test_draw_functions_key_below_or_none(plans):
    plan = plans["fig6"]
    ax = render.canvas._new_figure((4, 4)).subplots()
    assert render.draw_workspace(ax, plan, legend=False).legend is None and ax.get_legend() is None
    ax = render.canvas._new_figure((4, 4)).subplots()
    drawn = render.draw_hull(ax, plan.steps)
    assert ax.get_legend() is drawn.legend and drawn.legend is not None
    space, schedule, _ = render.coordination_view(plan)
    fig = render.canvas._new_figure((8, 4))
    axes = fig.subplots(1, 2)
    drawing = render.draw_coordination(axes[0], space, schedule)
    assert axes[0].get_legend() is drawing.legend
    assert "robot-obstacle collision" in _labels(drawing.legend)
