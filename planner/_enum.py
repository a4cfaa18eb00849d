"""String options as enums whose error lists the valid choices (as shapely's ``_enum.py``)."""

from __future__ import annotations

import enum

from ._arrays import plain as _plain
from .errors import InputError

__all__ = ["Choice"]


class Choice(str, enum.Enum):
    """A string option. ``parse`` accepts a member or its value and raises
    :class:`InputError` naming ``field`` and every valid value otherwise."""

    @classmethod
    def parse(cls, value, field: str):
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            choices = ", ".join(c.value for c in cls)
            raise InputError(f"{field}: {_plain(value)!r} is not one of {choices}") from None
