"""The lumen data model (a tree of tubular branches) and its vectorized geometry queries.

A lumen is the cavity of an airway or a vessel, in the WORLD frame [m]. Each `Branch` is a
piecewise-linear centreline with a radius at every point; a child starts at its parent's last point.
Every centreline segment (two consecutive points p0, p1 with radii r0, r1) spans a tapered tube:
for a point q, t = clamp((q - p0)·(p1 - p0) / |p1 - p0|², 0, 1) is the parameter of its foot
f = p0 + t (p1 - p0), d = |q - f| its distance and r = r0 + t (r1 - r0) the local radius, so the
segment's clearance for a body of radius b is r - d - b (the tube is a cylinder or frustum with
spherical ends of radius r0 and r1). The lumen is the union of the segments' tubes: a point belongs to
the segment, hence the branch, that gives it the largest clearance (where branches join, whichever
tube it is deepest in). Negative clearance means the body cuts into the wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from tentacle_sim.anatomy.wall import DEFAULT_DAMPRATIO, DEFAULT_FRICTION, default_timeconst
from tentacle_sim.errors import InputError

__all__ = ["Branch", "Lumen", "WallProperties", "Location", "check_tree", "MIN_SEGMENT_LENGTH", "MAX_LUMEN_NAME_LENGTH",
           "NAME_RULE", "valid_name"]

MAX_LUMEN_NAME_LENGTH = 100
"""Longest lumen, branch or route name [characters]."""

NAME_RULE = f"a printable name of 1 to {MAX_LUMEN_NAME_LENGTH} characters"


def valid_name(name) -> bool:
    """Whether `name` follows `NAME_RULE`."""
    return isinstance(name, str) and 1 <= len(name) <= MAX_LUMEN_NAME_LENGTH and name.isprintable()


MIN_SEGMENT_LENGTH = 1e-6
"""Shortest centreline segment [m]; shorter ones (repeated points) have no direction."""
_CHUNK = 1_000_000
"""Point-segment pairs evaluated at once (memory: about 100 bytes each)."""


def _fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    t = np.pi * (1 + 5 ** 0.5) * k
    return np.column_stack([np.sqrt(1 - z * z) * np.cos(t), np.sqrt(1 - z * z) * np.sin(t), z])


_BALL_DIRECTIONS = _fibonacci_sphere(400)
"""Unit directions sampling a ball's sphere in `Lumen.ball_clearance` (about 10 deg apart)."""
_BALL_TOLERANCE = 1e-4
"""Window half-width [rad] at which `Lumen.ball_clearance`'s zooming grids stop (0.1 um on a 1 mm ball)."""
_BALL_GRID = 11
"""Points a side of the grids with which `Lumen.ball_clearance` zooms in on a ball's deepest point."""


@dataclass(frozen=True)
class WallProperties:
    """Contact properties of the lumen wall (MuJoCo conventions).

    Attributes:
        friction: Sliding friction coefficient between the body and the wall [-] (wet mucosa or
            endothelium on a silicone or polymer catheter, about 0.05-0.2).
        timeconst: Contact stiffness as MuJoCo's solref time constant [s]: the wall pushes a
            penetration out over about this time. None (the default): twice the replay's time
            step, the stiffest every integrator honours (`anatomy.wall.default_timeconst`); a
            number should be at least twice the step.
        dampratio: Contact damping as MuJoCo's solref damping ratio [-] (1 = critical).
    """

    friction: float = DEFAULT_FRICTION
    timeconst: float | None = None
    dampratio: float = DEFAULT_DAMPRATIO

    def timeconst_at(self, timestep: float) -> float:
        """The time constant [s] a model stepping at `timestep` [s] uses."""
        return default_timeconst(timestep) if self.timeconst is None else self.timeconst


