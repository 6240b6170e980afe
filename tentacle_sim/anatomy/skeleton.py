"""Centreline tree of a closed lumen surface mesh, for lumen files that give a mesh but no centrelines.

The lumen (an airway's or vessel's cavity, as a segmentation exports it) is voxelized by ray parity and
skeletonized by TEASAR (`kimimaro`; Lee's thinning, `skimage.morphology.skeletonize`, deletes tubes an
even number of voxels wide: scikit-image issue 3757). The skeleton splits into segments between
junctions and free ends; spurs are pruned and the tree is walked breadth-first from the root's free
end. Each branch is smoothed, resampled at one pitch and moved onto the middle of the lumen's chords in
its normal planes (the voxel path is off-centre by up to a voxel). A free end, where TEASAR runs out to
the wall (often a cap's rim), is cut back to where no cap is near and tracked on, a centred step at a
time, to the wall. Radii are distances to the surface.
"""

from __future__ import annotations

import numbers
from collections import defaultdict, deque
from dataclasses import dataclass

import kimimaro
import numpy as np
import trimesh
from scipy import sparse
from scipy.ndimage import gaussian_filter1d
from scipy.sparse.csgraph import connected_components

from tentacle_sim.errors import InputError

__all__ = ["MAX_GRID_BYTES", "ExtractedBranch", "extract_centreline"]

MAX_GRID_BYTES = 2 * 1024**3
"""Largest estimated working memory [bytes]: a pitch that needs more is refused before any grid is
allocated; the default pitch is coarsened until it fits."""
BYTES_PER_VOXEL = 32.0
"""Working memory per voxel of the mesh's bounding grid [bytes] (peak resident memory measured: 24-27)."""
PITCH_PER_RADIUS = 6.0
"""Default pitch = smallest lumen radius / this: the `RADIUS_PERCENTILE` percentile, over
`RADIUS_SAMPLES` surface samples, of half the inward ray length to the opposite wall."""
RADIUS_PERCENTILE, RADIUS_SAMPLES = 5.0, 400
TEASAR_SCALE, TEASAR_CONST = 1.5, 2.0
"""TEASAR clears a ball of radius TEASAR_SCALE * (distance to the wall) + TEASAR_CONST [voxels] around
each traced path; a larger ball traces fewer spurs (and may miss short branches)."""
SPUR_REACH = 1.0
"""A terminal segment reaching less than this many junction radii beyond the junction's wall (its
length plus its free end's radius, less the junction's radius) is a spur, and is pruned."""
SMOOTH_SIGMA, RECENTRE_SHIFT = 1.5, 1.5
"""Standard deviation of the Gaussian that smooths the voxel path, and the largest move of a point onto
the middle of the lumen [pitch] (one that would move further, a chord into another branch, stays)."""
END_TRIM, END_PLATEAU = 2.0, 0.9
"""A free end is cut back to its last point whose distance to the surface is at least END_PLATEAU
times that END_TRIM such distances before it (no cap is near) and half the largest before it (it does
not run along the wall). Where it is regrown, the radius is held at its value where regrowth starts
(a cap would be nearer than the side wall)."""
_GRID_SHIFT = np.array([0.5 + 2**-0.5 * 1e-3, 0.5 + 3**-0.5 * 1e-3, 0.5])  # voxel columns miss vertices
_CHUNK = 1 << 20  # (triangle, voxel column) pairs tested at once


@dataclass(frozen=True)
class ExtractedBranch:
    """One branch of an extracted centreline tree.

    Attributes:
        points: (n, 3) [m] centreline points, ordered from the parent end outwards, n >= 2.
        radii: (n,) [m] local lumen radius: the distance from the point to the surface (held near a
            free end, see `END_PLATEAU`).
        parent: Index of the parent branch in the returned list; None for the root.
    """

    points: np.ndarray
    radii: np.ndarray
    parent: int | None


