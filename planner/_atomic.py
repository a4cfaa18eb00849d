"""Atomic file output, shared by every writer in the package.

A file is written to a temporary file beside its destination, flushed to
disk and moved in place with :func:`os.replace`, so a reader (or a rerun
after ``kill -9``) never sees half a file, and a failed write leaves the old
file untouched and no temporary behind.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import Callable

from .errors import InputError

__all__ = ["write_atomically", "write_text_atomically", "write_all_or_none", "compact_number_lists",
           "json_lines", "number_table_csv"]


def write_atomically(path, write: Callable[[str], None], *, keep_suffix: bool = False) -> None:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then move it in place.

    The temporary file is hidden and ends in ``.tmp`` (what readers of a
    folder skip, and what a rerun after ``kill -9`` sweeps up); with
    ``keep_suffix`` it ends in ``.tmp`` plus the real suffix instead, for
    writers that pick the format from the name (Pillow).

    Raises
    ------
    InputError
        If ``path`` is a directory, its folder does not exist, or the write
        fails with an OS error (naming the path).
    """
    path = Path(os.fspath(path))
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{path}: is a directory")
    if not parent.is_dir():
        raise InputError(f"{path}: directory {str(parent)!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.",
                                   suffix=".tmp" + (path.suffix if keep_suffix else ""))
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        raise


def _check_destination(path: Path) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{path}: is a directory")
    if not parent.is_dir():
        raise InputError(f"{path}: directory {str(parent)!r} does not exist")
    return parent


def write_all_or_none(outputs) -> None:
    """Write several files so that either all of them appear or none does.

    ``outputs`` is a sequence of ``(path, write)``: ``write(tmp_path)``
    writes one output to a temporary file beside its destination (with the
    destination's suffix, for writers that pick the format from the name).
    Every temporary is created first (an unwritable folder fails before
    anything is written), then every writer runs, and only when all have
    succeeded are the files moved in place. On any failure the temporaries
    are removed and no destination is touched.

    Raises
    ------
    InputError
        A destination that is a directory, a missing or unwritable folder, or
        an OS error while writing (naming the path).
    """
    outputs = [(Path(os.fspath(p)), w) for p, w in outputs]
    temps: list[str] = []
    try:
        for path, _ in outputs:
            parent = _check_destination(path)
            try:
                fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.",
                                           suffix=".tmp" + path.suffix)
            except OSError as exc:
                raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
            os.close(fd)
            temps.append(tmp)
        for (path, write), tmp in zip(outputs, temps):
            try:
                write(tmp)
            except OSError as exc:
                raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        umask = os.umask(0)
        os.umask(umask)
        for tmp in temps:
            os.chmod(tmp, 0o666 & ~umask)
        for (path, _), tmp in zip(outputs, temps):
            os.replace(tmp, path)
    finally:
        for tmp in temps:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


def write_text_atomically(path, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)

    write_atomically(path, write)


_NUMBER_LIST = re.compile(r"\[\s+([-+0-9.eE]+(?:,\s+[-+0-9.eE]+)*)\s+\]")


def compact_number_lists(text: str) -> str:
    """Put JSON lists of plain numbers on one line: a point or a speed row per line."""
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]",
                            text)


def json_lines(data: dict) -> str:
    """A JSON object as text a person can read and a machine writes fast:
    one key per line; a list of lists or objects (robots, control rows) one
    item per line, each item compact; small objects indented. Linear time
    through the C encoder (``json.dumps(indent=...)`` is pure Python, about
    10x slower). Non-finite numbers raise ValueError.

    Examples
    --------
    >>> print(json_lines({"name": "a", "rows": [{"v": [1.0, 2.5]}, {"v": [3, 4]}],
    ...                   "stats": {"n": 2}}))
    {
      "name": "a",
      "rows": [
        {"v": [1.0, 2.5]},
        {"v": [3, 4]}
      ],
      "stats": {
        "n": 2
      }
    }
    """
    import json

    dump = json.JSONEncoder(allow_nan=False).encode  # one encoder for every line

    parts = []
    for key, value in data.items():
        head = "  " + dump(str(key)) + ": "
        if isinstance(value, list) and value and all(isinstance(v, (list, dict)) for v in value):
            body = "[\n" + ",\n".join("    " + dump(v) for v in value) + "\n  ]"
        elif isinstance(value, dict) and value:
            body = compact_number_lists(json.dumps(value, indent=2, allow_nan=False)).replace("\n", "\n  ")
        else:
            body = dump(value)
        parts.append(head + body)
    return "{\n" + ",\n".join(parts) + "\n}"


def number_table_csv(header: list[str], table) -> str:
    """CSV text: the ``header`` row, then one row per row of ``table`` (a 2-D
    float array), every number in full precision (``repr`` round-trips
    exactly; numbers need no quoting). Vectorized: about 0.7 us a number.

    Examples
    --------
    >>> import numpy as np
    >>> print(number_table_csv(["t", "v_1"], np.array([[0.0, 0.1], [1.5, -2.0]])), end="")
    t,v_1
    0.0,0.1
    1.5,-2.0
    """
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(header)
    buf.writelines(",".join(map(repr, row)) + "\n" for row in table.tolist())
    return buf.getvalue()
