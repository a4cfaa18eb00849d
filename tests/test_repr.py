"""Result objects print as one short line whatever the team's size: the class,
how it ended, and arrays by their shape (not screens of numbers)."""

from __future__ import annotations

import numpy as np
import pytest

from planner import Controls, Piece, Plan, Scenario, Status, certify, optimal_steps, replay


def _results(n: int) -> dict:
    rng = np.random.default_rng(n)
    sc = Scenario.from_arrays(rng.uniform(0, 10 * n, (n, 2)), rng.uniform(0, 10 * n, (n, 2)), name="team")
    steps = optimal_steps(sc.displacements)
    schedule = tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))
    plan = Plan(Status.NOT_FOUND, "the in-order schedule " + "x" * 200, sc, steps, schedule,
                Controls.from_schedule(steps, schedule))
    return {"Scenario": sc, "StepPlan": steps, "Controls": plan.controls, "Plan": plan,
            "Certificate": certify(sc, plan.controls), "Trajectory": replay(plan, dt=plan.cost / 50)}


@pytest.mark.parametrize("n", [2, 400])
def test_reprs_are_short_and_say_what_they_are(n):
    for name, obj in _results(n).items():
        text = repr(obj)
        assert text.startswith(name + "(") and "\n" not in text, text
        assert len(text) < 320, text
        assert "array([" not in text  # arrays by shape
    plan = _results(n)["Plan"]
    assert "status=not_found" in repr(plan) and f"n_robots={n}" in repr(plan)
    assert f"cost={plan.cost:.6g}" in repr(plan)
