"""The replan policy: safe around obstacles under disturbances, honest about
fallbacks, strict about its settings."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import Controls, DiskObstacle, InputError, Piece, Scenario, certify, load_scenario, solve
from planner.cli import main
from planner.closedloop.feedback import Disturbance, simulate
from planner.closedloop.chain import _inflated
from planner.closedloop.controller import Controller
from planner.closedloop.replan import Outcome, ReplanSettings
from planner.problem.scenario import FieldSettings

from conftest import GENEROUS_S, SCENARIOS_DIR, work_limits

NOISY = Disturbance(gain_sigma=0.05, heading_sigma=0.05)


@pytest.fixture(scope="module")
def fig6():
    return load_scenario(SCENARIOS_DIR / "fig6.yaml")


@pytest.fixture(scope="module")
def gap_swap():
    return load_scenario(SCENARIOS_DIR / "gap_swap.yaml")


def _cli(argv) -> int:
    """Exit status of the real CLI, whether argparse or the command refuses."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _walled_in() -> Scenario:
    """One robot in a corridor that a disk closes from wall to wall: no plan exists."""
    return Scenario.from_arrays([[0.5, 0.5]], [[3.5, 0.5]], radii=0.2,
                                obstacles=[DiskObstacle([2.0, 0.5], 0.5)], workspace=[0, 0, 4, 1])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fig6_under_gain_and_heading_noise_arrives_without_contact(fig6, seed):
    feedback = simulate(fig6, "feedback", disturbance=NOISY, seed=seed)
    assert feedback.contacts > 0  # the law ignores the obstacle: the scene is a real test
    res = simulate(fig6, "replan", disturbance=NOISY, seed=seed)
    assert res.contacts == 0 and res.first_collision is None and res.min_clearance > 0
    assert res.reached and res.final_error <= res.parameters["tolerance"]
    assert res.replans[0].outcome is Outcome.PLANNED
    assert res.plan_cost == pytest.approx(res.replans[0].cost)
    assert all(r.planning_time_s >= 0 for r in res.replans)


@pytest.mark.slow
def test_margin_is_kept_in_the_true_geometry(gap_swap):
    # The optimal plan of the true scene passes the gap with 0.015 to spare; the
    # margin keeps the run's true clearance near it despite the noise.
    settings = ReplanSettings()
    res = simulate(gap_swap, "replan", disturbance=NOISY, seed=0, replan=settings)
    assert res.contacts == 0 and res.reached
    assert res.min_clearance >= 0.5 * settings.margin
    assert solve(gap_swap).stats.extra["min_clearance"] < 0.5 * settings.margin


@pytest.mark.parametrize("margin", [0.05, 0.1])
def test_a_plan_of_the_inflated_scene_keeps_the_margin(gap_swap, margin):
    scene = _inflated(gap_swap, gap_swap.starts, gap_swap.goals, margin)
    assert np.allclose(scene.radii, gap_swap.radii + margin / 2)
    assert [o.radius for o in scene.obstacles] == [o.radius + margin / 2 for o in gap_swap.obstacles]
    plan = solve(scene, **work_limits())
    assert plan.success
    assert certify(gap_swap, plan.controls).min_clearance >= margin - 1e-9


def test_inflated_walls_and_polygons_grow_inward_and_outward():
    sc = load_scenario(SCENARIOS_DIR / "polygons.yaml")
    scene = _inflated(sc, sc.starts, sc.goals, 0.1)
    import shapely

    for true, grown in zip(sc.obstacles, scene.obstacles):
        a, b = shapely.Polygon(true.vertices), shapely.Polygon(grown.vertices)
        assert b.contains(a.buffer(0.05 - 1e-9))  # contains the exact Minkowski sum
    walled = load_scenario(SCENARIOS_DIR / "walled.yaml")
    ws = _inflated(walled, walled.starts, walled.goals, 0.2).workspace
    assert ws.bounds == pytest.approx((0.1, 0.1, 5.9, 3.9))


def test_without_disturbance_every_replan_is_a_warm_start_and_on_time(fig6):
    res = simulate(fig6, "replan", seed=0)
    assert [r.outcome for r in res.replans[1:]] == [Outcome.WARM] * (len(res.replans) - 1)
    assert len(res.replans) > 5
    dt = res.parameters["dt"]
    assert abs(res.time_to_goal - res.plan_cost) <= dt + res.parameters["tolerance"]
    assert res.contacts == 0


