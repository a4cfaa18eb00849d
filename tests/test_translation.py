"""Results never depend on where a scene sits: every check works relative to
the scene's reference point, with tolerances relative to its extent.

The scenes here are snapped to a grid of 2**-10 so that moving them by 1e3,
1e6 or 1e9 is exact in float64: the shifted scene is the same scene, and
any difference in a verdict is the planner's fault, not the input's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import planner
from planner import Controls, certify, optimal_steps
from planner.errors import ScenarioError
from planner.problem.scenario import (DiskObstacle, PolygonObstacle, Scenario, TOUCH_TOL, Workspace,
                              check_configurations, parse_scenario)
from planner.control.plan import in_order_schedule

from conftest import SCENARIOS_DIR, work_flags
from forked_cli import run_planner
from instances import instance

SHIFTS = (0.0, 1e3, 1e6, 1e9)
GRID = 2.0 ** -10


def _snap(x):
    return np.round(np.asarray(x, float) / GRID) * GRID


def _snapped(sc: Scenario) -> Scenario:
    obstacles = tuple(DiskObstacle(_snap(o.center), float(_snap(o.radius))) if isinstance(o, DiskObstacle)
                      else PolygonObstacle(_snap(o.vertices)) for o in sc.obstacles)
    ws = sc.workspace and Workspace(*map(float, _snap(sc.workspace.bounds)))
    return Scenario.from_arrays(_snap(sc.starts), _snap(sc.goals), _snap(sc.radii), obstacles, ws)


def _resolvable(sc: Scenario) -> bool:
    """The documented rule, computed here from first principles: float64's
    spacing at the largest coordinate must not exceed the touching tolerance
    (TOUCH_TOL x the diagonal of the box around the robot disks)."""
    pts = np.concatenate([sc.starts, sc.goals])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float(np.hypot(*(hi - lo + 2 * sc.radii.max())))
    return float(np.spacing(np.abs(pts).max())) <= TOUCH_TOL * extent


@st.composite
def scenes(draw):
    seed = draw(st.integers(0, 2 ** 31 - 1))
    rng = np.random.default_rng(seed)
    sc = instance(rng, n=draw(st.integers(2, 5)), eta=draw(st.integers(2, 4)),
                  obstacles=draw(st.integers(0, 2)), radius=draw(st.sampled_from([0.0, 0.15, 0.3])))
    assume(sc is not None)
    unit = draw(st.sampled_from([1.0, 256.0]))  # a power of two: scaling is exact
    sc = Scenario.from_arrays(sc.starts * unit, sc.goals * unit, sc.radii * unit,
                              [DiskObstacle(o.center * unit, o.radius * unit) for o in sc.obstacles])
    extras = list(sc.obstacles)
    if draw(st.booleans()):  # a triangle somewhere in the scene
        c = rng.uniform(-2, 2, 2) * unit
        extras.append(PolygonObstacle(c + unit * np.array([[0, 0], [0.8, 0.1], [0.3, 0.7]])))
    ws = None
    if draw(st.booleans()):  # walls close around the starts and goals
        pts = np.concatenate([sc.starts, sc.goals])
        pad = sc.radii.max() + 0.2 * unit
        ws = Workspace(*(pts.min(axis=0) - pad), *(pts.max(axis=0) + pad))
    sc = _snapped(Scenario.from_arrays(sc.starts, sc.goals, sc.radii, extras, ws))
    try:
        check_configurations(sc)
    except ScenarioError:
        assume(False)
    return sc


def _tables(sc: Scenario):
    """Control tables to judge: the in-order schedule (often colliding) and
    each single-axis permutation of it, reversed."""
    steps = optimal_steps(sc.displacements)
    order = in_order_schedule(steps)
    yield Controls.from_schedule(steps, order)
    yield Controls.from_schedule(steps, order[::-1])


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much,
                                                                   HealthCheck.too_slow])
@given(sc=scenes())
def test_certificate_verdict_does_not_depend_on_the_shift(sc):
    for controls in _tables(sc):
        base = certify(sc, controls)
        for shift in SHIFTS[1:]:
            moved = sc.translated([shift, -shift])
            cert = certify(moved, controls)
            assert cert.ok == base.ok, (shift, base.violations, cert.violations)
            assert len(cert.violations) == len(base.violations)
            assert cert.min_clearance == pytest.approx(base.min_clearance, abs=1e-9 * sc.scale)
            assert cert.goal_error == pytest.approx(base.goal_error, abs=1e-9 * sc.scale)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.filter_too_much,
                                                                   HealthCheck.too_slow])
@given(sc=scenes(), shift=st.sampled_from(SHIFTS))
def test_a_plan_for_the_shifted_scene_is_collision_free_on_the_original(sc, shift):
    moved = sc.translated([shift, shift])
    if not _resolvable(moved):
        with pytest.raises(ScenarioError, match="resolved by float64 only"):
            planner.solve(moved, time_limit=0.3, optimal_only=True)
        return
    plan = planner.solve(moved, time_limit=0.3, optimal_only=True)
    if plan.status.value in ("optimal", "feasible"):
        assert certify(moved, plan.controls).ok
        assert certify(sc, plan.controls).ok, certify(sc, plan.controls).violations
    # The in-order schedule is the same table wherever the scene sits, so its
    # verdict decides the same way: optimal without a search exactly when the
    # unshifted scene accepts it.
    in_order = certify(sc, next(_tables(sc))).ok
    if "out_of_time" not in plan.stats.extra:  # a loaded machine may cut even the first check
        assert (plan.stats.planner == "in-order" and plan.status.value == "optimal") == in_order


def test_the_frame_moves_with_the_scene_and_keeps_its_extent():
    sc = _snapped(planner.load_scenario(SCENARIOS_DIR / "fig6.yaml"))
    for shift in SHIFTS:
        moved = sc.translated([shift, 2 * shift])
        np.testing.assert_array_equal(moved.frame.origin - [shift, 2 * shift], sc.frame.origin)
        assert moved.frame.length == sc.frame.length
        assert moved.scale == sc.scale
        np.testing.assert_array_equal(moved.centered().starts, sc.centered().starts)


def _two_robots_at_utm(dx):
    return {"robots": [{"start": [5e6, 0.0], "goal": [5e6, 1.0], "radius": 0.1},
                       {"start": [5e6 + dx, 0.0], "goal": [5e6 + dx, 1.0], "radius": 0.1}]}


def test_a_4mm_overlap_at_utm_coordinates_is_refused_at_the_start_check():
    with pytest.raises(ScenarioError, match="overlap at start"):
        parse_scenario(_two_robots_at_utm(0.196))
    # The same robots apart are fine: UTM coordinates are resolvable at this extent.
    assert parse_scenario(_two_robots_at_utm(0.25)).n_robots == 2


def _shifted_fig6(tmp_path, shift):
    data = yaml.safe_load((SCENARIOS_DIR / "fig6.yaml").read_text())
    for r in data["robots"]:
        r["start"] = [r["start"][0] + shift, r["start"][1] + shift]
        r["goal"] = [r["goal"][0] + shift, r["goal"][1] + shift]
    for o in data["obstacles"]:
        o["center"] = [o["center"][0] + shift, o["center"][1] + shift]
    path = tmp_path / f"fig6_{shift:g}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _cli(*args):
    return run_planner(args)


@pytest.mark.slow
def test_cli_refuses_the_utm_overlap(tmp_path):
    path = tmp_path / "utm.yaml"
    path.write_text(yaml.safe_dump(_two_robots_at_utm(0.196)))
    res = _cli("plan", path, "-o", tmp_path / "p.json")
    assert res.returncode == 2
    assert "overlap at start" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


@pytest.mark.slow
def test_fig6_far_away_is_never_optimal_with_the_colliding_in_order_schedule(tmp_path):
    sc = planner.load_scenario(SCENARIOS_DIR / "fig6.yaml")
    steps = optimal_steps(sc.displacements)
    in_order = Controls.from_schedule(steps, in_order_schedule(steps))
    assert not certify(sc, in_order).ok
    far = sc.translated([1e9, 1e9])
    assert not certify(far, in_order).ok  # the certificate alone already says no
    with pytest.raises(ScenarioError, match="resolved by float64 only"):
        planner.solve(far)
    path = _shifted_fig6(tmp_path, 1e9)
    res = _cli("plan", path, "-o", tmp_path / "p.json")
    assert res.returncode == 2, res.stdout
    assert "resolved by float64" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "p.json").exists()


@pytest.mark.slow
def test_fig6_at_a_million_plans_like_fig6(tmp_path):
    path = _shifted_fig6(tmp_path, 1e6)
    out = tmp_path / "p.json"
    res = _cli("plan", path, "-o", out, *work_flags(), "--optimal-only")
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["status"] == "optimal"
    rows = data["controls"]
    table = Controls([r["heading"] for r in rows], [r["duration"] for r in rows],
                     [r["speeds"] for r in rows])
    assert certify(planner.load_scenario(SCENARIOS_DIR / "fig6.yaml"), table).ok
