"""The exact certificate against brute force, and the collisions it must catch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Controls, DiskObstacle, PolygonObstacle, Scenario, Workspace
from planner.certificate import Certificate, certify

coord = st.floats(-5, 5, allow_nan=False)
speed = st.floats(-1, 1, allow_nan=False)


def _sampled_positions(starts, controls, samples_per_row=2001):
    """Dense samples of every robot's position, row by row."""
    pos = np.array(starts, dtype=float)
    out = []
    for h, T, s in zip(controls.headings, controls.durations, controls.speeds):
        u = np.array([np.cos(h), np.sin(h)])
        t = np.linspace(0.0, T, samples_per_row)
        out.append(pos[None] + t[:, None, None] * s[None, :, None] * u[None, None, :])
        pos = out[-1][-1]
    return np.concatenate(out), pos


def _extent(starts, goals, radius=0.0):
    """The documented extent of a scene: the diagonal of the box around the
    robot disks at start and goal (1 for one point robot that does not move)."""
    pts = np.concatenate([np.reshape(starts, (-1, 2)), np.reshape(goals, (-1, 2))])
    return float(np.hypot(*(np.ptp(pts, axis=0) + 2 * radius))) or 1.0


@settings(max_examples=60, deadline=None)
@given(a=st.tuples(coord, coord), b=st.tuples(coord, coord),
       s=st.tuples(speed, speed), h=st.floats(0, np.pi), T=st.floats(0, 4))
def test_pair_distance_matches_dense_sampling(a, b, s, h, T):
    ctl = Controls([h], [T], [list(s)])
    starts = np.array([a, b])
    samples, end = _sampled_positions(starts, ctl)
    sc = Scenario.from_arrays(starts, end, radii=0.0)
    cert = certify(sc, ctl)
    sampled_min = np.min(np.hypot(*(samples[:, 0] - samples[:, 1]).T))
    step = abs(s[0] - s[1]) * T / 2000
    assert cert.min_clearance <= sampled_min + 1e-9  # exact is never above a sample
    assert cert.min_clearance >= sampled_min - step - 1e-9  # and not far below
    assert cert.goal_error <= 1e-9


@settings(max_examples=40, deadline=None)
@given(a=st.tuples(coord, coord), c=st.tuples(coord, coord), sp=speed,
       h=st.floats(0, np.pi), T=st.floats(0, 4), R=st.floats(0.1, 2))
def test_disk_obstacle_distance_matches_dense_sampling(a, c, sp, h, T, R):
    ctl = Controls([h], [T], [[sp]])
    samples, end = _sampled_positions([a], ctl)
    sc = Scenario.from_arrays([a], end, obstacles=[DiskObstacle(c, R)])
    cert = certify(sc, ctl)
    sampled = np.min(np.hypot(*(samples[:, 0] - np.array(c)).T)) - R
    assert cert.min_clearance <= sampled + 1e-9
    assert cert.min_clearance >= sampled - abs(sp) * T / 2000 - 1e-9
    # Tolerances are relative to the scene's extent, not to its coordinates;
    # the goal check also allows the float64 rounding of the goal itself
    # (a few spacings at its absolute size).
    tol = 1e-9 * _extent([a], end)
    rounding = 4.0 * float(np.spacing(np.abs(np.concatenate([[a], end])).max()))
    assert cert.ok == (cert.min_clearance >= -tol and cert.goal_error <= tol + rounding)


def test_collision_strictly_inside_a_row_is_caught():
    # Two robots cross head-on; start and end of the row are far apart.
    sc = Scenario.from_arrays([[0, 0], [4, 0]], [[4, 0], [0, 0]], radii=0.5)
    ctl = Controls([0.0], [4.0], [[1.0, -1.0]])
    cert = certify(sc, ctl)
    assert not cert.ok
    assert "row 0" in cert.violations[0]
    assert "robots[0] (r1) and robots[1] (r2)" in cert.violations[0]
    assert cert.min_clearance == pytest.approx(-1.0)
    assert cert.goal_error == pytest.approx(0.0, abs=1e-12)


def test_parallel_robots_at_same_speed_keep_their_gap():
    sc = Scenario.from_arrays([[0, 0], [1, 0]], [[0, 3], [1, 3]], radii=0.5)
    cert = certify(sc, Controls([np.pi / 2], [3.0], [[1.0, 1.0]]))
    assert cert.ok, cert.violations
    assert cert.min_clearance == pytest.approx(0.0, abs=1e-12)  # touching is allowed


