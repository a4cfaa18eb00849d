"""Maps: grid maps and occupancy images -> polygon obstacles and a workspace.

A scenario may say ``map: FILE`` (path relative to the scenario file) with
optional ``cell`` (side of one cell in scene units, default 1) and
``origin`` (scene coordinates of the map's lower-left corner, default
[0, 0]). Two kinds of file are read:

* MovingAI grid maps (``.map``, the format of the multi-agent path-finding
  benchmark of Stern et al. 2019): header lines ``type octile`` (optional),
  ``height H``, ``width W``, ``map``, then H rows of W characters; ``.``,
  ``G`` and ``S`` are free, ``@``, ``O``, ``T`` and ``W`` blocked.
* occupancy images (anything Pillow opens: PNG, PGM, BMP, ...): a dark
  pixel (grey value < 128) is blocked, one pixel is one cell (``cell`` is
  then metres per pixel). Partly transparent pixels are errors: they say
  neither free nor blocked.

Row 0 of a map (the top row of an image) is at the top: cell (row r,
column c) of an H-row map covers x in origin_x + cell * [c, c + 1],
y in origin_y + cell * [H - 1 - r, H - r]. The map border is the
workspace. Blocked cells are merged into disjoint rectangles by one sweep
(the runs of each row, a run extended down the rows below while they have
the same run), each a :class:`~planner.problem.scenario.PolygonObstacle`;
all geometry is built in integer grid units, so the cover is exact.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._arrays import read_only
from ..errors import ScenarioError
from .scenario import PolygonObstacle, Workspace

__all__ = ["GridMap", "load_map", "read_grid", "grid_polygons", "FREE_CHARS", "BLOCKED_CHARS"]

#: MovingAI terrain: passable and impassable characters.
FREE_CHARS = ".GS"
BLOCKED_CHARS = "@OTW"

#: Grey value below which an image pixel is blocked.
DARK_BELOW = 128


@dataclass(frozen=True)
class GridMap:
    """A grid of free and blocked cells placed in the scene.

    Attributes
    ----------
    blocked : (H, W) bool array
        Row 0 at the top.
    cell : float
        Side of one cell in scene units.
    origin : (2,) array
        Scene coordinates of the lower-left corner of the map.

    Examples
    --------
    >>> g = GridMap(np.array([[False, True], [False, False]]), 1.0, np.zeros(2))
    >>> g.workspace.bounds
    (0.0, 0.0, 2.0, 2.0)
    >>> [o.vertices.tolist() for o in g.obstacles]
    [[[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]]
    >>> g.centre(1, 0).tolist()
    [0.5, 0.5]
    """

    blocked: np.ndarray
    cell: float = 1.0
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self):
        object.__setattr__(self, "blocked", read_only(self.blocked, bool))
        object.__setattr__(self, "cell", float(self.cell))
        object.__setattr__(self, "origin", read_only(self.origin).reshape(2))

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    @property
    def workspace(self) -> Workspace:
        h, w = self.shape
        ox, oy = map(float, self.origin)
        return Workspace(ox, oy, ox + w * self.cell, oy + h * self.cell)

    @property
    def obstacles(self) -> tuple[PolygonObstacle, ...]:
        return grid_polygons(self.blocked, self.cell, self.origin)

    def centre(self, row, col) -> np.ndarray:
        """Scene coordinates of cell centres; ``row``, ``col`` scalars or arrays."""
        h = self.shape[0]
        x = self.origin[0] + (np.asarray(col, float) + 0.5) * self.cell
        y = self.origin[1] + (h - 1 - np.asarray(row, float) + 0.5) * self.cell
        return np.stack([x, y], axis=-1)

    def free_cells(self) -> np.ndarray:
        """(k, 2) int array of (row, col) of the free cells, row-major."""
        return np.argwhere(~self.blocked)


def _map_error(path, reason: str) -> ScenarioError:
    return ScenarioError("map", f"{path}: {reason}")


def _read_movingai(path: Path, text: str) -> np.ndarray:
    lines = text.split("\n")
    header: dict[str, int] = {}
    k = 0
    while k < len(lines):
        line = lines[k].strip()
        k += 1
        if not line:
            continue
        word, _, rest = line.partition(" ")
        word = word.lower()
        if word == "map" and not rest.strip():
            break
        if word == "type":
            continue
        if word in ("height", "width"):
            try:
                value = int(rest.strip())
            except ValueError:
                raise _map_error(path, f"line {k}: expected '{word} N' with an integer N, "
                                       f"got {line[:40]!r}") from None
            if value < 1:
                raise _map_error(path, f"line {k}: {word} must be >= 1, got {value}")
            header[word] = value
            continue
        raise _map_error(path, f"line {k}: expected a header line (type, height, width, map), "
                               f"got {line[:40]!r}")
    else:
        raise _map_error(path, "no 'map' line (expected a MovingAI header: type, height, width, map)")
    for word in ("height", "width"):
        if word not in header:
            raise _map_error(path, f"header has no '{word}' line")
    h, w = header["height"], header["width"]
    rows = []
    for r in range(h):
        if k + r >= len(lines) or not lines[k + r].rstrip("\r"):
            raise _map_error(path, f"line {k + r + 1}: expected row {r} of {h} ({w} cells), "
                                   f"got {'the end of the file' if k + r >= len(lines) else 'an empty line'}")
        row = lines[k + r].rstrip("\r")
        if len(row) != w:
            raise _map_error(path, f"line {k + r + 1}: expected {w} cells, got {len(row)}")
        rows.append(row)
    for extra in range(k + h, len(lines)):
        if lines[extra].strip():
            raise _map_error(path, f"line {extra + 1}: text after the {h} map rows")
    # one code point per cell (UTF-32): a vectorized pass, whatever the characters
    chars = np.frombuffer("".join(rows).encode("utf-32-le"), np.uint32).reshape(h, w)
    free = np.isin(chars, [ord(ch) for ch in FREE_CHARS])
    blocked = np.isin(chars, [ord(ch) for ch in BLOCKED_CHARS])
    bad = np.argwhere(~(free | blocked))
    if len(bad):
        r, c = map(int, bad[0])
        raise _map_error(path, f"line {k + r + 1}, column {c + 1}: unknown cell {rows[r][c]!r} "
                               f"(free: {' '.join(FREE_CHARS)}; blocked: {' '.join(BLOCKED_CHARS)})")
    return blocked


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            if img.width < 1 or img.height < 1:
                raise _map_error(path, "image has no pixels")
            rgba = np.asarray(img.convert("RGBA"))
            grey = np.asarray(img.convert("L"))
    except UnidentifiedImageError:
        raise _map_error(path, "not a MovingAI .map file nor an image Pillow can read") from None
    except (OSError, ValueError) as exc:
        raise _map_error(path, f"cannot read the image ({exc})") from None
    alpha = rgba[..., 3]
    bad = np.argwhere(alpha < 255)
    if len(bad):
        r, c = map(int, bad[0])
        raise _map_error(path, f"pixel (x={c}, y={r}): transparent (alpha {int(alpha[r, c])}), "
                               "neither free nor blocked; use an opaque image")
    return grey < DARK_BELOW


def read_grid(path) -> np.ndarray:
    """The blocked cells of a map file: (H, W) bool, row 0 at the top.

    Raises
    ------
    ScenarioError
        Field ``map``, naming the file and the line (and column) or pixel.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.map"
    >>> _ = p.write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\n.x.\\n")
    >>> read_grid(p)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: map: ...m.map: line 6, column 2: unknown cell 'x' (free: . G S; blocked: @ O T W)
    """
    path = Path(os.fspath(path))
    from .scenario import read_input_file

    raw = read_input_file(path, lambda reason: _map_error(path, reason), "a map file")
    if not raw.strip():
        raise _map_error(path, "file is empty")
    head = raw[:64].lstrip().lower()
    if head.startswith((b"type", b"height", b"width")):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise _map_error(path, "not a text file (not UTF-8)") from None
        return _read_movingai(path, text)
    return _read_image(path)


def load_map(path, *, cell: float = 1.0, origin=(0.0, 0.0)) -> GridMap:
    """Read a map file (see :func:`read_grid`) and place it in the scene."""
    return GridMap(read_grid(path), cell, np.asarray(origin, float))


# ---------------------------------------------------------------------------
# Blocked cells -> simple polygons (integer grid units, y up).


def _row_runs(blocked: np.ndarray):
    """Maximal horizontal runs of blocked cells as boxes (x0, y0, x1, y1), y up."""
    h, w = blocked.shape
    pad = np.zeros((h, w + 2), dtype=np.int8)
    pad[:, 1:-1] = blocked
    d = np.diff(pad, axis=1)
    rs, cs = np.nonzero(d == 1)
    re, ce = np.nonzero(d == -1)  # same row order, one end per start
    y0 = h - 1 - rs
    return np.stack([cs, y0, ce, y0 + 1], axis=1)


def _rectangles(blocked: np.ndarray) -> np.ndarray:
    """Blocked cells as disjoint rectangles (x0, y0, x1, y1), y up: the runs
    of each row, a run merged with the same run of the row below it. One
    pass over the cells and a sort of the runs."""
    runs = _row_runs(blocked)
    if not len(runs):
        return runs.reshape(0, 4)
    order = np.lexsort((runs[:, 1], runs[:, 2], runs[:, 0]))  # by x0, x1, then y
    r = runs[order]
    same = (r[1:, 0] == r[:-1, 0]) & (r[1:, 2] == r[:-1, 2]) & (r[1:, 1] == r[:-1, 3])
    first = np.flatnonzero(np.concatenate([[True], ~same]))
    last = np.concatenate([first[1:] - 1, [len(r) - 1]])
    out = np.stack([r[first, 0], r[first, 1], r[first, 2], r[last, 3]], axis=1)
    return out[np.lexsort((out[:, 0], out[:, 1]))]  # by lower-left corner: y, then x


def grid_polygons(blocked, cell: float = 1.0, origin=(0.0, 0.0)) -> tuple[PolygonObstacle, ...]:
    """Merge the blocked cells of a grid into rectangle obstacles.

    Parameters
    ----------
    blocked : (H, W) bool array
        Row 0 at the top.
    cell : float
        Cell side in scene units.
    origin : (2,) sequence
        Scene coordinates of the lower-left map corner.

    Returns
    -------
    tuple of PolygonObstacle
        Rectangles (each a maximal run of a row, extended down the rows
        below while they have the same run): their union is exactly the
        union of the blocked cells, they overlap at most along edges, and
        they are found in time linear in the cells. Ordered by lower-left
        corner.

    Examples
    --------
    >>> ring = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], bool)   # a hole in the middle
    >>> polys = grid_polygons(ring)
    >>> from shapely.geometry import Polygon
    >>> len(polys), sum(Polygon(p.vertices).area for p in polys)
    (4, 8.0)
    """
    blocked = np.asarray(blocked, bool)
    if blocked.ndim != 2:
        raise ScenarioError("map", f"expected a 2-D grid, got shape {blocked.shape}")
    rects = _rectangles(blocked).astype(float)
    o = np.asarray(origin, float).reshape(2)
    x0, y0, x1, y1 = (o[k % 2] + float(cell) * rects[:, k] for k in range(4))
    ring = np.stack([np.stack([x0, y0], 1), np.stack([x1, y0], 1), np.stack([x1, y1], 1),
                     np.stack([x0, y1], 1)], axis=1)  # counter-clockwise from the lower left
    ring.setflags(write=False)
    return tuple(PolygonObstacle.from_ccw(v) for v in ring)


def scenario_map(mapping, base_dir, obstacles, workspace):
    """The ``map``, ``cell`` and ``origin`` keys of a scenario mapping: the
    scenario's obstacles with the map's polygons appended, and the map
    border as the workspace. Used by :func:`planner.problem.scenario.parse_scenario`."""
    from .scenario import _number, _point

    if "map" not in mapping:
        key = "cell" if "cell" in mapping else "origin"
        raise ScenarioError(key, "only allowed with 'map'")
    if workspace is not None:
        raise ScenarioError("workspace", "not allowed with 'map' (the map border is the workspace)")
    name = mapping["map"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError("map", "expected a file name (a MovingAI .map file or an image)")
    cell = _number(mapping["cell"], "cell") if "cell" in mapping else 1.0
    if not cell > 0:
        raise ScenarioError("cell", "must be > 0")
    origin = _point(mapping["origin"], "origin") if "origin" in mapping else np.zeros(2)
    path = Path(name)
    if not path.is_absolute() and base_dir is not None:
        path = Path(os.fspath(base_dir)) / path
    grid = load_map(path, cell=cell, origin=origin)
    return tuple(obstacles) + grid.obstacles, grid.workspace
