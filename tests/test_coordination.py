"""The coordination space: linear map, regions, exact first contact along legs."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from planner.coordination.space import CoordinationSpace, EllipticRegion
from planner.errors import InputError
from planner.problem.scenario import DiskObstacle, PolygonObstacle, Scenario


def random_scenario(rng, n=4, n_disks=2, n_polys=2, workspace=True):
    starts = rng.uniform(-3, 3, (n, 2))
    goals = rng.uniform(-3, 3, (n, 2))
    obstacles = [DiskObstacle(rng.uniform(-3, 3, 2), rng.uniform(0.2, 0.8)) for _ in range(n_disks)]
    for _ in range(n_polys):
        c = rng.uniform(-3, 3, 2)
        m = int(rng.integers(3, 7))
        ang = np.sort(rng.uniform(0, 2 * np.pi, m))
        rad = rng.uniform(0.2, 1.0, m)  # star-shaped, often non-convex
        obstacles.append(PolygonObstacle(c + np.c_[rad * np.cos(ang), rad * np.sin(ang)]))
    ws = (-4.5, -4.5, 4.5, 4.5) if workspace else None
    return Scenario.from_arrays(starts, goals, rng.uniform(0.0, 0.4, n), obstacles, ws)


def sampled_first_hit(space, tau, axis, sign, length, k=4001):
    s = np.linspace(0.0, length, k)
    pts = tau + sign * s[:, None] * np.eye(space.eta)[axis]
    hit = np.any([r.contains(pts) for r in space.regions], axis=0) if space.regions else np.zeros(k, bool)
    idx = np.flatnonzero(hit)
    return s[idx[0]] if len(idx) else np.inf


def test_positions_map_start_to_goal():
    rng = np.random.default_rng(1)
    sc = random_scenario(rng, n=6)
    space = CoordinationSpace.from_plan(sc)
    np.testing.assert_allclose(space.positions(np.zeros(space.eta)), sc.starts)
    np.testing.assert_allclose(space.positions(space.bounds), sc.goals, atol=1e-9)
    taus = rng.uniform(0, 1, (3, 5, space.eta)) * space.bounds
    assert space.positions(taus).shape == (3, 5, 6, 2)


def test_elliptic_region_is_pair_distance():
    rng = np.random.default_rng(2)
    sc = random_scenario(rng, n=5, n_disks=0, n_polys=0, workspace=False)
    space = CoordinationSpace.from_plan(sc, prune="none")
    taus = rng.uniform(0, 1, (200, space.eta)) * space.bounds
    x = space.positions(taus)
    for reg in space.regions:
        assert isinstance(reg, EllipticRegion)
        d = np.linalg.norm(x[:, reg.i] - x[:, reg.k], axis=1)
        np.testing.assert_array_equal(reg.contains(taus), d < sc.radii[reg.i] + sc.radii[reg.k])


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_first_contact_matches_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    sc = random_scenario(rng)
    space = CoordinationSpace.from_plan(sc, prune="none")
    for _ in range(60):
        tau = rng.uniform(0, 1, space.eta) * space.bounds
        axis = int(rng.integers(space.eta))
        sign = int(rng.choice([-1, 1]))
        length = float(rng.uniform(0, 2))
        exact = space.first_contact(tau, axis, sign).distance
        sampled = sampled_first_hit(space, tau, axis, sign, length)
        step = length / 4000
        if np.isinf(sampled):
            # Sampling can miss a graze thinner than its step, never a real overlap.
            assert exact >= length - step or not space.leg_is_free(tau, axis, sign * length)
        else:
            assert exact <= sampled + 1e-12
            assert sampled - exact <= step + 1e-9
        assert space.leg_is_free(tau, axis, sign * length) == (exact >= length)


@pytest.mark.parametrize("seed", range(3))
def test_pruning_methods_agree(seed):
    rng = np.random.default_rng(100 + seed)
    sc = random_scenario(rng, n=8, n_disks=3, n_polys=3)
    spaces = [CoordinationSpace.from_plan(sc, prune=p) for p in ("none", "numpy", "fcl")]
    assert spaces[1].n_regions <= spaces[0].n_regions
    assert spaces[2].n_regions <= spaces[0].n_regions
    for _ in range(100):
        tau = rng.uniform(0, 1, spaces[0].eta) * spaces[0].bounds
        axis = int(rng.integers(spaces[0].eta))
        d = [s.first_contact(tau, axis).distance for s in spaces]
        assert d[0] == d[1] == d[2]
        assert len({s.is_free(tau) for s in spaces}) == 1


def test_touching_is_allowed_and_overlap_is_not():
    # Two robots sliding past each other at exactly touching distance.
    sc = Scenario.from_arrays([[0, 0], [0, 1]], [[2, 0], [2, 1]], radii=0.5)
    space = CoordinationSpace.from_plan(sc)
    assert space.eta == 1
    assert space.leg_is_free([0.0], 0, space.bounds[0])
    sc2 = Scenario.from_arrays([[0, 0], [4, 0.5]], [[4, 0], [0, 0.5]], radii=0.5)
    space2 = CoordinationSpace.from_plan(sc2)
    assert not space2.leg_is_free(np.zeros(space2.eta), 0, space2.bounds[0])


def test_polygon_containment_and_point_robots():
    square = PolygonObstacle([[1, -1], [3, -1], [3, 1], [1, 1]])
    # A point robot passing straight through the square.
    sc = Scenario.from_arrays([[0, 0]], [[4, 0]], radii=0.0, obstacles=[square])
    space = CoordinationSpace.from_plan(sc)
    hit = space.first_contact([0.0], 0)
    assert hit.region is not None and hit.region.kind == "polygon"
    assert abs(hit.distance - 1.0) < 1e-6
    # Starting strictly inside, far from every edge.
    big = PolygonObstacle([[-5, -5], [5, -5], [5, 5], [-5, 5]])
    sc2 = Scenario.from_arrays([[0, 0]], [[1, 0]], radii=0.1, obstacles=[big])
    assert not CoordinationSpace.from_plan(sc2).is_free([0.0])


def test_walls_are_half_spaces():
    sc = Scenario.from_arrays([[0, 0]], [[3, 0]], radii=0.5, workspace=(-1, -1, 3, 1))
    space = CoordinationSpace.from_plan(sc)
    c = space.first_contact([0.0], 0)
    assert c.region.kind == "wall" and c.region.wall == "xmax"
    assert abs(c.distance - 2.5) < 1e-12
    assert not space.is_free(space.bounds)


def test_arrays_are_read_only_and_inputs_checked():
    sc = random_scenario(np.random.default_rng(5))
    space = CoordinationSpace.from_plan(sc)
    for arr in (space.bounds, space.offsets, space.maps):
        with pytest.raises(ValueError):
            arr[...] = 0
    with pytest.raises(InputError, match="tau"):
        space.is_free(np.zeros(space.eta + 1))
    with pytest.raises(InputError, match="axis"):
        space.leg_is_free(np.zeros(space.eta), space.eta, 1.0)
    with pytest.raises(InputError, match="prune"):
        CoordinationSpace.from_plan(sc, prune="magic")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6))
def test_leg_split_is_consistent(seed):
    # A leg is free iff both of its halves are.
    rng = np.random.default_rng(seed)
    sc = random_scenario(rng, n=3, n_disks=1, n_polys=1)
    space = CoordinationSpace.from_plan(sc)
    tau = rng.uniform(0, 1, space.eta) * space.bounds
    axis = int(rng.integers(space.eta))
    length = float(rng.uniform(0.01, 2))
    mid = tau.copy()
    mid[axis] += length / 2
    whole = space.leg_is_free(tau, axis, length)
    halves = space.leg_is_free(tau, axis, length / 2) and space.leg_is_free(mid, axis, length / 2)
    if whole:
        assert halves
    elif halves:
        # Only possible when the contact is a touch exactly at the split point.
        assert abs(space.first_contact(tau, axis).distance - length / 2) < 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(3, 40))
def test_polygon_hull_matches_qhull(seed, m):
    from scipy.spatial import ConvexHull

    from planner.coordination.collision import convex_hull

    rng = np.random.default_rng(seed)
    pts = np.round(rng.normal(size=(m, 2)) * 4) / 2  # duplicates and collinear points
    try:
        ref = pts[ConvexHull(pts).vertices]
    except Exception:  # degenerate (all collinear): nothing to compare
        return
    got = convex_hull(pts)
    assert len(got) == len(ref)
    start = int(np.flatnonzero((got == ref[0]).all(axis=1))[0])
    np.testing.assert_array_equal(np.roll(got, -start, axis=0), ref)  # same corners, same ccw order
