"""Short ``repr`` for result objects: a few named fields, arrays by shape.

The dataclasses' own repr prints every array in full (screens of numbers
for ``print(plan)``); a result's repr names what it is and how it ended.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

import numpy as np

__all__ = ["summary_repr"]

_LONGEST_TEXT = 70


def _short(value) -> str:
    if isinstance(value, np.ndarray):
        return f"<array {value.shape}>"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    if isinstance(value, str):
        text = value if len(value) <= _LONGEST_TEXT else value[:_LONGEST_TEXT - 3] + "..."
        return repr(text)
    if isinstance(value, (tuple, list)):
        return f"<{len(value)} item{'' if len(value) == 1 else 's'}>"
    if isinstance(value, Mapping):
        return f"<{len(value)} key{'' if len(value) == 1 else 's'}>"
    return repr(value)


def summary_repr(*names: str):
    """A ``__repr__`` showing only the attributes ``names``.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Result:
    ...     cost: float
    ...     path: np.ndarray
    ...     __repr__ = summary_repr("cost", "path")
    >>> Result(1 / 3, np.zeros((4, 2)))
    Result(cost=0.333333, path=<array (4, 2)>)
    """

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={_short(getattr(self, name))}" for name in names)
        return f"{type(self).__name__}({fields})"

    return __repr__
