"""Quasi-static equilibria: local minima of the chain's potential energy, and their stability.

The solver is a saddle-free Newton method on U(q) with exact Hessians (see `energy`): it descends
from the current state, steps off saddles along negative curvature, and reports the smallest
Hessian eigenvalue, so an unstable equilibrium is never returned without saying so.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from tentacle_sim.chain.energy import ChainState, energy, gradient, hessian
from tentacle_sim.chain.native_hessian import cholesky_solve
from tentacle_sim.errors import SimulationDiverged

__all__ = ["Status", "Equilibrium", "solve_equilibrium", "ramp", "sweep", "RAMP_TURN", "RAMP_STEPS"]


class Status(enum.Enum):
    CONVERGED = "converged to a stable equilibrium"
    UNSTABLE = "converged to an unstable equilibrium (a saddle): not a state the tentacle can hold"
    MAX_ITERATIONS = "did not converge within the iteration limit"


@dataclass(frozen=True)
class Equilibrium:
    """A solver result.

    Attributes:
        q: Hinge angles [rad], shape (nv_hinge,).
        field: The field it balances [T], shape (3,).
        energy: U(q) [J].
        residual: Largest net generalized torque on a free hinge [N m].
        min_eigenvalue: Smallest eigenvalue of the free-hinge Hessian [N m/rad].
        stable: min_eigenvalue > 0 and converged.
        iterations: Newton iterations used.
        status: What happened.
    """

    q: np.ndarray
    field: np.ndarray
    energy: float
    residual: float
    min_eigenvalue: float
    stable: bool
    iterations: int
    status: Status


def _free_mask(state: ChainState, free: np.ndarray | None) -> np.ndarray:
    n = state.chain.stiffness.size
    return np.ones(n, dtype=bool) if free is None else np.asarray(free, dtype=bool)


def _free_block(h: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The free hinges' block of the Hessian `h` (`h` itself when every hinge is free: no copy)."""
    return h if mask.all() else h[np.ix_(mask, mask)]


def _newton_direction(h: np.ndarray, g: np.ndarray, small: bool):
    """(direction, smallest-curvature estimate, final status or None) of one saddle-free Newton step.

    Positive definite `h`: the plain Newton step. Otherwise the step uses |curvature| (it descends
    even at a saddle); at a point whose residual is already `small`, a saddle is left along its most
    negative curvature and anything else ends the solve.
    """
    try:  # positive definite: a plain Newton step (cheap)
        chol = np.linalg.cholesky(h)
        lam_min = float(np.min(np.diag(chol)) ** 2)  # a positive stand-in; the exact value comes at the end
        if small:
            return None, lam_min, Status.CONVERGED
        return -cholesky_solve(chol, g, h), lam_min, None
    except np.linalg.LinAlgError:
        lam, vec = np.linalg.eigh(h)
        lam_min = float(lam[0])
        scale = float(np.abs(lam).max())
        if small:
            if lam_min > 1e-9 * scale:
                return None, lam_min, Status.CONVERGED
            if lam_min >= 0:
                return None, lam_min, Status.CONVERGED if lam_min > 0 else Status.UNSTABLE
            return vec[:, 0], lam_min, None  # at a saddle: leave along the most negative curvature
        return -vec @ ((vec.T @ g) / np.maximum(np.abs(lam), 1e-8 * scale)), lam_min, None


def _line_search(state: ChainState, q, u, step, b, slope: float, mask, residual: float):
    """Backtracking (Armijo) along `step`; (q, U) accepted, or None when no descent is possible."""
    alpha = 1.0
    noise = 1e-12 * max(abs(u), 1e-30)  # energy differences below this are round-off
    for _ in range(40):
        trial = q + alpha * step
        u_trial = energy(state, trial, b)
        if not np.isfinite(u_trial):
            raise SimulationDiverged(f"energy became non-finite at field {b} T")
        if u_trial <= u + 1e-4 * alpha * slope:
            return trial, u_trial
        if u_trial <= u + noise:
            # near the minimum the energy is flat to round-off: judge by the residual instead
            if np.abs(gradient(state, trial, b)[mask]).max() < 0.9 * residual:
                return trial, u_trial
        alpha *= 0.5
    return None


