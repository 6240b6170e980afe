"""Structured, curved (triquadratic) hexahedral mesh of one periodic cell of a circular rod.

The cross-section is an O-grid: an inner square block and four outer blocks that blend the
square's edges into the circle with equal-angle spacing. The disc is extruded along z over the
cell length. Geometry is triquadratic (skfem ``MeshHex2``): every one of the 27 nodes of an
element sits on the exact smooth block map, so the circle is represented to O(h^3).

Points are located analytically (block inverse by Newton), not by a search, which makes the
fibre-coupling probes cheap and exact in the element's reference coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CellMesh", "build_cell_mesh", "MESH_LEVELS", "mesh_divisions"]

MESH_LEVELS: dict[str, int] = {"coarse": 4, "default": 12, "fine": 14, "finer": 16, "finest": 20}
"""Radial elements across the outer ring of the section (``n_r``) for each named level.

"default" (12) is the coarsest level whose prototype GJ (beam fibres) lies within 2 % of
level 16, the finest one 24 GiB of memory affords (docs/torsional_stiffness.md, section 2).

The fibres' near field lives in their normal plane, which at the paper's 85 deg is the (r, z)
plane: the radial count and the z layers (sized to match, see ``section``) are what converge GJ,
while the circumferential count barely matters there (``circumferential_divisions``).
"""

INNER_FRACTION = 0.5
"""Half-width of the inner square block as a fraction of the section radius."""


def mesh_divisions(level: str | int) -> int:
    """``n_r`` for a named mesh level or an explicit positive int."""
    if isinstance(level, (int, np.integer)) and not isinstance(level, bool):
        return int(level)
    return MESH_LEVELS[level]


def circumferential_divisions(n_r: int) -> int:
    """Elements per quarter circumference (``n_c``) that go with ``n_r`` radial ones."""
    return max(4, n_r // 2)


def _outer_map(t, eta, radius, half):
    """East outer block: (t radial in [0,1], eta tangential in [0,1]) -> (x, y)."""
    phi = (math.pi / 4.0) * (2.0 * eta - 1.0)
    s = 2.0 * eta - 1.0
    x = (1.0 - t) * half + t * radius * np.cos(phi)
    y = (1.0 - t) * half * s + t * radius * np.sin(phi)
    return x, y


_ROT = [np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) for a in
        (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)]


def _block_map(block, u, v, radius, half):
    """Logical (u, v) in [0,1]^2 of ``block`` (0 = inner, 1..4 = E, N, W, S) -> (x, y)."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    if block == 0:
        return -half + 2.0 * half * u, -half + 2.0 * half * v
    x, y = _outer_map(u, v, radius, half)
    rot = _ROT[block - 1]
    return rot[0, 0] * x + rot[0, 1] * y, rot[1, 0] * x + rot[1, 1] * y


