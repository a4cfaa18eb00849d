"""Reading input files defensively: regular files only, up to a size limit.

A device (``/dev/zero``), a FIFO or a socket would block or never end, and a
file of hundreds of megabytes would take minutes to parse; both are refused
with one line before anything is read.
"""

from __future__ import annotations

import gc
import os
import stat
from contextlib import contextmanager
from typing import Callable

__all__ = ["MAX_SCENARIO_BYTES", "MAX_PLAN_BYTES", "read_input_file", "read_text_file", "input_path", "gc_paused"]

#: Largest scenario file read (32 MiB: about 400 000 robots in flow style).
MAX_SCENARIO_BYTES = 32 * 2 ** 20

#: Largest plan file read (256 MiB).
MAX_PLAN_BYTES = 256 * 2 ** 20


def input_path(path, fail: Callable[[str, str], Exception]) -> str:
    """``os.fspath(path)``, or ``fail("path", reason)`` for a non-path."""
    try:
        text = os.fspath(path)
    except TypeError:
        raise fail("path", f"expected a file path, got {type(path).__name__}") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text or "\x00" in text:
        raise fail("path", f"not a valid file path: {text!r}")
    return text


def read_input_file(path: str, limit: int, fail: Callable[[str, str], Exception],
                    kind: str = "file") -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit`` bytes).

    ``fail(where, reason)`` builds the exception raised for a missing file, a
    directory, a device, FIFO or socket, a file above ``limit`` or a read
    error; ``where`` is ``path``.
    """
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise fail(path, "no such file") from None
    except OSError as exc:
        raise fail(path, f"cannot be read ({exc.strerror or exc})") from None
    except ValueError as exc:  # e.g. a path too long for the platform
        raise fail(path, f"not a valid file path ({exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise fail(path, f"is a directory, not a {kind}")
    if not stat.S_ISREG(info.st_mode):
        raise fail(path, f"not a regular file (a device, FIFO or socket), not a {kind}")
    if info.st_size > limit:
        raise fail(path, f"{info.st_size} bytes, larger than the {limit // 2 ** 20} MiB "
                         f"limit for a {kind}")
    # O_NONBLOCK: should the path have become a FIFO since the stat, open must not hang.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise fail(path, f"cannot be read ({exc.strerror or exc})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise fail(path, f"not a regular file (a device, FIFO or socket), not a {kind}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise fail(path, f"cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if size > limit:
        raise fail(path, f"larger than the {limit // 2 ** 20} MiB limit for a {kind}")
    return b"".join(chunks)


def read_text_file(path: str, limit: int, error: Callable[[str], Exception], kind: str = "file") -> str:
    """The text of the UTF-8 regular file ``path`` (:func:`read_input_file`);
    ``error(reason)`` builds the exception for any reason it is not one
    (binary data, not UTF-8, and those of :func:`read_input_file`)."""
    raw = read_input_file(path, limit, lambda _where, reason: error(reason), kind)
    if b"\x00" in raw:
        raise error("not a text file (binary data)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error("not a text file (not UTF-8)") from None


@contextmanager
def gc_paused():
    """Pause the cyclic garbage collector while a big file becomes objects.

    Its passes over every new dict and list cost as much as the parsing
    itself (10^5 robots: 0.5-1 s of a 1.4-1.9 s load) and find nothing to
    free: reference counting still frees everything, cycles wait for the
    next pass. The collector's state before is restored (left off if it
    was off).

    Examples
    --------
    >>> import gc
    >>> with gc_paused():
    ...     gc.isenabled()
    False
    >>> gc.isenabled()
    True
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@contextmanager
def gc_frozen():
    """Leave the objects that exist now (the scene: a map's tens of
    thousands of obstacles) out of the cyclic collector's passes while the
    block runs (:func:`gc.freeze`): its full passes over them took 50-120
    ms of CPU each while planning on a 400 x 400 map, long stretches
    without a deadline check. Objects made in the block are collected as
    usual; afterwards the frozen ones are tracked again."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
