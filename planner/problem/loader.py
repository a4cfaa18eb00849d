"""YAML text -> mapping: a safe loader that refuses repeated keys and reads
``1e3`` as a number, and a fast lane for the robot lists of big teams."""

from __future__ import annotations

import os
import re
from typing import Any

import yaml

from ..errors import ScenarioError

__all__ = ["UniqueKeyLoader", "load_yaml"]


#: libyaml's loader when PyYAML has it (6x faster), else the pure-Python one.
_SafeLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class UniqueKeyLoader(_SafeLoader):
    """``yaml.SafeLoader`` that rejects a key given twice in one mapping, and
    reads ``1e3`` as the number people mean (YAML 1.2; YAML 1.1 wants ``1.0e3``)."""


UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))

_MERGE_TAG = "tag:yaml.org,2002:merge"


def _construct_unique_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:  # ``<<: *base``: merged keys may be overridden
            continue
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:  # unhashable key; let the base constructor complain
            break
        if dup:
            line = key_node.start_mark.line + 1
            raise ScenarioError(str(key), f"key given twice (line {line})")
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_unique_mapping)


# A fast lane for big teams. libyaml (even through CSafeLoader) builds about
# 25 000 robots a second: 4 s for 10^5. Robot lists written one robot per
# line (``- {name: r1, start: [x, y], goal: [x, y], radius: r}``, as
# ``planner generate`` writes them) or in PyYAML's block style (``- name:
# r1`` then ``  start: [x, y]``, ...) are read here with one regular
# expression per line, into exactly the values YAML gives: numbers written
# plainly (``-12``, ``0.5``, ``1.5e-3``), names that YAML reads as strings.
# Everything else, and any doubt, goes to YAML whole (see load_yaml).
_NUM = r"-?(?:0|[1-9][0-9]{0,30})(?:\.[0-9]{1,30})?(?:[eE][-+]?[0-9]{1,3})?"
_WORD = r"[A-Za-z_][A-Za-z0-9_-]{0,200}"
_VALUE = rf"\[{_NUM}, {_NUM}\]|{_NUM}|{_WORD}"
_PAIR = rf"(name|start|goal|radius|max_speed): ({_VALUE})"
_FLOW_ROBOT = re.compile(rf"( *)- \{{{_PAIR}((?:, {_PAIR})*)\}}")
_BLOCK_FIRST = re.compile(rf"( *)- {_PAIR}")
_BLOCK_NEXT = re.compile(rf"( *){_PAIR}")
_PAIRS = re.compile(_PAIR)
#: The form ``planner generate`` writes, read with one match.
_GENERATED_ROBOT = re.compile(rf"( *)- \{{name: ({_WORD}), start: \[({_NUM}), ({_NUM})\], "
                              rf"goal: \[({_NUM}), ({_NUM})\], radius: ({_NUM})"
                              rf"(?:, max_speed: ({_NUM}))?\}}")
#: Plain words YAML 1.1 reads as booleans or null.
_NOT_STRINGS = frozenset("yes Yes YES no No NO true True TRUE false False FALSE on On ON off Off "
                         "OFF null Null NULL".split())


def _yaml_number(text: str):
    return float(text) if "." in text or "e" in text or "E" in text else int(text)


def _scalar(text: str):
    """The value YAML gives a scalar the fast lane accepts (None: not one)."""
    if text[0] == "[":
        a, b = text[1:-1].split(", ")
        return [_yaml_number(a), _yaml_number(b)]
    if text[0] == "-" or text[0].isdigit():
        return _yaml_number(text)
    return None if text in _NOT_STRINGS else text


def _fast_robots(lines: list[str], first: int):
    """Parse the robot lines after ``robots:`` (line ``first - 1``): returns
    (robots, end), ``end`` the first line after them, or None when a line is
    not one the fast lane reads."""
    robots: list[dict] = []
    indent = None
    k = first
    while k < len(lines):
        line = lines[k]
        if not line.strip() or line.lstrip().startswith("#"):
            k += 1
            continue
        m = _GENERATED_ROBOT.fullmatch(line)
        if m is not None and m.group(2) not in _NOT_STRINGS:
            if indent is None:
                indent = m.group(1)
            if m.group(1) != indent:
                return None
            g = m.groups()
            robot = {"name": g[1], "start": [_yaml_number(g[2]), _yaml_number(g[3])],
                     "goal": [_yaml_number(g[4]), _yaml_number(g[5])], "radius": _yaml_number(g[6])}
            if g[7] is not None:
                robot["max_speed"] = _yaml_number(g[7])
            robots.append(robot)
            k += 1
            continue
        m = _FLOW_ROBOT.fullmatch(line)
        if m is None:
            m = _BLOCK_FIRST.fullmatch(line)
            if m is None:
                if line[0] in " \t-":  # more of the list, in a form not read here
                    return None
                break
            pairs = [m.group(2, 3)]
            while k + 1 < len(lines):
                nxt = _BLOCK_NEXT.fullmatch(lines[k + 1])
                if nxt is None or len(nxt.group(1)) != len(m.group(1)) + 2:
                    break
                pairs.append(nxt.group(2, 3))
                k += 1
        else:
            pairs = [m.group(2, 3)] + _PAIRS.findall(m.group(4))
        if indent is None:
            indent = m.group(1)
        if m.group(1) != indent:
            return None
        robot = {}
        for key, text in pairs:
            value = _scalar(text)
            if key in robot or value is None:  # a key given twice, or not a string
                return None
            robot[key] = value
        robots.append(robot)
        k += 1
    return robots, k


def load_yaml(text: str):
    """``yaml.load(text, Loader=UniqueKeyLoader)``, with a top-level
    ``robots:`` list read by the fast lane when it can. The rest of the file
    is still parsed by YAML, with the robot lines blanked (line numbers
    keep) and ``robots:`` given a one-off placeholder; the result is used
    only when that placeholder came back as the top-level block mapping's
    ``robots`` value. Otherwise (or on any error) YAML parses the original
    text, so every message and verdict is YAML's own."""
    lines = text.split("\n")
    heads = [k for k, line in enumerate(lines) if line == "robots:"]
    if len(heads) == 1 and len(lines) > 64:
        fast = _fast_robots(lines, heads[0] + 1)
        if fast is not None and fast[0]:
            robots, end = fast
            token = f"fast_lane_{os.urandom(8).hex()}"
            blanked = lines[:heads[0]] + [f"robots: {token}"] + [""] * (end - heads[0] - 1) + lines[end:]
            try:
                loader = UniqueKeyLoader("\n".join(blanked))
                try:
                    node = loader.get_single_node()
                    if isinstance(node, yaml.MappingNode) and not node.flow_style:
                        data = loader.construct_document(node)
                        if isinstance(data, dict) and data.get("robots") == token:
                            data["robots"] = robots
                            return data
                finally:
                    loader.dispose()
            except (yaml.YAMLError, ScenarioError, RecursionError, ValueError):
                pass
    return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