@dataclass(frozen=True)
class CellMesh:
    """A meshed periodic cell and what is needed to locate points in it.

    Attributes:
        mesh: skfem ``MeshHex2`` (curved triquadratic geometry) [m].
        radius: Section radius [m].
        length: Cell length along z [m].
        n_c: Elements per quarter circumference (and per inner-square side).
        n_r: Radial elements in each outer block.
        n_z: Element layers along z.
        half: Half-width of the inner square [m].
        elem_index: ``(5, n_a, n_b, n_z)`` int array, element id of (block, i, j, k).
    """

    mesh: object
    radius: float
    length: float
    n_c: int
    n_r: int
    n_z: int
    half: float
    elem_index: np.ndarray

    @property
    def h_circumferential(self) -> float:
        """Element arc length at the outer surface [m]."""
        return 2.0 * math.pi * self.radius / (4 * self.n_c)

    @property
    def h_z(self) -> float:
        """Element length along z [m]."""
        return self.length / self.n_z

    @property
    def h_radial_outer(self) -> float:
        """Radial element size in the outer blocks (at the block's middle) [m]."""
        return (self.radius - self.half) / self.n_r

    @property
    def n_elements(self) -> int:
        return int(self.mesh.t.shape[1])

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element ids and reference coordinates of points inside the cell.

        Args:
            points: ``(3, npts)`` coordinates [m]; z must lie in [0, length], (x, y) in the disc.

        Returns:
            ``(cells, X)``: ``(npts,)`` element ids and ``(3, npts)`` reference coordinates in
            [0, 1]^3 of each point in its element (of the exact block map; the curved element
            interpolates that map to O(h^3)).
        """
        x, y, z = (np.asarray(c, dtype=float) for c in points)
        npts = x.size
        block = np.zeros(npts, dtype=int)
        u = np.zeros(npts)
        v = np.zeros(npts)
        inner = (np.abs(x) <= self.half) & (np.abs(y) <= self.half)
        u[inner] = (x[inner] + self.half) / (2 * self.half)
        v[inner] = (y[inner] + self.half) / (2 * self.half)
        ang = np.arctan2(y, x)
        sector = (np.floor((ang + math.pi / 4) / (math.pi / 2)).astype(int) % 4) + 1
        outer = ~inner
        block[inner] = 0
        block[outer] = sector[outer]
        for b in range(1, 5):
            sel = outer & (block == b)
            if not np.any(sel):
                continue
            rot = _ROT[b - 1]
            # rotate back into the east block
            xe = rot[0, 0] * x[sel] + rot[1, 0] * y[sel]
            ye = rot[0, 1] * x[sel] + rot[1, 1] * y[sel]
            rr = np.hypot(xe, ye)
            eta = np.clip(np.arctan2(ye, xe) / (math.pi / 2) + 0.5, 0.0, 1.0)
            t = np.clip((rr - self.half) / (self.radius - self.half), 0.0, 1.0)
            for _ in range(30):
                fx, fy = _outer_map(t, eta, self.radius, self.half)
                phi = (math.pi / 4) * (2 * eta - 1)
                s = 2 * eta - 1
                dxdt = -self.half + self.radius * np.cos(phi)
                dydt = -self.half * s + self.radius * np.sin(phi)
                dxde = -t * self.radius * np.sin(phi) * math.pi / 2
                dyde = (1 - t) * self.half * 2 + t * self.radius * np.cos(phi) * math.pi / 2
                det = dxdt * dyde - dxde * dydt
                rx, ry = xe - fx, ye - fy
                dt_ = (dyde * rx - dxde * ry) / det
                de_ = (-dydt * rx + dxdt * ry) / det
                t = np.clip(t + dt_, 0.0, 1.0)
                eta = np.clip(eta + de_, 0.0, 1.0)
                if np.max(np.abs(dt_) + np.abs(de_)) < 1e-13:
                    break
            u[sel] = t
            v[sel] = eta
        na = np.where(block == 0, self.n_c, self.n_r)
        nb = self.n_c
        zz = np.clip(z / self.length, 0.0, 1.0)
        gu, gv, gz = u * na, v * nb, zz * self.n_z
        i = np.minimum(np.floor(gu).astype(int), na - 1)
        j = np.minimum(np.floor(gv).astype(int), nb - 1)
        k = np.minimum(np.floor(gz).astype(int), self.n_z - 1)
        cells = self.elem_index[block, i, j, k]
        X = np.vstack([gu - i, gv - j, gz - k])
        return cells, X


def build_cell_mesh(radius: float, length: float, n_c: int, n_z: int,
                    n_r: int | None = None) -> CellMesh:
    """Mesh a cylinder of ``radius`` and ``length`` [m] (z from 0 to length).

    Args:
        radius: Section radius [m].
        length: Cell length along z [m].
        n_c: Elements per quarter circumference (and per inner-square side), >= 2.
        n_z: Element layers along z, >= 1.
        n_r: Radial elements in each outer block; default ``max(2, n_c // 2 + 1)``.
    """
    from skfem import MeshHex1, MeshHex2
    from skfem.assembly import Dofs
    from skfem.element import ElementHex1, ElementHex2

    if n_r is None:
        n_r = max(2, n_c // 2 + 1)
    half = INNER_FRACTION * radius
    # 2D nodes of each block on its logical grid, then merge duplicates on block interfaces
    blocks = [(0, n_c, n_c)] + [(b, n_r, n_c) for b in range(1, 5)]
    xy, node_ids = [], []
    offset = 0
    for b, na, nb in blocks:
        uu, vv = np.meshgrid(np.linspace(0, 1, na + 1), np.linspace(0, 1, nb + 1), indexing="ij")
        bx, by = _block_map(b, uu, vv, radius, half)
        xy.append(np.stack([bx.ravel(), by.ravel()]))
        node_ids.append(offset + np.arange((na + 1) * (nb + 1)).reshape(na + 1, nb + 1))
        offset += (na + 1) * (nb + 1)
    xy = np.hstack(xy)
    key = np.round(xy / radius * 1e9).astype(np.int64)
    _, first, inverse = np.unique(key.T, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    p2 = xy[:, first]
    n2 = p2.shape[1]
    zs = np.linspace(0.0, length, n_z + 1)
    p = np.vstack([np.tile(p2, n_z + 1), np.repeat(zs, n2)])
    # hexes: vertex v gets the node at logical offset ElementHex1.doflocs[v]
    offs = ElementHex1.doflocs.astype(int)
    elem_index = -np.ones((5, max(n_c, n_r), n_c, n_z), dtype=int)
    cols, logical = [], []
    e = 0
    for (b, na, nb), ids in zip(blocks, node_ids):
        for i in range(na):
            for j in range(nb):
                for k in range(n_z):
                    cols.append([inverse[ids[i + o[0], j + o[1]]] + n2 * (k + o[2]) for o in offs])
                    logical.append((b, i, j, k, na, nb))
                    elem_index[b, i, j, k] = e
                    e += 1
    t = np.ascontiguousarray(np.array(cols, dtype=np.int64).T)  # skfem warns about the copy otherwise
    m1 = MeshHex1(np.ascontiguousarray(p), t)
    if not np.array_equal(m1.t, t):
        raise RuntimeError("skfem reordered hexahedron vertices; mesh builder needs updating")
    # triquadratic nodes on the exact block map
    dofs = Dofs(m1, ElementHex2())
    ref = ElementHex2.doflocs  # (27, 3)
    doflocs = np.zeros((3, dofs.N))
    logical = np.array(logical)
    for b in range(5):
        sel = np.nonzero(logical[:, 0] == b)[0]
        if sel.size == 0:
            continue
        i, j, k, na, nb = (logical[sel, c][None, :] for c in range(1, 6))
        u = (i + ref[:, [0]]) / na
        v = (j + ref[:, [1]]) / nb
        zz = (k + ref[:, [2]]) * (length / n_z)
        bx, by = _block_map(b, u, v, radius, half)
        ed = dofs.element_dofs[:, sel]
        doflocs[0, ed] = bx
        doflocs[1, ed] = by
        doflocs[2, ed] = zz
    m2 = MeshHex2(doflocs=np.ascontiguousarray(doflocs), t=t)
    return CellMesh(m2, float(radius), float(length), int(n_c), int(n_r), int(n_z), half,
                    elem_index)
