"""Large swarms (issue 13): every stage honours a deadline, the broad phases
agree with each other and with brute force, the certificate's pair sweep
misses nothing. Nothing here is timed: a deadline already past must make
each stage stop and name itself."""

import time

import numpy as np
import pytest

from planner import Status
from planner.certificate import certify
from planner.coordination.collision import _x_overlap_count, candidate_pairs, choose_method, swept_boxes
from planner.coordination.space import CoordinationSpace
from planner.deadline import Stage
from planner.errors import DeadlineExceeded
from planner.control.plan import Controls
from planner.problem.scenario import DiskObstacle, PolygonObstacle, Scenario
from planner.coordination.search import SearchStatus, search
from planner.control.plan import in_order_schedule
from planner.optimal import solve_optimal
from planner.control.steps import optimal_steps

from instances import instance


def crowded(seed=0, n=40, eta=4, obstacles=5):
    """An instance whose in-order schedule collides (so every stage runs)."""
    rng = np.random.default_rng(seed)
    while True:
        sc = instance(rng, n=n, eta=eta, obstacles=obstacles, radius=0.3, side=8.0)
        if sc is None:
            continue
        steps = optimal_steps(sc.displacements)
        if not certify(sc, Controls.from_schedule(steps, in_order_schedule(steps))).ok:
            return sc, steps


PAST = -1.0  # added to time.perf_counter(): a deadline a second ago


def past():
    return time.perf_counter() + PAST


def brute_force_pairs(sc, steps):
    """Every robot pair whose inflated swept boxes overlap strictly and whose
    difference box comes within reach (the broad phase's definition), by
    looking at all n^2 pairs."""
    A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
    lo, hi = swept_boxes(sc.starts, A, steps.durations)
    r = sc.radii
    lo, hi = lo - r[:, None], hi + r[:, None]
    i, k = np.triu_indices(sc.n_robots, 1)
    box = ((lo[i] < hi[k]) & (lo[k] < hi[i])).all(axis=1)
    dlo, dhi = swept_boxes(sc.starts[i] - sc.starts[k], A[i] - A[k], steps.durations)
    gap = np.maximum(np.maximum(dlo, -dhi), 0.0)
    near = (gap * gap).sum(axis=1) < (r[i] + r[k]) ** 2
    keep = box & near
    return np.stack([i[keep], k[keep]], axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_broad_phases_agree_with_brute_force(seed):
    sc, steps = crowded(seed, n=60, obstacles=6)
    A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
    ref = brute_force_pairs(sc, steps)
    assert len(ref) > 0
    got = {m: candidate_pairs(sc, sc.starts, A, steps.durations, method=m)
           for m in ("numpy", "fcl", "auto")}
    for m, pairs in got.items():
        np.testing.assert_array_equal(pairs.robot_pairs, ref, err_msg=m)
        np.testing.assert_array_equal(pairs.disk_pairs, got["numpy"].disk_pairs, err_msg=m)
    assert got["auto"].method == choose_method(sc, *swept_boxes(sc.starts, A, steps.durations))


def test_broad_phases_agree_on_polygons():
    rng = np.random.default_rng(7)
    sc, _ = crowded(3, n=30, obstacles=0)
    polys = [PolygonObstacle(c + np.array([[0, 0], [0.6, 0.1], [0.2, 0.7]])) for c in
             rng.uniform(-4, 4, (4, 2))]
    sc = Scenario.from_arrays(sc.starts, sc.goals, sc.radii, polys)
    steps = optimal_steps(sc.displacements)
    A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
    fast = candidate_pairs(sc, sc.starts, A, steps.durations, method="numpy")
    exact = candidate_pairs(sc, sc.starts, A, steps.durations, method="fcl")
    # FCL tests the convex prism, the sweep its box: FCL may keep fewer.
    assert {tuple(p) for p in exact.polygon_pairs} <= {tuple(p) for p in fast.polygon_pairs}


def test_x_overlap_count_is_what_a_brute_force_counts():
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 10, (300, 2))
    hi = lo + rng.uniform(0, 1.5, (300, 2))
    i, k = np.triu_indices(300, 1)
    brute = int(((lo[i, 0] < hi[k, 0]) & (lo[k, 0] < hi[i, 0])).sum())
    assert _x_overlap_count(lo, hi) >= brute
    # ties aside (none here), exactly the x-overlaps
    assert _x_overlap_count(lo, hi) == brute


