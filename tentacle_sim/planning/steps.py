"""Quasi-static follow-through of a field sequence during deployment, and its FTL error.

`follow` is the quasi-static counterpart of `replay`: for each insertion step it pushes the
tentacle out in `substeps` increments while the field moves linearly to the step's field, solving
the equilibrium at every increment from the last one (continuation), so that it stays on the branch
a slow deployment follows. The follow-the-leader error of a step is arc-matched: the body point at
arc length sigma from the exit against the path point at the same sigma, max and RMS over sigma
sampled uniformly on [0, s] (`Deployment.sigma`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tentacle_sim.geometry.path import DesiredPath, arc_matched_error
from tentacle_sim.statics.equilibrium import Equilibrium, Status
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.chain.metrics import magnet_poses
from tentacle_sim.planning.deployment import Deployment

__all__ = ["StepResult", "step_result", "clearance_now", "continuation", "follow", "overall_error"]


@dataclass(frozen=True)
class StepResult:
    """One insertion step of a plan.

    Attributes:
        insertion: Exposed length s [m].
        field: Commanded field [T], shape (3,).
        applied_field: Field the tentacle felt (with errors) [T], shape (3,).
        q: Equilibrium hinge angles [rad], shape (n_hinges,).
        ftl_error_max: Largest arc-matched distance to the path over the exposed body [m].
        ftl_error_rms: RMS of that distance over the exposed body [m].
        stable: The equilibrium converged and its free-hinge Hessian is positive definite.
        min_eigenvalue: Smallest free-hinge Hessian eigenvalue [N m/rad].
        stability_margin: min_eigenvalue over the same without the field [-] (1: the field does
            not soften the softest mode; 0: at the loss of stability; < 0: unstable).
        status: Equilibrium solver status.
        shape: Body points at `sigma` [m], shape (n, 3).
        sigma: Arc lengths from the exit [m], shape (n,).
        magnets: Per magnet name, (bend, twist) [rad] of the equilibrium (`metrics.swing_twist`).
        min_clearance: Smallest clearance of the exposed body to the lumen wall [m] (< 0: it cuts
            into the wall), over `shape`; None without a lumen.
        transition_clearance: The same, smallest over the quasi-static shapes between the previous
            step and this one (`continuation`'s increments before this step's: the path a replay
            moves the body along); None without a lumen and for the first step.
    """

    insertion: float
    field: np.ndarray
    applied_field: np.ndarray
    q: np.ndarray
    ftl_error_max: float
    ftl_error_rms: float
    stable: bool
    min_eigenvalue: float
    stability_margin: float
    status: Status
    shape: np.ndarray
    sigma: np.ndarray
    magnets: dict = field(default_factory=dict)
    min_clearance: float | None = None
    transition_clearance: float | None = None

    def as_dict(self) -> dict:
        out = {"insertion": self.insertion, "field": self.field.tolist(),
                "ftl_error_max": self.ftl_error_max, "ftl_error_rms": self.ftl_error_rms,
                "stable": bool(self.stable), "min_eigenvalue": self.min_eigenvalue,
                "stability_margin": self.stability_margin, "status": self.status.name.lower(),
                "magnets": {name: {"bend_deg": float(np.degrees(b)), "twist_deg": float(np.degrees(t))}
                            for name, (b, t) in self.magnets.items()}}
        if self.min_clearance is not None:
            out["min_clearance"] = self.min_clearance
        if self.transition_clearance is not None:
            out["transition_clearance"] = self.transition_clearance
        return out


def step_result(dep: Deployment, path: DesiredPath, field: np.ndarray, applied: np.ndarray,
                eq: Equilibrium, wall=None, transition_clearance: float | None = None) -> StepResult:
    """Evaluate the equilibrium `eq` at the deployment's current insertion (and its clearance to
    the lumen of `wall`, a `lumen_terms.WallPenalty`, when given; `transition_clearance` is passed
    through)."""
    sigma = dep.sigma()
    shape = dep.points(eq.q, sigma)
    worst, rms = arc_matched_error(shape, path, sigma)
    clearance = None if wall is None else wall.min_clearance(shape, dep.material_arcs(sigma))
    # judged here over the hinges free at this insertion, whatever mask `eq` was solved with
    lam = dep.min_eigenvalue(eq.q, applied)
    lam0 = dep.zero_field_eigenvalue(eq.q)  # leaves the kinematics at eq.q for magnet_poses
    magnets = {p.name: (p.bend, p.twist) for p in magnet_poses(dep.chain, dep.state.data)}
    return StepResult(dep.insertion, np.array(field, float), np.array(applied, float), eq.q.copy(), worst, rms,
                      bool(eq.stable and lam > 0), lam,
                      1.0 if np.isinf(lam0) else (lam / lam0 if lam0 > 0 else np.nan), eq.status,
                      shape, sigma, magnets, clearance, transition_clearance)


def clearance_now(dep: Deployment, wall, q: np.ndarray) -> float:
    """Smallest wall clearance [m] of the exposed body at hinge angles `q` and the deployment's
    current insertion (`wall`: a `lumen_terms.WallPenalty`)."""
    _, points, arcs = dep.exposed(q)
    return wall.min_clearance(points, arcs)


def continuation(dep: Deployment, insertions, fields, *, error: FieldError = FieldError(), substeps: int = 4,
                 ramp_steps: int = 10, solve=None, on_substep=None):
    """Yield (k, equilibrium) for each step of a quasi-static deployment from rest.

    The first step's field is ramped up from zero at the first insertion in `ramp_steps`
    increments (as the written scenario does); each later step inserts and moves the field in
    `substeps` linear increments, each solved from the last. `solve(b, q)` defaults to
    `dep.solve`; `error` is applied to every field solved for. `on_substep(k, level, eq)`, when
    given, is called at each increment of a step k >= 1 before its last (level in (0, 1): the
    fraction of the way from step k - 1; the deployment is at that increment's insertion).
    """
    solve = solve or dep.solve
    insertions = np.asarray(insertions, float)
    fields = np.asarray(fields, float).reshape(-1, 3)
    q = np.zeros(dep.n_hinges)
    for k, (s, b) in enumerate(zip(insertions, fields)):
        if k == 0:
            levels = np.linspace(0.0, 1.0, ramp_steps + 1)[1:]
            path_s, path_b = [s] * ramp_steps, [a * b for a in levels]
        else:
            levels = np.linspace(0.0, 1.0, substeps + 1)[1:]
            path_s = insertions[k - 1] + levels * (s - insertions[k - 1])
            path_b = [fields[k - 1] + a * (b - fields[k - 1]) for a in levels]
        for i, (si, bi) in enumerate(zip(path_s, path_b)):
            dep.set_insertion(si)
            eq = solve(error.apply(bi), q)
            q = eq.q
            if on_substep is not None and k > 0 and i < len(levels) - 1:
                on_substep(k, float(levels[i]), eq)
        yield k, eq


def follow(dep: Deployment, path: DesiredPath, insertions, fields, *, error: FieldError = FieldError(),
           substeps: int = 4, ramp_steps: int = 10, on_step=None, wall=None) -> list[StepResult]:
    """Deploy through `insertions` [m] under `fields` [T] quasi-statically, from rest (`continuation`).

    Args:
        dep: The deployment model.
        path: Desired path (for the errors).
        insertions: s_1 < ... < s_K [m], shape (K,).
        fields: Commanded fields [T], shape (K, 3).
        error: Field error applied to every commanded field.
        substeps: Increments between consecutive steps.
        ramp_steps: Increments of the first field's ramp.
        on_step: Called with each step's index after it is solved.
        wall: A `lumen_terms.WallPenalty` whose lumen each step's `min_clearance` is measured
            against, or None.
    """
    fields = np.asarray(fields, float).reshape(-1, 3)
    out = []
    between: list[float] = []  # clearances of the current step's increments

    def on_substep(k, level, eq):
        between.append(clearance_now(dep, wall, eq.q))

    for k, eq in continuation(dep, insertions, fields, error=error, substeps=substeps, ramp_steps=ramp_steps,
                              on_substep=on_substep if wall is not None else None):
        transition = min(between) if between else None
        between.clear()
        out.append(step_result(dep, path, fields[k], error.apply(fields[k]), eq, wall, transition))
        if on_step is not None:
            on_step(k)
    return out


def overall_error(steps: list[StepResult]) -> tuple[float, float]:
    """(max over steps of the per-step max, RMS over steps of the per-step RMS) [m]."""
    if not steps:
        return float("nan"), float("nan")
    return (max(s.ftl_error_max for s in steps),
            float(np.sqrt(np.mean([s.ftl_error_rms ** 2 for s in steps]))))
