"""`planner export`: the sampled command stream, through the real CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from planner import solve
from planner.planfile import read_plan, write_plan
from planner.problem.scenario import load_scenario

from conftest import SCENARIOS_DIR, work_limits
from forked_cli import run_planner


def run(*args):
    return run_planner(["export", *args])


@pytest.fixture(scope="module")
def plan_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("plans")
    out = {}
    for name in ("hardware", "fig1"):
        plan = solve(load_scenario(SCENARIOS_DIR / f"{name}.yaml"), **work_limits())
        write_plan(plan, d / f"{name}.json")
        out[name] = d / f"{name}.json"
    return out


def velocity_at(ctl, t):
    """The plan's commanded velocity of every robot at time t (n, 2)."""
    starts = ctl.start_times
    live = np.flatnonzero(ctl.durations > 0)
    k = live[max(int(np.searchsorted(starts[live], t, side="right")) - 1, 0)]
    h = ctl.headings[k] + ctl.turn_rates[k] * (t - starts[k])
    return ctl.speeds[k][:, None] * np.array([np.cos(h), np.sin(h)])


@pytest.mark.slow
@pytest.mark.parametrize("name,rate", [("hardware", 20.0), ("fig1", 7.0)])
def test_exported_stream_is_the_plan_sampled(tmp_path, plan_files, name, rate):
    out = tmp_path / "commands.csv"
    res = run(plan_files[name], "--rate", rate, "-o", out)
    assert res.returncode == 0, res.stderr
    rows = list(csv.reader(out.open()))
    plan = read_plan(plan_files[name])
    n = plan.scenario.n_robots
    assert rows[0] == ["t", "field_angle"] + [f"speed_{i + 1}" for i in range(n)]
    table = np.array(rows[1:], dtype=float)
    t, angle, speeds = table[:, 0], table[:, 1], table[:, 2:]
    np.testing.assert_allclose(np.diff(t[:-1]), 1 / rate)
    assert t[0] == 0.0 and t[-1] == pytest.approx(plan.cost) and np.all(speeds[-1] == 0)
    ctl = plan.controls
    for k in range(len(t) - 1):
        want = velocity_at(ctl, t[k])
        got = speeds[k][:, None] * np.array([np.cos(angle[k]), np.sin(angle[k])])
        np.testing.assert_allclose(got, want, atol=1e-9)
    b = plan.scenario.max_speeds
    assert np.all(np.abs(speeds) <= b * (1 + 1e-12))
    if plan.scenario.field is not None:  # continuous: no jump beyond W per sample
        W = plan.scenario.field.max_turn_rate
        assert np.all(np.abs(np.diff(angle)) <= W / rate + 1e-9)
        assert angle[0] == plan.scenario.field.initial_heading
    else:  # instant jumps, but never by pi: speeds flip instead
        assert np.all(np.abs(np.diff(angle)) < np.pi / 2 + 1e-12)


@pytest.mark.parametrize("args,flag", [(["--rate", "0"], "--rate"), (["--rate", "nan"], "--rate"),
                                       (["--rate", "1e12"], "--rate"), ([], "--rate"),
                                       (["--rate", "5", "--bogus"], "--bogus")])
def test_bad_flags_exit_2_naming_the_flag(tmp_path, plan_files, args, flag):
    out = tmp_path / "c.csv"
    argv = [plan_files["fig1"], *args]
    if "-o" not in args:
        argv += ["-o", out]
    res = run(*argv)
    assert res.returncode == 2
    assert flag in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr and not out.exists()