@dataclass(frozen=True, eq=False)
class Branch:
    """One branch of a lumen's centreline tree.

    Attributes:
        name: Unique name inside its lumen.
        parent: Name of the parent branch, or None for the root.
        points: (n, 3) centreline points, world frame [m], n >= 2, from the parent end outwards; a
            child's first point is its parent's last point.
        radii: (n,) lumen radius at each point [m].
    """

    name: str
    parent: str | None
    points: np.ndarray
    radii: np.ndarray

    def __post_init__(self):
        points = np.array(self.points, dtype=float).reshape(-1, 3)
        radii = np.array(self.radii, dtype=float).reshape(-1)
        points.flags.writeable = radii.flags.writeable = False
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "radii", radii)

    @cached_property
    def arc(self) -> np.ndarray:
        """(n,) arc length of each point from the branch's first point [m]."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.points, axis=0), axis=1))])

    @property
    def length(self) -> float:
        """Centreline length [m]."""
        return float(self.arc[-1])


@dataclass(frozen=True, eq=False)
class Location:
    """Where query points lie relative to the centreline: one segment per point.

    Attributes:
        segment: (k,) index of the segment into `Lumen.segments`.
        branch: (k,) index of the segment's branch into `Lumen.branches`.
        t: (k,) foot parameter on the segment, in [0, 1] [-].
        foot: (k, 3) foot point on the centreline [m].
        distance: (k,) distance from the point to the foot [m].
        radius: (k,) interpolated lumen radius at the foot [m].
    """

    segment: np.ndarray
    branch: np.ndarray
    t: np.ndarray
    foot: np.ndarray
    distance: np.ndarray
    radius: np.ndarray

    @property
    def clearance(self) -> np.ndarray:
        """(k,) radius - distance [m] (for a body of zero radius)."""
        return self.radius - self.distance


@dataclass(frozen=True, eq=False)
class _Segments:
    p0: np.ndarray      # (m, 3) [m]
    d: np.ndarray       # (m, 3) p1 - p0 [m]
    inv_len2: np.ndarray  # (m,) 1 / |d|^2 [1/m^2]
    r0: np.ndarray      # (m,) [m]
    dr: np.ndarray      # (m,) r1 - r0 [m]
    branch: np.ndarray  # (m,) branch index
    p0d: np.ndarray     # (m,) p0 . d [m^2]
    p02: np.ndarray     # (m,) |p0|^2 [m^2]
    len2: np.ndarray    # (m,) |d|^2 [m^2]


def check_tree(names: list[str], parents: list[str | None], source: str, keys: list[str]) -> list[int]:
    """Check a tree's structure; returns its branch indices ordered parents first (stable).

    Args:
        names: Branch names.
        parents: Each branch's parent name, None for the root.
        source: Origin for messages (a file name).
        keys: Each branch's key for messages (``"lumen.branch[3]"``).

    Raises:
        InputError: Duplicate names, an unknown parent, not exactly one root, or a cycle.
    """
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in index:
            raise InputError(source, f"{keys[i]}.name", f"a name not used by another branch "
                             f"({keys[index[name]]} has it)", name)
        index[name] = i
    roots = [i for i, p in enumerate(parents) if p is None]
    for i, parent in enumerate(parents):
        if parent is not None and parent not in index:
            raise InputError(source, f"{keys[i]}.parent", "the name of another branch", parent)
        if parent == names[i]:
            raise InputError(source, f"{keys[i]}.parent", "another branch's name (not its own)", parent)
    if not roots:
        raise InputError(source, f"{keys[0]}.parent" if keys else "branch", "exactly one root branch "
                         "(without parent); every branch has one, so the parents form a cycle", "<no root>")
    if len(roots) > 1:
        raise InputError(source, f"{keys[roots[1]]}.parent", f"a parent (only one root; {keys[roots[0]]} "
                         "has no parent either)", "<missing key>")
    children: dict[int, list[int]] = {i: [] for i in range(len(names))}
    for i, parent in enumerate(parents):
        if parent is not None:
            children[index[parent]].append(i)
    order, frontier = [], [roots[0]]
    while frontier:  # breadth first, file order among siblings
        order.extend(frontier)
        frontier = [c for i in frontier for c in children[i]]
    if len(order) < len(names):
        stray = min(set(range(len(names))) - set(order))
        raise InputError(source, f"{keys[stray]}.parent", "a parent chain that reaches the root "
                         "(no cycles)", parents[stray])
    return order


@dataclass(frozen=True, eq=False)
class Lumen:
    """A tree of tubular branches, world frame, with its wall properties.

    Attributes:
        name: Name of the lumen.
        branches: The branches, parents before children; exactly one root.
        source: Where it was read from (for messages).
        wall: Contact properties of the wall.
        mesh_file: Closed surface mesh of the cavity, or None (then the tubes are the surface).
        mesh_scale: Factor from the mesh file's units to metres [m per file unit].
        description: Free text.
    """

    name: str
    branches: tuple[Branch, ...]
    source: str = "<lumen>"
    wall: WallProperties = field(default_factory=WallProperties)
    mesh_file: Path | None = None
    mesh_scale: float = 1.0
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "branches", tuple(self.branches))
        keys = [f"branches[{i}]" for i in range(len(self.branches))]
        if not self.branches:
            raise InputError(self.source, "branches", "at least one branch", "<none>")
        check_tree([b.name for b in self.branches], [b.parent for b in self.branches], self.source, keys)
        for i, b in enumerate(self.branches):
            if b.parent is not None and self._index[b.parent] > i:
                raise InputError(self.source, f"{keys[i]}.parent", "a branch listed before it", b.parent)
        for i, b in enumerate(self.branches):
            if len(b.points) < 2 or b.radii.shape != (len(b.points),):
                raise InputError(self.source, keys[i], "at least two points and one radius per point",
                                 f"<{len(b.points)} points, {b.radii.size} radii>")
            if not (np.all(np.isfinite(b.points)) and np.all(b.radii > 0) and np.all(np.isfinite(b.radii))):
                raise InputError(self.source, keys[i], "finite points and positive finite radii", "<other>")
            if np.any(np.linalg.norm(np.diff(b.points, axis=0), axis=1) < MIN_SEGMENT_LENGTH):
                raise InputError(self.source, keys[i], f"points at least {MIN_SEGMENT_LENGTH:g} m apart",
                                 "<repeated points>")
            if b.parent is not None and not np.array_equal(b.points[0], self.branch(b.parent).points[-1]):
                raise InputError(self.source, f"{keys[i]}.points[0]", f"the last point of its parent "
                                 f"{b.parent!r}", b.points[0].tolist())

    # ---- tree ------------------------------------------------------------------------------------

    @cached_property
    def _index(self) -> dict[str, int]:
        return {b.name: i for i, b in enumerate(self.branches)}

    @property
    def root(self) -> Branch:
        """The branch without parent."""
        return self.branches[0]

    def branch(self, name: str) -> Branch:
        """The branch called `name`; KeyError if there is none."""
        return self.branches[self._index[name]]

    def children(self, name: str) -> tuple[Branch, ...]:
        """The branches whose parent is `name`, in order."""
        self.branch(name)
        return tuple(b for b in self.branches if b.parent == name)

    def path_to(self, name: str) -> tuple[str, ...]:
        """Branch names from the root to `name`, both included."""
        out = [self.branch(name).name]
        while self.branch(out[-1]).parent is not None:
            out.append(self.branch(out[-1]).parent)
        return tuple(reversed(out))

    @property
    def joints(self) -> np.ndarray:
        """(j, 3) start points of the non-root branches (where branches join) [m]."""
        return np.array([b.points[0] for b in self.branches[1:]]).reshape(-1, 3)

    # ---- geometry --------------------------------------------------------------------------------

    @cached_property
    def segments(self) -> _Segments:
        """All centreline segments, branch by branch."""
        p0 = np.concatenate([b.points[:-1] for b in self.branches])
        d = np.concatenate([np.diff(b.points, axis=0) for b in self.branches])
        r0 = np.concatenate([b.radii[:-1] for b in self.branches])
        dr = np.concatenate([np.diff(b.radii) for b in self.branches])
        branch = np.concatenate([np.full(len(b.points) - 1, i) for i, b in enumerate(self.branches)])
        len2 = np.einsum("ij,ij->i", d, d)
        return _Segments(p0, d, 1.0 / len2, r0, dr, branch, np.einsum("ij,ij->i", p0, d),
                         np.einsum("ij,ij->i", p0, p0), len2)

    def _locate(self, points, deepest: bool) -> tuple[Location, tuple]:
        q = np.asarray(points, dtype=float)
        shape = q.shape[:-1]
        q = q.reshape(-1, 3)
        s = self.segments
        best = np.empty(len(q), dtype=int)
        step = max(1, _CHUNK // len(s.p0))
        # |q - p0 - t d|^2 = |q - p0|^2 - 2 t (q - p0).d + t^2 |d|^2 from matrix products (no (k, m, 3)
        # temporaries: 3-4x faster); it only picks the segment, whose values are recomputed below
        for a in range(0, len(q), step):
            qa = q[a:a + step]
            wd = qa @ s.d.T - s.p0d
            t = np.minimum(np.maximum(wd * s.inv_len2, 0.0), 1.0)
            w2 = np.einsum("ki,ki->k", qa, qa)[:, None] - 2.0 * (qa @ s.p0.T) + s.p02
            dist = np.sqrt(np.maximum(w2 - t * (2.0 * wd - t * s.len2), 0.0))
            score = (s.r0 + t * s.dr - dist) if deepest else -dist
            best[a:a + step] = np.argmax(score, axis=1)
        t = np.clip(np.einsum("ki,ki->k", q - s.p0[best], s.d[best]) * s.inv_len2[best], 0.0, 1.0)
        foot = s.p0[best] + t[:, None] * s.d[best]
        dist = np.linalg.norm(q - foot, axis=1)
        loc = Location(best, s.branch[best], t, foot, dist, s.r0[best] + t * s.dr[best])
        return loc, (q, shape)

    def locate(self, points) -> Location:
        """The segment each point (k, 3) [m] is deepest in (largest clearance): the union of tubes."""
        return self._locate(points, True)[0]

    def nearest(self, points) -> Location:
        """The nearest centreline segment of each point (k, 3) [m] (smallest distance)."""
        return self._locate(points, False)[0]

    def distance(self, points) -> np.ndarray:
        """Distance from each point (..., 3) to the centreline (any branch) [m], shape (...)."""
        loc, (_, shape) = self._locate(points, False)
        return loc.distance.reshape(shape)

    def local_radius(self, points) -> np.ndarray:
        """Lumen radius interpolated at each point's nearest centreline foot [m], shape (...)."""
        loc, (_, shape) = self._locate(points, False)
        return loc.radius.reshape(shape)

    def clearance(self, points, body_radius: float = 0.0) -> np.ndarray:
        """Largest (local radius - distance - body_radius) over the segments [m], shape (...).

        Args:
            points: (..., 3) centre points of the body's cross-sections, world frame [m].
            body_radius: Radius of the body [m].
        """
        loc, (_, shape) = self._locate(points, True)
        return (loc.clearance - body_radius).reshape(shape)

    def ball_clearance(self, centres, radii, *, smallest: bool = False):
        """Smallest clearance over each ball (a body's cross-section swept round its centre) [m], (k,).

        `clearance(c) - r` is a lower bound: exact inside one tube, but in front of a ridge where
        tubes meet (a carina) it is too small by up to r (1 - sin beta), beta the ridge's half-angle
        (0.43 r at 35 deg: a 1 mm body merely touching a carina reads -0.43 mm). This is the min over
        the ball of the union's clearance (outside the lumen, minus the distance to it: where < 0,
        exactly how far the ball's deepest point lies beyond the wall). Where the ball's farthest
        point from its centre's own segment lies in no other tube deeper, that point is the
        minimum (exact for an untapered segment); elsewhere the ball is searched
        (`_BALL_DIRECTIONS` directions on its surface and on the sphere of half its radius, then
        grids of directions round the best one, on its sphere, each 1.67 times finer, down to
        `_BALL_TOLERANCE` rad), which can only return a value at or above the true minimum and at
        or above the lower bound (measured: within 2.4 um of a dense search at the bronchial
        tree's carinas, tests/test_lumen_ball_clearance.py). About 10 ms for a few balls near a
        ridge.

        Args:
            centres: (k, 3) ball centres, world frame [m].
            radii: (k,) or scalar ball radii [m].
            smallest: Return only the least value, a float (`least_ball_clearance`).

        Returns:
            (k,) clearances [m], or their least with `smallest`.
        """
        c = np.asarray(centres, dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radii, dtype=float), (len(c),)).copy()
        loc = self.locate(c)
        lower = loc.clearance - r
        away = c - loc.foot
        norm = np.linalg.norm(away, axis=1)
        fallback = np.cross(self.segments.d[loc.segment], [[1.0, 0.0, 0.0]])  # on the centreline: any normal
        away = np.where(norm[:, None] > 0, away, fallback)
        away /= np.maximum(np.linalg.norm(away, axis=1), 1e-300)[:, None]
        far = c + r[:, None] * away
        out = np.maximum(lower, self.clearance(far))
        search = np.flatnonzero(out > lower + 1e-12)  # another tube is deeper there: near a ridge
        if smallest and len(search):  # only balls that could beat the least value known
            search = search[lower[search] < np.min(out)]
        if len(search):
            out[search] = self._search_balls(c[search], r[search], out[search])
        out = np.maximum(out, lower)
        return float(np.min(out)) if smallest else out

    def least_ball_clearance(self, centres, radii) -> float:
        """min of `ball_clearance` over the balls [m] (a body's clearance), searching only the balls
        whose lower bound could beat the least value known."""
        return self.ball_clearance(centres, radii, smallest=True)

    def _search_balls(self, c: np.ndarray, r: np.ndarray, best: np.ndarray) -> np.ndarray:
        """Min of the clearance over balls (c, r) by sampling, then grids that zoom in on the best
        direction (see `ball_clearance`); `best` a value already found in each ball."""
        k, n = len(c), len(_BALL_DIRECTIONS)
        clearance = self._local_clearance(c, r)
        shells = np.array([1.0, 0.5])
        pts = c[:, None, None] + (r[:, None, None] * shells[None, :, None])[..., None] * _BALL_DIRECTIONS[None, None]
        phi = clearance(pts.reshape(-1, 3)).reshape(k, len(shells) * n)
        pick = np.argmin(phi, axis=1)
        best = np.minimum(best, phi[np.arange(k), pick])
        u = _BALL_DIRECTIONS[pick % n].copy()
        rho = r * shells[pick // n]
        grid = np.linspace(-1.0, 1.0, _BALL_GRID)
        a, b = [g.ravel() for g in np.meshgrid(grid, grid)]
        half = np.full(k, 4.0 / n ** 0.5)  # the window's half-width [rad]: about twice the samples' spacing
        while half[0] > _BALL_TOLERANCE:  # the window shrinks to 2 grid spacings round the best point
            e1 = np.cross(u, np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
            e1 /= np.linalg.norm(e1, axis=1)[:, None]
            e2 = np.cross(u, e1)
            trials = u[:, None] + half[:, None, None] * (a[None, :, None] * e1[:, None] + b[None, :, None] * e2[:, None])
            trials /= np.linalg.norm(trials, axis=2)[..., None]
            values = clearance((c[:, None] + rho[:, None, None] * trials).reshape(-1, 3)).reshape(k, -1)
            j = np.argmin(values, axis=1)
            better = values[np.arange(k), j] < best
            u[better] = trials[better, j[better]]
            best[better] = values[better, j[better]]
            half *= 6.0 / (_BALL_GRID - 1)
        return best

    def _local_clearance(self, c: np.ndarray, r: np.ndarray):
        """`clearance` restricted to the segments that can be the deepest somewhere in the balls
        (c, r): segment i can only where phi_i(c) + (L_i + L) r >= max_j phi_j(c), L_i = 1 +
        |taper_i| its phi's Lipschitz constant and L the largest (the same values, at a fraction of
        the cost)."""
        s = self.segments
        t = np.clip(np.einsum("kmi,mi->km", c[:, None] - s.p0, s.d) * s.inv_len2, 0.0, 1.0)
        phi = s.r0 + t * s.dr - np.linalg.norm(c[:, None] - s.p0 - t[..., None] * s.d, axis=2)
        slope = 1.0 + np.abs(s.dr) * np.sqrt(s.inv_len2)
        keep = np.any(phi + (slope + slope.max()) * r[:, None] >= phi.max(axis=1)[:, None], axis=0)
        p0, d, r0, dr, inv = s.p0[keep], s.d[keep], s.r0[keep], s.dr[keep], s.inv_len2[keep]

        def clearance(q: np.ndarray) -> np.ndarray:
            tq = np.clip(np.einsum("kmi,mi->km", q[:, None] - p0, d) * inv, 0.0, 1.0)
            return np.max(r0 + tq * dr - np.linalg.norm(q[:, None] - p0 - tq[..., None] * d, axis=2), axis=1)

        return clearance

    def clearance_gradient(self, points, body_radius: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Clearance [m] (...) and its exact gradient d clearance / d point [-] (..., 3).

        On the deepest segment, with its foot parameter t strictly inside (0, 1), the gradient is
        (r1 - r0) (p1 - p0) / |p1 - p0|² - (q - f) / |q - f|; with t clamped to an end only the second
        term remains. It is undefined on the centreline itself (there the second term is taken as 0),
        where two segments tie, and where t reaches 0 or 1 on a tapered segment.
        """
        loc, (q, shape) = self._locate(points, True)
        s = self.segments
        diff = q - loc.foot
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = np.where(loc.distance[:, None] > 0, diff / loc.distance[:, None], 0.0)
        inside = (loc.t > 0.0) & (loc.t < 1.0)
        seg = loc.segment
        grad = np.where(inside[:, None], (s.dr[seg] * s.inv_len2[seg])[:, None] * s.d[seg], 0.0) - unit
        return (loc.clearance - body_radius).reshape(shape), grad.reshape(shape + (3,))

    def contains(self, points) -> np.ndarray | bool:
        """Whether each point (..., 3) [m] lies inside the lumen (clearance >= 0), shape (...)."""
        inside = self.clearance(points) >= 0.0
        return bool(inside) if inside.shape == () else inside