def test_disk_obstacle_mid_row():
    sc = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.1, obstacles=[DiskObstacle([2, 0.3], 0.25)])
    cert = certify(sc, Controls([0.0], [4.0], [[1.0]]))
    assert not cert.ok
    assert "obstacles[0] (disk)" in cert.violations[0]
    assert cert.min_clearance == pytest.approx(0.3 - 0.35)


def test_polygon_edge_crossed_mid_row():
    # A thin triangle whose tip pokes down across the path; both ends are clear.
    tri = PolygonObstacle([[1.9, 1.0], [2.1, 1.0], [2.0, -0.05]])
    sc = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.0, obstacles=[tri])
    cert = certify(sc, Controls([0.0], [4.0], [[1.0]]))
    assert not cert.ok
    assert "obstacles[0] (polygon)" in cert.violations[0]
    # With a disk robot the same polygon is hit even though it stays above the path.
    tri2 = PolygonObstacle([[1.9, 1.0], [2.1, 1.0], [2.0, 0.05]])
    sc2 = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.1, obstacles=[tri2])
    cert2 = certify(sc2, Controls([0.0], [4.0], [[1.0]]))
    assert not cert2.ok
    assert cert2.min_clearance == pytest.approx(0.05 - 0.1)


def test_point_robot_sliding_along_polygon_edge_is_touching():
    square = PolygonObstacle([[0, 0], [1, 0], [1, 1], [0, 1]])
    sc = Scenario.from_arrays([[-1, 0]], [[2, 0]], radii=0.0, obstacles=[square])
    cert = certify(sc, Controls([0.0], [3.0], [[1.0]]))
    assert cert.ok, cert.violations
    # ... but a robot that stays inside the polygon is not.
    sc_in = Scenario.from_arrays([[0.5, 0.5]], [[0.5, 0.5]], radii=0.0, obstacles=[square])
    assert not certify(sc_in, Controls([0.0], [1.0], [[0.0]])).ok


def test_workspace_exit_is_caught_at_the_row_end():
    ws = Workspace(0, 0, 5, 5)
    sc = Scenario.from_arrays([[1, 1]], [[1, 1]], radii=0.5, workspace=ws)
    # Out to x = 5.2 and back: the turning point is a row boundary.
    ctl = Controls([0.0, np.pi], [4.2, 4.2], [[1.0], [1.0]])
    cert = certify(sc, ctl)
    assert not cert.ok
    assert "leaves the workspace" in cert.violations[0]
    assert "row 0" in cert.violations[0]
    assert cert.min_clearance == pytest.approx(-0.7)
    assert cert.goal_error == pytest.approx(0.0, abs=1e-12)


def test_speed_duration_and_goal_violations():
    sc = Scenario.from_arrays([[0, 0]], [[1, 0]])
    over = certify(sc, Controls([0.0], [0.5], [[2.0]]))
    assert not over.ok and "speed" in over.violations[0]
    neg = certify(sc, Controls([0.0, 0.0], [2.0, -1.0], [[1.0], [1.0]]))
    assert not neg.ok and "negative duration" in neg.violations[0]
    short = certify(sc, Controls([0.0], [0.5], [[1.0]]))
    assert not short.ok and "from its goal" in short.violations[0]
    assert short.goal_error == pytest.approx(0.5)
    nan = certify(sc, Controls([np.nan], [1.0], [[1.0]]))
    assert not nan.ok and "not finite" in nan.violations[0]


def test_shape_mismatch_is_a_violation_not_a_crash():
    sc = Scenario.from_arrays([[0, 0], [5, 5]], [[1, 0], [6, 5]])
    cert = certify(sc, Controls([0.0], [1.0], [[1.0, 1.0, 1.0]]))
    assert not cert.ok and "3 robots" not in cert.violations[0] and "2 robots" in cert.violations[0]


def test_empty_table_checks_the_start_configuration():
    sc = Scenario.from_arrays([[0, 0], [0.5, 0]], [[0, 0], [0.5, 0]], radii=0.5)
    cert = certify(sc, Controls(np.zeros(0), np.zeros(0), np.zeros((0, 2))))
    assert not cert.ok
    ok = certify(Scenario.from_arrays([[0, 0]], [[0, 0]]), Controls.concatenate([]))
    assert ok.ok and ok.goal_error == 0.0


