"""The energy Hessian and the stability sign test in C (``native/energy_hessian.c``), through ctypes.

`hessian` computes exactly `energy.hessian`'s d2U/dq2 (elastic, homogeneous-field magnetic,
gravity, the magnet-magnet interaction and external point dipoles) from the kinematics MuJoCo left
in the state's MjData, in a few tens of microseconds where numpy's many small calls cost about a
millisecond. `definite_sign` is `FrameMetrics._stable`'s pair of Cholesky factorizations;
`cholesky_solve` the two triangular substitutions of a Newton step, which numpy lacks.

`energy.hessian(..., native=True)` calls it wherever the library loads (`unavailable_reason`
says why not: no C compiler, or ``TENTACLE_SIM_NUMPY_HESSIAN=1`` in the environment, which keeps
the numpy reference for a whole process): the replay's stability check and the static ramp's
plain-Newton continuation ask for it; the robust static solver and the planners keep numpy. The
numpy path stays the reference (tests/test_native_hessian.py).
"""

from __future__ import annotations

import ctypes
import os
import subprocess
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.magnetics.dipoles import K_DIPOLE

if TYPE_CHECKING:
    from tentacle_sim.chain.energy import ChainState
    from tentacle_sim.chain.magnet_points import MagneticPoints

__all__ = ["NUMPY_HESSIAN_ENV", "unavailable_reason", "available", "hessian", "definite_sign", "cholesky_solve"]

NUMPY_HESSIAN_ENV = "TENTACLE_SIM_NUMPY_HESSIAN"
"""Environment variable: ``1`` keeps the numpy Hessian and sign test in this process."""

_P = ctypes.c_void_p
_LIB: dict = {}


class _Chain(ctypes.Structure):
    _fields_ = [("nv", ctypes.c_int), ("nbody", ctypes.c_int), ("dof_body", _P), ("dof_joint", _P),
                ("body_id", _P), ("stiffness", _P), ("moments_local", _P), ("body_mass", _P),
                ("xpos", _P), ("xmat", _P), ("xipos", _P), ("xaxis", _P), ("xanchor", _P)]


class _Points(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("body", _P), ("body_id", _P), ("offset", _P), ("moment_local", _P),
                ("npair", ctypes.c_int), ("pairs", _P)]


class _Dipoles(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("position", _P), ("moment", _P)]


def _library() -> ctypes.CDLL | None:
    if "lib" not in _LIB and "error" not in _LIB:
        from tentacle_sim.native.energy_hessian_build import find_or_build_library

        try:
            lib = ctypes.CDLL(str(find_or_build_library()))
        except (OSError, subprocess.SubprocessError) as exc:
            _LIB["error"] = f"the native energy Hessian is unavailable: {exc}"
            return None
        lib.th_energy_hessian.argtypes = [_P, _P, _P, _P, _P, _P, ctypes.c_double, _P]
        lib.th_energy_hessian.restype = ctypes.c_int
        lib.th_definite_sign.argtypes = [_P, ctypes.c_int, _P, ctypes.c_int]
        lib.th_definite_sign.restype = ctypes.c_int
        lib.th_cholesky_solve.argtypes = [_P, ctypes.c_int, _P, _P]
        lib.th_cholesky_solve.restype = None
        _LIB["lib"] = lib
    return _LIB.get("lib")


def unavailable_reason() -> str | None:
    """None when the C path is used, else one line saying why not."""
    if os.environ.get(NUMPY_HESSIAN_ENV, "") == "1":
        return f"{NUMPY_HESSIAN_ENV}=1 keeps the numpy Hessian"
    return None if _library() is not None else _LIB["error"]


def available() -> bool:
    """Whether `hessian` and `definite_sign` run in C in this process (compiles the library once)."""
    return os.environ.get(NUMPY_HESSIAN_ENV, "") != "1" and _library() is not None


def _ints(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.intc)


