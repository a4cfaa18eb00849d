"""One budget (issue 20): start-up outside the clock, a deterministic work
limit, and the slices the stages get. Answers depend on the input, not on
the machine."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

import planner
from planner import Status, budget as split, solve
from planner.budget import Amount, Budget, Limit
from planner.errors import DeadlineExceeded
from planner.planfile import plan_to_dict

from conftest import GENEROUS_S, SCENARIOS_DIR, work_flags, work_limits
from forked_cli import run_planner


def _untimed(value):
    """A plan file without its timing fields."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items()
                if k not in ("time_s", "gap_history", "command", "startup_s") and not k.endswith("_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


# ------------------------------------------------------------------ the object
def test_a_slice_spends_into_every_budget_it_was_cut_from():
    root = Budget.of(work_limit=1000)
    a = root.share(0.5)
    b = a.slice(Amount(math.inf, 100))
    b.charge(40)
    assert (b.spent, a.spent, root.spent) == (40, 40, 40)
    assert a.work_left == 460 and root.work_left == 960
    assert b.initial.work == 100 and a.initial.work == 500
    assert b.exhausted() is None
    with pytest.raises(DeadlineExceeded):
        b.check(split.Stage.SEARCH, 60)
    assert b.exhausted() is Limit.WORK and a.exhausted() is None


def test_shares_are_of_what_is_left_and_reservations_are_kept():
    root = Budget.of(work_limit=1000)
    root.charge(200)
    assert root.share(0.25).initial.work == 200
    assert root.less(Amount(0.0, 300)).initial.work == 500
    assert root.slice(Amount(0.0, 5000)).initial.work == 800  # never more than is left
    root.charge(900)
    late = root.extended(Amount(0.0, 30))  # a found plan keeps its certificate's grace
    assert root.exhausted() is Limit.WORK and late.initial.work == 30


def test_a_time_budget_has_no_work_dimension_and_the_reverse():
    timed = Budget.of(time_limit=60.0)
    assert not timed.by_work and timed.work_left == math.inf and timed.seconds_left <= 60.0
    worked = Budget.of(work_limit=10)
    assert worked.by_work and worked.seconds_left == math.inf
    assert worked.measure(Amount(1.0, 7.0)) == 7.0 and timed.measure(Amount(1.0, 7.0)) == 1.0
    assert Budget.of(time_limit=-1.0).exhausted() is Limit.TIME
    assert timed.describe() == "60 s" and worked.describe() == "10 units of work"


# ------------------------------------------------------------ work limit: same plan
@pytest.mark.parametrize("name", ["tunnel.yaml", "blocked.yaml", "gap_swap.yaml"])
def test_the_work_limit_gives_the_same_plan_however_slow_the_clock(monkeypatch, name):
    """Under a work limit no decision reads the clock: a clock that runs 50
    times slower than it should (every perf_counter() call costs 1 ms more)
    changes no byte of the plan, only its timing fields."""
    sc = planner.load_scenario(SCENARIOS_DIR / name)
    first = plan_to_dict(solve(sc, seed=2, **work_limits()))
    real, skew = time.perf_counter, [0.0]

    def slow():
        skew[0] += 1e-3
        return real() + skew[0]

    monkeypatch.setattr(time, "perf_counter", slow)
    again = solve(sc, seed=2, **work_limits())
    monkeypatch.undo()
    assert again.stats.extra["work"] == first["stats"]["work"]
    assert again.stats.extra["stopped_by"] == first["stats"]["stopped_by"]
    assert _untimed(plan_to_dict(again)) == _untimed(first)


def test_the_work_limit_gives_the_same_plan_file_in_another_process(tmp_path):
    scenario = SCENARIOS_DIR / "tunnel.yaml"
    files = []
    # a fresh interpreter, then one forked from a warm one: other hash seeds, other histories
    for k, run in enumerate((lambda argv: subprocess.run([sys.executable, "-m", "planner", *argv],
                                                         capture_output=True, text=True),
                             run_planner)):
        out = tmp_path / f"p{k}.json"
        res = run(["plan", str(scenario), "-o", str(out), *work_flags()])
        assert res.returncode == 0, res.stderr
        assert "work " in res.stdout and "start-up" in res.stdout
        files.append(json.loads(out.read_text()))
    assert files[0]["controls"] == files[1]["controls"]
    assert _untimed(files[0]) == _untimed(files[1])
    assert files[0]["stats"]["work"] > 0 and files[0]["planner"]["work_limit"] == work_limits()["work_limit"]


def test_the_plan_says_which_limit_ended_the_run():
    sc = planner.load_scenario(SCENARIOS_DIR / "tunnel.yaml")
    by_work = solve(sc, work_limit=20, time_limit=GENEROUS_S)  # tunnel needs hundreds
    assert by_work.stats.extra["stopped_by"] == "work"
    assert by_work.stats.extra["work"] >= 20
    assert by_work.scenario.planner.work_limit == 20
    quick = solve(planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]]), **work_limits())
    assert quick.status is Status.OPTIMAL and quick.stats.extra["stopped_by"] is None


def test_with_both_limits_the_time_limit_still_applies():
    # A work limit no run reaches, a time limit already spent by the time the
    # optimal stage starts its search: the time limit ends the run.
    sc = planner.load_scenario(SCENARIOS_DIR / "tunnel.yaml")
    plan = solve(sc, work_limit=10**12, time_limit=1e-9)
    assert plan.stats.extra["stopped_by"] == "time"
    assert plan.status is Status.NOT_FOUND


