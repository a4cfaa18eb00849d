"""Properties of the optimal step plan (the paper's OPTIMALCONTROL, Fig. 2)."""

import dataclasses

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from planner import InputError, optimal_steps


def independent_perimeter(z: np.ndarray) -> float:
    """perim(conv{+-z_i}) by shapely; a segment's 'perimeter' is twice its length."""
    hull = shapely.MultiPoint(np.concatenate([z, -z])).convex_hull
    if hull.geom_type == "Polygon":
        return hull.exterior.length
    return 2.0 * hull.length  # LineString (segment) or Point (length 0)


def assert_plan_invariants(z, plan, rel=1e-9):
    z = np.asarray(z, dtype=float)
    scale = max(1.0, float(np.abs(z).max())) if z.size else 1.0
    # every robot reaches its goal, computed densely from V (not the compact form)
    if plan.eta:
        final = z + (plan.speeds * plan.durations) @ plan.directions
    else:
        final = z
    np.testing.assert_allclose(final, 0.0, atol=rel * scale)
    np.testing.assert_allclose(plan.final_offsets(), 0.0, atol=rel * scale)
    assert plan.speeds.shape == (len(z), plan.eta)
    assert np.all(np.abs(plan.speeds) <= 1.0 + 1e-12)
    assert np.all(plan.durations > 0)
    assert np.all(plan.headings >= 0.0) and np.all(plan.headings < np.pi)
    assert np.all(np.diff(plan.headings) > 0)
    assert plan.cost == pytest.approx(independent_perimeter(z) / 4, rel=1e-9, abs=1e-12 * scale)
    assert plan.cost <= plan.worst_case_bound * (1 + 1e-12) + 1e-300
    assert plan.cost >= plan.lower_bound * (1 - 1e-12)
    if plan.eta:
        # hull robots: z = sign * zeta, speeds +-1, and 2 eta hull vertices
        np.testing.assert_allclose(z[plan.hull_robots], plan.hull_signs[:, None] * plan.zeta)
        assert np.all(np.abs(plan.speeds[plan.hull_robots]) == 1.0)


def assert_hamiltonian(plan):
    """H(u) = 1 - sum |p_i . u_hat| has minimum 0 attained at every U_j (Lemma 6),
    and hull robots' speeds are -sign(p_i . u_hat(U_j)) (Lemma 1)."""
    if plan.eta == 0:
        return
    u = np.linspace(0.0, np.pi, 20001)
    h = plan.hamiltonian(u)
    assert h.min() >= -1e-9
    np.testing.assert_allclose(plan.hamiltonian(plan.headings), 0.0, atol=1e-9)
    p = plan.costates
    hull = plan.hull_robots
    dots = p[hull] @ plan.directions.T
    clear = np.abs(dots) > 1e-12  # sign is strict in exact arithmetic
    np.testing.assert_array_equal(plan.speeds[hull][clear], -np.sign(dots)[clear])
    # costates vanish off the hull
    off = np.setdiff1d(np.arange(plan.n_robots), hull)
    assert np.all(p[off] == 0.0)


# six decimals: realistic coordinates (GEOS, the independent reference, is
# not reliable on subnormal numbers); scale is tested separately below.
finite = st.floats(-100, 100, allow_nan=False, allow_infinity=False).map(lambda v: round(v, 6))


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(hnp.arrays(float, st.tuples(st.integers(1, 40), st.just(2)), elements=finite))
def test_random_displacements(z):
    plan = optimal_steps(z)
    assert_plan_invariants(z, plan)
    assert_hamiltonian(plan)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.int64, st.tuples(st.integers(1, 30), st.just(2)), elements=st.integers(-3, 3)))
def test_integer_grids_full_of_ties(z):
    z = z.astype(float)
    plan = optimal_steps(z)
    assert_plan_invariants(z, plan)
    assert_hamiltonian(plan)
    # every zeta is a strict vertex: no three consecutive hull vertices collinear
    if plan.eta >= 2:
        poly = np.concatenate([plan.zeta, -plan.zeta])
        a, b, c = np.roll(poly, 1, 0), poly, np.roll(poly, -1, 0)
        cross = (b - a)[:, 0] * (c - b)[:, 1] - (b - a)[:, 1] * (c - b)[:, 0]
        assert np.all(cross > 0)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10, 24, 100])
