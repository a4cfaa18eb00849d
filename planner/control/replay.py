"""Replay: time-stamped positions of every robot under a control table.

Each control row moves every robot on a straight segment (or, in a row that
turns the field, a circular arc), so sampling is exact: positions at any time
are the start plus the integrated rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._arrays import plain as _plain, read_only as _ro
from .._repr import summary_repr
from ..errors import InputError
from .plan import Controls, heading_integral
from ..result import Plan

__all__ = ["Trajectory", "replay"]




@dataclass(frozen=True)
class Trajectory:
    """Sampled motion: ``times`` (k,) increasing, ``positions`` (k, n, 2)."""

    times: np.ndarray
    positions: np.ndarray

    __repr__ = summary_repr("times", "positions")

    def __post_init__(self):
        object.__setattr__(self, "times", _ro(self.times).reshape(-1))
        object.__setattr__(self, "positions", _ro(self.positions).reshape(len(self.times), -1, 2))

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def _row_geometry(controls: Controls, starts: np.ndarray):
    """Row start times (m,) and row start positions (m, n, 2)."""
    moves = controls.row_moves()
    at = starts[None] + np.concatenate([np.zeros((1,) + starts.shape), np.cumsum(moves, axis=0)[:-1]])
    return controls.start_times, at


def replay(plan, dt: float, *, starts=None) -> Trajectory:
    """Sample the motion of ``plan`` every ``dt`` seconds.

    Parameters
    ----------
    plan : Plan or Controls
        A :class:`Controls` table needs ``starts``.
    dt : float
        Sampling period, > 0. The samples always include every control-row
        boundary and the final time.
    starts : array_like (n, 2), optional
        Start positions; taken from ``plan.scenario`` for a :class:`Plan`.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> from planner import Controls
    >>> tr = replay(Controls([0.0, 1.5707963267948966], [1.0, 0.5], [[1.0], [1.0]]), 0.4,
    ...             starts=[[0.0, 0.0]])
    >>> tr.times.round(2).tolist()
    [0.0, 0.4, 0.8, 1.0, 1.2, 1.5]
    >>> tr.positions[-1].round(6).tolist()
    [[1.0, 0.5]]
    """
    if isinstance(plan, Plan):
        controls = plan.controls
        starts = plan.scenario.starts if starts is None else starts
    elif isinstance(plan, Controls):
        controls = plan
        if starts is None:
            raise InputError("starts: required when replaying a Controls table")
    else:
        raise InputError(f"plan: expected a planner.Plan or Controls, got {type(plan).__name__}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt: must be a finite number > 0, got {_plain(dt)!r}")
    n = controls.speeds.shape[1]
    try:
        starts = np.array(starts, dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        raise InputError("starts: expected an (n, 2) array of numbers") from None
    if len(starts) != n or not np.isfinite(starts).all():
        raise InputError(f"starts: expected {n} finite (x, y) rows, got shape {starts.shape}")
    if not (np.isfinite(controls.durations).all() and (controls.durations >= 0).all()):
        raise InputError("controls: durations must be finite and >= 0")

    total = controls.total_time
    if len(controls) == 0:
        return Trajectory(np.zeros(1), starts[None])
    t0, at = _row_geometry(controls, starts)
    bounds = np.concatenate([t0, [total]])
    if total / dt > 1e8:
        raise InputError(f"dt: {_plain(dt)!r} would give more than 1e8 samples over {total:.6g} s")
    grid = np.arange(0.0, total, dt)
    # Drop grid points within rounding of a boundary, which is kept exactly.
    eps = 1e-12 * max(total, 1.0)
    near = np.abs(grid[:, None] - bounds[None, :]).min(axis=1) <= eps if len(grid) else np.zeros(0, bool)
    times = np.unique(np.concatenate([grid[~near], bounds]))
    # Row of each sample: the last row starting at or before it (a boundary
    # belongs to the row it starts; the final time to the last row).
    k = np.clip(np.searchsorted(t0, times, side="right") - 1, 0, len(controls) - 1)
    chord = heading_integral(controls.headings[k], controls.turn_rates[k], times - t0[k])
    pos = at[k] + controls.speeds[k][:, :, None] * chord.reshape(-1, 1, 2)
    return Trajectory(times, pos)
