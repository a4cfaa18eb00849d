"""Scenario families: every generated scenario is valid, deterministic, and
the circle family is the worst case eta = n."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.cli import main
from planner.errors import InputError
from planner.problem.generate import Family, generate_family, generate_scenario
from planner.problem.scenario import load_scenario, parse_scenario
from planner.control.steps import optimal_steps


@settings(max_examples=40, deadline=None)
@given(family=st.sampled_from(list(Family)), n=st.integers(1, 12), m=st.integers(0, 8),
       radius=st.floats(0.0, 0.5), seed=st.integers(0, 2**32 - 1))
def test_every_generated_scenario_is_valid(family, n, m, radius, seed):
    mapping = generate_scenario(family, np.random.default_rng(seed), robots=n, obstacles=m,
                                radius=radius)
    sc = parse_scenario(mapping)  # raises if starts or goals collide or leave the arena
    assert sc.n_robots == n
    assert len(sc.obstacles) == m
    assert all(r.radius == radius for r in sc.robots)
    if family is Family.CIRCLE:
        assert optimal_steps(sc.displacements).eta == n


def test_generate_family_writes_loadable_deterministic_files(tmp_path):
    a = generate_family("clusters", 4, seed=3, outdir=tmp_path / "a", robots=6, obstacles=3)
    b = generate_family("clusters", 2, seed=3, outdir=tmp_path / "b", robots=6, obstacles=3)
    assert [p.name for p in a] == [f"clusters-{i:04d}.yaml" for i in range(4)]
    for p in a:
        sc = load_scenario(p)
        assert sc.name == p.stem and sc.n_robots == 6 and len(sc.obstacles) == 3
    # Scenario i depends on the seed and i only, not on the count.
    assert [p.read_bytes() for p in a[:2]] == [p.read_bytes() for p in b]
    c = generate_family("clusters", 2, seed=4, outdir=tmp_path / "c", robots=6, obstacles=3)
    assert c[0].read_bytes() != a[0].read_bytes()
    assert not list(tmp_path.rglob("*.tmp"))


def test_bad_arguments_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="disk, circle, clusters"):
        generate_family("spiral", 1, seed=0, outdir=tmp_path)
    with pytest.raises(InputError, match="count"):
        generate_family("disk", 0, seed=0, outdir=tmp_path)
    with pytest.raises(InputError, match="radius"):
        generate_scenario("disk", np.random.default_rng(0), radius=-1.0)
    with pytest.raises(InputError, match="Generator"):
        generate_scenario("disk", 0)


def test_cli_generate(tmp_path, capsys):
    out = tmp_path / "circle"
    assert main(["generate", "circle", "--count", "3", "--seed", "5", "-o", str(out),
                 "--robots", "7", "--obstacles", "2", "--radius", "0.1"]) == 0
    files = sorted(out.glob("*.yaml"))
    assert len(files) == 3
    assert all(optimal_steps(load_scenario(f).displacements).eta == 7 for f in files)
    with pytest.raises(SystemExit) as exc:
        main(["generate", "circle", "--count", "0", "--seed", "5", "-o", str(out)])
    assert exc.value.code == 2


@pytest.mark.parametrize("family", ["disk", "circle", "clusters"])
def test_large_teams_get_their_obstacles(family):
    # Obstacles were sized 3-8 % of the arena whatever the team: among 400+
    # robots no such disk is ever clear, so `generate disk --robots 1000
    # --obstacles 50` always failed ("could not place ... obstacle 1").
    mapping = generate_scenario(family, np.random.default_rng(2), robots=400, obstacles=10)
    sc = parse_scenario(mapping)  # obstacles clear of every start and goal
    assert sc.n_robots == 400 and len(sc.obstacles) == 10
