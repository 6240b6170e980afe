"""Routes through a lumen: from the introducer exit along the centreline to a branch or a target.

A route starts exactly at the exit and leaves it along the exit direction: a straight lead-in of
half of `lead` = max(`LEAD_MIN`, `LEAD_PER_OFFSET` x the exit's distance from the centreline), then
a piece onto the centreline point `lead` downstream of the exit's foot, then the centreline (each
branch's polyline, joint to joint) to the end of the destination branch or to the centreline point
nearest the target. Every corner of that polyline is rounded by a circular fillet tangent to both
pieces: its tangent length is at most half of either piece and max(rho tan(theta/2),
`SMOOTH_TOLERANCE` / tan(theta/4)), where theta is the turning angle and rho the smaller lumen radius
of the two pieces. So a sharp joint gets a fillet of radius rho (the "fillet zone", reaching at most
rho tan(theta/2) from the joint, within one radius for theta <= 90 deg), while the gentle corners of a
sampled curve are rounded at most `SMOOTH_TOLERANCE` off the polyline. The route is G1 (lines and
arcs) and sampled every `spacing` or less; routes only go downstream (away from the root).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tentacle_sim.anatomy.lumen import NAME_RULE, Branch, Lumen, valid_name
from tentacle_sim.errors import InputError
from tentacle_sim.tomlio import check_number, dumps_toml

__all__ = ["Route", "route", "route_path_toml", "DEFAULT_SPACING", "LEAD_MIN", "LEAD_PER_OFFSET",
           "SMOOTH_TOLERANCE"]

DEFAULT_SPACING = 0.25e-3
"""Largest distance between consecutive route points [m]."""
LEAD_MIN = 1e-3
"""Shortest lead-in from the exit onto the centreline [m]."""
LEAD_PER_OFFSET = 4.0
"""Lead-in length per metre of the exit's distance from the centreline [-]."""
SMOOTH_TOLERANCE = 0.05e-3
"""Largest deviation [m] from the polyline of the rounding at a gentle corner."""
SHARP_DEG = 10.0
"""A corner sharper than this [deg] (a joint, usually) gets a fillet of radius rho."""
MAX_CORNER_DEVIATION = 0.05
"""Largest `route(corner_deviation=)` [m] (the lumen radius bounds it in practice)."""
CORNER_ROOM = 2.1
"""Centreline vertices within this many fillet tangent lengths rho tan(theta/2) of a sharp corner are
dropped (the fillet zone), so that the fillet has room on a finely sampled curve [-]."""
_MAX_ABS = 10.0  # [m] exit and target coordinates (bounds before arithmetic)


@dataclass(frozen=True, eq=False)
class Route:
    """A smooth route through a lumen, world frame.

    Attributes:
        points: (k, 3) route points [m], the first the exit, at most `spacing` apart.
        arc: (k,) arc length of each point from the exit along the smooth route [m].
        length: Length of the route [m].
        branches: Names of the branches it runs through, in order.
        min_radius: Smallest lumen radius at the route's points (of the tube each is deepest in) [m].
        max_curvature: Largest curvature of the route (its tightest fillet) [1/m].
        lumen: Name of the lumen.
    """

    points: np.ndarray
    arc: np.ndarray
    length: float
    branches: tuple[str, ...]
    min_radius: float
    max_curvature: float
    lumen: str = ""


def _vector(value, source: str, key: str, *, nonzero: bool = False) -> np.ndarray:
    kind = "3 finite numbers [x, y, z]" + (", not all zero" if nonzero else "") + f" (|x| <= {_MAX_ABS:g} m)"
    try:
        out = np.array(value, dtype=float).reshape(3)
    except (TypeError, ValueError, OverflowError):
        raise InputError(source, key, kind, value) from None
    if not np.all(np.abs(out) <= _MAX_ABS) or (nonzero and not np.any(out)):
        raise InputError(source, key, kind, out.tolist())
    return out