def extract_centreline(mesh: trimesh.Trimesh, *, pitch: float | None = None,
                       root_hint: np.ndarray | None = None, source: str = "mesh") -> list[ExtractedBranch]:
    """Centreline tree of a watertight lumen mesh.

    Args:
        mesh: Closed surface of the lumen [m].
        pitch: Voxel size [m]; default the smallest lumen radius / `PITCH_PER_RADIUS`, coarsened until
            the estimated working memory is within `MAX_GRID_BYTES`.
        root_hint: (3,) [m] point; the root is the branch whose free end is nearest to it. Default:
            the free end of the thickest terminal branch (by median radius).
        source: Origin of the mesh, for error messages.

    Returns:
        Branches in breadth-first order from the root (a parent precedes its children); a child's
        first point is its parent's last point (the junction), and a free end lies on the wall. Only
        the largest connected piece of skeleton is kept.

    Raises:
        InputError: The mesh is not watertight, pitch or root_hint is malformed, the estimated working
            memory exceeds `MAX_GRID_BYTES`, or the skeleton is too small or has no free end.

    Note:
        About 1 s for a tube of 1e5 voxels; TEASAR alone took a minute for 1.5e7. Ray casting (chords,
        default pitch) is much faster with `embreex` installed, which trimesh then uses.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or not mesh.is_watertight:
        found = f"<{type(mesh).__name__}, not watertight>" if isinstance(mesh, trimesh.Trimesh) else mesh
        raise InputError(source, "mesh", "a watertight (closed) trimesh.Trimesh of the lumen", found)
    if root_hint is not None:
        root_hint = np.asarray(root_hint, dtype=float)
        if root_hint.shape != (3,) or not np.all(np.isfinite(root_hint)):
            raise InputError(source, "root_hint", "a finite point of shape (3,) [m]", root_hint)
    if pitch is None:
        pitch = _default_pitch(mesh)
    elif isinstance(pitch, bool) or not isinstance(pitch, numbers.Real) or not 0 < pitch < np.inf:
        raise InputError(source, "pitch", "a positive finite voxel size [m]", pitch)
    if (need := _grid_bytes(mesh, pitch)) > MAX_GRID_BYTES:
        limit = f"a voxel size whose grid needs at most {MAX_GRID_BYTES / 2**30:.1f} GiB"
        raise InputError(source, "pitch", limit, f"<{pitch:.3g} m: an estimated {need / 2**30:.3g} GiB>")
    solid, origin = _voxelize(mesh, float(pitch))
    vertices, edges = _teasar(solid)
    adjacency = sparse.coo_matrix((np.ones(2 * len(edges)), (edges.ravel(), edges[:, ::-1].ravel())),
                                  shape=(len(vertices),) * 2).tocsr()
    label = connected_components(adjacency, directed=False)[1]
    keep = label == np.argmax(np.bincount(label, minlength=1))
    if keep.sum() < 2:
        raise InputError(source, "pitch", "a voxel size that resolves the lumen (several voxels per radius)",
                         f"<{pitch:.3g} m: a skeleton of {keep.sum()} voxels>")
    node_xyz, segments = _split(adjacency[keep][:, keep].tocsr(), origin + pitch * vertices[keep])
    node_r = _distance(mesh, node_xyz)
    segments = _prune(_merge(segments), node_r)
    incident = _incident(segments)
    free = np.array([n for n, ids in incident.items() if len(ids) == 1], dtype=int)
    if len(free) == 0:
        raise InputError(source, "mesh", "a lumen with an open end (a tree of tubes)", "<a closed loop>")
    if root_hint is not None:
        root = free[np.argmin(np.linalg.norm(node_xyz[free] - root_hint, axis=1))]
    else:
        thick = {f: (np.median(_distance(mesh, p[:: max(1, len(p) // 32)])), node_r[f])
                 for a, b, p in segments for f in (a, b) if len(incident[f]) == 1}
        root = max(thick, key=thick.get)
    return [ExtractedBranch(*_finish(mesh, path, pitch, len(incident[start]) == 1, len(incident[end]) == 1),
                            parent) for path, parent, start, end in _tree(segments, root)]


def _default_pitch(mesh: trimesh.Trimesh) -> float:
    """Smallest lumen radius / `PITCH_PER_RADIUS` [m], coarsened by 5 % steps to fit `MAX_GRID_BYTES`."""
    origin, face = trimesh.sample.sample_surface(mesh, RADIUS_SAMPLES, seed=0)
    inward = -np.sign(mesh.volume) * mesh.face_normals[face]
    hit, ray, _ = mesh.ray.intersects_location(origin, inward)
    depth = np.einsum("ij,ij->i", hit - origin[ray], inward[ray])
    ok = depth > 1e-6 * mesh.scale  # not the triangle the ray leaves
    across = np.full(len(origin), np.inf)
    np.minimum.at(across, ray[ok], depth[ok])
    radius = 2 * abs(mesh.volume) / mesh.area  # a tube's mean radius, should no ray come back
    if len(across := across[np.isfinite(across)]):
        radius = 0.5 * np.percentile(across, RADIUS_PERCENTILE)
    pitch = float(radius) / PITCH_PER_RADIUS
    while _grid_bytes(mesh, pitch) > MAX_GRID_BYTES:
        pitch *= 1.05
    return pitch


def _grid_bytes(mesh: trimesh.Trimesh, pitch: float) -> float:
    """Estimated peak memory [bytes] of voxelizing and skeletonizing `mesh` at `pitch` [m]."""
    return float(np.prod(np.floor(mesh.extents / pitch) + 2.0) * BYTES_PER_VOXEL)


def _voxelize(mesh: trimesh.Trimesh, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """(nx, ny, nz) bool: the voxels whose centres, origin + pitch * (i, j, k), are inside the watertight
    `mesh` (by the parity of crossings along z); and origin, (3,) [m]."""
    origin = mesh.bounds[0] - pitch * _GRID_SHIFT
    shape = np.floor((mesh.bounds[1] - origin) / pitch).astype(int) + 1
    tri = (mesh.triangles - origin) / pitch
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # twice the signed area seen along z
    i0, j0 = np.ceil(tri[:, :, :2].min(axis=1)).astype(int).T
    i1, j1 = np.floor(tri[:, :, :2].max(axis=1)).astype(int).T
    width = (i1 - i0 + 1).clip(0)
    count = np.where(det != 0, width * (j1 - j0 + 1).clip(0), 0)  # voxel columns in each bounding box
    crossings = []
    for f in np.split(np.arange(len(tri)), np.searchsorted(np.cumsum(count), np.arange(_CHUNK, count.sum(),
                                                                                        _CHUNK))):
        local = np.arange(count[f].sum()) - np.repeat(np.cumsum(count[f]) - count[f], count[f])
        f = np.repeat(f, count[f])
        col = np.column_stack([i0[f] + local % width[f], j0[f] + local // width[f]])
        q = col - tri[f, 0, :2]
        u = (q[:, 0] * e2[f, 1] - q[:, 1] * e2[f, 0]) / det[f]
        v = (e1[f, 0] * q[:, 1] - e1[f, 1] * q[:, 0]) / det[f]
        hit = (u >= 0) & (v >= 0) & (u + v <= 1)
        z = tri[f, 0, 2][hit] + u[hit] * e1[f, 2][hit] + v[hit] * e2[f, 2][hit]
        k = np.ceil(z).astype(int).clip(0, shape[2])  # the first voxel centre above the crossing
        crossings.append(np.ravel_multi_index((col[hit, 0], col[hit, 1], k), (*shape[:2], shape[2] + 1)))
    where, times = np.unique(np.concatenate(crossings), return_counts=True)
    toggle = np.zeros((*shape[:2], shape[2] + 1), np.uint8)
    toggle.flat[where[times % 2 == 1]] = 1
    return np.bitwise_xor.accumulate(toggle, axis=2)[:, :, :-1].view(bool), origin


def _teasar(solid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TEASAR skeleton of a (nx, ny, nz) bool solid: (n, 3) voxel coordinates, (m, 2) vertex pairs."""
    params = {"scale": TEASAR_SCALE, "const": TEASAR_CONST, "pdrf_scale": 100000, "pdrf_exponent": 4,
              "soma_detection_threshold": np.inf, "soma_acceptance_threshold": np.inf}  # no soma
    found = kimimaro.skeletonize(solid.astype(np.uint8), teasar_params=params, dust_threshold=0,
                                 progress=False, fix_branching=True, fix_borders=False, parallel=1)
    if 1 not in found:
        return np.zeros((0, 3)), np.zeros((0, 2), int)
    return np.asarray(found[1].vertices, float), np.asarray(found[1].edges, int).reshape(-1, 2)


