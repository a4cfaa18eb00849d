"""Hostile input through the real command line: every case ends with exit 2,
one line on stderr naming the problem, no traceback, no numpy repr, and
nothing written or overwritten. Then the library's argument checks, the
honest records, and a batch driver killed with kill -9.

The CLI cases run concurrently (each is its own ``planner`` process, forked
from one that has started up: tests/forked_cli.py), once per session, and
each parametrized test asserts its own case.
"""

from __future__ import annotations

import copy
import functools
import importlib
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import planner
from planner import (Controls, DiskObstacle, Scenario, Status, certify, load_scenario, optimal_steps,
                     parse_scenario, solve)
from planner._atomic import write_all_or_none
from planner.errors import InputError, ScenarioError
from planner.closedloop.feedback import Disturbance
from planner.planfile import plan_to_dict
from planner._checks import MAX_TIME_LIMIT
from planner.optimal import solve_optimal

from conftest import work_limits
from forked_cli import run_many

PLANNER = [sys.executable, "-m", "planner"]

GOOD = ("robots:\n"
        "  - {start: [0, 0], goal: [1, 0], radius: 0.1}\n"
        "  - {start: [0, 1], goal: [1, 1.5], radius: 0.1}\n")


@functools.cache
def _plan() -> dict:
    """The plan file of GOOD, which the plan-file cases edit (planned when a
    case first needs it, not when the module is collected)."""
    import yaml

    return plan_to_dict(solve(parse_scenario(yaml.safe_load(GOOD)), time_limit=1))


def _edited(edit) -> str:
    data = copy.deepcopy(_plan())
    edit(data)
    return json.dumps(data)


