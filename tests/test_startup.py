"""Start-up stays light: ``import planner`` and ``planner --help`` import none
of the heavy libraries, every public name still resolves lazily, and the
version has one source."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib.metadata import version

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from planner import _geometry as geometry_module
from planner.problem import scenario as scenario_module

from conftest import SCENARIOS_DIR

#: Libraries that cost tens to hundreds of milliseconds to import.
HEAVY = ("scipy.spatial", "matplotlib", "dask", "distributed", "ompl", "fcl", "shapely")


def _modules_after(code: str) -> set:
    """The modules loaded by ``code`` run in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _heavy(modules: set) -> list:
    return sorted(m for m in modules if m.split(".")[0] in HEAVY or m in HEAVY)


@pytest.mark.parametrize("code", [
    "import planner",
    "import planner.cli",
    "from planner.cli import main\n"
    "try:\n    main(['--help'])\nexcept SystemExit:\n    pass",
    "from planner.cli import main\n"
    "try:\n    main(['plan', '--help'])\nexcept SystemExit:\n    pass",
    "from planner.cli import main\n"
    "try:\n    main(['--version'])\nexcept SystemExit:\n    pass",
])
def test_start_up_imports_no_heavy_library(code):
    loaded = _modules_after(code)
    assert _heavy(loaded) == []
    assert "numpy" not in loaded


def test_planning_a_small_scenario_does_not_import_scipy_spatial(tmp_path):
    out = tmp_path / "p.json"
    loaded = _modules_after(f"from planner.cli import main\n"
                            f"assert main(['plan', {str(SCENARIOS_DIR / 'fig1.yaml')!r}, '-o', {str(out)!r}]) == 0")
    assert json.loads(out.read_text())["status"] == "optimal"
    assert "scipy.spatial" not in loaded and "matplotlib" not in loaded and "dask" not in loaded


@pytest.mark.slow
def test_every_public_name_resolves_lazily():
    loaded = _modules_after("import planner\nfor name in planner.__all__:\n    getattr(planner, name)")
    assert "planner.pipeline" in loaded and "matplotlib" not in loaded
    for name in planner.__all__:
        obj = getattr(planner, name)
        assert getattr(obj, "__name__", name) == name  # the object itself, not a module
    assert set(planner.__all__) <= set(dir(planner))
    # Every lazily exported name is public, and every public name has a source.
    assert set(planner._LAZY) <= set(planner.__all__)
    namespace: dict = {}
    exec("from planner import *", namespace)
    assert set(planner.__all__) <= set(namespace)


def test_submodules_stay_attributes_and_unknown_names_fail():
    import planner.coordination.search

    assert planner.coordination.__name__ == "planner.coordination"  # a subpackage, by attribute
    assert planner.coordination.search.search.__module__ == "planner.coordination.search"  # the module
    assert planner.render.animate.__module__ == "planner.render.movie"  # a package of modules
    with pytest.raises(AttributeError, match="no attribute 'no_such_thing'"):
        _ = planner.no_such_thing


def test_version_has_one_source(capsys):
    from planner.cli import main

    assert planner.__version__ == version("samedir-planner")
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"planner {planner.__version__}"


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 12).flatmap(lambda n: st.tuples(
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=n, max_size=n),
    st.lists(st.floats(0, 0.6), min_size=n, max_size=n))))
def test_small_team_overlap_check_agrees_with_the_kd_tree(case):
    """The all-pairs path for small teams reports what the k-d tree path does."""
    pts, radii = case
    data = {"robots": [{"start": list(p), "goal": [10.0 + 2 * k, 10.0], "radius": r}
                       for k, (p, r) in enumerate(zip(pts, radii))]}

    def outcome():
        try:
            scenario_module.parse_scenario(data)
        except scenario_module.ScenarioError as exc:
            return str(exc)
        return None

    small = outcome()
    saved = geometry_module.ALL_PAIRS_UP_TO
    geometry_module.ALL_PAIRS_UP_TO = 0
    try:
        tree = outcome()
    finally:
        geometry_module.ALL_PAIRS_UP_TO = saved
    assert small == tree
    gaps = [np.hypot(*np.subtract(a, b)) - ra - rb for k, (a, ra) in enumerate(zip(pts, radii))
            for (b, rb) in zip(pts[k + 1:], radii[k + 1:])]
    if min(gaps) > 1e-6:
        assert small is None


