"""GIF export: one figure with blitted frames against redrawing every frame.

Both write the same movie of the same scene (the figure that
:func:`planner.render.animate` builds) in this process:

* redraw (the 0.1.0 way): matplotlib's ``FuncAnimation`` + ``PillowWriter``,
  which re-runs the layout and redraws the whole figure for every frame;
* blit (now): :func:`planner.render.animate`: the static part drawn once,
  each frame restores it and draws only the robots, the heading arrow and
  the clock, then Pillow quantizes against one palette.

Run::

    python benchmarks/bench_animate.py [--frames 81] [--repeat 2] [--scenarios fig6 fig4]

Target: blit at least 10x faster than redraw. Wall times depend on the
machine and on what else runs on it (the two are timed alternately).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from PIL import Image

from planner import render
from planner.problem.scenario import load_scenario
from planner import solve

ROOT = Path(__file__).resolve().parent.parent


def _redraw(plan, path: Path, frames: int, fps: float, dpi: int) -> None:
    from matplotlib.animation import PillowWriter

    scene = render.movie._movie_scene(plan, frames, dpi)
    render.movie._write_redrawing(scene, path, PillowWriter(fps=fps), dpi)


def _blit(plan, path: Path, frames: int, fps: float, dpi: int) -> None:
    render.animate(plan, path, fps=fps, frames=frames, dpi=dpi)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=81)
    parser.add_argument("--fps", type=float, default=20.0)
    parser.add_argument("--dpi", type=int, default=90)
    parser.add_argument("--repeat", type=int, default=2, help="timed runs of each (best counts)")
    parser.add_argument("--scenarios", nargs="+", default=["fig6", "fig4"])
    args = parser.parse_args()
    render.animate(solve(load_scenario(ROOT / "scenarios" / "fig3.yaml")),  # warm up imports
                   Path(tempfile.mkdtemp()) / "warm.gif", frames=2, dpi=30)
    print(f"{'scenario':10s} {'robots':>6s} {'frames':>6s} {'redraw s':>9s} {'blit s':>7s} "
          f"{'ms/frame':>14s} {'speed-up':>8s}")
    for name in args.scenarios:
        plan = solve(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))
        best = {"redraw": float("inf"), "blit": float("inf")}
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(args.repeat):
                for kind, write in (("redraw", _redraw), ("blit", _blit)):
                    out = Path(tmp) / f"{kind}.gif"
                    t0 = time.perf_counter()
                    write(plan, out, args.frames, args.fps, args.dpi)
                    best[kind] = min(best[kind], time.perf_counter() - t0)
                    with Image.open(out) as im:
                        if im.n_frames != args.frames:
                            raise SystemExit(f"{kind}: {im.n_frames} frames, expected {args.frames}")
        per = f"{1e3 * best['redraw'] / args.frames:.0f} -> {1e3 * best['blit'] / args.frames:.1f}"
        print(f"{name:10s} {plan.scenario.n_robots:6d} {args.frames:6d} {best['redraw']:9.2f} "
              f"{best['blit']:7.2f} {per:>14s} {best['redraw'] / best['blit']:7.1f}x")
    print(f"(best of {args.repeat}; dpi {args.dpi}; both include building the scene and writing the file)")


if __name__ == "__main__":
    main()
