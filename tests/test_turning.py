"""A field with a bounded turn rate: stop-and-turn, move-while-turning,
schedule choice by rotation time, plan files and the CLI."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from planner import Controls, Piece, Scenario, load_scenario, optimal_steps, parse_scenario, solve
from planner.certificate import certify
from planner.planfile import read_plan, write_controls_csv, write_plan
from planner.problem.scenario import FieldSettings
from planner.control.turning import move_while_turning, rotation_time, stop_and_turn

import instances

from conftest import work_limits
from forked_cli import run_planner


def free_scenario(seed, n=5, eta=3, W=1.0, heading=None, bounds=1.0):
    rng = np.random.default_rng(seed)
    sc = instances.instance(rng, n=n, eta=eta, obstacles=0, radius=0.0)
    return Scenario.from_arrays(sc.starts, sc.goals, max_speeds=bounds,
                                field=FieldSettings(W, heading))


def assert_turning_plan(sc, plan):
    W = sc.field.max_turn_rate
    ctl = plan.controls
    assert plan.success
    assert certify(sc, ctl).ok  # headings continuous mod pi, |w| <= W, goals, no collision
    assert np.all(np.abs(ctl.turn_rates) <= W * (1 + 1e-12))
    # no rotation row turns more than pi/2
    turning = ctl.turn_rates != 0
    assert np.all(np.abs(ctl.turn_rates[turning] * ctl.durations[turning]) <= np.pi / 2 + 1e-12)
    info = plan.stats.extra["field"]
    lower = optimal_steps(sc.displacements, sc.max_speeds).cost
    assert info["lower_bound"] == pytest.approx(lower)
    assert plan.cost >= lower * (1 - 1e-9)  # nothing beats the instant-jump optimum
    assert info["stop_and_turn_cost"] == pytest.approx(info["instant_cost"] + info["rotation_time"])
    assert plan.cost <= info["stop_and_turn_cost"] * (1 + 1e-12)
    assert plan.optimality_gap == pytest.approx(plan.cost / lower - 1)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("W", [0.5, 2.0, 100.0])
def test_turning_plans_are_certified_and_between_the_bounds(seed, W):
    sc = free_scenario(seed, W=W, heading=None if seed % 2 else 0.25,
                       bounds=np.random.default_rng(seed).uniform(0.3, 1.5, 5))
    assert_turning_plan(sc, solve(sc, **work_limits()))


def test_cost_approaches_the_paper_optimum_as_W_grows():
    costs = []
    for W in (0.5, 5.0, 50.0, 1e6):
        sc = free_scenario(3, W=W, heading=1.0)
        plan = solve(sc, **work_limits())
        assert_turning_plan(sc, plan)
        costs.append(plan.cost)
    lower = optimal_steps(sc.displacements).cost
    assert np.all(np.diff(costs) <= 1e-9)
    assert costs[-1] - lower <= 1e-3


def test_move_while_turning_beats_stop_and_turn_when_rotations_dominate():
    sc = free_scenario(1, n=4, eta=3, W=0.3)
    plan = solve(sc, **work_limits())
    info = plan.stats.extra["field"]
    assert info["mode"] == "move-while-turning"
    assert plan.cost <= 0.9 * info["stop_and_turn_cost"]
    moving = (plan.controls.turn_rates != 0) & (np.abs(plan.controls.speeds).max(axis=1) > 0)
    assert moving.any()


def test_schedule_choice_beats_stop_and_turn_in_every_order():
    sc = free_scenario(4, n=3, eta=3, W=1.0)
    steps = optimal_steps(sc.displacements)
    plan = solve(sc, **work_limits())
    orders = [Controls.from_schedule(steps, tuple(Piece(j, float(steps.durations[j])) for j in perm))
              for perm in itertools.permutations(range(steps.eta))]
    best = min(t.total_time + rotation_time(t, 1.0) for t in orders)
    worst = max(t.total_time + rotation_time(t, 1.0) for t in orders)
    assert best < worst - 1e-3  # the order matters here
    # never slower than stop-and-turn in the best order (which is always a candidate)
    assert plan.cost <= best * (1 + 1e-12)
    assert plan.stats.extra["field"]["candidates"] == 6


def test_stop_and_turn_takes_the_short_way_and_keeps_the_motion():
    ctl = Controls([0.1, 0.1 + 2.8, 0.5], [1.0, 2.0, 0.5], [[1.0, -0.5], [0.3, 1.0], [-1.0, 0.2]])
    out = stop_and_turn(ctl, 2.0, initial_heading=-1.0)
    np.testing.assert_allclose(out.displacement(), ctl.displacement(), atol=1e-12)
    turn = out.turn_rates != 0
    assert np.all(out.speeds[turn] == 0)
    angles = np.abs(out.turn_rates * out.durations)[turn]
    # -1.0 -> 0.1; 0.1 -> 2.9 the short way (to 2.9 - pi, speeds negated); then -> 0.5
    np.testing.assert_allclose(angles, [1.1, np.pi - 2.8, 0.5 - (2.9 - np.pi)], atol=1e-12)
    np.testing.assert_allclose(out.speeds[~turn][1], [-0.3, -1.0])
    assert out.total_time == pytest.approx(ctl.total_time + rotation_time(ctl, 2.0, -1.0))


def test_move_while_turning_keeps_displacement_and_bounds():
    ctl = Controls([0.0, np.pi / 2], [2.0, 1.0], [[1.0, 0.5], [-1.0, 0.2]])
    b = np.array([1.0, 0.6])
    st = stop_and_turn(ctl, 0.5)
    out = move_while_turning(st, b)
    np.testing.assert_allclose(out.displacement(), ctl.displacement(), atol=1e-9)
    assert np.all(np.abs(out.speeds) <= b * (1 + 1e-12))
    assert out.total_time < st.total_time


def test_plan_file_and_csv_carry_turn_rates(tmp_path):
    sc = free_scenario(2, W=1.0, heading=0.0)
    plan = solve(sc, **work_limits())
    write_plan(plan, tmp_path / "p.json")
    data = json.loads((tmp_path / "p.json").read_text())
    assert data["field"] == {"max_turn_rate": 1.0, "initial_heading": 0.0, "switch_cost": 0.0}
    assert any(row["turn_rate"] != 0 for row in data["controls"])
    back = read_plan(tmp_path / "p.json")
    np.testing.assert_array_equal(back.controls.turn_rates, plan.controls.turn_rates)
    write_controls_csv(plan, tmp_path / "c.csv")
    head = (tmp_path / "c.csv").read_text().splitlines()[0]
    assert head.startswith("t_start,t_end,heading,turn_rate,v_1")
    # the same rows read against a faster-jumping claim: a tampered rate is rejected
    data["field"]["max_turn_rate"] = 0.5
    (tmp_path / "bad.json").write_text(json.dumps(data))
    from planner.errors import PlanFileError
    with pytest.raises(PlanFileError, match="turn rate"):
        read_plan(tmp_path / "bad.json")


@pytest.mark.parametrize("field,reason", [
    ({"max_turn_rate": 0}, r"field\.max_turn_rate: must be a finite number > 0 \(rad/s\), got int 0$"),
    ({"max_turn_rate": "fast"}, r"field\.max_turn_rate: must be a finite number > 0 \(rad/s\), "
                                r"got the string 'fast'$"),
    ({"initial_heading": 0.0}, r"field: missing 'max_turn_rate'"),
    ({"max_turn_rate": 1, "spin": 2}, r"field\.spin: unknown key"),
    ([1, 2], r"field: expected a mapping")])
def test_bad_field_is_named(field, reason):
    from planner import ScenarioError
    with pytest.raises(ScenarioError, match=reason):
        parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 0]}], "field": field})


def test_obstacle_scenes_stay_certified(tmp_path):
    rng = np.random.default_rng(7)
    for _ in range(4):
        base = instances.instance(rng, n=4, eta=3, obstacles=2, radius=0.3)
        if base is None:
            continue
        sc = Scenario.from_arrays(base.starts, base.goals, radii=base.radii, obstacles=base.obstacles,
                                  field=FieldSettings(0.5, 0.0))
        plan = solve(sc, **work_limits())
        if plan.success:
            assert_turning_plan(sc, plan)


@pytest.mark.slow
@pytest.mark.parametrize("W", [0.5, 5.0])
def test_feedback_heading_is_rate_limited_and_still_arrives(W):
    from planner.closedloop.feedback import simulate

    sc = free_scenario(5, n=4, eta=3, W=W, heading=2.0, bounds=[1.0, 0.5, 0.8, 1.0])
    res = simulate(sc, "feedback", dt=0.01, tolerance=1e-2)
    assert res.reached
    assert res.headings[0] == pytest.approx(2.0)
    assert np.all(np.abs(np.diff(res.headings)) <= W * 0.01 * (1 + 1e-9))
    assert np.all(np.abs(res.speeds) <= sc.max_speeds * (1 + 1e-12))
    q0 = optimal_steps(sc.displacements, sc.max_speeds).cost
    assert res.time_to_goal >= q0 - 0.05
    fast = simulate(Scenario.from_arrays(sc.starts, sc.goals, max_speeds=sc.max_speeds),
                    "feedback", dt=0.01, tolerance=1e-2)
    assert res.time_to_goal >= fast.time_to_goal - 0.05  # turning slowly never helps


def test_open_loop_replays_a_turning_plan_exactly():
    from planner.closedloop.feedback import simulate

    sc = free_scenario(6, n=4, eta=3, W=0.5, heading=0.0)
    plan = solve(sc, **work_limits())
    assert plan.controls.turning
    res = simulate(sc, "open-loop", dt=0.05, controls=plan.controls, tolerance=1e-6)
    assert res.final_error <= 1e-9 * sc.scale
    assert res.times[-1] == pytest.approx(plan.cost)


def test_move_while_turning_keeps_arcs_inside_the_walls():
    from planner.control.replay import replay
    from planner.control.turning import _wall_box

    # robots start and end near the walls; the LP's arcs must not cross them
    sc = Scenario.from_arrays([[0.3, 0.3], [2.7, 0.3], [1.5, 2.7]], [[2.6, 0.4], [0.4, 2.6], [0.3, 0.5]],
                              radii=0.25, workspace=[0, 0, 3, 3], field=FieldSettings(0.4, None))
    steps = optimal_steps(sc.displacements)
    st = stop_and_turn(Controls.from_schedule(steps, tuple(Piece(j, float(t)) for j, t in
                                                            enumerate(steps.durations))), 0.4)
    out = move_while_turning(st, sc.max_speeds, box=_wall_box(sc))
    assert out is not None and out.total_time < st.total_time
    pos = replay(out, out.total_time / 4000, starts=sc.starts).positions
    r = 0.25
    assert pos.min() >= r - 1e-9 and pos.max() <= 3 - r + 1e-9
    free = move_while_turning(st, sc.max_speeds)  # without walls the LP leaves the box
    assert free.total_time <= out.total_time + 1e-9
    assert replay(free, free.total_time / 4000, starts=sc.starts).positions.min() < r - 0.1


@pytest.mark.timing
@pytest.mark.slow
@pytest.mark.parametrize("policy", ["feedback", "open-loop"])
def test_cli_simulate_honours_the_field_and_speed_limits(tmp_path, policy):
    from conftest import SCENARIOS_DIR

    path = SCENARIOS_DIR / "hardware.yaml"
    sc = load_scenario(path)
    out = tmp_path / "sim.json"
    res = run_planner(["simulate", path, "--policy", policy, "--dt", "0.02", "-o", out])
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["time_to_goal"] is not None
    traj = data["trajectory"]
    h, v = np.array(traj["headings"]), np.array(traj["speeds"])
    W = sc.field.max_turn_rate
    assert h[0] == pytest.approx(sc.field.initial_heading)
    assert np.all(np.abs(np.diff(h)) <= W * 0.02 * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(v) <= sc.max_speeds * (1 + 1e-9))
    assert data["time_to_goal"] >= optimal_steps(sc.displacements, sc.max_speeds).cost - 0.05


@pytest.mark.parametrize("w", [1e-300, 5e-324, 1e-12])
def test_a_barely_turning_row_is_never_passed_by_lost_digits(w):
    # A robot driven straight through a disk obstacle, in a row whose turn
    # rate is so small that the arc's centre is at 1/w: the closed forms lose
    # every digit (or overflow), and the certificate must still refuse.
    import warnings

    from planner import Controls, DiskObstacle, FieldSettings

    sc = Scenario.from_arrays([[0.0, 0.0]], [[4.0, 0.0]], 0.1,
                              obstacles=[DiskObstacle([2.0, 0.0], 0.5)],
                              field=FieldSettings(max_turn_rate=1.0))
    ctl = Controls([0.0], [4.0], [[1.0]], turn_rates=[w])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cert = certify(sc, ctl)
    assert not cert.ok and cert.min_clearance < 0


def test_retarget_falls_back_to_the_least_time_table_when_stretching_cannot_reach():
    """A robot at top speed whose error lies across the last heading: no
    stretch of the straight rows gives it the speed, but a longer first row
    (same headings and rotation) does; the result makes the target."""
    import scipy.optimize  # noqa: F401  retarget's LP runs only once scipy is loaded

    from planner.control.turning import retarget

    table = Controls([0.0, 0.0, np.pi / 2], [0.1, np.pi / 4, 1.0], [[1.0], [1.0], [1.0]], [0.0, 2.0, 0.0])
    target = table.displacement() + np.array([[0.1, 0.0]])  # 10 cm more along x
    out = retarget(table, target, [1.0], 1e-6)
    assert out is not None
    assert np.allclose(out.displacement(), target, atol=1e-6)
    assert np.all(np.abs(out.speeds) <= 1.0 + 1e-9)
    assert np.allclose(out.turn_rates[out.turn_rates != 0], 2.0)  # the rotation is kept
    assert np.allclose(out.headings, table.headings[:len(out)])


def test_retarget_may_move_along_the_heading_a_turn_starts_from():
    """The table turns first (robot at top speed) and then runs across the
    error: no row of it moves along x but the turn, whose speed is spent.
    The linear program may give time to a straight row at the heading the
    turn starts from, which the table did not have."""
    import scipy.optimize  # noqa: F401  retarget's LP runs only once scipy is loaded

    from planner.control.turning import retarget

    table = Controls([0.0, np.pi / 2], [np.pi / 4, 1.0], [[1.0], [1.0]], [2.0, 0.0])
    target = table.displacement() + np.array([[0.05, 0.0]])
    out = retarget(table, target, [1.0], 1e-6)
    assert out is not None
    assert np.allclose(out.displacement(), target, atol=1e-6)
    assert np.all(np.abs(out.speeds) <= 1.0 + 1e-9)
    assert out.turn_rates[0] == 0 and out.headings[0] == 0.0  # the new row, before the turn
    assert out.total_time == pytest.approx(table.total_time + 0.05, abs=1e-6)


def test_side_step_corrects_an_error_across_the_last_heading_with_a_small_turn():
    """An error of a few millimetres across the last row's heading: retarget
    cannot make it (the row runs along it), the optimal steps would turn the
    field by up to pi/2 for it; side_step turns a little and makes it."""
    from planner.control.turning import retarget, side_step

    W, b = 2.0, np.array([1.0, 0.5])
    table = Controls([0.0], [1.0], [[1.0, -0.5]])  # straight along x, both at top speed
    target = table.displacement() + [[0.0, 0.006], [0.0, -0.004]]
    assert retarget(table, target, b, 1e-4) is None
    out = side_step(table, target, b, W, 1e-4)
    assert out is not None
    assert np.allclose(out.displacement(), target, atol=1e-4)
    assert np.all(np.abs(out.speeds) <= b * (1 + 1e-12))
    assert np.all(np.abs(out.turn_rates) <= W * (1 + 1e-12))
    assert np.allclose(out.headings[0], 0.0)  # it starts where the field stands
    # far cheaper than turning to the optimal steps' headings and back
    steps = optimal_steps(-target, b)
    full = stop_and_turn(Controls(steps.headings, steps.durations, steps.speeds.T), W, 0.0)
    assert out.total_time < table.total_time + 0.25
    assert out.total_time < full.total_time - 0.3
