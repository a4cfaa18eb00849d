"""The README documents the whole command line: every subcommand has its
section, and every flag and every choice the parser accepts is named in
it. The test reads the real parser, so a flag added later without
documentation fails here."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from planner.cli import build_parser

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def _subcommands() -> dict:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _section(command: str) -> str:
    """The README text from the heading "### `planner COMMAND`" to the next heading."""
    match = re.search(rf"^### `planner {re.escape(command)}`\n(.*?)(?=^#)", README + "\n#", re.M | re.S)
    assert match, f"README.md has no section '### `planner {command}`'"
    return match.group(1)


def _documented(parser: argparse.ArgumentParser) -> list[str]:
    """Every flag (long form) and every choice the parser accepts."""
    names = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        names += [s for s in action.option_strings if s.startswith("--")]
        names += [str(c) for c in action.choices or ()]
    return names


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_flag_of_every_command_is_in_its_readme_section(command):
    text = _section(command)
    missing = [name for name in _documented(_subcommands()[command])
               if not re.search(rf"`[^`]*(?<![\w-]){re.escape(name)}(?![\w-])[^`]*`", text)]
    assert not missing, f"README.md, section `planner {command}`: document {', '.join(missing)}"


def test_top_level_flags_and_synopsis():
    top = _documented(build_parser())
    assert "--version" in top
    for name in top:
        assert f"planner {name}" in README
    for command in _subcommands():
        assert re.search(rf"^planner {command}\b", README, re.M), f"synopsis lacks planner {command}"


def test_the_check_would_notice_a_missing_flag():
    parser = argparse.ArgumentParser()
    parser.add_argument("--no-such-flag-documented")
    assert _documented(parser) == ["--no-such-flag-documented"]
    assert "--no-such-flag-documented" not in README
