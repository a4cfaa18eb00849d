"""What each ``planner`` command does, once its arguments parse.

:mod:`planner.cli` holds the parser (its flags, help and the checks argparse
makes) and imports no more than that, so ``planner --help``, ``--version`` and
a bad flag answer at once; it then imports the module here that runs the
command: plan, simulate, figures (render, animate, export), generate, batch
(batch, summarize). Each imports what it needs at module level, and none
imports the CLI. Each command is ``cmd_NAME(args, startup_s)``: ``startup_s``
the seconds its module took to import (``plan`` adds them to the start-up it
records, ``stats.command.startup_s``); it returns the exit status.
"""

__all__ = ["EXIT_OK", "EXIT_NOT_FOUND", "EXIT_INPUT", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_NOT_FOUND, EXIT_INPUT = 0, 1, 2
#: Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
