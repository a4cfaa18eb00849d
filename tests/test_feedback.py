"""The state-feedback law and the closed-loop simulator: invariants, not numbers.

Without disturbances the value Q(x) = perim(conv{+-x_i}) / 4 must fall at
unit rate along the closed loop and the goals must be reached at Q(x(0)), up
to the sampling; with a speed-gain error the loop must beat open-loop replay.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from planner import Controls, DiskObstacle, InputError, PolygonObstacle, Scenario, optimal_steps
from planner.cli import main
from planner.closedloop.feedback import (
    Contact,
    Disturbance,
    Policy,
    SimulationResult,
    feedback_control,
    simulate,
)
from planner.control.plan import in_order_schedule
from planner.control.steps import hull_perimeter_value as Q

coord = st.floats(-5, 5, allow_nan=False, width=32)
offsets = st.lists(st.tuples(coord, coord), min_size=1, max_size=7).map(
    lambda rows: np.array(rows, dtype=float))


def _nondegenerate(x) -> bool:
    return np.max(np.hypot(*x.T)) > 1e-2


def _at_origin(x) -> Scenario:
    return Scenario.from_arrays(x, np.zeros_like(x))


def _open_loop_table(sc: Scenario) -> Controls:
    steps = optimal_steps(sc.displacements)
    return Controls.from_schedule(steps, in_order_schedule(steps))


# --- the law ---------------------------------------------------------------

@pytest.mark.slow
@settings(max_examples=80, deadline=None)
@given(x=offsets)
def test_law_decreases_value_at_unit_rate(x):
    u, v = feedback_control(x)
    assert 0.0 <= u < np.pi
    assert v.shape == (len(x),) and np.all(np.abs(v) <= 1.0 + 1e-12)
    q = Q(x)
    if q == 0.0:
        assert np.all(v == 0.0)
        return
    # Q is piecewise linear along the motion: exact while the longest edge lasts.
    h = 1e-4 * max(optimal_steps(x).durations)
    moved = x + h * v[:, None] * np.array([np.cos(u), np.sin(u)])
    assert (Q(moved) - q) / h == pytest.approx(-1.0, abs=1e-6)


@settings(max_examples=80, deadline=None)
@given(x=offsets)
def test_speed_signs_follow_the_side_of_the_line_through_the_edge_midpoint(x):
    """The corrected sign rule of Sec. V-1, checked against an independent hull."""
    pts = np.concatenate([x, -x])
    if not _nondegenerate(x) or np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-6) < 2:
        return
    hull = pts[ConvexHull(pts).vertices]  # counter-clockwise
    edges = np.roll(hull, -1, axis=0) - hull
    length = np.hypot(*edges.T)
    order = np.argsort(length)[::-1]
    if length[order[2]] > length[order[0]] * (1 - 1e-6):  # a tie between edge pairs
        return
    k = order[0]
    a, b = hull[k], hull[(k + 1) % len(hull)]
    u_hat = (b - a) / np.linalg.norm(b - a)
    p = (a + b) / np.linalg.norm(a + b)
    u, v = feedback_control(x)
    d = np.array([np.cos(u), np.sin(u)])
    assert abs(d @ u_hat) == pytest.approx(1.0, abs=1e-9)
    fold = np.sign(d @ u_hat)  # folding u into [0, pi) flips every speed
    side = p[0] * x[:, 1] - p[1] * x[:, 0]  # x_i^T R p
    on_hull = np.array([np.min(np.hypot(*(hull - xi).T)) < 1e-9 for xi in x])
    clear = on_hull & (np.abs(side) > 1e-6)
    assert np.array_equal(fold * v[clear], -np.sign(side[clear]))


def test_all_at_goal_gives_zero_speeds():
    u, v = feedback_control(np.zeros((3, 2)))
    assert u == 0.0 and np.all(v == 0.0)


def test_collinear_offsets_steer_along_the_line():
    x = np.array([[2.0, 1.0], [-1.0, -0.5], [0.5, 0.25]])
    u, v = feedback_control(x)
    assert abs(np.cos(u) * 1.0 - np.sin(u) * 2.0) < 1e-12  # parallel to (2, 1)
    h = 1e-5
    assert (Q(x + h * v[:, None] * [np.cos(u), np.sin(u)]) - Q(x)) / h == pytest.approx(-1.0)


def test_hull_of_near_duplicate_vertices_terminates():
    """The closed loop drives hull robots onto near-duplicates (1e-18 apart);
    every chain vertex is then 'flat' and the edge-point filter once looped
    forever on this state (met in the regular-octagon run)."""
    y, x_ = 0.008464896146490368, 0.005656062777290252
    x = np.array([[-1.04e-16, -y], [-1.01e-16, -y], [x_, 1.535e-16], [x_, 1.50e-16],
                  [x_, 1.518e-16], [1.03e-16, y], [1.06e-16, y], [1.03e-16, y]])
    steps = optimal_steps(x)
    assert steps.eta == 2
    assert steps.cost == pytest.approx(np.hypot(x_, y))


def test_law_rejects_bad_offsets():
    with pytest.raises(InputError):
        feedback_control([[0.0, np.nan]])
    with pytest.raises(InputError):
        feedback_control([1.0, 2.0, 3.0])


# --- the closed loop without disturbances ----------------------------------

@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(x=offsets, dt=st.sampled_from([0.01, 0.05]))
# Ends on a sliver hull (+-x_0 and +-x_3 1e-12 |x| apart, an edge passing
# 1e-17 from the origin) with robot 2 a rounding-error copy of x_0: scaled
# radially onto the far edge it got speed 0.987, lagged, and took two extra
# samples (time_to_goal 7.85 > q0 + 4 dt).
@example(x=np.array([(-4.020997047424316, -5.0), (0.0, 0.0), (2.220708131790161, -3.87656569480896),
                     (-4.0, 0.0)]), dt=0.01)
def test_closed_loop_value_falls_at_unit_rate_and_arrives_at_q0(x, dt):
    if not _nondegenerate(x):
        return
    sc = _at_origin(x)
    eta = optimal_steps(x).eta
    res = simulate(sc, "feedback", dt=dt, tolerance=1e-9)
    q0 = res.value_at_start
    assert q0 == pytest.approx(Q(x))
    values = res.values()
    ideal = q0 - res.times
    # Never faster than optimal; behind it only by the samples in which a
    # step shorter than dt is completed (at most one per step).
    assert np.all(values >= ideal - 1e-9 * q0)
    assert np.all(values <= np.maximum(ideal, 0.0) + eta * dt + 1e-9 * q0)
    exact = res.times <= q0 - eta * dt
    np.testing.assert_allclose(values[exact], ideal[exact], atol=1e-9 * max(q0, 1.0))
    assert res.reached
    assert q0 - 1e-6 <= res.time_to_goal <= q0 + eta * dt + dt
    assert res.final_error <= 1e-9
    assert np.all((res.headings >= 0) & (res.headings < np.pi))
    assert np.all(np.abs(res.speeds) <= 1.0 + 1e-12)


def test_at_goal_from_the_start():
    res = simulate(_at_origin(np.zeros((2, 2))), "feedback", dt=0.1)
    assert res.time_to_goal == 0.0 and res.final_error == 0.0 and len(res.headings) == 0


def test_result_is_immutable():
    res = simulate(_at_origin(np.array([[1.0, 0.5], [0.0, -1.0]])), "feedback", dt=0.05)
    assert isinstance(res, SimulationResult)
    with pytest.raises(ValueError):
        res.positions[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        res.switches = 0


def test_open_loop_without_disturbance_reaches_the_goals():
    sc = _at_origin(np.array([[1.0, 0.5], [0.0, -1.0], [-0.3, 0.2]]))
    res = simulate(sc, "open-loop", dt=0.03, controls=_open_loop_table(sc), tolerance=1e-9)
    assert res.final_error < 1e-9
    assert res.times[-1] == pytest.approx(res.value_at_start)
    assert res.time_to_goal == pytest.approx(res.value_at_start)


# --- chattering ---------------------------------------------------------------

def _regular_polygon(n=8):
    ang = np.arange(1, n + 1) * np.pi / n - np.pi / 2
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)


@pytest.mark.slow
def test_hysteresis_and_dwell_reduce_switches_without_losing_time():
    """Equal edges make the longest one flip every sample; any edge gives
    dQ/dt = -1, so keeping one longer costs no time without disturbances."""
    sc = _at_origin(_regular_polygon())
    dt = 0.01
    base = simulate(sc, "feedback", dt=dt, tolerance=1e-9)
    hyst = simulate(sc, "feedback", dt=dt, tolerance=1e-9, hysteresis=0.2)
    dwell = simulate(sc, "feedback", dt=dt, tolerance=1e-9, min_dwell=0.1)
    eta = optimal_steps(sc.displacements).eta
    assert base.switches > len(base.headings) / 2  # chattering: most samples switch
    assert hyst.switches < 0.6 * base.switches
    assert dwell.switches < base.switches / 4
    for res in (hyst, dwell):
        assert res.time_to_goal <= res.value_at_start + eta * dt + dt
    assert dwell.switches <= dwell.times[-1] / 0.1 + eta


# --- disturbances ---------------------------------------------------------------

@pytest.mark.slow
def test_feedback_beats_open_loop_under_gain_error_on_most_seeds():
    rng = np.random.default_rng(12)
    sc = Scenario.from_arrays(rng.uniform(-3, 3, (4, 2)), rng.uniform(-3, 3, (4, 2)))
    table = _open_loop_table(sc)
    dist = Disturbance(gain_sigma=0.05)
    wins = 0
    seeds = range(16)
    for seed in seeds:
        fb = simulate(sc, "feedback", dt=0.02, disturbance=dist, seed=seed, tolerance=0.02)
        ol = simulate(sc, "open-loop", dt=0.02, disturbance=dist, seed=seed, tolerance=0.02,
                      controls=table)
        wins += fb.final_error < ol.final_error
    assert wins >= 14


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["feedback", "open-loop"])
def test_seeded_runs_are_reproducible(policy):
    rng = np.random.default_rng(5)
    sc = Scenario.from_arrays(rng.uniform(-2, 2, (3, 2)), rng.uniform(-2, 2, (3, 2)))
    kw = dict(dt=0.05, disturbance=Disturbance(gain_sigma=0.1, jitter=0.05, heading_sigma=0.02),
              controls=_open_loop_table(sc))
    a = simulate(sc, policy, seed=3, **kw)
    b = simulate(sc, policy, seed=3, **kw)
    c = simulate(sc, policy, seed=4, **kw)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.switches == b.switches and a.time_to_goal == b.time_to_goal
    assert not np.array_equal(a.positions[: len(c.positions)], c.positions[: len(a.positions)])
    g = np.random.default_rng(3)
    np.testing.assert_array_equal(simulate(sc, policy, seed=g, **kw).positions, a.positions)


def test_disturbance_validation_names_the_field():
    with pytest.raises(InputError, match="gain_sigma"):
        Disturbance(gain_sigma=-0.1)
    with pytest.raises(InputError, match="jitter"):
        Disturbance(jitter=float("nan"))
    with pytest.raises(InputError, match="heading_sigma"):
        Disturbance(heading_sigma="x")


@pytest.mark.parametrize("kwargs, field", [
    (dict(dt=0.0), "dt"), (dict(tolerance=-1.0), "tolerance"), (dict(min_dwell=-1), "min_dwell"),
    (dict(hysteresis=float("inf")), "hysteresis"), (dict(seed=-2), "seed"),
    (dict(policy="closed"), "policy"), (dict(disturbance=0.1), "disturbance"),
])
def test_simulate_rejects_bad_settings(kwargs, field):
    sc = _at_origin(np.array([[1.0, 0.0]]))
    kwargs = {"policy": "feedback", **kwargs}
    with pytest.raises(InputError, match=field):
        simulate(sc, **kwargs)
    assert Policy.parse("open-loop", "policy") is Policy.OPEN_LOOP


# --- collisions along the way -------------------------------------------------

def test_first_robot_robot_contact_time_is_exact():
    sc = Scenario.from_arrays([[-2.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [-2.0, 0.0]], radii=0.5)
    res = simulate(sc, "feedback", dt=0.07)
    assert res.first_collision == Contact(pytest.approx(1.5), "robot-robot", "r1", "r2")


def test_obstacle_and_wall_contacts_are_reported():
    start, goal = [[-2.0, 0.0]], [[2.0, 0.0]]
    disk = simulate(Scenario.from_arrays(start, goal, radii=0.5,
                                         obstacles=[DiskObstacle([0.0, 0.0], 0.5)]), dt=0.07)
    assert disk.first_collision.kind == "robot-obstacle"
    assert disk.first_collision.second == "obstacles[0]"
    assert disk.first_collision.time == pytest.approx(1.0)
    square = PolygonObstacle([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    poly = simulate(Scenario.from_arrays(start, goal, obstacles=[square]), dt=0.07)
    assert poly.first_collision.time == pytest.approx(1.5, abs=1e-9)
    wall = simulate(Scenario.from_arrays(start, goal, radii=0.5, workspace=(-3, -1, 1, 1)), dt=0.07)
    assert wall.first_collision.kind == "robot-workspace"
    assert wall.first_collision.time == pytest.approx(2.5)
    free = simulate(Scenario.from_arrays(start, goal, radii=0.5, workspace=(-3, -1, 3, 1)), dt=0.07)
    assert free.first_collision is None


# --- command line ---------------------------------------------------------------

SCENARIO = """\
robots:
  - {name: a, start: [0.0, 0.0], goal: [1.0, 0.5], radius: 0.1}
  - {name: b, start: [2.0, 0.0], goal: [2.0, 1.5], radius: 0.1}