def _distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(n,) [m] distance from (n, 3) `points` [m] to the surface."""
    return trimesh.proximity.closest_point(mesh, np.asarray(points, dtype=float))[1]


def _split(adjacency: sparse.csr_matrix, points: np.ndarray) -> tuple[np.ndarray, list]:
    """Segments between the nodes (junctions: clusters of vertices of degree >= 3; free ends) of a
    skeleton with (n, n) `adjacency` and (n, 3) vertex `points` [m]; a loop without a node is dropped.
    Returns (m, 3) [m] node positions (a junction's centroid) and (a, b, path) tuples, path (k, 3) [m]
    running from node a to node b, both included."""
    degree, node = np.diff(adjacency.indptr), np.full(len(points), -1)
    if np.any(junction := degree >= 3):
        node[junction] = connected_components(adjacency[junction][:, junction], directed=False)[1]
    node[degree == 1] = node.max() + 1 + np.arange(np.sum(degree == 1))
    node_xyz = np.array([points[node == c].mean(axis=0) for c in range(node.max() + 1)]).reshape(-1, 3)
    near = [adjacency.indices[adjacency.indptr[v]:adjacency.indptr[v + 1]] for v in range(len(points))]
    segments, done = [], set()
    for v in np.flatnonzero(node >= 0):
        for w in near[v]:
            if node[w] == node[v] or (v, w) in done:
                continue
            walk = [v, w]
            while node[walk[-1]] < 0:
                walk.append(next(u for u in near[walk[-1]] if u != walk[-2]))
            done.add((walk[-1], walk[-2]))
            path = np.vstack([node_xyz[node[v]], points[walk], node_xyz[node[walk[-1]]]])
            path = path[np.r_[True, np.any(np.diff(path, axis=0), axis=1)]]  # no repeated point
            segments.append((node[v], node[walk[-1]], path))
    return node_xyz, segments


def _incident(segments: list) -> dict[int, list[int]]:
    """Node -> indices of the (a, b, path) `segments` that end at it."""
    incident = defaultdict(list)
    for i, (a, b, _) in enumerate(segments):
        incident[a].append(i)
        incident[b].append(i)
    return incident


def _merge(segments: list) -> list:
    """`segments` without self-loops, and with each pair meeting at a node of degree two joined."""
    segments = [s for s in segments if s[0] != s[1]]
    while (node := next((n for n, ids in _incident(segments).items() if len(ids) == 2), None)) is not None:
        i, j = _incident(segments)[node]
        s, t = segments[i], segments[j]
        s = s if s[1] == node else (s[1], s[0], s[2][::-1])
        t = t if t[0] == node else (t[1], t[0], t[2][::-1])
        rest = [x for k, x in enumerate(segments) if k not in (i, j)]
        segments = rest + ([(s[0], t[1], np.vstack([s[2], t[2][1:]]))] if s[0] != t[1] else [])
    return segments


def _prune(segments: list, node_r: np.ndarray) -> list:
    """`segments` without spurs (see `SPUR_REACH`) and merged again, until none is left; never empty."""
    while True:
        degree = defaultdict(int, {n: len(ids) for n, ids in _incident(segments).items()})
        ends = [(i, (a, b) if degree[a] == 1 else (b, a), path) for i, (a, b, path) in enumerate(segments)
                if (degree[a] == 1) != (degree[b] == 1)]  # (index, (tip, base), path) of terminal segments
        spurs = {i for i, (tip, base), path in ends
                 if _length(path) + node_r[tip] < (1 + SPUR_REACH) * node_r[base]}
        if not spurs:
            return segments
        if len(spurs) == len(segments):
            spurs.discard(max(spurs, key=lambda i: _length(segments[i][2])))
        segments = _merge([s for i, s in enumerate(segments) if i not in spurs])


def _tree(segments: list, root: int) -> list:
    """Breadth-first walk from node `root`: (path, parent branch index, start node, end node) per branch;
    a segment that would close a loop (which a tree has not) is left out."""
    incident, visited, queue, out = _incident(segments), {root}, deque([(root, None)]), []
    while queue:
        node, parent = queue.popleft()
        for i in incident[node]:
            a, b, path = segments[i]
            a, b, path = (a, b, path) if a == node else (b, a, path[::-1])
            if b not in visited:  # else the segment came from there, or closes a loop
                visited.add(b)
                out.append((path, parent, a, b))
                queue.append((b, len(out) - 1))
    return out


def _length(path: np.ndarray) -> float:
    """Length [m] of a (k, 3) polyline [m]."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """(k', 3) [m] points at equal arc-length steps of at most `spacing` [m] along `path`, ends kept."""
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    path, s = path[np.r_[True, step > 0]], np.r_[0.0, np.cumsum(step[step > 0])]
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.column_stack([np.interp(t, s, path[:, k]) for k in range(3)])


def _smooth(path: np.ndarray, spacing: float, sigma: float) -> np.ndarray:
    """`path` resampled at `spacing` [m] and smoothed by a Gaussian of std `sigma` [m], ends pinned."""
    p = _resample(path, spacing)
    pad = min(len(p) - 1, int(np.ceil(4 * sigma / spacing)))
    if pad < 1:
        return p
    padded = np.vstack([2 * p[0] - p[pad:0:-1], p, 2 * p[-1] - p[-2:-pad - 2:-1]])
    out = gaussian_filter1d(padded, sigma / spacing, axis=0, mode="nearest")[pad:pad + len(p)]
    out[0], out[-1] = p[0], p[-1]
    return out


def _chord_shift(mesh: trimesh.Trimesh, points: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(n,) [m] offset along (n, 3) unit `axes` from (n, 3) `points` [m] to the middle of the lumen's
    chord through them (not finite where a ray misses the wall)."""
    origin, direction = np.vstack([points, points]), np.vstack([axes, -axes])
    hit, ray, _ = mesh.ray.intersects_location(origin, direction)
    depth = np.einsum("ij,ij->i", hit - origin[ray], direction[ray])
    first = np.full(len(origin), np.inf)
    np.minimum.at(first, ray[depth > 0], depth[depth > 0])
    with np.errstate(invalid="ignore"):
        return 0.5 * (first[:len(points)] - first[len(points):])


def _centre(mesh: trimesh.Trimesh, points: np.ndarray, tangents: np.ndarray, limit: float) -> np.ndarray:
    """(n, 3) [m] `points` moved in the planes normal to their (n, 3) `tangents` onto the lumen's middle.

    Chord midpoints along two perpendicular axes, twice (exact for a circular section); a point that
    would move more than `limit` [m] (a chord into another branch or a cap) stays.
    """
    if len(points) == 0:
        return points
    tangents = tangents / np.linalg.norm(tangents, axis=1, keepdims=True)
    first = np.cross(tangents, np.eye(3)[np.argmin(np.abs(tangents), axis=1)])
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    out = points.copy()
    for axis in (first, np.cross(tangents, first)) * 2:
        shift = _chord_shift(mesh, out, axis)
        move = np.abs(shift) <= limit  # False where not finite
        out[move] += shift[move, None] * axis[move]
    stay = np.linalg.norm(out - points, axis=1) > limit
    out[stay] = points[stay]
    return out


def _regrow(mesh: trimesh.Trimesh, path: np.ndarray, pitch: float) -> tuple[np.ndarray, float]:
    """`path` (k, 3) [m], centred, spaced at `pitch` [m] and ending at a free end, regrown to the wall.

    Cut back (see `END_PLATEAU`), then tracked on a pitch at a time along its tangent, each new point
    centred, until the wall is within a step, and ended on the wall. Returns the path and the length
    [m] of the part regrown.
    """
    d = _distance(mesh, path)
    behind = (np.arange(len(d)) - np.round(END_TRIM * d / pitch).astype(int)).clip(0)
    ok = np.flatnonzero((d >= END_PLATEAU * d[behind]) & (d >= 0.5 * np.maximum.accumulate(d)))[:-1]
    points = list(path[:max(ok[-1] if len(ok) else 1, 1) + 1])  # not the free end: it was not centred
    kept = len(points)
    for _ in range(int(np.ceil(mesh.scale / pitch))):
        direction = points[-1] - points[max(-3, -len(points))]
        direction /= np.linalg.norm(direction)
        depth = (mesh.ray.intersects_location(points[-1][None], direction[None])[0] - points[-1]) @ direction
        if not np.any(depth > 0):
            break
        if (wall := depth[depth > 0].min()) <= 1.5 * pitch:
            points.append(points[-1] + wall * direction)
            break
        points.append(_centre(mesh, (points[-1] + pitch * direction)[None], direction[None], 0.5 * pitch)[0])
    return np.array(points), _length(np.array(points[kept - 1:]))


def _finish(mesh: trimesh.Trimesh, path: np.ndarray, pitch: float, free_start: bool,
            free_end: bool) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) points [m] and (n,) radii [m] of a branch from its raw (k, 3) path [m] (module docstring)."""
    fine = 0.25 * pitch
    p = _resample(_smooth(path, fine, SMOOTH_SIGMA * pitch), pitch)
    p[1:-1] = _centre(mesh, p[1:-1], np.gradient(p, axis=0)[1:-1], RECENTRE_SHIFT * pitch)
    grown = [0.0, 0.0]
    if free_end:
        p, grown[1] = _regrow(mesh, p, pitch)
    if free_start:
        p, grown[0] = _regrow(mesh, p[::-1], pitch)
        p = p[::-1]
    p = _smooth(p, fine, pitch)
    out = _resample(p, pitch)
    s = np.linspace(0.0, _length(p), len(out))
    radii = _distance(mesh, out)
    held = np.interp([grown[0], s[-1] - grown[1]], s, radii)  # the radius where each regrowth starts
    radii[s < grown[0]], radii[s > s[-1] - grown[1]] = held[0], held[1]
    return out, radii