@pytest.mark.slow
@pytest.mark.parametrize("name, module", [("solve", "planner.pipeline"), ("replay", "planner.control.replay")])
def test_a_function_named_like_its_module_stays_the_function(name, module):
    code = (f"import {module}, planner.testing, planner.batch\n"
            f"import planner\n"
            f"assert callable(planner.{name}) and planner.{name}.__name__ == {name!r}, planner.{name}\n"
            f"from planner import {name} as f\n"
            f"assert f is planner.{name}.__globals__[{name!r}]")
    _modules_after(code)


@pytest.mark.slow
def test_the_driver_module_is_a_module():
    # solve() lives in planner.pipeline: importing it binds a module, not the function.
    _modules_after("import types, planner.pipeline, planner\n"
                   "assert isinstance(planner.pipeline, types.ModuleType), planner.pipeline\n"
                   "assert planner.solve is planner.pipeline.solve")


@pytest.mark.timing
@pytest.mark.slow
def test_planning_a_polygon_scenario_does_not_import_scipy_spatial(tmp_path):
    # The polygon broad phase took the convex hull of each polygon with
    # scipy's Qhull: 0.5-1 s of import inside the broad phase's deadline, so
    # `plan polygons.yaml --time-limit 2` timed out on a loaded machine.
    out = tmp_path / "p.json"
    loaded = _modules_after(f"from planner.cli import main\n"
                            f"main(['plan', {str(SCENARIOS_DIR / 'polygons.yaml')!r}, '-o', {str(out)!r}])")
    assert "scipy.spatial" not in loaded
    assert json.loads(out.read_text())["status"] == "optimal"


def test_each_stage_imports_its_stack_outside_the_clock(tmp_path):
    # blocked.yaml needs the search (proved impossible) and the fallbacks: their
    # imports are start-up (stats.command.startup_s), not time of the limit.
    out = tmp_path / "p.json"
    loaded = _modules_after(f"from planner.cli import main\n"
                            f"assert main(['plan', {str(SCENARIOS_DIR / 'blocked.yaml')!r}, '-o', {str(out)!r}]) == 0")
    data = json.loads(out.read_text())
    assert data["status"] == "feasible"
    assert {"ompl", "fcl", "scipy.sparse.csgraph"} <= loaded
    command = data["stats"]["command"]
    assert command["startup_s"] >= data["stats"]["startup_s"] > 0


def test_every_command_runs_in_the_module_the_cli_names():
    import importlib

    from planner.cli import RUNS_IN, build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(RUNS_IN) == set(sub.choices)
    for command, module in RUNS_IN.items():
        assert callable(getattr(importlib.import_module(f"planner.commands.{module}"), f"cmd_{command}"))


def test_the_command_module_is_imported_after_parsing_and_counted_as_start_up(tmp_path, monkeypatch):
    # A bad flag exits before the command's module (and numpy) is imported.
    loaded = _modules_after("from planner.cli import main\n"
                            "try:\n    main(['plan', 'x.yaml', '-o', 'p.json', '--no-such-flag'])\n"
                            "except SystemExit:\n    pass")
    assert not any(m.startswith("planner.commands.") for m in loaded) and "numpy" not in loaded
    # The CLI hands the seconds of that import to the command; plan records them as start-up.
    from planner.cli import main
    from planner.commands import plan as plan_command

    given = []
    run = plan_command.cmd_plan
    monkeypatch.setattr(plan_command, "cmd_plan",
                        lambda args, startup_s: given.append(startup_s) or run(args, startup_s=1e3))
    out = tmp_path / "p.json"
    assert main(["plan", str(SCENARIOS_DIR / "fig1.yaml"), "-o", str(out)]) == 0
    assert len(given) == 1 and given[0] >= 0.0
    assert json.loads(out.read_text())["stats"]["command"]["startup_s"] >= 1e3