def _set(path, value):
    def edit(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


def _swap_schedule(data):
    data["schedule"] = data["schedule"][::-1]


def _idle_control_row(data):
    data["controls"].append({"heading": 0.0, "duration": 100.0, "speeds": [0.0, 0.0]})


def _idle_schedule_and_row(data):
    _idle_control_row(data)
    data["schedule"].append({"step": 0, "duration": 100.0, "leg": 0})
    c = data["controls"][-1]
    c["heading"], c["speeds"] = data["steps"][0]["heading"], data["steps"][0]["speeds"]


@functools.cache
def _not_found_plan() -> str:
    """blocked.yaml's plan: proved impossible, its in-order table collides."""
    sc = load_scenario(Path(__file__).resolve().parent.parent / "scenarios" / "blocked.yaml")
    plan = solve(sc, time_limit=1.5, optimal_only=True)
    assert plan.status.value == "not_found"
    return json.dumps(plan_to_dict(plan))


#: A field turning at most 1 rad/s from heading 0; the goal is reached by
#: 1 s at heading 0 and 1 s at JUMP (an instant jump the field cannot make).
JUMP = 0.785
FIELD_SCENE = {"robots": [{"start": [0, 0], "goal": [1 + float(np.cos(JUMP)), float(np.sin(JUMP))],
                           "radius": 0.1}],
               "field": {"max_turn_rate": 1.0, "initial_heading": 0.0}}


def _jump_rows(hidden: float):
    """The jump table, with a zero-length row of heading ``hidden`` between
    (a heading of 1e12 made the continuity tolerance 1e3 rad)."""
    return [{"heading": 0.0, "duration": 1.0, "speeds": [1.0], "turn_rate": 0.0},
            {"heading": hidden, "duration": 0.0, "speeds": [0.0], "turn_rate": 0.0},
            {"heading": JUMP, "duration": 1.0, "speeds": [1.0], "turn_rate": 0.0}]


@functools.cache
def _jumping_field_plan() -> str:
    data = json.loads(json.dumps(plan_to_dict(solve(parse_scenario(FIELD_SCENE), time_limit=1))))
    data["controls"] = _jump_rows(1e12)
    data["cost"] = 2.0
    data["optimality_gap"] = 2.0 / data["optimal_cost"] - 1.0
    data.pop("model_cost", None)  # optional; only the jump is wrong
    return json.dumps(data)


def _giant() -> str:
    """The plan file with an integer of 5001 digits (json.dumps of a plan never writes one)."""
    return json.dumps(_plan()).replace('"time_s": ', '"time_s": 1' + "0" * 5000 + ', "_": ', 1)


def _fifo(tmp: Path, name: str) -> str:
    path = tmp / name
    os.mkfifo(path)
    return str(path)


def _sparse(tmp: Path, name: str, size: int) -> str:
    path = tmp / name
    with open(path, "wb") as fh:
        fh.truncate(size)
    return str(path)


def _png(tmp: Path, name: str, width: int, height: int) -> str:
    """A one-bit PNG claiming width x height pixels; its data holds at most
    1000 rows (a refusal must come from the header, before decoding)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    rows = zlib.compress((b"\0" + b"\xff" * ((width + 7) // 8)) * min(height, 1000))
    header = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    path = tmp / name
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", rows) + chunk(b"IEND", b""))
    return str(path)


def _map_scenario(tmp: Path, image: str) -> str:
    return _file(tmp, "s.yaml", f"map: {image}\nrobots:\n  - {{start: [0.5, 0.5], goal: [1.5, 0.5]}}\n")


def _file(tmp: Path, name: str, text: str) -> str:
    path = tmp / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


# (id, setup(tmp) -> argv, needle in the one stderr line). Paths are relative
# to the case's own folder, which is the working directory.
CASES = [
    # outputs that are inputs or each other
    ("plan-o-is-input", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "s.yaml"], "is the scenario file"),
    ("plan-csv-is-input", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--csv", "s.yaml"],
     "is the scenario file"),
    ("plan-plot-is-o", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "out.png", "--plot", "out.png"],
     "is also the output -o"),
    ("plan-csv-is-o", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--csv", "./p.json"],
     "is also the output -o"),
    ("plan-o-via-symlink", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o",
                                      (os.symlink("s.yaml", t / "link.yaml"), "link.yaml")[1]],
     "is the scenario file"),
    ("simulate-o-is-input", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "s.yaml"],
     "is the scenario file"),
    ("simulate-csv-is-o", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--csv", "r.json"],
     "is also the output -o"),
    ("render-o-is-input", lambda t: ["render", _file(t, "p.png", json.dumps(_plan())), "-o", "p.png"],
     "is the plan file"),
    ("export-o-is-input", lambda t: ["export", _file(t, "p.json", json.dumps(_plan())), "--rate", "10",
                                     "-o", "p.json"], "-o: p.json is the plan file"),
    ("export-o-via-symlink", lambda t: ["export", _file(t, "p.json", json.dumps(_plan())), "--rate", "10", "-o",
                                        (os.symlink("p.json", t / "link.csv"), "link.csv")[1]],
     "-o: link.csv is the plan file"),
    ("export-o-missing-dir", lambda t: ["export", _file(t, "p.json", json.dumps(_plan())), "--rate", "10",
                                        "-o", "no/c.csv"], "does not exist"),
    # a later output that cannot be written: nothing at all is written
    ("plan-csv-missing-dir", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--csv", "no/c.csv"],
     "does not exist"),
    ("plan-plot-missing-dir", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--plot", "no/f.png"],
     "does not exist"),
    ("plan-plot-under-a-file", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json",
                                          "--plot", _file(t, "f", "x") + "/f.png"], "does not exist"),
    # files that are not scenario files
    ("deep-yaml", lambda t: ["plan", _file(t, "s.yaml", "robots: " + "[" * 3000 + "]" * 3000 + "\n"),
                             "-o", "p.json"], "nested too deeply"),
    ("deep-yaml-mapping", lambda t: ["plan", _file(t, "s.yaml", "a: " * 3000 + "1\n"), "-o", "p.json"],
     "s.yaml"),
    ("dev-zero", lambda t: ["plan", "/dev/zero", "-o", "p.json"], "not a regular file"),
    ("fifo", lambda t: ["plan", _fifo(t, "s.yaml"), "-o", "p.json"], "not a regular file"),
    ("huge-scenario", lambda t: ["plan", _sparse(t, "s.yaml", 33 * 2 ** 20), "-o", "p.json"], "MiB limit"),
    ("scenario-is-dir", lambda t: ["plan", (os.mkdir(t / "d"), "d")[1], "-o", "p.json"], "is a directory"),
    ("yaml-anchor-block-is-unknown", lambda t: ["plan", _file(t, "s.yaml", "base: &b {radius: 0.1}\n"),
                                                "-o", "p.json"], "base: unknown key"),
    ("point-element", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("[0, 1]", "[0, one]")), "-o", "p.json"],
     "robots[1].start[1]: must be a finite number, got the string 'one'"),
    ("point-element-inf", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("[0, 1]", "[0, .inf]")), "-o", "p.json"],
     "robots[1].start[1]: must be a finite number, got float inf"),
    ("giant-radius", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("0.1}", "1" + "0" * 400 + "}", 1)),
                                "-o", "p.json"],
     "robots[0].radius: must be a finite number >= 0, got an int of about 401 digits"),
    ("radius-beyond-float-squares", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("0.1}", "1e200}", 1)),
                                               "-o", "p.json"], "robots[0].radius: the scene's extent"),
    ("radius-1e308", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("0.1}", "1e308}", 1)),
                                "-o", "p.json"], "robots[0].radius: the scene's extent"),
    ("far-away", lambda t: ["plan", _file(t, "s.yaml", GOOD.replace("[0, ", "[1e12, ").replace("[1, ", "[1000000000001, ")),
                            "-o", "p.json"], "resolved by float64 only"),
    ("polygon-at-1e308", lambda t: ["plan", _file(t, "s.yaml", GOOD + "obstacles: [{polygon: [[1e308, 1e308], "
                                                          "[-1e308, 1e308], [0, -1e308]]}]\n"), "-o", "p.json"],
     "coordinates beyond 1e+150"),
    ("seed-too-big", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--seed", str(2 ** 64)],
     "--seed: must be an integer >= 0 and < 2**64, got int 18446744073709551616"),
    ("time-limit-nan", lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--time-limit", "nan"],
     "--time-limit: must be a finite number > 0 (seconds), got float nan"),
    # exports no controller may execute (issue 23)
    ("export-not-found", lambda t: ["export", _file(t, "p.json", _not_found_plan()), "--rate", "10", "-o", "c.csv"],
     "plan: status not_found: its controls collide"),
    ("export-heading-jump-hidden-by-1e12", lambda t: ["export", _file(t, "p.json", _jumping_field_plan()), "--rate", "10",
                                                      "-o", "c.csv"], "heading jumps by"),
    ("render-heading-jump-hidden-by-1e12", lambda t: ["render", _file(t, "p.json", _jumping_field_plan()), "-o", "f.png"],
     "heading jumps by"),
    # runs that would not end (issue 23): refused up front, naming the flag
    ("replan-period-1e-9", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--policy", "replan",
                                      "--period", "1e-9"], "--period: 1e-09 s is shorter than dt (0.01 s)"),
    ("replan-period-below-dt", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--policy",
                                          "replan", "--period", "0.001", "--dt", "0.01"],
     "--period: 0.001 s is shorter than dt"),
    ("replan-period-too-many-replans", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--policy",
                                                  "replan", "--period", "1e-4", "--dt", "1e-4"],
     "--period: 0.0001 s would replan"),
    ("replan-measurement-noise-100", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--policy",
                                                "replan", "--measurement-noise", "100"],
     "--measurement-noise: 100 is more than the scene's extent"),
    ("replan-measurement-noise-1e9", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--policy",
                                                "replan", "--measurement-noise", "1e9"],
     "--measurement-noise: 1e+09 is more than"),
    ("feedback-turn-rate-1e-300", lambda t: ["simulate", _file(t, "s.yaml", GOOD + "field: {max_turn_rate: 1e-300}\n"),
                                             "-o", "r.json"], "of it for turns at field.max_turn_rate 1e-300"),
    ("generate-map-count-1e9", lambda t: ["generate", "map", _file(t, "m.map", "height 1\nwidth 3\nmap\n...\n"),
                                          "--count", "1000000000", "--seed", "0", "-o", "out"],
     "--count: must be an integer >= 1 and <= 10000 (four-digit file names), got int 1000000000"),
    ("generate-disk-count-10001", lambda t: ["generate", "disk", "--count", "10001", "--seed", "0", "-o", "out"],
     "--count: must be an integer >= 1 and <= 10000 (four-digit file names), got int 10001"),
    # simulate flags
    ("simulate-dt-tiny", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--dt", "1e-9"],
     "--dt: 1e-09 would take"),
    ("simulate-jitter-huge", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--jitter", "1e308"],
     "--jitter: must be a finite number >= 0 and <= 1e+06, got float 1e+308"),
    ("simulate-noise-huge", lambda t: ["simulate", _file(t, "s.yaml", GOOD), "-o", "r.json", "--noise", "1e308"],
     "--noise: must be a finite number >= 0 and <= 1e+06, got float 1e+308"),
    ("simulate-fifo", lambda t: ["simulate", _fifo(t, "s.yaml"), "-o", "r.json"], "not a regular file"),
    # map images beyond the pixel limit (issue 23): Pillow's bomb error, and ours
    ("map-image-bomb", lambda t: ["plan", _map_scenario(t, _png(t, "m.png", 50000, 50000)), "-o", "p.json"],
     "more pixels than the 16777216 (4096 x 4096) allowed"),
    ("map-image-over-the-limit", lambda t: ["plan", _map_scenario(t, _png(t, "m.png", 5000, 4000)),
                                            "-o", "p.json"], "m.png: 5000 x 4000: more pixels than"),
    ("generate-map-image-bomb", lambda t: ["generate", "map", _png(t, "m.png", 50000, 50000), "--count", "1",
                                           "--seed", "0", "-o", "out"], "more pixels than the"),
    # generate and batch
    ("generate-under-a-file", lambda t: ["generate", "disk", "--count", "1", "--seed", "0", "-o",
                                         _file(t, "f", "x") + "/sub"], "cannot create the folder"),
    ("batch-scheduler-not-a-url", lambda t: ["batch", _file(t, "s.yaml", GOOD), "-o", "out",
                                             "--scheduler", "not a url"], "--scheduler: 'not a url'"),
    ("batch-out-is-a-file", lambda t: ["batch", _file(t, "s.yaml", GOOD), "-o", "s.yaml"],
     "exists and is not a folder"),
    # hand-edited plan files
    ("plan-time-s-string", lambda t: ["render", _file(t, "p.json", _edited(_set(["stats", "time_s"], "fast"))),
                                      "-o", "f.png"], "stats.time_s: must be a finite number, got the string 'fast'"),
    ("plan-waypoints-strings", lambda t: ["render", _file(t, "p.json", _edited(_set(["waypoints"], [["a", "b"]]))),
                                          "-o", "f.png"], "waypoints[0]"),
    ("plan-giant-int", lambda t: ["render", _file(t, "p.json", _giant()), "-o", "f.png"], "digits"),
    ("plan-seed-giant", lambda t: ["render", _file(t, "p.json", _edited(_set(["stats", "seed"], 10 ** 30))),
                                   "-o", "f.png"], "stats.seed"),
    ("plan-switches-bool", lambda t: ["render", _file(t, "p.json", _edited(_set(["stats", "switches"], True))),
                                      "-o", "f.png"], "stats.switches"),
    ("plan-schedule-vs-controls", lambda t: ["render", _file(t, "p.json", _edited(_swap_schedule)), "-o", "f.png"],
     "controls[0]: does not match schedule[0]"),
    ("plan-idle-row", lambda t: ["render", _file(t, "p.json", _edited(_idle_control_row)), "-o", "f.png"],
     "controls: 3 rows, but the schedule has 2"),
    ("plan-idle-piece", lambda t: ["animate", _file(t, "p.json", _edited(_idle_schedule_and_row)), "-o", "m.gif"],
     "schedule: applies step 0"),
    ("plan-cost-wrong", lambda t: ["render", _file(t, "p.json", _edited(_set(["cost"], 0.5))), "-o", "f.png"],
     "cost: 0.5 stored"),
    ("plan-gap-wrong", lambda t: ["render", _file(t, "p.json", _edited(_set(["optimality_gap"], 0.5))), "-o", "f.png"],
     "optimality_gap: 0.5 stored"),
    ("plan-speeds-strings", lambda t: ["render", _file(t, "p.json", _edited(_set(["controls", 0, "speeds"], ["1", "1"]))),
                                       "-o", "f.png"], "controls[0].speeds"),
    ("plan-deep-json", lambda t: ["render", _file(t, "p.json", "[" * 100000 + "]" * 100000), "-o", "f.png"],
     "nested too deeply"),
    ("plan-dev-zero", lambda t: ["render", "/dev/zero", "-o", "f.png"], "not a regular file"),
    ("plan-fifo", lambda t: ["animate", _fifo(t, "p.json"), "-o", "m.gif"], "not a regular file"),
    ("plan-huge", lambda t: ["render", _sparse(t, "p.json", 257 * 2 ** 20), "-o", "f.png"], "MiB limit"),
    # render / animate bounds
    ("render-dt-tiny", lambda t: ["render", _file(t, "p.json", json.dumps(_plan())), "-o", "f.png", "--dt", "1e-7"],
     "--dt: 1e-07 gives"),
    ("animate-frames-huge", lambda t: ["animate", _file(t, "p.json", json.dumps(_plan())), "-o", "m.gif",
                                       "--frames", "100000000"], "--frames: must be an integer"),
    ("animate-fps-tiny", lambda t: ["animate", _file(t, "p.json", json.dumps(_plan())), "-o", "m.gif",
                                    "--fps", "1e-9"], "--fps: must be a finite number"),
    ("animate-fps-huge", lambda t: ["animate", _file(t, "p.json", json.dumps(_plan())), "-o", "m.gif",
                                    "--fps", "1e9"], "--fps: must be a finite number"),
]
if os.geteuid() != 0:  # root writes anywhere
    CASES.append(("plan-csv-unwritable-dir",
                  lambda t: ["plan", _file(t, "s.yaml", GOOD), "-o", "p.json", "--csv",
                             ((t / "ro").mkdir(mode=0o555), "ro/c.csv")[1]], "not writable"))


def _snapshot(root: Path) -> dict:
    """Every entry below ``root``: its kind and (for small files) its bytes."""
    out = {}
    for p in sorted(root.rglob("*")):
        info = p.lstat()
        if stat.S_ISREG(info.st_mode):
            out[str(p.relative_to(root))] = p.read_bytes() if info.st_size < 2 ** 20 else info.st_size
        else:
            out[str(p.relative_to(root))] = stat.S_IFMT(info.st_mode)
    return out


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Each case's (outcome, before, after): every case is its own
    ``python -m planner`` process in its own folder; the processes are
    forked from one that has imported the CLI (tests/forked_cli.py), so
    the cases share the interpreter's start-up and nothing else."""
    base = tmp_path_factory.mktemp("hostile")
    runs, before = [], {}
    for name, setup, _ in CASES:
        folder = base / name
        folder.mkdir()
        runs.append((setup(folder), folder))
        before[name] = _snapshot(folder)
    results = run_many(runs, jobs=4, timeout=120)
    return {name: (res, before[name], _snapshot(folder))
            for (name, _, _), res, (_, folder) in zip(CASES, results, runs)}


@pytest.mark.slow
@pytest.mark.xdist_group("hostile-cli")  # one worker runs the cases' processes once
@pytest.mark.parametrize("name, needle", [(c[0], c[2]) for c in CASES], ids=[c[0] for c in CASES])
def test_hostile_input_ends_cleanly(outcomes, name, needle):
    res, before, after = outcomes[name]
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]
    assert "Traceback" not in res.stderr and "np.float64" not in res.stderr and "Warning" not in res.stderr
    assert res.stdout == ""
    assert after == before  # nothing written, nothing overwritten, no temporaries
    assert res.seconds < 60  # no hang (a scheduler that is not a URL used to stall 20 s)


