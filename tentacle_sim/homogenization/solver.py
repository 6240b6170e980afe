"""Which sparse solver a cell's system gets, and the direct ones.

* ``"pardiso"``: MKL PARDISO (pypardiso, ``pip install "tentacle_sim[fe]"``): supernodal
  Cholesky, nested-dissection ordering, multithreaded. The fastest where its memory fits.
* ``"layered"``: conjugate gradients preconditioned by the exact inverse of the layered solid
  with the fibres added by Woodbury's identity (``layered``); SciPy only, a small fraction of a
  direct factorization's memory. The default where PARDISO is not installed.
* ``"superlu"``: SciPy's SuperLU (an LU of the symmetric matrix, minimum-degree ordering): the
  old fallback, kept for small cells and comparisons; beyond about 60,000 unknowns it needs many
  GB and its 32-bit indices overflow (``gstrf was called with invalid arguments``).

``"auto"`` is ``$TENTACLE_SIM_SPARSE_SOLVER`` where set, else PARDISO where installed, else
``"layered"``. The solvers agree to the layered one's tolerance (``layered.RTOL``: 1e-10 relative
in EA, EI, GJ; tests/test_homogenization_limits.py), far inside the mesh error, so the solver is
not part of a cache key.
"""

from __future__ import annotations

import os

import numpy as np

from tentacle_sim.errors import InputError, NotAvailableError

__all__ = ["SOLVERS", "SOLVER_ENV", "PARDISO_REMEDY", "has_pardiso", "choose", "solve_spd"]

SOLVERS = {
    "auto": "PARDISO where installed, else layered ($TENTACLE_SIM_SPARSE_SOLVER overrides)",
    "pardiso": "MKL PARDISO, a direct Cholesky (pip install \"tentacle_sim[fe]\")",
    "layered": "conjugate gradients, preconditioned by the exact layered-solid inverse and "
               "Woodbury's identity for the fibres (SciPy only)",
    "superlu": "SciPy's SuperLU, a direct LU (small cells only)",
}
"""The sparse solvers ``solve_cell`` can use."""

SOLVER_ENV = "TENTACLE_SIM_SPARSE_SOLVER"
"""Environment variable naming the solver ``"auto"`` means (e.g. ``layered`` to test without
PARDISO where it is installed)."""

PARDISO_REMEDY = 'pip install "tentacle_sim[fe]"'
"""How a user gets PARDISO."""


def has_pardiso() -> bool:
    """True where pypardiso imports (an MKL wheel exists for this platform and loads)."""
    try:
        import pypardiso  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def choose(method: str = "auto", source: str = "homogenize", key: str = "solver") -> str:
    """The concrete solver ``method`` names: one of "pardiso", "layered", "superlu".

    Raises:
        InputError: ``method`` (or ``$TENTACLE_SIM_SPARSE_SOLVER``) is no solver name.
        NotAvailableError: "pardiso" asked for where pypardiso is not installed.
    """
    if method == "auto":
        env = os.environ.get(SOLVER_ENV, "").strip()
        if env:
            if env not in SOLVERS:
                raise InputError(f"${SOLVER_ENV}", SOLVER_ENV, f"one of {sorted(SOLVERS)}", env)
            method, key = env, SOLVER_ENV
    if not isinstance(method, str) or method not in SOLVERS:
        raise InputError(source, key, f"one of {sorted(SOLVERS)}", method)
    if method == "auto":
        return "pardiso" if has_pardiso() else "layered"
    if method == "pardiso" and not has_pardiso():
        raise NotAvailableError(f"{key} pardiso: pypardiso is not installed ({PARDISO_REMEDY}); "
                                "the layered solver needs no extra package")
    return method


def solve_spd(A, B: np.ndarray, method: str = "auto") -> tuple[np.ndarray, str]:
    """Solve A X = B by a direct solver for a sparse symmetric positive definite A; returns
    (X, solver name).

    ``method="auto"``: MKL PARDISO where ``pypardiso`` is installed (many times faster than
    SuperLU on 3D cells: scripts/benchmarks/bench_homogenization_solver.py), otherwise SuperLU
    with a minimum-degree ordering of A + A^T in symmetric mode. "pardiso" and "superlu" force
    one. (The layered solver needs the cell's structure: ``fe.solve_cell`` calls it.)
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
