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
  neither free nor blocked. An image has at most :data:`MAX_IMAGE_PIXELS`
  pixels (4096 x 4096): a few hundred bytes of PNG can claim billions.

Row 0 of a map (the top row of an image) is at the top: cell (row r,
column c) of an H-row map covers x in origin_x + cell * [c, c + 1],
y in origin_y + cell * [H - 1 - r, H - r]. The map border is the
workspace. Blocked cells are merged (runs of a row, then a union) into
few simple polygons; a merged region enclosing free cells (a polygon
with holes) is cut through each hole until every piece is simple, since
:class:`~planner.problem.scenario.PolygonObstacle` holds one ring. All geometry is
built in integer grid units, so the merge and the cuts are exact.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._arrays import read_only
from ..errors import ScenarioError
from .scenario import PolygonObstacle, Workspace

__all__ = ["GridMap", "load_map", "read_grid", "grid_polygons", "FREE_CHARS", "BLOCKED_CHARS",
           "MAX_IMAGE_PIXELS"]

#: MovingAI terrain: passable and impassable characters.
FREE_CHARS = ".GS"
BLOCKED_CHARS = "@OTW"

#: Grey value below which an image pixel is blocked.
DARK_BELOW = 128

#: Most pixels an occupancy image may have (4096 x 4096; decoding it takes
#: about 80 MB). Checked from the header, before any pixel is decoded.
MAX_IMAGE_PIXELS = 4096 * 4096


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
    chars = np.array([list(row) for row in rows]).reshape(h, w)
    free = np.isin(chars, list(FREE_CHARS))
    blocked = np.isin(chars, list(BLOCKED_CHARS))
    bad = np.argwhere(~(free | blocked))
    if len(bad):
        r, c = map(int, bad[0])
        raise _map_error(path, f"line {k + r + 1}, column {c + 1}: unknown cell {str(chars[r, c])!r} "
                               f"(free: {' '.join(FREE_CHARS)}; blocked: {' '.join(BLOCKED_CHARS)})")
    return blocked


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    too_big = f"more pixels than the {MAX_IMAGE_PIXELS} (4096 x 4096) allowed for a map image"
    try:
        with warnings.catch_warnings():
            # Pillow's own bomb check (far above ours) warns or refuses: either way too big
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as img:
                if img.width * img.height > MAX_IMAGE_PIXELS:
                    raise _map_error(path, f"{img.width} x {img.height}: {too_big}")
                if img.width < 1 or img.height < 1:
                    raise _map_error(path, "image has no pixels")
                img.load()
                rgba = np.asarray(img.convert("RGBA"))
                grey = np.asarray(img.convert("L"))
    except ScenarioError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise _map_error(path, too_big) from None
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


def _split_holes(poly):
    """Simple pieces of a polygon: cut through each hole until none is left."""
    import shapely
    from shapely.geometry import box

    out, todo = [], [poly]
    while todo:
        p = todo.pop()
        if not p.interiors:
            out.append(p)
            continue
        hx0, _, hx1, _ = p.interiors[0].bounds
        cut = (hx0 + hx1) / 2.0
        if hx1 - hx0 >= 2:
            cut = float(np.floor(cut))  # stay on the grid when the hole is wide
        x0, y0, x1, y1 = p.bounds
        for half in (box(x0, y0, cut, y1), box(cut, y0, x1, y1)):
            piece = p.intersection(half)
            todo.extend(g for g in shapely.get_parts(piece)
                        if g.geom_type == "Polygon" and g.area > 0)
    return out


def _ring_vertices(poly) -> np.ndarray:
    """Exterior ring without the closing point and without collinear vertices."""
    v = np.asarray(poly.exterior.coords)[:-1]
    while len(v) > 3:
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        cross = (v[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) \
            - (v[:, 1] - prev[:, 1]) * (nxt[:, 0] - prev[:, 0])
        flat = cross == 0.0  # exact: integer coordinates
        if not flat.any():
            break
        v = v[~flat | np.roll(flat, 1)] if flat.all() else v[~flat]
    first = np.lexsort((v[:, 0], v[:, 1]))[0]  # start at the lowest, then leftmost vertex
    return np.roll(v, -first, axis=0)


def grid_polygons(blocked, cell: float = 1.0, origin=(0.0, 0.0)) -> tuple[PolygonObstacle, ...]:
    """Merge the blocked cells of a grid into simple polygon obstacles.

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
        Their union is exactly the union of the blocked cells; they overlap
        at most along edges. Ordered by lower-left corner.

    Examples
    --------
    >>> ring = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], bool)   # a hole in the middle
    >>> polys = grid_polygons(ring)
    >>> from shapely.geometry import Polygon
    >>> len(polys), sum(Polygon(p.vertices).area for p in polys)
    (2, 8.0)
    """
    import shapely

    blocked = np.asarray(blocked, bool)
    if blocked.ndim != 2:
        raise ScenarioError("map", f"expected a 2-D grid, got shape {blocked.shape}")
    if not blocked.any():
        return ()
    runs = _row_runs(blocked)
    merged = shapely.union_all(shapely.box(runs[:, 0], runs[:, 1], runs[:, 2], runs[:, 3]))
    pieces = []
    for part in shapely.get_parts(merged):
        if part.geom_type == "Polygon" and part.area > 0:
            pieces.extend(_split_holes(part))
    rings = [_ring_vertices(p) for p in pieces]
    rings.sort(key=lambda v: (float(v[:, 1].min()), float(v[:, 0].min())))
    o = np.asarray(origin, float).reshape(2)
    return tuple(PolygonObstacle(o + float(cell) * v) for v in rings)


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
