"""Optimal steps: the paper's OPTIMALCONTROL (its Fig. 2), read off a hull.

For displacements z_i = start_i - goal_i the minimum time is
perim(conv{+-z_i}) / 4. The symmetric hull has 2 eta vertices
zeta_1..zeta_eta, -zeta_1..-zeta_eta counter-clockwise; its edges with
direction in [0, pi) are the eta steps: heading U_j along the edge, duration
T_j = half its length. A hull robot at zeta_k moves with speed +1 on steps
j >= k and -1 before; every other robot is a combination of two adjacent hull
vertices (Lemma 5), which fixes its speeds.

Cost: one vectorized pass discards points inside a circle known to lie in
the hull, Qhull runs on the few survivors, and the decomposition of all n
robots is one ``searchsorted`` over the 2 eta vertex angles, so the whole
thing is O(n log n), O(n) in practice.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .._arrays import read_only as _ro, real_array
from .._repr import summary_repr
from .._checks import check_real
from ..errors import InputError

__all__ = ["StepPlan", "optimal_steps", "hull_perimeter_value"]

#: Points closer than this (relative to max |z|) to the line through their
#: hull neighbours are treated as lying on the edge, not as vertices.
EDGE_TOL = 1e-12

#: Entries of a control table written per block of robots (a block stays in cache).
_TABLE_BLOCK = 1 << 17






@dataclass(frozen=True, eq=False)
class StepPlan:
    """An eta-step optimal control (T, U, V) and the hull it came from.

    Attributes
    ----------
    displacements : (n, 2) array
        z_i = start_i - goal_i.
    durations : (eta,) array
        T_j > 0; their sum is the minimum time.
    headings : (eta,) array
        U_j, strictly increasing in [0, pi).
    zeta : (eta, 2) array
        The hull half zeta_1..zeta_eta, counter-clockwise; -zeta_1 follows.
    costate : (eta, 2) array
        The costate p_k of Lemma 6 for the robot at hull vertex zeta_k.
    hull_robots : (eta,) int array
        For each zeta_k, one robot i with z_i = hull_signs[k] * zeta_k.
    hull_signs : (eta,) array of +-1.
    speed_level, speed_kink, speed_bump : (n,) arrays
        Compact form of the speeds; see :attr:`speeds`.
    max_speeds : (n,) array or None
        Per-robot speed bounds b_i (None: all 1). With bounds, the hull,
        durations, headings and costates are those of the scaled problem
        conv{+-z_i / b_i}, and the speeds are scaled back by b_i.
    speeds : (n, eta) array (derived)
        V_ij in [-b_i, b_i]: robot i moves with velocity V_ij (cos U_j, sin U_j)
        during step j.
    """

    displacements: np.ndarray
    durations: np.ndarray
    headings: np.ndarray
    zeta: np.ndarray
    costate: np.ndarray
    hull_robots: np.ndarray
    hull_signs: np.ndarray
    speed_level: np.ndarray
    speed_kink: np.ndarray
    speed_bump: np.ndarray
    max_speeds: np.ndarray | None = None

    __repr__ = summary_repr("n_robots", "eta", "cost", "headings", "durations")

    @cached_property
    def speeds(self) -> np.ndarray:
        """V (n, eta), built once from the compact speed profile.

        Every row is a step function of j with one bump (Lemma 5 on a wedge of
        two adjacent hull vertices): V_ij = level_i * (+1 if j > k_i else -1)
        + bump_i * [j == k_i]. Materializing it costs O(n eta) memory, so it is
        made only when asked for.
        """
        return _ro(self.speeds_for(np.arange(self.n_robots)))

    def speeds_for(self, robots) -> np.ndarray:
        """Rows of V for the given robot indices, shape (len(robots), eta)."""
        return self.step_speeds(np.arange(self.eta), robots).T

    def step_speeds(self, steps, robots=None) -> np.ndarray:
        """Columns of V as rows: V[robots, j] for each j in ``steps``, shape
        (len(steps), len(robots)) (all robots by default), built straight from
        the compact profile (a control table's rows, without materializing V).

        Examples
        --------
        >>> import numpy as np
        >>> p = optimal_steps(np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.2]]))
        >>> bool(np.array_equal(p.step_speeds([1, 0]), p.speeds[:, [1, 0]].T))
        True
        """
        j = np.asarray(steps, dtype=int).reshape(-1)
        robots = slice(None) if robots is None else np.asarray(robots, dtype=int).reshape(-1)
        k, level, bump = self.speed_kink[robots], self.speed_level[robots], self.speed_bump[robots]
        row_of = np.full(max(self.eta, 1), -1)
        row_of[j] = np.arange(len(j))  # a step asked twice gets its bump in its last row
        bump_row = np.where(k >= 0, row_of[np.maximum(k, 0)], -1)  # -1: no bump in the rows asked
        out = np.empty((len(j), len(k)))
        # Robots in blocks, so that a block of the table stays in cache while
        # its levels are written and its bumps added (n may be 1e6: the bumps'
        # scattered writes into a whole table would each miss the cache).
        width = max(1, _TABLE_BLOCK // max(len(j), 1))
        for lo in range(0, len(k), width):
            block, rows = out[:, lo:lo + width], bump_row[lo:lo + width]
            _signed_levels(block, j, k[lo:lo + width], level[lo:lo + width])
            hit = np.flatnonzero(rows >= 0)
            block[rows[hit], hit] += bump[lo:lo + width][hit]
        if len(np.unique(j)) < len(j):  # repeated steps: copy the finished rows
            out = out[row_of[j]]
        return out

    @property
    def n_robots(self) -> int:
        return len(self.displacements)

    @property
    def eta(self) -> int:
        """Number of steps (half the number of hull vertices)."""
        return len(self.durations)

    @property
    def cost(self) -> float:
        """Minimum time: sum of the durations = perim(conv{+-z_i}) / 4."""
        return float(np.sum(self.durations))

    @property
    def lower_bound(self) -> float:
        """max |z_i| / b_i: the minimum time if robots could move in any direction."""
        if self.n_robots == 0:
            return 0.0
        reach = np.hypot(*self.displacements.T)
        if self.max_speeds is not None:
            reach = reach / self.max_speeds
        return float(np.max(reach))

    @property
    def worst_case_bound(self) -> float:
        """(pi/2) max |z_i| / b_i: the cost never exceeds it (Sec. IV-B)."""
        return float(np.pi / 2 * self.lower_bound)

    @property
    def directions(self) -> np.ndarray:
        """Unit heading vectors u_hat(U_j), shape (eta, 2)."""
        return _ro(np.stack([np.cos(self.headings), np.sin(self.headings)], axis=1).reshape(-1, 2))

    @property
    def costates(self) -> np.ndarray:
        """Costate of every robot, shape (n, 2): zero except at hull robots."""
        p = np.zeros((self.n_robots, 2))
        p[self.hull_robots] = self.hull_signs[:, None] * self.costate
        return _ro(p)

    def hamiltonian(self, u) -> np.ndarray:
        """H(u) = 1 - sum_i |p_i . u_hat(u)|; minimum 0 at every U_j (Lemma 6)."""
        u = np.asarray(u, dtype=float)
        uhat = np.stack([np.cos(u), np.sin(u)], axis=-1)
        return 1.0 - np.abs(uhat @ self.costate.T).sum(axis=-1)

    def final_offsets(self) -> np.ndarray:
        """x_i(t_f) = z_i + sum_j T_j V_ij u_hat_j; zero up to rounding.

        O(n) from the compact speed profile, without building V.
        """
        n = self.n_robots
        if self.eta == 0:
            return _ro(self.displacements)
        step = self.durations[:, None] * self.directions  # (eta, 2)
        before = np.concatenate([np.zeros((1, 2)), np.cumsum(step, axis=0)])  # sum over j <= k
        k = self.speed_kink
        moved = (self.speed_level[:, None] * (before[-1] - 2.0 * before[k + 1])
                 + self.speed_bump[:, None] * np.where((k >= 0)[:, None], step[np.maximum(k, 0)], 0.0))
        return _ro(self.displacements + moved.reshape(n, 2))


def _signed_levels(out: np.ndarray, j: np.ndarray, k: np.ndarray, level: np.ndarray) -> None:
    """out[r, i] = level_i for steps j_r after robot i's kink k_i, -level_i up to it.

    Written as 2 level [j > k] - level: exact, and plain arithmetic (np.where
    is twice, a masked np.negative four times as slow); signed zeros and
    levels whose double overflows as np.where gives them.
    """
    after = j[:, None] > k[None, :]
    if np.abs(level).max(initial=0.0) < 2.0**1023:  # 2 level does not overflow
        np.multiply(after, 2.0 * level, out=out)
        out -= level
        flat = np.flatnonzero(level == 0.0)  # -0.0 up to the kink
        if len(flat):
            out[:, flat] = np.where(after[:, flat], level[flat], -level[flat])
    else:
        np.copyto(out, np.where(after, level, -level))


def hull_perimeter_value(x, max_speeds=None) -> float:
    """Q(x) = perim(conv{+-x_i / b_i}) / 4, the value function (cost-to-go)."""
    return optimal_steps(x, max_speeds).cost


def _validate(displacements) -> np.ndarray:
    z = real_array(displacements, "displacements")
    if z.ndim == 1 and z.size == 0:
        z = z.reshape(0, 2)
    if z.ndim != 2 or z.shape[1] != 2:
        raise InputError(f"displacements: expected shape (n, 2), got {z.shape}")
    if not np.isfinite(z).all():
        i = int(np.flatnonzero(~np.isfinite(z).all(axis=1))[0])
        raise InputError(f"displacements[{i}]: not finite ({float(z[i, 0])!r}, {float(z[i, 1])!r})")
    z.setflags(write=False)
    return z


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _right_chain_monotone(points: np.ndarray) -> np.ndarray:
    """Indices of the hull chain from the lowest-left point to the highest-right
    one, counter-clockwise (Andrew's monotone chain, in y). Fallback for
    inputs Qhull rejects; handles collinear and duplicate points."""
    order = np.lexsort((points[:, 0], points[:, 1]))
    chain: list[int] = []
    for k in order:
        p = points[k]
        while len(chain) >= 2:
            a, b = points[chain[-2]], points[chain[-1]]
            if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) <= 0:
                chain.pop()
            else:
                break
        chain.append(int(k))
    return np.array(chain[:-1], dtype=int)  # drop the top end, it is -start


def _right_chain(points: np.ndarray) -> np.ndarray:
    """The same chain, via Qhull when it accepts the input."""
    if len(points) > 64:
        from scipy.spatial import ConvexHull, QhullError  # 0.2 s to import: only for big inputs

        try:
            ccw = ConvexHull(points).vertices  # counter-clockwise in 2-D
        except QhullError:
            return _right_chain_monotone(points)
        p = points[ccw]
        lo = np.lexsort((p[:, 0], p[:, 1]))[0]
        hi = np.lexsort((-p[:, 0], -p[:, 1]))[0]
        ccw = np.roll(ccw, -lo)
        return ccw[: (hi - lo) % len(ccw)]
    return _right_chain_monotone(points)


def _drop_edge_points(zeta: np.ndarray, keep_idx: np.ndarray, tol: float) -> np.ndarray:
    """Remove chain vertices lying (within EDGE_TOL) on the line through their
    neighbours on the symmetric polygon, so points on an edge make no step."""
    while len(keep_idx) >= 2:
        z = zeta[keep_idx]
        w = np.concatenate([z, -z])
        prev, nxt = np.roll(w, 1, axis=0)[: len(z)], np.roll(w, -1, axis=0)[: len(z)]
        chord = nxt - prev
        dist = np.abs(_cross(chord, z - prev)) / np.maximum(np.hypot(*chord.T), 1e-300)
        flat = dist <= tol
        if not flat.any():
            break
        drop = flat & ~np.roll(flat, 1)  # never drop two neighbours in one pass
        if not drop.any():  # every vertex flat (near-duplicates): drop one per pass
            drop[int(np.argmax(flat))] = True
        keep_idx = keep_idx[~drop]
    return keep_idx


def _inscribed_filter(z: np.ndarray, r2: np.ndarray, idx, ext: np.ndarray) -> np.ndarray:
    """Keep the points of ``idx`` (None: all) on or outside the inscribed
    circle of conv{+-z[ext]}, a polygon inside the hull: points strictly
    inside it are interior to the hull and can be no vertex."""
    e = np.concatenate([z[ext], -z[ext]])
    chain = _right_chain_monotone(e)
    if len(chain) < 2:
        return np.arange(len(z)) if idx is None else idx
    poly = np.concatenate([e[chain], -e[chain]])
    edge = np.roll(poly, -1, axis=0) - poly
    inr = np.min(np.abs(_cross(edge, poly)) / np.hypot(edge[:, 0], edge[:, 1]))
    limit = (inr * (1 - 1e-9)) ** 2
    if idx is None:
        return np.flatnonzero(r2 >= limit)
    return idx[r2[idx] >= limit]


def _candidates(z: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Indices of the points that can be hull vertices of conv{+-z}.

    The Akl-Toussaint heuristic adapted to the symmetric hull, in passes of
    4, 16 and 64 directions, each on the survivors of the last.
    """
    x, y = z[:, 0], z[:, 1]
    s, d = x + y, x - y
    # extremes of +-z in 4 directions: argmax and argmin, no abs() temporaries
    ext = np.unique([f(v) for v in (x, y, s, d) for f in (np.argmax, np.argmin)])
    idx = _inscribed_filter(z, r2, None, ext)
    for k in (16, 64):
        if len(idx) <= 4 * k:
            break
        ang = np.pi * np.arange(k) / k
        proj = np.abs(z[idx] @ np.stack([np.cos(ang), np.sin(ang)]))
        idx = _inscribed_filter(z, r2, idx, idx[np.argmax(proj, axis=0)])
    return idx


def optimal_steps(displacements, max_speeds=None) -> StepPlan:
    """The minimum-time step plan for displacements z (start minus goal).

    Parameters
    ----------
    displacements : array_like, shape (n, 2)
        z_i = start_i - goal_i for each robot.
    max_speeds : array_like, shape (n,), optional
        Per-robot speed bounds b_i > 0 (default: all 1). Robot i with
        |v_i| <= b_i and displacement z_i moves like a unit-speed robot with
        displacement z_i / b_i, so the plan is the unit plan of the scaled
        displacements with speeds multiplied by b_i. This is the one place
        where per-robot bounds enter: every caller with a scenario passes
        ``scenario.max_speeds``.

    Returns
    -------
    StepPlan
        Frozen; ``cost`` = perim(conv{+-z_i / b_i}) / 4.

    Raises
    ------
    InputError
        If the input is not (n, 2) or a row is not finite (names the row),
        a bound is not finite and > 0, or a scaled displacement overflows.

    Examples
    --------
    >>> plan = optimal_steps([[1.0, 0.0], [0.0, 1.0]])
    >>> plan.eta, round(plan.cost, 6)
    (2, 1.414214)
    >>> bool(abs(plan.final_offsets()).max() < 1e-12)
    True
    >>> slow = optimal_steps([[1.0, 0.0], [0.0, 1.0]], max_speeds=[1.0, 0.5])
    >>> round(slow.cost, 6), float(abs(slow.speeds[1]).max())
    (2.236068, 0.5)
    """
    if max_speeds is not None:
        return _speed_limited(_validate(displacements), max_speeds)
    z = _validate(displacements)
    n = len(z)
    big = max(float(z.max()), -float(z.min())) if n else 0.0
    if big and not 2.0**-480 < big < 2.0**480:
        return _rescaled(z, big)  # squares would under- or overflow
    r2 = np.einsum("ij,ij->i", z, z)
    scale = float(np.sqrt(r2.max())) if n else 0.0
    if scale == 0.0:
        e2 = np.zeros((0, 2))
        zeros = _ro(np.zeros(n))
        return StepPlan(z, _ro([]), _ro([]), _ro(e2), _ro(e2), _ro([], dtype=int), _ro([]),
                        zeros, _ro(np.full(n, -1), dtype=int), zeros)
    tol = EDGE_TOL * scale
    far = int(np.argmax(r2))
    # The survivors of the filter are collinear exactly when all points are
    # (a flat set leaves the filter nothing to discard), so test only them.
    cand = _candidates(z, r2)
    if np.max(np.abs(_cross(z[far], z[cand]))) <= tol * scale:
        return _collinear_plan(z, far)
    pts = np.concatenate([z[cand], -z[cand]])
    chain = _drop_edge_points(pts, _right_chain(pts), tol)
    robots = cand[chain % len(cand)]
    signs = np.where(chain < len(cand), 1.0, -1.0)
    zeta = pts[chain]

    headings, durations = _steps_of_chain(zeta)
    level, kink, bump = _decompose(z, r2, zeta, robots, signs)

    costate = _lemma6_costate(headings)
    for big_array in (level, kink, bump):  # fresh arrays of n: freeze them, no copy
        big_array.setflags(write=False)
    return StepPlan(z, _ro(durations), _ro(headings), _ro(zeta), _ro(costate),
                    _ro(robots, dtype=int), _ro(signs), level, kink, bump)



def _steps_of_chain(zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(headings, durations) of the steps along the hull chain ``zeta``:
    step j moves along the edge zeta_j -> zeta_{j+1} (the last to -zeta_0)."""
    edges = np.concatenate([zeta[1:], -zeta[:1]]) - zeta
    # In exact arithmetic every edge points into [0, pi); keep rounding there:
    # a horizontal edge whose y rounds below zero gives -tiny (really 0) or
    # -pi + tiny (really just below pi). + 0.0: a heading is never -0.0.
    headings = np.arctan2(edges[:, 1], edges[:, 0])
    headings = np.where(headings < -0.5 * np.pi, np.pi, np.maximum(headings, 0.0))
    headings = np.minimum(headings, np.nextafter(np.pi, 0.0)) + 0.0
    durations = 0.5 * np.hypot(edges[:, 0], edges[:, 1])
    return headings, durations


def _decompose(z, r2, zeta, robots, signs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(level, kink, bump) of every robot: z_i on the wedge (0, W_a, W_b) of
    the 2 eta-gon, as a step function of the steps with one bump; the hull
    robots ``robots`` (signs ``signs``) exactly on their vertices."""
    eta = len(zeta)
    # Decompose every robot on the wedge (0, W_a, W_b) of the 2 eta-gon.
    poly = np.concatenate([zeta, -zeta])
    phi = np.arctan2(poly[:, 1], poly[:, 0])
    phi = np.mod(phi - phi[0], 2 * np.pi)
    phi[0] = 0.0
    theta = np.mod(np.arctan2(z[:, 1], z[:, 0]) - np.arctan2(poly[0, 1], poly[0, 0]), 2 * np.pi)
    a = np.clip(np.searchsorted(phi, theta, side="right") - 1, 0, 2 * eta - 1)
    # z = alpha W_a + beta W_b by Cramer's rule; the cross products keep it
    # exact for a copy of a hull vertex (alpha = 1, beta = 0 to the bit)
    det = _cross(poly, np.roll(poly, -1, axis=0))[a]
    wa, wb = poly[a], poly[(a + 1) % (2 * eta)]
    alpha = np.clip(_cross(z, wb) / det, 0.0, None)
    beta = np.clip(_cross(wa, z) / det, 0.0, None)
    # A point beyond the hull edge W_a W_b (rounding; or a dropped edge
    # point) goes to its nearest point on that edge. Scaling it back towards
    # the origin instead misses by its overshoot times |z| / dist(0, edge),
    # unbounded when the hull is a sliver whose edge passes near the origin.
    over = alpha + beta > 1.0
    edge = wb[over] - wa[over]
    along, length2 = np.einsum("ij,ij->i", z[over] - wa[over], edge), np.einsum("ij,ij->i", edge, edge)
    t = np.clip(np.divide(along, length2, out=np.zeros_like(along), where=length2 > 0), 0.0, 1.0)
    alpha[over], beta[over] = 1.0 - t, t
    # alpha Upsilon_a + beta Upsilon_b as a step function with one bump.
    sigma = np.where(a < eta, 1.0, -1.0)
    level = sigma * (alpha + beta)
    kink = a % eta
    bump = 2.0 * sigma * alpha
    level[r2 == 0.0] = 0.0
    bump[r2 == 0.0] = 0.0
    level[robots], kink[robots], bump[robots] = signs, np.arange(eta), 2.0 * signs
    return level, kink, bump


def _speed_limited(z: np.ndarray, max_speeds) -> StepPlan:
    """The unit plan of z_i / b_i with speeds scaled back by b_i."""
    try:
        b = np.array(max_speeds, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"max_speeds: not an array of numbers ({exc})") from None
    if len(b) != len(z):
        raise InputError(f"max_speeds: expected {len(z)} bounds, got {len(b)}")
    bad = np.flatnonzero(~(np.isfinite(b) & (b > 0)))
    if len(bad):
        check_real(b[bad[0]], f"max_speeds[{int(bad[0])}]", minimum=0, strict=True)
    if np.all(b == 1.0):
        return optimal_steps(z)
    with np.errstate(over="ignore"):
        scaled = z / b[:, None]
    big = np.flatnonzero(~np.isfinite(scaled).all(axis=1))
    if len(big):
        raise InputError(f"max_speeds[{int(big[0])}]: displacement / max_speed overflows")
    plan = optimal_steps(scaled)
    b.setflags(write=False)
    return replace(plan, displacements=z, speed_level=_ro(plan.speed_level * b),
                   speed_bump=_ro(plan.speed_bump * b), max_speeds=b)


def _rescaled(z: np.ndarray, big: float) -> StepPlan:
    """The plan of z computed at a power-of-two scale (exact), scaled back."""
    k = -int(np.frexp(big)[1])  # ldexp, not 2.0**k: that overflows for subnormal inputs
    plan = optimal_steps(np.ldexp(z, k))
    return replace(plan, displacements=z, durations=_ro(np.ldexp(plan.durations, -k)),
                   zeta=_ro(np.ldexp(plan.zeta, -k)))


def _lemma6_costate(headings: np.ndarray) -> np.ndarray:
    """p_1 = -(u_eta + u_1)/2, p_k = (u_{k-1} - u_k)/2 (Lemma 6)."""
    u = np.stack([np.cos(headings), np.sin(headings)], axis=1)
    p = 0.5 * (np.roll(u, 1, axis=0) - u)
    p[0] = -0.5 * (u[-1] + u[0])
    return p


def _collinear_plan(z: np.ndarray, far: int) -> StepPlan:
    """All z_i on one line through the origin: the hull is a segment, eta = 1."""
    zeta = z[far].copy()
    sign = 1.0
    up = -zeta
    if up[1] < 0 or (up[1] == 0 and up[0] < 0):
        zeta, sign = -zeta, -1.0
    heading = float(np.arctan2(-zeta[1], -zeta[0])) + 0.0  # never -0.0
    if heading >= np.pi:  # -zeta a hair below the negative x axis, rounded up
        zeta, sign, heading = -zeta, -sign, 0.0
    level = np.clip((z @ zeta) / (zeta @ zeta), -1.0, 1.0)
    level[far] = sign
    costate = _lemma6_costate(np.array([heading]))
    n = len(z)
    # eta = 1: V_i0 = level_i (kink -1 puts the single step after the kink).
    return StepPlan(z, _ro([np.hypot(*zeta)]), _ro([heading]), _ro(zeta[None]), _ro(costate),
                    _ro([far], dtype=int), _ro([sign]), _ro(level), _ro(np.full(n, -1), dtype=int),
                    _ro(np.zeros(n)))