def test_hostile_case_count():
    """The closing note of issue 11 quotes this number."""
    assert len(CASES) >= 45


# --------------------------------------------------------------- accepted input
def test_yaml_reads_1e3_as_a_number_and_accepts_merge_keys(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("robots:\n"
                    "  - &first {start: [1e3, 0], goal: [1001.0, 0], radius: 0.1}\n"
                    "  - <<: *first\n"
                    "    start: [1e3, 2E+0]\n"
                    "    goal: [1.001e3, 2]\n")
    sc = load_scenario(path)
    assert sc.starts.tolist() == [[1000.0, 0.0], [1000.0, 2.0]]
    assert sc.radii.tolist() == [0.1, 0.1]
    path.write_text("robots:\n  - {start: [0, 0], goal: [1, 0], start: [1, 1]}\n")
    with pytest.raises(ScenarioError, match="start: key given twice"):
        load_scenario(path)


@pytest.mark.slow
def test_time_limit_1e300_is_capped_and_recorded(tmp_path):
    scen = tmp_path / "s.yaml"
    scen.write_text(GOOD)
    out = tmp_path / "p.json"
    res = subprocess.run(PLANNER + ["plan", str(scen), "-o", str(out), "--time-limit", "1e300",
                                    "--seed", "7", "--optimal-only"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    # The planner block records what was used, not the scenario's defaults.
    assert data["planner"] == {"time_limit": MAX_TIME_LIMIT, "seed": 7,
                               "optimal_only": True}
    runs = tmp_path / "runs"
    res = subprocess.run(PLANNER + ["batch", str(scen), "-o", str(runs), "--time-limit", "1e300",
                                    "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    text = (runs / "results.csv").read_text()
    assert "OverflowError" not in text and ",optimal," in text


# -------------------------------------------------------------- library checks
def _sc():
    return Scenario.from_arrays([[0, 0], [0, 1]], [[1, 0], [1, 1]], radii=0.1)


LIBRARY = [
    (lambda: optimal_steps([["1", "0"], ["0", "1"]]), InputError, "displacements: not an array of numbers"),
    (lambda: optimal_steps([[True, False]]), InputError, "booleans"),
    (lambda: optimal_steps(np.ma.masked_array([[1.0, 0.0]], mask=[[0, 1]])), InputError, "masked"),
    (lambda: optimal_steps([[10 ** 400, 0]]), InputError, "too large for float64"),
    (lambda: optimal_steps([[np.float64("nan"), 0.0]]), InputError, r"displacements\[0\]: not finite \(nan, 0.0\)"),
    (lambda: solve(_sc(), time_limit=-1), ScenarioError,
     r"time_limit: must be a finite number > 0 \(seconds\), got int -1$"),
    (lambda: solve(_sc(), time_limit="5"), ScenarioError,
     r"time_limit: must be a finite number > 0 \(seconds\), got the string '5'$"),
    (lambda: solve(_sc(), seed=-1), ScenarioError, r"seed: must be an integer >= 0 and < 2\*\*64, got int -1$"),
    (lambda: solve(_sc(), seed=1.5), ScenarioError, r"seed: must be an integer >= 0 and < 2\*\*64, got float 1.5$"),
    (lambda: solve(_sc(), optimal_only="no"), ScenarioError, "optimal_only: must be true or false, got the string 'no'$"),
    (lambda: solve({}), InputError, "scenario: expected a planner.Scenario, got dict"),
    (lambda: solve_optimal(_sc(), time_limit=0), ScenarioError,
     r"time_limit: must be a finite number > 0 \(seconds\), got int 0$"),
    (lambda: certify(_sc(), None), InputError, "controls: expected planner.Controls"),
    (lambda: certify(None, Controls([0.0], [1.0], [[1.0, 1.0]])), InputError, "scenario: expected"),
    (lambda: certify(_sc(), Controls([0.0], [1.0], [[1.0, 1.0]]), tol=float("nan")), InputError, "tol: must be"),
    (lambda: certify(_sc(), Controls([0.0], [1.0], [[1.0, 1.0]]), tol="1e-9"), InputError, "tol: expected a number"),
    (lambda: Controls(["0"], [1.0], [[1.0, 1.0]]), InputError, "headings: not an array of numbers"),
    (lambda: Controls([0.0], [1.0], [[1.0, 1.0]], turn_rates=["fast"]), InputError,
     "turn_rates: not an array of numbers"),
    (lambda: optimal_steps([[1, 0], [0, 1]], max_speeds=[0, 1]), InputError,
     r"max_speeds\[0\]: must be a finite number > 0, got float 0.0$"),
    (lambda: planner.simulate(_sc(), "feedback", dt=-1), InputError, "dt: must be a finite number > 0, got int -1$"),
    (lambda: planner.simulate(_sc(), "feedback", dt=float("nan")), InputError,
     "dt: must be a finite number > 0, got float nan$"),
    (lambda: load_scenario(None), ScenarioError, "path: expected a file path, got NoneType"),
    (lambda: planner.read_plan(None), InputError, "path: expected a file path"),
    (lambda: Scenario.from_arrays([[0, 0]], [[1, 1]], radii=-3), ScenarioError,
     "radii: must be a finite number >= 0, got float -3.0$"),
    (lambda: Scenario.from_arrays([[0, 0], [2, 2]], [[1, 1], [3, 3]], radii=[0.1, np.nan]), ScenarioError,
     r"radii\[1\]"),
    (lambda: Scenario.from_arrays([[0, "a"]], [[1, 1]]), ScenarioError, "starts: not an array of numbers"),
    (lambda: Scenario.from_arrays([[0, 0]], [[1, 1], [2, 2]]), ScenarioError, "goals: 2 goals for 1 starts"),
    (lambda: Scenario.from_arrays([[0, 0]], [[1, np.inf]]), ScenarioError, r"goals\[0\]: not finite"),
    (lambda: Scenario.from_arrays([[0, 0]], [[1, 1]], workspace=[0, 0, -1, 1]), ScenarioError, "xmin must be"),
    (lambda: Scenario.from_arrays([[0, 0]], [[1, 1]], obstacles=[3]), ScenarioError, r"obstacles\[0\]"),
    (lambda: parse_scenario({"robots": [{"start": [np.float64(1.0), "x"], "goal": [1, 1]}]}), ScenarioError,
     r"robots\[0\]\.start\[1\]: must be a finite number, got the string 'x'$"),
    (lambda: planner.simulate(_sc(), "feedback", dt=1e-9), InputError, "dt: 1e-09 would take"),
    (lambda: Disturbance(jitter=1e308), InputError,
     r"disturbance.jitter: must be a finite number >= 0 and <= 1e\+06, got float 1e\+308$"),
]


@pytest.mark.parametrize("call, error, match", LIBRARY, ids=[str(i) for i in range(len(LIBRARY))])
def test_library_arguments_are_checked(call, error, match):
    with pytest.raises(error, match=match) as info:
        call()
    assert "np.float64" not in str(info.value) and "\n" not in str(info.value)


@pytest.mark.slow
def test_map_image_beyond_the_pixel_limit_is_an_invalid_batch_row(tmp_path):
    folder = tmp_path / "sc"
    folder.mkdir()
    _map_scenario(folder, _png(folder, "m.png", 50000, 50000))
    res = subprocess.run(PLANNER + ["batch", str(folder), "-o", str(tmp_path / "out"), "--workers", "1"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    import csv

    (row,) = csv.DictReader((tmp_path / "out" / "results.csv").open())
    assert row["status"] == "invalid" and "more pixels than the" in row["error"], row


# Robots of speed 1 beside one of max_speed 1e300, 1e-300 or 1e-160: the
# straight-line check squared drift bounds of 1e300 (OverflowError); a map of
# cell 1e-200 made the box's area underflow to 0 (ZeroDivisionError).
@pytest.mark.slow
@pytest.mark.parametrize("speed", [1e300, 1e-300, 1e-160])
def test_extreme_speed_ratios_plan_or_fail_as_data(speed):
    sc = Scenario.from_arrays([[0, 0], [0, 1]], [[1, 0], [1, 1.5]], radii=0.1, max_speeds=[speed, 1.0])
    plan = solve(sc, time_limit=1.5)
    if plan.status.value in ("optimal", "feasible"):
        assert certify(sc, plan.controls).ok
    else:
        assert plan.status.value == "not_found" and plan.message


@pytest.mark.parametrize("speed", [1e300, 1e-300, 1e-160])
def test_straight_repetitions_never_overflows(speed):
    from planner.optimal import straight_repetitions

    sc = Scenario.from_arrays([[0, 0], [0, 1]], [[1, 0], [1, 1.5]], radii=0.1, max_speeds=[speed, 1.0])
    assert straight_repetitions(sc, optimal_steps(sc.displacements, sc.max_speeds).cost, k_max=64) is None


def test_straight_repetitions_at_a_tiny_scale():
    from planner.optimal import straight_repetitions

    def k_at(s):
        sc = Scenario.from_arrays([[0, 0], [0, 3 * s]], [[s, 0], [s, 3 * s]], radii=0.1 * s)
        return straight_repetitions(sc, optimal_steps(sc.displacements).cost, k_max=64)

    assert k_at(1e-200) == k_at(1.0) == 8  # the box's area (1e-400) underflowed to 0


@pytest.mark.slow
def test_tunnel_map_at_cell_1e_200_ends_cleanly(tmp_path):
    scenarios = Path(__file__).resolve().parent.parent / "scenarios"
    (tmp_path / "tunnel.map").write_text((scenarios / "maps" / "tunnel.map").read_text())
    s = 1e-200
    robots = [((0.5, 0.5), (3.5, 4.5)), ((2.5, 4.5), (0.5, 5.5))]
    text = "map: tunnel.map\ncell: 1e-200\nrobots:\n" + "".join(
        f"  - {{start: [{a[0] * s!r}, {a[1] * s!r}], goal: [{b[0] * s!r}, {b[1] * s!r}], radius: {0.3 * s!r}}}\n"
        for a, b in robots)
    (tmp_path / "s.yaml").write_text(text)
    res = subprocess.run(PLANNER + ["plan", "s.yaml", "-o", "p.json", "--time-limit", "3"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode in (0, 1, 2), (res.returncode, res.stderr)
    if res.returncode == 2:  # a scene float64 cannot check is refused, saying why
        assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("hidden", [1e12, 1e20, -1e15])
def test_a_heading_far_from_zero_hides_no_jump_from_the_certificate(hidden):
    sc = parse_scenario(FIELD_SCENE)
    rows = _jump_rows(hidden)
    table = Controls([r["heading"] for r in rows], [r["duration"] for r in rows],
                     [r["speeds"] for r in rows])
    cert = certify(sc, table)
    assert not cert.ok and all("heading jumps by" in v for v in cert.violations), cert
    # the same motion turning through the jump instead is certified, at any 2 pi k offset
    for k in (0, 10 ** 6):
        turned = Controls([0.0, 2 * np.pi * k, JUMP], [1.0, JUMP, 1.0], [[1.0], [0.0], [1.0]],
                          turn_rates=[0.0, 1.0, 0.0])
        assert certify(sc, turned).ok, k
    # a turn of 2 pi 1e6 rad ends at a heading float64 cannot tell to 1e-9: refused, never passed
    spun = Controls([0.0, 0.0, JUMP], [1.0, 2 * np.pi * 1e6 + JUMP, 1.0], [[1.0], [0.0], [1.0]],
                    turn_rates=[0.0, 1.0, 0.0])
    assert certify(sc, spun).violations == ("row 2: heading jumps by an amount float64 cannot resolve from "
                                            "the end of row 1 (max_turn_rate 1 allows no jumps)",)


@pytest.mark.parametrize("initial", [1e9, 1e20, -3e15])
def test_a_large_initial_heading_plans_like_its_reduced_angle(initial):
    import yaml

    reduced = float(np.arctan2(np.sin(initial), np.cos(initial)))
    plans = []
    for heading in (initial, reduced):
        data = yaml.safe_load(GOOD)
        data["field"] = {"max_turn_rate": 1.0, "initial_heading": heading}
        sc = parse_scenario(data)
        plan = solve(sc, **work_limits())
        assert plan.success, plan.message  # the stop-and-turn table missed the goals by 1e-7 (2.1 at 1e20)
        assert certify(sc, plan.controls).ok
        plans.append(plan)
    assert plans[0].stats.extra["field"]["rotation_time"] == pytest.approx(
        plans[1].stats.extra["field"]["rotation_time"], abs=1e-6)


def test_export_library_refuses_a_not_found_plan(tmp_path):
    from planner.control.export import command_stream

    plan = planner.read_plan(_file(tmp_path, "p.json", _not_found_plan()))
    with pytest.raises(InputError, match="plan: status not_found: its controls collide"):
        command_stream(plan, 10.0)
    assert len(command_stream(plan.controls, 10.0)) > 1  # the table itself, on purpose


def test_feedback_sample_bound_counts_the_turns():
    # one robot, no initial heading: no turn is needed, but up to 4 quarter
    # turns at 1e-3 rad/s are allowed for (1.9e6 samples at dt 0.01)
    scene = {"robots": [{"start": [0, 0], "goal": [1, 0]}], "field": {"max_turn_rate": 1e-3}}
    with pytest.raises(InputError, match="for turns at field.max_turn_rate 0.001"):
        planner.simulate(parse_scenario(scene), "feedback", dt=0.01)
    scene["field"] = {"max_turn_rate": 1.0}
    assert planner.simulate(parse_scenario(scene), "feedback", dt=0.01).time_to_goal is not None


def test_far_away_numpy_scenario_is_refused_by_solve():
    sc = _sc().translated([1e12, 0.0])
    with pytest.raises(ScenarioError, match="resolved by float64 only"):
        solve(sc)


def test_write_all_or_none_leaves_nothing_when_a_later_writer_fails(tmp_path):
    (tmp_path / "a.json").write_text("old a")

    def fail(tmp):
        raise InputError("f.png: cannot draw")

    with pytest.raises(InputError, match="cannot draw"):
        write_all_or_none([(tmp_path / "a.json", lambda tmp: Path(tmp).write_text("new a")),
                           (tmp_path / "b.csv", lambda tmp: Path(tmp).write_text("new b")),
                           (tmp_path / "f.png", fail)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    assert (tmp_path / "a.json").read_text() == "old a"
    write_all_or_none([(tmp_path / "a.json", lambda tmp: Path(tmp).write_text("new a")),
                       (tmp_path / "b.csv", lambda tmp: Path(tmp).write_text("new b"))])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.csv"]
    assert (tmp_path / "a.json").read_text() == "new a"


# -------------------------------------------------------------- honest records
@pytest.mark.slow
def test_not_found_plan_has_no_gap_and_no_csv(tmp_path):
    scenarios = Path(__file__).resolve().parent.parent / "scenarios"
    out, table = tmp_path / "p.json", tmp_path / "c.csv"
    res = subprocess.run(PLANNER + ["plan", str(scenarios / "blocked.yaml"), "-o", str(out), "--csv", str(table),
                                    "--optimal-only", "--time-limit", "1.5"], capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    data = json.loads(out.read_text())
    assert data["status"] == "not_found" and data["optimality_gap"] is None
    assert not table.exists() and "c.csv not written" in res.stdout
    assert planner.read_plan(out).optimality_gap is None
    with pytest.raises(InputError, match="controls collide"):
        planner.write_controls_csv(planner.read_plan(out), table)


def test_timeout_messages_quote_the_time_limit_given(monkeypatch):
    search_module = importlib.import_module("planner.coordination.search")

    def no_luck(space, *, budget, seed):  # a search that finds and proves nothing
        return search_module.SearchResult(search_module.SearchStatus.TIMEOUT, "timeout", np.zeros((0, 2)), (),
                                          0, 0, 0.0, "monotone")

    monkeypatch.setattr(importlib.import_module("planner.optimal"), "search", no_luck)  # where it is called
    sc = load_scenario(Path(__file__).resolve().parent.parent / "scenarios" / "fig6.yaml")
    plan = solve(sc, time_limit=0.8, optimal_only=False)
    from planner.budget import OPTIMAL_SHARE

    assert f"{OPTIMAL_SHARE * 0.8:g} s (its share of the 0.8 s limit)" in plan.message
    plan = solve(sc, time_limit=0.8, optimal_only=True)
    assert "timed out after 0.8 s" in plan.message
    plan = solve(sc, time_limit=60.0, work_limit=1000, optimal_only=True)  # both limits are named
    assert "timed out after 60 s / 1000 units of work" in plan.message


def test_headings_are_never_negative_zero_and_optimal_gaps_never_negative():
    z = np.array([[1.0, -0.0], [-0.0, 1.0], [2.0, -0.0]])
    steps = optimal_steps(z)
    assert not any(np.signbit(steps.headings)), steps.headings
    assert not np.signbit(optimal_steps([[-1.0, -0.0]]).headings[0])
    rng = np.random.default_rng(3)
    for _ in range(20):
        sc = Scenario.from_arrays(rng.uniform(-5, 5, (3, 2)) * [1, 0], rng.uniform(-5, 5, (3, 2)) * [1, 0])
        plan = solve(sc, time_limit=0.5)
        if plan.status.value == "optimal":
            assert plan.optimality_gap == 0.0 and not np.signbit(plan.controls.headings).any()


# --------------------------------------------------------- kill -9 of the driver
def _group(pgid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(d))
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_batch_helpers_exit_when_the_driver_is_killed(tmp_path):
    folder = tmp_path / "sc"
    folder.mkdir()
    for k in range(3):
        (folder / f"s{k}.yaml").write_text(GOOD)
    env = dict(os.environ, PLANNER_BATCH_FAULT="slow:*")
    proc = subprocess.Popen(PLANNER + ["batch", str(folder), "-o", str(tmp_path / "out"), "--workers", "2",
                                       "--repeat", "4", "--time-limit", "0.3"],
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 60
        while len(_group(proc.pid)) < 4 and time.monotonic() < t_end:  # driver, tracker, server, workers
            time.sleep(0.1)
        helpers = set(_group(proc.pid)) - {proc.pid}
        assert len(helpers) >= 3, helpers
        os.kill(proc.pid, signal.SIGKILL)  # the driver alone
        proc.wait()
        t_end = time.monotonic() + 20
        while _group(proc.pid) and time.monotonic() < t_end:
            time.sleep(0.2)
        assert _group(proc.pid) == []
    finally:
        for pid in _group(proc.pid):
            os.kill(pid, signal.SIGKILL)


# ------------------------------------------ every field replaced by junk, in-process
JUNK = [None, "x", [], {}, -1, 0, 1e308, -1e308, True, [["a"]], [1], {"a": 1}, 10 ** 400,
        float("nan"), float("inf"), [1, 2, 3], 1e-320, np.float64(2.5), np.int64(3)]
RICH = GOOD + ("obstacles: [{center: [5, 5], radius: 1}, {polygon: [[7, 7], [8, 7], [8, 8]]}]\n"
               "workspace: [-2, -2, 10, 10]\nplanner: {time_limit: 1, seed: 2, optimal_only: true}\n")


def _leaf_paths(node, prefix=()):
    if prefix:
        yield prefix
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        yield from _leaf_paths(value, prefix + (key,))


def _replaced(data, path, value):
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _clean_refusals(data, parse, error) -> int:
    """Replace every field of ``data`` by every junk value; ``parse`` must
    accept the result or raise ``error`` with one line and plain numbers."""
    tried = 0
    for path in list(_leaf_paths(data)):
        for junk in JUNK:
            tried += 1
            try:
                parse(_replaced(data, path, junk))
            except error as exc:
                text = str(exc)
                assert "\n" not in text and "np." not in text, (path, junk, text)
    return tried


def test_every_scenario_field_replaced_by_junk_is_refused_cleanly():
    import warnings

    import yaml

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning would reach the user's stderr
        assert _clean_refusals(yaml.safe_load(RICH), parse_scenario, ScenarioError) > 500


@pytest.mark.slow
def test_every_plan_file_field_replaced_by_junk_is_refused_cleanly():
    import yaml

    from planner.errors import PlanFileError
    from planner.planfile import plan_from_dict

    data = json.loads(json.dumps(plan_to_dict(solve(parse_scenario(yaml.safe_load(RICH)), time_limit=1))))
    assert _clean_refusals(data, plan_from_dict, PlanFileError) > 800


@pytest.mark.parametrize("obstacle, end", [([2.0, 1.0], "goal"), ([0.2, 0.2], "start")])
def test_a_start_or_goal_in_collision_ends_the_solve_without_fallbacks(obstacle, end):
    """from_arrays does not check the configurations: a goal inside an
    obstacle used to send solve() through every fallback for its whole
    budget (one at a time, waves, waypoints: 5 s or 3000 units) before
    answering not_found. No plan can start or end in a collision."""
    sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 1], [3, 3]], radii=0.4,
                              obstacles=[DiskObstacle(obstacle, 0.3)])
    plan = solve(sc, work_limit=3000)
    assert plan.status is Status.NOT_FOUND
    assert plan.stats.extra["in_collision"] == f"the {end} is in collision (r1 meets obstacles[0])"
    assert "proved impossible" in plan.message and "no fallback tried" in plan.message
    assert plan.stats.extra["work"] < 100  # the search's first check, not the fallbacks' budget


def test_robots_overlapping_at_the_start_end_the_solve_at_once():
    sc = Scenario.from_arrays([[0, 0], [0.5, 0]], [[2, 1], [3, 3]], radii=0.4)
    plan = solve(sc, work_limit=3000)
    assert plan.stats.extra["in_collision"] == "the start is in collision (r1 meets r2)"
