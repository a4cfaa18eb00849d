"""Where figures and movies go: the file formats, and the checks of an output
path made before anything is drawn."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Sequence

from ..errors import InputError

__all__ = ["FIGURE_FORMATS", "MOVIE_FORMATS", "check_output"]

#: Static figure formats, chosen by the file suffix.
FIGURE_FORMATS = ("png", "svg", "pdf")
#: Movie formats: GIF needs only Pillow; MP4 needs ffmpeg on the PATH.
MOVIE_FORMATS = ("gif", "mp4")


def check_output(path, formats: Sequence[str] = FIGURE_FORMATS, *,
                 option: str = "path") -> tuple[Path, str]:
    """Validate an output path: its suffix picks the format, its folder must exist.

    Returns ``(path, format)``; raises :class:`InputError` naming ``option``.

    Examples
    --------
    >>> check_output("out.svg")
    (PosixPath('out.svg'), 'svg')
    >>> check_output("out.jpg", option="-o")
    Traceback (most recent call last):
    ...
    planner.errors.InputError: -o: unsupported format '.jpg' (choose .png, .svg, .pdf)
    """
    path = Path(os.fspath(path))
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in formats:
        choices = ", ".join("." + f for f in formats)
        shown = path.suffix or "no suffix"
        raise InputError(f"{option}: unsupported format '{shown}' (choose {choices})"
                         if path.suffix else f"{option}: {path.name!r} has no suffix (choose {choices})")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option}: folder {str(parent)!r} does not exist")
    if path.is_dir():
        raise InputError(f"{option}: {str(path)!r} is a directory")
    if fmt == "mp4" and not _ffmpeg_available():
        raise InputError(f"{option}: writing .mp4 needs ffmpeg, which is not installed; "
                         f"write a .gif instead")
    return path, fmt


def _ffmpeg_available() -> bool:
    return shutil.which("ffmpeg") is not None
