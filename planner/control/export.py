"""Export: the command stream a coil controller consumes.

A plan's control table, sampled at a fixed rate: ``t, field_angle,
speed_1..speed_n`` per sample, rotations included (a turning row's angle
advances through the row). The field angle is continuous: a heading is the
same motion as the heading + pi with every speed negated, so each sample
takes the representative nearest the previous angle and flips the speeds'
signs when that is the other one (no pi jumps; an instant-jump plan still
jumps by less than pi/2 at a switch). Zero-order hold: sample k's command
applies on [t_k, t_{k+1}); the last sample, at the plan's end, commands
speeds 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._arrays import read_only as _ro
from .._atomic import number_table_csv, write_text_atomically
from ..errors import InputError
from .plan import Controls
from ..result import Plan
from .turning import fold_angle

__all__ = ["CommandStream", "command_stream", "write_commands_csv"]

#: More samples than this is a mistake (a rate far beyond the plan's length).
MAX_SAMPLES = 10_000_000


@dataclass(frozen=True)
class CommandStream:
    """``times`` (k,), ``angles`` (k,) radians, continuous; ``speeds`` (k, n)."""

    times: np.ndarray
    angles: np.ndarray
    speeds: np.ndarray
    rate: float

    def __len__(self) -> int:
        return len(self.times)


def command_stream(plan, rate: float) -> CommandStream:
    """Sample ``plan``'s control table at ``rate`` Hz.

    Parameters
    ----------
    plan : Plan or Controls
    rate : float
        Samples per second, > 0.

    Returns
    -------
    CommandStream

    Raises
    ------
    InputError
        For a bad rate (named ``rate``) or more than ``MAX_SAMPLES`` samples;
        for a plan that is not collision-free (named ``plan``: a
        ``not_found`` plan's table is the colliding in-order schedule, as
        :func:`~planner.planfile.write_controls_csv` refuses it too; pass
        ``plan.controls`` to sample it anyway).

    Examples
    --------
    >>> import numpy as np
    >>> ctl = Controls([0.1, 0.1 + np.pi - 0.2], [0.5, 0.5], [[1.0], [1.0]])
    >>> cs = command_stream(ctl, 4.0)
    >>> cs.times.tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> np.round(cs.angles, 3).tolist(), cs.speeds[:, 0].tolist()  # -0.1, not pi - 0.1
    ([0.1, 0.1, -0.1, -0.1, -0.1], [1.0, 1.0, -1.0, -1.0, 0.0])
    """
    if isinstance(plan, Plan) and not plan.status.collision_free:
        raise InputError(f"plan: status {plan.status.value}: its controls collide, so no command "
                         f"stream is written")
    ctl = plan.controls if isinstance(plan, Plan) else plan
    if not isinstance(ctl, Controls):
        raise InputError(f"plan: expected a planner.Plan or Controls, got {type(plan).__name__}")
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating)) \
            or not (math.isfinite(rate) and rate > 0):
        raise InputError(f"rate: must be a finite number > 0, got {rate!r}")
    total = ctl.total_time
    if total * rate > MAX_SAMPLES:
        raise InputError(f"rate: {rate:g} Hz gives more than {MAX_SAMPLES} samples over {total:.6g} s")
    n = ctl.speeds.shape[1]
    count = int(math.floor(total * rate * (1 - 1e-12))) + 1 if total > 0 else 0
    times = np.concatenate([np.arange(count) / rate, [total]])
    if len(ctl) == 0:
        return CommandStream(_ro(times[-1:]), _ro([0.0]), _ro(np.zeros((1, n))), float(rate))
    starts = ctl.start_times
    row = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(ctl) - 1)
    # Zero-duration rows are never sampled: skip them when locating a sample.
    live = np.flatnonzero(ctl.durations > 0)
    if len(live):
        row = live[np.clip(np.searchsorted(starts[live], times, side="right") - 1, 0, len(live) - 1)]
    raw = ctl.headings[row] + ctl.turn_rates[row] * (times - starts[row])
    speeds = np.array(ctl.speeds[row], dtype=float)
    speeds[-1] = 0.0
    # The representative nearest the previous angle (fold ignores multiples of pi).
    angles = raw[0] + np.concatenate([[0.0], np.cumsum(fold_angle(np.diff(raw)))])
    flip = np.cos(angles - raw) < 0
    speeds[flip] *= -1.0
    return CommandStream(_ro(times), _ro(angles), _ro(speeds), float(rate))


def write_commands_csv(stream: CommandStream, path) -> None:
    """Write ``t,field_angle,speed_1..speed_n`` (full precision), atomically."""
    n = stream.speeds.shape[1]
    table = np.column_stack([stream.times, stream.angles, stream.speeds]).astype(float)
    write_text_atomically(path, number_table_csv(["t", "field_angle"]
                                                 + [f"speed_{i + 1}" for i in range(n)], table))
