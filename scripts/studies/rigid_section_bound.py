"""How much stiffer the prototype cell gets if each fibre section is also rigid in its own plane.

    OMP_NUM_THREADS=1 python scripts/studies/rigid_section_bound.py [--mesh coarse] [--penalty 1e2 1e4]

The beam tie (``fiber_model = "beam"``) makes each bond ring follow the fibre's translation
and rotation on average (its zeroth and first harmonics); the ring's other modes (ovalization
and higher) stay free, though a PLA fibre 7e4 times stiffer than the elastomer would not let its
surface deform either. Here every ring point is in addition held, by a penalty, to the ring's
least-squares rigid motion: energy k/2 sum_j |u_j - (u_bar + theta x p_j)|^2, written without
forming the projection as k/2 (sum_j |u_j|^2 - n_ring |u_bar|^2 - n_ring a^2 (theta_t^2 +
(theta_1^2 + theta_2^2)/2)), with k = penalty * mu * l * (2 pi a / n_ring) / a per point (l the
node's share of fibre length). As the penalty grows the cell tends to one with rigid fibre
sections bonded over their surface: an upper estimate of what the fibre's in-plane rigidity
adds to the beam model. Diagnostic only (not a homogenization option): prints GJ/GJ0 and EI/EI0.
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from tentacle_sim.homogenization import beam, fe, make_design  # noqa: E402
from tentacle_sim.homogenization.cell import mesh_for  # noqa: E402
from tentacle_sim.homogenization.cell import helix_fibers  # noqa: E402
from tentacle_sim.materials import ELASTOMERS  # noqa: E402

ECO = ELASTOMERS["ecoflex-00-30"]


def point_operator(cell, basis, ring):
    """``(3 n n_ring, 3 N)`` sparse solid displacement [m] at every ring point (node-major)."""
    from skfem import ElementHex2

    pts = ring.reshape(-1, 3)
    rc, rX = cell.locate(fe._wrap_z(pts, cell.length))
    elem = ElementHex2()
    phi = np.array([elem.lbasis(rX, k)[0] for k in range(27)])
    dofs = fe._scalar_element_dofs(basis, rc)
    npts = pts.shape[0]
    rows = np.broadcast_to(3 * np.arange(npts)[None, :, None] + np.arange(3), (27, npts, 3))
    cols = 3 * dofs[:, :, None] + np.arange(3)
    vals = np.broadcast_to(phi[:, :, None], cols.shape)
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * npts, basis.N))


def rigid_section_coupling(fib, cell, basis, mapping, penalty: float, mu: float):
    """A ``fe._FiberCoupling`` of the penalty on each ring's deviation from its rigid motion."""
    pts = np.asarray(fib.points, dtype=float)
    n = pts.shape[0] - 1
    nodes = pts[:n]
    tang = fe._tangents(pts)
    n1, n2 = fe._normal_frame(nodes, tang)
    h_loc = fe._normal_element_size(cell, mapping, nodes, n1, n2)
    n_ring = fe._ring_count(fib.radius, h_loc, 8)
    ring = fe._bond_rings(nodes, n1, n2, fib.radius, n_ring)
    a = fib.radius
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    trib = 0.5 * (seg + np.roll(seg, 1))
    k = penalty * mu * trib * (2 * math.pi * a / n_ring) / a  # (n,) per point
    Phi = point_operator(cell, basis, ring)
    macro_pts = fe.macro_field(ring.reshape(-1, 3).T)  # (3, 4, npts)
    BE_pts = macro_pts.transpose(2, 0, 1).reshape(-1, 4)
    Rw = fe._ring_average(cell, basis, ring)
    Gm = fe._ring_macro_field(ring, pts[n] - pts[0])[:, :, :n]
    W = beam.ring_rotation_weights(n1, n2, tang, a, n_ring)
    rc, rX = cell.locate(fe._wrap_z(ring.reshape(-1, 3), cell.length))
    from skfem import ElementHex2

    phi = np.array([ElementHex2().lbasis(rX, q)[0] for q in range(27)])
    Tw = beam.ring_rotation_operator(phi, fe._scalar_element_dofs(basis, rc), W, basis.N)
    ring_all = np.concatenate([ring, ring[:1]], axis=0)
    Tm = beam.ring_rotation_macro(fe.macro_field(ring_all.reshape(-1, 3).T).reshape(
        3, 4, n + 1, n_ring), W)[:, :, :n]
    # node rotations in (t, n1, n2) components
    frame = np.stack([tang, n1, n2], axis=1)  # (n, 3 local, 3 global)
    rr = np.repeat(np.arange(3 * n), 3)
    cc = (3 * np.repeat(np.arange(n), 3)[:, None] + np.arange(3)).ravel()
    Pr = sp.csr_matrix((frame.reshape(-1), (rr, cc)), shape=(3 * n, 3 * n))
    Bw = sp.vstack([Phi, Rw, Pr @ Tw]).tocsr()
    BE = np.vstack([BE_pts, Gm.transpose(2, 0, 1).reshape(-1, 4),
                    Pr @ Tm.transpose(2, 0, 1).reshape(-1, 4)])
    k_pts = np.repeat(k, 3 * n_ring)
    k_avg = -np.repeat(k * n_ring, 3)
    k_rot = -(k[:, None] * n_ring * a * a * np.array([1.0, 0.5, 0.5])[None, :]).ravel()
    stiffness = np.concatenate([k_pts, k_avg, k_rot])
    return fe._FiberCoupling(Bw=Bw, BE=BE, stiffness=stiffness,
                             Bs=sp.csr_matrix((stiffness.size, 0)), springs=np.zeros(0),
                             ring_points=n_ring, n_members=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="coarse")
    ap.add_argument("--penalty", type=float, nargs="+", default=[1e2, 1e4])
    args = ap.parse_args()
    mesh = int(args.mesh) if args.mesh.isdigit() else args.mesh
    design = make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=4e-4,
                         fiber="PLA", fiber_model="beam")
    mu, kappa = design.shear_modulus, design.bulk_modulus
    cell, seg = mesh_for(design, mesh)
    fibers = helix_fibers(design, seg)[1]
    r = design.diameter / 2
    gj0, ei0 = mu * math.pi * r**4 / 2, design.youngs_modulus * math.pi * r**4 / 4
    basis, K, M = fe._assemble_solid(cell, mu, kappa)
    P = fe._periodic_projection(cell, cell.mesh.doflocs, basis.N)
    mapping = cell.mesh._mapping()
    couplings = [fe._couple_fiber(f, cell, basis, mapping, mu, kappa, 8, 0.25) for f in fibers]
    if any(c.n_slip for c in couplings):
        raise SystemExit("this diagnostic assumes no near-field slips (use a finer mesh)")
    for penalty in [0.0] + list(args.penalty):
        extra = [rigid_section_coupling(f, cell, basis, mapping, penalty, mu)
                 for f in fibers] if penalty else []
        A, C, KEE, _, _ = fe._coupled_system(K, M, P, couplings + extra)
        Y, _ = fe.solve_spd(A, -np.asarray(C))
        Kb = fe._section_stiffness(KEE, C, Y, cell.length)
        print(f"mesh {args.mesh}, penalty {penalty:g}: GJ/GJ0 = {Kb[3, 3] / gj0:.4f}, "
              f"EI/EI0 = {0.5 * (Kb[1, 1] + Kb[2, 2]) / ei0:.4f}", flush=True)


if __name__ == "__main__":
    main()
