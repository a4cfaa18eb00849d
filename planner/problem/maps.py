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
workspace. Blocked cells are merged by one sweep into disjoint staircase
polygons (the runs of each row, a run joined to the run above it when each
overlaps only the other: simple, no holes), each a
:class:`~planner.problem.scenario.PolygonObstacle`; all geometry is built in
integer grid units, so the cover is exact.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._arrays import read_only
from .._checks import check_number
from .._files import MAX_SCENARIO_BYTES, read_input_file
from ..budget import Budget, Stage, check_deadline
from ..errors import DeadlineExceeded, ScenarioError
from .blocks import point
from .schema import PolygonObstacle, Workspace

__all__ = ["GridMap", "MapSource", "load_map", "map_digest", "read_grid", "movingai_text", "grid_polygons", "FREE_CHARS",
           "BLOCKED_CHARS", "MAX_IMAGE_PIXELS", "CELLS_PER_UNIT", "POLYGONS_PER_UNIT"]

#: MovingAI terrain: passable and impassable characters.
FREE_CHARS = ".GS"
BLOCKED_CHARS = "@OTW"

#: Grey value below which an image pixel is blocked.
DARK_BELOW = 128

#: Most pixels an occupancy image may have (4096 x 4096; decoding it takes
#: about 80 MB). Checked from the header, before any pixel is decoded.
MAX_IMAGE_PIXELS = 4096 * 4096

#: Reading a map under a budget (:mod:`planner.budget`): one unit of work
#: per this many cells scanned, and per this many polygons made (about a
#: millisecond each here); the budget is checked every :data:`CHUNK` polygons.
CELLS_PER_UNIT = 10_000
POLYGONS_PER_UNIT = 100
CHUNK = 1_000


@dataclass(frozen=True)
class MapSource:
    """Where a scenario's map polygons came from: the map file (absolute
    ``path``, ``sha256`` of its bytes), ``cell`` and ``origin`` as the
    scenario gave them, and ``listed``: how many obstacles the scenario
    listed itself (they come first; the map's follow). A plan file of such a
    scenario names the map instead of its polygons (:mod:`planner.planfile`).

    ``complete`` is False when reading stopped at the budget's limit: the
    scenario then holds the listed obstacles alone and must not be planned
    (:func:`planner.solve` refuses it); ``planner plan`` writes a
    ``not_found`` plan that says so.
    """

    path: str
    sha256: str
    cell: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    listed: int = 0
    complete: bool = True

    def to_dict(self) -> dict:
        """The plan file's ``map`` entry."""
        return {"path": self.path, "sha256": self.sha256, "cell": float(self.cell),
                "origin": [float(v) for v in self.origin]}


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
    return _grid_of(Path(os.fspath(path)), _map_bytes(Path(os.fspath(path))))


def movingai_text(blocked) -> str:
    """A MovingAI map file's text for the (H, W) bool grid ``blocked`` (row 0
    at the top): what :func:`read_grid` reads back.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> blocked = np.array([[False, True, False], [False, False, True]])
    >>> print(movingai_text(blocked), end="")
    type octile
    height 2
    width 3
    map
    .@.
    ..@
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.map"
    >>> _ = p.write_text(movingai_text(blocked))
    >>> bool((read_grid(p) == blocked).all())
    True
    """
    grid = np.asarray(blocked, dtype=bool)
    h, w = grid.shape
    rows = ("".join("@" if b else "." for b in row) for row in grid)
    return f"type octile\nheight {h}\nwidth {w}\nmap\n" + "\n".join(rows) + "\n"


def _map_bytes(path: Path) -> bytes:
    return read_input_file(os.fspath(path), MAX_SCENARIO_BYTES,
                           lambda _where, reason: _map_error(path, reason), "map file")


def map_digest(raw: bytes) -> str:
    """The ``sha256`` a :class:`MapSource` records of a map file's bytes."""
    return hashlib.sha256(raw).hexdigest()


def _grid_of(path: Path, raw: bytes) -> np.ndarray:
    """:func:`read_grid` of the bytes ``raw`` read from ``path``."""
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


