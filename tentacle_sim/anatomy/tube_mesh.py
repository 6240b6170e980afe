"""Closed triangle meshes of a lumen's tubes, for contact and display.

Each branch is swept as a tube of `sides`-gon rings, one ring per centreline point, whose vertices lie
on the exact surface (inscribed). Rings are carried along by a rotation-minimizing frame; at an
interior point the ring is the mitre, the intersection of the two adjacent segments' cylinders with
their bisector plane, so consecutive straight pieces join without a gap or fold. A branch is cut into
runs at corners sharper than `MITRE_MAX_DEG` (and where the inner side of a bend would fold over);
each run is closed by hemispherical caps of the end radius, so joints and free ends are rounded.
All runs are united with manifold3d (double precision), which removes every internal wall.

MuJoCo's mesh collision treats the volume a mesh encloses as solid; a cavity is modelled with the
faces reversed (`inward_mesh`), so that the "solid" is the outside.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.anatomy.lumen import Branch
from tentacle_sim.errors import InputError

if TYPE_CHECKING:
    import trimesh

__all__ = ["tube_mesh", "inward_mesh", "run_mesh", "DEFAULT_SIDES", "MITRE_MAX_DEG"]

DEFAULT_SIDES = 32
"""Polygon sides of each ring [-]; the cross-section area is short by 1 - sin(2 pi/n)/(2 pi/n)
(0.64 % for 32 sides)."""
MITRE_MAX_DEG = 10.0
"""Sharpest corner inside a run [deg]: a mitred ring lies outside the round union of tubes by about
r tan^2(theta/2) / 2 at the outer side (0.4 % of r at 10 deg); sharper corners get rounded caps."""


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector normal to the unit vector `u`."""
    axis = np.zeros(3)
    axis[np.argmin(np.abs(u))] = 1.0
    p = np.cross(u, axis)
    return p / np.linalg.norm(p)


