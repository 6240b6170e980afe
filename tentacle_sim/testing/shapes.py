"""Lumen meshes of known centreline, built in code: the references the centreline extraction is
measured against (tests/test_anatomy_skeleton.py and scripts/studies/centreline_extraction.py).
Needs trimesh and manifold3d."""

from __future__ import annotations

import math

import manifold3d
import numpy as np
import trimesh

__all__ = ["RADIUS", "STRAIGHT", "BEND", "TUBE_LENGTH", "Y_PARENT", "Y_CHILD", "Y_ANGLE", "POSE",
           "tube_centreline", "tube_mesh", "tube_distance", "y_mesh", "tree_mesh"]

RADIUS = 4e-3  # tube radius [m]
STRAIGHT = 30e-3  # straight part of the curved tube [m]
BEND = 40e-3  # centreline radius of its 90 deg arc [m]
TUBE_LENGTH = STRAIGHT + BEND * math.pi / 2  # [m]
Y_PARENT, Y_CHILD = (5e-3, 30e-3), (3.5e-3, 30e-3)  # (radius, length) [m]
Y_ANGLE = math.radians(35.0)
POSE = (np.array([[0.36, -0.48, 0.8], [0.8, 0.6, 0.0], [-0.48, 0.64, 0.6]]), np.array([0.01, -0.02, 0.03]))
"""A rotation (orthonormal rows) and translation [m] that put the tube off the voxel grid's axes."""


def tube_centreline(ds: float) -> np.ndarray:
    """(n, 3) [m] points about `ds` [m] apart on the curved tube's centreline: along +x from the origin,
    then a 90 deg arc about (STRAIGHT, BEND, 0) ending at (STRAIGHT + BEND, BEND, 0) heading +y."""
    x = np.linspace(0.0, STRAIGHT, int(np.ceil(STRAIGHT / ds)) + 1)
    t = np.linspace(0.0, math.pi / 2, int(np.ceil(BEND * math.pi / 2 / ds)) + 1)[1:]
    line = np.column_stack([x, 0 * x, 0 * x])
    arc = np.column_stack([STRAIGHT + BEND * np.sin(t), BEND * (1 - np.cos(t)), 0 * t])
    return np.vstack([line, arc])


def tube_mesh(radius: float = RADIUS, segments: int = 64) -> trimesh.Trimesh:
    """Closed curved tube: circles of `radius` [m] swept along `tube_centreline`, flat caps at both ends."""
    path = tube_centreline(1e-3)
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal, binormal = np.cross([0.0, 0.0, 1.0], tangent), np.array([0.0, 0.0, 1.0])
    phi = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    around = np.cos(phi)[None, :, None] * normal[:, None] + np.sin(phi)[None, :, None] * binormal
    rings = path[:, None] + radius * around
    n, k = len(path), np.arange(segments)
    faces = []
    for i in range(n - 1):
        a, b = i * segments + k, i * segments + (k + 1) % segments
        faces += [np.column_stack([a, b, b + segments]), np.column_stack([a, b + segments, a + segments])]
    last = (n - 1) * segments
    faces += [np.column_stack([np.full(segments, n * segments), (k + 1) % segments, k]),  # start cap
              np.column_stack([np.full(segments, n * segments + 1), last + k, last + (k + 1) % segments])]
    mesh = trimesh.Trimesh(np.vstack([rings.reshape(-1, 3), path[0], path[-1]]), np.vstack(faces))
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def tube_distance(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact distance [m] from (n, 3) `points` [m] to the curved tube's centreline, and the arc length [m]
    of the nearest centreline point."""
    on_line = np.clip(points[:, 0], 0.0, STRAIGHT)
    d_line = np.linalg.norm(points - np.column_stack([on_line, 0 * on_line, 0 * on_line]), axis=1)
    q = points - [STRAIGHT, BEND, 0.0]
    t = np.clip(np.arctan2(q[:, 0], -q[:, 1]), 0.0, math.pi / 2)
    on_arc = np.column_stack([STRAIGHT + BEND * np.sin(t), BEND * (1 - np.cos(t)), 0 * t])
    d_arc = np.linalg.norm(points - on_arc, axis=1)
    return np.minimum(d_line, d_arc), np.where(d_line <= d_arc, on_line, STRAIGHT + BEND * t)


def rod(a: np.ndarray, b: np.ndarray, radius: float) -> manifold3d.Manifold:
    """Closed cylinder of `radius` [m] from point `a` to point `b` [m]."""
    axis = b - a
    tilt = math.degrees(math.acos(axis[2] / np.linalg.norm(axis)))
    turn = math.degrees(math.atan2(axis[1], axis[0]))
    rod = manifold3d.Manifold.cylinder(float(np.linalg.norm(axis)), radius, radius, 64)
    return rod.rotate([0.0, tilt, 0.0]).rotate([0.0, 0.0, turn]).translate(a)


def y_mesh() -> tuple[trimesh.Trimesh, np.ndarray, list[np.ndarray]]:
    """Y bifurcation: a parent tube up +z from the origin, a ball at its top (the junction), and two
    children in the x-z plane at +-Y_ANGLE from +z. Returns the mesh, the junction [m] and the children's
    unit directions."""
    (rp, lp), (rc, lc) = Y_PARENT, Y_CHILD
    junction = np.array([0.0, 0.0, lp])
    directions = [np.array([s * math.sin(Y_ANGLE), 0.0, math.cos(Y_ANGLE)]) for s in (1, -1)]
    solid = rod(np.zeros(3), junction, rp) + manifold3d.Manifold.sphere(rp, 64).translate(junction)
    for u in directions:
        solid += rod(junction, junction + lc * u, rc)
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    assert mesh.is_watertight
    return mesh, junction, directions


def tree_mesh() -> tuple[trimesh.Trimesh, list[tuple[np.ndarray, np.ndarray]]]:
    """Two generations of Y: `y_mesh`'s children (25 mm long) each fork again, into tubes of 2.5 mm radius
    and 20 mm length at +-30 deg from their direction, in the x-z plane. Returns the mesh and each tube's
    (start, end) [m]."""
    (rp, lp), (rc, lc), (rg, lg) = Y_PARENT, (Y_CHILD[0], 25e-3), (2.5e-3, 20e-3)
    junction = np.array([0.0, 0.0, lp])
    solid = rod(np.zeros(3), junction, rp) + manifold3d.Manifold.sphere(rp, 64).translate(junction)
    tubes = [(np.zeros(3), junction)]
    for s in (1, -1):
        fork = junction + lc * np.array([s * math.sin(Y_ANGLE), 0.0, math.cos(Y_ANGLE)])
        solid += rod(junction, fork, rc) + manifold3d.Manifold.sphere(rc, 64).translate(fork)
        tubes.append((junction, fork))
        for t in (1, -1):
            angle = s * Y_ANGLE + t * math.radians(30.0)
            tip = fork + lg * np.array([math.sin(angle), 0.0, math.cos(angle)])
            solid += rod(fork, tip, rg)
            tubes.append((fork, tip))
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    assert mesh.is_watertight
    return mesh, tubes