def _links(runs: np.ndarray, w: int) -> np.ndarray:
    """For runs (x0, y0, x1, y1) sorted by (y0, x0): the index of the run of
    the row above that overlaps it when each overlaps only the other (they
    then belong to one staircase polygon), else -1. Binary searches on the
    runs encoded as y (w + 1) + x."""
    W = w + 1
    y = runs[:, 1]
    e0, e1 = y * W + runs[:, 0], y * W + runs[:, 2]

    def overlapping(dy):
        first = np.searchsorted(e1, (y + dy) * W + runs[:, 0], side="right")
        last = np.searchsorted(e0, (y + dy) * W + runs[:, 2], side="left") - 1
        return first, last - first + 1

    first_up, n_up = overlapping(1)
    _, n_down = overlapping(-1)
    up = np.full(len(runs), -1)
    one = np.flatnonzero(n_up == 1)
    one = one[n_down[first_up[one]] == 1]
    up[one] = first_up[one]
    return up


def _staircase(chain: np.ndarray) -> np.ndarray:
    """Counter-clockwise ring of a stack of runs (x0, y0, x1, y1), bottom
    first, each overlapping the next: from the lower left, up the right
    ends, back down the left ends; repeated and collinear points dropped."""
    x0, y, x1 = chain[:, 0], chain[:, 1], chain[:, 2]
    right = np.stack([np.repeat(x1, 2), np.stack([y, y + 1], axis=1).ravel()], axis=1)
    left = np.stack([np.repeat(x0[::-1], 2), np.stack([y[::-1] + 1, y[::-1]], axis=1).ravel()], axis=1)
    v = np.concatenate([[[x0[0], y[0]]], right, left[:-1]])
    v = v[np.any(v != np.roll(v, -1, axis=0), axis=1)]
    prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
    cross = (v[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) - (v[:, 1] - prev[:, 1]) * (nxt[:, 0] - prev[:, 0])
    return v[cross != 0]


def _staircases(blocked: np.ndarray, budget: Budget | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Blocked cells as disjoint y-monotone staircase polygons (integer rings,
    y up): the runs of each row, a run joined to the run above when each
    overlaps only the other. Rings ordered by lower-left corner, as their
    vertices stacked (N, 2) and each ring's vertex count."""
    runs = _row_runs(blocked)
    if not len(runs):
        return np.zeros((0, 2), int), np.zeros(0, int)
    check_deadline(budget, Stage.MAP_READING, 0)  # the clock alone between the passes over every run
    runs = runs[np.lexsort((runs[:, 0], runs[:, 1]))]
    check_deadline(budget, Stage.MAP_READING, 0)
    up = _links(runs, blocked.shape[1])
    check_deadline(budget, Stage.MAP_READING, 0)
    has_below = np.zeros(len(runs), bool)
    has_below[up[up >= 0]] = True
    alone = ~has_below & (up < 0)  # one run: a rectangle, made all at once
    r = runs[alone]
    rects = np.stack([r[:, [0, 1]], r[:, [2, 1]], r[:, [2, 3]], r[:, [0, 3]]], axis=1)
    heads = np.flatnonzero(~has_below & (up >= 0)).tolist()
    chains = []
    for k, head in enumerate(heads):
        if k % CHUNK == 0:
            check_deadline(budget, Stage.MAP_READING, -(-min(CHUNK, len(heads) - k) // POLYGONS_PER_UNIT))
        chain = [head]
        while up[chain[-1]] >= 0:
            chain.append(int(up[chain[-1]]))
        chains.append(_staircase(runs[chain]))
    # each ring starts at its lower left: the order of those corners
    first = np.concatenate([rects[:, 0], np.array([v[0] for v in chains], int).reshape(-1, 2)])
    order = np.lexsort((first[:, 0], first[:, 1]))
    sizes = np.concatenate([np.full(len(rects), 4), [len(v) for v in chains]]).astype(int)[order]
    if not chains:
        return rects[order].reshape(-1, 2), sizes
    rings = list(rects) + chains
    return np.concatenate([rings[k] for k in order.tolist()]), sizes


def grid_polygons(blocked, cell: float = 1.0, origin=(0.0, 0.0),
                  budget: Budget | None = None) -> tuple[PolygonObstacle, ...]:
    """Merge the blocked cells of a grid into simple polygon obstacles.

    Parameters
    ----------
    blocked : (H, W) bool array
        Row 0 at the top.
    cell : float
        Cell side in scene units.
    origin : (2,) sequence
        Scene coordinates of the lower-left map corner.
    budget : Budget, optional
        Charged :data:`CELLS_PER_UNIT` / :data:`POLYGONS_PER_UNIT` and
        checked every :data:`CHUNK` polygons: past its limit
        :class:`~planner.errors.DeadlineExceeded` (stage ``map reading``).

    Returns
    -------
    tuple of PolygonObstacle
        Staircases (runs of rows, each joined to the run above it when each
        overlaps only the other): simple and without holes, their union
        exactly the union of the blocked cells, overlapping at most along
        edges, found in time linear in the cells (and a sort of the runs).
        Ordered by lower-left corner.

    Examples
    --------
    >>> ring = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], bool)   # a hole in the middle
    >>> polys = grid_polygons(ring)
    >>> from shapely.geometry import Polygon
    >>> len(polys), sum(Polygon(p.vertices).area for p in polys)
    (4, 8.0)
    """
    return _polygons_of(*_grid_stack(blocked, cell, origin, budget), budget)


def _grid_stack(blocked, cell, origin, budget: Budget | None) -> tuple[np.ndarray, np.ndarray]:
    """The vertices (N, 2, read-only, scene units) of :func:`grid_polygons`
    stacked, and each polygon's vertex count."""
    blocked = np.asarray(blocked, bool)
    if blocked.ndim != 2:
        raise ScenarioError("map", f"expected a 2-D grid, got shape {blocked.shape}")
    check_deadline(budget, Stage.MAP_READING, 1 + blocked.size // CELLS_PER_UNIT)
    rings, sizes = _staircases(blocked, budget)
    o = np.asarray(origin, float).reshape(2)
    verts = o + float(cell) * rings  # one array, each polygon a read-only view of it
    verts.setflags(write=False)
    return verts, sizes


def _polygons_of(verts: np.ndarray, sizes: np.ndarray, budget: Budget | None) -> tuple[PolygonObstacle, ...]:
    ends = np.cumsum(sizes).tolist()
    starts = [0] + ends[:-1]
    out: list[PolygonObstacle] = []
    for k in range(0, len(ends), CHUNK):
        check_deadline(budget, Stage.MAP_READING, -(-min(CHUNK, len(ends) - k) // POLYGONS_PER_UNIT))
        out += PolygonObstacle.views_of(verts, starts[k:k + CHUNK], ends[k:k + CHUNK])
    return tuple(out)


def map_keys(mapping, base_dir, listed, workspace) -> tuple[GridMap, MapSource]:
    """The ``map``, ``cell`` and ``origin`` keys of a scenario mapping: the
    grid placed in the scene and its :class:`MapSource` (``listed``: the
    obstacles the scenario lists itself). Used by
    :func:`planner.problem.parse.parse_scenario`, then :func:`map_obstacles`."""
    if "map" not in mapping:
        key = "cell" if "cell" in mapping else "origin"
        raise ScenarioError(key, "only allowed with 'map'")
    if workspace is not None:
        raise ScenarioError("workspace", "not allowed with 'map' (the map border is the workspace)")
    name = mapping["map"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError("map", "expected a file name (a MovingAI .map file or an image)")
    cell = check_number(mapping["cell"], "cell", minimum=0, strict=True) if "cell" in mapping else 1.0
    origin = point(mapping["origin"], "origin") if "origin" in mapping else np.zeros(2)
    path = Path(name)
    if not path.is_absolute() and base_dir is not None:
        path = Path(os.fspath(base_dir)) / path
    raw = _map_bytes(path)
    source = MapSource(os.path.abspath(path), map_digest(raw), cell,
                       (float(origin[0]), float(origin[1])), len(listed))
    return GridMap(_grid_of(path, raw), cell, np.asarray(origin, float)), source


def map_obstacles(grid: GridMap, source: MapSource, obstacles, budget: Budget | None = None):
    """The scenario's ``obstacles`` with the map's polygons appended, the map
    border as the workspace, and ``source`` (:func:`map_keys` gives both).

    Under ``budget`` (charged and checked as :func:`grid_polygons` says),
    reading that reaches the limit returns the listed obstacles alone and a
    source whose ``complete`` is False. The fourth value is the map
    polygons' stacked vertices and vertex counts (None then)."""
    try:
        verts, sizes = _grid_stack(grid.blocked, grid.cell, grid.origin, budget)
        polygons = _polygons_of(verts, sizes, budget)
        check_deadline(budget, Stage.MAP_READING, 0)  # no time left for the checks that follow
    except DeadlineExceeded:
        return tuple(obstacles), grid.workspace, replace(source, complete=False), None
    return tuple(obstacles) + polygons, grid.workspace, source, (verts, sizes)
