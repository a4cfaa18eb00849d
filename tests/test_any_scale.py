"""Never certify a collision, at any scale (issue 23): the certificate works in
the scene's own units, the planners take only scenes whose extent their own
checks resolve, and every other scene is refused with exit 2 and the reason.

The fuzz test scales shipped scenes by 10^k and re-checks every plan that
says collision-free by dense sampling in the scaled coordinates, with its own
arithmetic (hypot and unit vectors, no squares), sharing nothing with the
planner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Controls, DiskObstacle, Scenario, certify, solve
from planner.errors import ScenarioError
from planner.problem.scenario import MAX_LENGTH, MIN_LENGTH, parse_scenario

from forked_cli import run_planner

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def cli(*args):
    return run_planner(args, timeout=300)


def scaled_mapping(name: str, s: float) -> dict:
    """scenarios/<name>.yaml with every length multiplied by ``s`` (speeds and
    time kept: durations scale with the lengths)."""
    d = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    for r in d["robots"]:
        r["start"] = [c * s for c in r["start"]]
        r["goal"] = [c * s for c in r["goal"]]
        if "radius" in r:
            r["radius"] *= s
    for o in d.get("obstacles", []):
        if "center" in o:
            o["center"] = [c * s for c in o["center"]]
            o["radius"] *= s
        else:
            o["polygon"] = [[c * s for c in v] for v in o["polygon"]]
    if "workspace" in d:
        d["workspace"] = [c * s for c in d["workspace"]]
    if "map" in d:
        d["cell"] = d.get("cell", 1.0) * s
        d["origin"] = [c * s for c in d.get("origin", [0.0, 0.0])]
        d["map"] = str(SCENARIOS / d["map"])
    return d


def _blocked(s):
    """The issue's repro: one robot whose straight line crosses a disk."""
    return Scenario.from_arrays([[0, 0]], [[4 * s, 0]], radii=0.2 * s,
                                obstacles=[DiskObstacle([2 * s, 0.1 * s], 0.5 * s)])


# --- the certificate, at any scale --------------------------------------------

@pytest.mark.parametrize("s", [1.0, 1e-100, 1e-165, 1e-200, 1e-300, 1e100, 1e200, 1e300])
def test_certificate_refuses_the_collision_at_every_scale(s):
    cert = certify(_blocked(s), Controls([0.0], [4 * s], [[1.0]]))
    assert not cert.ok
    assert "overlaps obstacles[0]" in cert.violations[0]
    # the depth is reported in the scene's units: 0.6 of it at every scale
    assert cert.min_clearance == pytest.approx(-0.6 * s, rel=1e-9)


@pytest.mark.parametrize("s", [1.0, 1e-200, 1e-300, 1e200, 1e300])
def test_certificate_accepts_the_clear_motion_at_every_scale(s):
    sc = Scenario.from_arrays([[0, 0]], [[4 * s, 0]], radii=0.2 * s,
                              obstacles=[DiskObstacle([2 * s, 1.0 * s], 0.5 * s)])
    cert = certify(sc, Controls([0.0], [4 * s], [[1.0]]))
    assert cert.ok, cert.violations
    assert cert.min_clearance == pytest.approx(0.3 * s, rel=1e-9)


@pytest.mark.parametrize("s", [1e-310, 1e-318])
def test_certificate_is_exact_on_subnormal_scenes(s):
    # subnormal coordinates carry fewer digits, but scaling them by a power of
    # two is exact: the verdicts are those at scale 1 (speeds scaled alike)
    def scene(y, max_speed):
        return Scenario.from_arrays([[0, 0]], [[4 * s, 0]], radii=0.25 * s, max_speeds=max_speed,
                                    obstacles=[DiskObstacle([2 * s, y * s], 0.5 * s)])

    ctl = Controls([0.0], [4.0], [[s]])
    assert not certify(scene(0.1, s), ctl).ok
    cert = certify(scene(1.0, s), ctl)
    assert cert.ok, cert.violations
    assert cert.min_clearance == pytest.approx(0.25 * s, rel=1e-3)
    # a speed of 1 is 1e310 extents per second: beyond float64, never certified
    fast = certify(scene(1.0, 1.0), Controls([0.0], [4 * s], [[1.0]]))
    assert not fast.ok and "float64 cannot check this scene: speeds" in fast.violations[0]


def test_certificate_never_certifies_a_scene_float64_cannot_hold():
    sc = Scenario.from_arrays([[0, 0]], [[1.0, 0]],
                              obstacles=[DiskObstacle([2.0, np.inf], 0.5)])
    cert = certify(sc, Controls([0.0], [1.0], [[1.0]]))
    assert not cert.ok and "float64 cannot check this scene" in cert.violations[0]


# --- the planners: refused outside the range their checks resolve -------------

@pytest.mark.parametrize("s", [1e-200, 1e-12, 1e60, 1e200])
def test_solve_refuses_a_scene_outside_the_resolved_extents(s):
    with pytest.raises(ScenarioError, match="extent"):
        solve(_blocked(s), time_limit=1.0)


