"""The portfolio on a process pool (issue 22 item 4): deterministic under the work limit."""

from __future__ import annotations

import json

import pytest

import planner
from planner.control.cost import CostModel
from planner.planfile import plan_to_dict
from planner.portfolio import Pool, candidate_seeds, rank, solve_portfolio
from planner.problem.scenario import ScenarioError
from conftest import GENEROUS_S, SCENARIOS_DIR
from forked_cli import run_planner

pytestmark = pytest.mark.xdist_group("portfolio")  # one worker starts the pools once

WORK = 400  # enough for tunnel's one-at-a-time plan, little enough to be quick
_TIMING = {"time_s", "gap_history", "command", "startup_s", "stopped_by"}


def _untimed(value):
    """A plan file's content without its timing fields (as bench_determinism.py compares)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in _TIMING and not k.endswith("_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


@pytest.fixture(scope="module")
def pools():
    with Pool(2) as two, Pool(1) as one:
        yield {1: one, 2: two}


@pytest.fixture(scope="module")
def tunnel():
    return planner.load_scenario(SCENARIOS_DIR / "tunnel.yaml")


def test_the_plan_kept_is_the_best_candidate_by_rank_not_by_arrival(pools, tunnel):
    seeds = candidate_seeds(5, 3)
    alone = [planner.solve(tunnel, seed=s, work_limit=WORK, time_limit=GENEROUS_S) for s in seeds]
    model = CostModel.of(tunnel)
    want = min(range(3), key=lambda k: rank(alone[k], model, k))
    files = []
    for workers in (2, 1, 2):  # one worker: the candidates finish in index order; two: any order
        plan = solve_portfolio(tunnel, candidates=3, seed=5, work_limit=WORK, time_limit=GENEROUS_S,
                               pool=pools[workers])
        assert plan.stats.extra["portfolio"]["kept"] == want
        assert plan.stats.extra["portfolio"]["seeds"] == list(seeds)
        assert plan.controls.speeds.tolist() == alone[want].controls.speeds.tolist()
        assert plan.scenario.planner.seed == 5 and plan.scenario.planner.portfolio == 3
        files.append(json.dumps(_untimed(plan_to_dict(plan)), sort_keys=True))
    assert files[0] == files[1] == files[2]  # the same plan file, bit for bit, whatever finished first


def test_candidate_zero_is_the_plain_solve_so_the_portfolio_is_never_worse(pools, tunnel):
    plain = planner.solve(tunnel, seed=0, work_limit=WORK, time_limit=GENEROUS_S)
    plan = solve_portfolio(tunnel, candidates=2, seed=0, work_limit=WORK, time_limit=GENEROUS_S,
                           pool=pools[2])
    model = CostModel.of(tunnel)
    assert plain.success and plan.success
    assert model.cost(plan.controls) <= model.cost(plain.controls)
    assert plan.stats.extra["portfolio"]["statuses"][0] == plain.status.value
    assert planner.certify(tunnel, plan.controls).ok


def test_rank_puts_certified_then_optimal_then_cheaper_then_lower_index(tunnel):
    model = CostModel.of(tunnel)
    plan = planner.solve(tunnel, work_limit=WORK, time_limit=GENEROUS_S)
    assert rank(plan, model, 3) < rank(None, model, 0)
    assert rank(plan, model, 0) < rank(plan, model, 1)


@pytest.mark.parametrize("bad", [0, 65, True, "2", 1.5])
def test_a_bad_portfolio_key_names_the_field(write_yaml, bad):
    path = write_yaml(f"robots: [{{start: [0, 0], goal: [1, 1]}}]\nplanner: {{portfolio: {json.dumps(bad)}}}\n")
    with pytest.raises(ScenarioError, match="planner.portfolio"):
        planner.load_scenario(path)


def test_the_cli_flag_plans_with_the_portfolio_and_records_it(tmp_path):
    out = tmp_path / "plan.json"
    run = run_planner(["plan", SCENARIOS_DIR / "fig1.yaml", "-o", out, "--portfolio", "2",
                       "--work-limit", "3000", "--time-limit", "300"])
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    assert data["planner"]["portfolio"] == 2
    assert data["stats"]["portfolio"]["candidates"] == 2
    bad = run_planner(["plan", SCENARIOS_DIR / "fig1.yaml", "-o", tmp_path / "x.json", "--portfolio", "0"])
    assert bad.returncode == 2 and "--portfolio" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.json").exists()
