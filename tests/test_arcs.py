"""The certificate's closed-form arc distances against dense sampling, and the
certificate on turning rows against densely sampled replays."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Controls, Scenario
from planner._arcs import (arc_min_along, arc_point_distance, arc_points,
                           arc_segment_distance, motion_arcs, row_chord)
from planner.certificate import certify
from planner.control.plan import heading_integral
from planner.control.replay import replay
from planner.problem.scenario import DiskObstacle, PolygonObstacle

num = st.floats(-5, 5, allow_nan=False, width=64)
SAMPLES = 20001


def dense(centre, r, theta0, sweep):
    return arc_points(centre[None], np.array([r]), np.array([theta0]), sweep,
                      np.linspace(0, 1, SAMPLES)[None, :])[0]


def slack(r, sweep):
    """Largest distance from an arc point to the nearest sample."""
    return r * abs(sweep) / (SAMPLES - 1) + 1e-12


arcs = st.tuples(num, num, st.floats(0, 4), st.floats(-7, 7), st.floats(-7, 7))


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(arcs, num, num)
def test_arc_point_distance_matches_dense_sampling(arc, px, py):
    cx, cy, r, th0, sw = arc
    pts = dense(np.array([cx, cy]), r, th0, sw)
    want = np.hypot(*(pts - [px, py]).T).min()
    got, lam = arc_point_distance(np.array([[cx, cy]]), np.array([r]), np.array([th0]), sw,
                                  np.array([px, py]))
    assert want - slack(r, sw) <= got[0] + 1e-9 and got[0] <= want + 1e-9
    at = arc_points(np.array([cx, cy]), np.array(r), th0, sw, lam[0])
    assert np.hypot(*(at - [px, py])) == pytest.approx(got[0], abs=1e-9)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(arcs, num, num, num, num)
def test_arc_segment_distance_matches_dense_sampling(arc, ax, ay, bx, by):
    cx, cy, r, th0, sw = arc
    pts = dense(np.array([cx, cy]), r, th0, sw)
    A, B = np.array([ax, ay]), np.array([bx, by])
    ab = B - A
    lam = np.clip((pts - A) @ ab / (ab @ ab), 0, 1) if ab @ ab > 0 else np.zeros(len(pts))
    want = np.hypot(*(pts - A - lam[:, None] * ab).T).min()  # dense arc to the exact segment
    got = arc_segment_distance(np.array([[cx, cy]]), np.array([r]), np.array([th0]), sw,
                               [ax, ay], [bx, by])[0]
    assert want - slack(r, sw) - 1e-9 <= got <= want + 1e-9


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(arcs, st.floats(-np.pi, np.pi))
def test_arc_extent_matches_dense_sampling(arc, angle):
    cx, cy, r, th0, sw = arc
    e = np.array([np.cos(angle), np.sin(angle)])
    want = (dense(np.array([cx, cy]), r, th0, sw) @ e).min()
    got = arc_min_along(np.array([[cx, cy]]), np.array([r]), np.array([th0]), sw, e)[0]
    assert want - slack(r, sw) - 1e-9 <= got <= want + 1e-9


@settings(max_examples=100, deadline=None)
@given(num, num, st.floats(-3, 3), num, st.floats(0.01, 3), st.floats(-4, 4).filter(lambda w: abs(w) > 1e-3))
def test_motion_arcs_trace_the_integrated_motion(ax, ay, c, h, T, w):
    centre, r, th0, sw = motion_arcs(np.array([[ax, ay]]), np.array([c]), h, w, T)
    for lam in (0.0, 0.3, 1.0):
        want = np.array([ax, ay]) + c * heading_integral(h, w, lam * T)
        np.testing.assert_allclose(arc_points(centre[0], r[0], th0[0], sw, lam), want, atol=1e-9)
    np.testing.assert_allclose(row_chord(h, w, T), heading_integral(h, w, T), atol=1e-12)


def sampled_clearance(sc, controls, k=20001):
    """Minimum gap over a dense replay: robot pairs, disks, polygons, walls."""
    tr = replay(controls, controls.total_time / k, starts=sc.starts)
    pos, r = tr.positions, sc.radii
    gaps = []
    n = sc.n_robots
    for i in range(n):
        for j in range(i + 1, n):
            gaps.append(np.hypot(*(pos[:, i] - pos[:, j]).T).min() - r[i] - r[j])
        for o in sc.obstacles:
            if isinstance(o, DiskObstacle):
                gaps.append(np.hypot(*(pos[:, i] - o.center).T).min() - r[i] - o.radius)
            else:
                poly = shapely.Polygon(o.vertices)
                pts = shapely.points(pos[:, i])
                d = shapely.distance(poly.exterior, pts)
                d = np.where(shapely.contains(poly, pts), -d, d)
                gaps.append(d.min() - r[i])
        ws = sc.workspace
        if ws is not None:
            gaps.append(min((pos[:, i, 0] - ws.xmin).min(), (ws.xmax - pos[:, i, 0]).min(),
                            (pos[:, i, 1] - ws.ymin).min(), (ws.ymax - pos[:, i, 1]).min()) - r[i])
    return min(gaps)


@pytest.mark.parametrize("seed", range(12))
def test_certificate_on_turning_rows_agrees_with_dense_replay(seed):
    rng = np.random.default_rng(seed)
    n = 3
    starts = rng.uniform(-2, 2, (n, 2))
    m = 3
    w = rng.uniform(-2, 2, m)
    w[1] = 0.0  # one straight row between two turning ones
    T = rng.uniform(0.2, 1.2, m)
    h0 = rng.uniform(0, np.pi)
    headings = [h0]
    for k in range(m - 1):
        headings.append(headings[-1] + w[k] * T[k])
    speeds = rng.uniform(-1, 1, (m, n))
    ctl = Controls(headings, T, speeds, w)
    goals = starts + ctl.displacement()
    obstacles = (DiskObstacle(rng.uniform(-2, 2, 2), 0.3),
                 PolygonObstacle(rng.uniform(-0.4, 0.4, 2) + rng.uniform(-2, 2, 2) + [[0, 0], [0.8, 0], [0.4, 0.7]]))
    sc = Scenario.from_arrays(starts, goals, radii=rng.uniform(0, 0.3, n), obstacles=obstacles,
                              workspace=[-6, -6, 6, 6])
    cert = certify(sc, ctl)
    want = sampled_clearance(sc, ctl)
    assert cert.goal_error < 1e-9
    # The exact minimum is at most the sampled one, and not far below it
    # (points between samples are within speed * dt of a sample). For
    # polygons the certificate reports a lower bound on the depth inside.
    assert cert.min_clearance <= want + 1e-9
    inside_poly = want < 0
    if not inside_poly:
        assert cert.min_clearance >= want - 1e-3
    assert cert.ok == (cert.min_clearance >= -1e-9 * sc.scale)
    if want < -1e-3:
        assert not cert.ok
    if want > 1e-3:
        assert cert.ok, cert.violations


def test_turning_rows_obey_the_field_limits():
    from planner.problem.scenario import FieldSettings

    sc = Scenario.from_arrays([[0, 0]], [[0, 0]], field=FieldSettings(1.0, 0.0))
    # rotate by 0.5 rad and back at the limit, robots still
    ok = Controls([0.0, 0.5], [0.5, 0.5], [[0.0], [0.0]], [1.0, -1.0])
    assert certify(sc, ok).ok
    fast = Controls([0.0, 0.5], [0.25, 0.25], [[0.0], [0.0]], [2.0, -2.0])
    assert any("turn rate" in v for v in certify(sc, fast).violations)
    jump = Controls([0.0, 0.7], [0.5, 0.5], [[0.0], [0.0]], [1.0, -1.0])
    assert any("heading jumps" in v for v in certify(sc, jump).violations)
    # u and -u are the same motion: continuing from heading pi is no jump
    flipped = Controls([0.0, 0.5 + np.pi], [0.5, 0.5], [[0.0], [0.0]], [1.0, -1.0])
    assert certify(sc, flipped).ok
    wrong_start = Controls([0.3], [0.5], [[0.0]], [1.0])
    assert any("initial heading" in v for v in certify(sc, wrong_start).violations)
