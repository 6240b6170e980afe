"""Desired centrelines for follow-the-leader navigation (``models/paths/*.toml``).

A desired path is a curve P(sigma) in the WORLD frame, parametrized by arc length sigma [m] from
the introducer exit (the design's base position). It leaves the exit along the base axis (the base
frame's +z axis mapped to world). A file defines it in exactly one of two ways:

* Composite segments (``[[segment]]``), evaluated exactly in closed form. ``kind = "line"`` takes a
  ``length`` [m]; ``kind = "arc"`` takes a ``length`` [m], a ``radius`` [m] and a bend-plane angle
  ``plane_deg`` [deg] (default 0). A frame (d1, d2, t) starts as the base frame's (x, y, z) in world
  and is carried along by parallel transport: a line leaves it unchanged; an arc bends towards
  n = cos(plane_deg) d1 + sin(plane_deg) d2, its point at local arc u is
  p0 + R sin(u/R) t + R (1 - cos(u/R)) n, and it rotates the whole frame about b = t x n by length/R.
* A polyline (``path.points``), world points [m] starting at the exit along the base axis, evaluated
  by linear interpolation in cumulative arc length.

Follow-the-leader error (`arc_matched_error`): the body's centreline point at arc length sigma from
the exit is compared with the path point at the same sigma, P(sigma); the error is the maximum and
the root mean square of the distances |body(sigma) - P(sigma)| [m] over the exposed body's points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.geometry.rotations import quat_from_rotvec, quat_to_matrix
from tentacle_sim.tomlio import TableReader, check_number, read_toml

__all__ = ["Piece", "DesiredPath", "parse_path", "load_path", "check_path_for_insertion",
           "arc_matched_error", "exposed_samples", "SEGMENT_KINDS"]

SEGMENT_KINDS = ("line", "arc")
_EXIT_TOL = 1e-6        # [m] first polyline point vs the exit
_AXIS_TOL_DEG = 1.0     # [deg] first polyline piece vs the base axis
_SIGMA_SLACK = 1e-12    # relative slack on sigma outside [0, length]
MAX_PATH_LENGTH = 100.0      # [m] a longer "path" is a unit mistake, not a catheter's route
MAX_SEGMENTS = 1000     # exact pieces are evaluated piece by piece; a finer curve is a polyline
MAX_PATH_POINTS = 100_000
MIN_ARC_RADIUS = 1e-6       # [m]


@dataclass(frozen=True, eq=False)
class Piece:
    """One exact piece of a composite path.

    Attributes:
        kind: ``"line"`` or ``"arc"``.
        sigma0: Arc length of the piece's start from the exit [m].
        length: Arc length of the piece [m].
        start: Start point, world (3,) [m].
        frame: (3, 3) world frame at the start, columns (d1, d2, t).
        radius: Arc radius [m]; ``math.inf`` for a line.
        plane_deg: Bend-plane angle from d1 about t [deg] (0 for a line).
    """

    kind: str
    sigma0: float
    length: float
    start: np.ndarray
    frame: np.ndarray
    radius: float = math.inf
    plane_deg: float = 0.0

    @property
    def normal(self) -> np.ndarray:
        """Bend direction n = cos(plane) d1 + sin(plane) d2, world (3,)."""
        phi = math.radians(self.plane_deg)
        return math.cos(phi) * self.frame[:, 0] + math.sin(phi) * self.frame[:, 1]

    def evaluate(self, u: np.ndarray, tangent: bool = False) -> np.ndarray:
        """World points (m, 3) [m], or unit tangents if `tangent`, at local arc lengths `u` (m,) [m]."""
        t, u = self.frame[:, 2], u[:, None]
        if self.kind == "line":
            return np.tile(t, (len(u), 1)) if tangent else self.start + u * t
        r, ang = self.radius, u / self.radius
        if tangent:
            return np.cos(ang) * t + np.sin(ang) * self.normal
        return self.start + r * np.sin(ang) * t + r * (1.0 - np.cos(ang)) * self.normal

    def end_frame(self) -> np.ndarray:
        """(3, 3) frame at the end, columns (d1, d2, t), parallel-transported."""
        if self.kind == "line":
            return self.frame.copy()
        b = np.cross(self.frame[:, 2], self.normal)
        return quat_to_matrix(quat_from_rotvec(b * (self.length / self.radius))) @ self.frame


@dataclass(frozen=True, eq=False)
class DesiredPath:
    """A desired centreline P(sigma), world frame, sigma = arc length from the exit [m].

    Attributes:
        name: Label (default the file stem).
        description: Free text.
        source: File it came from (for messages).
        pieces: Tuple of `Piece` objects, or empty for a polyline path.
        polyline: (n, 3) world points [m] for a polyline path, or None.
        knots: (k,) arc lengths [m] of the piece boundaries, 0 first, `length` last.
    """

    name: str
    description: str
    source: str
    pieces: tuple[Piece, ...]
    polyline: np.ndarray | None
    knots: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray, name: str = "", source: str = "") -> "DesiredPath":
        """A polyline path through `points` (n, 3) [m], arc length from the first point.

        No check against an exit: this is how a scenario's ``[path]`` is measured. Consecutive
        duplicate points are dropped.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0])
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("a path needs at least two distinct points")
        knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        return cls(name, "", source, (), pts, knots)

    @cached_property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self.knots[-1])

    @cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray | None]:
        """What each evaluation looks up, computed once (frames evaluate the path every time): the
        interior knots (k - 2,), and for a polyline one row per piece (k - 1, 8): its start point
        [m], its step [m], its start arc [m] and its length [m]."""
        if self.polyline is None:
            return self.knots[1:-1], None
        start, step = self.polyline[:-1], self.polyline[1:] - self.polyline[:-1]
        return self.knots[1:-1], np.hstack([start, step, self.knots[:-1, None], np.diff(self.knots)[:, None]])

    def _locate(self, sigma) -> tuple[np.ndarray, np.ndarray]:
        """Clipped sigma (m,) and the index (m,) of the piece holding each."""
        s = np.asarray(sigma, dtype=float)
        if s.ndim != 1:
            s = np.atleast_1d(s)
            if s.ndim != 1:
                raise ValueError(f"sigma must be a 1-D array, got shape {s.shape}")
        if len(s):
            # min and max are NaN where any entry is: one comparison each refuses NaN, inf and out of range
            slack = _SIGMA_SLACK * self.length
            low, high = s.min(), s.max()
            if not (low >= -slack and high <= self.length + slack):
                raise ValueError(f"sigma must lie in [0, {self.length:.9g}] m (path {self.name!r})")
            if low < 0.0 or high > self.length:  # within the slack: clipped (np.clip's result, without its cost)
                s = np.minimum(np.maximum(s, 0.0), self.length)
        # 0 = knots[0] <= s <= knots[-1]: the interior knots at or below s count the pieces before s's
        return s, np.searchsorted(self._tables[0], s, side="right")

    def _evaluate(self, sigma, tangent: bool) -> np.ndarray:
        s, index = self._locate(sigma)
        table = self._tables[1]
        if table is not None:  # a polyline: start + step * (u / length) of each sigma's piece
            row = table.take(index, axis=0)
            if tangent:
                return row[:, 3:6] / row[:, 7:8]
            return row[:, :3] + row[:, 3:6] * ((s - row[:, 6])[:, None] / row[:, 7:8])
        out = np.empty((len(s), 3))
        for i, piece in enumerate(self.pieces):
            mask = index == i
            u = s[mask] - piece.sigma0
            out[mask] = piece.evaluate(u, tangent)
        return out

    def points(self, sigma) -> np.ndarray:
        """World points (m, 3) [m] at arc lengths `sigma` (m,) in [0, length] [m]; else ValueError."""
        return self._evaluate(sigma, tangent=False)

    def tangents(self, sigma) -> np.ndarray:
        """Unit tangents (m, 3) at arc lengths `sigma` (m,) [m]; at a polyline vertex, the next piece's."""
        return self._evaluate(sigma, tangent=True)

    def sample(self, spacing: float, up_to: float | None = None) -> np.ndarray:
        """Points (n, 3) [m] at most `spacing` [m] of arc apart, from sigma = 0 to `up_to` (default
        the whole `length`).

        Every piece boundary (polyline vertex) in that range is among the samples, so a polyline is
        reproduced exactly.
        """
        if not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be a positive number [m], got {spacing!r}")
        end = self.length if up_to is None else min(float(up_to), self.length)
        n = max(1, math.ceil(end / spacing))
        knots = self.knots[self.knots < end]
        return self.points(np.union1d(np.linspace(0.0, end, n + 1), knots))


