"""Quasi-static deployment: the tentacle pushed out of its introducer to an exposed length s.

The model is the one `replay` steps dynamically: a carriage slides the chain along the clamp
axis so that the proximal end sits at s - L; hinges still inside the introducer (their joint at
material arc a with a + s - L < 0) are held straight, the others are free. At insertion s the
body point at arc length sigma from the exit is the material point a = L - s + sigma.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle_sim.chain.builder import Chain
from tentacle_sim.chain.energy import ChainState, hessian, set_hinges
from tentacle_sim.statics.equilibrium import Equilibrium, solve_equilibrium
from tentacle_sim.geometry.path import exposed_samples
from tentacle_sim.chain.insertion import hinge_arcs, hinges_inside, place_carriage
from tentacle_sim.chain.metrics import centreline_at

__all__ = ["Deployment"]


class Deployment:
    """A chain built with an introducer, set to a given exposed length.

    Args:
        chain: A chain built with ``insertion=True``.
        sample_spacing: Largest arc-length spacing of the points on which the follow-the-leader
            error is measured [m] (default: half the design's link length).
    """

    def __init__(self, chain: Chain, sample_spacing: float | None = None):
        if chain.carriage_mocap < 0:
            raise ValueError("the chain was built without an introducer (insertion=False)")
        self.chain = chain
        self.state = ChainState.create(chain)
        self.length = chain.design.total_length
        self.hinge_arc = hinge_arcs(chain)
        self.spacing = sample_spacing or 0.5 * chain.design.link_length
        self.insertion = self.length
        self.set_insertion(self.length)

    @property
    def n_hinges(self) -> int:
        return self.chain.stiffness.size

    def set_insertion(self, s: float) -> None:
        """Place the carriage for exposed length `s` [m] (kinematics are updated by the next solve)."""
        place_carriage(self.chain, self.state.data, s)
        self.insertion = float(s)

    def free(self, s: float | None = None) -> np.ndarray:
        """Hinges outside the introducer at exposed length `s` [m], shape (n_hinges,)."""
        s = self.insertion if s is None else s
        return ~hinges_inside(self.hinge_arc, s, self.length)  # the `Introducer`'s own test

    def sigma(self, s: float | None = None) -> np.ndarray:
        """Arc lengths from the exit where the error is measured, uniform on [0, s] [m]."""
        return exposed_samples(self.insertion if s is None else s, self.spacing)

    def solve(self, b: np.ndarray, q0: np.ndarray) -> Equilibrium:
        """Equilibrium under field `b` [T] from `q0` [rad] at the current insertion.

        Hinges inside the introducer keep their `q0` values (zero: they are held straight).
        """
        return solve_equilibrium(self.state, b, q0, free=self.free())

    def points(self, q: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Body points at arc lengths `sigma` from the exit [m], shape (n, 3), for angles `q`."""
        set_hinges(self.state, q)
        return centreline_at(self.chain, self.state.data, self.material_arcs(sigma))

    def material_arcs(self, sigma: np.ndarray) -> np.ndarray:
        """Material arc lengths from the proximal end [m] of the body points `sigma` [m] from the exit."""
        return self.length - self.insertion + sigma

    def exposed(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sigma, points, material arcs) of the exposed body at hinge angles `q`: the arc lengths
        from the exit where the error is measured (`sigma`), the body points there [m], shape (n, 3),
        and their arc lengths along the whole body [m]."""
        sigma = self.sigma()
        return sigma, self.points(q, sigma), self.material_arcs(sigma)

    def min_eigenvalue(self, q: np.ndarray, b: np.ndarray) -> float:
        """Smallest eigenvalue of the free-hinge Hessian [N m/rad] (> 0: stable)."""
        free = self.free()
        if not free.any():
            return math.inf
        h = hessian(self.state, q, b)[np.ix_(free, free)]
        return float(np.linalg.eigvalsh(h)[0])

    def zero_field_eigenvalue(self, q: np.ndarray) -> float:
        """Smallest free-hinge eigenvalue without the field [N m/rad]: the elastic reference."""
        return self.min_eigenvalue(q, np.zeros(3))