def _branch_foot(branch: Branch, point: np.ndarray) -> tuple[float, float]:
    """(clearance [m], arc position [m]) of `point` on `branch`'s deepest segment."""
    p0, d = branch.points[:-1], np.diff(branch.points, axis=0)
    t = np.clip(np.einsum("ij,ij->i", point - p0, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    dist = np.linalg.norm(point - p0 - t[:, None] * d, axis=1)
    clearance = branch.radii[:-1] + t * np.diff(branch.radii) - dist
    j = int(np.argmax(clearance))
    return float(clearance[j]), float(branch.arc[j] + t[j] * (branch.arc[j + 1] - branch.arc[j]))


def _at(branch: Branch, s: float) -> np.ndarray:
    """The centreline point of `branch` at arc position `s` [m]."""
    j = int(np.clip(np.searchsorted(branch.arc, s, side="right") - 1, 0, len(branch.arc) - 2))
    t = (s - branch.arc[j]) / (branch.arc[j + 1] - branch.arc[j])
    return branch.points[j] + t * (branch.points[j + 1] - branch.points[j])


def _centreline(branches: list[Branch], s_start: float, s_end: float) -> np.ndarray:
    """The centreline polyline from `s_start` on the first branch to `s_end` on the last."""
    out = []
    for k, b in enumerate(branches):
        lo = s_start if k == 0 else 0.0
        hi = s_end if k == len(branches) - 1 else b.length
        piece = [_at(b, lo), *b.points[(b.arc > lo) & (b.arc < hi)], _at(b, hi)]
        out.extend(piece if k == 0 else piece[1:])
    return _dedupe(np.array(out))


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    return points[keep]


def _turns(vertices: np.ndarray) -> np.ndarray:
    """(n,) turning angle at each vertex of a polyline [rad]; 0 at both ends."""
    steps = np.diff(vertices, axis=0)
    u = steps / np.linalg.norm(steps, axis=1)[:, None]
    return np.concatenate([[0.0], np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1, 1)), [0.0]])


def _open_corners(vertices: np.ndarray, rho: np.ndarray, keep: int) -> np.ndarray:
    """Drop the vertices closer (along the polyline) than `CORNER_ROOM` rho tan(theta/2) to a corner
    sharper than `SHARP_DEG`, so that its fillet fits; the first `keep` and the last are kept."""
    theta = _turns(vertices)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(vertices, axis=0), axis=1))])
    sharp = np.flatnonzero(theta > math.radians(SHARP_DEG))
    drop = np.zeros(len(vertices), bool)
    for i in sharp:
        drop |= np.abs(arc - arc[i]) < CORNER_ROOM * rho[i] * math.tan(min(theta[i], 3.0) / 2)
    drop[sharp] = False
    drop[:keep] = drop[-1] = False
    return vertices[~drop]


def _pieces(vertices: np.ndarray, rho: np.ndarray) -> list[tuple]:
    """Lines ("line", a, b) and fillets ("arc", a, u, n, radius, angle) of the rounded polyline."""
    steps = np.diff(vertices, axis=0)
    h = np.linalg.norm(steps, axis=1)
    u = steps / h[:, None]
    pieces, current = [], vertices[0]
    for i in range(1, len(vertices) - 1):
        theta = math.acos(float(np.clip(np.dot(u[i - 1], u[i]), -1.0, 1.0)))
        if theta < 1e-9:
            continue
        if theta > math.pi - 1e-6:
            raise ValueError(f"the centreline turns back on itself at {vertices[i].tolist()}")
        reach = max(rho[i] * math.tan(theta / 2), SMOOTH_TOLERANCE / math.tan(theta / 4))
        tangent = min(h[i - 1] / 2, h[i] / 2, reach)
        a = vertices[i] - tangent * u[i - 1]
        normal = u[i] - np.dot(u[i], u[i - 1]) * u[i - 1]
        pieces.append(("line", current, a))
        pieces.append(("arc", a, u[i - 1], normal / np.linalg.norm(normal), tangent / math.tan(theta / 2), theta))
        current = vertices[i] + tangent * u[i]
    pieces.append(("line", current, vertices[-1]))
    return [p for p in pieces if p[0] == "arc" or np.linalg.norm(p[2] - p[1]) > 1e-12]


