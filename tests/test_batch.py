"""Batch runner invariants: one row per run, isolation of bad runs, safe
interruption (kill -9, Ctrl-C) and rerun, OMPL logs, summaries, and a real
Dask cluster on loopback. No timed assertions."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.batch import (
    FAULT_ENV,
    RESULT_FIELDS,
    RunStatus,
    collect_scenarios,
    format_summary,
    load_records,
    plan_runs,
    run_batch,
    summarize,
)
from planner.batch import worker
from planner.errors import InputError
from planner.problem.generate import generate_family
from planner.planfile import read_plan

from conftest import work_flags, work_limits

#: Work enough for these small scenes (3 robots: 250 units at most, well
#: under a second here), so that their statuses depend on the input alone.
WORK = 300
#: Fault tests need a real time limit (the soft and hard guards are set
#: from it): the default 5 s, which the work limit keeps far from.
GUARDED = ["--work-limit", str(WORK), "--time-limit", "5"]

PLANNER = [sys.executable, "-m", "planner"]
PLAN_STATUSES = {"optimal", "feasible", "not_found"}


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory):
    """Two tiny families and one invalid file: 6 scenarios."""
    root = tmp_path_factory.mktemp("scenarios")
    generate_family("disk", 3, seed=1, outdir=root / "disk", robots=3, obstacles=1)
    generate_family("circle", 2, seed=1, outdir=root / "circle", robots=3)
    (root / "disk" / "broken.yaml").write_text("robots: [\n")
    return root


def _csv_rows(outdir: Path) -> list[dict]:
    with open(outdir / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _check_consistent(outdir: Path, n_runs: int) -> list[dict]:
    """Exactly one row per run, rows == records, plan files present, no temporaries."""
    rows = _csv_rows(outdir)
    keys = [r["scenario"] for r in rows]
    assert len(keys) == n_runs and len(set(keys)) == n_runs
    records = load_records(outdir)
    assert sorted(records) == sorted(keys)
    for row in rows:
        assert set(RESULT_FIELDS) <= set(row)
        if row["status"] in PLAN_STATUSES:
            assert read_plan(outdir / row["plan_file"]).status.value == row["status"]
    assert not [p for p in outdir.rglob("*") if ".tmp" in p.name]  # no temporary left
    return rows


def _run_cli(args, env_extra=None, **kw):
    env = {k: v for k, v in os.environ.items() if k != FAULT_ENV}
    env.update(env_extra or {})
    return subprocess.run(PLANNER + args, capture_output=True, text=True, env=env, timeout=120, **kw)


# ---------------------------------------------------------------------------
# Inputs, keys, seeds.


def test_inputs_files_folders_globs_and_keys(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "x.yaml").write_text("robots: []\n")
    (tmp_path / "a" / "y.yml").write_text("robots: []\n")
    paths = collect_scenarios([tmp_path / "a", str(tmp_path / "b" / "*.yaml"), tmp_path / "a" / "x.yaml"])
    assert [p.relative_to(tmp_path).as_posix() for p in paths] == ["a/x.yaml", "a/y.yml", "b/x.yaml"]
    specs = plan_runs(paths)
    assert [s.key for s in specs] == ["a__x", "y", "b__x"]  # same stem: parent folder prefix
    assert [s.family for s in specs] == ["a", "a", "b"]
    specs = plan_runs(paths[:1], repeat=3, seed=10)
    assert [(s.key, s.run_seed) for s in specs] == [("x.0", 10), ("x.1", 11), ("x.2", 12)]
    with pytest.raises(InputError, match="no such file"):
        collect_scenarios([tmp_path / "missing.yaml"])
    with pytest.raises(InputError, match="matches no file"):
        collect_scenarios([str(tmp_path / "*.nothing")])
    with pytest.raises(InputError, match="repeat"):
        plan_runs(paths, repeat=0)


def test_same_stem_same_folder_is_disambiguated(tmp_path):
    (tmp_path / "x.yaml").write_text("")
    (tmp_path / "x.yml").write_text("")
    keys = [s.key for s in plan_runs(collect_scenarios([tmp_path]))]
    assert len(set(keys)) == 2 and all(k.endswith(("x_yaml", "x_yml")) for k in keys)


# ---------------------------------------------------------------------------
# A local batch, rerun, OMPL logs, summary.


class _FakeTTY(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.slow
def test_local_batch_rows_rerun_logs_and_summary(scenarios, tmp_path):
    out = tmp_path / "out"
    tty = _FakeTTY()
    limits = work_limits(WORK)  # the statuses depend on the input alone
    result = run_batch([scenarios], out, workers=2, repeat=2, seed=7, progress=tty, **limits)
    assert result.total == result.ran == 12 and result.skipped == 0
    rows = _check_consistent(out, 12)
    by_key = {r["scenario"]: r for r in rows}
    assert by_key["broken.0"]["status"] == "invalid" and "broken.yaml" in by_key["broken.0"]["error"]
    assert {r["status"] for r in rows} <= {s.value for s in RunStatus}
    assert {int(r["seed"]) for k, r in by_key.items() if k.endswith(".1") and r["seed"]} == {8}
    assert all(r["n_robots"] == "3" for r in rows if r["status"] != "invalid")
    assert {r["family"] for r in rows} == {"disk", "circle"}
    assert "\r" in tty.getvalue() and "runs/s" in tty.getvalue() and "ETA" in tty.getvalue()

    # Rerun: everything is skipped and the table is unchanged.
    log = io.StringIO()
    again = run_batch([scenarios], out, workers=2, repeat=2, seed=7, progress=log, **limits)
    assert again.ran == 0 and again.skipped == 12
    assert _csv_rows(out) == rows
    assert "already done" in log.getvalue() and "\r" not in log.getvalue()
    # A changed seed redoes the runs it changes, in place.
    changed = run_batch([scenarios], out, workers=2, repeat=2, seed=8, **limits)
    assert changed.ran == 12 and changed.skipped == 0
    assert {r["seed"] for r in _check_consistent(out, 12) if r["scenario"].endswith(".0")} == {"8"}
    run_batch([scenarios], out, workers=2, repeat=2, seed=7, **limits)  # back to seed 7
    # Under the work limit the runs are reproducible: back at seed 7 the
    # table is the first one again, timing columns aside.
    timing = ("planning_time_s", "wall_time_s")
    rows = _check_consistent(out, 12)
    assert {r["scenario"]: {k: v for k, v in r.items() if k not in timing} for r in rows} == \
        {key: {k: v for k, v in r.items() if k not in timing} for key, r in by_key.items()}
    assert {r["seed"] for r in rows if r["scenario"].endswith(".0")} == {"7"}
    planned = [r for r in rows if r["status"] in PLAN_STATUSES]
    assert planned and all(r["work_limit"] == str(limits["work_limit"]) and int(r["work"]) > 0
                           and r["stopped_by"] in ("", "work") for r in planned)

    # OMPL benchmark logs, parsed back with the grammar of ompl_benchmark_statistics.py.
    logs = {p.stem: _read_ompl_log(p) for p in (out / "ompl").glob("*.log")}
    assert set(logs) == {"disk", "circle"}
    for family, exp in logs.items():
        fam_rows = [r for r in rows if r["family"] == family]
        assert exp["name"] == family and len(exp["runs"]) == len(fam_rows)
        status = exp["enums"]["status"]
        assert sorted(status[int(run["status"])] for run in exp["runs"]) == \
            sorted(r["status"] for r in fam_rows)
        assert all(run["solved"] == str(int(status[int(run["status"])] in ("optimal", "feasible")))
                   for run in exp["runs"])

    summary = {s.family: s for s in summarize(out)}
    assert summary["disk"].runs == 8 and summary["circle"].runs == 4
    for fam, s in summary.items():
        fam_rows = [r for r in rows if r["family"] == fam]
        assert s.solved == sum(r["status"] in ("optimal", "feasible") for r in fam_rows)
    text = format_summary(summarize(out))
    assert text.splitlines()[0].split()[:3] == ["family", "runs", "success"]
    cli = _run_cli(["summarize", str(out)])
    assert cli.returncode == 0 and "disk" in cli.stdout and "circle" in cli.stdout


@pytest.mark.slow
def test_ompl_logs_load_with_ompls_own_parser(scenarios, tmp_path):
    tools = pytest.importorskip("ompl.tools")
    import sqlite3

    out = tmp_path / "out"
    run_batch([scenarios], out, workers=2, time_limit=0.3)
    rows = _csv_rows(out)
    db = tmp_path / "benchmark.db"
    tools.readBenchmarkLog(str(db), sorted(str(p) for p in (out / "ompl").glob("*.log")), False)
    with sqlite3.connect(db) as conn:
        exps = dict(conn.execute("SELECT name, runcount FROM experiments"))
        assert exps == {"circle": 2, "disk": 4}
        runs = conn.execute("SELECT e.name, r.solved, en.description, r.best_cost FROM runs r "
                            "JOIN experiments e ON r.experimentid = e.id JOIN enums en "
                            "ON en.name = 'status' AND en.value = r.status").fetchall()
    assert sorted((f, d) for f, _, d, _ in runs) == sorted((r["family"], r["status"]) for r in rows)
    assert all(bool(solved) == (d in ("optimal", "feasible")) for _, solved, d, _ in runs)
    assert all((cost is not None) == bool(solved) for _, solved, _, cost in runs)



@pytest.mark.parametrize("failure", ["timeout", "error"])
def test_a_run_stopped_while_writing_its_plan_claims_no_plan(failure, monkeypatch, tmp_path):
    """The soft guard (or an I/O error) can strike inside ``write_plan``,
    after planning succeeded: the row must then say timeout (or error)
    with no cost and no plan file, not a solved run without its file."""
    def stopped(plan, path):
        raise worker._RunTimeout() if failure == "timeout" else OSError("disk full")

    monkeypatch.setattr(worker, "write_plan", stopped)
    task = {"key": "fig1", "scenario": str(Path("scenarios/fig1.yaml").resolve()),
            "family": "shipped", "repeat": 0, "seed": 0, "time_limit": None,
            "optimal_only": None, "work_limit": 3000, "plan_path": str(tmp_path / "fig1.json")}
    row = worker.run_one(task)
    assert row["status"] == failure
    assert row["cost"] is None and row["optimality_gap"] is None
    assert row["plan_file"] == "" and not (tmp_path / "fig1.json").exists()
    assert row["error"]

def _read_ompl_log(path: Path) -> dict:
    """A reader following ompl.tools.readBenchmarkLog's grammar (no SQLite)."""
    lines = iter(path.read_text().splitlines())

    def value(index, expected):
        tokens = next(lines).split()
        for i, tok in expected.items():
            assert tokens[i] == tok, (tokens, expected)
        return tokens[index]

    assert next(lines).split()[1] == "version"
    exp = {"name": value(-1, {0: "Experiment"})}
    value(-1, {0: "Running"})
    assert next(lines).startswith("Starting")
    assert next(lines).startswith("<<<|")
    while not next(lines).startswith("|>>>"):
        pass
    value(0, {-2: "random", -1: "seed"})
    float(value(0, {-3: "seconds", -2: "per", -1: "run"}))
    float(value(0, {-3: "MB", -2: "per", -1: "run"}))
    int(value(0, {-3: "runs", -2: "per", -1: "planner"}))
    float(value(0, {-3: "collect", -2: "the", -1: "data"}))
    exp["enums"] = {}
    for _ in range(int(value(0, {-2: "enum"}))):
        name, *descriptions = next(lines).split("|")
        exp["enums"][name] = descriptions
    assert int(value(0, {-1: "planners"})) == 1
    exp["planner"] = next(lines)
    for _ in range(int(next(lines).split()[0])):
        next(lines)
    names = ["_".join(next(lines).split()[:-1]) for _ in range(int(next(lines).split()[0]))]
    exp["runs"] = []
    for _ in range(int(next(lines).split()[0])):
        values = next(lines).split("; ")[:-1]
        assert len(values) == len(names)
        exp["runs"].append(dict(zip(names, values)))
    assert next(lines).strip() == "."
    return exp