@pytest.mark.parametrize("method", ["numpy", "fcl"])
def test_broad_phase_stops_at_a_past_deadline(method):
    sc, steps = crowded(1)
    A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
    with pytest.raises(DeadlineExceeded) as err:
        candidate_pairs(sc, sc.starts, A, steps.durations, method=method, deadline=past())
    assert err.value.stage is Stage.BROAD_PHASE
    assert "broad phase" in str(err.value)


def test_every_proof_stops_at_a_past_deadline():
    sc, steps = crowded(2)
    with pytest.raises(DeadlineExceeded) as err:
        CoordinationSpace.from_plan(sc, steps, deadline=past())
    assert err.value.stage is Stage.BROAD_PHASE
    space = CoordinationSpace.from_plan(sc, steps)
    with pytest.raises(DeadlineExceeded) as err:
        space.blocking_region(deadline=past())
    assert err.value.stage is Stage.BLOCKING_REGION
    with pytest.raises(DeadlineExceeded) as err:
        space.trapping_regions("goal", deadline=past())
    assert err.value.stage is Stage.TRAPPING_REGIONS
    assert space.cells_prove_blocked(4, deadline=past()) is None
    # ... and with no deadline they answer (the same space, so the stop was the deadline)
    space.blocking_region()
    space.trapping_regions("goal")
    assert space.cells_prove_blocked(4) in (True, False)


def test_certificate_stops_at_a_past_deadline():
    sc, steps = crowded(4)
    table = Controls.from_schedule(steps, in_order_schedule(steps))
    with pytest.raises(DeadlineExceeded) as err:
        certify(sc, table, deadline=past())
    assert err.value.stage is Stage.CERTIFICATE
    assert not certify(sc, table, deadline=time.perf_counter() + 60).ok


def test_search_names_the_stage_that_ran_out():
    sc, steps = crowded(5)
    space = CoordinationSpace.from_plan(sc, steps)
    res = search(space, time_limit=1e-9)
    assert res.status is SearchStatus.TIMEOUT
    assert res.extra["out_of_time"] in {s.value for s in Stage}
    assert res.extra["out_of_time"] in res.message


def test_solve_optimal_out_of_time_is_a_not_found_plan_naming_the_stage():
    sc, _ = crowded(6)
    plan = solve_optimal(sc, time_limit=1e-9)
    assert plan.status is Status.NOT_FOUND
    stage = plan.stats.extra["out_of_time"]
    assert stage in {s.value for s in Stage} and stage in plan.message
    assert plan.cost == pytest.approx(optimal_steps(sc.displacements).cost)


@pytest.mark.parametrize("layout", ["scatter", "lines"])
def test_certificate_sweep_finds_every_overlap_all_pairs_finds(layout, monkeypatch):
    import planner.certificate.pairs as cm  # where the sweep reads it

    rng = np.random.default_rng(11)
    n = 400
    if layout == "scatter":
        starts = rng.uniform(0, 60, (n, 2))
    else:  # rows of robots sharing a coordinate across the heading
        starts = np.stack([rng.uniform(0, 60, n), np.round(rng.uniform(0, 8, n))], axis=1)
    radii = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.1, 0.8, n))
    speeds = rng.uniform(-1, 1, (3, n))
    ctl = Controls([0.0, np.pi / 2, 2.2], [2.0, 1.5, 3.0], speeds)
    sc = Scenario.from_arrays(starts, starts + ctl.displacement(), radii=radii)
    monkeypatch.setattr(cm, "_ALL_PAIRS_UP_TO", 10 ** 6)
    full = certify(sc, ctl)
    monkeypatch.setattr(cm, "_ALL_PAIRS_UP_TO", 10)
    swept = certify(sc, ctl)
    assert not full.ok and full.min_clearance < 0
    assert sorted(swept.violations) == sorted(full.violations)
    assert swept.min_clearance == full.min_clearance


def test_certificate_skips_nothing_for_point_robots_that_meet_a_disk():
    # 600 point robots (the sweep's size), one of them through a disk obstacle
    n = 600
    starts = np.stack([np.arange(n) * 1.0, np.zeros(n)], axis=1)
    goals = starts + [0.0, 4.0]
    sc = Scenario.from_arrays(starts, goals, radii=0.0, obstacles=[DiskObstacle([7.0, 2.0], 0.5)])
    cert = certify(sc, Controls([np.pi / 2], [4.0], np.ones((1, n))))
    assert not cert.ok and "robots[7]" in cert.violations[0]
    assert certify(sc, Controls([np.pi / 2], [4.0], np.ones((1, n))), tol=1e-9).min_clearance < 0


