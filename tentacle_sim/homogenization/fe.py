"""Periodic-cell finite-element homogenization of a fibre-reinforced rod section.

Model (small strain, linear elastic):

* Elastomer: isotropic solid, shear modulus ``mu``, bulk modulus ``kappa``, triquadratic hexahedra
  (skfem ``ElementHex2``, 3x3x3 Gauss points): quadratic elements do not lock in bending at
  nu = 0.445.
* Fibres: chains of two-node truss members (axial stiffness ``E_f*A_f`` only). Each truss node is
  bonded to the solid over the fibre's circumference: its displacement is the average of the solid
  displacement over a ring of points at the fibre radius around its axis, in the fibre's normal
  plane. The ring's points are no farther apart than a third of the local element (and at least
  ``ring_points``), so the tie acts as a uniform traction over the fibre surface; with a fixed
  count, refining below the point spacing resolves each point's line load and its log-singular
  compliance, and the coupling softens without limit (the slow GJ drift of METHOD_VERSION 1).
* Unresolved near field: where ``alpha*h`` exceeds the fibre radius ``a = d/2`` (``h`` = element
  size in the fibre's normal plane), the mesh cannot represent the elastomer annulus
  ``a < r < rho = alpha*h``; it is put back analytically as slip springs in series with the ring
  tie (axial shear lag ``2*pi*mu / ln(rho/a)`` per unit fibre length, Cox 1952, and the 2D Kelvin
  lateral analogue; the same device as Peaceman's well radius). Once ``alpha*h <= a`` the springs
  disappear. The ring itself is always at the true radius ``a``.
* Kinematic loading of a periodic cell (length = whole helix periods): u = G(x) E + w(x) with the
  macro field G E for generalized strains E = (axial strain, curvature about x, curvature about
  y, twist rate) and a fluctuation w periodic in z. Minimizing the energy over w (and the slips)
  gives the 4x4 section stiffness matrix K: energy per length = E^T K E / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from tentacle_sim.homogenization.mesh import CellMesh

__all__ = [
    "FiberPath", "CellSolution", "macro_field", "solve_cell", "assemble_elasticity", "STRAIN_NAMES",
]

STRAIN_NAMES = ("axial", "curvature_x", "curvature_y", "twist")
"""Order of the generalized strains in the 4x4 stiffness matrix."""


def macro_field(points: np.ndarray) -> np.ndarray:
    """Displacement of unit generalized strains at ``points``.

    Args:
        points: ``(3, npts)`` coordinates [m].

    Returns:
        ``(3, 4, npts)``: column j is the displacement [m] of unit strain j (axial strain [-],
        curvature about x [1/m], curvature about y [1/m], twist rate [rad/m]).
    """
    x, y, z = points
    zero = np.zeros_like(x)
    return np.array([
        [zero, zero, 0.5 * z * z, -y * z],
        [zero, -0.5 * z * z, zero, x * z],
        [z, y * z, -x * z, zero],
    ])


@dataclass(frozen=True)
class FiberPath:
    """One fibre in the periodic cell, as a polyline.

    Attributes:
        points: ``(n + 1, 3)`` unwrapped node positions [m] along the fibre over one period; the
            last point is the periodic image of the first (same (x, y), z differing by a whole
            number of cell lengths, possibly zero for a closed ring).
        axial_stiffness: E_f * A_f [N].
        radius: Fibre radius a = d/2 [m].
    """

    points: np.ndarray
    axial_stiffness: float
    radius: float


@dataclass(frozen=True)
class CellSolution:
    """Section stiffness of a periodic cell.

    Attributes:
        stiffness: ``(4, 4)`` matrix K [N, N m, N m^2] in the order of ``STRAIN_NAMES``.
        n_dofs: Unknowns solved for (periodic fluctuation + slips).
        n_elements: Solid elements.
        n_truss: Truss members.
        n_slip: Truss nodes with an analytic near-field slip spring.
        timings: Seconds spent per stage.
        solver: Sparse direct solver used.
        ring_points: Most points on any fibre's bond rings.
    """

    stiffness: np.ndarray
    n_dofs: int
    n_elements: int
    n_truss: int
    n_slip: int
    timings: dict = field(default_factory=dict)
    solver: str = ""
    ring_points: int = 0


def _tangents(points: np.ndarray) -> np.ndarray:
    """Unit tangents at the n nodes of a periodic polyline with n + 1 points."""
    d = np.diff(points, axis=0)
    prev = np.roll(d, 1, axis=0)
    t = d / np.linalg.norm(d, axis=1, keepdims=True) + prev / np.linalg.norm(prev, axis=1,
                                                                               keepdims=True)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def _normal_frame(points: np.ndarray, tangents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning each node's normal plane (radial first where defined)."""
    radial = np.zeros_like(points)
    radial[:, :2] = points[:, :2]
    radial -= np.sum(radial * tangents, axis=1, keepdims=True) * tangents
    nrm = np.linalg.norm(radial, axis=1, keepdims=True)
    fallback = np.cross(tangents, np.array([1.0, 0.0, 0.0]))
    bad = nrm[:, 0] < 1e-12
    radial[bad] = fallback[bad]
    nrm[bad] = np.linalg.norm(fallback[bad], axis=1, keepdims=True)
    n1 = radial / nrm
    n2 = np.cross(tangents, n1)
    return n1, n2