@pytest.mark.parametrize("r", [1e-9, 1.0, 1e9])
def test_regular_polygon_sec_IVB(n, r):
    i = np.arange(1, n + 1)
    z = r * np.stack([np.cos(i * np.pi / n - np.pi / 2), np.sin(i * np.pi / n - np.pi / 2)], axis=1)
    plan = optimal_steps(z)
    assert plan.eta == n
    assert plan.cost == pytest.approx(r * n * np.sin(np.pi / (2 * n)), rel=1e-12)
    assert plan.cost <= np.pi / 2 * r
    assert_plan_invariants(z, plan)
    assert_hamiltonian(plan)


def test_single_robot_moves_straight():
    plan = optimal_steps([[3.0, -4.0]])
    assert plan.eta == 1 and plan.cost == pytest.approx(5.0)
    assert plan.lower_bound == pytest.approx(5.0)
    np.testing.assert_allclose(plan.durations[0] * plan.speeds[0, 0] * plan.directions[0], [-3.0, 4.0])


def test_robot_already_at_goal_does_not_move():
    z = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 2.0]])
    plan = optimal_steps(z)
    np.testing.assert_array_equal(plan.speeds[1], 0.0)
    assert 1 not in plan.hull_robots
    assert_plan_invariants(z, plan)


def test_all_robots_at_goals_gives_empty_plan():
    plan = optimal_steps(np.zeros((4, 2)))
    assert plan.eta == 0 and plan.cost == 0.0
    assert plan.speeds.shape == (4, 0) and plan.durations.shape == (0,)
    assert plan.lower_bound == 0.0


def test_duplicate_displacements_share_speeds():
    z = np.array([[1.0, 2.0], [1.0, 2.0], [-1.0, -2.0], [2.0, -1.0], [0.1, 0.1]])
    plan = optimal_steps(z)
    np.testing.assert_allclose(plan.speeds[0], plan.speeds[1])
    np.testing.assert_allclose(plan.speeds[2], -plan.speeds[0])
    assert plan.eta == 2
    assert_plan_invariants(z, plan)


@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (1, 1), (-3, 1), (1, -1e-3)])
def test_collinear_displacements_make_one_step(direction):
    d = np.array(direction, dtype=float)
    z = np.array([[2.0], [-1.0], [0.5], [0.0], [-3.0]]) * d
    plan = optimal_steps(z)
    assert plan.eta == 1
    assert plan.cost == pytest.approx(3.0 * np.hypot(*d))
    assert_plan_invariants(z, plan)
    assert_hamiltonian(plan)


def test_points_on_hull_edges_make_no_steps():
    # square hull with points in the middle of its edges
    z = np.array([[1, 1], [1, -1], [1, 0], [0, 1], [0.5, 1], [1, 0.25]], dtype=float)
    plan = optimal_steps(z)
    assert plan.eta == 2
    assert set(plan.hull_robots.tolist()) == {0, 1}
    assert_plan_invariants(z, plan)


@pytest.mark.parametrize("scale", [1e-9, 1e-3, 1.0, 1e3, 1e9])
def test_scale_invariance(scale):
    rng = np.random.default_rng(7)
    z = rng.normal(size=(60, 2))
    base = optimal_steps(z)
    plan = optimal_steps(z * scale)
    assert plan.eta == base.eta
    np.testing.assert_allclose(plan.durations, base.durations * scale, rtol=1e-12)
    np.testing.assert_allclose(plan.headings, base.headings, atol=1e-12)
    np.testing.assert_allclose(plan.speeds, base.speeds, atol=1e-12)
    assert_plan_invariants(z * scale, plan)


@pytest.mark.slow
def test_large_uniform_disk_uses_filter_and_stays_exact():
    rng = np.random.default_rng(0)
    n = 200_000
    r, t = np.sqrt(rng.random(n)), rng.random(n) * 2 * np.pi
    z = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    plan = optimal_steps(z)
    assert plan.cost == pytest.approx(independent_perimeter(z) / 4, rel=1e-12)
    np.testing.assert_allclose(plan.final_offsets(), 0.0, atol=1e-12)
    sub = rng.choice(n, 500, replace=False)
    final = z[sub] + (plan.speeds_for(sub) * plan.durations) @ plan.directions
    np.testing.assert_allclose(final, 0.0, atol=1e-12)