@pytest.mark.parametrize("name", ["blocked", "fig6", "tunnel"])
def test_cli_refuses_a_scene_scaled_by_1e_minus_200(tmp_path, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(scaled_mapping(name, 1e-200)))
    out = tmp_path / "p.json"
    r = cli("plan", path, "--time-limit", 2, "-o", out)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert "extent" in r.stderr and "below" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_refuses_a_map_with_cell_1e_minus_200(tmp_path):
    d = scaled_mapping("tunnel", 1.0)
    d["cell"] = 1e-200
    for r in d["robots"]:
        r["start"] = [c * 1e-200 for c in r["start"]]
        r["goal"] = [c * 1e-200 for c in r["goal"]]
        r["radius"] *= 1e-200
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(d))
    r = cli("plan", path, "--time-limit", 2, "-o", tmp_path / "p.json")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "extent" in r.stderr


# --- the fuzz test --------------------------------------------------------------

def _point_segment_gap(p, a, b):
    """Distance from points p (k, 2) to segment ab, with unit vectors (no squares)."""
    d = b - a
    length = float(np.hypot(*d))
    if length == 0.0:
        return np.hypot(*(p - a).T)
    u = d / length
    t = np.clip((p - a) @ u, 0.0, length)
    q = a + t[:, None] * u
    return np.hypot(*(p - q).T)


def _inside_polygon(p, verts):
    """Even-odd rule for points p (k, 2)."""
    inside = np.zeros(len(p), dtype=bool)
    for a, e in zip(verts, np.roll(verts, -1, axis=0)):
        straddle = (a[1] > p[:, 1]) != (e[1] > p[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[0] + (p[:, 1] - a[1]) * ((e[0] - a[0]) / (e[1] - a[1]))
        inside ^= straddle & (xc > p[:, 0])
    return inside


def sampled_violation(scenario, controls, samples=400):
    """Deepest overlap (a positive number) found by sampling every row densely,
    in the scenario's own (scaled) coordinates; 0 when all samples are clear.
    Also the largest distance of an end position to its goal."""
    pos = np.array(scenario.starts, dtype=float)
    r = np.array(scenario.radii, dtype=float)
    turn = controls.turn_rates if controls.turn_rates is not None else np.zeros(len(controls.durations))
    worst = 0.0
    for h, T, s, w in zip(controls.headings, controls.durations, controls.speeds, turn):
        assert w == 0.0, "the shipped scenes sampled here have no field"
        u = np.array([np.cos(h), np.sin(h)])
        for t in np.linspace(0.0, T, samples):
            p = pos + (t * np.asarray(s))[:, None] * u
            for i in range(len(p)):
                for j in range(i + 1, len(p)):
                    worst = max(worst, r[i] + r[j] - float(np.hypot(*(p[i] - p[j]))))
            for obs in scenario.obstacles:
                if isinstance(obs, DiskObstacle):
                    gap = np.hypot(*(p - obs.center).T) - obs.radius - r
                else:
                    v = np.asarray(obs.vertices, dtype=float)
                    dist = np.min([_point_segment_gap(p, a, b)
                                   for a, b in zip(v, np.roll(v, -1, axis=0))], axis=0)
                    gap = np.where(_inside_polygon(p, v), -dist, dist) - r
                worst = max(worst, float(-gap.min()))
            ws = scenario.workspace
            if ws is not None:
                gap = np.min([p[:, 0] - r - ws.xmin, ws.xmax - p[:, 0] - r,
                              p[:, 1] - r - ws.ymin, ws.ymax - p[:, 1] - r], axis=0)
                worst = max(worst, float(-gap.min()))
        pos = pos + (T * np.asarray(s))[:, None] * u
    return worst, float(np.max(np.hypot(*(pos - scenario.goals).T)))


#: Exponents the planners take (MIN_LENGTH <= extent <= MAX_LENGTH for these
#: scenes, whose extents are between 1 and 100), drawn often so that the fuzz
#: test also certifies plans and does not only see refusals.
_PLANNED = st.integers(int(np.log10(MIN_LENGTH)), int(np.log10(MAX_LENGTH)) - 2)


@pytest.mark.slow  # a study: up to 14 solves with a dense re-check each
@settings(max_examples=14, deadline=None)
@given(name=st.sampled_from(["blocked", "fig6", "polygons", "walled", "tunnel"]),
       k=st.one_of(st.integers(-300, 300), _PLANNED))
def test_scaled_scenes_are_refused_or_certified_clear(name, k):
    s = 10.0 ** k
    try:
        scenario = parse_scenario(scaled_mapping(name, s), name=name)
        plan = solve(scenario, time_limit=1.5)
    except ScenarioError as exc:
        assert not MIN_LENGTH <= _extent(name) * s <= MAX_LENGTH or "resolved" in str(exc), exc
        return
    assert MIN_LENGTH <= scenario.frame.length <= MAX_LENGTH
    if not plan.success:
        return
    extent = scenario.frame.length
    overlap, goal_error = sampled_violation(scenario, plan.controls)
    assert overlap <= 1e-6 * extent, (name, k, overlap / extent)
    assert goal_error <= 1e-6 * extent, (name, k, goal_error / extent)


def _extent(name):
    return parse_scenario(scaled_mapping(name, 1.0), name=name).frame.length


def test_the_sampling_check_finds_the_collision_the_old_certificate_passed():
    # the check the fuzz test trusts must see the overlap (14% of the extent)
    sc = parse_scenario(scaled_mapping("blocked", 1e-3), name="blocked")
    overlap, goal_error = sampled_violation(sc, Controls([0.0], [4e-3], [[1.0]]))
    assert overlap > 0.1 * sc.frame.length and goal_error < 1e-12