planner: {time_limit: 1.0, seed: 0}
"""


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text(SCENARIO)
    return path


@pytest.mark.parametrize("policy", ["feedback", "open-loop"])
def test_cli_writes_the_result(scenario_file, tmp_path, policy, capsys):
    out = tmp_path / "out.json"
    rc = main(["simulate", str(scenario_file), "--policy", policy, "--noise", "0.05",
               "--seed", "2", "--dt", "0.02", "-o", str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("time_to_goal", "final_error", "value_at_start", "switches", "first_collision",
                "trajectory"):
        assert key in data
    assert data["value_at_start"] == pytest.approx(Q(np.array([[-1.0, -0.5], [0.0, -1.5]])))
    traj = data["trajectory"]
    assert np.array(traj["positions"]).shape == (len(traj["times"]), 2, 2)
    assert data["parameters"]["disturbance"]["gain_sigma"] == 0.05


def test_cli_writes_the_trajectory_csv_beside(scenario_file, tmp_path):
    out, traj = tmp_path / "out.json", tmp_path / "traj.csv"
    assert main(["simulate", str(scenario_file), "--dt", "0.05", "-o", str(out), "--csv", str(traj)]) == 0
    data = json.loads(out.read_text())
    assert data["trajectory_csv"] == "traj.csv" and "trajectory" not in data
    rows = traj.read_text().splitlines()
    assert rows[0] == "t,heading,a_x,a_y,b_x,b_y"
    assert len(rows) >= 3


@pytest.mark.parametrize("args, field", [
    (["--noise", "-1"], "--noise"), (["--dt", "0"], "--dt"), (["--policy", "pid"], "--policy"),
    (["--seed", "-1"], "--seed"), (["--tolerance", "nan"], "--tolerance"),
    (["--min-dwell", "x"], "--min-dwell"),
])
def test_cli_bad_input_is_one_line_exit_2_nothing_written(scenario_file, tmp_path, capsys, args, field):
    out = tmp_path / "out.json"
    with pytest.raises(SystemExit) as exc:  # argparse-level errors exit directly
        rc = main(["simulate", str(scenario_file), *args, "-o", str(out)])
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert field in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [scenario_file]


def test_cli_bad_scenario_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: [{start: [0, 0]}]\n")
    out = tmp_path / "out.json"
    assert main(["simulate", str(bad), "-o", str(out)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not out.exists()