# ---------------------------------------------------------------------------
# Isolation: invalid, error, crash, timeout; exit 0.


@pytest.mark.slow
def test_faults_become_rows_and_the_batch_goes_on(scenarios, tmp_path):
    out = tmp_path / "out"
    fault = "crash:disk-0000;hang:disk-0001;sleep:disk-0002;raise:circle-0000"
    proc = _run_cli(["batch", str(scenarios), "-o", str(out), "--workers", "2", *GUARDED],
                    {FAULT_ENV: fault})
    assert proc.returncode == 0, proc.stderr
    rows = {r["scenario"]: r for r in _check_consistent(out, 6)}
    assert rows["disk-0000"]["status"] == "crashed" and rows["disk-0000"]["attempts"] == "2"
    assert rows["disk-0001"]["status"] == "timeout" and "killed" in rows["disk-0001"]["error"]
    assert rows["disk-0002"]["status"] == "timeout" and "interrupted" in rows["disk-0002"]["error"]
    assert rows["circle-0000"]["status"] == "error" and "injected" in rows["circle-0000"]["error"]
    assert rows["broken"]["status"] == "invalid"
    assert rows["circle-0001"]["status"] in PLAN_STATUSES  # innocent bystanders are planned
    assert "planner batch: [" in proc.stderr  # plain log lines when not a terminal


