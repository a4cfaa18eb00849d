"""The commands' checks of their paths: every output writable and none an
input or another output; library errors worded with the command's flags."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError

__all__ = ["as_flags", "check_distinct", "check_writable"]

def check_writable(path: str, flag: str) -> None:
    out = Path(path)
    if out.is_dir():
        raise InputError(f"{flag}: {path} is a directory")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag}: directory {str(parent)!r} is not writable")


def _same_file(a: str, b: str) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links, bind mounts
    except OSError:
        return False


def check_distinct(inputs: dict, outputs: dict) -> None:
    """Every output path differs from every input and from every other output
    (``plan s.yaml -o s.yaml`` would destroy the scenario)."""
    outs = [(flag, path) for flag, path in outputs.items() if path is not None]
    for q, (flag, path) in enumerate(outs):
        for what, src in inputs.items():
            if _same_file(path, src):
                raise InputError(f"{flag}: {path} is the {what} (an input); choose another path")
        for other, prev in outs[:q]:
            if _same_file(path, prev):
                raise InputError(f"{flag}: {path} is also the output {other}; give each output its own path")


@contextmanager
def as_flags(flags: dict):
    """Library errors naming an argument (``dt: ...``) name the flag instead (``--dt: ...``)."""
    try:
        yield
    except InputError as exc:
        field, sep, rest = str(exc).partition(": ")
        if sep and field in flags:
            raise InputError(f"{flags[field]}: {rest}") from None
        raise