def solve_equilibrium(
    state: ChainState,
    b: np.ndarray,
    q0: np.ndarray | None = None,
    *,
    free: np.ndarray | None = None,
    tolerance: float = 1e-10,
    max_iterations: int = 200,
    max_step: float = 0.3,
) -> Equilibrium:
    """The equilibrium reached from `q0` under the homogeneous field `b`.

    Args:
        state: Chain and scratch data.
        b: Field [T], world frame, shape (3,).
        q0: Starting hinge angles [rad] (rest when None).
        free: Mask of hinges free to move (others stay at q0), shape (nv_hinge,).
        tolerance: Converged when the residual is below tolerance * max joint stiffness [N m].
        max_iterations: Newton iteration limit.
        max_step: Largest change of any hinge angle in one iteration [rad].

    Raises:
        SimulationDiverged: the state became non-finite.
    """
    b = np.asarray(b, dtype=float)
    if not np.all(np.isfinite(b)):
        raise SimulationDiverged(f"field {b} is not finite")
    k = state.chain.stiffness
    q = np.zeros_like(k) if q0 is None else np.array(q0, dtype=float)
    mask = _free_mask(state, free)
    if not mask.any():  # nothing may move (all held, e.g. inside an introducer): q0 is the answer
        u = energy(state, q, b)
        return Equilibrium(q, b.copy(), u, 0.0, np.inf, True, 0, Status.CONVERGED)
    tol = tolerance * float(k.max())
    u = energy(state, q, b)
    status = Status.MAX_ITERATIONS
    for it in range(1, max_iterations + 1):
        g_full = gradient(state, q, b)
        g = g_full[mask]
        residual = float(np.abs(g).max())
        direction, lam_min, done = _newton_direction(_free_block(hessian(state, q, b), mask), g, residual < tol)
        if done is not None:
            status = done
            break
        step = np.zeros_like(q)
        step[mask] = direction
        biggest = np.abs(step).max()
        if biggest > max_step:
            step *= max_step / biggest
        if residual < tol:  # a bare eigenvector: pick the side that lowers the energy
            step *= 1e-2 / max(np.abs(step).max(), 1e-300)
            if energy(state, q - step, b) < energy(state, q + step, b):
                step = -step
        trial = _line_search(state, q, u, step, b, float(np.dot(g_full, step)), mask, residual)
        if trial is None:
            # no descent possible at machine precision: we are at the bottom
            status = Status.CONVERGED if lam_min > 0 else Status.UNSTABLE
            break
        q, u = trial
    if not np.all(np.isfinite(q)):
        raise SimulationDiverged(f"hinge angles became non-finite at field {b} T")
    g = gradient(state, q, b)[mask]
    residual = float(np.abs(g).max())
    h = _free_block(hessian(state, q, b), mask)
    lam_min = float(np.linalg.eigvalsh(h)[0])
    stable = status is Status.CONVERGED and lam_min > 0
    if status is Status.CONVERGED and not stable:
        status = Status.UNSTABLE
    set_q = energy(state, q, b)  # leaves data's kinematics at the answer
    return Equilibrium(q, b.copy(), set_q, residual, lam_min, stable, it, status)


RAMP_TURN = 0.5
"""Largest summed change of the hinge angles in one adaptive load step of `ramp` [rad].

The chain is serial, so this bounds how far any link turns in one step, whatever the number of
links: the ramp follows the branch in steps of the shape, not of the load.
"""

RAMP_STEPS = 20
"""Load levels of the fixed ramp (`static_equilibrium`'s before the adaptive one): `ramp` steps
between these levels, several at a time where it can."""


def _cholesky(h: np.ndarray) -> np.ndarray | None:
    """The lower Cholesky factor of `h`, or None where `h` is not positive definite."""
    try:
        return np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        return None


def _clean_newton(state: ChainState, b: np.ndarray, q: np.ndarray, mask: np.ndarray, tol: float,
                  turn: float, max_step: float, max_iterations: int = 12):
    """Plain Newton steps from the equilibrium `q` to the one under `b`, where they are unambiguous.

    Accepted only while every iterate has a positive definite free-hinge Hessian (a minimum's basin,
    no branch point), takes its full step (no hinge moves more than `max_step`), at least halves the
    residual from the second step on, and the hinges turn by at most `turn` in all (L1 norm [rad]);
    a start that is already an equilibrium must have a positive definite Hessian too (a symmetric
    state stays one past its buckling load: the fixed ramp leaves it where it first loses stability).
    Only minima are stepped through here, so the Hessian comes from C (`energy.hessian(native=True)`,
    numpy's to rounding) and each step solves with its Cholesky factor; `solve_equilibrium`, which
    leaves saddles by the sign of an eigenvector, keeps numpy's.

    Returns:
        (q at the equilibrium, or None where not accepted; the summed turn so far [rad]).
    """
    start = q
    q = q.copy()
    previous = np.inf
    for it in range(max_iterations):
        g = gradient(state, q, b)[mask]
        residual = float(np.abs(g).max())
        change = float(np.abs(q - start).sum())
        if residual < tol:
            # a start that is already balanced is judged here; after a step, the last Hessian was
            # positive definite and the step that followed it was tiny (quadratic convergence)
            if change > turn or (it == 0 and _cholesky(_free_block(hessian(state, q, b, native=True), mask)) is None):
                return None, change
            return q, change
        if it > 0 and residual > 0.5 * previous:
            return None, change
        previous = residual
        h = _free_block(hessian(state, q, b, native=True), mask)
        chol = _cholesky(h)
        if chol is None:
            return None, change
        step = -cholesky_solve(chol, g, h)
        if np.abs(step).max() > max_step:
            return None, max(change, float(np.abs(step).sum()))
        q[mask] += step
        change = float(np.abs(q - start).sum())
        if change > 2.0 * turn:
            return None, change
    return None, float(np.abs(q - start).sum())


