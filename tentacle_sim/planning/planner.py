"""The follow-the-leader planner: fields per insertion step (and optionally the magnetization).

For each insertion step s_k the planner looks for the field B_k whose quasi-static equilibrium of
the exposed tentacle lies on the path prefix P([0, s_k]). The residual is the arc-matched FTL
error sampled along the exposed body; its Jacobian with respect to B is exact, from the
implicit function theorem (`sensitivity`); Levenberg-Marquardt steps keep |B| <= b_max (and
|B_k - B_k-1| <= b_rate * dt). Each step starts from the previous step's field and shape
(continuation), so the planned sequence is one a slow deployment can follow. With
`optimize_magnetization`, a joint Levenberg-Marquardt over all fields and the magnetization
directions (shared by all steps) refines the per-step plan; in a lumen it is also run from the
free-space co-designed plan, and the plan with the smaller objective is kept, so the contact-aware
plan is never worse under the wall than the free-space one (`_better_of_warm_start`).

Every reported number comes from `steps.follow`: the plan's fields replayed quasi-statically
from rest, with a stability check of each equilibrium.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from tentacle_sim.chain.builder import Chain
from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.chain.energy import hessian
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.planning.deployment import Deployment
from tentacle_sim.planning.least_squares import Ball, Linearization, damped_step, levenberg_marquardt
from tentacle_sim.planning.lumen_terms import wall_rows
from tentacle_sim.planning.magnetization import DirectionParameters, magnetization_groups
from tentacle_sim.planning.sensitivity import (equilibrium_sensitivity, field_coupling, interaction_coupling,
                                               moment_coupling, point_jacobian)
from tentacle_sim.planning.steps import StepResult, continuation, follow, overall_error

__all__ = ["PlanSettings", "Plan", "FollowTheLeaderPlanner", "Planner", "default_insertions",
           "ROBUST_PLANNING_FIRST_SEED"]

ROBUST_PLANNING_FIRST_SEED = 1001

MAX_PLANNING_SEEDS = 100
"""Most field-error models `--robust-plan` plans against at once (each costs a full set of solves)."""
"""First seed of the field errors a robust plan is planned for (evaluation uses 1, 2, ...)."""


@dataclass(frozen=True)
class PlanSettings:
    """Planner options.

    Attributes:
        b_max: Largest field magnitude [T] > 0.
        b_rate: Largest field change per second between steps [T/s], or None (no limit).
        speed: Insertion speed [m/s] > 0 (sets the time between steps, for the rate limit and
            the written scenario).
        substeps: Increments between steps in the quasi-static follow-through.
        max_iterations: Levenberg-Marquardt iterations per step (and for the joint refinement).
        magnetization_plane: None (3D directions) or "xz", "yz", "xy" (local rest frame).
        magnetization_iterations: Iterations of the joint field + magnetization refinement.
        robust_seeds: Seeded out-of-plane field errors each step is also planned for (0: plan
            for the nominal field only); the objective is then the mean squared FTL error over
            the nominal field and these (seeds from `ROBUST_PLANNING_FIRST_SEED`, so they differ
            from the evaluation's seeds 1, 2, ...).
        robust_error: Their magnitude relative to |B| [-].
        wall_weight: Weight w of the lumen wall penalty relative to the FTL residual [-] (only
            with a lumen; `lumen_terms`).
        target_weight: Weight w_t >= 0 of the target term at the last step [-]: the residual
            gains w_t (x_tip - P(s_K)), so a 1 mm tip error there weighs as a w_t mm RMS FTL error
            (0: none, the plain FTL objective). Where the last stretch cannot be followed exactly
            (a fillet within the last ~20 mm of the 80 mm bronchial catheter, `bronchial_ftl_limit.py`)
            it trades body error at the last step for the tip's position.
        wall_between_steps: With a lumen, also hold the quasi-static shapes between steps (the
            `substeps` increments of the insertion and the field, the path a replay moves the body
            along) to the wall penalty (`lumen_terms.wall_rows`); each step's evaluation then
            solves `substeps` - 1 more equilibria (the nominal field's only). False: the steps
            alone, as before (a plan clear at its steps cut 0.49 mm into the wall between two of
            them, measured on the shipped bronchial tree).
    """

    b_max: float = 0.02
    b_rate: float | None = None
    speed: float = 0.0025
    substeps: int = 4
    max_iterations: int = 25
    magnetization_plane: str | None = None
    magnetization_iterations: int = 40
    robust_seeds: int = 0
    robust_error: float = 0.02
    wall_weight: float = 10.0
    target_weight: float = 0.0
    wall_between_steps: bool = True


@dataclass(frozen=True)
class Plan:
    """A planned deployment.

    Attributes:
        design: The design planned for (with optimized directions when asked).
        path: The desired path.
        insertions: s_1 < ... < s_K [m], shape (K,).
        fields: B_k [T], shape (K, 3).
        steps: The quasi-static follow-through of the plan, one per step.
        ftl_error_max: Largest per-step max error [m].
        ftl_error_rms: RMS over steps of the per-step RMS error [m].
        solves: Equilibrium solves the planner used.
        wall_seconds: Planning time [s].
        directions: Optimized magnetization directions (group name -> unit vector, local frame),
            or None.
        gravity: Whether gravity acted.
        wall: The lumen wall penalty planned with (`lumen_terms.WallPenalty`), or None.
    """

    design: object
    path: DesiredPath
    insertions: np.ndarray
    fields: np.ndarray
    steps: tuple[StepResult, ...]
    ftl_error_max: float
    ftl_error_rms: float
    solves: int
    wall_seconds: float
    directions: dict | None = field(default=None)
    gravity: bool = True
    wall: object | None = None

    @property
    def stable(self) -> bool:
        return all(s.stable for s in self.steps)

    @property
    def min_clearance(self) -> float | None:
        """Smallest clearance to the lumen wall over all steps [m] (< 0: contact), or None without a lumen."""
        values = [s.min_clearance for s in self.steps if s.min_clearance is not None]
        return min(values) if values else None

    @property
    def transition_clearance(self) -> float | None:
        """Smallest clearance to the lumen wall of the quasi-static shapes between the steps [m]
        (`StepResult.transition_clearance`), or None without a lumen or with one step."""
        values = [s.transition_clearance for s in self.steps if s.transition_clearance is not None]
        return min(values) if values else None

    @property
    def contact_free(self) -> bool | None:
        """Whether no planned body cuts into the wall at a step (None without a lumen; the shapes
        between the steps are `transition_clearance`'s)."""
        c = self.min_clearance
        return None if c is None else bool(c >= 0.0)


def default_insertions(length: float, steps: int) -> np.ndarray:
    """K evenly spaced insertion steps up to the full `length` [m]: s_k = k L / K."""
    return length * np.arange(1, steps + 1) / steps


class FollowTheLeaderPlanner:
    """What the field planner (`Planner`) and the EPM planner (`epm_planner.EpmPlanner`) share: one
    chain (built with ``insertion=True``), its deployment and path, and the FTL residual.

    Args:
        chain: The chain.
        path: Desired centreline from the exit.
        settings: The planner's options.
        wall: A lumen wall penalty (`lumen_terms.WallPenalty`) added to the objective, or None
            (free space).
    """

    def __init__(self, chain: Chain, path: DesiredPath, settings, wall=None):
        self.chain = chain
        self.path = path
        self.settings = settings
        self.wall = wall
        self.dep = Deployment(chain)
        self.solves = 0
        self.design = chain.design  # the design the chain's moments now belong to

    def residual(self, q):
        """(r, sigma, points, arcs, wall gradient or None, scale) at hinge angles `q`: the FTL residual
        (and, with a lumen, the wall penalty's after it), scaled by 1/sqrt(samples)."""
        sigma, pts, arcs = self.dep.exposed(q)
        scale = 1.0 / np.sqrt(sigma.size)
        r = (pts - self.path.points(sigma)).reshape(-1) * scale
        wall_grad = None
        if self.wall is not None:
            r_wall, wall_grad = self.wall.residual(pts, arcs)
            r = np.concatenate([r, r_wall * scale])
        return r, sigma, pts, arcs, wall_grad, scale


class Planner(FollowTheLeaderPlanner):
    """Plans field sequences for one chain (built with ``insertion=True``) and path.

    Args:
        chain: The chain; its `moments_local` is rewritten while the magnetization is optimized.
        path: Desired centreline from the exit.
        settings: Options.
        wall: A lumen wall penalty (`lumen_terms.WallPenalty`) added to the objective, or None
            (free space).
    """

    def __init__(self, chain: Chain, path: DesiredPath, settings: PlanSettings = PlanSettings(), wall=None):
        super().__init__(chain, path, settings, wall)

    # -- one step -------------------------------------------------------------------------

    def _solve(self, b, q):
        self.solves += 1
        return self.dep.solve(b, q)

    def _linearize(self, eq, b, dmoments=None, interaction=None, target_weight: float = 0.0):
        """Residual r (|r|^2 = mean squared FTL error) and dr/dB (and dr/dp) at equilibrium `eq`.

        `dmoments` (d m_b/dp, local frames) and `interaction` (the interaction's d2U/dq dp) add the
        magnetization columns. With a lumen, the wall penalty's rows (`lumen_terms`) follow the FTL
        rows, with their exact Jacobian through the same point sensitivities. A `target_weight`
        w_t > 0 appends the target rows w_t (x_tip - P(s)), unscaled: a 1 mm tip error then weighs
        as much as a w_t mm RMS FTL error (`PlanSettings.target_weight`, the last step only)."""
        dep = self.dep
        r, sigma, pts, arcs, wall_grad, scale = self.residual(eq.q)
        n3 = 3 * sigma.size
        if target_weight > 0:  # the tip is the last sample (sigma = s)
            r = np.concatenate([r, target_weight / scale * r[n3 - 3:n3]])
        free = dep.free()
        h = hessian(dep.state, eq.q, b)[np.ix_(free, free)]
        coupling = field_coupling(dep.state)[free]
        if dmoments is not None:
            moments = moment_coupling(dep.state, b, dmoments)
            if interaction is not None:
                moments = moments + interaction
            coupling = np.hstack([coupling, moments[free]])
        jp = point_jacobian(dep.state, arcs, pts)
        jp = jp.reshape(-1, jp.shape[-1])[:, free]
        if not free.any():
            return r, np.zeros((r.size, coupling.shape[1]))
        jac = scale * jp @ equilibrium_sensitivity(h, coupling)  # d(points)/dx / sqrt(n), (3n, n_x)
        if wall_grad is not None:  # dr_i/dx = dr_i/dx_i . dx_i/dx
            jac = np.vstack([jac, np.einsum("ni,nix->nx", wall_grad, jac[:n3].reshape(sigma.size, 3, -1))])
        if target_weight > 0:
            jac = np.vstack([jac, target_weight / scale * jac[n3 - 3:n3]])
        return r, jac

    def _errors(self) -> list[FieldError]:
        """The field-error models a step is planned for: none, plus the robust-planning seeds."""
        s = self.settings
        return [FieldError()] + [FieldError(relative=s.robust_error, seed=ROBUST_PLANNING_FIRST_SEED + i)
                                 for i in range(s.robust_seeds)]

    def _evaluate_all(self, b, qs, errors, target_weight: float = 0.0, transition=None):
        """Equilibria, stacked residual and Jacobian over the error models, for commanded field b;
        with `transition` = (previous insertion [m], its field [T], its nominal shape [rad]), the
        wall rows of the nominal shapes on the way there too (`_transition_rows`)."""
        eqs = [self._solve(e.apply(b), q) for e, q in zip(errors, qs)]
        scale = 1.0 / np.sqrt(len(errors))
        parts = [self._linearize(eq, e.apply(b), target_weight=target_weight) for eq, e in zip(eqs, errors)]
        if transition is not None:
            parts.append(self._transition_rows(b, *transition))
        r = np.concatenate([p[0] for p in parts]) * scale
        jacobians = [e.jacobian(b) for e in errors] + ([np.eye(3)] if transition is not None else [])
        jac = np.vstack([p[1] @ j for p, j in zip(parts, jacobians)]) * scale
        return eqs, r, jac

    def _transition_rows(self, b, s_prev: float, b_prev, q_prev):
        """Wall rows (and d/db) of the nominal quasi-static shapes between the previous step
        (insertion `s_prev` [m], field `b_prev` [T], shape `q_prev` [rad]) and the current insertion
        under the field b: `settings.substeps` - 1 increments of both, each solved from the last,
        as `steps.continuation` moves them; the deployment is left at the current insertion."""
        dep = self.dep
        s_k = dep.insertion
        q = np.asarray(q_prev, float)
        rows, jacs = [], []
        for a in np.linspace(0.0, 1.0, self.settings.substeps + 1)[1:-1]:
            dep.set_insertion(s_prev + a * (s_k - s_prev))
            b_a = b_prev + a * (b - b_prev)
            q = self._solve(b_a, q).q
            r, jac = wall_rows(dep, self.wall, q, b_a)
            rows.append(r)
            jacs.append(a * jac)  # d b_a / d b = a I
        dep.set_insertion(s_k)
        if not rows:
            return np.zeros(0), np.zeros((0, 3))
        return np.concatenate(rows), np.vstack(jacs)

    def optimize_step(self, b0: np.ndarray, qs: list[np.ndarray], b_prev: np.ndarray | None, dt: float,
                      target_weight: float = 0.0, transition=None):
        """Best field at the current insertion, from field `b0` and shapes `qs` (one per error model).

        The objective is the mean over the error models (`_errors`: the nominal field, plus
        `robust_seeds` seeded field errors) of the squared FTL error (with the wall's rows, and the
        target rows when `target_weight` > 0, see `_linearize`), plus with `transition` (previous
        insertion, field and nominal shape) the wall rows of the shapes between (`_evaluate_all`).

        Returns:
            (field [T], equilibria, one per error model).
        """
        s = self.settings
        errors = self._errors()
        balls = [Ball(np.arange(3), s.b_max)]
        if s.b_rate is not None and b_prev is not None:
            balls.append(Ball(np.arange(3), s.b_rate * dt, centre=np.asarray(b_prev, float)))

        def linearize(b: np.ndarray, qs: list[np.ndarray]) -> Linearization:
            """At field b [T] from shapes qs, one per error model; `extra` holds the equilibria."""
            eqs, r, jac = self._evaluate_all(b, qs, errors, target_weight, transition)
            return Linearization(r, jac, extra=eqs)

        def warm_started(b: np.ndarray, current: Linearization) -> Linearization:
            """At field b from the current point's equilibria."""
            return linearize(b, [eq.q for eq in current.extra])

        b = np.array(b0, float)
        # stops at nanometre RMS, or with no exposed magnet (zero Jacobian): nothing to gain
        b, at = levenberg_marquardt(b, linearize(b, qs), warm_started, _step_in_balls(balls), _plus,
                                    iterations=s.max_iterations, gain_tolerance=1e-8)
        return b, at.extra

    # -- a whole plan ---------------------------------------------------------------------

    def plan_fields(self, insertions, *, on_step=None) -> np.ndarray:
        """Per-step fields [T], shape (K, 3), by continuation through `insertions` [m]."""
        s = self.settings
        insertions = np.asarray(insertions, float)
        errors = self._errors()
        qs = [np.zeros(self.dep.n_hinges) for _ in errors]
        b = np.zeros(3)
        fields = []
        between = self.wall is not None and s.wall_between_steps
        for k, sk in enumerate(insertions):
            # push out to s_k under the previous field, then move the field
            previous = insertions[k - 1] if k else sk
            transition = (previous, b.copy(), qs[0]) if between and k else None
            for a in np.linspace(0.0, 1.0, s.substeps + 1)[1:] if k else [1.0]:
                self.dep.set_insertion(previous + a * (sk - previous))
                qs = [self._solve(e.apply(b), q).q for e, q in zip(errors, qs)]
            dt = (sk - previous) / s.speed
            last = s.target_weight if k == len(insertions) - 1 else 0.0
            b, eqs = self.optimize_step(b, qs, fields[-1] if fields else None, dt, last, transition)
            qs = [eq.q for eq in eqs]
            fields.append(b.copy())
            if on_step is not None:
                on_step(k)
        return np.array(fields)

    def evaluate(self, insertions, fields, *, error: FieldError = FieldError(), on_step=None) -> list[StepResult]:
        """Quasi-static follow-through of a field sequence (see `steps.follow`)."""
        return follow(self.dep, self.path, insertions, fields, error=error, substeps=self.settings.substeps,
                      on_step=on_step, wall=self.wall)

    def plan(self, insertions, *, optimize_magnetization: bool = False, on_step=None, on_iteration=None) -> Plan:
        """Plan the fields for `insertions` [m] (and the magnetization when asked)."""
        start = time.perf_counter()
        self.solves = 0
        fields = self.plan_fields(insertions, on_step=on_step)
        directions = None
        if optimize_magnetization:
            params = DirectionParameters(magnetization_groups(self.design), self.settings.magnetization_plane)
            p, fields = self.refine_with_magnetization(insertions, fields, params, on_iteration=on_iteration)
            if self.wall is not None:
                p, fields = self._better_of_warm_start(insertions, params, p, fields)
            self.design = params.design(self.design, p)  # the chain's moments are now this design's
            directions = {g.name: n for g, n in zip(params.groups, params.directions(p))}
        design = self.design
        steps = self.evaluate(insertions, fields)
        worst, rms = overall_error(steps)
        return Plan(design, self.path, np.asarray(insertions, float), fields, tuple(steps), worst, rms,
                    self.solves, time.perf_counter() - start, directions,
                    bool(np.any(self.chain.model.opt.gravity)), self.wall)

    # -- joint refinement with the magnetization ------------------------------------------

    def _stacked(self, insertions, fields, params: DirectionParameters, p):
        """Residuals and Jacobian of all steps for fields (K, 3) and directions p (continuation)."""
        self.chain.moments_local[:] = params.moments_local(p)
        self.dep.state.redirect_magnets(params.design(self.chain.design, p))  # the interaction too
        dmoments = params.moments_jacobian(p)
        design_at = functools.partial(params.design, self.chain.design)
        n_steps = len(insertions)
        n_x = 3 * n_steps + params.size
        rows, jacs = [], []
        ok = True

        def between(k: int, a: float, eq) -> None:
            """The wall rows of the shape a of the way from step k - 1 to step k: its field
            (1 - a) B_k-1 + a B_k, so (1 - a) and a times d/dB in the two steps' columns."""
            b_a = fields[k - 1] + a * (fields[k] - fields[k - 1])

            def coupling():
                return (moment_coupling(self.dep.state, b_a, dmoments)
                        + interaction_coupling(self.dep.state, eq.q, design_at, p))

            r, jac = wall_rows(self.dep, self.wall, eq.q, b_a, coupling, params.size)
            full = np.zeros((r.size, n_x))
            full[:, 3 * k - 3:3 * k] = (1.0 - a) * jac[:, :3]
            full[:, 3 * k:3 * k + 3] = a * jac[:, :3]
            full[:, 3 * n_steps:] = jac[:, 3:]
            rows.append(r / np.sqrt(n_steps))
            jacs.append(full / np.sqrt(n_steps))

        on_substep = between if self.wall is not None and self.settings.wall_between_steps else None
        for k, eq in continuation(self.dep, insertions, fields, substeps=self.settings.substeps, solve=self._solve,
                                  on_substep=on_substep):
            b = fields[k]
            ok = ok and eq.stable
            interaction = interaction_coupling(self.dep.state, eq.q, design_at, p)
            last = self.settings.target_weight if k == n_steps - 1 else 0.0
            r, jac = self._linearize(eq, b, dmoments, interaction, last)
            full = np.zeros((r.size, n_x))
            full[:, 3 * k:3 * k + 3] = jac[:, :3]
            full[:, 3 * n_steps:] = jac[:, 3:]
            rows.append(r / np.sqrt(n_steps))
            jacs.append(full / np.sqrt(n_steps))
        return np.concatenate(rows), np.vstack(jacs), ok

    def _objective(self, insertions, fields, params: DirectionParameters, p) -> float:
        """The joint refinement's objective |r|^2 (FTL, wall and target rows) of fields (K, 3) and directions p."""
        r, _, _ = self._stacked(insertions, np.asarray(fields, float), params, p)
        return float(r @ r)

    def _better_of_warm_start(self, insertions, params: DirectionParameters, p, fields):
        """(p, fields): the co-designed plan made with the wall from the start, or the free-space
        co-designed plan refined with the wall, whichever has the smaller objective.

        Started from the free-space plan, the refinement only moves where that plan violates the
        clearance (the penalty is zero elsewhere), and it accepts only steps that lower the
        objective, so the result is never worse than the free-space plan under the wall; planned
        with the wall from the first step, a plan can end in a worse minimum (measured on the
        shipped bronchial tree: to B212 with 0.6 mm clearance, 10 mm off the target against
        1.7 mm free). The chain's moments are left at the winner's."""
        base = params.design(self.chain.design, params.initial)
        f_wall = self._objective(insertions, fields, params, p)
        wall, self.wall = self.wall, None
        try:
            self.chain.moments_local[:] = params.moments_local(params.initial)
            self.dep.state.redirect_magnets(base)
            free_p, free_fields = self.refine_with_magnetization(insertions, self.plan_fields(insertions), params)
        finally:
            self.wall = wall
        warm = DirectionParameters(magnetization_groups(params.design(base, free_p)), params.plane)
        warm_p, warm_fields = self.refine_with_magnetization(insertions, free_fields, warm)
        if self._objective(insertions, warm_fields, warm, warm_p) < f_wall:
            return warm_p, warm_fields
        self.chain.moments_local[:] = params.moments_local(p)
        self.dep.state.redirect_magnets(params.design(base, p))
        return p, fields

    def refine_with_magnetization(self, insertions, fields, params: DirectionParameters, *, on_iteration=None):
        """Joint Levenberg-Marquardt on all fields and the directions; returns (p, fields)."""
        s = self.settings
        insertions = np.asarray(insertions, float)
        n_steps = len(insertions)
        balls = [Ball(np.arange(3 * k, 3 * k + 3), s.b_max) for k in range(n_steps)]
        if s.b_rate is not None:
            dts = np.diff(insertions) / s.speed
            balls += [Ball(np.arange(3 * k, 3 * k + 3), s.b_rate * dts[k - 1], other=np.arange(3 * k - 3, 3 * k))
                      for k in range(1, n_steps)]

        def linearize(x: np.ndarray, current: Linearization | None = None) -> Linearization:
            """x = (fields [T], flattened; directions p); the stacked rows' feasibility flag is not used."""
            r, jac, _ = self._stacked(insertions, x[:3 * n_steps].reshape(-1, 3), params, x[3 * n_steps:])
            return Linearization(r, jac)

        def move(x: np.ndarray, d: np.ndarray) -> np.ndarray:
            """x + d with the directions renormalized."""
            trial = x + d
            trial[3 * n_steps:] = params.normalized(trial[3 * n_steps:])
            return trial

        x = np.concatenate([np.asarray(fields, float).reshape(-1), params.initial])
        x, _ = levenberg_marquardt(x, linearize(x), linearize, _step_in_balls(balls), move,
                                   iterations=s.magnetization_iterations, gain_tolerance=1e-7, stop_when_solved=False,
                                   stop_at_zero_jacobian=False, on_iteration=on_iteration)
        p = x[3 * n_steps:]
        self.chain.moments_local[:] = params.moments_local(p)
        self.dep.state.redirect_magnets(params.design(self.chain.design, p))  # the interaction too
        return p, x[:3 * n_steps].reshape(-1, 3)


def _step_in_balls(balls: list[Ball]):
    """The `levenberg_marquardt` step: the damped Gauss-Newton step under `balls` (`damped_step`)."""
    def step(x: np.ndarray, current: Linearization, lam: float) -> np.ndarray:
        return damped_step(current.jac, current.r, x, lam, balls)
    return step


def _plus(x: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The trial point x + d of a step in a plain vector."""
    return x + d
