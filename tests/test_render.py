"""Figures check what is drawn against the data, never pixels: the drawn paths
are the replay, the drawn hull is the plan's, the arrows are the headings and
costates, every region boundary satisfies |c + M tau| = r, files are written
atomically and the GIF has the frames it says."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import DiskObstacle, InputError, PolygonObstacle, Scenario, optimal_steps
from planner.cli import main
from planner.coordination.space import CoordinationSpace
from planner.control.plan import Piece
from planner.control.replay import replay
from planner.problem.scenario import load_scenario
from planner.control.plan import in_order_schedule
from planner import solve
from planner import render

from conftest import SCENARIOS_DIR, SHIPPED, work_limits

#: Three disk robots, eta = 2, whose coordination box holds a robot-robot
#: ellipse and a strip (two robots with equal speeds on one step).
CROSSING = Scenario.from_arrays([[-0.5, 1.0], [-1.9, -0.2], [-0.5, -0.1]],
                                [[-1.5, -1.1], [0.2, -0.4], [1.2, 0.4]], radii=0.3)


def _axes():
    return render.canvas._new_figure((4, 4)).subplots()


@pytest.fixture(scope="module")
def fig6_plan():
    return solve(load_scenario(SCENARIOS_DIR / "fig6.yaml"))


@pytest.fixture(scope="module")
def fig4_plan():
    return solve(load_scenario(SCENARIOS_DIR / "fig4.yaml"))


# ----------------------------------------------------------------- workspace
@pytest.mark.slow
def test_drawn_paths_are_the_replay(fig6_plan):
    fig = render.figure(fig6_plan, dt=0.05)
    drawn = fig.drawn["workspace"]
    traj = replay(fig6_plan, 0.05)
    assert len(drawn.paths) == fig6_plan.scenario.n_robots
    by_gid = {a.get_gid(): a for a in drawn.ax.get_lines()}
    for i, robot in enumerate(fig6_plan.scenario.robots):
        xy = by_gid[f"path:{robot.name}"].get_xydata()
        np.testing.assert_array_equal(xy, traj.positions[:, i])
        np.testing.assert_allclose(xy[0], robot.start, atol=1e-12)
        np.testing.assert_allclose(xy[-1], robot.goal, atol=1e-9)
    # Disks at start and goal, one obstacle, robot colours distinct.
    assert [tuple(s.center) for s in drawn.starts] == [tuple(r.start) for r in fig6_plan.scenario.robots]
    assert [s.radius for s in drawn.goals] == [r.radius for r in fig6_plan.scenario.robots]
    assert len(drawn.obstacles) == 1 and tuple(drawn.obstacles[0].center) == (1.625, -0.125)
    assert len({line.get_color() for line in drawn.paths}) == len(drawn.paths)


def test_hull_robots_solid_others_dotted(fig6_plan):
    drawn = render.draw_workspace(_axes(), fig6_plan)
    on_hull = set(fig6_plan.steps.hull_robots.tolist())
    for i, line in enumerate(drawn.paths):
        assert line.get_linestyle() == ("-" if i in on_hull else ":")


def test_point_robots_polygons_and_walls_are_drawn():
    sc = load_scenario(SCENARIOS_DIR / "polygons.yaml")
    plan = solve(sc)
    drawn = render.draw_workspace(_axes(), plan)
    polys = [o for o, obs in zip(drawn.obstacles, sc.obstacles) if isinstance(obs, PolygonObstacle)]
    for patch, obs in zip(polys, sc.polygon_obstacles):
        np.testing.assert_array_equal(patch.get_xy()[: len(obs.vertices)], obs.vertices)
    walled = solve(load_scenario(SCENARIOS_DIR / "walled.yaml"))
    ws = walled.scenario.workspace
    box = render.draw_workspace(_axes(), walled).walls
    assert (box.get_x(), box.get_y(), box.get_width(), box.get_height()) == \
        (ws.xmin, ws.ymin, ws.xmax - ws.xmin, ws.ymax - ws.ymin)


# ---------------------------------------------------------------------- hull
def _check_hull_drawing(steps, drawn):
    poly = np.concatenate([steps.zeta, -steps.zeta])
    np.testing.assert_array_equal(drawn.hull.get_xy()[: len(poly)], poly)
    np.testing.assert_array_equal(drawn.vertices.get_xydata(), poly)
    q = drawn.headings
    vec = np.stack([q.U, q.V], axis=1)
    np.testing.assert_allclose(np.hypot(*vec.T), steps.durations, rtol=1e-12)
    np.testing.assert_allclose(vec / steps.durations[:, None], steps.directions, atol=1e-12)
    # Each heading arrow lies on the hull edge it runs along (zeta_j -> zeta_{j+1}).
    nxt = np.concatenate([steps.zeta[1:], -steps.zeta[:1]])
    tail = q.X, q.Y
    tails = np.stack(tail, axis=1)
    for a, b, t, v in zip(steps.zeta, nxt, tails, vec):
        e = b - a
        for pt in (t, t + v):
            cross = e[0] * (pt - a)[1] - e[1] * (pt - a)[0]
            assert abs(cross) <= 1e-9 * max(1.0, float(e @ e))
    c = drawn.costates
    b = np.ones(steps.n_robots) if steps.max_speeds is None else steps.max_speeds
    scaled = steps.displacements / b[:, None]  # the hull is conv{+-z_i / b_i}
    np.testing.assert_array_equal(np.stack([c.X, c.Y], axis=1), scaled[steps.hull_robots])
    np.testing.assert_array_equal(drawn.points.get_xydata(), np.concatenate([scaled, -scaled]))
    # every hull vertex is the drawn point of its hull robot
    np.testing.assert_allclose(steps.zeta, steps.hull_signs[:, None] * scaled[steps.hull_robots],
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.stack([c.U, c.V], axis=1) / drawn.costate_scale,
                               steps.costates[steps.hull_robots], atol=1e-12)


def test_drawn_hull_is_the_plans(fig4_plan):
    fig = render.figure(fig4_plan)
    steps = fig4_plan.steps
    assert steps.eta == 6  # the paper's Fig. 4: 12 hull vertices
    drawn = fig.drawn["hull"]
    _check_hull_drawing(steps, drawn)
    assert drawn.hull.get_gid() == "hull" and drawn.headings.get_gid() == "headings"
    # The translated motion starts at z_i and ends at the origin, inside the hull.
    for i, line in enumerate(drawn.paths):
        xy = line.get_xydata()
        np.testing.assert_allclose(xy[0], steps.displacements[i], atol=1e-12)
        np.testing.assert_allclose(xy[-1], 0.0, atol=1e-9)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-10, 10, allow_subnormal=False)] * 2), min_size=1, max_size=30))
def test_drawn_hull_matches_any_plan(points):
    steps = optimal_steps(points)
    if steps.eta == 0:
        return
    _check_hull_drawing(steps, render.draw_hull(_axes(), steps))


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10, allow_subnormal=False), st.floats(-10, 10, allow_subnormal=False),
                          st.floats(0.1, 3.0)), min_size=1, max_size=20))
def test_drawn_hull_with_speed_limits_is_the_scaled_hull(rows):
    rows = np.array(rows)
    steps = optimal_steps(rows[:, :2], max_speeds=rows[:, 2])
    if steps.eta == 0 or steps.max_speeds is None:
        return
    _check_hull_drawing(steps, render.draw_hull(_axes(), steps))


def test_hardware_hull_view_says_it_is_scaled():
    plan = solve(load_scenario(SCENARIOS_DIR / "hardware.yaml"), optimal_only=True, time_limit=2)
    fig = render.figure(plan)
    drawn = fig.drawn["hull"]
    _check_hull_drawing(plan.steps, drawn)
    labels = [t.get_text() for t in drawn.legend.get_texts()]
    assert "z_i / b_i" in labels and "-z_i / b_i" in labels and "z_i" not in labels
    assert any(s.startswith("conv{±z_i / b_i}") for s in labels)
    assert "conv{±z_i / b_i}" in drawn.ax.get_title()
    # the relative paths start at z_i / b_i and end at the origin
    z = plan.steps.displacements / plan.steps.max_speeds[:, None]
    for i, line in enumerate(drawn.paths):
        np.testing.assert_allclose(line.get_xydata()[0], z[i], atol=1e-12)
        np.testing.assert_allclose(line.get_xydata()[-1], 0.0, atol=1e-9)


def test_draw_hull_rejects_non_steps():
    with pytest.raises(InputError, match="steps"):
        render.draw_hull(_axes(), [[1.0, 0.0]])


# ------------------------------------------------------ coordination space
def _lift(panel, t):
    """Points t (k, 2) of a panel as full tau (k, eta)."""
    tau = np.repeat(panel.origin[None], len(t), axis=0)
    tau[:, list(panel.axes)] = t
    return tau


def _check_regions(space, drawing):
    count = 0
    for panel, regions in zip(drawing.panels, drawing.regions):
        for rd in regions:
            reg = rd.region
            if reg.kind in ("robot", "disk"):
                for curve in rd.boundary:
                    d = reg.c + _lift(panel, curve) @ reg.M.T
                    np.testing.assert_allclose(np.hypot(*d.T), reg.r, rtol=1e-9, atol=1e-9)
                    count += len(curve)
                colour = render.ROBOT_REGION if reg.kind == "robot" else render.OBSTACLE_REGION
                assert rd.patch.get_gid() == f"region:{reg.kind}:{reg.i}:{reg.k}"
                from matplotlib.colors import to_rgb
                assert to_rgb(rd.patch.get_facecolor()) == to_rgb(colour)
    return count


def test_coordination_eta2_draws_exact_regions_and_path():
    steps = optimal_steps(CROSSING.displacements)
    schedule = (Piece(1, 0.5), Piece(0, steps.durations[0]), Piece(1, steps.durations[1] - 0.5))
    space = CoordinationSpace.from_plan(CROSSING, steps)
    drawing = render.draw_coordination(_axes(), space, schedule)
    (panel,) = drawing.panels
    assert panel.kind == "plane" and panel.axes == (0, 1)
    shapes = {rd.shape for rd in drawing.regions[0]}
    assert {"ellipse", "strip"} <= shapes
    assert _check_regions(space, drawing) > 0
    corners = render.schedule_corners(schedule, 2)
    assert corners.shape == (4, 2)
    np.testing.assert_array_equal(drawing.paths[0].get_xydata(), corners)
    box = drawing.boxes[0]
    assert (box.get_width(), box.get_height()) == tuple(space.bounds)


def test_fig6_obstacle_regions_are_yellow_ellipses(fig6_plan):
    fig = render.figure(fig6_plan)
    drawing = fig.drawn["coordination"]
    space = CoordinationSpace.from_plan(fig6_plan.scenario, fig6_plan.steps)
    kinds = {rd.region.kind for rd in drawing.regions[0]}
    assert "disk" in kinds
    _check_regions(space, drawing)
    np.testing.assert_array_equal(drawing.paths[0].get_xydata(),
                                  render.schedule_corners(fig6_plan.schedule, 2))


def test_slices_for_eta_above_2_pass_through_the_path():
    sc = Scenario.from_arrays([[0, 0], [3, 0], [1.5, -1.5]], [[3, 1], [0, 1], [1.5, 2.0]], radii=0.3,
                              obstacles=[DiskObstacle([1.5, 0.5], 0.3)])
    steps = optimal_steps(sc.displacements)
    assert steps.eta == 3
    schedule = (Piece(0, 1.0), Piece(2, 0.5), Piece(1, 1.0), Piece(0, steps.durations[0] - 1.0),
                Piece(2, steps.durations[2] - 0.5))
    space = CoordinationSpace.from_plan(sc, steps)
    panels = render.coordination_panels(3, schedule)
    assert len(panels) >= 2 and all(p.kind == "slice" for p in panels)
    fig = render.canvas._new_figure((12, 4))
    drawing = render.draw_coordination(fig.subplots(1, len(panels)), space, schedule)
    corners = render.schedule_corners(schedule, 3)
    for panel, line in zip(drawing.panels, drawing.paths):
        assert "slice" in line.axes.get_title()
        lifted = _lift(panel, line.get_xydata())
        # Every drawn point of the path is a corner of the staircase.
        assert all(np.any(np.all(np.isclose(p, corners, atol=1e-12), axis=1)) for p in lifted)
    assert _check_regions(space, drawing) > 0


def test_coordination_panels_eta_below_2_is_empty():
    assert render.coordination_panels(1, [Piece(0, 1.0)]) == ()
    fig = render.figure(solve(Scenario.from_arrays([[0, 0], [1, 0]], [[2, 0], [2.5, 0]], radii=0.2)))
    assert "coordination" not in fig.drawn


@settings(max_examples=60, deadline=None)
@given(c=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
       m=st.tuples(*[st.floats(-3, 3)] * 4), r=st.floats(0.05, 2),
       rank1=st.booleans())
def test_region_boundary_is_exact(c, m, r, rank1):
    M = np.array(m).reshape(2, 2)
    if rank1:
        M[1] = 0.5 * M[0]
    shape, outline, boundary = render.region_boundary(c, M, r, extent=(-5, -5, 5, 5))
    for curve in boundary:
        d = np.asarray(c) + curve @ M.T
        np.testing.assert_allclose(np.hypot(*d.T), r, rtol=1e-7, atol=1e-7)
    if shape == "ellipse":
        # Points just inside the outline are in the region, just outside are not.
        centre = np.linalg.solve(M, -np.asarray(c))
        for p in outline[::10]:
            inner, outer = centre + 0.99 * (p - centre), centre + 1.01 * (p - centre)
            assert np.hypot(*(c + M @ inner)) < r < np.hypot(*(c + M @ outer))


def test_region_boundary_degenerate_maps():
    assert render.region_boundary([0, 0], np.zeros((2, 2)), 1.0)[0] == "all"
    assert render.region_boundary([2, 0], np.zeros((2, 2)), 1.0)[0] == "empty"
    assert render.region_boundary([0, 5], [[1, 0], [0, 0]], 1.0)[0] == "empty"
    shape, outline, lines = render.region_boundary([0, 0], [[1, 0], [0, 0]], 1.0, extent=(-3, -3, 3, 3))
    assert shape == "strip" and len(lines) == 2
    assert np.allclose(sorted(line[0, 0] for line in lines), [-1, 1])
    assert outline[:, 0].min() == pytest.approx(-1) and outline[:, 0].max() == pytest.approx(1)


def test_polygon_regions_are_the_grown_polygon():
    import shapely
    from shapely.geometry import Polygon

    sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 2], [3.5, 2.5]], radii=0.25,
                              obstacles=[PolygonObstacle([[0.8, 0.6], [1.6, 0.6], [1.2, 1.3]])])
    steps = optimal_steps(sc.displacements)
    space = CoordinationSpace.from_plan(sc, steps)
    drawing = render.draw_coordination(_axes(), space, in_order_schedule(steps))
    polys = [rd for rd in drawing.regions[0] if rd.region.kind == "polygon"]
    assert polys
    tri = Polygon(sc.obstacles[0].vertices)
    for rd in polys:
        for curve in rd.boundary:
            x = rd.region.b + _lift(drawing.panels[0], curve) @ rd.region.A.T
            dist = shapely.distance(tri, shapely.points(x))
            np.testing.assert_allclose(dist, rd.region.r, atol=1e-9)


# ----------------------------------------------------------------- outputs
@pytest.mark.slow
@pytest.mark.parametrize("suffix, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_save_figure_writes_each_format(tmp_path, fig6_plan, suffix, magic):
    out = render.save_figure(fig6_plan, tmp_path / f"fig.{suffix}")
    data = out.read_bytes()
    assert data.startswith(magic) and len(data) > 1000
    assert [p.name for p in tmp_path.iterdir()] == [f"fig.{suffix}"]  # no temp file left


@pytest.mark.parametrize("name, match", [("fig.jpg", "unsupported format '.jpg'"),
                                         ("fig", "no suffix"), ("nodir/fig.png", "does not exist")])
def test_save_figure_bad_path_writes_nothing(tmp_path, fig6_plan, name, match):
    with pytest.raises(InputError, match=match):
        render.save_figure(fig6_plan, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_figure_rejects_non_plan():
    with pytest.raises(InputError, match="plan: expected a Plan"):
        render.figure({"steps": []})


@pytest.mark.slow
def test_gif_has_exactly_the_frames_asked_for(tmp_path, fig6_plan):
    from PIL import Image

    info = render.animate(fig6_plan, tmp_path / "m.gif", fps=10, frames=6, dpi=40)
    expected = np.linspace(0.0, fig6_plan.cost, 6)  # evenly spaced, row boundaries or not
    np.testing.assert_array_equal(info.times, expected)
    with Image.open(info.path) as im:
        assert im.n_frames == info.frames == len(expected) == 6
    assert [p.name for p in tmp_path.iterdir()] == ["m.gif"]


def test_mp4_without_ffmpeg_names_the_option(tmp_path, fig6_plan, monkeypatch):
    monkeypatch.setattr(render.output, "_ffmpeg_available", lambda: False)
    with pytest.raises(InputError, match="mp4 needs ffmpeg"):
        render.animate(fig6_plan, tmp_path / "m.mp4")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kw, match", [({"fps": 0}, "fps"), ({"frames": 1}, "frames")])
def test_animate_bad_settings(tmp_path, fig6_plan, kw, match):
    with pytest.raises(InputError, match=match):
        render.animate(fig6_plan, tmp_path / "m.gif", **kw)
    assert list(tmp_path.iterdir()) == []


def test_import_planner_does_not_import_matplotlib():
    code = "import sys, planner, planner.render; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_plan_plot_render_animate(tmp_path, capsys):
    plan_file, fig = tmp_path / "p.json", tmp_path / "p.png"
    rc = main(["plan", str(SCENARIOS_DIR / "fig3.yaml"), "-o", str(plan_file), "--plot", str(fig)])
    assert rc == 0 and fig.stat().st_size > 1000
    assert main(["render", str(plan_file), "-o", str(tmp_path / "r.svg")]) == 0
    assert (tmp_path / "r.svg").stat().st_size > 1000
    assert main(["animate", str(plan_file), "-o", str(tmp_path / "m.gif"), "--frames", "3"]) == 0
    assert "3 frames" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["render", "{plan}", "-o", "{tmp}/x.bmp"], "-o: unsupported format"),
    (["render", "{tmp}/missing.json", "-o", "{tmp}/x.png"], "missing.json"),
    (["animate", "{plan}", "-o", "{tmp}/x.png"], "-o: unsupported format '.png' (choose .gif, .mp4)"),
    (["plan", "{scenario}", "-o", "{tmp}/q.json", "--plot", "{tmp}/no/q.png"], "--plot: folder"),
    (["render", "{plan}", "-o", "{tmp}/x.png", "--leg", "2"], "--leg: the plan has no legs"),
    (["animate", "{plan}", "-o", "{tmp}/x.gif", "--fps", "0"], "--fps"),
])
def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, match):
    plan_file = tmp_path / "in" / "p.json"
    plan_file.parent.mkdir()
    assert main(["plan", str(SCENARIOS_DIR / "fig3.yaml"), "-o", str(plan_file)]) == 0
    capsys.readouterr()
    fill = {"plan": str(plan_file), "tmp": str(tmp_path), "scenario": str(SCENARIOS_DIR / "fig3.yaml")}
    try:
        rc = main([a.format(**fill) for a in argv])
    except SystemExit as exc:  # argparse rejects bad option values itself, also with exit 2
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_waypoint_plan_shows_each_legs_box():
    from planner.control.plan import Controls, Leg
    from planner.result import Plan, Status

    sc = Scenario.from_arrays([[0, 0], [3, 0]], [[3, 2], [0, 2]], radii=0.3)
    mid = np.array([[0.5, 1.5], [2.5, 0.5]])
    legs = []
    for k, (a, b) in enumerate(((sc.starts, mid), (mid, sc.goals))):
        st_k = optimal_steps(a - b)
        legs.append(Leg(a, b, st_k, tuple(Piece(j, float(t), k) for j, t in enumerate(st_k.durations))))
    controls = Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule) for leg in legs)
    plan = Plan(Status.FEASIBLE, "two legs", sc, optimal_steps(sc.displacements),
                tuple(p for leg in legs for p in leg.schedule), controls, legs=tuple(legs),
                waypoints=(mid,))
    for k, leg in enumerate(legs):
        space, schedule, label = render.coordination_view(plan, k)
        np.testing.assert_array_equal(space.offsets, leg.start)
        np.testing.assert_array_equal(space.bounds, leg.steps.durations)
        assert schedule == leg.schedule and label.startswith(f"leg {k + 1}/2")
    fig = render.figure(plan, leg=1)
    if "coordination" in fig.drawn:
        line = fig.drawn["coordination"].paths[0]
        np.testing.assert_array_equal(line.get_xydata()[-1], legs[1].steps.durations[:2])
    # The workspace still shows the whole replayed motion, through the waypoint.
    xy = fig.drawn["workspace"].paths[0].get_xydata()
    assert np.min(np.hypot(*(xy - mid[0]).T)) < 1e-12
    with pytest.raises(InputError, match="leg"):
        render.coordination_view(plan, 2)


def test_waypoints_of_a_feasible_plan_are_marked():
    plan = solve(load_scenario(SCENARIOS_DIR / "blocked.yaml"), **work_limits())
    if not plan.waypoints:
        pytest.skip(f"blocked.yaml planned without waypoints ({plan.status.value})")
    drawn = render.draw_workspace(_axes(), plan)
    assert len(drawn.waypoints) == len(plan.waypoints)
    for mark, w in zip(drawn.waypoints, plan.waypoints):
        np.testing.assert_array_equal(mark.get_xydata(), np.asarray(w).reshape(-1, 2))


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scenario_draws_its_own_data(path):
    plan = solve(load_scenario(path), **work_limits())
    fig = render.figure(plan, dt=plan.cost / 50 if plan.cost else 1.0)
    traj = replay(plan, plan.cost / 50 if plan.cost else 1.0)
    for i, line in enumerate(fig.drawn["workspace"].paths):
        np.testing.assert_array_equal(line.get_xydata(), traj.positions[:, i])
    if plan.steps.eta:
        _check_hull_drawing(plan.steps, fig.drawn["hull"])
    if "coordination" in fig.drawn:
        space, schedule, _ = render.coordination_view(plan)
        _check_regions(space, fig.drawn["coordination"])


def test_polygon_region_under_a_rank_one_map_is_strips():
    from types import SimpleNamespace

    # x = (t0, 0.5): only tau_0 moves the robot, across an L-shaped obstacle's two arms.
    ell = np.array([[1, 0], [2, 0], [2, 1], [5, 1], [5, 2], [1, 2]], dtype=float)
    region = SimpleNamespace(b=np.array([0.0, 0.5]), A=np.array([[1.0, 0.0], [0.0, 0.0]]),
                             vertices=ell, r=0.0)
    shape, outlines, boundary = render.outlines._polygon_region_outline(region, np.zeros(2), (0, 1), (0, 0, 6, 6))
    assert shape == "strip" and boundary == ()
    (strip,) = outlines  # y = 0.5 crosses only the lower arm, x in [1, 2]
    assert strip[:, 0].min() == pytest.approx(1.0) and strip[:, 0].max() == pytest.approx(2.0)
    region.b = np.array([0.0, 1.5])  # y = 1.5 crosses the whole upper arm, x in [1, 5]
    _, (strip,), _ = render.outlines._polygon_region_outline(region, np.zeros(2), (0, 1), (0, 0, 6, 6))
    assert strip[:, 0].min() == pytest.approx(1.0) and strip[:, 0].max() == pytest.approx(5.0)
    u_shape = np.array([[1, 0], [5, 0], [5, 2], [4, 2], [4, 1], [2, 1], [2, 2], [1, 2]], dtype=float)
    region.vertices = u_shape  # y = 1.5 crosses both prongs of a U: two strips
    _, outlines, _ = render.outlines._polygon_region_outline(region, np.zeros(2), (0, 1), (0, 0, 6, 6))
    spans = sorted((o[:, 0].min(), o[:, 0].max()) for o in outlines)
    np.testing.assert_allclose(spans, [(1, 2), (4, 5)])


@pytest.mark.slow
def test_a_plan_with_nothing_to_do_still_draws(tmp_path):
    plan = solve(Scenario.from_arrays([[0, 0], [2, 0]], [[0, 0], [2, 0]], radii=0.3))
    assert plan.steps.eta == 0 and plan.cost == 0
    fig = render.figure(plan)
    assert "coordination" not in fig.drawn and len(fig.drawn["hull"].headings.U) == 0
    assert render.save_figure(plan, tmp_path / "still.png").stat().st_size > 0
    assert render.animate(plan, tmp_path / "still.gif", frames=3).frames == 3