def ramp(
    state: ChainState,
    load: Callable[[float], np.ndarray],
    q0: np.ndarray | None = None,
    *,
    free: np.ndarray | None = None,
    turn: float = RAMP_TURN,
    steps: int = RAMP_STEPS,
    tolerance: float = 1e-10,
    max_step: float = 0.3,
) -> Equilibrium:
    """The equilibrium under ``load(1)`` reached from `q0` as the load ``load(s)`` grows from s = 0.

    An adaptive continuation over the levels ``s = i / steps`` of a fixed ramp: one step spans as
    many levels as the shape allows (the hinges turn by at most `turn` in all) and is taken by plain
    Newton steps from the last equilibrium while they are unambiguous (`_clean_newton`). Where they
    are not (near a branch point or a saddle, a large first sag under gravity), the step is
    shortened, down to one level, which `solve_equilibrium` takes from the same state as the fixed
    ramp would. The answer is `solve_equilibrium`'s at ``load(1)``, so it is converged and classified
    as a fixed ramp's; a fine chain costs no more load steps than a coarse one.

    Args:
        state: Chain and scratch data.
        load: Field [T] at load fraction s in [0, 1], shape (3,).
        q0: Starting hinge angles [rad] (rest when None), the state at s = 0.
        free: Mask of hinges free to move, as for `solve_equilibrium`.
        turn: Largest summed hinge turn of one adaptive step [rad].
        steps: Load levels of the underlying fixed ramp.
        tolerance: As for `solve_equilibrium`.
        max_step: Largest change of any hinge angle in one Newton step [rad].
    """
    k = state.chain.stiffness
    q = np.zeros_like(k) if q0 is None else np.array(q0, dtype=float)
    mask = _free_mask(state, free)
    tol = tolerance * float(k.max())
    levels = np.linspace(0.0, 1.0, max(int(steps), 1) + 1)  # the fixed ramp's levels, exactly
    last = len(levels) - 1
    i, span, robust = 0, last, False
    while mask.any() and i < last:
        span = max(1, min(span, last - i))
        b = np.asarray(load(levels[i + span]), dtype=float)
        if not np.all(np.isfinite(b)):
            raise SimulationDiverged(f"field {b} is not finite")
        q_new, change = (None, np.inf) if robust and span == 1 else _clean_newton(state, b, q, mask, tol, turn,
                                                                                max_step)
        if q_new is None and span > 1:
            shrink = 0.9 * turn / change if change > turn else 0.5
            span = max(1, int(span * min(0.5, max(0.1, shrink))))
            continue
        robust = q_new is None
        if robust:  # one level: the robust solver takes it from where the fixed ramp would
            q_new = solve_equilibrium(state, b, q, free=free, tolerance=tolerance, max_step=max_step).q
            change = float(np.abs(q_new - q).sum())
            robust = change > 0.25 * turn  # the shape still moves fast: the next level goes the same way
        q, i = q_new, i + span
        span = max(1, int(span * min(2.0, 0.9 * turn / max(change, 1e-300))))
    return solve_equilibrium(state, np.asarray(load(1.0), dtype=float), q, free=free, tolerance=tolerance,
                             max_step=max_step)


def sweep(
    state: ChainState,
    fields: Iterable[np.ndarray],
    q0: np.ndarray | None = None,
    *,
    ramp_steps: int = 10,
    free: np.ndarray | None = None,
    callback: Callable[[int, Equilibrium], None] | None = None,
) -> list[Equilibrium]:
    """Quasi-static continuation through `fields` [T], each solve starting from the last.

    The first field is reached from `q0` by `ramp_steps` proportional load steps, as a field
    switched on slowly would be.
    """
    fields = [np.asarray(f, dtype=float) for f in fields]
    q = None if q0 is None else np.array(q0, dtype=float)
    if fields and ramp_steps > 1:
        for s in np.linspace(0.0, 1.0, ramp_steps + 1)[1:-1]:
            q = solve_equilibrium(state, s * fields[0], q, free=free).q
    out = []
    for i, f in enumerate(fields):
        eq = solve_equilibrium(state, f, q, free=free)
        q = eq.q
        out.append(eq)
        if callback is not None:
            callback(i, eq)
    return out
