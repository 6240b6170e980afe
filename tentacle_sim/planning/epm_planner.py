"""The follow-the-leader planner with robot-held permanent magnets (EPMs) as the actuator.

For each insertion step the planner chooses every EPM's centre and moment direction (the moment
magnitude is fixed) so that the quasi-static equilibrium of the exposed tentacle under the EPMs'
dipole fields (B, grad B and grad grad B act: torque, force and stiffness, `chain.energy`) lies
on the path prefix. As for homogeneous fields (`planner`): the residual is the arc-matched FTL
error (plus the lumen wall penalty with a lumen); its Jacobian in the pose is exact, from the
implicit function theorem with the closed-form mixed derivative of `epm.epm_coupling`; each step
is a Levenberg-Marquardt iteration that starts from the previous step's pose and shape
(continuation).

Constraints are kept exactly at every accepted iterate: each EPM's centre in the workspace box
(bounds), at least `min_distance` from every sampled point of the exposed tentacle and (with a
lumen) from the lumen wall, and, between steps, at most `max_speed` dt of travel and
`max_turn_rate` dt of turn. The damped Gauss-Newton subproblem carries the box, the travel ball,
the turn cone and the distances linearized (with the points' exact sensitivities); a trial whose
true constraints fail is rejected like a step that does not decrease the error.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.optimize

from tentacle_sim.chain.energy import hessian, set_hinges
from tentacle_sim.magnetics.external import NO_DIPOLES
from tentacle_sim.planning.epm import EPM_PARAMETERS, EpmPoses, epm_coupling, field_at, tangent_basis
from tentacle_sim.planning.epm_results import (FEASIBILITY_TOLERANCE, EpmPlan, EpmSettings, EpmStepResult, PoseError,
                                               distances, feasible, lumen_distance)
from tentacle_sim.planning.least_squares import Linearization, damped_normal_equations, levenberg_marquardt
from tentacle_sim.planning.planner import FollowTheLeaderPlanner
from tentacle_sim.planning.sensitivity import equilibrium_sensitivity, point_jacobian
from tentacle_sim.planning.steps import StepResult, overall_error, step_result

# the plan's parts live in `epm_results`; they are re-exported here, beside the planner that makes them
__all__ = ["EpmPlanner", "EpmSettings", "EpmStepResult", "EpmPlan", "PoseError", "FEASIBILITY_TOLERANCE",
           "feasible", "lumen_distance", "distances", "distance_rows", "wall_rows"]


def distance_rows(centre: np.ndarray, column: int, pts: np.ndarray, dpts: np.ndarray, min_distance: float):
    """The linearized distance constraints of one EPM centre against the tentacle points near it.

    The step d moves the centre by d[column:column + 3] and the points by their sensitivities
    `dpts` @ d (shape (n, 3, n_x)). Returns (rows a, offsets b) of the constraints b + a . d >= 0,
    one per point closer than `min_distance` + half the margin over it + 20 mm."""
    diff = centre - pts
    dist = np.linalg.norm(diff, axis=1)
    near = dist < min_distance + 0.5 * max(dist.min() - min_distance, 0) + 0.02
    rows, offsets = [], []
    for i in np.flatnonzero(near):
        n = diff[i] / dist[i]
        row = -n @ dpts[i]
        row[column:column + 3] += n
        rows.append(row)
        offsets.append(dist[i] - min_distance)
    return rows, offsets


def wall_rows(wall, first_column: int, n_x: int, min_distance: float):
    """The linearized wall-distance constraints of one step's EPM centres, `wall` their
    (distances, gradients) outside the lumen wall (`lumen_distance`): EPM e's centre moves by
    d[c:c + 3], c = `first_column` + EPM_PARAMETERS e. Returns (rows a, offsets b) of b + a . d >= 0."""
    rows, offsets = [], []
    for e in range(len(wall[0])):
        row = np.zeros(n_x)
        row[first_column + EPM_PARAMETERS * e:first_column + EPM_PARAMETERS * e + 3] = wall[1][e]
        rows.append(row)
        offsets.append(wall[0][e] - min_distance)
    return rows, offsets


class EpmPlanner(FollowTheLeaderPlanner):
    """Plans EPM poses for one chain (built with ``insertion=True``) and path.

    Args:
        chain: The chain.
        path: Desired centreline from the exit.
        settings: Options (`EpmSettings`).
        wall: A lumen wall penalty (`lumen_terms.WallPenalty`), or None (free space).
    """

    # -- model ----------------------------------------------------------------------------

    def _solve(self, poses: EpmPoses, q, scale: float = 1.0):
        self.solves += 1
        self.dep.state.external = poses.dipoles(scale)
        return self.dep.solve(np.zeros(3), q)

    def _linearize(self, eq, poses: EpmPoses):
        """(r, dr/dx, points, d points/dx): residual as `Planner._linearize`, x the poses' step."""
        dep = self.dep
        r, sigma, pts, arcs, wall_grad, scale = self.residual(eq.q)
        free = dep.free()
        n_x = EPM_PARAMETERS * len(poses)
        if not free.any():
            return r, np.zeros((r.size, n_x)), pts, np.zeros((sigma.size, 3, n_x))
        dep.state.external = poses.dipoles()
        h = hessian(dep.state, eq.q, np.zeros(3))[np.ix_(free, free)]
        coupling = epm_coupling(dep.state, poses)[free]
        jp = point_jacobian(dep.state, arcs, pts)[:, :, free]
        dpts = np.einsum("nij,jx->nix", jp, equilibrium_sensitivity(h, coupling))  # (n, 3, n_x)
        jac = scale * dpts.reshape(-1, n_x)
        if wall_grad is not None:
            jac = np.vstack([jac, scale * np.einsum("ni,nix->nx", wall_grad, dpts)])
        return r, jac, pts, dpts

    def margin(self, eq, poses: EpmPoses) -> float:
        """The stability margin of equilibrium `eq` under `poses` (`step_result`'s definition)."""
        dep = self.dep
        free = dep.free()
        if not free.any():
            return 1.0
        dep.state.external = NO_DIPOLES
        lam0 = dep.zero_field_eigenvalue(eq.q)
        dep.state.external = poses.dipoles()
        lam = dep.min_eigenvalue(eq.q, np.zeros(3))
        return lam / lam0 if lam0 > 0 else -np.inf

    def _arrive(self, k: int, insertions, q_before, before: EpmPoses | None, pose: EpmPoses, ramp_steps: int = 10):
        """The follow-through's solves into step k (what `evaluate` does): at the first step the EPMs'
        moment ramps up at s_1; later, insertion and pose move together in `substeps` increments."""
        dep = self.dep
        q = q_before
        if k == 0:
            dep.set_insertion(insertions[0])
            for a in np.linspace(0.0, 1.0, ramp_steps + 1)[1:]:
                eq = self._solve(pose, q, a)
                q = eq.q
            return eq
        for a in np.linspace(0.0, 1.0, self.settings.substeps + 1)[1:]:
            dep.set_insertion(insertions[k - 1] + a * (insertions[k] - insertions[k - 1]))
            eq = self._solve(before.blend(pose, a), q)
            q = eq.q
        return eq

    # -- constraints ----------------------------------------------------------------------

    def _lumen_distance(self, centres: np.ndarray):
        return lumen_distance(None if self.wall is None else self.wall.lumen, centres)

    def feasible(self, poses: EpmPoses, points: np.ndarray, previous: EpmPoses | None, dt: float) -> bool:
        """Whether `poses` meet every constraint against tentacle `points` (and the previous step's poses)."""
        return feasible(self.settings, poses, points, None if self.wall is None else self.wall.lumen, previous, dt)

    def _subproblem(self, jac, r, lam, poses: EpmPoses, pts, dpts, previous: EpmPoses | None, dt: float):
        """The damped Gauss-Newton step under the linearized constraints (module docstring)."""
        s = self.settings
        k = len(poses)
        n_x = EPM_PARAMETERS * k
        m, g, d0 = damped_normal_equations(jac, r, lam)
        cons = []
        lo, hi = s.workspace
        bounds = []
        for e in range(k):
            for i in range(3):
                bounds.append((lo[i] - poses.positions[e, i], hi[i] - poses.positions[e, i]))
            bounds += [(None, None), (None, None)]
        # distances to the tentacle points, linearized with the points' sensitivities
        lin_a, lin_b = [], []
        for e, centre in enumerate(poses.positions):
            rows, offsets = distance_rows(centre, EPM_PARAMETERS * e, pts, dpts, s.min_distance)
            lin_a += rows
            lin_b += offsets
        wall = self._lumen_distance(poses.positions)
        if wall is not None:
            rows, offsets = wall_rows(wall, 0, n_x, s.min_distance)
            lin_a += rows
            lin_b += offsets
        if lin_a:
            la, lb = np.array(lin_a), np.array(lin_b)
            cons.append({"type": "ineq", "fun": lambda d: lb + la @ d, "jac": lambda d: la})
        if previous is not None and s.max_speed is not None:
            for e in range(k):
                sl = slice(EPM_PARAMETERS * e, EPM_PARAMETERS * e + 3)
                base = poses.positions[e] - previous.positions[e]
                radius2 = (s.max_speed * dt) ** 2

                def travel(d, sl=sl, base=base, radius2=radius2):
                    v = base + d[sl]
                    return radius2 - v @ v

                def travel_jac(d, sl=sl, base=base):
                    out = np.zeros(n_x)
                    out[sl] = -2 * (base + d[sl])
                    return out
                cons.append({"type": "ineq", "fun": travel, "jac": travel_jac})
        if previous is not None and s.max_turn_rate is not None:
            for e in range(k):
                # u(d) . v - cos(limit) with |u + d t| = sqrt(1 + |d|^2) (t orthonormal, normal to u)
                sl = slice(EPM_PARAMETERS * e + 3, EPM_PARAMETERS * e + 5)
                v = previous.directions[e]
                uv, tv = float(poses.directions[e] @ v), tangent_basis(poses.directions[e]) @ v
                c = np.cos(min(s.max_turn_rate * dt, np.pi))

                def turn(d, sl=sl, uv=uv, tv=tv, c=c):
                    return (uv + tv @ d[sl]) / np.sqrt(1.0 + d[sl] @ d[sl]) - c

                def turn_jac(d, sl=sl, uv=uv, tv=tv):
                    n2 = 1.0 + d[sl] @ d[sl]
                    out = np.zeros(n_x)
                    out[sl] = tv / np.sqrt(n2) - (uv + tv @ d[sl]) * d[sl] / n2 ** 1.5
                    return out
                cons.append({"type": "ineq", "fun": turn, "jac": turn_jac})
        if self._inside(d0, bounds, cons):
            return d0
        res = scipy.optimize.minimize(lambda y: 0.5 * y @ m @ y + g @ y, np.zeros(n_x), jac=lambda y: m @ y + g,
                                      bounds=bounds, constraints=cons, method="SLSQP",
                                      options={"maxiter": 200, "ftol": 1e-14})
        return res.x

    @staticmethod
    def _inside(d, bounds, cons) -> bool:
        for x, (lo, hi) in zip(d, bounds):
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                return False
        return all(np.all(np.asarray(c["fun"](d)) >= 0) for c in cons)

    # -- one step -------------------------------------------------------------------------

    def optimize_step(self, poses: EpmPoses, q, previous: EpmPoses | None, dt: float, iterations: int | None = None):
        """Best poses at the current insertion from `poses` and shape `q` in at most `iterations`
        (default `max_iterations`); returns (poses, equilibrium)."""
        s = self.settings
        eq = self._solve(poses, q)
        r, jac, pts, dpts = self._linearize(eq, poses)
        start = Linearization(r, jac, extra=(eq, pts, dpts))
        margin = self.margin(eq, poses)  # a step never drops it below min_margin (nor below where it starts)

        def linearize(trial: EpmPoses, current: Linearization) -> Linearization:
            """The trial from the current shape; feasible when stable, inside the constraints and
            with its margin at least min(min_margin, the floor). The floor follows every feasible
            trial, accepted or not."""
            nonlocal margin
            teq = self._solve(trial, current.extra[0].q)
            rt, jt, pt, dpt = self._linearize(teq, trial)
            ok = (teq.stable and self.feasible(trial, pt, previous, dt)
                  and self.margin(teq, trial) >= min(s.min_margin, margin))
            margin = self.margin(teq, trial) if ok else margin
            return Linearization(rt, jt, ok, (teq, pt, dpt))

        def step(poses: EpmPoses, current: Linearization, lam: float) -> np.ndarray:
            _, pt, dpt = current.extra
            return self._subproblem(current.jac, current.r, lam, poses, pt, dpt, previous, dt)

        poses, end = levenberg_marquardt(poses, start, linearize, step, lambda poses, d: poses.moved(d),
                                         iterations=s.max_iterations if iterations is None else iterations,
                                         gain_tolerance=1e-8)
        return poses, end.extra[0]

    # -- a whole plan ---------------------------------------------------------------------

    def plan_poses(self, insertions, start: EpmPoses, *, on_step=None) -> list[EpmPoses]:
        """Per-step poses by continuation through `insertions` [m], from `start`.

        Each step inserts under the previous poses, then optimizes them; the shape carried to the
        next step is the follow-through's (`_arrive`), so the reported steps are the planned ones.
        Where that shape breaks a constraint or is unstable (it took another branch), the step is
        optimized again from it."""
        s = self.settings
        insertions = np.asarray(insertions, float)
        q_arrived = np.zeros(self.dep.n_hinges)
        before, out = start, []
        for k, sk in enumerate(insertions):
            q = q_arrived
            if k == 0:
                self.dep.set_insertion(sk)
                for a in np.linspace(0.0, 1.0, 11)[1:]:  # the EPMs come in from afar: their moment ramps up
                    q = self._solve(before, q, a).q
            else:
                for a in np.linspace(0.0, 1.0, s.substeps + 1)[1:]:
                    self.dep.set_insertion(insertions[k - 1] + a * (sk - insertions[k - 1]))
                    q = self._solve(before, q).q
            dt = (sk - insertions[k - 1]) / s.speed if k else 0.0
            previous = before if k else None
            poses, eq = self.optimize_step(before, q, previous, dt)
            planned = self._error(eq.q)
            arrived = self._arrive(k, insertions, q_arrived, before, poses)
            if not self._arrived_as_planned(arrived, poses, planned, previous, dt):
                retry, _ = self.optimize_step(poses, arrived.q, previous, dt)
                again = self._arrive(k, insertions, q_arrived, before, retry)
                if self._score(again, retry, previous, dt) < self._score(arrived, poses, previous, dt):
                    poses, arrived = retry, again
            q_arrived, before = arrived.q, poses
            out.append(poses)
            if on_step is not None:
                on_step(k)
        return out

    def _error(self, q) -> float:
        sigma, pts, _ = self.dep.exposed(q)
        return float(np.max(np.linalg.norm(pts - self.path.points(sigma), axis=1)))

    def _arrived_as_planned(self, arrived, poses, planned: float, previous, dt: float) -> bool:
        """Whether the follow-through reached the planned shape's branch: stable, feasible, and
        its FTL error within 10 % (or 0.1 mm) of the planned one."""
        return (arrived.stable and self.feasible(poses, self.dep.exposed(arrived.q)[1], previous, dt)
                and self._error(arrived.q) <= planned + max(0.1 * planned, 1e-4))

    def _score(self, arrived, poses, previous, dt: float) -> float:
        """Arrival ranking: infeasible or unstable last, then by FTL error."""
        ok = arrived.stable and self.feasible(poses, self.dep.exposed(arrived.q)[1], previous, dt)
        return self._error(arrived.q) + (0.0 if ok else 1e6)

    def evaluate(self, insertions, poses, *, error: PoseError = PoseError(), on_step=None) -> list[EpmStepResult]:
        """Quasi-static follow-through of a pose sequence from rest (as `steps.follow` for fields), with
        `error` applied to every commanded pose."""
        insertions = np.asarray(insertions, float)
        q = np.zeros(self.dep.n_hinges)
        out = []
        for k, pose in enumerate(poses):
            applied = error.apply(pose)
            eq = self._arrive(k, insertions, q, error.apply(poses[k - 1]) if k else None, applied)
            q = eq.q
            out.append(self.step_result(pose, applied, eq))
            if on_step is not None:
                on_step(k)
        return out

    def step_result(self, pose: EpmPoses, applied: EpmPoses, eq) -> EpmStepResult:
        """The step's errors, stability (margin against the EPM-free tentacle) and EPM distances."""
        dep = self.dep
        dep.state.external = applied.dipoles()
        base = step_result(dep, self.path, np.zeros(3), np.zeros(3), eq, self.wall)
        dep.state.external = NO_DIPOLES
        lam0 = dep.zero_field_eigenvalue(eq.q)
        dep.state.external = applied.dipoles()
        set_hinges(dep.state, eq.q)
        lam = base.min_eigenvalue
        margin = 1.0 if np.isinf(lam0) else (lam / lam0 if lam0 > 0 else np.nan)
        tip = field_at(applied, base.shape[-1])[0]
        peak = float(np.max(np.linalg.norm(field_at(applied, base.shape), axis=1)))
        return EpmStepResult(**{f.name: getattr(base, f.name) for f in dataclasses.fields(StepResult)}
                             | {"field": tip, "applied_field": tip, "stability_margin": margin},
                             poses=pose, applied_poses=applied, distances=distances(applied, base.shape),
                             peak_field=peak)

    def plan(self, insertions, start: EpmPoses, *, names=None, on_step=None) -> EpmPlan:
        """Plan the poses for `insertions` [m] from `start`; every number from `evaluate`."""
        t0 = time.perf_counter()
        self.solves = 0
        poses = self.plan_poses(insertions, start, on_step=on_step)
        steps = self.evaluate(insertions, poses)
        worst, rms = overall_error(steps)
        names = tuple(names or [f"epm_{e + 1}" for e in range(len(start))])
        return EpmPlan(self.design, self.path, np.asarray(insertions, float), np.array([s.field for s in steps]),
                       tuple(steps), worst, rms, self.solves, time.perf_counter() - t0, None,
                       bool(np.any(self.chain.model.opt.gravity)), self.wall, tuple(poses), names, start)
