"""Movies of plans: the robots moving over the static workspace, with the
current heading and clock; GIFs are blitted, MP4s go through matplotlib's
writer (ffmpeg)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._arrays import plain as _plain
from .._arrays import read_only as _ro
from .._atomic import write_atomically
from ..errors import InputError
from .canvas import (HEADING_COLOUR, KEY_GREY, _add_key, _check_plan, _disk_handle, _new_figure, _replay,
                     _robot_colours)
from .output import MOVIE_FORMATS, check_output
from .workspace import draw_workspace

__all__ = ["MovieInfo", "movie_times", "animate"]


@dataclass(frozen=True)
class MovieInfo:
    """A written animation: ``frames`` images at ``fps``, showing ``times``;
    ``positions`` (frames, n, 2) are the robot centres drawn in each frame."""

    path: Path
    frames: int
    fps: float
    times: np.ndarray
    positions: np.ndarray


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

    return FFMpegWriter(fps=fps)  # type: ignore[arg-type]  # stubs say int; ffmpeg takes any rate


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
