"""Deadlines: every stage of planning stops when its budget is spent.

A deadline is a :func:`time.perf_counter` value (``None``: no deadline) or a
:class:`planner.budget.Budget` (a deadline and a work allowance). Long
stages call :func:`check_deadline` between chunks of bounded work, so they
stop within a chunk of the limit (and a budget counts one unit of work per
chunk); a stage that runs out raises
:class:`~planner.errors.DeadlineExceeded` naming itself, and
:func:`planner.solve` turns that into a ``not_found`` plan whose message
says which stage ran out. The functions live in :mod:`planner.budget`.
"""

from __future__ import annotations

from .budget import Stage, check_deadline, deadline_after, over, past

__all__ = ["Stage", "check_deadline", "deadline_after", "over", "past"]