def test_control_rows_from_the_compact_profile_match_the_dense_speeds():
    rng = np.random.default_rng(5)
    for _ in range(30):
        p = optimal_steps(rng.normal(size=(40, 2)))
        # V written out from the compact profile, the plain way
        V = np.where(np.arange(p.eta)[None, :] > p.speed_kink[:, None],
                     p.speed_level[:, None], -p.speed_level[:, None])
        kink = np.flatnonzero(p.speed_kink >= 0)
        V[kink, p.speed_kink[kink]] += p.speed_bump[kink]
        steps = rng.integers(0, p.eta, size=9)  # repeats allowed, as in a schedule
        np.testing.assert_array_equal(p.step_speeds(steps), V[:, steps].T)
        robots = rng.integers(0, 40, size=6)
        np.testing.assert_array_equal(p.step_speeds(steps, robots), V[robots][:, steps].T)
        # a whole table reaches the goals
        table = Controls.from_schedule(p, in_order_schedule(p))
        np.testing.assert_allclose(table.displacement(), -p.displacements, atol=1e-9)


def test_building_the_space_and_the_fallback_stop_at_a_past_deadline():
    from planner.coordination.collision import candidate_pairs as pairs_of
    from planner.fallback.waypoints import plan_through_waypoints

    sc, steps = crowded(8)
    A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
    pairs = pairs_of(sc, sc.starts, A, steps.durations)
    with pytest.raises(DeadlineExceeded) as err:
        CoordinationSpace(sc, steps, pairs.robot_pairs, pairs.disk_pairs, pairs.polygon_pairs,
                          pairs.method, deadline=past())
    assert err.value.stage is Stage.COORDINATION_SPACE
    found = plan_through_waypoints(sc, solve_optimal, time_limit=-1.0, seed=0,
                                   optimal_cost=steps.cost)
    assert not found.found and found.legs_searched == 0


def test_certificate_disk_band_finds_what_all_robots_find(monkeypatch):
    import planner.certificate.pairs as cm  # where the sweep reads it

    rng = np.random.default_rng(12)
    n = 300
    starts = rng.uniform(0, 40, (n, 2))
    speeds = rng.uniform(-1, 1, (3, n))
    ctl = Controls([0.4, 2.0, 4.0], [2.0, 1.5, 3.0], speeds)
    disks = [DiskObstacle(c, r) for c, r in zip(rng.uniform(0, 40, (12, 2)), rng.uniform(0.3, 2, 12))]
    sc = Scenario.from_arrays(starts, starts + ctl.displacement(), radii=rng.uniform(0, 0.4, n),
                              obstacles=disks)
    full = certify(sc, ctl)
    monkeypatch.setattr(cm, "_ALL_PAIRS_UP_TO", 10)
    banded = certify(sc, ctl)
    disk_lines = sorted(v for v in full.violations if "(disk)" in v)
    assert disk_lines and disk_lines == sorted(v for v in banded.violations if "(disk)" in v)
    assert banded.min_clearance == full.min_clearance


def test_the_fallback_stage_stops_at_a_past_deadline():
    # The roadmap (built lazily, a tile at a time, by the searches) is the
    # fallback stage's construction: a past deadline stops it, naming it, and
    # the stage reports that instead of overrunning (n = 1e4 took 8 s on 3).
    from planner.fallback.driver import plan_fallback
    from planner.fallback.roadmap import Roadmap

    sc, _ = crowded(8)
    with pytest.raises(DeadlineExceeded) as err:
        Roadmap(sc, deadline=past())
    assert err.value.stage is Stage.ROADMAP
    roadmap = Roadmap(sc)
    roadmap.deadline = past()
    with pytest.raises(DeadlineExceeded) as err:  # the first tile a search builds
        for i in range(sc.n_robots):
            roadmap.shortest_path(i, parked=np.arange(0, 2 * sc.n_robots, 2))
    assert err.value.stage is Stage.ROADMAP
    failed = solve_optimal(sc, time_limit=0.5)
    res = plan_fallback(sc, failed, deadline=past(), seed=0)
    assert res.plan is None and "timed out in the roadmap" in res.message


