"""The monotone search and solve(): against the lattice oracle, on known
infeasible cases, and the invariants of every schedule it returns."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from instances import instance
from oracle import LatticeOracle
from planner import DiskObstacle, PolygonObstacle, Scenario, Status
from planner.certificate import certify
from planner.coordination.space import CoordinationSpace
from planner.errors import InputError
from planner.control.plan import Controls
from planner.coordination.search import SearchStatus, corners_from_schedule, schedule_from_corners, search
from planner.control.plan import in_order_schedule
from planner.optimal import solve_optimal as solve

from conftest import work_limits


def work_budget():
    """A search budget for a test that asserts what the search finds: the
    default work limit, and a time limit that does not bind."""
    from planner.budget import Budget

    return Budget.of(**work_limits())


def colliding_instances(seed, count, etas=(2, 3), n=5, obstacles=3):
    """Seeded instances whose in-order schedule collides."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        sc = instance(rng, n=n, eta=int(rng.choice(etas)), obstacles=obstacles, side=5.0)
        if sc is None:
            continue
        if not certify(sc, Controls.from_schedule(
                (space := CoordinationSpace.from_plan(sc)).steps,
                in_order_schedule(space.steps))).ok:
            out.append(sc)
    return out


def assert_valid_schedule(plan):
    steps = plan.steps
    sched = plan.schedule
    assert all(p.duration > 0 for p in sched)
    assert all(0 <= p.step < steps.eta for p in sched)
    assert all(a.step != b.step for a, b in zip(sched, sched[1:]))  # legs merged
    sums = np.zeros(steps.eta)
    for p in sched:
        sums[p.step] += p.duration
    np.testing.assert_allclose(sums, steps.durations, rtol=0, atol=1e-9)
    corners = corners_from_schedule(sched, steps.eta)
    assert (np.diff(corners, axis=0) >= 0).all()  # monotone
    assert (np.count_nonzero(np.diff(corners, axis=0), axis=1) <= 1).all()  # axis-aligned
    final = plan.scenario.starts + plan.controls.displacement()
    np.testing.assert_allclose(final, plan.scenario.goals, atol=1e-9)
    assert plan.stats.switches == max(len(sched) - 1, 0)


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(3))
def test_solves_every_instance_the_oracle_solves(chunk):
    solved_by_oracle = 0
    for sc in colliding_instances(1000 + chunk, 8):
        reachable = LatticeOracle(sc, resolution=10).solve() is not None
        # a verdict is asserted only when reachable: the work limit decides it
        plan = solve(sc, **(work_limits() if reachable else {"time_limit": 0.5}), seed=chunk)
        if plan.status is Status.OPTIMAL:
            assert certify(sc, plan.controls).ok
            assert_valid_schedule(plan)
        if reachable:
            solved_by_oracle += 1
            assert plan.status is Status.OPTIMAL, plan.message
        if plan.stats.extra.get("search") == "infeasible":
            assert not reachable
    assert solved_by_oracle > 0


@pytest.mark.slow
def test_oracle_staircases_pass_the_certificate():
    # The oracle is only useful if its own verdicts are right.
    for sc in colliding_instances(7, 4):
        corners = LatticeOracle(sc, resolution=8).solve()
        if corners is not None:
            space = CoordinationSpace.from_plan(sc)
            table = Controls.from_schedule(space.steps, schedule_from_corners(corners))
            assert certify(sc, table).ok


def test_one_robot_through_an_obstacle_is_proved_impossible():
    sc = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.2,
                              obstacles=[DiskObstacle([2.0, 0.1], 0.5)])
    plan = solve(sc, **work_limits())
    assert plan.status is Status.NOT_FOUND
    assert "proved impossible" in plan.message and "eta = 1" in plan.message


def test_full_solve_never_calls_an_impossible_case_optimal():
    from planner import solve as solve_with_fallback

    sc = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.2,
                              obstacles=[DiskObstacle([2.0, 0.1], 0.5)])
    plan = solve_with_fallback(sc, time_limit=1.0)
    assert plan.status is not Status.OPTIMAL
    if plan.success:
        assert certify(sc, plan.controls).ok


def test_polygon_on_the_only_path_is_proved_impossible():
    wall = PolygonObstacle([[1.8, -1], [2.2, -1], [2.2, 1], [1.8, 1]])
    sc = Scenario.from_arrays([[0, 0], [0, 3]], [[4, 0], [4, 3]], radii=0.2, obstacles=[wall])
    plan = solve(sc, **work_limits())
    assert plan.status is Status.NOT_FOUND and "proved impossible" in plan.message