@pytest.mark.slow
def test_a_first_run_that_crashes_is_recorded_not_fatal(scenarios, tmp_path):
    out = tmp_path / "out"
    first = plan_runs(collect_scenarios([scenarios]))[0].key
    proc = _run_cli(["batch", str(scenarios), "-o", str(out), "--workers", "1", *GUARDED],
                    {FAULT_ENV: f"crash:{first}"})
    assert proc.returncode == 0, proc.stderr
    rows = _check_consistent(out, 6)
    assert [r["status"] for r in rows if r["status"] in ("crashed", "error", "timeout")] == ["crashed"]
    assert next(r for r in rows if r["scenario"] == first)["status"] == "crashed"


# ---------------------------------------------------------------------------
# Interruption: kill -9 of the whole process group, Ctrl-C; then rerun.


def _wait_for_records(out: Path, n: int, proc, timeout=60.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and proc.poll() is None:
        if len(list((out / "runs").glob("*.json"))) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"batch did not record {n} runs")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_interrupt_then_rerun_gives_one_row_per_run(scenarios, tmp_path, sig):
    # 6 scenarios x 3 repeats: enough runs left after the third record that a
    # loaded machine cannot finish them all before the signal arrives.
    runs = 18
    out = tmp_path / "out"
    args = ["batch", str(scenarios), "-o", str(out), "--workers", "2", "--repeat", "3",
            "--time-limit", "0.3"]
    env = dict(os.environ, **{FAULT_ENV: "slow:*"})
    # A suite started in the background (`make test &`) inherits SIGINT
    # ignored, and so would the batch: give it the default disposition.
    proc = subprocess.Popen(PLANNER + args, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for_records(out, 3, proc)
        os.killpg(proc.pid, sig)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        rows = _csv_rows(out)  # a clean stop leaves the table of the finished runs
        assert sorted(r["scenario"] for r in rows) == sorted(load_records(out))
    done = set(load_records(out))
    assert 3 <= len(done) < runs
    rerun = _run_cli(args)
    assert rerun.returncode == 0, rerun.stderr
    rows = _check_consistent(out, runs)
    assert f"{len(done)} of {runs} runs already done" in rerun.stderr
    assert len(rows) == runs


# ---------------------------------------------------------------------------
# A real Dask cluster on loopback: one scheduler, two worker processes.


@pytest.fixture
def dask_cluster(tmp_path):
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed next to this Python")
    sched_file = tmp_path / "scheduler.json"
    logs = open(tmp_path / "dask.log", "w")
    common = {"stdout": logs, "stderr": subprocess.STDOUT, "cwd": tmp_path}
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)], **common)]
    try:
        t_end = time.monotonic() + 30
        while not sched_file.exists() or not sched_file.read_text().strip():
            if time.monotonic() > t_end or procs[0].poll() is not None:
                raise AssertionError("dask scheduler did not start")
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(dask), "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--no-dashboard", "--memory-limit", "0", "--no-nanny"], **common))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=30)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        logs.close()