def _rows(value, source: str, key: str) -> np.ndarray:
    """A list of at least 2 rows [x, y, z] [m], every entry finite; shape (n, 3)."""
    expected = f"a list of 2 to {MAX_PATH_POINTS} rows [x, y, z] [m]"
    if not isinstance(value, list) or not 2 <= len(value) <= MAX_PATH_POINTS:
        raise InputError(source, key, expected,
                         value if not isinstance(value, list) or len(value) < 10 else f"<{len(value)} rows>")
    out = np.empty((len(value), 3))
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != 3:
            raise InputError(source, f"{key}[{i}]", "a row of 3 numbers [x, y, z] [m]", row)
        for j, entry in enumerate(row):
            out[i, j] = check_number(entry, source, f"{key}[{i}][{j}]", unit="m")
    return out


def _polyline(points: np.ndarray, source: str, key: str, start: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Validate a polyline against the exit and the base axis; returns its knots (n,) [m]."""
    offset = float(np.linalg.norm(points[0] - start))
    if offset > _EXIT_TOL:
        raise InputError(source, f"{key}[0]", f"the exit position {(np.round(start, 12) + 0.0).tolist()} [m] "
                         f"(within {_EXIT_TOL:g} m)", points[0].tolist())
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        total = float(np.sum(steps))
    for i, step in enumerate(steps):
        if step <= 0.0:
            raise InputError(source, f"{key}[{i + 1}]", f"a point different from {key}[{i}] "
                             "(no zero-length pieces)", points[i + 1].tolist())
    if not total <= MAX_PATH_LENGTH:
        raise InputError(source, key, f"a polyline at most {MAX_PATH_LENGTH:g} m long", f"<{total:.4g} m>")
    first = points[1] - points[0]
    first = first / np.abs(first).max()  # scaled first: no overflow in the norm
    cos_angle = np.clip(np.dot(first, axis) / np.linalg.norm(first), -1.0, 1.0)
    angle = math.degrees(math.acos(cos_angle))
    if angle > _AXIS_TOL_DEG:
        raise InputError(source, f"{key}[1]", f"a first piece along the base axis "
                         f"{(np.round(axis, 12) + 0.0).tolist()} (world; within {_AXIS_TOL_DEG:g} deg)",
                         f"<{points[1].tolist()}, {angle:.4g} deg off the axis>")
    return np.concatenate([[0.0], np.cumsum(steps)])


def _segment(t: TableReader, sigma0: float, start: np.ndarray, frame: np.ndarray) -> Piece:
    kind = t.string("kind")
    if kind not in SEGMENT_KINDS:
        raise t.error("kind", "one of " + ", ".join(f'"{k}"' for k in SEGMENT_KINDS), kind)
    if kind == "line":
        t.check_keys(("kind", "length"))
        return Piece("line", sigma0, t.number("length", positive=True, unit="m"), start, frame)
    t.check_keys(("kind", "length", "radius", "plane_deg"))
    radius = t.number("radius", positive=True, unit="m")
    if radius < MIN_ARC_RADIUS:
        raise t.error("radius", f"a radius of at least {MIN_ARC_RADIUS:g} m", radius)
    plane = t.number("plane_deg", 0.0, unit="deg")
    if not -360.0 <= plane <= 360.0:
        raise t.error("plane_deg", "a bend-plane angle in [-360, 360] deg", plane)
    return Piece("arc", sigma0, t.number("length", positive=True, unit="m"), start, frame, radius, plane)


def parse_path(table: dict, source: str, *, base_position, base_quaternion) -> DesiredPath:
    """A parsed path file -> `DesiredPath`; every bad input raises `InputError`.

    Args:
        table: The parsed TOML table (top-level keys ``path`` and ``segment``).
        source: File name for messages; its stem is the default name.
        base_position: Exit position, world (3,) [m] (the design's base position).
        base_quaternion: Base orientation (w, x, y, z); its +z axis is the exit direction.
    """
    source = str(source)
    root = TableReader(table, source)
    root.check_keys(("path", "segment"))
    head = root.sub("path", {})
    head.check_keys(("name", "description", "points"))
    name = head.string("name", Path(source).stem)
    description = head.string("description", "")
    segments = root.tables("segment")
    start = np.asarray(base_position, dtype=float).reshape(3)
    frame = quat_to_matrix(base_quaternion)
    if head.has("points"):
        if segments:
            raise InputError(source, "path.points", "either points or [[segment]], not both",
                             "<both points and [[segment]]>")
        points = _rows(head.raw("points"), source, "path.points")
        knots = _polyline(points, source, "path.points", start, frame[:, 2])
        return DesiredPath(name, description, source, (), points, knots)
    if not segments:
        raise InputError(source, "path", "either path.points or at least one [[segment]]", "<neither>")
    if len(segments) > MAX_SEGMENTS:
        raise InputError(source, "segment", f"at most {MAX_SEGMENTS} [[segment]] tables (a finer curve is a "
                         "polyline, path.points)", f"<{len(segments)} segments>")
    pieces, sigma = [], 0.0
    for i, seg in enumerate(segments):
        piece = _segment(seg, sigma, start, frame)
        pieces.append(piece)
        sigma += piece.length
        if not sigma <= MAX_PATH_LENGTH:
            raise InputError(source, f"segment[{i}].length", f"a path at most {MAX_PATH_LENGTH:g} m long in all",
                             f"<{sigma:.4g} m>")
        start = piece.evaluate(np.array([piece.length]))[0]
        frame = piece.end_frame()
    knots = np.array([p.sigma0 for p in pieces] + [sigma])
    return DesiredPath(name, description, source, tuple(pieces), None, knots)


def load_path(path: str | Path, *, base_position, base_quaternion) -> DesiredPath:
    """Read and parse a path file (`parse_path`); every bad input raises `InputError`."""
    return parse_path(read_toml(path), str(path), base_position=base_position,
                      base_quaternion=base_quaternion)


def check_path_for_insertion(path: DesiredPath, insertion: float, source: str, *, key: str = "path") -> None:
    """Refuse (`InputError` at `source`/`key`) a path shorter than the insertion `insertion` [m]."""
    if insertion > path.length * (1.0 + _SIGMA_SLACK):  # the slack `points` accepts
        raise InputError(source, key, f"a desired path at least as long as the insertion "
                         f"{insertion * 1e3:.6g} mm", f"<{path.source}: {path.length * 1e3:.6g} mm long>")


def exposed_samples(exposed: float, spacing: float) -> np.ndarray:
    """Arc lengths sigma [m] from the exit where the FTL error is measured: uniform on
    [0, exposed], at most `spacing` [m] apart, at least the two ends."""
    n = max(2, math.ceil(exposed / spacing - 1e-9) + 1)
    # np.linspace(0, exposed, n) to the bit, without its Python overhead (this runs every frame)
    step = exposed / (n - 1)
    sigma = np.arange(n, dtype=float)
    if step == 0:  # linspace's care for a subnormal step
        sigma /= n - 1
        sigma *= exposed
    else:
        sigma *= step
    sigma[-1] = exposed
    return sigma


def arc_matched_error(body_points: np.ndarray, path: DesiredPath, sigma: np.ndarray) -> tuple[float, float]:
    """Follow-the-leader error (max, rms) [m] of |body_points - path.points(sigma)|.

    Args:
        body_points: (m, 3) body centreline points, world [m].
        path: The desired path.
        sigma: (m,) arc lengths of those points from the exit [m].
    """
    body = np.asarray(body_points, dtype=float)
    s = np.asarray(sigma, dtype=float)
    if body.ndim != 2 or body.shape[1] != 3 or s.shape != (len(body),) or len(body) == 0:
        raise ValueError(f"need body_points (m, 3) and sigma (m,), m >= 1; got {body.shape}, {s.shape}")
    dist = np.linalg.norm(body - path.points(s), axis=1)
    return float(dist.max()), float(np.sqrt(np.mean(dist**2)))
