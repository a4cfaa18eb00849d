"""Movies: ``--frames N`` gives exactly N frames, at evenly spaced times, and
each frame shows every robot where the control table puts it at that time
(read back from the drawn artists, checked against an independent
integration of the controls). The figure is drawn once and reused."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from planner import render
from planner.cli import main
from planner.problem.scenario import load_scenario
from planner import solve

from conftest import SCENARIOS_DIR


def _integrate(plan, t: float) -> np.ndarray:
    """Positions at time t: the starts plus every row's motion up to t."""
    x = np.array(plan.scenario.starts, dtype=float)
    t0 = 0.0
    ctl = plan.controls
    for h, d, v in zip(ctl.headings, ctl.durations, ctl.speeds):
        run = min(max(t - t0, 0.0), d)
        x += np.asarray(v)[:, None] * run * np.array([np.cos(h), np.sin(h)])
        t0 += d
    return x


@pytest.fixture(scope="module")
def fig6_plan():
    return solve(load_scenario(SCENARIOS_DIR / "fig6.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("frames", [2, 7, 31])
def test_frames_show_the_robots_where_the_controls_put_them(tmp_path, fig6_plan, frames):
    info = render.animate(fig6_plan, tmp_path / "m.gif", frames=frames, fps=12, dpi=30)
    assert info.frames == frames and info.positions.shape == (frames, fig6_plan.scenario.n_robots, 2)
    np.testing.assert_allclose(info.times, np.linspace(0.0, fig6_plan.cost, frames), atol=1e-15)
    for t, drawn in zip(info.times, info.positions):
        np.testing.assert_allclose(drawn, _integrate(fig6_plan, t), atol=1e-9 * fig6_plan.scenario.scale)
    np.testing.assert_allclose(info.positions[0], fig6_plan.scenario.starts, atol=1e-12)
    np.testing.assert_allclose(info.positions[-1], fig6_plan.scenario.goals, atol=1e-9)
    with Image.open(info.path) as im:
        assert im.n_frames == frames
        assert abs(im.info["duration"] - 1000 / 12) <= 10  # GIF stores centiseconds


@pytest.mark.slow
def test_each_frame_draws_its_own_picture(tmp_path, fig6_plan):
    """Consecutive frames differ (pixels only to see that the blitted frames
    are not one picture repeated; the clock alone changes in every frame)."""
    info = render.animate(fig6_plan, tmp_path / "m.gif", frames=4, dpi=30)
    with Image.open(info.path) as im:
        pictures = []
        for f in range(im.n_frames):
            im.seek(f)
            pictures.append(np.asarray(im.convert("RGB"), dtype=int))
    assert all(np.any(a != b) for a, b in zip(pictures, pictures[1:]))


@pytest.mark.slow
def test_the_scene_is_built_once_and_moved(fig6_plan):
    scene = render.movie._movie_scene(fig6_plan, 5, 30)
    fig, bodies = scene.fig, scene.bodies
    radii = fig6_plan.scenario.radii
    np.testing.assert_allclose(bodies.get_widths(), 2 * radii)  # drawn at true size, data units
    for f in range(5):
        moved = scene.update(f)
        assert scene.fig is fig and moved[0] is bodies
        np.testing.assert_allclose(scene.centres(), scene.positions[f])
        assert scene.text.get_text().startswith(f"frame {f + 1}/5")
        h = scene.headings[f]
        q = scene.arrow
        assert np.isclose(np.arctan2(q.V[0], q.U[0]) % (2 * np.pi), h % (2 * np.pi))


@settings(max_examples=30, deadline=None)
@given(frames=st.integers(2, 400), cost=st.floats(0, 1e6))
def test_movie_times_are_exactly_n_from_0_to_the_cost(frames, cost):
    times = render.movie_times(cost, frames)
    assert len(times) == frames and times[0] == 0.0 and times[-1] == cost
    assert np.all(np.diff(times) >= 0)


@pytest.mark.slow
def test_cli_animate_writes_exactly_n_frames(tmp_path, capsys):
    plan_file, movie = tmp_path / "p.json", tmp_path / "m.gif"
    assert main(["plan", str(SCENARIOS_DIR / "fig3.yaml"), "-o", str(plan_file)]) == 0
    assert main(["animate", str(plan_file), "-o", str(movie), "--frames", "9", "--fps", "5"]) == 0
    assert "9 frames at 5 fps" in capsys.readouterr().out
    with Image.open(movie) as im:
        assert im.n_frames == 9 and im.info["duration"] == 200


@pytest.mark.slow
def test_the_redrawing_writer_records_the_same_frames(tmp_path, fig6_plan):
    """The path MP4 takes (matplotlib's writer, whole figure per frame), run
    with the Pillow writer: N frames, the same robot positions as the blitted GIF."""
    from matplotlib.animation import PillowWriter

    scene = render.movie._movie_scene(fig6_plan, 4, 30)
    drawn = render.movie._write_redrawing(scene, tmp_path / "slow.gif", PillowWriter(fps=5), 30)
    np.testing.assert_allclose(drawn, scene.positions)
    with Image.open(tmp_path / "slow.gif") as im:
        assert im.n_frames == 4
    fast = render.animate(fig6_plan, tmp_path / "fast.gif", frames=4, dpi=30)
    np.testing.assert_allclose(fast.positions, drawn)