# ------------------------------------------------------------ settings, errors
def test_work_limit_in_the_planner_block_is_typed(write_yaml):
    text = """
        robots: [{{start: [0, 0], goal: [1, 1]}}]
        planner: {{work_limit: {value}}}
    """
    sc = planner.load_scenario(write_yaml(text.format(value=1234)))
    assert sc.planner.work_limit == 1234
    assert planner.load_scenario(write_yaml(text.format(value="null"))).planner.work_limit is None
    for bad, why in (("0", "int 0"), ("1.5", "float 1.5"), ("'many'", "the string 'many'"), ("true", "bool True")):
        why = r": must be an integer >= 1 \(units of work\), got " + why + "$"
        with pytest.raises(planner.ScenarioError, match=rf"planner\.work_limit.*{why}"):
            planner.load_scenario(write_yaml(text.format(value=bad)))
    with pytest.raises(planner.ScenarioError, match="work_limits"):
        planner.load_scenario(write_yaml("robots: [{start: [0, 0], goal: [1, 1]}]\n"
                                         "planner: {work_limits: 3}\n"))


def test_solve_checks_its_work_limit():
    sc = planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]])
    for bad in (0, -3, 2.5, True, "10"):
        with pytest.raises(planner.InputError, match="work_limit"):
            solve(sc, work_limit=bad)


@pytest.mark.parametrize("command", ["plan", "batch"])
def test_a_bad_work_limit_flag_is_one_line_and_exit_2(tmp_path, command):
    out = tmp_path / "out"
    res = run_planner([command, SCENARIOS_DIR / "fig1.yaml", "-o", out, "--work-limit", "0"])
    assert res.returncode == 2
    assert "--work-limit" in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------ start-up
@pytest.mark.timing  # a test of the time limit itself: what it covers (start-up does not count)
def test_fig1_at_half_a_second_is_optimal_in_a_fresh_process(tmp_path):
    """Importing the stack happens before the clock starts (issue 20: reading
    fig1 took 0.507 s of a 0.5 s limit in a fresh process)."""
    out = tmp_path / "p.json"
    res = subprocess.run([sys.executable, "-m", "planner", "plan", str(SCENARIOS_DIR / "fig1.yaml"),
                          "-o", str(out), "--time-limit", "0.5"], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    assert data["status"] == "optimal"
    command = data["stats"]["command"]
    assert command["startup_s"] > 0 and "start-up" in res.stdout
    assert command["time_limit_s"] == 0.5


def test_imports_between_stages_postpone_the_deadline():
    b = Budget.of(time_limit=10.0, work_limit=5)
    child = b.share(0.5)
    before = (b.deadline, child.deadline)
    child.postpone(2.0)
    assert child.deadline == before[1] + 2.0 and b.deadline == before[0] + 2.0
    assert b.postponed == child.postponed == 2.0


# ------------------------------------------------------------ the turning stage
def test_the_turning_stage_gets_its_slice_and_compares_candidates_with_rotations():
    sc = planner.load_scenario(SCENARIOS_DIR / "tunnel.yaml")
    with_field = sc.with_settings(field=planner.FieldSettings(2.0))
    plan = solve(with_field, seed=0, **work_limits())
    assert plan.success, plan.message
    assert planner.certify(with_field, plan.controls).ok
    again = solve(with_field, seed=0, **work_limits())
    assert again.controls.durations.tolist() == plan.controls.durations.tolist()


# ------------------------------------------------- how often the clock is read
def _spin(seconds: float) -> None:
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_tracing_checks_measures_the_cpu_between_two_checks_and_leaves_imports_out():
    b = Budget.of(work_limit=100)
    with split.tracing_checks() as gaps:
        b.check(split.Stage.SEARCH)
        _spin(0.05)
        b.check(split.Stage.SEARCH)  # a gap of 50 ms of CPU
        _spin(0.2)
        split.not_planning()  # what an import outside the clock does: no gap
        b.check(split.Stage.SEARCH)
    assert split._TRACE is None  # off again after the block
    [(where, gap)] = gaps.worst(5)
    assert where == f"{__name__}:test_tracing_checks_measures_the_cpu_between_two_checks_and_leaves_imports_out"
    assert gap.count == 2 and 0.05 <= gap.cpu < 0.2 and gap.since.startswith(where + ":")
    assert [place for place, _, _ in gaps.after(0.0)] == [where]


def test_legs_can_be_built_under_the_clock_alone():
    """The one-at-a-time plan's legs (thousands on a map) read the clock at
    every leg but charge no work, so work-limited plans stay the same."""
    from planner.control.plan import chain_controls, chain_legs

    configs = [np.zeros((2, 2)), np.ones((2, 2)), np.full((2, 2), 3.0)]
    b = Budget.of(work_limit=100)
    legs = chain_legs(configs, None, b, split.Stage.ONE_AT_A_TIME, 0)
    assert len(chain_controls(legs, b, split.Stage.ONE_AT_A_TIME, 0)) > 0
    assert len(legs) == 2 and b.spent == 0
    for build in (lambda late: chain_legs(configs, None, late, split.Stage.ONE_AT_A_TIME, 0),
                  lambda late: chain_controls(legs, late, split.Stage.ONE_AT_A_TIME, 0)):
        with pytest.raises(DeadlineExceeded) as exc:
            build(Budget.of(time_limit=-1.0))
        assert exc.value.stage is split.Stage.ONE_AT_A_TIME
