"""Levenberg-Marquardt steps on a small parameter vector whose parts live in balls.

Used by the planner for fields (|B| <= b_max, and |B_k - B_k-1| <= b_rate * dt when rate-limited).
Each step minimizes the Gauss-Newton model |r + J d|^2 + lam * d^T D d with D = diag(J^T J)
(Marquardt's scaling) subject to every ball constraint; a step inside all balls is the plain
damped solve, otherwise SLSQP solves the small convex subproblem exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

__all__ = ["Ball", "damped_normal_equations", "damped_step", "project", "Damping"]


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