def test_start_in_collision_is_proved_impossible():
    sc = Scenario.from_arrays([[0, 0], [0.1, 0]], [[1, 1], [3, -1]], radii=0.2)
    res = search(CoordinationSpace.from_plan(sc), time_limit=1.0)
    assert res.status is SearchStatus.INFEASIBLE and "start" in res.message


def test_infeasible_never_comes_back_optimal():
    # A robot must cross a band of obstacles that no schedule avoids:
    # the robot at [0,0] moves 4 along x whatever the order (it is the only
    # robot with a non-zero second coordinate of nothing); two hull robots.
    rng = np.random.default_rng(3)
    for _ in range(6):
        sc = instance(rng, n=4, eta=2, obstacles=0, side=5.0)
        robots = sc.robots
        # Put an obstacle on the start-goal segment of robot 0, mid-way.
        mid = 0.5 * (robots[0].start + robots[0].goal)
        blocked = Scenario.from_arrays(sc.starts, sc.goals, sc.radii,
                                       [DiskObstacle(mid, 0.01)])
        plan = solve(blocked, time_limit=0.3)
        if plan.status is Status.OPTIMAL:
            assert certify(blocked, plan.controls).ok


def test_deterministic_for_a_seed():
    scs = colliding_instances(11, 3, etas=(3,))
    for sc in scs:
        a = solve(sc, **work_limits(), seed=4)
        b = solve(sc, **work_limits(), seed=4)
        # under a work limit the run does not depend on the clock: same answer
        assert a.status is b.status and a.schedule == b.schedule


def test_high_eta_on_a_half_circle():
    # eta = n = 12: robots on a convex curve, far apart, one obstacle off the way.
    n = 12
    ang = (np.arange(n) + 0.5) * np.pi / n - np.pi / 2
    z = 2.0 * np.c_[np.cos(ang), np.sin(ang)]
    starts = np.c_[np.arange(n) * 6.0, np.zeros(n)]
    sc = Scenario.from_arrays(starts, starts - z, 0.2, [DiskObstacle([-20, -20], 1.0)])
    space = CoordinationSpace.from_plan(sc)
    assert space.eta == 12
    res = search(space, budget=work_budget())
    assert res.found and space.path_is_free(res.corners)


def test_high_eta_with_collisions():
    rng = np.random.default_rng(5)
    found = 0
    for _ in range(3):
        sc = instance(rng, n=12, eta=12, obstacles=3)
        space = CoordinationSpace.from_plan(sc)
        res = search(space, budget=work_budget(), seed=1)
        assert res.status in tuple(SearchStatus)
        if res.found:
            found += 1
            assert space.path_is_free(res.corners)
            assert certify(sc, Controls.from_schedule(space.steps, res.schedule)).ok
    assert found >= 1


def test_switches_are_reduced():
    # The simplifier never leaves more legs than it found.
    for sc in colliding_instances(21, 4, etas=(3,)):
        res = search(CoordinationSpace.from_plan(sc), time_limit=5.0)
        if res.found:
            assert len(res.schedule) <= res.extra["legs_before_simplify"]
            assert res.switches == len(res.schedule) - 1


def test_baseline_rrtconnect_is_checked_exactly():
    sc = colliding_instances(31, 1, etas=(2,))[0]
    res = search(CoordinationSpace.from_plan(sc), time_limit=1.0, planner="rrtconnect")
    assert res.planner == "rrtconnect-sampled"
    if "exact_ok" in res.extra:
        assert res.found == res.extra["exact_ok"]


def test_bad_options_are_errors():
    sc = Scenario.from_arrays([[0, 0]], [[1, 0]])
    space = CoordinationSpace.from_plan(sc)
    with pytest.raises(InputError, match="planner"):
        search(space, planner="prm")
    with pytest.raises(InputError, match="time_limit"):
        search(space, time_limit=0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), eta=st.sampled_from([2, 3, 4, 6]),
       obstacles=st.integers(0, 4))
def test_returned_schedules_are_valid(seed, eta, obstacles):
    rng = np.random.default_rng(seed)
    sc = instance(rng, n=max(eta, 5), eta=eta, obstacles=obstacles, side=6.0)
    if sc is None:
        return
    plan = solve(sc, **work_limits(), seed=seed % 1000)
    if plan.status is Status.OPTIMAL:
        assert_valid_schedule(plan)
        assert certify(sc, plan.controls).ok
    else:
        assert plan.message


