"""Shared fixtures: the shipped scenarios, a helper to write scenario files,
the heavy stack imported once for the whole run, and the limits that make a
test's verdict depend on its input, not on the machine.

Also the Hypothesis profiles: ``ci`` (the default) derandomizes, so every run
draws the same examples and a failure on CI fails again locally; ``explore``
(``HYPOTHESIS_PROFILE=explore``) draws fresh random examples to look for new
failures. Neither changes a test's ``max_examples``.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"
SHIPPED = sorted(SCENARIOS_DIR.glob("*.yaml"))

#: A time limit no test should reach: with a work limit it only guards
#: against a hang (the work limit decides).
GENEROUS_S = 300.0


def work_limits(work: int | None = None) -> dict:
    """``solve()`` keywords for a test that asserts a status or a cost: the
    default work limit (or ``work``) and a time limit that does not bind,
    so the verdict is the same on an idle and on a loaded machine."""
    from planner.budget import DEFAULT_WORK_LIMIT

    return {"work_limit": DEFAULT_WORK_LIMIT if work is None else work, "time_limit": GENEROUS_S}


def work_flags(work: int | None = None) -> list:
    """The same for ``planner plan`` / ``batch``: --work-limit W --time-limit GENEROUS_S."""
    kw = work_limits(work)
    return ["--work-limit", str(kw["work_limit"]), "--time-limit", str(kw["time_limit"])]


#: Doctests of planner/ that start what a test module's set-up starts, with
#: that module's xdist group, so one worker pays for it once: the portfolio's
#: fork server, which imports the stack (about 1.5 CPU-s) before its pools.
DOCTEST_GROUPS = {"planner.portfolio.solve_portfolio": "portfolio"}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.name in DOCTEST_GROUPS:
            item.add_marker(pytest.mark.xdist_group(DOCTEST_GROUPS[item.name]))


@pytest.fixture(scope="session", autouse=True)
def warm_stack():
    """Import the planning stack once, so the first test that plans does not
    pay for it and the order of tests does not matter."""
    from planner.warmup import warm_up

    warm_up()


@pytest.fixture
def write_yaml(tmp_path):
    """Write dedented YAML text to a file in ``tmp_path``; returns its path."""

    def write(text: str, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


def in_order_plan(path):
    """The paper's in-order schedule for a scenario file, as a not_found plan,
    whatever :func:`planner.solve` finds (tests that need a colliding table)."""
    from planner import Controls, Plan, Status, load_scenario, optimal_steps
    from planner.control.plan import in_order_schedule

    sc = load_scenario(path)
    steps = optimal_steps(sc.displacements)
    schedule = in_order_schedule(steps)
    return Plan(Status.NOT_FOUND, "the paper's in-order schedule", sc, steps, schedule,
                Controls.from_schedule(steps, schedule))
