"""Command-line interface: a thin layer over the library.

Exit status: 0 success, 1 no collision-free plan (the plan file says why),
2 invalid input (one line on stderr naming the field; nothing written).

Each subcommand is a pair ``_add_NAME(subparsers)`` / ``_cmd_NAME(args)``.
"""

from __future__ import annotations

import argparse
import sys

from .errors import InputError, PlannerError

__all__ = ["main", "build_parser"]

EXIT_OK, EXIT_NOT_FOUND, EXIT_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="planner", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in _SUBCOMMANDS:
        add(sub)
    return parser


# Subcommands register here, in the order data flows.
_SUBCOMMANDS: list = []


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("planner: interrupted", file=sys.stderr)
        return 130
    except PlannerError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return EXIT_NOT_FOUND


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