@pytest.mark.slow
def test_a_replan_that_finds_no_plan_stops_and_says_so(tmp_path, capsys):
    sc = _walled_in()
    # each replan's searches share 100 units of work, not a slice of the
    # clock: on a loaded machine they still run (and find nothing)
    settings = ReplanSettings(period=0.5, work_limit=100)
    res = simulate(sc, "replan", disturbance=NOISY, seed=0, replan=settings)
    assert not res.reached and res.contacts == 0
    assert all(r.outcome is Outcome.STOP for r in res.replans)
    assert all("stopped" in r.message and "no plan" in r.message for r in res.replans)
    assert np.all(res.positions == res.positions[0])  # standing still is the safe fallback
    assert np.all(res.speeds == 0)
    summary = res.to_dict(trajectory=False)["replanning"]
    assert summary["fallbacks"] == len(res.replans) == summary["outcomes"]["stop"]
    assert summary["fallback_events"][0]["outcome"] == "stop"


def test_replan_result_file_through_the_cli(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = main(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", "replan", "--noise", "0.05",
                 "--heading-noise", "0.05", "--seed", "1", "--period", "0.25", "--margin", "0.08",
                 "-o", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["policy"] == "replan"
    assert data["contacts"] == {"count": 0, "first": None}
    assert data["min_clearance"] > 0
    rp = data["replanning"]
    assert rp["replans"] == len(rp["events"]) - 1 > 0
    assert rp["planning_time_median_s"] <= rp["planning_time_max_s"]
    assert data["parameters"]["replan"]["period"] == 0.25 and data["parameters"]["replan"]["margin"] == 0.08
    assert data["time_to_goal_ratio"] == pytest.approx(data["time_to_goal"] / data["plan_cost"])
    assert "replans" in capsys.readouterr().out


@pytest.mark.parametrize("args, flag", [
    (["--period", "0"], "--period"),
    (["--period", "-0.1"], "--period"),
    (["--period", "inf"], "--period"),
    (["--margin", "-0.01"], "--margin"),
    (["--margin", "abc"], "--margin"),
    (["--measurement-noise", "-1"], "--measurement-noise"),
    (["--measurement-noise", "nan"], "--measurement-noise"),
    (["--replan-time-limit", "0"], "--replan-time-limit"),
    (["--period", "0.1", "--replan-time-limit", "0.2"], "--replan-time-limit"),
])
def test_cli_bad_replan_flags_exit_2_naming_the_flag(tmp_path, capsys, args, flag):
    out = tmp_path / "r.json"
    code = _cli(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", "replan", *args,
                 "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert flag in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("policy", ["feedback", "open-loop"])
def test_cli_replan_flags_are_refused_for_other_policies(tmp_path, capsys, policy):
    out = tmp_path / "r.json"
    code = _cli(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", policy, "--margin", "0.1",
                 "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--margin" in err and not out.exists()


@pytest.mark.parametrize("kwargs, field", [
    ({"period": 0}, "period"), ({"margin": -1}, "margin"), ({"measurement_noise": float("nan")},
                                                            "measurement_noise"),
    ({"time_limit": 0}, "time_limit"), ({"period": 0.1, "time_limit": 0.2}, "time_limit"),
    ({"initial_time_limit": -1}, "initial_time_limit"),
])
def test_settings_validation_names_the_field(kwargs, field):
    with pytest.raises(InputError, match=f"^{field}:"):
        ReplanSettings(**kwargs)


def test_replan_settings_only_go_with_the_replan_policy(fig6):
    with pytest.raises(InputError, match="^replan:"):
        simulate(fig6, "feedback", replan=ReplanSettings())
    with pytest.raises(InputError, match="^replan:"):
        simulate(fig6, "replan", replan={"period": 0.1})


@pytest.mark.slow
def test_contact_records_agree_with_each_other(fig6):
    for seed in range(3):
        res = simulate(fig6, "feedback", disturbance=NOISY, seed=seed)
        assert (res.contacts > 0) == (res.first_collision is not None) == (res.min_clearance < 0)
        assert res.first_collision.time > 0


@pytest.mark.parametrize("span", [0.3, 1.1, 2.0])
def test_shifting_a_plan_to_its_own_prediction_keeps_its_time_and_order(fig6, span):
    from planner.closedloop.chain import _advance, _chain_of, _controls, _shifted

    plan = solve(fig6)
    chain = _chain_of(plan)
    rest = _advance(chain, span)
    before = _controls(rest, fig6.n_robots)
    assert before.total_time == pytest.approx(plan.cost - span)
    predicted = fig6.starts + _controls(chain, fig6.n_robots).displacement() - before.displacement()
    after = _controls(_shifted(rest, predicted, fig6.goals), fig6.n_robots)
    assert after.total_time == pytest.approx(before.total_time, abs=1e-9)
    assert np.allclose(predicted + after.displacement(), fig6.goals, atol=1e-9)
    # the same order of headings, each row as long as before
    assert np.allclose(after.durations, before.durations, atol=1e-9)
    assert np.allclose(np.cos(2 * after.headings), np.cos(2 * before.headings), atol=1e-9)


def test_shifting_corrects_a_measured_error_onto_the_goals(fig6):
    from planner.closedloop.chain import _advance, _chain_of, _controls, _shifted

    chain = _advance(_chain_of(solve(fig6)), 1.0)
    rest = _controls(chain, fig6.n_robots)
    measured = fig6.goals - rest.displacement() + np.random.default_rng(0).normal(0, 0.05, (5, 2))
    after = _controls(_shifted(chain, measured, fig6.goals), fig6.n_robots)
    assert np.allclose(measured + after.displacement(), fig6.goals, atol=1e-8)
    assert np.all(np.abs(after.speeds) <= 1 + 1e-12)
    from planner import optimal_steps
    assert after.total_time == pytest.approx(optimal_steps(measured - fig6.goals).cost)


@pytest.mark.slow
def test_where_the_scene_sits_does_not_change_the_run(fig6):
    here = simulate(fig6, "replan", disturbance=NOISY, seed=2)
    far = simulate(fig6.translated([1e4, -3e3]), "replan", disturbance=NOISY, seed=2)
    assert [r.outcome for r in far.replans] == [r.outcome for r in here.replans]
    # the last, tiny plan's hull can be degenerate, so rounding may pick another
    # of its equal edges: arrival may move by up to one sample
    assert far.time_to_goal == pytest.approx(here.time_to_goal, abs=here.parameters["dt"])
    assert far.min_clearance == pytest.approx(here.min_clearance, abs=1e-6)
    assert far.contacts == here.contacts == 0


def _corridor_replanner():
    """A point robot going (0, 0) -> (4, 0) past a small disk at (3, 0.2), with
    no time to search: what the fallbacks do is all that is left."""
    from planner.closedloop.contact import ContactChecker as _ContactChecker
    from planner.closedloop.chain import _advance, _chain_of
    from planner.closedloop.replan import _Replanner

    sc = Scenario.from_arrays([[0.0, 0.0]], [[4.0, 0.0]], radii=0.0,
                              obstacles=[DiskObstacle([3.0, 0.2], 0.05)])
    replanner = _Replanner(sc, ReplanSettings(period=0.2, margin=0.1, time_limit=1e-9),
                           _ContactChecker(sc), seed=0, tolerance=0.01)
    replanner.chain = _advance(_chain_of(solve(sc)), 2.0)
    replanner.count, replanner.planned = 1, True  # past the first plan
    return replanner


def test_when_the_shifted_plan_collides_and_no_search_fits_the_current_plan_continues():
    replanner = _corridor_replanner()
    before = replanner.chain
    # Drifted up: the straight line back to the goal clips the disk, the
    # current plan (parallel to the old path) passes above it.
    record = replanner(2.0, np.array([[2.0, 0.4]]))
    assert record.outcome is Outcome.CONTINUE and record.outcome.fallback
    assert "shifted plan rejected" in record.message and "continued" in record.message
    assert replanner.chain is before and record.cost == pytest.approx(2.0)


def test_when_nothing_is_collision_free_every_robot_stops():
    replanner = _corridor_replanner()
    before = replanner.chain
    # Drifted onto the disk's line: both the shifted and the current plan hit it.
    record = replanner(2.0, np.array([[2.0, 0.2]]))
    assert record.outcome is Outcome.STOP and record.cost == 0 and len(replanner.applied()) == 0
    assert replanner.chain is before  # kept, to be shifted again at the next measurement
    assert "no time left to search" in record.message and "stopped" in record.message


def _row_moves(table: Controls) -> np.ndarray:
    """(rows, n, 2): what each row moves each robot (arcs included)."""
    from planner.control.plan import heading_integral

    chords = heading_integral(table.headings, table.turn_rates, table.durations).reshape(-1, 2)
    return table.speeds[:, :, None] * chords[:, None, :]


def test_gain_estimate_learns_the_gains_and_keeps_commands_within_one():
    from planner.closedloop.controller import _GainEstimate

    true = np.array([0.8, 1.0, 1.15])
    est = _GainEstimate(3, period=0.2)
    # row 0: robot 0 (gain 0.8) at top speed; row 1 turns the field with it at
    # top speed; in row 2 robot 1 (gain 1) is the one at top speed
    table = Controls([0.3, 0.3, 1.2], [0.1, 0.2, 0.1],
                     [[1.0, -0.5, 0.8], [1.0, 0.2, 0.0], [-0.5, 1.0, 0.6]], [0.0, 2.0, 0.0])
    x = np.zeros((3, 2))
    for _ in range(20):
        est.update(x)
        run = est.compensated(table)
        assert np.all(np.abs(run.speeds) <= 1 + 1e-12)
        est.commanded(run, run.total_time)
        x = x + true[:, None] * run.displacement()  # what the robots really do
    est.update(x)
    assert np.allclose(est.gains, true, atol=0.02)
    run = est.compensated(table)
    # every row then moves every robot as the plan says, only slower or faster
    assert np.allclose(true[None, :, None] * _row_moves(run), _row_moves(table), atol=0.02)
    pace = table.durations / run.durations
    # each row at the pace of its own slowest robot: 0.8 where robot 0 is at
    # top speed (the turning row turns the field at 0.8 x its rate), 1.0 in the last
    assert pace == pytest.approx([0.8, 0.8, 1.0], abs=0.02)
    assert run.turn_rates[1] == pytest.approx(0.8 * 2.0, abs=0.04)
    assert np.allclose(run.end_headings, table.end_headings)


def test_cli_no_gain_estimate_reaches_the_settings(tmp_path):
    out = tmp_path / "r.json"
    assert main(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", "replan", "--noise", "0.05",
                 "--no-gain-estimate", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["parameters"]["replan"]["estimate_gains"] is False


def test_per_robot_speed_bounds_are_kept_by_every_command(fig6):
    slow = Scenario.from_arrays(fig6.starts, fig6.goals, fig6.radii, fig6.obstacles,
                                max_speeds=[1.0, 0.6, 1.0, 1.0, 0.8])
    res = simulate(slow, "replan", disturbance=NOISY, seed=0)
    assert res.reached and res.contacts == 0
    assert np.all(np.abs(res.speeds) <= slow.max_speeds[None, :] + 1e-9)


@pytest.mark.timing  # the first plan and the replans run under wall-clock limits
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_replan_with_a_turning_field_keeps_its_rate_and_arrives(seed):
    """hardware.yaml (W = 0.5 rad/s from heading 0): under speed-gain noise
    the field never turns faster than W between samples, starts at its
    initial heading, and the robots arrive without a contact."""
    sc = load_scenario(SCENARIOS_DIR / "hardware.yaml")
    W, dt = sc.field.max_turn_rate, 0.01
    res = simulate(sc, "replan", disturbance=Disturbance(gain_sigma=0.05), seed=seed, dt=dt)
    assert res.reached and res.contacts == 0
    h = np.asarray(res.headings)  # sample k's heading: at the middle of [times[k], times[k + 1]]
    span = np.diff(res.times)
    assert abs(h[0] - sc.field.initial_heading) <= W * span[0] / 2 + 1e-9
    steps = np.abs(np.mod(np.diff(h) + np.pi / 2, np.pi) - np.pi / 2)
    assert np.all(steps <= W * (span[:-1] + span[1:]) / 2 + 1e-9)
    assert steps.max() > 0  # it did turn
    assert res.plan_cost >= solve(sc.with_settings(field=None)).steps.cost  # rotations cost time
    assert all(r.cost >= 0 for r in res.replans)


@pytest.mark.timing
def test_cli_replan_with_a_field_writes_its_result(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = _cli(["simulate", str(SCENARIOS_DIR / "hardware.yaml"), "--policy", "replan", "-o", str(out)])
    assert code == 0 and out.exists()
    data = json.loads(out.read_text())
    assert data["contacts"]["count"] == 0 and data["time_to_goal"] is not None


def test_controller_steps_between_replans_read_the_table_in_hand(fig6):
    from planner import Controller

    ctl = Controller(fig6, period=0.5, seed=0)
    first = ctl.step(0.0, fig6.starts)
    assert first.replan is not None and first.replan.outcome is Outcome.PLANNED and first.reason
    assert certify(fig6, first.plan).ok  # no disturbance yet: the plan of the true scene
    table = first.plan
    for t in np.linspace(0.01, 0.49, 7):
        cmd = ctl.step(float(t), fig6.starts)  # not due: positions are not read
        assert cmd.replan is None and cmd.plan is table and cmd.plan_start == 0.0
        row = int(np.searchsorted(np.cumsum(table.durations), t, side="right"))
        assert cmd.heading == pytest.approx(table.headings[row]) and cmd.turn_rate == 0.0
        assert np.array_equal(cmd.speeds, table.speeds[row])
    with pytest.raises(ValueError):
        cmd.speeds[0] = 5.0  # frozen
    assert ctl.step(0.5, fig6.starts).replan is not None  # due again
    assert len(ctl.replans) == 2


@pytest.mark.parametrize("bad, where", [({"t": float("nan")}, "t"), ({"t": -1.0}, "t"),
                                        ({"t": "soon"}, "t"), ({"t": True}, "t"),
                                        ({"positions": [[0.0, 0.0]]}, "positions"),
                                        ({"positions": "x"}, "positions")])
def test_controller_refuses_bad_steps_naming_the_argument(fig6, bad, where):
    from planner import Controller

    ctl = Controller(fig6, period=0.5)
    ctl.step(0.0, fig6.starts)
    args = dict({"t": 1.0, "positions": fig6.starts}, **bad)
    with pytest.raises(InputError, match=f"^{where}:"):
        ctl.step(args["t"], args["positions"])


def test_controller_with_a_field_turns_at_its_rate_with_everybody_still():
    from planner import Controller
    from planner.problem.scenario import FieldSettings

    sc = Scenario.from_arrays([[0.0, 0.0], [3.0, 0.0]], [[1.0, 1.0], [3.0, 2.0]], radii=0.2,
                              field=FieldSettings(0.5, 0.0))
    ctl = Controller(sc, period=10.0)
    cmd = ctl.step(0.0, sc.starts)
    assert cmd.heading == pytest.approx(0.0)
    table = cmd.plan
    assert certify(sc, table).ok  # rotation rows at |w| <= W, continuous headings
    assert np.all(np.abs(table.turn_rates) <= 0.5 + 1e-12)
    # stop and turn, or the turning stage's certified move-while-turning rows
    moving = bool(np.any(table.speeds[table.turn_rates != 0] != 0))
    assert moving == ("move-while-turning" in cmd.replan.message)
    assert table.turning and cmd.replan.cost == pytest.approx(table.total_time)


def test_controller_follows_the_plans_move_while_turning_rows():
    """Issue 21: the plan moves while the field turns, and so does the
    controller: with no disturbance every replan keeps the turning table
    (corrected to the measurement, certified), the robots move in its
    rotation rows, and they arrive when the plan says, not after its
    stop-and-turn version."""
    from planner.control.turning import stop_and_turn
    from planner.problem.scenario import FieldSettings

    sc = load_scenario(SCENARIOS_DIR / "hardware.yaml")
    sc = sc.with_settings(field=FieldSettings(2.0, sc.field.initial_heading))
    settings = ReplanSettings(period=0.2, initial_time_limit=GENEROUS_S)
    res = simulate(sc, "replan", seed=0, replan=settings, tolerance=1e-2)
    first = res.replans[0]
    assert "move-while-turning" in first.message and res.contacts == 0 and res.reached
    assert all(r.outcome is Outcome.WARM and "move-while-turning" in r.message
               for r in res.replans[1:-1])
    assert res.time_to_goal <= first.cost * (1 + 1e-2) + 0.05  # the last sample or so
    steps_plan = solve(sc.with_settings(field=None), **work_limits())
    slower = stop_and_turn(steps_plan.controls, 2.0, sc.field.initial_heading).total_time
    assert res.time_to_goal < slower


def test_controller_holds_still_once_the_camera_sees_every_robot_home(fig6):
    from planner import Controller

    ctl = Controller(fig6, period=0.2, tolerance=0.05)
    first = ctl.step(0.0, fig6.starts)
    assert first.replan is not None and not first.arrived
    near = fig6.goals + 0.01  # within the tolerance
    held = ctl.step(0.2, near)
    assert held.arrived and held.replan is None and not held.speeds.any() and held.turn_rate == 0
    assert len(ctl.replans) == 1
    off = ctl.step(0.4, fig6.goals + 0.2)  # pushed off again: it replans
    assert off.replan is not None and not off.arrived
    chasing = Controller(fig6, period=0.2, tolerance=0.05, hold_at_goal=False)
    chasing.step(0.0, fig6.starts)
    assert chasing.step(0.2, near).replan is not None


def test_under_a_turning_field_residual_steps_go_after_the_plan(fig6):
    """A measurement error leaves new (residual) steps in the shifted plan:
    without a turning field they go first; with one they go after the
    plan's own steps, so the field does not turn back for them."""
    from planner.closedloop.chain import _advance, _chain_of, _controls, _shifted

    plan = solve(fig6)
    chain = _advance(_chain_of(plan), 0.5 * plan.cost)
    n = fig6.n_robots
    rest = _controls(chain, n)
    measured = fig6.goals - rest.displacement() + np.random.default_rng(0).normal(0, 0.05, (n, 2))
    old = [float(chain[0].steps.headings[p.step]) for p in chain[0].pieces]
    for turning in (False, True):
        shifted = _shifted(chain, measured, fig6.goals, fig6.max_speeds, old[0], turning)
        table = _controls(shifted, n)
        assert np.allclose(measured + table.displacement(), fig6.goals, atol=1e-9)
        heads = [float(shifted[0].steps.headings[p.step]) for p in shifted[0].pieces]
        near_old = [min(abs(np.mod(h - o + np.pi / 2, np.pi) - np.pi / 2) for o in old) < 0.2
                    for h in heads]
        assert not all(near_old)  # the error did add a residual step
        if turning:  # the plan's own steps first, the residuals after
            assert near_old[:len(old)] == [True] * len(old)
        else:
            assert not near_old[0]


def _replans(scenario, positions, work_limit):
    """What a Controller records at each of ``positions`` (0.5 s apart), timing aside."""
    ctl = Controller(scenario, period=0.5, work_limit=work_limit)
    out = []
    for k, p in enumerate(positions):
        r = ctl.step(0.5 * k, p).replan
        out.append({key: v for key, v in r.to_dict().items() if key != "planning_time_s"})
    return out


@pytest.mark.slow
def test_under_a_work_limit_the_records_do_not_depend_on_the_clock(monkeypatch):
    # No plan exists, so every replan searches to the end of its budget
    # (optimal tries, then the waypoint fallback). Run it on this machine and
    # on one three times slower (every clock reading stretched): under the
    # work limit each replan's searches share work, not seconds, so every
    # record is the same; on the clock they are not.
    sc = _walled_in()
    fast = _replans(sc, [sc.starts] * 2, 300)
    assert [r["outcome"] for r in fast] == ["stop", "stop"]
    assert all("no plan in 300 units of work" in r["message"] for r in fast)
    import time

    real = time.perf_counter
    start = real()
    monkeypatch.setattr(time, "perf_counter", lambda: start + 3.0 * (real() - start))
    assert _replans(sc, [sc.starts] * 2, 300) == fast


def test_simulate_takes_a_replan_work_limit(tmp_path):
    out = tmp_path / "sim.json"
    assert _cli(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", "replan",
                 "--work-limit", "300", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["parameters"]["replan"]["work_limit"] == 300
    assert _cli(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--work-limit", "300",
                 "-o", str(out)]) == 2  # only with --policy replan
    assert _cli(["simulate", str(SCENARIOS_DIR / "fig6.yaml"), "--policy", "replan",
                 "--work-limit", "0", "-o", str(out)]) == 2


def _one_at_a_time_leg():
    """A leg that moves robot 0 along one heading while robot 1 stays parked
    at its goal, as a one-robot-at-a-time plan's legs do."""
    from planner.closedloop.chain import _Leg
    from planner.control.plan import Piece
    from planner.control.steps import optimal_steps

    goal = np.array([[0.0, 0.0], [5.0, 0.0]])
    steps = optimal_steps(np.array([[-3.0, -1.0], [0.0, 0.0]]))
    return goal, [_Leg(goal, steps, [Piece(j, float(steps.durations[j])) for j in range(steps.eta)])]


def test_a_parked_robot_a_millimetre_off_its_goal_stays_parked_in_the_shift():
    """Re-solved with the others, a parked robot's millimetre of residual
    sends it along every step of the leg and back (all robots run at full
    speed in the optimal steps): on the map scene, into the walls beside
    its parking place. Within ``park`` it stays where it is."""
    from planner.closedloop.chain import _controls, _shifted, _waypoint_error

    goal, chain = _one_at_a_time_leg()
    measured = goal + np.array([[-2.9, -0.9], [0.0, 0.001]])  # robot 1 drifted by 1 mm
    for park, parked in ((0.0, False), (0.005, True)):
        table = _controls(_shifted(chain, measured, goal, park=park), 2)
        travel = float(np.sum(np.abs(table.speeds[:, 1]) * table.durations))
        ends = measured + table.displacement()
        if parked:
            assert travel == 0.0 and np.allclose(ends[1], measured[1])
            assert np.allclose(ends[0], goal[0], atol=1e-9)  # the moving robot still ends on its goal
            assert _waypoint_error(_shifted(chain, measured, goal, park=park), measured, 2) \
                == pytest.approx(0.001)
        else:
            assert travel > 1.0 and np.allclose(ends, goal, atol=1e-9)
    # a robot the leg moves is always re-solved, however close it is
    moved = goal + np.array([[-0.001, 0.0], [0.0, 0.001]])
    table = _controls(_shifted(chain, moved, goal, park=0.005), 2)
    assert np.allclose(moved[0] + table.displacement()[0], goal[0], atol=1e-9)


def test_the_tail_is_recertified_when_the_first_leg_ends_off_its_waypoint():
    """The legs after the first were certified between waypoints; a first
    leg that ends e off its waypoint translates them by up to e, so the
    first leg alone is checked only while tail_margin >= margin + 2 e."""
    from planner.closedloop.contact import ContactChecker as _ContactChecker
    from planner.closedloop.chain import _Leg
    from planner.closedloop.replan import _Replanner
    from planner.control.plan import Piece
    from planner.control.steps import optimal_steps

    goal, chain = _one_at_a_time_leg()
    sc = Scenario.from_arrays([[-3.0, -1.0], [5.0, 0.0]], [[0.0, 0.0], [5.0, 3.0]], radii=0.1)
    tail_steps = optimal_steps(np.array([[0.0, 0.0], [0.0, -3.0]]))
    chain = chain + [_Leg(np.asarray(sc.goals, float), tail_steps, [Piece(0, float(tail_steps.durations[0]))])]
    replanner = _Replanner(sc, ReplanSettings(period=0.2, margin=0.1), _ContactChecker(sc), seed=0,
                           tolerance=0.01)
    replanner.tail_margin = 0.1
    on_waypoint = np.asarray(sc.starts, float)
    assert replanner.certify_chain(on_waypoint, chain, 0.1)[1]  # the first leg alone
    off = on_waypoint + np.array([[0.0, 0.0], [0.0, 0.01]])  # robot 1 parked 1 cm off
    cert, head = replanner.certify_chain(off, chain, 0.1)
    assert not head and cert.ok  # the whole chain, re-checked from where it really runs
    assert replanner.certify_chain(off, chain, 0.05)[1]  # 0.1 >= 0.05 + 2 x 0.01


def test_until_a_first_plan_is_found_every_replan_is_a_first_plan():
    """A first plan missed (here: none exists) is tried again at the next
    step with the first plan's time limit, not the period's share: nothing
    has moved yet."""
    sc = _walled_in()
    ctl = Controller(sc, period=0.2, time_limit=0.01, initial_time_limit=0.3)
    records = [ctl.step(t, sc.starts).replan for t in (0.0, 0.2)]
    assert [r.outcome for r in records] == [Outcome.STOP, Outcome.STOP]
    for r in records:
        assert "0.3 s" in r.message and "0.01 s" not in r.message


def test_trim_tail_drops_only_the_last_turns_made_for_millimetres():
    """_trim_tail drops the pieces at the end of the last leg that each need
    a turn, while what they move stays within the slack; a piece at the
    heading before it (no turn) and a chain of several legs stay."""
    from planner.closedloop.chain import _Leg, _trim_tail
    from planner.control.steps import optimal_steps

    offsets = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 1.0]])
    steps = optimal_steps(offsets)
    assert steps.eta == 3
    h = steps.headings
    big, tiny = 0.5, 1e-3
    leg = _Leg(np.zeros((3, 2)), steps, [Piece(0, big), Piece(1, tiny), Piece(2, tiny)])
    trimmed = _trim_tail([leg], float(h[0]), 0.01)
    assert [p.step for p in trimmed[0].pieces] == [0]
    # within the slack in all, not per piece
    assert [p.step for p in _trim_tail([leg], float(h[0]), 1.5e-3)[0].pieces] == [0, 1]
    assert _trim_tail([leg], float(h[0]), 1e-4)[0].pieces == leg.pieces
    same = _Leg(leg.goal, steps, [Piece(0, big), Piece(0, tiny)])  # no turn to save
    assert _trim_tail([same], float(h[0]), 0.01)[0].pieces == same.pieces
    assert _trim_tail([leg, leg], float(h[0]), 0.01) == [leg, leg]
    # from the field's heading, a first tiny piece off it goes too
    alone = _Leg(leg.goal, steps, [Piece(1, tiny)])
    assert _trim_tail([alone], float(h[0]), 0.01)[0].pieces == []


@pytest.mark.slow
def test_under_a_turning_field_the_last_millimetres_cost_no_quarter_turn(fig6):
    """fig6 with a field of 2 rad/s, SIGMA = 0.05, in work (the same run at
    any load): seed 16 used to take 1.25 x the plan's cost, turning the field
    away and back for the rest of two steps the measurement had merged and
    then by up to pi/2 for millimetres at the goals."""
    import dataclasses

    sc = fig6.with_settings(field=FieldSettings(2.0, None))
    sc = sc.with_settings(planner=dataclasses.replace(sc.planner, work_limit=2000))
    plan = solve(sc, work_limit=2000)
    settings = ReplanSettings(period=0.2, initial_time_limit=2.0, work_limit=100)
    r = simulate(sc, "replan", disturbance=Disturbance(gain_sigma=0.05, heading_sigma=0.05),
                 tolerance=0.01, seed=16, replan=settings)
    assert r.contacts == 0 and r.reached
    assert r.time_to_goal <= 1.2 * plan.cost


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", [("polygons", 11), ("hardware", 8), ("hardware", 14)])
def test_under_a_turning_field_slow_robots_and_late_corrections_stay_within_1_2(name, seed):
    """With a field of 2 rad/s at SIGMA = 0.05, in work (the same run at any
    load): polygons seed 11 and hardware seed 8 took 1.254 and 1.200 x the
    plan's cost (a robot of gain 0.9 at top speed fell behind in every row
    that turned the field; at the end the corrected table was rejected and
    the field stopped to turn); hardware seed 14 took 1.34 x when the
    correction found was applied without asking whether the shifted plan
    was cheaper."""
    import dataclasses

    sc = load_scenario(SCENARIOS_DIR / f"{name}.yaml")
    heading = sc.field.initial_heading if sc.field is not None else None
    sc = sc.with_settings(field=FieldSettings(2.0, heading))
    sc = sc.with_settings(planner=dataclasses.replace(sc.planner, work_limit=2000))
    plan = solve(sc, work_limit=2000)
    settings = ReplanSettings(period=0.2, initial_time_limit=2.0, work_limit=100)
    r = simulate(sc, "replan", disturbance=Disturbance(gain_sigma=0.05, heading_sigma=0.05),
                 tolerance=0.01, seed=seed, replan=settings)
    assert r.contacts == 0 and r.reached
    assert r.time_to_goal <= 1.2 * plan.cost
