"""Replay samples the exact motion: boundaries included, goals reached, |v| <= 1."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Controls, InputError, Trajectory, load_scenario, replay, solve

from conftest import SCENARIOS_DIR


@pytest.fixture(scope="module")
def fig4_plan():
    return solve(load_scenario(SCENARIOS_DIR / "fig4.yaml"))


def test_samples_include_every_boundary_and_end_at_the_goals(fig4_plan):
    plan = fig4_plan
    tr = replay(plan, 0.1)
    assert isinstance(tr, Trajectory)
    bounds = np.concatenate([[0.0], np.cumsum(plan.controls.durations)])
    for b in bounds:
        assert np.any(tr.times == b)
    assert tr.times[0] == 0.0 and tr.times[-1] == bounds[-1] == tr.duration
    assert np.all(np.diff(tr.times) > 0)
    assert np.all(np.diff(tr.times) <= 0.1 + 1e-12)
    assert tr.positions.shape == (len(tr.times), plan.scenario.n_robots, 2)
    np.testing.assert_allclose(tr.positions[0], plan.scenario.starts)
    np.testing.assert_allclose(tr.positions[-1], plan.scenario.goals, atol=1e-12)


def test_trajectory_is_read_only(fig4_plan):
    tr = replay(fig4_plan, 0.5)
    with pytest.raises(ValueError):
        tr.positions[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        tr.times = np.zeros(1)  # type: ignore[misc]


rows = st.integers(1, 5)


@settings(max_examples=50, deadline=None)
@given(m=rows, n=st.integers(1, 4), dt=st.floats(0.05, 2.0), data=st.data())
def test_replay_matches_row_by_row_integration(m, n, dt, data):
    h = data.draw(st.lists(st.floats(0, np.pi), min_size=m, max_size=m))
    T = data.draw(st.lists(st.floats(0, 3), min_size=m, max_size=m))
    V = data.draw(st.lists(st.lists(st.floats(-1, 1), min_size=n, max_size=n), min_size=m, max_size=m))
    starts = data.draw(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=n, max_size=n))
    ctl = Controls(h, T, V)
    tr = replay(ctl, dt, starts=starts)
    # End of each row, integrated independently.
    pos = np.array(starts, dtype=float)
    t = 0.0
    for k in range(m):
        pos = pos + ctl.durations[k] * ctl.speeds[k][:, None] * [np.cos(h[k]), np.sin(h[k])]
        t += ctl.durations[k]
        idx = np.flatnonzero(tr.times == t)
        assert len(idx) == 1
        if k == m - 1 or not np.any(ctl.durations[k + 1:] > 0):
            np.testing.assert_allclose(tr.positions[idx[0]], pos, atol=1e-9)
    np.testing.assert_allclose(tr.positions[-1], pos, atol=1e-9)
    # Speeds are bounded by 1: no sample moves farther than the time elapsed.
    step = np.linalg.norm(np.diff(tr.positions, axis=0), axis=-1)
    assert np.all(step <= np.diff(tr.times)[:, None] * (1 + 1e-9) + 1e-12)


def test_empty_table_is_one_sample():
    tr = replay(Controls.concatenate([]), 0.1, starts=np.zeros((0, 2)))
    assert tr.times.tolist() == [0.0]


@pytest.mark.parametrize("dt", [0, -1, float("nan"), float("inf"), "0.1", True])
def test_bad_dt(fig4_plan, dt):
    with pytest.raises(InputError, match="dt: must be a finite number > 0"):
        replay(fig4_plan, dt)


def test_controls_need_matching_starts():
    ctl = Controls([0.0], [1.0], [[1.0, 1.0]])
    with pytest.raises(InputError, match="starts: required"):
        replay(ctl, 0.1)
    with pytest.raises(InputError, match="starts: expected 2"):
        replay(ctl, 0.1, starts=[[0, 0]])
    with pytest.raises(InputError, match="expected a planner.Plan or Controls"):
        replay([1, 2], 0.1)
