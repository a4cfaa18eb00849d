"""The certificate's index of parked robots (planner/_parked.py) against the
all-pairs check of every row: the same verdict and the same violations on
random one-at-a-time and waves-like tables, colliding ones included, while
it runs far fewer exact pair tests."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner.certificate as cm
from planner import Controls, DiskObstacle, Scenario, Workspace
from planner.certificate import _certify, certify


def _sparse_table(rng, n, m, *, wave, turning):
    """m rows; in each a few robots move (up to ``wave`` of them, some at a
    shared speed, as waves do), the others stand still."""
    speeds = np.zeros((m, n))
    for k in range(m):
        who = rng.choice(n, size=int(rng.integers(1, wave + 1)), replace=False)
        v = rng.uniform(-1.0, 1.0, len(who))
        if len(who) > 2 and rng.random() < 0.5:
            v[: len(who) // 2] = v[0]  # part of the row at one speed
        speeds[k, who] = v
    turn = np.where(rng.random(m) < (0.2 if turning else 0.0), rng.uniform(-2, 2, m), 0.0)
    return Controls(rng.uniform(0, 2 * np.pi, m), rng.uniform(0.0, 3.0, m), speeds, turn)


def _scene(rng, n, side, radius, *, obstacles, walls, controls):
    starts = rng.uniform(0, side, (n, 2))
    goals = starts + controls.displacement()
    obs = [DiskObstacle(rng.uniform(0, side, 2), rng.uniform(0.2, 1.0)) for _ in range(obstacles)]
    ws = Workspace(-1.0, -1.0, side + 1.0, side + 1.0) if walls else None
    return Scenario.from_arrays(starts, goals, radii=radius, obstacles=obs, workspace=ws)


def _agree(sc, ctl):
    full = _certify(sc, ctl, indexed=False)
    fast = _certify(sc, ctl)
    assert fast.ok == full.ok
    if len(full.violations) < cm.MAX_VIOLATIONS:  # else which 50 are spelled out may differ
        assert sorted(fast.violations) == sorted(full.violations)
    # the index leaves out only pairs that cannot touch: the clearance it
    # reports is the all-pairs one whenever something touches or overlaps
    if full.min_clearance <= 0:
        assert fast.min_clearance == full.min_clearance
    else:
        assert fast.min_clearance >= full.min_clearance
    assert fast.goal_error == full.goal_error
    return full, fast


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(cm._INDEXED_FROM, 140),
       side=st.floats(8.0, 40.0), radius=st.floats(0.0, 0.6), wave=st.integers(1, 12),
       turning=st.booleans(), obstacles=st.integers(0, 3), walls=st.booleans())
def test_indexed_certificate_agrees_with_all_pairs(seed, n, side, radius, wave, turning,
                                                  obstacles, walls):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 4 * cm._SPARSE))
    ctl = _sparse_table(rng, n, 4 * m, wave=wave, turning=turning)
    sc = _scene(rng, n, side, radius, obstacles=obstacles, walls=walls, controls=ctl)
    _agree(sc, ctl)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), row=st.integers(1, 30), depth=st.floats(0.05, 0.9))
def test_tampered_one_at_a_time_plan_is_refused_by_both(seed, row, depth):
    """A clear one-at-a-time table (robots on a grid, each moving one step to
    a free spot and back) with one row tampered so that its mover runs into a
    parked robot: both checks refuse it, naming the same pair."""
    rng = np.random.default_rng(seed)
    side, radius = 10, 0.3
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 2.0
    n = len(grid)
    m = 32
    who = rng.choice(n, m, replace=False)
    speeds = np.zeros((m, n))
    speeds[np.arange(m), who] = 1.0
    headings = rng.choice([0.0, np.pi / 2, np.pi, 3 * np.pi / 2], m)
    durations = np.full(m, 0.3)  # toward a neighbour 2 away: nobody comes within 1.4
    ctl = Controls(headings, durations, speeds)
    sc = Scenario.from_arrays(grid, grid + ctl.displacement(), radii=radius)
    clear, clear_fast = _agree(sc, ctl)
    assert clear.ok and clear_fast.ok
    # tamper: the mover of `row` heads for the nearest robot and overlaps it by `depth`
    row = row % m
    before = Controls(headings[:row], durations[:row], speeds[:row])
    pos = grid + before.displacement()
    i = who[row]
    d = np.hypot(*(pos - pos[i]).T)
    d[i] = np.inf
    j = int(np.argmin(d))
    headings, durations = headings.copy(), durations.copy()
    headings[row] = np.arctan2(*(pos[j] - pos[i])[::-1])
    durations[row] = d[j] - 2 * radius + depth
    bad = Controls(headings, durations, speeds)
    sc = Scenario.from_arrays(grid, grid + bad.displacement(), radii=radius)
    full, fast = _agree(sc, bad)
    assert not full.ok and not fast.ok
    assert any(v.startswith(f"row {row}: ") and "overlap" in v for v in fast.violations)


def test_index_runs_few_pair_tests_on_a_one_at_a_time_table():
    rng = np.random.default_rng(3)
    n, m = 400, 400
    speeds = np.zeros((m, n))
    speeds[np.arange(m), rng.permutation(n)[:m]] = 1.0
    ctl = Controls(rng.uniform(0, 2 * np.pi, m), np.full(m, 1.0), speeds)
    sc = _scene(rng, n, 80.0, 0.3, obstacles=0, walls=False, controls=ctl)
    full, fast = _agree(sc, ctl)
    # row 0 checks all pairs in both; after it, all pairs: every mover
    # against every robot in every row; the index: only the robots near a mover
    first = n * (n - 1) // 2
    assert full.work - first >= (m - 1) * (n - 1)
    assert (fast.work - first) * 50 < full.work - first


def test_index_agrees_with_the_sweep_of_a_large_team():
    rng = np.random.default_rng(5)
    n, m = 700, 60  # above _ALL_PAIRS_UP_TO: the all-pairs path sweeps every row
    ctl = _sparse_table(rng, n, m, wave=40, turning=False)
    sc = _scene(rng, n, 60.0, 0.4, obstacles=2, walls=True, controls=ctl)
    full, fast = _agree(sc, ctl)
    assert not full.ok  # dense enough that some pairs collide


@pytest.mark.parametrize("s", [1e-200, 1.0, 1e200])
def test_index_is_scale_free(s):
    rng = np.random.default_rng(8)
    n, m = 100, 40
    ctl = _sparse_table(rng, n, m, wave=3, turning=False)
    sc = _scene(rng, n, 20.0, 0.5, obstacles=0, walls=False, controls=ctl)
    base = certify(sc, ctl)
    big = Scenario.from_arrays(np.asarray(sc.starts) * s, np.asarray(sc.goals) * s, radii=0.5 * s)
    scaled = certify(big, Controls(ctl.headings, ctl.durations * s, ctl.speeds))
    assert scaled.ok == base.ok and scaled.work == base.work
    assert len(scaled.violations) == len(base.violations)


def test_index_agrees_when_one_robot_moves_in_every_row():
    # one robot in every row (a shuttle) and a few others now and then: the
    # index integrates such a table row by row instead of robot by robot
    rng = np.random.default_rng(9)
    n, m = 100, 200
    ctl = _sparse_table(rng, n, m, wave=2, turning=True)
    speeds = np.array(ctl.speeds)
    speeds[:, 0] = rng.uniform(-1, 1, m)
    ctl = Controls(ctl.headings, ctl.durations, speeds, ctl.turn_rates)
    sc = _scene(rng, n, 30.0, 0.4, obstacles=1, walls=True, controls=ctl)
    full, fast = _agree(sc, ctl)
    assert not full.ok and len(full.violations) > 3