def _rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 3x3 rotation about a x b that takes unit `a` to unit `b` (identity when parallel)."""
    w = np.cross(a, b)
    s, c = np.linalg.norm(w), float(np.dot(a, b))
    if s < 1e-15:
        return np.eye(3)
    k = w / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def _turn_angles(u: np.ndarray) -> np.ndarray:
    """(m+1,) turning angle [rad] at each point of a polyline with unit directions `u` (m, 3); 0 at ends."""
    cos = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
    return np.concatenate([[0.0], np.arccos(cos), [0.0]])


def _run_breaks(points: np.ndarray, radii: np.ndarray) -> list[int]:
    """Indices where a branch is cut into runs (always the first and last point)."""
    steps = np.diff(points, axis=0)
    h = np.linalg.norm(steps, axis=1)
    theta = _turn_angles(steps / h[:, None])
    cut = theta > math.radians(MITRE_MAX_DEG)
    cut[0] = cut[-1] = True
    while True:  # the inner side of a segment must not fold: h > r_i tan(theta_i/2) + r_j tan(theta_j/2)
        setback = np.where(cut, 0.0, radii * np.tan(theta / 2))
        folded = np.flatnonzero(h <= setback[:-1] + setback[1:])
        if not len(folded):
            return list(np.flatnonzero(cut))
        j = folded[0]
        cut[j if setback[j] >= setback[j + 1] else j + 1] = True


def run_mesh(points: np.ndarray, radii: np.ndarray, sides: int = DEFAULT_SIDES) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented tube with hemispherical end caps along one polyline run.

    Args:
        points: (m+1, 3) centreline points [m], consecutive points distinct.
        radii: (m+1,) radius at each point [m].
        sides: Polygon sides per ring.

    Returns:
        (vertices (v, 3) [m], faces (f, 3) int), every vertex on the run's exact surface.
    """
    steps = np.diff(points, axis=0)
    u = steps / np.linalg.norm(steps, axis=1)[:, None]
    phi = 2 * math.pi * np.arange(sides) / sides
    cos_phi, sin_phi = np.cos(phi)[:, None], np.sin(phi)[:, None]
    p = _perpendicular(u[0])
    q = np.cross(u[0], p)
    start_frame = (p, q)
    rings = []
    for i in range(len(points)):
        offsets = radii[i] * (cos_phi * p + sin_phi * q)
        if 0 < i < len(points) - 1:  # the mitre: the incoming cylinder's generators meet the bisector plane
            t = u[i - 1] + u[i]
            t /= np.linalg.norm(t)
            along = -(offsets @ t) / np.dot(u[i - 1], t)
            rings.append(points[i] + offsets + along[:, None] * u[i - 1])
            rot = _rotation(u[i - 1], u[i])
            p, q = rot @ p, rot @ q
        else:
            rings.append(points[i] + offsets)
    n_cap = max(2, round(sides / 4))
    beta = (math.pi / 2) * np.arange(1, n_cap) / n_cap

    def cap(centre, radius, axis, frame):
        circle = cos_phi * frame[0] + sin_phi * frame[1]
        return [centre + radius * (math.cos(b) * circle + math.sin(b) * axis) for b in beta]

    head = cap(points[0], radii[0], -u[0], start_frame)[::-1]
    tail = cap(points[-1], radii[-1], u[-1], (p, q))
    all_rings = np.array(head + rings + tail)  # (R, sides, 3)
    n_rings = len(all_rings)
    poles = [points[0] - radii[0] * u[0], points[-1] + radii[-1] * u[-1]]
    vertices = np.vstack([poles[0], all_rings.reshape(-1, 3), poles[1]])
    k = np.arange(sides)
    k1 = (k + 1) % sides
    faces = [np.stack([np.zeros(sides, int), 1 + k1, 1 + k], axis=1)]
    for r in range(n_rings - 1):
        a, b = 1 + r * sides, 1 + (r + 1) * sides
        faces.append(np.stack([a + k, a + k1, b + k1], axis=1))
        faces.append(np.stack([a + k, b + k1, b + k], axis=1))
    last, end = 1 + (n_rings - 1) * sides, len(vertices) - 1
    faces.append(np.stack([last + k, last + k1, np.full(sides, end)], axis=1))
    return vertices, np.vstack(faces)


def tube_mesh(branches: list[Branch] | tuple[Branch, ...], *, sides: int = DEFAULT_SIDES,
              source: str = "<branches>") -> trimesh.Trimesh:
    """The closed, watertight, outward-normal surface of the union of a tree's tubes.

    Args:
        branches: The centreline tree (`Branch` list, or a `Lumen`'s branches) [m].
        sides: Polygon sides per ring (vertices on the exact circle).
        source: Origin of the branches, for messages.

    Raises:
        InputError: The union is not a closed, consistently oriented surface.
    """
    import manifold3d
    import trimesh

    if not 3 <= sides <= 256:
        raise InputError(source, "sides", "3..256 polygon sides", sides)
    parts = []
    for branch in branches:
        cuts = _run_breaks(branch.points, branch.radii)
        for a, b in zip(cuts[:-1], cuts[1:]):
            v, f = run_mesh(branch.points[a:b + 1], branch.radii[a:b + 1], sides)
            mesh = manifold3d.Mesh64(vert_properties=np.ascontiguousarray(v, dtype=np.float64),
                                     tri_verts=np.ascontiguousarray(f, dtype=np.uint64))
            parts.append(manifold3d.Manifold(mesh))
    union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
    out = union.to_mesh64()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts, dtype=np.int64),
                           process=False)
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise InputError(source, "branches", "tubes whose union is a closed surface", "<an open or "
                         "inverted union>")
    return mesh


def inward_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A copy of `mesh` with every face reversed (normals into the cavity, negative volume)."""
    import trimesh

    out = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces[:, ::-1].copy(), process=False)
    return out