def test_certificate_is_frozen_and_truthy():
    sc = Scenario.from_arrays([[0, 0]], [[1, 0]])
    cert = certify(sc, Controls([0.0], [1.0], [[1.0]]))
    assert isinstance(cert, Certificate) and bool(cert)
    with pytest.raises(AttributeError):
        cert.ok = False  # type: ignore[misc]


def test_many_violations_are_capped_and_counted():
    n = 40
    starts = np.zeros((n, 2))
    sc = Scenario.from_arrays(starts, starts, radii=0.1)
    cert = certify(sc, Controls([0.0], [0.0], [np.zeros(n)]))
    assert not cert.ok
    assert cert.violations[-1].startswith("... and ")


# --- planner.testing: the helpers users call in their own tests -------------

import dataclasses  # noqa: E402

from planner import Piece, Status, load_scenario, solve  # noqa: E402
from planner import testing as pt  # noqa: E402

from conftest import SCENARIOS_DIR, in_order_plan, work_limits  # noqa: E402


@pytest.fixture(scope="module")
def fig6():
    return in_order_plan(SCENARIOS_DIR / "fig6.yaml")  # collides with the obstacle


@pytest.fixture(scope="module")
def fig1():
    return solve(load_scenario(SCENARIOS_DIR / "fig1.yaml"))


def test_testing_helpers_accept_a_good_plan(fig1):
    assert fig1.status is Status.OPTIMAL
    cert = pt.assert_certified(fig1)
    assert cert.ok and cert.min_clearance > 0
    pt.assert_reaches_goals(fig1)
    pt.assert_valid_schedule(fig1)
    assert pt.certify is certify


def test_assert_certified_lists_the_violations(fig6):
    with pytest.raises(AssertionError, match=r"fails the certificate:\n  row 0: robots\[0\] \(r1\) overlaps"):
        pt.assert_certified(fig6)


def test_assert_reaches_goals_catches_a_short_table(fig1):
    short = dataclasses.replace(fig1, controls=Controls(fig1.controls.headings[:-1],
                                                        fig1.controls.durations[:-1],
                                                        fig1.controls.speeds[:-1]))
    with pytest.raises(AssertionError, match="miss their goals"):
        pt.assert_reaches_goals(short)
    with pytest.raises(TypeError):
        pt.assert_reaches_goals("not a plan")


def test_assert_valid_schedule_catches_each_defect(fig1):
    T = fig1.steps.durations
    split = (Piece(0, T[0] / 3), Piece(1, T[1]), Piece(0, 2 * T[0] / 3), Piece(2, T[2]))
    ok = dataclasses.replace(fig1, schedule=split,
                             controls=Controls.from_schedule(fig1.steps, split))
    pt.assert_valid_schedule(ok)  # pieces of a step may be split and interleaved
    pt.assert_reaches_goals(ok)
    cases = {
        "is not in": (Piece(0, T[0]), Piece(1, T[1]), Piece(7, T[2])),
        "is negative": (Piece(0, T[0] + 1), Piece(0, -1.0), Piece(1, T[1]), Piece(2, T[2])),
        "pieces sum to": (Piece(0, T[0]), Piece(1, T[1])),
    }
    for needle, schedule in cases.items():
        with pytest.raises(AssertionError, match=needle):
            pt.assert_valid_schedule(dataclasses.replace(fig1, schedule=schedule))
    wrong_rows = dataclasses.replace(fig1, schedule=tuple(reversed(fig1.schedule)))
    with pytest.raises(AssertionError, match=r"controls\[0\] does not apply schedule\[0\]"):
        pt.assert_valid_schedule(wrong_rows)


@pytest.mark.slow
def test_solve_of_every_shipped_scenario_is_consistent():
    from conftest import SHIPPED

    for path in SHIPPED:
        plan = solve(load_scenario(path), **work_limits())
        pt.assert_valid_schedule(plan)
        pt.assert_reaches_goals(plan)
        cert = certify(plan.scenario, plan.controls)
        assert cert.ok == plan.success, (path.stem, cert.violations)
        assert np.all(np.abs(plan.controls.speeds) <= plan.scenario.max_speeds * (1 + 1e-12))