def test_plan_is_immutable():
    plan = optimal_steps([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.durations = np.array([1.0])
    for arr in (plan.durations, plan.headings, plan.speeds, plan.zeta, plan.displacements):
        with pytest.raises(ValueError):
            arr[0] = 0.0


@pytest.mark.parametrize(
    "bad, match",
    [
        ([[0.0, 0.0], [np.nan, 1.0]], r"displacements\[1\]: not finite"),
        ([[0.0, 0.0], [1.0, 1.0], [np.inf, 1.0]], r"displacements\[2\]: not finite"),
        ([1.0, 2.0, 3.0], r"displacements: expected shape \(n, 2\)"),
        ([[1.0, 2.0, 3.0]], r"displacements: expected shape \(n, 2\)"),
        ([["a", "b"]], r"displacements: not an array of numbers"),
    ],
)
def test_bad_input_names_the_robot(bad, match):
    with pytest.raises(InputError, match=match):
        optimal_steps(bad)
    with pytest.raises(ValueError):  # InputError refines ValueError
        optimal_steps(bad)


@pytest.mark.parametrize("z", [[[0.0, 2.2e-309]], [[1e-300, 3e-300], [-2e-300, 1e-300]],
                               [[1e300, 1e300], [1e307, -1e307]]])
def test_extreme_magnitudes_are_rescaled_exactly(z):
    plan = optimal_steps(z)
    z = np.asarray(z)
    big = np.abs(z).max()
    assert plan.cost == pytest.approx(independent_perimeter(z / big) / 4 * big, rel=1e-12)
    np.testing.assert_allclose(plan.final_offsets() / big, 0.0, atol=1e-12)


def test_copies_of_hull_vertices_get_exact_unit_speeds():
    # the second and third robots copy the hull robot at (1.78, 3): speeds exactly -+1
    z = np.array([(0.0, 1.0), (1.7787686586380005, 3.0), (1.7787686586380005, 3.0),
                  (-1.7787686586380005, -3.0)])
    plan = optimal_steps(z)
    assert np.all(np.abs(plan.speeds) == 1.0)
    np.testing.assert_array_equal(plan.speeds[1], plan.speeds[2])
    np.testing.assert_array_equal(plan.speeds[3], -plan.speeds[1])


def test_near_copy_of_a_vertex_on_a_sliver_hull_arrives():
    """Met by the closed loop (tests/test_feedback.py): +-z_0 and +-z_3 are
    1e-12 |z| apart, so two hull edges pass 1e-17 from the origin, and z_2
    is z_0 up to rounding but falls just outside the hull. Scaled radially
    onto that edge it was given 0.987 of z_0's speed and stopped 1.25 % of
    |z| short; the nearest point of the edge is z_0 itself."""
    z = np.array([[-9.256971851513349e-08, -2.204350846196637e-05], [0.0, 0.0],
                  [-9.256971851535033e-08, -2.2043508461966316e-05],
                  [9.25697184808727e-08, 2.2043508461960895e-05]])
    plan = optimal_steps(z)
    assert plan.eta == 2
    np.testing.assert_allclose(plan.speeds[2], plan.speeds[0], atol=1e-12)
    big = 2.0**15  # exact: the same sliver at |z| ~ 1, where the invariants' tolerance is relative
    assert_plan_invariants(z * big, optimal_steps(z * big))


def test_a_horizontal_hull_edge_rounded_below_zero_keeps_headings_in_range():
    # A state the closed loop reached: robots on one horizontal line up to
    # rounding. The hull of +-z has two near-horizontal edges, and rounding
    # tipped one just below the x axis, where arctan2 gives -pi.
    z = np.array([[-0.18033008588991079, 0.4696699141100892],
                  [0.4696699141100891, 0.4696699141100897],
                  [1.11966991411009, 0.4696699141100893]])
    for flip in (1.0, -1.0):
        plan = optimal_steps(flip * z)
        assert_plan_invariants(flip * z, plan)
        assert_hamiltonian(plan)