def _sample(pieces: list[tuple], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) at most `spacing` apart along the pieces, and their arc lengths (k,)."""
    points, arcs, s0 = [pieces[0][1]], [0.0], 0.0
    for piece in pieces:
        if piece[0] == "line":
            _, a, b = piece
            length = float(np.linalg.norm(b - a))
            f = np.linspace(0.0, 1.0, max(1, math.ceil(length / spacing)) + 1)[1:]
            points.extend(a + f[:, None] * (b - a))
        else:
            _, a, u, n, radius, angle = piece
            length = radius * angle
            phi = np.linspace(0.0, angle, max(1, math.ceil(length / spacing)) + 1)[1:]
            f = phi / angle
            points.extend(a + radius * (np.sin(phi)[:, None] * u + (2 * np.sin(phi / 2) ** 2)[:, None] * n))
        arcs.extend(s0 + f * length)
        s0 += length
    return np.array(points), np.array(arcs)


def _fillet_radii(lumen: Lumen, vertices: np.ndarray, corner_deviation: float = 0.0) -> np.ndarray:
    """(n,) fillet radius rho at each vertex [m]: the smaller lumen radius at its two pieces'
    midpoints, or at a sharp corner the larger radius whose arc passes `corner_deviation` [m] inside
    the corner, rho (sec(theta/2) - 1) = corner_deviation."""
    mids = lumen.locate((vertices[1:] + vertices[:-1]) / 2).radius
    rho = np.concatenate([[0.0], np.minimum(mids[:-1], mids[1:]), [0.0]])
    if corner_deviation > 0:
        theta = np.minimum(_turns(vertices), 3.0)
        sec = 1.0 / np.cos(theta / 2) - 1.0
        wide = np.divide(corner_deviation, sec, out=np.zeros_like(sec), where=sec > 1e-12)
        rho = np.maximum(rho, np.where(theta > math.radians(SHARP_DEG), wide, 0.0))
    return rho


def route(lumen: Lumen, *, exit_position, exit_direction, to_branch: str | None = None, target=None,
          min_length: float | None = None, spacing: float = DEFAULT_SPACING, corner_deviation: float = 0.0) -> Route:
    """The smooth route from the introducer exit to a branch's end or to a target.

    Args:
        lumen: The lumen.
        exit_position: Introducer exit, world (3,) [m]; inside the lumen.
        exit_direction: Direction the tentacle leaves the exit along, world (3,) [-] (any length).
        to_branch: Destination branch (the route ends at its far end), downstream of the exit.
        target: Destination point, world (3,) [m]: the route ends at the centreline point of the
            tube the target is deepest in; it must be inside the lumen, downstream of the exit.
        min_length: Shortest acceptable route [m] (the tentacle's length), or None.
        spacing: Largest distance between route points [m].
        corner_deviation: How far [m] the route may pass inside a sharp joint (a turn over
            `SHARP_DEG`): its fillet is then as wide as that allows (0: fillets of the lumen
            radius, the route within 0.1 mm of the centreline away from joints). A body of
            limited curvature follows a wider fillet; keep it below the lumen radius minus the
            body radius.

    Without `to_branch` and `target` an unbranched lumen is routed to its far end.

    Raises:
        InputError: Bad or inconsistent arguments, an exit outside the lumen, an unknown branch, a
            target outside the lumen or upstream of the exit, a route leaving the lumen, or one
            shorter than `min_length`.
    """
    src = f"{lumen.source} (route)"
    exit_position = _vector(exit_position, src, "exit_position")
    direction = _vector(exit_direction, src, "exit_direction", nonzero=True)
    direction = direction / np.abs(direction).max()
    direction /= np.linalg.norm(direction)
    spacing = check_number(spacing, src, "spacing", positive=True, unit="m")
    if not 1e-6 <= spacing <= 0.01:
        raise InputError(src, "spacing", "a spacing in [1e-06, 0.01] m", spacing)
    if min_length is not None:
        min_length = check_number(min_length, src, "min_length", positive=True, unit="m")
    if float(lumen.clearance(exit_position)) < 0:
        raise InputError(src, "exit_position", f"a point inside the lumen {lumen.name!r}", exit_position.tolist())
    names = [b.name for b in lumen.branches]
    if to_branch is not None and target is not None:
        raise InputError(src, "target", "either to_branch or target, not both", "<both>")
    dest_key = "target" if target is not None else "to_branch"
    if to_branch is not None:
        if not isinstance(to_branch, str) or to_branch not in names:
            shown = ", ".join(names[:20]) + (", ..." if len(names) > 20 else "")
            raise InputError(src, "to_branch", f"one of the branches {shown}", to_branch)
        end_name, s_end = to_branch, lumen.branch(to_branch).length
    elif target is not None:
        target = _vector(target, src, "target")
        loc = lumen.locate(target[None])
        if loc.clearance[0] < 0:
            raise InputError(src, "target", "a point inside the lumen (within the local radius of its "
                             "centreline)", target.tolist())
        end_name = names[int(loc.branch[0])]
        s_end = _branch_foot(lumen.branch(end_name), target)[1]
    elif len(names) == 1:
        end_name, s_end = names[0], lumen.root.length
    else:
        leaves = [n for n in names if not lumen.children(n)]
        raise InputError(src, "to_branch", f"a destination in a branched lumen (to_branch, e.g. one of "
                         f"{', '.join(leaves[:8])}, or target)", "<neither>")
    path = lumen.path_to(end_name)
    depth = [_branch_foot(lumen.branch(n), exit_position)[0] for n in path]
    k = int(np.argmax(depth))
    s_start = _branch_foot(lumen.branch(path[k]), exit_position)[1]
    if depth[k] < 0 or (path[k] == end_name and s_end <= s_start + 1e-9):
        raise InputError(src, dest_key, f"a destination downstream of the exit (routes do not back up; the exit "
                         f"is in {lumen.path_to(names[int(lumen.locate(exit_position[None]).branch[0])])[-1]!r})",
                         to_branch if target is None else target.tolist())
    centre = _centreline([lumen.branch(n) for n in path[k:]], s_start, s_end)
    tangent = (centre[1] - centre[0]) / np.linalg.norm(centre[1] - centre[0])
    if np.dot(tangent, direction) <= 0:
        raise InputError(src, "exit_direction", f"a direction within 90 deg of the centreline's downstream "
                         f"direction {np.round(tangent, 6).tolist()}", np.asarray(exit_direction).tolist())
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])
    lead = min(max(LEAD_MIN, LEAD_PER_OFFSET * float(np.linalg.norm(exit_position - centre[0]))), arc[-1])
    onto = np.array([np.interp(lead, arc, centre[:, i]) for i in range(3)])
    vertices = _dedupe(np.vstack([exit_position, exit_position + lead / 2 * direction, onto,
                                  centre[arc > lead + 1e-9]]))
    corner_deviation = check_number(corner_deviation, src, "corner_deviation", nonnegative=True, unit="m")
    if corner_deviation > MAX_CORNER_DEVIATION:
        raise InputError(src, "corner_deviation", f"a corner deviation in [0, {MAX_CORNER_DEVIATION:g}] m",
                         corner_deviation)
    vertices = _open_corners(vertices, _fillet_radii(lumen, vertices, corner_deviation), keep=2)
    rho = _fillet_radii(lumen, vertices, corner_deviation)
    try:
        pieces = _pieces(vertices, rho)
    except ValueError as exc:
        raise InputError(src, dest_key, "a route without hairpin reversals", f"<{exc}>") from None
    points, s = _sample(pieces, spacing)
    where = lumen.locate(points)
    outside = np.flatnonzero(where.clearance < 0)
    if len(outside):
        key = "exit_direction" if s[outside[0]] <= lead else dest_key
        raise InputError(src, key, "a route that stays inside the lumen", f"<it leaves the lumen "
                         f"{s[outside[0]] * 1e3:.4g} mm from the exit, at {points[outside[0]].tolist()}>")
    length = float(s[-1])
    if min_length is not None and length < min_length:
        raise InputError(src, "min_length", f"a route at least as long as the tentacle, {min_length * 1e3:.6g} mm",
                         f"<{length * 1e3:.6g} mm to {end_name!r}>")
    curvature = max([1.0 / p[4] for p in pieces if p[0] == "arc"], default=0.0)
    return Route(points, s, length, tuple(path[k:]), float(where.radius.min()), curvature, lumen.name)


def route_path_toml(route: Route, name: str, description: str | None = None) -> str:
    """`route` as a path file (``[path]`` with ``name``, ``description``, ``points``) for the planner.

    The points are world [m]; the first is the exit; the planner interpolates them linearly in arc
    length.
    """
    if not valid_name(name):
        raise InputError("route_path_toml", "name", NAME_RULE, name)
    if description is None:
        description = (f"route in {route.lumen or 'a lumen'} through {' > '.join(route.branches)}, "
                       f"{route.length * 1e3:.1f} mm")
    head = (f"# Route generated by tentacle_sim.anatomy.route: {route.length * 1e3:.2f} mm, min lumen radius "
            f"{route.min_radius * 1e3:.3g} mm, max curvature {route.max_curvature:.4g} 1/m.\n")
    return head + dumps_toml({"path": {"name": name, "description": description,
                                       "points": route.points.tolist()}})