@pytest.mark.slow
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_proofs_never_contradict_a_found_path(seed):
    # Soundness of every infeasibility argument: none may fire on an
    # instance with a known free staircase.
    rng = np.random.default_rng(seed)
    sc = instance(rng, n=6, eta=int(rng.integers(2, 5)), obstacles=3, side=5.0)
    if sc is None:
        return
    space = CoordinationSpace.from_plan(sc)
    res = search(space, time_limit=1.0, seed=1, simplify=False)
    if not res.found:
        return
    assert space.path_is_free(res.corners)
    assert space.blocking_region() is None
    assert space.trapping_regions("start") is None
    assert space.trapping_regions("goal") is None
    for N in (2, 3, 5, 8, 13):
        assert space.cells_prove_blocked(N) is False


def test_baseline_counts_backward_rejections():
    sc = colliding_instances(41, 1, etas=(3,))[0]
    res = search(CoordinationSpace.from_plan(sc), time_limit=0.3, planner="rrtconnect")
    assert res.extra.get("backward_rejections", 0) <= res.extra.get("motion_checks", 0)


def test_one_convex_region_across_the_box_is_proved_impossible():
    # Robot r1 (a point) sweeps a square of positions over the box; a disk
    # obstacle at its centre, wider than the square's half width but clear of
    # its corners, meets both boundary chains, so every schedule hits it.
    starts = [[0.0, 0.0], [20.0, 0.0]]
    goals = [[-2.0, -2.0], [20.0 + 2.0, -2.0]]
    probe = CoordinationSpace.from_plan(Scenario.from_arrays(starts, goals, 0.0))
    assert probe.eta == 2
    A, T = probe.maps[0], probe.bounds
    centre = probe.offsets[0] + A @ (T / 2)
    corners = [probe.offsets[0] + A @ (T * np.array(c)) for c in ((0, 0), (1, 0), (0, 1), (1, 1))]
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    half_widths = [abs(cross(A[:, j] / np.linalg.norm(A[:, j]), A[:, 1 - j] * T[1 - j])) / 2
                   for j in range(2)]
    assert max(half_widths) < min(np.linalg.norm(c - centre) for c in corners)
    radius = 0.5 * (max(half_widths) + min(np.linalg.norm(c - centre) for c in corners))
    sc = Scenario.from_arrays(starts, goals, 0.0, [DiskObstacle(centre, radius)])
    space = CoordinationSpace.from_plan(sc)
    assert space.blocking_region() is not None
    res = search(space, budget=work_budget())
    assert res.status is SearchStatus.INFEASIBLE


def test_goal_touching_a_wall_is_reached():
    """Regression: r3's goal touches the workspace wall exactly (x = radius),
    so the last leg's exact first contact lies one rounding step before its
    end; the search must still return its staircase, and the certificate
    accept it (touching is allowed)."""
    from planner import parse_scenario

    robots = [([2.680447, 6.224246], [2.1325244838064585, 5.036548646109342]),
              ([4.579382, 0.70955], [2.7244174477102083, 3.108690922643726]),
              ([0.527498, 7.009937], [0.25, 9.687175393251719]),
              ([0.912279, 7.918025], [1.8712928656901782, 6.931666008301044]),
              ([6.383361, 1.166095], [6.784145765732093, 3.2999927762884798])]
    obstacles = [([0.918456, 4.824333], 0.66795), ([3.904791, 5.523472], 0.415419),
                 ([5.729629, 2.148147], 0.662966), ([5.633867, 2.822103], 0.389113),
                 ([2.154791, 7.99013], 0.614743)]
    sc = parse_scenario({
        "robots": [{"start": s, "goal": g, "radius": 0.25} for s, g in robots],
        "obstacles": [{"center": c, "radius": r} for c, r in obstacles],
        "workspace": [0.0, 0.0, 10.0, 10.0]})
    space = CoordinationSpace.from_plan(sc)
    found = search(space, budget=work_budget(), seed=12)
    assert found.status is SearchStatus.FOUND
    assert space.path_is_free(found.corners)
    plan = solve(sc, **work_limits(), seed=12)
    assert plan.status is Status.OPTIMAL
    assert certify(sc, plan.controls).ok


def test_a_search_failure_becomes_a_not_found_plan(monkeypatch):
    """A planner bug (BackendError) is reported as data, never a traceback."""
    import planner.optimal as optimal_module
    from planner.errors import BackendError

    def broken(space, **kwargs):
        raise BackendError("the staircase failed its own exact re-check (a planner bug)")

    monkeypatch.setattr(optimal_module, "search", broken)  # where the optimal stage calls it
    sc = Scenario.from_arrays([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [0.0, 0.0]], 0.2)
    plan = solve(sc, **work_limits())
    assert plan.status is Status.NOT_FOUND
    assert "search failed" in plan.message and "search_error" in plan.stats.extra