@pytest.mark.slow
def test_dask_cluster_matches_local_run(scenarios, tmp_path, dask_cluster):
    local, remote = tmp_path / "local", tmp_path / "remote"
    args = [str(scenarios), *work_flags(), "--seed", "3"]  # the same plans on any worker
    assert _run_cli(["batch", *args, "-o", str(local), "--workers", "1"]).returncode == 0
    proc = _run_cli(["batch", *args, "-o", str(remote), "--scheduler", dask_cluster])
    assert proc.returncode == 0, proc.stderr
    local_rows = {r["scenario"]: r for r in _check_consistent(local, 6)}
    remote_rows = {r["scenario"]: r for r in _check_consistent(remote, 6)}
    for key, row in local_rows.items():
        other = remote_rows[key]
        for field in ("seed", "eta", "optimal_cost", "lower_bound", "n_robots"):
            assert other[field] == row[field], (key, field)
        assert (other["status"], other["cost"]) == (row["status"], row["cost"]), key


@pytest.mark.slow
def test_cli_bad_arguments_exit_2(scenarios, tmp_path):
    proc = _run_cli(["batch", str(tmp_path / "nothing.yaml"), "-o", str(tmp_path / "o")])
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no such file" in proc.stderr
    proc = _run_cli(["batch", str(scenarios), "-o", str(tmp_path / "o"), "--time-limit", "-1"])
    assert proc.returncode == 2 and "--time-limit" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_new_columns_come_after_the_old_ones():
    # readers of results.csv by position (the columns before issue 20) keep working
    old = ("scenario", "family", "repeat", "seed", "status", "cost", "optimal_cost", "lower_bound",
           "optimality_gap", "eta", "n_robots", "n_obstacles", "planning_time_s", "wall_time_s",
           "collision_checks", "switches", "planner", "time_limit", "optimal_only", "attempts",
           "message", "error", "scenario_path", "plan_file")
    assert RESULT_FIELDS[:len(old)] == old
    assert RESULT_FIELDS[len(old):] == ("work_limit", "work", "stopped_by")
