"""The cost model (planner.control.cost): what it charges, the schema and
plan-file fields that carry it, and the stages that rank plans by it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import Controls, Scenario, parse_scenario, solve
from planner.certificate import certify
from planner.control.cost import CostModel, count_heading_switches
from planner.control.plan import count_switches
from planner.control.turning import stop_and_turn
from planner.errors import PlanFileError, ScenarioError
from planner.planfile import read_plan, write_plan
from planner.problem.scenario import FieldSettings
from planner.control.plan import in_order_schedule
from planner.optimal import solve_optimal
from planner.control.steps import optimal_steps

from conftest import GENEROUS_S as GENEROUS, work_flags, work_limits


def random_table(rng, rows=7, n=3):
    return Controls(rng.uniform(-4, 4, rows), rng.uniform(0.0, 2.0, rows), rng.uniform(-1, 1, (rows, n)))


@pytest.mark.parametrize("seed", range(20))
def test_time_model_is_the_duration_and_a_field_charges_stop_and_turn(seed):
    rng = np.random.default_rng(seed)
    table = random_table(rng)
    assert CostModel().cost(table) == table.total_time  # exactly: today's ranking
    W = float(rng.uniform(0.3, 5.0))
    heading = None if seed % 2 else float(rng.uniform(-3, 3))
    model = CostModel(W, heading)
    st = stop_and_turn(table, W, heading)
    # an instant-jump table costs what its stop-and-turn table takes, and so does that table
    assert model.cost(table) == pytest.approx(st.total_time, rel=1e-12)
    parts = model.breakdown(st)
    assert parts.total == pytest.approx(st.total_time, rel=1e-12)
    assert parts.moving + parts.rotating == pytest.approx(parts.total, rel=1e-12)
    assert parts.moving == pytest.approx(float(table.durations.sum()), rel=1e-12)
    assert parts.switches == model.breakdown(table).switches == int(np.count_nonzero(st.turn_rates))


@pytest.mark.parametrize("seed", range(10))
def test_switch_cost_charges_each_switch_of_the_schedule(seed):
    rng = np.random.default_rng(seed)
    z = rng.uniform(-2, 2, (4, 2))
    steps = optimal_steps(z)
    order = rng.integers(0, steps.eta, 9)
    from planner.control.plan import Piece

    schedule = tuple(Piece(int(j), float(steps.durations[j]) / 3) for j in order)
    table = Controls.from_schedule(steps, schedule)
    model = CostModel(switch_cost=0.25)
    assert count_heading_switches(table) == count_switches(schedule)
    assert model.cost(table) == pytest.approx(table.total_time + 0.25 * count_switches(schedule))


def _field(**field):
    return parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 1]}], "field": field}).field


def test_field_schema_switch_cost():
    f = _field(switch_cost=0.2)
    assert f == FieldSettings(None, None, 0.2) and not f.turning
    assert _field(max_turn_rate=2.0, switch_cost=0.5) == FieldSettings(2.0, None, 0.5)
    assert _field(max_turn_rate=2.0).switch_cost == 0.0
    for bad, where in [({}, "field"), ({"switch_cost": -1}, "field.switch_cost"),
                       ({"switch_cost": float("nan")}, "field.switch_cost"),
                       ({"switch_cost": True}, "field.switch_cost"),
                       ({"switch_cost": 0.1, "initial_heading": 0.0}, "field.initial_heading")]:
        with pytest.raises(ScenarioError) as exc:
            _field(**bad)
        assert exc.value.field == where


# Three robots whose in-order schedule collides but whose straight motions
# keep apart: the in-order schedule repeated k times is optimal (3 k rows).
REPEATED = ([[0.49, 2.16], [1.18, 0.86], [2.89, 0.79]], [[-1.55, -0.49], [1.07, -1.55], [1.82, 1.42]])


def test_switch_cost_prefers_the_search_to_the_repeated_in_order_schedule():
    free = Scenario.from_arrays(*REPEATED, 0.3)
    repeated = solve_optimal(free, **work_limits())
    assert repeated.stats.planner == "repeated-in-order"  # today's plan, kept at switch cost 0
    sc = free.with_settings(field=FieldSettings(None, None, 0.1))
    plan = solve_optimal(sc, **work_limits(), seed=0)
    model = CostModel.of(sc)
    assert plan.success and certify(sc, plan.controls).ok
    assert np.isclose(plan.cost, plan.steps.cost)  # still optimal in time
    assert model.cost(plan.controls) <= model.cost(repeated.controls)
    assert plan.stats.switches < repeated.stats.switches


def test_plan_file_reports_and_checks_the_model_cost(tmp_path):
    sc = Scenario.from_arrays(*REPEATED, 0.3, field=FieldSettings(2.0, 0.0, 0.05))
    plan = solve(sc, **work_limits())
    assert plan.success
    write_plan(plan, tmp_path / "p.json")
    data = json.loads((tmp_path / "p.json").read_text())
    parts = data["model_cost"]
    want = CostModel(2.0, 0.0, 0.05).breakdown(plan.controls)
    assert parts == want.as_dict()
    assert parts["total"] == pytest.approx(plan.cost + 0.05 * parts["switches"])
    assert parts["moving"] + parts["rotating"] == pytest.approx(plan.cost)
    assert read_plan(tmp_path / "p.json").cost == plan.cost
    for key, value in [("total", parts["total"] + 1.0), ("switches", parts["switches"] + 1),
                       ("rotating", -1.0)]:
        bad = dict(data, model_cost=dict(parts, **{key: value}))
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(PlanFileError, match=f"model_cost.{key}"):
            read_plan(tmp_path / "bad.json")


def test_switch_cost_zero_keeps_todays_plan():
    """Without a field and at switch cost 0 the stages rank by duration: the
    same plan as with no field at all (same seed, a short deterministic case)."""
    sc = Scenario.from_arrays(*REPEATED, 0.3)
    a = solve(sc, **work_limits(), seed=3)
    b = solve(sc.with_settings(field=FieldSettings(None, None, 0.0)), **work_limits(), seed=3)
    assert a.cost == b.cost and len(a.controls) == len(b.controls)
    assert [p.step for p in a.schedule] == [p.step for p in b.schedule]
    assert in_order_schedule(a.steps)  # the steps are the same optimal ones


def test_under_a_field_the_plan_never_costs_more_than_one_at_a_time_stop_and_turn():
    """tunnel.yaml has no optimal plan; with a field the plan kept is never
    slower than the one-at-a-time plan turned stop-and-turn (which the
    planner certified), whatever the waves or the sweep found in time."""
    from pathlib import Path

    from planner import load_scenario

    root = Path(__file__).resolve().parent.parent
    sc = load_scenario(root / "scenarios" / "tunnel.yaml").with_settings(field=FieldSettings(2.0))
    plan = solve(sc, **work_limits())
    assert plan.success and certify(sc, plan.controls).ok
    one = plan.stats.extra.get("one_at_a_time_model_cost")
    if one is not None:
        assert plan.cost <= one * (1 + 1e-9)
    assert CostModel.of(sc).cost(plan.controls) == pytest.approx(plan.cost)  # its rotations are rows


@pytest.mark.parametrize("work", [150, 600, 3000])
def test_tunnel_with_a_field_keeps_a_certified_one_at_a_time_plan_at_any_work(work):
    """Issue 21: tunnel.yaml + a 2 rad/s field, however little work the
    plan gets (a loaded machine's 5 s), is planned: the one-at-a-time plan
    is certified early and its stop-and-turn is always the fall-back, so the
    plan costs at most that and needs few rows (no 500-switch waves)."""
    from pathlib import Path

    from planner import load_scenario

    root = Path(__file__).resolve().parent.parent
    sc = load_scenario(root / "scenarios" / "tunnel.yaml").with_settings(field=FieldSettings(2.0))
    plan = solve(sc, **work_limits(work))
    one = plan.stats.extra.get("one_at_a_time_model_cost")
    assert plan.success and one is not None
    assert plan.cost <= one * (1 + 1e-9) and len(plan.controls) <= 40
    assert certify(sc, plan.controls).ok


def test_search_under_a_field_never_simplifies_into_more_rotation():
    """The search's simplification under a field's rank (its rotation)
    keeps no replacement that turns more: the staircase it returns turns
    no more than the raw one, and on these instances less than the plain
    fewer-legs simplification does on at least one."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_search import colliding_instances

    from planner.budget import Budget
    from planner.coordination.search import search
    from planner.coordination.space import CoordinationSpace

    instances = colliding_instances(5, 25, etas=(4, 5, 6), n=7)
    lower = 0
    for q in (1, 22):
        space = CoordinationSpace.from_plan(instances[q])
        rank = CostModel(max_turn_rate=1.0).order_rank(space.steps.headings)
        raw, plain, ranked = (search(space, budget=Budget.of(GENEROUS, 3000), simplify=simplify,
                                     rank=r)
                              for simplify, r in ((False, None), (True, None), (True, rank)))
        assert raw.found and ranked.found and space.path_is_free(ranked.corners)

        turns = [rank([p.step for p in res.schedule]) for res in (raw, plain, ranked)]
        assert turns[2] <= turns[0] + 1e-9
        lower += turns[2] < turns[1] - 1e-9
    assert lower >= 1


def _plan_cli(*args):
    from forked_cli import run_planner

    return run_planner(["plan", *args], timeout=300)


def test_cli_switch_cost_reaches_the_plan_file(tmp_path):
    from pathlib import Path

    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "fig1.yaml"
    out = tmp_path / "p.json"
    res = _plan_cli(scenario, "-o", out, "--switch-cost", 0.25, *work_flags())
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["field"]["switch_cost"] == 0.25 and data["field"]["max_turn_rate"] is None
    assert data["model_cost"]["total"] == pytest.approx(data["cost"] + 0.25 * data["model_cost"]["switches"])
    assert read_plan(out).scenario.field == FieldSettings(None, None, 0.25)
    bad = tmp_path / "bad.json"
    for value in ("-1", "nan", "x"):
        res = _plan_cli(scenario, "-o", bad, "--switch-cost", value)
        assert res.returncode == 2 and not bad.exists()
        assert res.stderr.strip().count("\n") == 0 and "--switch-cost" in res.stderr


def test_a_field_with_only_a_switch_cost_lets_headings_jump_in_simulation():
    """The feedback law runs exactly as without a field; open loop and
    replan (whose plans the switch cost ranks) arrive without contact."""
    from planner import simulate

    sc = Scenario.from_arrays(*REPEATED, 0.3)
    costly = sc.with_settings(field=FieldSettings(None, None, 0.1))
    plain, charged = simulate(sc, "feedback", seed=1), simulate(costly, "feedback", seed=1)
    assert np.array_equal(plain.positions, charged.positions)
    for policy in ("open-loop", "replan"):
        res = simulate(costly, policy, seed=1)
        assert res.reached and res.contacts == 0


def test_waves_under_a_switch_cost_try_every_k_within_the_work_and_repeat_themselves():
    # With the duration the first k that fits is kept; under a switch cost
    # every k is tried, and under a work limit that loop ends on work, never
    # on the clock: the same work gives the same k tried and the same plan.
    from planner.budget import Budget
    from planner.fallback.waves import plan_waves

    from test_waves import swarm

    sc = swarm(5, n=20, eta=4, radius=0.2, obstacles=2)
    model = CostModel(switch_cost=0.5)
    first = plan_waves(sc, deadline=Budget.of(300.0, 10_000), seed=0)
    assert first.found and len(first.tried) == 1
    runs = {}
    for work in (10_000, 10_000, 30, 30):
        budget = Budget.of(300.0, work)
        res = plan_waves(sc, deadline=budget, seed=0, model=model)
        assert res.found and "found in" not in res.message  # no clock in the plan
        assert runs.setdefault(work, (res.tried, res.cost, budget.spent)) == (res.tried, res.cost,
                                                                              budget.spent)
    every, cut = runs[10_000][0], runs[30][0]
    assert len(every) > len(cut) > 1 and every[:len(cut)] == cut
    assert runs[30][2] == 30  # stopped by the work limit, all of it spent
