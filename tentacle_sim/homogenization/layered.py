"""The cell's linear system without a 3D direct factorization: preconditioned conjugate gradients,
preconditioned by the exact inverse of the layered solid with the fibres added by Woodbury's
identity (``solver = "layered"``, the default where PARDISO is not installed).

Why it is exact enough to converge in a few iterations:

* Every cell mesh is one O-grid cross-section extruded in ``n_z`` identical layers (``mesh``), so
  the periodic solid stiffness Ks is block circulant over the layers (blocks of the
  ``2 x n_section_nodes x 3`` unknowns of a layer's vertex and mid planes; layer j couples to
  j - 1, j, j + 1). A discrete Fourier transform over the layers splits it into ``n_z // 2 + 1``
  independent Hermitian problems of one layer's size: 2D-sparse, factorized directly (SuperLU),
  cheaply. The wavenumber-0 problem keeps the cell's null space (translations, twist about z),
  removed by the same 4 pins the system uses.
* The fibres add F = U D U^T to the solid, with U^T the fibre rows (``fe._coupled_system``: 1 row a
  truss member, 6 a beam member) and D their stiffnesses. Woodbury: (Ks + U D U^T)^-1 = Ks^-1 -
  Ks^-1 U (D^-1 + U^T Ks^-1 U)^-1 U^T Ks^-1, where the r x r capacitance is summed over the
  wavenumbers from r right-hand sides per 2D problem.

The preconditioner differs from A^-1 only by the pins (rank 4) and by rounding, so conjugate
gradients on the pinned system (the one the direct solvers factorize) reach ``RTOL`` in about
10-25 iterations; the section stiffness then uses the energy-consistent form
KEE + C^T Y + Y^T C + Y^T A Y, whose error is quadratic in the solver's.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

__all__ = ["RTOL", "MAX_ITERATIONS", "LayeredSystem", "NotLayered", "layered_system", "solve_layered"]

RTOL = 1e-11
"""Relative residual (2-norm, per column) at which conjugate gradients stop."""

MAX_ITERATIONS = 300
"""Conjugate-gradient iterations after which the solve gives up (RuntimeError)."""

PRECISION = "double"
"""Arithmetic of the preconditioner's factors and capacitance ("single" or "double"). Single
halves their memory but, for stiff fibres, leaves the preconditioner so far from the inverse
that CG needs 7x the iterations (prototype at the default mesh: 73 against 10, 100 s against
60 s), so double is the default."""

CHUNK = 512
"""Right-hand sides of the capacitance solved at once (bounds the dense block's memory)."""

CIRCULANT_TOL = 1e-9
"""Largest relative difference between two layers' stiffness blocks of a layered mesh."""


class NotLayered(ValueError):
    """The cell mesh is not made of identical z layers (the preconditioner does not apply)."""


@dataclass(frozen=True)
class LayeredSystem:
    """What the preconditioner needs besides the pinned matrix (``layered_system``).

    Attributes:
        order: ``order[new] = old``: the unpinned reduced dofs in layer-major order.
        inverse: ``inverse[old] = new``.
        b: Unknowns of one layer (its vertex and mid planes).
        n_z: Layers.
        blocks: ``[(j, B_j), ...]``: the nonzero ``(b, b)`` blocks coupling layer 0 to layer j.
        pins: The 4 pinned dofs in the layer numbering (all in layer 0).
        fibre_rows: ``(r, 3 n_red + n_slip)`` sparse fibre rows on the unpinned unknowns (solid
            fluctuation in the old numbering, then slips).
        row_stiffness: ``(r,)`` stiffness of each fibre row (D).
        springs: ``(n_slip,)`` slip spring stiffnesses.
    """

    order: np.ndarray
    inverse: np.ndarray
    b: int
    n_z: int
    blocks: list
    pins: np.ndarray
    fibre_rows: object
    row_stiffness: np.ndarray
    springs: np.ndarray

    @property
    def n_w(self) -> int:
        return int(self.order.size)


def layered_system(cell, K, red: np.ndarray, n_red: int, pins, fibre_rows, row_stiffness,
                   springs) -> LayeredSystem:
    """The layer blocks of the periodic solid Ks = P^T K P and the fibre rows.

    Args:
        cell: The meshed cell (``mesh.CellMesh``).
        K: ``(3 N, 3 N)`` sparse solid stiffness of every node (before the periodic reduction);
            only the rows of two layers are read.
        red: ``(N,)`` reduced (periodic) node of each node.
        n_red: Reduced nodes.
        pins: The 4 pinned reduced dofs (``fe._rigid_pins``).
        fibre_rows, row_stiffness, springs: As ``LayeredSystem``'s.

    Raises:
        NotLayered: the mesh is not made of identical layers.
    """
    import scipy.sparse as sp

    nz = cell.n_z
    order, b, _ = _layer_order(cell, red, n_red)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    n_w = order.size
    nnode = red.size
    rows = np.arange(3 * nnode)
    Pnp = sp.csr_matrix((np.ones(rows.size), (rows, inverse[3 * red[rows // 3] + rows % 3])),
                        shape=(3 * nnode, n_w))
    n_pick = min(2, nz) * b
    pick = sp.csr_matrix((np.ones(n_pick), (np.arange(n_pick), np.arange(n_pick))),
                         shape=(n_pick, n_w))
    strip = (((pick @ Pnp.T).tocsr() @ K) @ Pnp).tocsr()
    blocks = [strip[:b, j * b:(j + 1) * b] for j in range(nz)]
    scale = max(abs(blocks[0]).max(), 1e-300)
    for j in range(nz if nz > 1 else 0):  # layer 1's blocks are layer 0's, shifted by one
        shifted = strip[b:, ((j + 1) % nz) * b:((j + 1) % nz + 1) * b]
        if shifted.nnz + blocks[j].nnz and abs(shifted - blocks[j]).max() > CIRCULANT_TOL * scale:
            raise NotLayered("layers with different stiffness")
    pins_new = np.array([int(inverse[p]) for p in pins])
    if pins_new.max() >= b:
        raise NotLayered("pins off the bottom layer")
    return LayeredSystem(order, inverse, b, nz, [(j, blk) for j, blk in enumerate(blocks) if blk.nnz],
                         pins_new, fibre_rows.tocsr(), np.asarray(row_stiffness, dtype=float),
                         np.asarray(springs, dtype=float))


def _layer_order(cell, red: np.ndarray, n_red: int):
    """Layer-major numbering of the reduced dofs.

    Returns:
        ``(order, b, plane_node)``: ``order[new] = old`` reduced dof, the unknowns ``b`` of one
        layer, and the ``(n_red,)`` new node number of each reduced node.

    Raises:
        NotLayered: where the nodes do not form ``2 n_z`` copies of one section plane.
    """
    locs = cell.mesh.doflocs
    xyz = np.zeros((n_red, 3))
    xyz[red] = locs.T
    nz = cell.n_z
    half = cell.length / nz / 2.0
    plane_f = xyz[:, 2] / half
    plane = np.rint(plane_f).astype(np.int64)
    if np.abs(plane_f - plane).max() > 1e-6:
        raise NotLayered("nodes off the layer planes")
    plane %= 2 * nz
    key = np.round(xyz[:, :2] / cell.radius * 1e9).astype(np.int64)
    _, n2d = np.unique(key, axis=0, return_inverse=True)
    n2d = n2d.ravel()
    n2 = int(n2d.max()) + 1
    new_node = plane * n2 + n2d
    if n_red != n2 * 2 * nz or np.unique(new_node).size != n_red:
        raise NotLayered("planes with different nodes")
    new_dof = (3 * new_node[:, None] + np.arange(3)).ravel()  # new index of reduced dof 3 i + c
    order = np.empty(3 * n_red, dtype=np.int64)
    order[new_dof] = np.arange(3 * n_red)
    return order, 6 * n2, new_node


class _Preconditioner:
    """Approximate inverse of the unpinned system (see the module doc), applied to the pinned
    one's residuals."""

    def __init__(self, system: LayeredSystem, free: np.ndarray, workers: int, dtype=np.complex64):
        import scipy.linalg as sl
        import scipy.sparse as sp

        self.n_w, self.free = system.n_w, free
        self.order, self.inverse = system.order, system.inverse
        self.b, self.nz, self.blocks, self.pins2 = system.b, system.n_z, system.blocks, system.pins
        self.ks = list(range(self.nz // 2 + 1))
        self.real_dtype = np.float32 if dtype == np.complex64 else np.float64
        self.dtype = dtype
        with ThreadPoolExecutor(max_workers=workers) as pool:
            self.factors = list(pool.map(self._factor, self.ks))
        # Woodbury capacitance of the fibre rows
        U = system.fibre_rows
        self.n_slip = system.springs.size
        self.springs = system.springs
        self.U = U
        r = U.shape[0]
        self.cap = None
        if r:
            Uw = U[:, :self.n_w].tocoo()
            new_row = self.inverse[Uw.col]
            self._uw = (new_row // self.b, new_row % self.b, Uw.row, Uw.data, r)
            cap = np.zeros((r, r))
            with ThreadPoolExecutor(max_workers=workers) as pool:  # summed as each finishes
                for part in as_completed([pool.submit(self._capacitance_part, k) for k in self.ks]):
                    cap += part.result()
            cap /= self.nz
            cap[np.diag_indices(r)] += 1.0 / system.row_stiffness
            if self.n_slip:
                Us = U[:, self.n_w:]
                cap += (Us @ sp.diags(1.0 / self.springs) @ Us.T).toarray()
            cap += cap.T
            cap *= 0.5
            self.cap = sl.cho_factor(cap, overwrite_a=True)

    def _weight(self, k: int) -> float:
        return 1.0 if k == 0 or 2 * k == self.nz else 2.0

    def _factor(self, k: int):
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

        w = np.exp(2j * np.pi * k / self.nz)
        Kk = sum(blk * w**j for j, blk in self.blocks)
        if k == 0 or 2 * k == self.nz:
            Kk = Kk.real
        Kk = sp.csc_matrix(Kk)
        if k == 0:  # the null space (translations, twist): the system's pins
            keep = np.ones(self.b)
            keep[self.pins2] = 0.0
            Kk = (sp.diags(keep) @ Kk @ sp.diags(keep) + sp.diags(1.0 - keep)).tocsc()
        dtype = self.real_dtype if np.isrealobj(Kk.data) else self.dtype
        return splu(Kk.astype(dtype), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True})

    def _solve_k(self, k: int, rhs: np.ndarray) -> np.ndarray:
        """K̂_k^-1 rhs (``(b, m)``) in the factor's precision, returned as complex128."""
        lu = self.factors[k]
        if np.isrealobj(lu.L.data):
            re = lu.solve(np.ascontiguousarray(rhs.real, dtype=lu.L.dtype))
            if k == 0:
                re[self.pins2] = 0.0
                return re.astype(np.complex128)
            im = lu.solve(np.ascontiguousarray(rhs.imag, dtype=lu.L.dtype))
            return re + 1j * im.astype(np.float64)
        return lu.solve(np.ascontiguousarray(rhs, dtype=lu.L.dtype)).astype(np.complex128)

    def _capacitance_part(self, k: int) -> np.ndarray:
        """Weighted Re(Ĝ_k^H K̂_k^-1 Ĝ_k), ``(r, r)``, Ĝ_k the layer-transformed fibre rows: SuperLU
        solves with ``CHUNK`` right-hand sides at a time (a forward-only solve through
        ``spsolve_triangular`` measured no faster)."""
        import scipy.sparse as sp

        layer, local, col, data, r = self._uw
        lu = self.factors[k]
        phase = np.exp(-2j * np.pi * k * layer / self.nz)
        real = np.isrealobj(lu.L.data)  # k = 0 and k = n_z / 2: real phases (+-1)
        if k == 0:
            phase = np.where(np.isin(local, self.pins2), 0.0, phase)
        g = sp.csc_matrix((data * (phase.real if real else phase), (local, col)),
                          shape=(self.b, r))
        gr_t, gi_t = g.real.T.tocsr(), (None if real else g.imag.T.tocsr())
        h = np.empty((r, r))
        for start in range(0, r, CHUNK):
            cols = slice(start, min(r, start + CHUNK))
            x = lu.solve(g[:, cols].toarray().astype(lu.L.dtype))
            if real:
                h[:, cols] = gr_t @ x
            else:  # Re(g^H x) = g_r^T x_r + g_i^T x_i, without an (r, r) complex temporary
                h[:, cols] = gr_t @ x.real + gi_t @ x.imag
            del x
        h *= self._weight(k)
        return h

    def _solid_inverse(self, R: np.ndarray) -> np.ndarray:
        """Ks^-1 R for ``(n_w, m)`` R on the unpinned reduced dofs (FFT over the layers)."""
        m = R.shape[1]
        rh = np.fft.fft(R[self.order].reshape(self.nz, self.b, m), axis=0)
        xh = np.empty_like(rh)
        for k in self.ks:
            rk = rh[k]
            if k == 0:
                rk = rk.real.astype(complex)
                rk[self.pins2] = 0.0
            xh[k] = self._solve_k(k, rk)
            if 0 < k and 2 * k != self.nz:
                xh[self.nz - k] = np.conj(xh[k])
        x = np.fft.ifft(xh, axis=0).real.reshape(self.n_w, m)
        return x[self.inverse]

    def _base_inverse(self, R: np.ndarray) -> np.ndarray:
        out = np.empty_like(R)
        out[:self.n_w] = self._solid_inverse(R[:self.n_w])
        if self.n_slip:
            out[self.n_w:] = R[self.n_w:] / self.springs[:, None]
        return out

    def __call__(self, R_free: np.ndarray) -> np.ndarray:
        """The preconditioner on ``(n_free, m)`` residuals of the pinned system."""
        import scipy.linalg as sl

        R = np.zeros((self.n_w + self.n_slip, R_free.shape[1]))
        R[self.free] = R_free
        Y = self._base_inverse(R)
        if self.cap is not None:
            Y -= self._base_inverse(self.U.T @ sl.cho_solve(self.cap, self.U @ Y))
        return Y[self.free]


def _pcg(A, B: np.ndarray, M, rtol: float, max_iterations: int):
    """Conjugate gradients on every column of B at once (flexible: Polak-Ribiere beta, robust to
    a preconditioner that is not exactly symmetric in floating point). Returns (X, iterations)."""
    X = np.zeros_like(B)
    R = B.copy()
    bnorm = np.linalg.norm(B, axis=0)
    bnorm[bnorm == 0.0] = 1.0
    Z = M(R)
    P = Z.copy()
    rz = np.einsum("ij,ij->j", R, Z)
    active = np.linalg.norm(R, axis=0) > rtol * bnorm
    it = 0
    while active.any():
        if it >= max_iterations:
            raise RuntimeError(f"conjugate gradients did not reach {rtol:g} in {it} iterations "
                               f"(residual {np.max(np.linalg.norm(R, axis=0) / bnorm):.2e})")
        it += 1
        cols = np.nonzero(active)[0]
        Q = A @ P[:, cols]
        alpha = rz[cols] / np.einsum("ij,ij->j", P[:, cols], Q)
        X[:, cols] += alpha * P[:, cols]
        R_old_z = Z[:, cols].copy()
        R[:, cols] -= alpha * Q
        Zn = M(R[:, cols])
        rz_new = np.einsum("ij,ij->j", R[:, cols], Zn)
        beta = np.maximum(0.0, (rz_new - np.einsum("ij,ij->j", R[:, cols], R_old_z)) / rz[cols])
        P[:, cols] = Zn + beta * P[:, cols]
        Z[:, cols] = Zn
        rz[cols] = rz_new
        active[cols] = np.linalg.norm(R[:, cols], axis=0) > rtol * bnorm[cols]
    return X, it


def solve_layered(A, B: np.ndarray, system: LayeredSystem, free: np.ndarray, *,
                  rtol: float = RTOL, max_iterations: int = MAX_ITERATIONS,
                  workers: int | None = None, precision: str | None = None
                  ) -> tuple[np.ndarray, dict]:
    """Solve the pinned system A X = B by preconditioned conjugate gradients.

    Args:
        A: ``(n, n)`` sparse SPD matrix of the pinned unknowns (``fe._coupled_system``).
        B: ``(n, m)`` right-hand sides.
        system: The unpinned solid and fibre rows the preconditioner is built from.
        free: ``(n,)`` index of each pinned unknown among the unpinned ones (solid fluctuation
            ``3 n_red`` minus the pins, then slips).
        rtol: Relative residual per column to stop at.
        max_iterations: Iterations after which it gives up.
        workers: Threads for the 2D factorizations and the capacitance (default: up to 2).
        precision: "single" or "double" for the preconditioner (default ``PRECISION``).

    Returns:
        ``(X, info)``: the solution and ``{"iterations", "setup_s", "iterate_s", "rank"}``.

    Raises:
        NotLayered: the mesh is not made of identical layers.
        RuntimeError: no convergence within ``max_iterations``.
    """
    import time

    workers = workers or max(1, min(2, os.cpu_count() or 1))
    tic = time.perf_counter()
    precision = precision or PRECISION
    M = _Preconditioner(system, free, workers,
                        np.complex64 if precision == "single" else np.complex128)
    setup = time.perf_counter() - tic
    X, iterations = _pcg(A, np.asarray(B, dtype=float), M, rtol, max_iterations)
    info = {"iterations": int(iterations), "setup_s": setup,
            "iterate_s": time.perf_counter() - tic - setup, "rank": int(system.fibre_rows.shape[0]),
            "wavenumbers": len(M.ks), "layer_unknowns": int(M.b)}
    del M
    return X, info
