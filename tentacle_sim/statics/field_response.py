"""Quasi-static studies of a design: one equilibrium, a field sweep, the loss of stability."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from tentacle_sim.chain.builder import Chain, build_static_chain
from tentacle_sim.design.model import Design
from tentacle_sim.chain.energy import ChainState, gradient, hessian, set_hinges
from tentacle_sim.statics.equilibrium import Equilibrium, ramp, solve_equilibrium, sweep
from tentacle_sim.geometry.vectors import unit_vector
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.chain.metrics import MagnetPose, centreline, magnet_poses, tip_position
from tentacle_sim.threads import single_threaded_blas

__all__ = ["OutOfPlaneField", "StaticResult", "static_equilibrium", "field_sweep", "planar_mask", "critical_field"]


class OutOfPlaneField(ValueError):
    """The loads push the tentacle out of its rest bending plane: no untwisted branch exists.

    The message says what field would do (the caller names its own argument).
    """


@dataclass(frozen=True)
class StaticResult:
    """One equilibrium with what a person reads off it.

    Attributes:
        field: Applied field including errors [T], shape (3,).
        equilibrium: Solver result.
        magnets: Per-magnet bend, twist, position and moment.
        tip: Tip position [m], shape (3,).
        centreline: Clamp -> tip polyline [m], shape (npoint, 3).
    """

    field: np.ndarray
    equilibrium: Equilibrium
    magnets: tuple[MagnetPose, ...]
    tip: np.ndarray
    centreline: np.ndarray

    def as_dict(self) -> dict:
        """Plain JSON types: field [T], residual [N m], min_eigenvalue [N m/rad], angles [deg],
        positions [m]."""
        e = self.equilibrium
        return {
            "field": self.field.tolist(),
            "stable": bool(e.stable),
            "residual": float(e.residual),
            "min_eigenvalue": float(e.min_eigenvalue),
            "status": e.status.name.lower(),
            "magnets": [{"name": m.name, "bend_deg": float(np.degrees(m.bend)),
                         "twist_deg": float(np.degrees(m.twist)), "position": m.position.tolist()}
                        for m in self.magnets],
            "tip": self.tip.tolist(),
        }


def _result(state: ChainState, eq: Equilibrium) -> StaticResult:
    set_hinges(state, eq.q)
    c = state.chain
    return StaticResult(eq.field, eq, tuple(magnet_poses(c, state.data)), tip_position(c, state.data),
                        centreline(c, state.data))


@single_threaded_blas
def static_equilibrium(design: Design | Chain, field: np.ndarray, *, error: FieldError = FieldError(),
                       gravity: bool = True, ramp_steps: int | None = None) -> StaticResult:
    """Equilibrium under `field` [T] reached by ramping the field up from zero (rest state).

    Args:
        design: The design, or its chain (then `gravity` is the chain's).
        field: Applied field [T], world frame, shape (3,).
        error: Field error applied along the ramp.
        gravity: Build the chain with gravity.
        ramp_steps: None: the adaptive ramp (`equilibrium.ramp`: load steps as long as the shape
            allows, so a fine chain costs no more steps than a coarse one); a number: that many equal
            load steps, each solved from the last.
    """
    chain = design if isinstance(design, Chain) else build_static_chain(design, gravity=gravity)
    state = ChainState.create(chain)
    b = np.asarray(field, dtype=float)
    if ramp_steps is None:
        return _result(state, ramp(state, lambda s: error.apply(s * b)))
    steps = [error.apply(s * b) for s in np.linspace(0.0, 1.0, max(ramp_steps, 1) + 1)[1:]]
    eq = sweep(state, steps, ramp_steps=1)[-1]
    return _result(state, eq)


@single_threaded_blas
def field_sweep(design: Design | Chain, direction: np.ndarray, magnitudes: np.ndarray, *,
                error: FieldError = FieldError(), gravity: bool = True, ramp_steps: int = 20,
                progress: Callable[[int], None] | None = None) -> list[StaticResult]:
    """Quasi-static sweep of B = magnitude * direction through `magnitudes` [T], in order."""
    direction = np.asarray(direction, dtype=float)
    unit = unit_vector(direction)  # scaled first: 1e308 or 1e-320 entries are fine
    if not np.all(np.isfinite(unit)):
        raise ValueError(f"direction must be a non-zero finite vector, got {direction.tolist()}")
    direction = unit
    chain = design if isinstance(design, Chain) else build_static_chain(design, gravity=gravity)
    state = ChainState.create(chain)
    fields = [error.apply(m * direction) for m in magnitudes]
    out = []

    def collect(i, eq):
        out.append(_result(state, eq))
        if progress is not None:
            progress(i)

    sweep(state, fields, ramp_steps=ramp_steps, callback=collect)
    return out


def planar_mask(chain: Chain, normal_local: int = 1) -> np.ndarray:
    """Hinges that keep the tentacle in its rest plane: bending about local axis `normal_local`."""
    names = ("bend1", "bend2", "twist")
    return np.array([names[i % 3] == names[normal_local] for i in range(chain.stiffness.size)])


@single_threaded_blas
def critical_field(design: Design | Chain, direction: np.ndarray, b_max: float, *, gravity: bool = True,
                   normal_local: int = 1, samples: int = 41, tolerance: float = 1e-6) -> tuple[float | None, list]:
    """Field magnitude [T] at which the in-plane (untwisted) equilibrium branch loses stability.

    The branch is followed with only the in-plane hinges free (so it exists even where it is
    unstable); its stability is the smallest eigenvalue of the full Hessian there.

    Returns:
        (critical magnitude or None if stable up to `b_max`, [(magnitude, min eigenvalue), ...]).
    """
    chain = design if isinstance(design, Chain) else build_static_chain(design, gravity=gravity)
    state = ChainState.create(chain)
    direction = unit_vector(direction)
    mask = planar_mask(chain, normal_local)

    def lam(q, b):
        return float(np.linalg.eigvalsh(hessian(state, q, b))[0])

    q = np.zeros(chain.stiffness.size)
    table = []
    prev = None
    for b in np.linspace(0.0, b_max, samples):
        eq = solve_equilibrium(state, b * direction, q, free=mask)
        off_plane = float(np.abs(gradient(state, eq.q, b * direction)).max())
        if off_plane > 1e-6 * float(chain.stiffness.max()):
            # the loads push out of the rest plane: there is no untwisted in-plane branch to follow
            raise OutOfPlaneField(
                "a field direction whose untwisted equilibrium stays in the rest bending plane "
                f"(bending about local axis {'xyz'[normal_local]}) for the critical-field search")
        value = lam(eq.q, b * direction)
        table.append((float(b), value))
        if value <= 0 and prev is not None:
            lo, hi, q_lo = prev[0], b, prev[1]
            while hi - lo > tolerance * b_max:
                mid = 0.5 * (lo + hi)
                em = solve_equilibrium(state, mid * direction, q_lo, free=mask)
                if lam(em.q, mid * direction) > 0:
                    lo, q_lo = mid, em.q
                else:
                    hi = mid
            return 0.5 * (lo + hi), table
        prev = (b, eq.q)
        q = eq.q
    return None, table
