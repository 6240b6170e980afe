"""Periodic-cell finite-element homogenization of a fibre-reinforced rod section.

Model (small strain, linear elastic):

* Elastomer: isotropic solid, shear modulus ``mu``, bulk modulus ``kappa``, triquadratic hexahedra
  (skfem ``ElementHex2``, 3x3x3 Gauss points): quadratic elements do not lock in bending at
  nu = 0.445.
* Fibres: chains of two-node truss members (axial stiffness ``E_f*A_f`` only), or beam members
  that also carry shear, torsion and bending (``FiberPath.is_beam``; ``beam`` module: the node
  rotation is the ring's least-squares rigid rotation). Each fibre node is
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
from tentacle_sim.homogenization.solver import solve_spd  # used here; fe.solve_spd: its old home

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
        bending_stiffness: E_f I_f [N m^2]; 0 for a truss (then torsion and shear are 0 too).
        torsional_stiffness: G_f J_f [N m^2] of a beam fibre.
        shear_stiffness: k G_f A_f [N] of a beam fibre (Timoshenko).
    """

    points: np.ndarray
    axial_stiffness: float
    radius: float
    bending_stiffness: float = 0.0
    torsional_stiffness: float = 0.0
    shear_stiffness: float = 0.0

    @property
    def is_beam(self) -> bool:
        """True for a beam fibre (bending, torsion and shear), False for a truss."""
        return self.bending_stiffness > 0.0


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
        solver: Sparse solver used (``solver.SOLVERS``; the layered one with its iterations).
        ring_points: Most points on any fibre's bond rings.
        fields: With ``keep_fields``: the solved system (``basis``, ``K``, ``M``, ``P``,
            ``couplings``, ``Y``: unknowns per unit generalized strain), else None.
    """

    stiffness: np.ndarray
    n_dofs: int
    n_elements: int
    n_truss: int
    n_slip: int
    timings: dict = field(default_factory=dict)
    solver: str = ""
    ring_points: int = 0
    fields: dict | None = None


@dataclass(frozen=True)
class _FiberCoupling:
    """One fibre's part of the coupled system; its n nodes start n members (k -> k + 1), each
    with one row (truss: its elongation) or six (beam: elongation, then ``beam.SHEAR_ROWS``).

    Attributes:
        Bw: ``(n_rows, 3 N)`` sparse: generalized member elongation [m or rad] per unit solid
            fluctuation dof [m] (``N`` scalar nodes of the solid, before the periodic reduction).
        BE: ``(n_rows, 4)``: generalized member elongation per unit generalized strain.
        stiffness: ``(n_rows,)`` row stiffnesses [N/m or N m/rad]: E_f A_f / l, and for a beam
            S / l (shear), C / l (twist), B / l (bending).
        Bs: ``(n_rows, n_slip)`` sparse: generalized member elongation per unit slip [m].
        springs: ``(n_slip,)`` slip spring stiffnesses [N/m], three per slipping node (axial,
            two normal directions).
        ring_points: Points on each of this fibre's bond rings.
        n_members: Members (= nodes) of the fibre.
        node_average: ``(3 n, 3 N)`` sparse ring average of the solid fluctuation at each node
            (``_ring_average``).
        node_slip: ``(3 n, n_slip)`` sparse node translation per unit slip.
        points: ``(n + 1, 3)`` the fibre's unwrapped points [m].
        radius: Fibre radius a [m].
    """

    Bw: object
    BE: np.ndarray
    stiffness: np.ndarray
    Bs: object
    springs: np.ndarray
    ring_points: int
    n_members: int
    node_average: object = None
    node_slip: object = None
    points: np.ndarray | None = None
    radius: float = 0.0

    @property
    def n_slip(self) -> int:
        """Slip unknowns of the fibre."""
        return self.springs.size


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
               progress: Callable[[str], None] | None = None,
               keep_fields: bool = False) -> CellSolution:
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
        solver: "auto", "pardiso", "layered" or "superlu" (``solver.choose``).
        progress: Called with a stage name after each stage (for a progress bar).
        keep_fields: Keep the solved system in ``CellSolution.fields`` (``finite_strain``).

    Returns:
        The ``CellSolution``.
    """
    import time

    from tentacle_sim.homogenization.solver import choose

    method = choose(solver)
    timings = {}
    tic = time.perf_counter()
    note = progress or (lambda stage: None)
    basis, K, M = _assemble_solid(cell, mu, kappa, vector_basis=keep_fields)
    timings["assemble"] = time.perf_counter() - tic
    note("assembled solid")

    red, n_red, pinned, free = _periodic_dofs(cell, cell.mesh.doflocs, basis.N // 3)
    P = _periodic_projection(cell, cell.mesh.doflocs, basis.N, dofs=(red, n_red, free))
    mapping = cell.mesh._mapping()
    couplings = [_couple_fiber(fib, cell, basis, mapping, mu, kappa, ring_points, alpha)
                 for fib in fibers]
    timings["fibres"] = time.perf_counter() - tic - timings["assemble"]
    note("coupled fibres")

    A, C, KEE, n_truss, n_slip = _coupled_system(K, M, P, couplings)
    most_ring_points = max([c.ring_points for c in couplings], default=0)
    t1 = time.perf_counter()
    system = None
    if method == "layered":
        from tentacle_sim.homogenization import layered

        try:
            system = _layered_system(cell, K, red, n_red, pinned, couplings)
        except layered.NotLayered:  # not a mesh of identical layers (not one mesh_for builds)
            method = "superlu"
    if system is not None:
        if not keep_fields:  # the preconditioner has what it needs: free their memory
            K = P = couplings = basis = None
        unknowns = np.concatenate([free, 3 * n_red + np.arange(n_slip)])
        Y, info = layered.solve_layered(A, -np.asarray(C), system, unknowns)
        del system
        solver = (f"layered PCG ({info['iterations']} iterations, {info['rank']} fibre rows, "
                  f"{info['wavenumbers']} layer wavenumbers)")
        timings.update(preconditioner=info["setup_s"], iterations=info["iterate_s"])
        Kbeam = _section_stiffness(KEE, C, Y, cell.length, A)
    else:
        Y, solver = solve_spd(A, -np.asarray(C), method)
        Kbeam = _section_stiffness(KEE, C, Y, cell.length)
    timings["factorize_and_solve"] = time.perf_counter() - t1
    note("solved")
    timings["total"] = time.perf_counter() - tic
    fields = (dict(basis=basis, K=K, M=M, P=P, couplings=couplings, Y=Y) if keep_fields
              else None)
    return CellSolution(Kbeam, int(A.shape[0]), cell.n_elements, int(n_truss), int(n_slip),
                        timings, solver, most_ring_points, fields)


def _layered_system(cell: CellMesh, K, red: np.ndarray, n_red: int, pinned, couplings):
    """What ``layered.solve_layered`` needs: the solid, the periodic map and the unpinned fibre
    rows (``(r, 3 n_red + n_slip)``: solid fluctuation, then slips), their stiffnesses and the
    slip springs."""
    import scipy.sparse as sp

    from tentacle_sim.homogenization import layered

    nnode = red.size
    rows = np.arange(3 * nnode)
    P_np = sp.csr_matrix((np.ones(rows.size), (rows, 3 * red[rows // 3] + rows % 3)),
                         shape=(3 * nnode, 3 * n_red))
    if couplings:
        n_rows = sum(c.stiffness.size for c in couplings)
        U = sp.hstack([sp.vstack([c.Bw for c in couplings]) @ P_np,
                       _slip_matrix(couplings, n_rows)]).tocsr()
        D = np.concatenate([c.stiffness for c in couplings])
        springs = np.concatenate([c.springs for c in couplings])
    else:
        U, D, springs = sp.csr_matrix((0, 3 * n_red)), np.zeros(0), np.zeros(0)
    return layered.layered_system(cell, K, red, n_red, tuple(sorted(pinned)), U, D, springs)


class _VectorDofs:
    """What the fibre coupling reads of a vector Hex2 basis (``N`` and ``element_dofs``), from
    the scalar one: skfem's vector basis also tabulates its 81 functions' values and gradients at
    every quadrature point (1.7 GB on the default 61 deg cell), which only ``finite_strain``
    needs."""

    def __init__(self, scalar_basis):
        ed = scalar_basis.element_dofs  # (27, ne); vector dof 3 i + c at local row 3 k + c
        self.element_dofs = (3 * ed[:, None, :] + np.arange(3)[None, :, None]).reshape(
            3 * ed.shape[0], ed.shape[1])
        self.N = 3 * scalar_basis.N


def _assemble_solid(cell: CellMesh, mu: float, kappa: float, vector_basis: bool = True):
    """Elastomer stiffness and the macro displacement at the solid's dofs.

    Args:
        cell: Meshed cell.
        mu: Shear modulus [Pa].
        kappa: Bulk modulus [Pa].
        vector_basis: Return skfem's vector Hex2 basis (for ``finite_strain``); else only its
            dof numbering (``_VectorDofs``), a small fraction of its memory.

    Returns:
        ``(basis, K, M)``: the vector Hex2 basis (``basis.N`` = 3 N dofs, component c of scalar
        node i at 3 i + c), the ``(3 N, 3 N)`` sparse stiffness K [N/m] and the ``(3 N, 4)``
        macro field M [m per unit strain] (``macro_field`` at every dof).
    """
    from skfem import Basis, ElementHex2, ElementVector

    lam = kappa - 2.0 * mu / 3.0
    mesh = cell.mesh
    scalar = Basis(mesh, ElementHex2(), intorder=5)
    K = assemble_elasticity(scalar, mu, lam)
    basis = (Basis(mesh, ElementVector(ElementHex2()), intorder=5) if vector_basis
             else _VectorDofs(scalar))
    del scalar
    G = macro_field(mesh.doflocs)  # (3, 4, N)
    M = np.zeros((basis.N, 4))
    for c in range(3):
        M[c::3, :] = G[c].T
    return basis, K, M


def _periodic_nodes(cell: CellMesh, locs: np.ndarray, nnode: int):
    """Identify the scalar nodes on z = L with their images on z = 0.

    Args:
        cell: Meshed cell (radius and length set the matching tolerances).
        locs: ``(3, N)`` scalar node positions [m].
        nnode: N.

    Returns:
        ``(red, n_red, bottom)``: ``(N,)`` reduced node number of each node (a top node shares
        its image's), the number of reduced nodes, and the ``(N,)`` mask of the z = 0 nodes.
    """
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
    return red, uniq.size, bottom


def _rigid_pins(locs: np.ndarray, bottom: np.ndarray, red: np.ndarray) -> set:
    """Reduced dofs held at zero to remove the rigid modes of the fluctuation w.

    Translation is pinned at the bottom node nearest the axis, rotation about z by the y dof of
    the bottom node farthest along +x.

    Args:
        locs: ``(3, N)`` scalar node positions [m].
        bottom: ``(N,)`` mask of the z = 0 nodes.
        red: ``(N,)`` reduced node numbers (``_periodic_nodes``).

    Returns:
        The four pinned reduced dof numbers (3 * reduced node + component).
    """
    cand = np.nonzero(bottom)[0]
    a_node = cand[np.argmin(np.hypot(locs[0, cand], locs[1, cand]))]
    b_node = cand[np.argmax(locs[0, cand] - np.abs(locs[1, cand]))]
    return {3 * red[a_node] + c for c in range(3)} | {3 * red[b_node] + 1}


def _periodic_dofs(cell: CellMesh, locs: np.ndarray, nnode: int):
    """``(red, n_red, pinned, free)``: the reduced node of each node (``_periodic_nodes``), their
    count, the 4 pinned reduced dofs (``_rigid_pins``) and the ``(n_w,)`` sorted free ones."""
    red, nred_node, bottom = _periodic_nodes(cell, locs, nnode)
    pinned = _rigid_pins(locs, bottom, red)
    free = np.array(sorted(set(range(3 * nred_node)) - pinned))
    return red, nred_node, pinned, free


def _periodic_projection(cell: CellMesh, locs: np.ndarray, ndof: int, dofs=None):
    """Constraint matrix of the periodic, pinned fluctuation: w_full = P w.

    Args:
        cell: Meshed cell.
        locs: ``(3, N)`` scalar node positions [m].
        ndof: 3 N, the solid's vector dofs.
        dofs: ``(red, n_red, free)`` of ``_periodic_dofs`` where already known.

    Returns:
        ``(3 N, n_w)`` sparse 0/1 ``scipy.sparse.csr_matrix`` from the n_w free reduced dofs.
    """
    import scipy.sparse as sp

    if dofs is None:
        red, nred_node, _, free = _periodic_dofs(cell, locs, ndof // 3)
    else:
        red, nred_node, free = dofs
    col_of = -np.ones(3 * nred_node, dtype=int)
    col_of[free] = np.arange(free.size)
    rows = np.arange(ndof)
    cols = col_of[3 * red[rows // 3] + rows % 3]
    keep = cols >= 0
    return sp.csr_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(ndof, free.size))


def _couple_fiber(fib: FiberPath, cell: CellMesh, basis, mapping, mu: float, kappa: float,
                  ring_points: int, alpha: float) -> _FiberCoupling:
    """Truss members of one fibre, tied to the solid by bond rings and near-field slips.

    Args:
        fib: The fibre (n + 1 points, n nodes).
        cell: Meshed cell.
        basis: Vector Hex2 basis of the solid.
        mapping: The mesh's reference-to-physical mapping (``mesh._mapping()``).
        mu: Elastomer shear modulus [Pa].
        kappa: Elastomer bulk modulus [Pa].
        ring_points: Fewest points on a bond ring.
        alpha: Ring radius floor as a fraction of the local element size.

    Returns:
        The fibre's ``_FiberCoupling``.
    """
    pts = np.asarray(fib.points, dtype=float)
    n = pts.shape[0] - 1
    nodes = pts[:n]
    tang = _tangents(pts)
    n1, n2 = _normal_frame(nodes, tang)
    h_loc = _normal_element_size(cell, mapping, nodes, n1, n2)
    # the unresolved part of the elastomer annulus (a < r < alpha*h) as an analytic slip spring
    rho_eff = np.maximum(fib.radius, alpha * h_loc)
    n_ring = _ring_count(fib.radius, h_loc, ring_points)
    ring = _bond_rings(nodes, n1, n2, fib.radius, n_ring)
    Rw = _ring_average(cell, basis, ring)
    Gm = _ring_macro_field(ring, pts[n] - pts[0])
    te, length, Tm = _truss_members(pts)
    S, springs = _slip_springs(rho_eff, fib.radius, np.stack([tang, n1, n2], axis=1), length,
                               mu, kappa)
    Bw, Bs = Tm @ Rw, Tm @ S
    BE = np.einsum("ec,cje->ej", te, Gm[:, :, 1:] - Gm[:, :, :-1])
    stiffness = fib.axial_stiffness / length
    if fib.is_beam:
        Bw, BE, Bs, stiffness = _with_beam_rows(fib, cell, basis, ring, (n1, n2, tang), Gm,
                                                pts[n] - pts[0], te, length, Rw, S,
                                                (Bw, BE, Bs, stiffness))
    return _FiberCoupling(Bw=Bw, BE=BE, stiffness=stiffness, Bs=Bs, springs=springs,
                          ring_points=n_ring, n_members=n, node_average=Rw, node_slip=S,
                          points=pts, radius=fib.radius)


def _with_beam_rows(fib: FiberPath, cell: CellMesh, basis, ring: np.ndarray, frame, Gm,
                    period: np.ndarray, te: np.ndarray, length: np.ndarray, Rw, S, truss):
    """A truss coupling's rows with each member's five beam rows appended (``beam`` module).

    Args:
        fib: The (beam) fibre.
        cell: Meshed cell.
        basis: Vector Hex2 basis of the solid.
        ring: ``(n, n_ring, 3)`` unwrapped ring points [m].
        frame: ``(n1, n2, t)``, each ``(n, 3)``: the nodes' normal frame and tangents.
        Gm: ``(3, 4, n + 1)`` ring average of the macro field (``_ring_macro_field``).
        period: ``(3,)`` offset [m] of the fibre's last point from its first.
        te: ``(n, 3)`` unit member directions.
        length: ``(n,)`` member lengths [m].
        Rw: ``(3 n, 3 N)`` ring-average operator (``_ring_average``).
        S: ``(3 n, n_slip)`` node translation per unit slip (``_slip_springs``).
        truss: ``(Bw, BE, Bs, stiffness)`` of the axial rows.

    Returns:
        ``(Bw, BE, Bs, stiffness)`` with 6 n rows: the n axial ones, then 5 per member.
    """
    import scipy.sparse as sp
    from skfem import ElementHex2

    from tentacle_sim.homogenization import beam

    n, n_ring = ring.shape[:2]
    n1, n2, tang = frame
    W = beam.ring_rotation_weights(n1, n2, tang, fib.radius, n_ring)
    rc, rX = cell.locate(_wrap_z(ring.reshape(-1, 3), cell.length))
    elem = ElementHex2()
    phi = np.array([elem.lbasis(rX, k)[0] for k in range(27)])
    Tw = beam.ring_rotation_operator(phi, _scalar_element_dofs(basis, rc), W, basis.N)
    ring_all = np.concatenate([ring, (ring[0] + period)[None]], axis=0)
    macro = macro_field(ring_all.reshape(-1, 3).T).reshape(3, 4, n + 1, n_ring)
    Tm_ = beam.ring_rotation_macro(macro, W)  # (3, 4, n + 1)
    Tu, Tt = beam.beam_rows(te, length, n, wrap=True)
    Tu_open, Tt_open = beam.beam_rows(te, length, n + 1, wrap=False)
    as_rows = lambda g: g.transpose(2, 0, 1).reshape(3 * (n + 1), 4)  # noqa: E731
    BE_beam = Tu_open @ as_rows(Gm) + Tt_open @ as_rows(Tm_)
    k_rows = np.array([fib.shear_stiffness, fib.shear_stiffness, fib.torsional_stiffness,
                       fib.bending_stiffness, fib.bending_stiffness])
    Bw, BE, Bs, stiffness = truss
    return (sp.vstack([Bw, Tu @ Rw + Tt @ Tw]).tocsr(), np.vstack([BE, BE_beam]),
            sp.vstack([Bs, Tu @ S]).tocsr(),
            np.concatenate([stiffness, (k_rows[None, :] / length[:, None]).ravel()]))


def _wrap_z(points: np.ndarray, length: float) -> np.ndarray:
    """``(3, npts)`` copy of ``(npts, 3)`` points [m] with z taken modulo the cell length [m]."""
    wrapped = points.T.copy()
    wrapped[2] = np.mod(wrapped[2], length)
    return wrapped


def _normal_element_size(cell: CellMesh, mapping, nodes: np.ndarray, n1: np.ndarray,
                         n2: np.ndarray) -> np.ndarray:
    """Local element size [m] in each fibre node's normal plane, from the mapping's Jacobian.

    Args:
        cell: Meshed cell.
        mapping: The mesh's reference-to-physical mapping.
        nodes: ``(n, 3)`` unwrapped node positions [m].
        n1: ``(n, 3)`` first unit normal of each node.
        n2: ``(n, 3)`` second unit normal of each node.

    Returns:
        ``(n,)`` geometric mean of the element's extents along n1 and n2 [m].
    """
    cells, X = cell.locate(_wrap_z(nodes, cell.length))
    invDF = mapping.invDF(X[:, :, None], tind=cells)[:, :, :, 0]  # (3, 3, n)
    h1 = 1.0 / np.linalg.norm(np.einsum("ijn,nj->ni", invDF, n1), axis=1)
    h2 = 1.0 / np.linalg.norm(np.einsum("ijn,nj->ni", invDF, n2), axis=1)
    return np.sqrt(h1 * h2)


def _ring_count(radius: float, h_loc: np.ndarray, ring_points: int) -> int:
    """Points on each bond ring of a fibre: no farther apart than a third of the smallest local
    element (sparser points act as separate line loads, whose log-singular compliance grows
    without bound under refinement), and at least ``ring_points``.

    Args:
        radius: Fibre radius a [m].
        h_loc: ``(n,)`` local element sizes [m] (``_normal_element_size``).
        ring_points: Fewest points.
    """
    return max(ring_points, int(math.ceil(2.0 * math.pi * radius / (h_loc.min() / 3.0))))


def _bond_rings(nodes: np.ndarray, n1: np.ndarray, n2: np.ndarray, radius: float,
                n_ring: int) -> np.ndarray:
    """Bond ring points at the true fibre radius around every node, in its normal plane.

    Args:
        nodes: ``(n, 3)`` unwrapped node positions [m].
        n1: ``(n, 3)`` first unit normal of each node.
        n2: ``(n, 3)`` second unit normal of each node.
        radius: Fibre radius a [m].
        n_ring: Points per ring.

    Returns:
        ``(n, n_ring, 3)`` unwrapped ring point positions [m].
    """
    rho = np.full(nodes.shape[0], radius)
    psi = 2.0 * math.pi * np.arange(n_ring) / n_ring
    return (nodes[:, None, :] + rho[:, None, None] * (
        np.cos(psi)[None, :, None] * n1[:, None, :] + np.sin(psi)[None, :, None] * n2[:, None, :]))


def _ring_average(cell: CellMesh, basis, ring: np.ndarray):
    """Operator of the ring average of the solid fluctuation at each fibre node.

    Args:
        cell: Meshed cell.
        basis: Vector Hex2 basis of the solid (3 N dofs).
        ring: ``(n, n_ring, 3)`` unwrapped ring points [m] (``_bond_rings``).

    Returns:
        ``(3 n, 3 N)`` sparse Rw: row 3 k + c is component c [m] of node k's ring average per
        unit solid dof [m].
    """
    import scipy.sparse as sp
    from skfem import ElementHex2

    n, n_ring = ring.shape[:2]
    elem = ElementHex2()
    rc, rX = cell.locate(_wrap_z(ring.reshape(-1, 3), cell.length))
    phi = np.array([elem.lbasis(rX, k)[0] for k in range(27)])  # (27, npts)
    scalar_dofs = _scalar_element_dofs(basis, rc)  # (27, npts)
    node_of_pt = np.repeat(np.arange(n), n_ring)
    r_rows = (3 * node_of_pt[None, :, None] + np.arange(3)[None, None, :])
    r_rows = np.broadcast_to(r_rows, (27, node_of_pt.size, 3))
    r_cols = 3 * scalar_dofs[:, :, None] + np.arange(3)[None, None, :]
    r_vals = np.broadcast_to(phi[:, :, None] / n_ring, r_cols.shape)
    return sp.csr_matrix((r_vals.ravel(), (r_rows.ravel(), r_cols.ravel())),
                         shape=(3 * n, basis.N))


def _ring_macro_field(ring: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Ring average of the macro displacement at each node and at the end node (the periodic
    image of node 0), from the unwrapped ring points.

    Args:
        ring: ``(n, n_ring, 3)`` unwrapped ring points [m].
        period: ``(3,)`` offset [m] of the fibre's last point from its first.

    Returns:
        ``(3, 4, n + 1)`` displacement [m] per unit generalized strain.
    """
    n, n_ring = ring.shape[:2]
    ring_end = ring[0] + period[None, :]
    ring_all = np.concatenate([ring, ring_end[None]], axis=0)  # (n+1, rp, 3)
    return macro_field(ring_all.reshape(-1, 3).T).reshape(3, 4, n + 1, n_ring).mean(axis=3)


def _member_ends(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and end node ``(n,)`` of each member k -> k + 1 of a closed chain of n nodes."""
    k0 = np.arange(n)
    return k0, (k0 + 1) % n


def _truss_members(pts: np.ndarray):
    """Truss members between consecutive fibre points.

    Args:
        pts: ``(n + 1, 3)`` unwrapped fibre points [m].

    Returns:
        ``(te, length, Tm)``: ``(n, 3)`` unit member directions, ``(n,)`` member lengths [m]
        and the ``(n, 3 n)`` sparse elongation operator Tm (node displacements [m] to member
        elongations [m]).
    """
    import scipy.sparse as sp

    chord = pts[1:] - pts[:-1]
    length = np.linalg.norm(chord, axis=1)
    te = chord / length[:, None]
    n = te.shape[0]
    k0, k1 = _member_ends(n)
    e_idx = np.arange(n)
    rr = np.concatenate([np.repeat(e_idx, 3), np.repeat(e_idx, 3)])
    cc = np.concatenate([(3 * k1[:, None] + np.arange(3)).ravel(),
                         (3 * k0[:, None] + np.arange(3)).ravel()])
    vv = np.concatenate([te.ravel(), -te.ravel()])
    return te, length, sp.csr_matrix((vv, (rr, cc)), shape=(n, 3 * n))


def _slip_springs(rho_eff: np.ndarray, radius: float, dirs: np.ndarray, length: np.ndarray,
                  mu: float, kappa: float):
    """Near-field slips of a fibre's nodes where the bond ring is finer than the mesh.

    A node slips (along its tangent and its two normals) where ``rho_eff`` exceeds the fibre
    radius: the elastomer annulus a < r < rho_eff as springs in series with the ring tie.

    Args:
        rho_eff: ``(n,)`` resolved radius max(a, alpha*h) [m] at each node.
        radius: Fibre radius a [m].
        dirs: ``(n, 3, 3)`` slip directions of each node (tangent, n1, n2).
        length: ``(n,)`` member lengths [m] (member k runs from node k to k + 1).
        mu: Elastomer shear modulus [Pa].
        kappa: Elastomer bulk modulus [Pa].

    Returns:
        ``(S, springs)``: the ``(3 n, 3 n_slip_nodes)`` sparse node translation [m] per unit
        slip [m] and the ``(3 n_slip_nodes,)`` spring stiffnesses [N/m].
    """
    import scipy.sparse as sp

    n = dirs.shape[0]
    has_slip = rho_eff > radius * (1.0 + 1e-9)
    nodes = np.nonzero(has_slip)[0]
    slip = 3 * np.arange(nodes.size)[:, None, None] + np.arange(3)[None, :, None]  # (m, q, c)
    rows = 3 * nodes[:, None, None] + np.arange(3)[None, None, :]
    shape = (nodes.size, 3, 3)
    S = sp.csr_matrix((dirs[nodes].ravel(), (np.broadcast_to(rows, shape).ravel(),
                                             np.broadcast_to(slip, shape).ravel())),
                      shape=(3 * n, 3 * nodes.size))
    trib = 0.5 * (length + np.roll(length, 1))
    comp = _annulus_compliance(np.log(rho_eff[has_slip] / radius), mu, kappa)
    return S, (trib[has_slip][:, None] / comp).ravel()


def _annulus_compliance(logr: np.ndarray, mu: float, kappa: float) -> np.ndarray:
    """Compliance of the unresolved elastomer annulus per unit fibre length.

    Args:
        logr: ``(m,)`` ln(rho_eff / a) of the slipping nodes.
        mu: Shear modulus [Pa].
        kappa: Bulk modulus [Pa].

    Returns:
        ``(m, 3)`` compliances [m^2/N] (slip per line load): axial (antiplane shear of the
        annulus, Cox 1952) and the two lateral ones (2D Kelvin).
    """
    nu = (3.0 * kappa - 2.0 * mu) / (2.0 * (3.0 * kappa + mu))
    c_axial = logr / (2.0 * math.pi * mu)  # antiplane shear of the annulus
    c_lateral = (3.0 - 4.0 * nu) * logr / (8.0 * math.pi * mu * (1.0 - nu))  # Kelvin, 2D
    return np.stack([c_axial, c_lateral, c_lateral], axis=1)


def _slip_matrix(couplings: list[_FiberCoupling], n_rows: int):
    """``(n_rows, n_slip)`` sparse Bs of all fibres: member elongation per unit slip [m]."""
    import scipy.sparse as sp

    blocks = [c.Bs for c in couplings]
    if not any(b.shape[1] for b in blocks):
        return sp.csr_matrix((n_rows, 0))
    return sp.block_diag(blocks, format="csr")


def _coupled_system(K, M, P, couplings: list[_FiberCoupling]):
    """Linear system of the fluctuation (and slips) under unit generalized strains.

    Args:
        K: ``(3 N, 3 N)`` sparse solid stiffness [N/m].
        M: ``(3 N, 4)`` macro field at the solid's dofs [m per unit strain].
        P: ``(3 N, n_w)`` sparse periodic constraint matrix (``_periodic_projection``).
        couplings: Every fibre's ``_FiberCoupling`` (may be empty).

    Returns:
        ``(A, C, KEE, n_truss, n_slip)``: the ``(n_u, n_u)`` sparse SPD matrix A of the
        unknowns u = (w, slips), the ``(n_u, 4)`` load coupling C (the unknowns solve
        A Y = -C), the ``(4, 4)`` energy KEE of the macro field alone, and the truss member
        and slip counts. A, C and KEE are of the whole cell (not per unit length).
    """
    import scipy.sparse as sp

    Kw = (P.T @ K @ P).tocsc()
    Cw = P.T @ (K @ M)
    KEE = M.T @ (K @ M)
    n_truss = sum(c.n_members for c in couplings)
    n_rows = sum(c.stiffness.size for c in couplings)
    ns = sum(c.n_slip for c in couplings)
    if not couplings:
        return Kw, Cw, KEE, n_truss, ns
    Bw = (sp.vstack([c.Bw for c in couplings]) @ P).tocsr()
    BE = np.vstack([c.BE for c in couplings])
    D = sp.diags(np.concatenate([c.stiffness for c in couplings]))
    Bs = _slip_matrix(couplings, n_rows)
    S = sp.diags(np.concatenate([c.springs for c in couplings])) if ns else sp.csr_matrix((0, 0))
    if ns:
        A = sp.bmat([[Kw + Bw.T @ D @ Bw, Bw.T @ D @ Bs],
                     [Bs.T @ D @ Bw, Bs.T @ D @ Bs + S]]).tocsc()
    else:  # the same entries without bmat's copy of the whole matrix
        A = (Kw + Bw.T @ D @ Bw).tocsc()
    del Kw
    C = np.vstack([Cw + Bw.T @ (D @ BE), Bs.T @ (D @ BE)])
    KEE = KEE + BE.T @ (D @ BE)
    return A, C, KEE, n_truss, ns


def _section_stiffness(KEE: np.ndarray, C: np.ndarray, Y: np.ndarray, length: float,
                       A=None) -> np.ndarray:
    """Section stiffness from the solved cell.

    Args:
        KEE: ``(4, 4)`` stiffness of the macro field alone over the whole cell (K times the
            cell length) [N m, N m^2, N m^3].
        C: ``(n_u, 4)`` load coupling of the unknowns.
        Y: ``(n_u, 4)`` unknowns under each unit generalized strain (A Y = -C).
        length: Cell length [m].
        A: The system matrix, for an iterative Y: then the energy of the field u = G E + w is
            used, KEE + C^T Y + Y^T C + Y^T A Y, which is stationary at the exact Y (its error
            is quadratic in Y's); a direct solve's Y gives KEE + C^T Y.

    Returns:
        ``(4, 4)`` symmetric K [N, N m, N m^2] per unit length, in the order of ``STRAIN_NAMES``.
    """
    if A is not None:
        CY = C.T @ Y
        Kbeam = (KEE + CY + CY.T + Y.T @ (A @ Y)) / length
        return 0.5 * (Kbeam + Kbeam.T)
    Kbeam = (KEE + C.T @ Y) / length
    return 0.5 * (Kbeam + Kbeam.T)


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
    n = 3 * scalar_basis.N
    per = (3 * nb) ** 2
    # one preallocated COO (32-bit indices where they fit), filled chunk by chunk in the order a
    # list of chunks concatenated would have: the same CSR matrix for half the peak memory
    index = np.int32 if n < 2**31 - 1 else np.int64
    rows = np.empty(ne * per, dtype=index)
    cols = np.empty(ne * per, dtype=index)
    vals = np.empty(ne * per)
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
        gd = gd.reshape(gd.shape[0], -1).astype(index)
        at = slice(start * per, (start + gd.shape[0]) * per)
        rows[at] = np.repeat(gd, 3 * nb, axis=1).ravel()
        cols[at] = np.tile(gd, (1, 3 * nb)).ravel()
        vals[at] = Ke.reshape(Ke.shape[0], -1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