def test_large_team_broad_phase_agrees_with_all_pairs(monkeypatch):
    import planner.certificate as cm
    import planner.certificate.pairs as pairs  # where the sweep reads it

    rng = np.random.default_rng(0)
    n = 300
    starts = rng.uniform(0, 150, (n, 2))
    speeds = rng.uniform(-1, 1, (2, n))
    ctl = Controls([0.3, 2.0], [1.5, 2.5], speeds)
    goals = starts + ctl.displacement()
    sc = Scenario.from_arrays(starts, goals, radii=0.6)
    full = certify(sc, ctl)
    monkeypatch.setattr(pairs, "_ALL_PAIRS_UP_TO", 10)
    broad = certify(sc, ctl)
    assert 0 < len(full.violations) < cm.MAX_VIOLATIONS  # some pairs collide
    assert sorted(broad.violations) == sorted(full.violations)
    assert broad.min_clearance == full.min_clearance


@settings(max_examples=40, deadline=None)
@given(a=st.tuples(coord, coord), sp=speed, h=st.floats(0, np.pi), T=st.floats(0, 4),
       c=st.tuples(coord, coord), size=st.floats(0.2, 2), r=st.floats(0, 0.5))
def test_polygon_clearance_matches_dense_sampling(a, sp, h, T, c, size, r):
    import shapely

    tri = np.array(c) + size * np.array([[0.0, 0.0], [1.0, 0.2], [0.3, 1.0]])
    ctl = Controls([h], [T], [[sp]])
    samples, end = _sampled_positions([a], ctl)
    poly = shapely.Polygon(tri)
    d = shapely.distance(poly, shapely.points(samples[:, 0]))
    sc = Scenario.from_arrays([a], end, radii=r, obstacles=[PolygonObstacle(tri)])
    cert = certify(sc, ctl)
    if d.min() > 0:  # clear of the polygon: exact distance minus radius
        assert cert.min_clearance <= d.min() - r + 1e-9
        assert cert.min_clearance >= d.min() - r - abs(sp) * T / 2000 - 1e-9
    step = abs(sp) * T / 2000
    if d.min() - r > step + 1e-9:  # clearly clear at every sample and between them
        assert cert.ok, cert.violations
    if d.min() - r < -1e-6 or shapely.contains(poly.buffer(-1e-6), shapely.points(samples[:, 0])).any():
        assert not cert.ok  # clearly overlapping (disk robot) or inside (point robot)


def test_disk_checks_agree_with_brute_force_on_many_disks_and_still_robots():
    """The vectorized disk check (all pairs, or a k-d tree when many) and the
    rule that still robots are checked only in the first row find exactly
    the overlaps a brute-force check of every robot, disk and sampled time
    finds, naming the right robot and obstacle."""
    from planner.control.plan import Controls
    from planner.problem.scenario import DiskObstacle, Scenario

    rng = np.random.default_rng(4)
    n, m, rows = 40, 120, 6
    starts = np.stack(np.meshgrid(np.arange(8.0), np.arange(5.0)), -1).reshape(-1, 2) * 3.0
    centres = rng.uniform(-2, 26, (m, 2))
    disks = [DiskObstacle(c, 0.2) for c in centres]
    heads = rng.uniform(0, np.pi, rows)
    durs = np.full(rows, 0.5)
    speeds = rng.uniform(-1, 1, (rows, n)) * (rng.uniform(size=(rows, n)) < 0.3)
    pos = [starts]
    for k in range(rows):
        u = np.array([np.cos(heads[k]), np.sin(heads[k])])
        pos.append(pos[-1] + np.outer(speeds[k] * durs[k], u))
    sc = Scenario.from_arrays(starts, pos[-1], 0.1, disks)
    cert = certify(sc, Controls(heads, durs, speeds))
    expected = set()
    for k in range(rows):
        for t in np.linspace(0, 1, 201):
            x = pos[k] + t * (pos[k + 1] - pos[k])
            d = np.hypot(*(x[:, None] - centres[None]).transpose(2, 0, 1)) - 0.3
            for i, o in zip(*np.nonzero(d < -1e-6)):
                expected.add((i, o))
    got = set()
    for v in cert.violations:
        i = int(v.split("robots[")[1].split("]")[0])
        o = int(v.split("obstacles[")[1].split("]")[0])
        got.add((i, o))
    assert 0 < len(expected) < 40  # all spelled out (at most 50 are)
    assert expected <= got
    assert cert.ok is False
