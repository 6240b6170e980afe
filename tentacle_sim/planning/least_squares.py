"""Levenberg-Marquardt: the accept / stop loop (`levenberg_marquardt`) and its steps on a small
parameter vector whose parts live in balls.

Used by the planner for fields (|B| <= b_max, and |B_k - B_k-1| <= b_rate * dt when rate-limited).
Each step minimizes the Gauss-Newton model |r + J d|^2 + lam * d^T D d with D = diag(J^T J)
(Marquardt's scaling) subject to every ball constraint; a step inside all balls is the plain
damped solve, otherwise SLSQP solves the small convex subproblem exactly.

The loop is shared by the field planner (`planner`: per step and the joint refinement with the
magnetization), the EPM planner (`epm_planner`) and the EPM co-design (`epm_codesign`); each gives
its own subproblem, trial point and feasibility.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

__all__ = ["Ball", "damped_normal_equations", "damped_step", "project", "Damping", "Linearization",
           "levenberg_marquardt", "SOLVED_OBJECTIVE", "SHORTEST_STEP"]

SOLVED_OBJECTIVE = 1e-18  # |r|^2 below which there is nothing to gain (nanometre RMS for residuals in m)
SHORTEST_STEP = 1e-12  # |d| below which the iteration has stopped moving (in the parameters' units)


@dataclass(frozen=True)
class Ball:
    """The constraint |x[indices] - centre| <= radius.

    Attributes:
        indices: Positions in the parameter vector, shape (3,) for a field.
        centre: Centre, or None for the origin.
        radius: Radius (> 0; 0 pins the entries to `centre`).
        other: Positions of a second parameter block the centre is relative to (rate limits:
            |x[indices] - x[other]| <= radius), or None.
    """

    indices: np.ndarray
    radius: float
    centre: np.ndarray | None = None
    other: np.ndarray | None = None

    def residual(self, x: np.ndarray) -> float:
        """radius^2 - |...|^2 (>= 0 inside)."""
        v = x[self.indices] - self._centre(x)
        return float(self.radius ** 2 - v @ v)

    def _centre(self, x: np.ndarray) -> np.ndarray:
        c = np.zeros(len(self.indices)) if self.centre is None else self.centre
        return c + (x[self.other] if self.other is not None else 0.0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        v = x[self.indices] - self._centre(x)
        g = np.zeros_like(x)
        g[self.indices] -= 2 * v
        if self.other is not None:
            g[self.other] += 2 * v
        return g


def project(x: np.ndarray, balls: list[Ball]) -> np.ndarray:
    """Scale plain (centred at the origin, no `other`) ball blocks of `x` back inside."""
    x = x.copy()
    for b in balls:
        if b.centre is None and b.other is None:
            n = np.linalg.norm(x[b.indices])
            if n > b.radius:
                x[b.indices] *= b.radius / n
    return x


def damped_normal_equations(jac: np.ndarray, r: np.ndarray, lam: float):
    """(M, g, d) of the unconstrained Levenberg-Marquardt step: M = J^T J + lam diag(J^T J) (the
    diagonal floored at 1e-12 of its largest entry), g = J^T r, d = -M^-1 g (least squares where M
    is singular)."""
    a = jac.T @ jac
    g = jac.T @ r
    scale = np.maximum(np.diag(a), 1e-12 * max(float(np.max(np.diag(a))), 1e-300))
    m = a + lam * np.diag(scale)
    try:
        d = -np.linalg.solve(m, g)
    except np.linalg.LinAlgError:
        d = -np.linalg.lstsq(m, g, rcond=None)[0]
    return m, g, d


def damped_step(jac: np.ndarray, r: np.ndarray, x: np.ndarray, lam: float, balls: list[Ball]) -> np.ndarray:
    """The constrained Levenberg-Marquardt step d (x + d satisfies every ball).

    Args:
        jac: Residual Jacobian, shape (m, n).
        r: Residuals, shape (m,).
        x: Current parameters, shape (n,) (feasible).
        lam: Damping >= 0.
        balls: Constraints on x + d.
    """
    m, g, d = damped_normal_equations(jac, r, lam)
    tol = 1e-12
    if all(b.residual(x + d) >= -tol * b.radius ** 2 for b in balls):
        return d
    cons = [{"type": "ineq", "fun": (lambda y, b=b: b.residual(x + y)), "jac": (lambda y, b=b: b.gradient(x + y))}
            for b in balls]
    res = scipy.optimize.minimize(lambda y: 0.5 * y @ m @ y + g @ y, np.zeros_like(x), jac=lambda y: m @ y + g,
                                  constraints=cons, method="SLSQP", options={"maxiter": 200, "ftol": 1e-14})
    d = res.x
    # SLSQP may end a hair outside: pull plain balls back in
    return project(x + d, balls) - x


class Damping:
    """Nielsen's update of the Levenberg-Marquardt damping from the gain ratio.

    rho = actual / predicted decrease; accepted steps shrink the damping by
    max(1/3, 1 - (2 rho - 1)^3), rejected ones grow it by a factor that doubles each time.
    """

    def __init__(self, lam: float = 1e-3):
        self.lam = lam
        self._nu = 2.0

    def update(self, f: float, f_trial: float, predicted: float) -> bool:
        """Whether to accept the step that took f to f_trial (the model predicted `predicted`)."""
        rho = (f - f_trial) / predicted if predicted > 0 else -1.0
        if f_trial < f:
            self.lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            self.lam = max(self.lam, 1e-12)
            self._nu = 2.0
            return True
        self.lam *= self._nu
        self._nu *= 2.0
        return False

    @property
    def exhausted(self) -> bool:
        return self.lam > 1e8


@dataclass
class Linearization:
    """The residual model at one point.

    Attributes:
        r: Residuals, shape (m,).
        jac: dr/dx, shape (m, n).
        ok: Whether the point is feasible (an infeasible trial is rejected like one that does not
            lower |r|^2).
        extra: What the caller computed with them (equilibria, points, ...), for warm starts, the
            step's constraints and the result.
    """

    r: np.ndarray
    jac: np.ndarray
    ok: bool = True
    extra: Any = None


def squared_norm(r: np.ndarray) -> float:
    """The objective f = r . r."""
    return float(r @ r)


def predicted_objective_decrease(f: float, at: Linearization, d: np.ndarray) -> float:
    """f - |r + J d|^2: the decrease of the objective the Gauss-Newton model predicts for step d."""
    return f - float(np.sum((at.r + at.jac @ d) ** 2))


def nothing_to_gain(f: float, at: Linearization, *, when_solved: bool, at_zero_jacobian: bool) -> bool:
    """Whether to stop before a step: (when `when_solved`) f below `SOLVED_OBJECTIVE`, or (when
    `at_zero_jacobian`) a Jacobian that is all zero (no parameter moves the residual)."""
    return (when_solved and f < SOLVED_OBJECTIVE) or (at_zero_jacobian and not np.any(at.jac))


def levenberg_marquardt(point, at: Linearization, linearize: Callable[[Any, Linearization], Linearization],
                        step: Callable[[Any, Linearization, float], np.ndarray],
                        move: Callable[[Any, np.ndarray], Any], *, iterations: int, gain_tolerance: float,
                        stop_when_solved: bool = True, stop_at_zero_jacobian: bool = True,
                        on_iteration: Callable[[int, float], None] | None = None) -> tuple[Any, Linearization]:
    """Minimize f = |r|^2 by Levenberg-Marquardt with Nielsen's damping (`Damping`, from lam = 1e-3).

    Each iteration takes the damped step d = step(point, at, lam) (the caller's subproblem, with
    its constraints), evaluates the trial = move(point, d) by linearize(trial, at) (warm-started
    from the current point's `at`) and accepts it when `Damping.update` does: f_trial < f, with
    f_trial = inf for an infeasible trial (`Linearization.ok` false); the model's predicted decrease
    is f - |r + J d|^2. f is in r's units squared (m^2 for the planners' FTL residuals), d in the
    parameters' (T for fields; m and rad for EPM poses).

    Stops, keeping the last accepted point:
      - after `iterations` iterations;
      - at the start of an iteration, when `stop_when_solved` and f < `SOLVED_OBJECTIVE`, or
        when `stop_at_zero_jacobian` and J is all zero;
      - when |d| < `SHORTEST_STEP`;
      - on an accepted step whose gain f - f_trial is below `gain_tolerance` times the new f;
      - on a rejected step once the damping is exhausted (`Damping.exhausted`).

    Args:
        point: The start (feasible), any value `step` and `move` understand.
        at: Its linearization.
        linearize: (trial point, current linearization) -> the trial's linearization.
        step: (point, its linearization, damping lam) -> step d, shape (n,).
        move: (point, d) -> trial point.
        iterations: The most iterations.
        gain_tolerance: Relative gain below which an accepted step ends the iteration.
        stop_when_solved, stop_at_zero_jacobian: See the stopping rules.
        on_iteration: Called as on_iteration(i, sqrt(f)) at the end of every iteration i that
            does not stop (sqrt(f) is the residual norm, in r's units).

    Returns:
        (the last accepted point, its linearization).
    """
    f = squared_norm(at.r)
    damping = Damping()
    for it in range(iterations):
        if nothing_to_gain(f, at, when_solved=stop_when_solved, at_zero_jacobian=stop_at_zero_jacobian):
            break
        d = step(point, at, damping.lam)
        if np.linalg.norm(d) < SHORTEST_STEP:
            break
        trial = move(point, d)
        trial_at = linearize(trial, at)
        f_trial = squared_norm(trial_at.r)
        if damping.update(f, f_trial if trial_at.ok else np.inf, predicted_objective_decrease(f, at, d)):
            gain = f - f_trial
            point, at, f = trial, trial_at, f_trial
            if gain < gain_tolerance * f:
                break
        elif damping.exhausted:
            break
        if on_iteration is not None:
            on_iteration(it, np.sqrt(f))
    return point, at