def _doubles(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


class _Arguments:
    """The C structs of one state, with the arrays they point into kept alive. MjData's and MjModel's
    arrays never move, so the pointers hold for the state's life; `matches` says when to rebuild
    (another MjData, or the magnets redirected)."""

    def __init__(self, state: ChainState):
        c, d, m = state.chain, state.data, state.chain.model
        self.data, self.interacting = d, state.interacting
        self.keep = [_ints(c.dof_body), _ints(m.dof_jntid[c.hinge_dofs]), _ints(c.body_ids)]
        # live arrays, never copies: the planner rewrites chain.moments_local in place, MuJoCo its data
        views = [c.stiffness, c.moments_local, m.body_mass, d.xpos, d.xmat, d.xipos, d.xaxis, d.xanchor]
        if not all(v.dtype == np.float64 and v.flags.c_contiguous for v in views):
            raise TypeError("the chain's arrays must be contiguous float64 to be read in place")
        self.chain = _Chain(len(c.stiffness), len(c.layout.bodies), *[a.ctypes.data for a in self.keep],
                            *[v.ctypes.data for v in views])
        self.keep += views[:2]
        self.inter = self._points(state.interacting) if state.interacting is not None else None
        self.field = None
        self.inputs = np.zeros(6)  # b, gravity
        self.at = self.inputs.ctypes.data
        self.nv = len(c.stiffness)
        self.addresses = [ctypes.addressof(self.chain), ctypes.addressof(self.inter) if self.inter else None]

    def _points(self, pts: MagneticPoints) -> _Points:
        arrays = [_ints(pts.body), _ints(pts.body_ids), _doubles(pts.offsets), _doubles(pts.moments_local),
                  _ints(pts.pairs)]
        self.keep += arrays
        return _Points(len(pts), *[a.ctypes.data for a in arrays[:4]], len(pts.pairs), arrays[4].ctypes.data)

    def field_points(self, state: ChainState) -> int:
        if self.field is None:
            self.field = self._points(state.field_points)
        return ctypes.addressof(self.field)

    def matches(self, state: ChainState) -> bool:
        return self.data is state.data and self.interacting is state.interacting


def _arguments(state: ChainState) -> _Arguments:
    args = getattr(state, "_native_arguments", None)
    if args is None or not args.matches(state):
        args = _Arguments(state)
        state._native_arguments = args
    return args


def hessian(state: ChainState, b: np.ndarray) -> np.ndarray:
    """d2U/dq2 [N m/rad], shape (nv_hinge, nv_hinge), at the kinematics last set by `energy.set_hinges`,
    for the homogeneous field `b` [T] (plus the interaction and `state.external`); `available()` must hold.

    Raises:
        OSError: the library does not load (`unavailable_reason`).
        MemoryError: the library could not allocate its scratch space.
    """
    lib = _library()
    if lib is None:
        raise OSError(_LIB["error"])
    args = _arguments(state)
    args.inputs[:3] = b
    args.inputs[3:] = state.gravity
    ext = ext_address = field = None
    if len(state.external):
        keep = (_doubles(state.external.positions), _doubles(state.external.moments))
        ext = _Dipoles(len(keep[0]), keep[0].ctypes.data, keep[1].ctypes.data)
        ext_address, field = ctypes.addressof(ext), args.field_points(state)
    h = np.empty((args.nv, args.nv))
    if lib.th_energy_hessian(args.addresses[0], args.addresses[1], field, ext_address, args.at, args.at + 24,
                             K_DIPOLE, h.ctypes.data):
        raise MemoryError("the native energy Hessian could not allocate its scratch space")
    return h


def _positive_definite(h: np.ndarray, shift: float) -> bool:
    """Whether ``h + shift I`` has a Cholesky factorization."""
    shifted = h.copy()
    shifted.flat[::len(h) + 1] += shift
    try:
        np.linalg.cholesky(shifted)
    except np.linalg.LinAlgError:
        return False
    return True


def definite_sign(h: np.ndarray, free: np.ndarray | None = None) -> int:
    """The sign of the smallest eigenvalue of ``h[free, free]`` where two Cholesky factorizations settle
    it: 1 when ``h - delta I`` is positive definite (it is above delta > 0), -1 when ``h + delta I`` is
    not (below -delta), 0 in the band between (an eigenvalue solve must decide); delta is 1e-9 max|h|,
    1e5 times the rounding error of either method. An empty matrix is 1 (nothing can move).

    Args:
        h: A symmetric matrix, shape (n, n).
        free: Boolean mask of the rows and columns to keep, shape (n,), or None for all.
    """
    native = available()
    if native:
        h = np.ascontiguousarray(h, dtype=float)
        idx = _ints(np.arange(len(h)) if free is None else np.flatnonzero(free))
        return int(_LIB["lib"].th_definite_sign(h.ctypes.data, len(h), idx.ctypes.data, len(idx)))
    if free is not None:
        h = h[np.ix_(free, free)]
    if h.size == 0:
        return 1
    delta = 1e-9 * float(np.abs(h).max())
    if _positive_definite(h, -delta):
        return 1
    return 0 if _positive_definite(h, delta) else -1


def cholesky_solve(chol: np.ndarray, g: np.ndarray, h: np.ndarray) -> np.ndarray:
    """x with ``h x = g``, from ``chol = numpy.linalg.cholesky(h)``: two triangular substitutions in C,
    O(n^2), where the library loads; numpy's general solve of `h` otherwise (an O(n^3) LU, the same x
    to rounding).

    Args:
        chol: Lower-triangular Cholesky factor of `h`, shape (n, n).
        g: Right-hand side, shape (n,).
        h: The symmetric positive definite matrix itself, shape (n, n) (the fallback's).
    """
    if not available():
        return np.linalg.solve(h, g)
    chol = np.ascontiguousarray(chol, dtype=float)
    g = np.ascontiguousarray(g, dtype=float)
    x = np.empty(len(g))
    _LIB["lib"].th_cholesky_solve(chol.ctypes.data, len(g), g.ctypes.data, x.ctypes.data)
    return x
