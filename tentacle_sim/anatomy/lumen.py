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

from tentacle_sim.anatomy.wall import DEFAULT_DAMPRATIO, DEFAULT_FRICTION, DEFAULT_TIMECONST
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


@dataclass(frozen=True)
class WallProperties:
    """Contact properties of the lumen wall (MuJoCo conventions).

    Attributes:
        friction: Sliding friction coefficient between the body and the wall [-] (wet mucosa or
            endothelium on a silicone or polymer catheter, about 0.05-0.2).
        timeconst: Contact stiffness as MuJoCo's solref time constant [s]: the wall pushes a
            penetration out over about this time (`anatomy.wall.DEFAULT_TIMECONST`, 0.01 s: twice
            the 5 ms step, the stiffest every integrator honours; keep it at least twice the step).
        dampratio: Contact damping as MuJoCo's solref damping ratio [-] (1 = critical).
    """

    friction: float = DEFAULT_FRICTION
    timeconst: float = DEFAULT_TIMECONST
    dampratio: float = DEFAULT_DAMPRATIO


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