def solve_cell(cell: CellMesh, mu: float, kappa: float, fibers: list[FiberPath], *,
               ring_points: int = 8, alpha: float = 0.25, solver: str = "auto",
               progress: Callable[[str], None] | None = None) -> CellSolution:
    """Section stiffness of one periodic cell by kinematic loading.

    Args:
        cell: Meshed cell (``build_cell_mesh``).
        mu: Elastomer shear modulus [Pa].
        kappa: Elastomer bulk modulus [Pa].
        fibers: Fibres in the cell (may be empty).
        ring_points: Fewest points on each bond ring; more where the local element is smaller
            than three times the spacing of ``ring_points`` points (``CellSolution.ring_points``
            reports the most used).
        alpha: Ring radius floor as a fraction of the local element size (see module doc).
        solver: "auto", "pardiso" or "superlu" (see ``solve_spd``).
        progress: Called with a stage name after each stage (for a progress bar).

    Returns:
        The ``CellSolution``.
    """
    import time

    import scipy.sparse as sp
    from skfem import Basis, ElementHex2, ElementVector

    timings = {}
    tic = time.perf_counter()
    note = progress or (lambda stage: None)
    lam = kappa - 2.0 * mu / 3.0

    mesh = cell.mesh
    basis = Basis(mesh, ElementVector(ElementHex2()), intorder=5)
    K = assemble_elasticity(Basis(mesh, ElementHex2(), intorder=5), mu, lam)
    ndof = basis.N
    nnode = ndof // 3
    locs = mesh.doflocs  # scalar dof positions (3, nnode)
    G = macro_field(locs)  # (3, 4, nnode)
    M = np.zeros((ndof, 4))
    for c in range(3):
        M[c::3, :] = G[c].T
    timings["assemble"] = time.perf_counter() - tic
    note("assembled solid")

    # periodic identification of scalar nodes: z = L -> z = 0
    tol = 1e-9 * cell.radius
    L = cell.length
    key = np.round(locs[:2] / tol).astype(np.int64)
    top = np.abs(locs[2] - L) < 1e-9 * L
    bottom = np.abs(locs[2]) < 1e-9 * L
    master = np.arange(nnode)
    bkeys = {tuple(k): i for i, k in zip(np.nonzero(bottom)[0], key[:, bottom].T)}
    for i in np.nonzero(top)[0]:
        master[i] = bkeys[tuple(key[:, i])]
    uniq, red = np.unique(master, return_inverse=True)
    nred_node = uniq.size
    # pin rigid modes of w: translation at the node nearest the axis, rotation about z at the
    # bottom node farthest along +x
    cand = np.nonzero(bottom)[0]
    a_node = cand[np.argmin(np.hypot(locs[0, cand], locs[1, cand]))]
    b_node = cand[np.argmax(locs[0, cand] - np.abs(locs[1, cand]))]
    pinned = {3 * red[a_node] + c for c in range(3)} | {3 * red[b_node] + 1}
    free = np.array(sorted(set(range(3 * nred_node)) - pinned))
    col_of = -np.ones(3 * nred_node, dtype=int)
    col_of[free] = np.arange(free.size)
    rows = np.arange(ndof)
    cols = col_of[3 * red[rows // 3] + rows % 3]
    keep = cols >= 0
    P = sp.csr_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(ndof, free.size))
    nw = free.size

    # fibres
    elem = ElementHex2()
    T_rows, T_cols, T_vals = [], [], []  # truss strain operators
    bw_blocks, be_rows, bs_entries, d_vals, spring = [], [], [], [], []
    n_slip_total = 0
    seg_offset = 0
    most_ring_points = 0
    mapping = mesh._mapping()
    for fib in fibers:
        pts = np.asarray(fib.points, dtype=float)
        n = pts.shape[0] - 1
        nodes = pts[:n]
        tang = _tangents(pts)
        n1, n2 = _normal_frame(nodes, tang)
        # local element size in the normal plane, from the mapping's Jacobian
        wrapped = nodes.copy()
        wrapped[:, 2] = np.mod(wrapped[:, 2], L)
        cells, X = cell.locate(wrapped.T)
        invDF = mapping.invDF(X[:, :, None], tind=cells)[:, :, :, 0]  # (3, 3, n)
        h1 = 1.0 / np.linalg.norm(np.einsum("ijn,nj->ni", invDF, n1), axis=1)
        h2 = 1.0 / np.linalg.norm(np.einsum("ijn,nj->ni", invDF, n2), axis=1)
        h_loc = np.sqrt(h1 * h2)
        # bond ring at the true fibre radius; the unresolved part of the elastomer annulus
        # (a < r < alpha*h) as an analytic shear-lag slip spring
        rho_eff = np.maximum(fib.radius, alpha * h_loc)
        rho = np.full(n, fib.radius)
        # ring points around every node (n nodes + the unwrapped end node for the macro part)
        # ring points no farther apart than a third of the local element: sparser points act as
        # separate line loads, whose log-singular compliance grows without bound under refinement
        n_ring = max(ring_points, int(math.ceil(2.0 * math.pi * fib.radius / (h_loc.min() / 3.0))))
        most_ring_points = max(most_ring_points, n_ring)
        psi = 2.0 * math.pi * np.arange(n_ring) / n_ring
        ring = (nodes[:, None, :] + rho[:, None, None] * (
            np.cos(psi)[None, :, None] * n1[:, None, :] + np.sin(psi)[None, :, None] * n2[:, None, :]))
        ring_w = ring.reshape(-1, 3).T.copy()
        ring_w[2] = np.mod(ring_w[2], L)
        rc, rX = cell.locate(ring_w)
        phi = np.array([elem.lbasis(rX, k)[0] for k in range(27)])  # (27, npts)
        scalar_dofs = _scalar_element_dofs(basis, rc)  # (27, npts)
        node_of_pt = np.repeat(np.arange(n), n_ring)
        # Rw: (3n x ndof) ring-average of the solid fluctuation
        r_rows = (3 * node_of_pt[None, :, None] + np.arange(3)[None, None, :])
        r_rows = np.broadcast_to(r_rows, (27, node_of_pt.size, 3))
        r_cols = 3 * scalar_dofs[:, :, None] + np.arange(3)[None, None, :]
        r_vals = np.broadcast_to(phi[:, :, None] / n_ring, r_cols.shape)
        Rw = sp.csr_matrix((r_vals.ravel(), (r_rows.ravel(), r_cols.ravel())), shape=(3 * n, ndof))
        # macro part at unwrapped ring points, end node = image of node 0
        ring_end = ring[0] + (pts[n] - pts[0])[None, :]
        ring_all = np.concatenate([ring, ring_end[None]], axis=0)  # (n+1, rp, 3)
        Gm = macro_field(ring_all.reshape(-1, 3).T).reshape(3, 4, n + 1, n_ring).mean(axis=3)
        # truss members k -> k+1
        chord = pts[1:] - pts[:-1]
        length = np.linalg.norm(chord, axis=1)
        te = chord / length[:, None]
        k0 = np.arange(n)
        k1 = (k0 + 1) % n
        e_idx = np.arange(n)
        rr = np.concatenate([np.repeat(e_idx, 3), np.repeat(e_idx, 3)])
        cc = np.concatenate([(3 * k1[:, None] + np.arange(3)).ravel(),
                             (3 * k0[:, None] + np.arange(3)).ravel()])
        vv = np.concatenate([te.ravel(), -te.ravel()])
        Tm = sp.csr_matrix((vv, (rr, cc)), shape=(n, 3 * n))
        bw_blocks.append(Tm @ Rw)
        be_rows.append(np.einsum("ec,cje->ej", te, Gm[:, :, 1:] - Gm[:, :, :-1]))
        d_vals.append(fib.axial_stiffness / length)
        # slips (axial along the node tangent, and in the two normal directions) where the
        # bond ring is finer than the mesh: the elastomer annulus a < r < rho_eff as springs
        has_slip = rho_eff > fib.radius * (1.0 + 1e-9)
        slip_id = -np.ones(n, dtype=int)
        slip_id[has_slip] = n_slip_total + 3 * np.arange(has_slip.sum())
        trib = 0.5 * (length + np.roll(length, 1))
        dirs = np.stack([tang, n1, n2], axis=1)  # (n, 3 slip dirs, 3)
        for e in range(n):
            for kk, sgn in ((k1[e], 1.0), (k0[e], -1.0)):
                if slip_id[kk] >= 0:
                    proj = dirs[kk] @ te[e]
                    for q in range(3):
                        bs_entries.append((seg_offset + e, slip_id[kk] + q, sgn * float(proj[q])))
        logr = np.log(rho_eff[has_slip] / fib.radius)
        nu = (3.0 * kappa - 2.0 * mu) / (2.0 * (3.0 * kappa + mu))
        c_axial = logr / (2.0 * math.pi * mu)  # antiplane shear of the annulus
        c_lateral = (3.0 - 4.0 * nu) * logr / (8.0 * math.pi * mu * (1.0 - nu))  # Kelvin, 2D
        comp = np.stack([c_axial, c_lateral, c_lateral], axis=1)
        spring.append((trib[has_slip][:, None] / comp).ravel())
        n_slip_total += 3 * int(has_slip.sum())
        seg_offset += n
    timings["fibres"] = time.perf_counter() - tic - timings["assemble"]
    note("coupled fibres")

    Kw = (P.T @ K @ P).tocsc()
    Cw = P.T @ (K @ M)
    KEE = M.T @ (K @ M)
    ns = n_slip_total
    if fibers:
        Bw = (sp.vstack(bw_blocks) @ P).tocsr()
        BE = np.vstack(be_rows)
        D = sp.diags(np.concatenate(d_vals))
        if bs_entries:
            e_, s_, v_ = zip(*bs_entries)
            Bs = sp.csr_matrix((v_, (e_, s_)), shape=(seg_offset, ns))
        else:
            Bs = sp.csr_matrix((seg_offset, 0))
        S = sp.diags(np.concatenate(spring)) if ns else sp.csr_matrix((0, 0))
        A = sp.bmat([[Kw + Bw.T @ D @ Bw, Bw.T @ D @ Bs],
                     [Bs.T @ D @ Bw, Bs.T @ D @ Bs + S]]).tocsc()
        C = np.vstack([Cw + Bw.T @ (D @ BE), Bs.T @ (D @ BE)])
        KEE = KEE + BE.T @ (D @ BE)
    else:
        A, C = Kw, Cw
    t1 = time.perf_counter()
    Y, solver = solve_spd(A, -np.asarray(C), solver)
    timings["factorize_and_solve"] = time.perf_counter() - t1
    note("solved")
    Kbeam = (KEE + C.T @ Y) / L
    Kbeam = 0.5 * (Kbeam + Kbeam.T)
    timings["total"] = time.perf_counter() - tic
    return CellSolution(Kbeam, int(A.shape[0]), cell.n_elements, int(seg_offset), int(ns),
                        timings, solver, most_ring_points)


def solve_spd(A, B: np.ndarray, method: str = "auto") -> tuple[np.ndarray, str]:
    """Solve A X = B for a sparse symmetric positive definite A; returns (X, solver name).

    ``method="auto"``: MKL PARDISO (nested-dissection ordering, supernodal Cholesky) where
    ``pypardiso`` is installed, many times faster than SuperLU on 3D cells (measured by
    scripts/bench_homogenization_solver.py); otherwise SuperLU with a minimum-degree ordering of
    A + A^T in symmetric mode. "pardiso" and "superlu" force one.
    """
    import scipy.sparse as sp

    if method not in ("auto", "pardiso", "superlu"):
        raise ValueError(f"unknown sparse solver {method!r}")
    pypardiso = None
    if method != "superlu":
        try:
            import pypardiso
        except (ImportError, OSError):  # no MKL wheel for this platform, or MKL fails to load
            if method == "pardiso":
                raise
    if pypardiso is not None:
        solver = pypardiso.PyPardisoSolver(mtype=2)  # real symmetric positive definite
        try:
            X = solver.solve(sp.triu(A, format="csr"), np.asfortranarray(B))
        finally:
            solver.free_memory(everything=True)
        return np.asarray(X).reshape(B.shape), "MKL PARDISO (pypardiso)"
    from scipy.sparse.linalg import splu

    lu = splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    return lu.solve(B), "SuperLU (MMD on A+A^T)"


def _scalar_element_dofs(basis, cells: np.ndarray) -> np.ndarray:
    """Scalar (node) numbers of the 27 local dofs of each cell of a vector Hex2 basis."""
    ed = basis.element_dofs  # (81, nelem), local order: dof k component c at row 3k + c
    return ed[0::3, :][:, cells] // 3


def assemble_elasticity(scalar_basis, mu: float, lam: float, chunk: int = 256):
    """Isotropic linear-elastic stiffness matrix for the vector field of a scalar H1 basis.

    Vectorized over elements with numpy (skfem's generic ``asm`` loops over the 81 x 81 local
    dof pairs of a triquadratic vector element in Python, which is ~50x slower here).

    Args:
        scalar_basis: skfem ``CellBasis`` of the scalar element (dofs 3*i + c are component c
            of scalar dof i, as skfem's ``ElementVector`` numbers them).
        mu: Shear modulus [Pa].
        lam: First Lame parameter [Pa].
        chunk: Elements per vectorized block (memory bound).

    Returns:
        ``scipy.sparse.csr_matrix`` of shape ``(3 N, 3 N)`` [N/m].
    """
    import scipy.sparse as sp

    nb = scalar_basis.Nbfun
    grads = np.array([scalar_basis.basis[k][0].grad for k in range(nb)])  # (nb, 3, ne, nq)
    dx = scalar_basis.dx  # (ne, nq)
    edofs = scalar_basis.element_dofs  # (nb, ne)
    ne = dx.shape[0]
    eye3 = np.eye(3)
    rows, cols, vals = [], [], []
    for start in range(0, ne, chunk):
        sl = slice(start, min(ne, start + chunk))
        g = grads[:, :, sl, :]
        w = dx[sl]
        gw = g * w[None, None]
        ab = np.einsum("akeq,bkeq->eab", gw, g, optimize=True)
        aibj = np.einsum("aieq,bjeq->eaibj", gw, g, optimize=True)
        Ke = (lam * aibj + mu * aibj.transpose(0, 3, 2, 1, 4)
              + mu * ab[:, :, None, :, None] * eye3[None, None, :, None, :])
        gd = 3 * edofs[:, sl].T[:, :, None] + np.arange(3)[None, None, :]  # (e, nb, 3)
        gd = gd.reshape(gd.shape[0], -1)
        rows.append(np.repeat(gd, 3 * nb, axis=1).ravel())
        cols.append(np.tile(gd, (1, 3 * nb)).ravel())
        vals.append(Ke.reshape(Ke.shape[0], -1).ravel())
    n = 3 * scalar_basis.N
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, n))
