"""The documentation cannot drift from the code.

``docs/cli.md`` documents the whole command line: every subcommand has its
section, and every flag and every choice the parser accepts is named in it
(the test reads the real parser, so a flag added later without
documentation fails here). Every ``python`` and ``sh`` block of README.md
and docs/*.md runs, each in a fresh folder, unless the line before it says
``<!-- not run: why -->``. Every relative link points at a file that exists.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
CLI = (ROOT / "docs" / "cli.md").read_text()

def _blocks(lang: str) -> list:
    """(id, code) of every fenced block in ``lang`` that is meant to run."""
    out = []
    for page in PAGES:
        lines = page.read_text().splitlines()
        k = 0
        while k < len(lines):
            if lines[k] == f"```{lang}":
                end = lines.index("```", k + 1)
                if not (k and lines[k - 1].startswith("<!-- not run")):
                    out.append(pytest.param("\n".join(lines[k + 1:end]) + "\n",
                                            id=f"{page.relative_to(ROOT)}:{k + 2}"))
                k = end
            k += 1
    return out


@pytest.mark.parametrize("code", _blocks("python"))
def test_python_example_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "<docs example>", "exec"), {"__name__": "__docs_example__"})


@pytest.mark.slow
@pytest.mark.parametrize("code", _blocks("sh"))
def test_shell_example_runs(code, tmp_path):
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    res = subprocess.run(["bash", "-euo", "pipefail", "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_examples_are_found():
    ids = [p.id for p in _blocks("python")] + [p.id for p in _blocks("sh")]
    assert any(i.startswith("README.md:") for i in ids), ids
    assert "<!-- not run" in (ROOT / "docs" / "development.md").read_text()
    assert not any(i.startswith("docs/development.md:") for i in ids)  # its blocks are benchmarks


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_at_files(page):
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
        if "://" not in target:
            assert (page.parent / target).exists(), f"{page.name}: link to {target}"


def _subcommands() -> dict:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _section(command: str) -> str:
    """The text of docs/cli.md from the heading "### `planner COMMAND`" to the next heading."""
    match = re.search(rf"^### `planner {re.escape(command)}`\n(.*?)(?=^#)", CLI + "\n#", re.M | re.S)
    assert match, f"docs/cli.md has no section '### `planner {command}`'"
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
def test_every_flag_of_every_command_is_in_its_cli_section(command):
    text = _section(command)
    missing = [name for name in _documented(_subcommands()[command])
               if not re.search(rf"`[^`]*(?<![\w-]){re.escape(name)}(?![\w-])[^`]*`", text)]
    assert not missing, f"docs/cli.md, section `planner {command}`: document {', '.join(missing)}"


def test_top_level_flags_and_synopsis():
    top = _documented(build_parser())
    assert "--version" in top
    for name in top:
        assert f"planner {name}" in CLI
    for command in _subcommands():
        assert re.search(rf"^planner {command}\b", CLI, re.M), f"synopsis lacks planner {command}"


def test_the_check_would_notice_a_missing_flag():
    parser = argparse.ArgumentParser()
    parser.add_argument("--no-such-flag-documented")
    assert _documented(parser) == ["--no-such-flag-documented"]
    assert "--no-such-flag-documented" not in CLI


def test_top_level_help_says_what_it_does_and_the_exit_statuses():
    text = build_parser().format_help()
    assert "same direction at different speeds" in text
    readme = (ROOT / "README.md").read_text()
    for status in ("0", "1", "2"):
        assert re.search(rf"^\| {status} \|", readme, re.M)  # the README's table of exit statuses
        assert re.search(rf"(status: |, |^){status} ", text, re.M), status
