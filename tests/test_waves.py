"""Waves (planner.fallback.waves): many robots at once for swarms.

The waves are built from bounds (a robot drifts at most b_i T / (2 k) from
its straight segment), so every plan must pass the independent certificate;
these tests try many small random swarms, with obstacles, walls, speed
limits and small repetition counts (large drift), and check the chain's
invariants, the drift bound itself, and the plan through solve() and a plan
file.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from planner import Status, solve
from planner.certificate import certify
from planner.control.plan import chain_controls
from planner.fallback.waves import _leg_steps, _wave_leg, plan_waves
from planner.control.steps import optimal_steps
from planner.deadline import Stage
from planner.errors import DeadlineExceeded
from planner.planfile import read_plan, write_plan
from planner.problem.scenario import DiskObstacle, PolygonObstacle, Scenario, Workspace

from instances import displacements

from conftest import work_limits


def swarm(seed, n=60, eta=6, radius=0.2, obstacles=4, speeds=False, walls=False, polygon=False):
    """n robots on a jittered grid (no start overlaps), goals = starts - z
    redrawn until they do not overlap, disks clear of starts and goals."""
    rng = np.random.default_rng(seed)
    pitch = 4 * radius + 0.2
    cells = int(np.ceil(np.sqrt(n))) + 2
    idx = rng.permutation(cells * cells)[:n]
    starts = (np.stack([idx % cells, idx // cells], axis=1) + 0.5) * pitch
    starts += rng.uniform(-0.05, 0.05, starts.shape)
    z = displacements(rng, n, eta, reach=3.0)[rng.permutation(n)]
    for _ in range(500):
        goals = starts - z
        d = np.hypot(*(goals[:, None] - goals[None]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        bad = np.flatnonzero((d < 2 * radius + 0.05).any(axis=1))
        if not len(bad):
            break
        z[bad] *= rng.uniform(0.3, 0.95, (len(bad), 1))
    else:
        return None
    every = np.concatenate([starts, goals])
    obs = []
    lo, hi = every.min(axis=0), every.max(axis=0)
    for _ in range(200):
        if len(obs) == obstacles:
            break
        c, r = rng.uniform(lo, hi), rng.uniform(0.2, 0.5)
        if np.hypot(*(every - c).T).min() > r + radius + 0.05:
            obs.append(DiskObstacle(c, r))
    if polygon:
        for _ in range(200):
            c = rng.uniform(lo, hi)
            sq = PolygonObstacle(c + 0.3 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]))
            if np.abs(every - c).max(axis=1).min() > 0.3 + radius + 0.05:
                obs.append(sq)
                break
    ws = Workspace(*(lo - 2.0), *(hi + 2.0)) if walls else None
    b = rng.uniform(0.5, 1.5, n) if speeds else 1.0
    return Scenario.from_arrays(starts, goals, radius, obs, workspace=ws, max_speeds=b)


def later():
    return time.perf_counter() + 30.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8))
def test_every_plan_of_waves_is_certified(seed):
    """Bounds only: at any repetition count (k = 2 drifts far) the chain is
    collision-free, ends at the goals, and each leg is optimal for its own
    displacement (a valid plan-file leg)."""
    sc = swarm(seed, radius=0.15 + 0.05 * (seed % 3), speeds=seed % 2 == 1, walls=seed % 4 == 0,
               polygon=seed % 4 == 2)
    assert sc is not None
    found = 0
    for k in (2, 8, 32):
        res = plan_waves(sc, deadline=later(), repetitions=(k,))
        if not res.found:
            continue
        found += 1
        cert = certify(sc, chain_controls(res.legs))
        assert cert.ok, (k, cert.violations[:2])
        assert np.array_equal(res.configs[0], sc.starts)
        assert np.array_equal(res.configs[-1], sc.goals)
        for leg, a, b in zip(res.legs, res.configs[:-1], res.configs[1:]):
            assert np.array_equal(leg.start, a) and np.array_equal(leg.goal, b)
            steps = optimal_steps(a - b, sc.max_speeds)
            assert np.allclose(steps.durations, leg.steps.durations)
            # the schedule applies every step in full
            applied = np.zeros(leg.steps.eta)
            for p in leg.schedule:
                applied[p.step] += p.duration
            assert np.allclose(applied, leg.steps.durations)
            still = ~np.any(a != b, axis=1)
            assert not np.any(leg.steps.speeds[still])
        # a robot not left over moves once, straight to its goal, in a wave or
        # alone; a left-over robot moves corner by corner after them
        moves = np.zeros(sc.n_robots, int)
        for a, b in zip(res.configs[:-1], res.configs[1:]):
            moves += np.any(a != b, axis=1)
        rest = np.zeros(sc.n_robots, bool)
        rest[list(res.left_over)] = True
        assert np.all(moves[~rest & np.any(sc.starts != sc.goals, axis=1)] == 1)
        assert np.all(moves[rest] >= 1)
    assert found >= 1


@pytest.mark.parametrize("seed", range(4))
def test_drift_bound_holds_along_the_trajectories(seed):
    """A wave's leg (its optimal steps, k times) keeps each robot within
    b_i cost / (2 k) of its straight segment, k the repetitions it uses."""
    rng = np.random.default_rng(seed)
    n = 25
    a = rng.uniform(-5, 5, (n, 2))
    b = a - displacements(rng, n, 7)
    b[::4] = a[::4]  # robots standing still in this wave
    speeds = rng.uniform(0.5, 2.0, n)
    leg = _wave_leg(a, b, speeds, 4, optimal_steps(a - b, speeds).cost * 1.7)
    steps = leg.steps
    reps = len(leg.schedule) // steps.eta
    assert 1 <= reps <= 4
    moving = np.flatnonzero(np.any(a != b, axis=1))
    pos = a.copy()
    worst = np.zeros(n)
    d = b[moving] - a[moving]
    for p in leg.schedule:
        u = np.array([np.cos(steps.headings[p.step]), np.sin(steps.headings[p.step])])
        v = steps.speeds[:, p.step]
        for t in np.linspace(0, p.duration, 9)[1:]:
            x = pos[moving] + np.outer(v[moving] * t, u)
            lam = np.clip(np.einsum("ij,ij->i", x - a[moving], d) / np.einsum("ij,ij->i", d, d), 0, 1)
            gap = np.hypot(*(x - a[moving] - lam[:, None] * d).T)
            worst[moving] = np.maximum(worst[moving], gap)
        pos += np.outer(v * p.duration, u)
    assert np.all(worst[moving] <= speeds[moving] * steps.cost / (2 * reps) + 1e-9)
    assert np.allclose(pos, b)
    assert worst[moving].max() > 0  # the staircase does leave the segments


@pytest.mark.slow
def test_waves_beat_one_at_a_time_through_solve_and_a_plan_file(tmp_path):
    """A swarm where no optimal schedule is found: solve() keeps the cheaper
    certified plan, and a plan of waves survives a plan file."""
    sc = swarm(11, n=80, eta=8, radius=0.2, obstacles=3)
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status is Status.FEASIBLE
    assert certify(sc, plan.controls).ok
    extra = plan.stats.extra
    if plan.stats.planner.startswith("waves"):
        assert extra["one_at_a_time_cost"] is None or plan.cost < extra["one_at_a_time_cost"]
    else:  # one at a time won: the waves were costlier or found nothing
        assert "waves" in extra
    out = tmp_path / "w.plan.json"
    write_plan(plan, out)
    back = read_plan(out)
    assert back.status is plan.status and np.isclose(back.cost, plan.cost)
    assert len(back.legs) == len(plan.legs)


@pytest.mark.slow
def test_waves_need_far_fewer_legs_than_robots():
    """The point of waves: many robots per leg, so a chain much shorter than
    one leg per robot (and cheaper than moving them in turn)."""
    sc = swarm(5, n=40, radius=0.2, obstacles=0)
    res = plan_waves(sc, deadline=later())
    assert res.found
    assert certify(sc, chain_controls(res.legs)).ok
    assert len(res.legs) < sc.n_robots / 2
    alone = sum(np.hypot(*(sc.goals - sc.starts).T) / sc.max_speeds)
    assert res.cost < alone


def test_waves_honour_the_deadline():
    sc = swarm(1)
    with pytest.raises(DeadlineExceeded) as info:
        plan_waves(sc, deadline=time.perf_counter() - 1.0)
    assert info.value.stage is Stage.WAVES


def test_row_budget_is_respected():
    sc = swarm(2, n=50)
    res = plan_waves(sc, deadline=later(), max_rows=40)
    if res.found:
        assert sum(len(leg.schedule) for leg in res.legs) <= 40
    else:
        assert "no plan of waves that fits" in res.message


@pytest.mark.parametrize("limits", [False, True])
def test_leg_steps_on_the_movers_equal_the_full_optimal_steps(limits):
    rng = np.random.default_rng(7)
    a = rng.uniform(-4, 4, (30, 2))
    b = a - displacements(rng, 30, 6)
    still = rng.uniform(size=30) < 0.6  # most stand still
    b[still] = a[still]
    b[3] = a[3]
    speeds = rng.uniform(0.5, 2, 30) if limits else None
    got, want = _leg_steps(a, b, speeds), optimal_steps(a - b, speeds)
    for name in ("durations", "headings", "speeds", "displacements"):
        assert np.allclose(getattr(got, name), getattr(want, name), atol=1e-12), name
    assert np.array_equal(got.speeds[3], np.zeros(got.eta))


@pytest.mark.slow
def test_a_plan_too_large_to_list_its_legs_survives_a_plan_file(tmp_path, monkeypatch):
    """One at a time past MAX_LEG_ENTRIES carries the control table alone:
    its plan file must read back (judged by the certificate alone), and a
    tampered table must still be refused."""
    import json

    from planner.fallback import driver
    from planner.errors import PlanFileError

    monkeypatch.setattr(driver, "MAX_LEG_ENTRIES", 1)
    monkeypatch.setattr(driver, "_waves_candidate",
                        lambda *a, **k: driver._NoPlan("off"))
    sc = swarm(11, n=40, eta=8, radius=0.2, obstacles=3)
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status is Status.FEASIBLE and not plan.legs and len(plan.controls)
    out = tmp_path / "big.plan.json"
    write_plan(plan, out)
    back = read_plan(out)
    assert back.status is Status.FEASIBLE and np.isclose(back.cost, plan.cost)
    data = json.loads(out.read_text())
    data["controls"][0]["duration"] *= 3.0  # the robot now overshoots: the certificate objects
    for key in ("cost", "optimality_gap", "lower_bound_gap", "model_cost"):  # a consistent forgery
        data.pop(key, None)
    out.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match="certificate|goal"):
        read_plan(out)


def test_repeated_in_order_schedule_is_an_optimal_plan_without_a_search(tmp_path):
    """Three robots whose in-order schedule collides but whose straight
    motions keep apart: the in-order schedule repeated k times (a staircase
    along the box's diagonal) is optimal, certified, and a valid plan file."""
    from planner.control.plan import in_order_schedule
    from planner.optimal import solve_optimal

    starts = [[0.49, 2.16], [1.18, 0.86], [2.89, 0.79]]
    goals = [[-1.55, -0.49], [1.07, -1.55], [1.82, 1.42]]
    sc = Scenario.from_arrays(starts, goals, 0.3)
    steps = optimal_steps(sc.displacements)
    from planner.control.plan import Controls

    assert not certify(sc, Controls.from_schedule(steps, in_order_schedule(steps))).ok
    plan = solve_optimal(sc, **work_limits())
    assert plan.status is Status.OPTIMAL and plan.stats.planner == "repeated-in-order"
    k = plan.stats.extra["repetitions"]
    assert k >= 2 and len(plan.schedule) == k * steps.eta
    assert [p.step for p in plan.schedule] == list(range(steps.eta)) * k
    assert np.isclose(plan.cost, steps.cost) and certify(sc, plan.controls).ok
    write_plan(plan, tmp_path / "r.plan.json")
    assert read_plan(tmp_path / "r.plan.json").status is Status.OPTIMAL


def test_straight_repetitions_refuses_crossing_straight_motions():
    from planner.optimal import straight_repetitions

    swap = Scenario.from_arrays([[0, 0], [2, 0]], [[2, 0], [0, 0.1]], 0.3)  # they meet half way
    assert straight_repetitions(swap, 2.0, k_max=1024) is None
    apart = Scenario.from_arrays([[0, 0], [0, 3]], [[2, 0], [2.5, 3]], 0.3)
    k = straight_repetitions(apart, 2.5, k_max=1024)
    assert k is not None and k >= 2
    assert straight_repetitions(apart, 2.5, k_max=1) is None  # not allowed that many


@pytest.mark.slow
@pytest.mark.parametrize("shift", [1e3, 1e6])
def test_waves_do_not_depend_on_where_the_scene_sits(shift):
    sc = swarm(3, n=60, radius=0.2, obstacles=3)
    here = plan_waves(sc, deadline=later(), repetitions=(16,))
    moved = sc.translated([shift, -shift])
    there = plan_waves(moved, deadline=later(), repetitions=(16,))
    assert here.found and there.found
    assert [list(w) for w in here.waves] == [list(w) for w in there.waves]
    assert here.left_over == there.left_over
    assert np.isclose(here.cost, there.cost, rtol=1e-9)
    assert certify(moved, chain_controls(there.legs)).ok