def _point_swarm(n=1500, rows=4, seed=3):
    """n point robots (more than the certificate's all-pairs size) and a
    random straight table; goals where the table takes them."""
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 50, (n, 2))
    ctl = Controls(rng.uniform(0, np.pi, rows), rng.uniform(0.5, 2.0, rows),
                   rng.uniform(-1, 1, (rows, n)))
    return Scenario.from_arrays(starts, starts + ctl.displacement()), ctl


def test_point_swarm_end_positions_agree_with_the_row_by_row_certificate(monkeypatch):
    import planner.certificate.driver as cm  # where certify reads it

    sc, ctl = _point_swarm()
    fast = certify(sc, ctl)
    with pytest.raises(DeadlineExceeded) as exc:  # the shortcut looks at the clock too
        certify(sc, ctl, deadline=past())
    assert exc.value.stage is Stage.CERTIFICATE
    monkeypatch.setattr(cm, "_rows_checked", lambda local, turn_rates: True)
    rows = certify(sc, ctl)
    assert fast.ok and rows.ok
    assert fast.goal_error == pytest.approx(rows.goal_error, abs=1e-12)
    # a goal missed by 1e-6 (far above the tolerance): both name that robot
    goals = sc.goals.copy()
    goals[777] += [0.0, 1e-6]
    missed = Scenario.from_arrays(sc.starts, goals)
    monkeypatch.undo()
    fast = certify(missed, ctl)
    monkeypatch.setattr(cm, "_rows_checked", lambda local, turn_rates: True)
    assert not fast.ok and fast.violations == certify(missed, ctl).violations
    assert fast.violations[0].startswith("robots[777] (r778) ends 1e-06 from its goal")


def test_point_swarm_table_errors_are_all_still_reported():
    sc, ctl = _point_swarm()
    speeds = np.array(ctl.speeds)
    speeds[1, 5] = 1.5
    speeds[3, 17] = np.nan
    speeds[3, 900] = -np.inf
    cert = certify(sc, Controls(ctl.headings, ctl.durations, speeds))
    assert cert.violations == (
        "row 3: heading, duration or a speed is not finite",
        "row 1: robots[5] (r6) has speed 1.5, |v| must be <= 1",
        "row 3: robots[17] (r18) has speed nan, |v| must be <= 1",
        "row 3: robots[900] (r901) has speed -inf, |v| must be <= 1")
    # rows long enough to overflow float64: refused, naming the row (the
    # bound that spares the per-row finiteness check does not hold here)
    durations = np.array(ctl.durations)
    durations[1:3] = 1.5e308
    cert = certify(sc, Controls(ctl.headings, durations, ctl.speeds))
    assert cert.violations == ("row 2: positions overflow float64 (duration 1.5e+308)",)


def test_disk_robots_in_a_large_team_still_collide():
    # the point-robot shortcut must not hide a pair of disk robots that meet
    sc, ctl = _point_swarm()
    radii = np.zeros(sc.n_robots)
    starts = sc.starts.copy()
    starts[10] = starts[11] + [0.05, 0.0]  # two robots 0.05 apart, radius 0.1 each
    radii[[10, 11]] = 0.1
    goals = starts + ctl.displacement()
    cert = certify(Scenario.from_arrays(starts, goals, radii=radii), ctl)
    assert not cert.ok and "robots[10] (r11) and robots[11] (r12) overlap" in cert.violations[0]


def test_control_rows_keep_signed_zeros_and_huge_levels_across_blocks(monkeypatch):
    import planner.control.steps as steps_module

    rng = np.random.default_rng(9)
    z = rng.normal(size=(40, 2))
    z[[3, 30]] = 0.0  # robots that do not move: level 0
    for bounds in (None, np.full(40, 1e308)):  # 1e308: 2 level overflows float64
        with np.errstate(over="ignore"):  # (and so do the hull robots' bumps, 2 b)
            p = optimal_steps(z, bounds)
        V = np.where(np.arange(p.eta)[None, :] > p.speed_kink[:, None],
                     p.speed_level[:, None], -p.speed_level[:, None])
        kink = np.flatnonzero(p.speed_kink >= 0)
        V[kink, p.speed_kink[kink]] += p.speed_bump[kink]
        for block in (1 << 17, 7):  # one block, and blocks of 7 // eta robots
            monkeypatch.setattr(steps_module, "_TABLE_BLOCK", block)
            got = p.step_speeds(np.arange(p.eta))
            np.testing.assert_array_equal(got, V.T)
            assert (np.signbit(got) == np.signbit(V.T)).all()
