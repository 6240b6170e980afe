"""Co-design of the magnetization directions with the EPM poses (`plan --actuator epm --optimize-magnetization`).

A joint Levenberg-Marquardt over every step's EPM poses (5 numbers per EPM and step, as
`epm_planner`) and the magnetization directions p shared by all steps (`magnetization`), from the
per-step plan. The residual stacks every step's FTL residual of the follow-through (the one the
scenario replays: insertion and pose move together between steps), each over sqrt(K), as the
homogeneous planner's `refine_with_magnetization`.

The EPMs act on the tentacle's moving moments m_a (`magnet_points.field_points`), which are linear
in the directions: m_a = R_a sum_g C_ag n_g(p) (R_a the carrier's rotation; a magnet's C is its
Br/mu0 V, a magnetized segment's the strength it puts into the body). With U = -sum_a m_a . B(p_a)
and dU/dq = J^T g (`epm` module docstring) only the moments move with p:

    d2U/dq_j dp = sum_a [ (a_j x dm_a/dp) . g_m,a + (a_j x (p_a - anchor_j)) . dg_p,a/dp ]
    g_m,a = -B(p_a),   dg_p,a/dp = -G(p_a) dm_a/dp

(exact; the magnet-magnet interaction adds `sensitivity.interaction_coupling`). Each step's
equilibrium depends on its own pose and p only, so its Jacobian block is the IFT's
-H^-1 [d2U/dq dx_k, d2U/dq dp].

Constraints are those of the per-step planner, kept exactly at every accepted iterate: each centre
in the workspace box (bounds), at least the minimum distance from the sampled tentacle of its step
(linearized with the points' exact sensitivities, now also in p) and the lumen wall, the travel
ball and turn cone between consecutive steps (both poses move), every equilibrium stable with its
margin at least `min_margin` (or where the refinement found it). A trial that breaks any of them
is rejected like one that does not lower the error.
"""

from __future__ import annotations

import dataclasses
import functools
from types import SimpleNamespace

import numpy as np
import scipy.optimize

from tentacle_sim.chain.energy import ChainState, hessian, set_hinges
from tentacle_sim.chain.magnet_points import MagneticPoints, field_points
from tentacle_sim.planning.epm import (EPM_PARAMETERS, EpmPoses, epm_coupling, field_at, field_point_jacobian,
                                       tangent_basis)
from tentacle_sim.planning.epm_planner import distance_rows, wall_rows
from tentacle_sim.planning.magnetization import DirectionParameters, design_with_directions
from tentacle_sim.planning.least_squares import Linearization, damped_normal_equations, levenberg_marquardt
from tentacle_sim.planning.sensitivity import equilibrium_sensitivity, interaction_coupling, point_jacobian

__all__ = ["DirectedPoints", "DirectedState", "magnetization_coupling", "EpmCoDesign"]


class DirectedPoints:
    """The chain's moving moments as a linear function of the magnetization parameters.

    Args:
        chain: The chain (its layout places the points).
        params: The directions being optimized.
    """

    def __init__(self, chain, params: DirectionParameters):
        self.params = params
        ex, ez = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
        columns, base = [], None
        for g in range(len(params.groups)):
            # moments are linear in the directions: group g along z, the others along x
            dirs = np.array([ez if i == g else ex for i in range(len(params.groups))])
            design = design_with_directions(chain.design, {(grp.kind, grp.index): n
                                                           for grp, n in zip(params.groups, dirs)})
            # what `field_points` reads of a chain carrying that design, without compiling one
            probe = SimpleNamespace(design=design, layout=chain.layout, magnet_offsets=chain.magnet_offsets,
                                    root_body_id=chain.root_body_id, body_ids=chain.body_ids,
                                    moments_local=np.einsum("gb,gi->bi", params.strength, dirs))
            pts = field_points(probe)
            if base is not None and not np.array_equal(pts.body, base.body):
                raise ValueError("field points change with the magnetization directions")
            base = pts
            columns.append(pts.moments_local[:, 2])
        self.structure = base
        self.coefficients = np.array(columns).T  # C_ag [A m^2], (n_points, n_groups)

    def points(self, p: np.ndarray) -> MagneticPoints:
        """The moving moments for directions p."""
        return dataclasses.replace(self.structure, moments_local=self.coefficients @ self.params.directions(p))

    def moments_jacobian(self, p: np.ndarray) -> np.ndarray:
        """d m_a/dp in the carriers' frames [A m^2], shape (n_points, 3, size)."""
        return np.einsum("ag,gip->aip", self.coefficients, self.params.direction_jacobian(p))


class DirectedState(ChainState):
    """A `ChainState` whose external dipoles act on `directed` moments (those of the directions
    being optimized) instead of the chain's own."""

    directed: MagneticPoints | None = None

    @property
    def field_points(self) -> MagneticPoints:
        return self.directed if self.directed is not None else super().field_points

    @classmethod
    def of(cls, state: ChainState) -> "DirectedState":
        return cls(state.chain, state.data, state.gravity, state.interacting, state.external)


def magnetization_coupling(state: ChainState, poses: EpmPoses, dmoments_local: np.ndarray) -> np.ndarray:
    """d2U/dq dp of the EPMs' field [N m/rad per unit p] (module docstring), shape (n_hinges, size).

    Args:
        state: Chain at the equilibrium's kinematics; `state.field_points` are the moments at p.
        poses: The EPMs.
        dmoments_local: d m_a/dp in the carriers' frames, shape (n_points, 3, size).
    """
    pts = state.field_points
    n_p = dmoments_local.shape[2]
    if len(pts) == 0:
        return np.zeros((state.chain.stiffness.size, n_p))
    positions, _ = pts.world(state.data)
    rot = state.data.xmat[pts.body_ids].reshape(-1, 3, 3)
    dm = np.einsum("aij,ajp->aip", rot, dmoments_local)
    b = field_at(poses, positions)
    g = poses.dipoles().gradient_at(positions)  # G[a, i, j] = dB_i/dx_j
    out = np.zeros((state.chain.stiffness.size, n_p))
    for k in range(n_p):
        jac = field_point_jacobian(state, positions, dm[:, :, k])  # its moment rows: a_j x dm_a
        force = np.concatenate([-np.einsum("aij,aj->ai", g, dm[:, :, k]), -b], axis=1)  # (dg_p/dp, g_m)
        out[:, k] = jac.T @ force.reshape(-1)
    return out


class EpmCoDesign:
    """The joint refinement of an EPM plan's poses and the magnetization directions.

    Args:
        planner: The `EpmPlanner` that made the per-step plan (its chain, path, settings, wall);
            its state's EPM field acts on the directions being optimized while this runs.
        params: The directions being optimized (start: the design's).
    """

    def __init__(self, planner, params: DirectionParameters):
        self.planner = planner
        self.params = params
        self.points = DirectedPoints(planner.chain, params)
        dep = planner.dep
        if not isinstance(dep.state, DirectedState):
            dep.state = DirectedState.of(dep.state)
        self.state = dep.state
        self.design_at = functools.partial(params.design, planner.chain.design)

    def set_directions(self, p: np.ndarray) -> None:
        """Make the chain's state feel directions p (the EPMs' field and the interaction)."""
        self.state.directed = self.points.points(p)
        self.state.redirect_magnets(self.design_at(p))

    # -- all steps at once ----------------------------------------------------------------

    def _linearize(self, eq, poses: EpmPoses, p, dmoments):
        """(r, dr/d(x_k, p), points, d points/d(x_k, p)) of one step (as `EpmPlanner._linearize`)."""
        pl, dep = self.planner, self.planner.dep
        r, sigma, pts, arcs, wall_grad, scale = pl.residual(eq.q)
        free = dep.free()
        n_x = EPM_PARAMETERS * len(poses) + p.size
        if not free.any():
            return r, np.zeros((r.size, n_x)), pts, np.zeros((sigma.size, 3, n_x))
        dep.state.external = poses.dipoles()
        h = hessian(dep.state, eq.q, np.zeros(3))[np.ix_(free, free)]
        set_hinges(dep.state, eq.q)
        coupling = np.hstack([epm_coupling(dep.state, poses),
                              magnetization_coupling(dep.state, poses, dmoments)
                              + interaction_coupling(dep.state, eq.q, self.design_at, p)])[free]
        jp = point_jacobian(dep.state, arcs, pts)[:, :, free]
        dpts = np.einsum("nij,jx->nix", jp, equilibrium_sensitivity(h, coupling))
        jac = scale * dpts.reshape(-1, n_x)
        if wall_grad is not None:
            jac = np.vstack([jac, scale * np.einsum("ni,nix->nx", wall_grad, dpts)])
        return r, jac, pts, dpts

    def stacked(self, insertions, poses: list[EpmPoses], p):
        """Every step of the follow-through for `poses` and directions p: (r, J, per-step points,
        d points/dx (full x), equilibria, margins)."""
        pl = self.planner
        self.set_directions(p)
        dmoments = self.points.moments_jacobian(p)
        n_steps, n_e = len(insertions), EPM_PARAMETERS * len(poses[0])
        n_x = n_e * n_steps + p.size
        q = np.zeros(pl.dep.n_hinges)
        rows, jacs, pts, dpts, eqs, margins = [], [], [], [], [], []
        for k, pose in enumerate(poses):
            eq = pl._arrive(k, insertions, q, poses[k - 1] if k else None, pose)
            q = eq.q
            r, jac, pt, dpt = self._linearize(eq, pose, p, dmoments)
            full = np.zeros((r.size, n_x))
            full[:, n_e * k:n_e * (k + 1)] = jac[:, :n_e]
            full[:, n_e * n_steps:] = jac[:, n_e:]
            dfull = np.zeros((dpt.shape[0], 3, n_x))
            dfull[:, :, n_e * k:n_e * (k + 1)] = dpt[:, :, :n_e]
            dfull[:, :, n_e * n_steps:] = dpt[:, :, n_e:]
            rows.append(r / np.sqrt(n_steps))
            jacs.append(full / np.sqrt(n_steps))
            pts.append(pt)
            dpts.append(dfull)
            eqs.append(eq)
            margins.append(pl.margin(eq, pose))
        return np.concatenate(rows), np.vstack(jacs), pts, dpts, eqs, margins

    def _constraints(self, poses: list[EpmPoses], pts, dpts, dts, n_x: int):
        """Bounds and linearized / exact constraints of the joint step (module docstring)."""
        s, pl = self.planner.settings, self.planner
        k_e = len(poses[0])
        n_e = EPM_PARAMETERS * k_e
        lo, hi = s.workspace
        bounds = [(None, None)] * n_x
        lin_a, lin_b, cons = [], [], []
        for k, pose in enumerate(poses):
            for e, centre in enumerate(pose.positions):
                base = n_e * k + EPM_PARAMETERS * e
                for i in range(3):
                    bounds[base + i] = (lo[i] - centre[i], hi[i] - centre[i])
                rows, offsets = distance_rows(centre, base, pts[k], dpts[k], s.min_distance)
                lin_a += rows
                lin_b += offsets
            wall = pl._lumen_distance(pose.positions)
            if wall is not None:
                rows, offsets = wall_rows(wall, n_e * k, n_x, s.min_distance)
                lin_a += rows
                lin_b += offsets
        if lin_a:
            la, lb = np.array(lin_a), np.array(lin_b)
            cons.append({"type": "ineq", "fun": lambda d: lb + la @ d, "jac": lambda d: la})
        for k in range(1, len(poses)):
            for e in range(k_e):
                a = slice(n_e * k + EPM_PARAMETERS * e, n_e * k + EPM_PARAMETERS * e + 3)
                b = slice(n_e * (k - 1) + EPM_PARAMETERS * e, n_e * (k - 1) + EPM_PARAMETERS * e + 3)
                if s.max_speed is not None:
                    cons.append(_travel(a, b, poses[k].positions[e] - poses[k - 1].positions[e],
                                        (s.max_speed * dts[k - 1]) ** 2, n_x))
                if s.max_turn_rate is not None:
                    cons.append(_turn(slice(a.stop, a.stop + 2), slice(b.stop, b.stop + 2), poses[k].directions[e],
                                      poses[k - 1].directions[e], np.cos(min(s.max_turn_rate * dts[k - 1], np.pi)),
                                      n_x))
        return bounds, cons

    def _step(self, jac, r, lam, poses, pts, dpts, dts):
        """The damped Gauss-Newton step under the constraints."""
        n_x = jac.shape[1]
        m, g, d0 = damped_normal_equations(jac, r, lam)
        bounds, cons = self._constraints(poses, pts, dpts, dts, n_x)
        if self.planner._inside(d0, bounds, cons):
            return d0
        # the model's decrease is tiny in SI units (mm^2 of error): scale it to order one, or SLSQP's
        # tolerance stops it at d = 0
        w = 1.0 / max(abs(float(g @ d0)), 1e-300)
        res = scipy.optimize.minimize(lambda y: w * (0.5 * y @ m @ y + g @ y), np.zeros(n_x),
                                      jac=lambda y: w * (m @ y + g), bounds=bounds, constraints=cons,
                                      method="SLSQP", options={"maxiter": 200, "ftol": 1e-12})
        return res.x

    def refine(self, insertions, poses: list[EpmPoses], iterations: int, *, on_iteration=None):
        """Joint Levenberg-Marquardt from `poses` and the params' initial directions; returns
        (directions p, poses). The state feels p on return."""
        s, pl = self.planner.settings, self.planner
        insertions = np.asarray(insertions, float)
        dts = np.diff(insertions) / s.speed
        n_e = EPM_PARAMETERS * len(poses[0])
        n_steps = len(poses)

        def linearize(point: tuple[list[EpmPoses], np.ndarray], current: Linearization | None) -> Linearization:
            """At point = (poses per step, directions p); `extra` = (points, their Jacobians, margins).
            A trial (from `current`) is feasible when every equilibrium is stable, every step's
            poses keep the constraints and every margin is at least min(min_margin, the current one)."""
            poses, p = point
            r, jac, pts, dpts, eqs, margins = self.stacked(insertions, poses, p)
            ok = current is None or (all(eq.stable for eq in eqs) and all(
                pl.feasible(poses[k], pts[k], poses[k - 1] if k else None, dts[k - 1] if k else 0.0)
                and margins[k] >= min(s.min_margin, current.extra[2][k]) for k in range(n_steps)))
            return Linearization(r, jac, ok, (pts, dpts, margins))

        def step(point: tuple[list[EpmPoses], np.ndarray], current: Linearization, lam: float) -> np.ndarray:
            pts, dpts, _ = current.extra
            return self._step(current.jac, current.r, lam, point[0], pts, dpts, dts)

        def move(point: tuple[list[EpmPoses], np.ndarray], d: np.ndarray) -> tuple[list[EpmPoses], np.ndarray]:
            """Every step's poses moved by its block of d, the directions by the last block (renormalized)."""
            poses, p = point
            return ([pose.moved(d[n_e * k:n_e * (k + 1)]) for k, pose in enumerate(poses)],
                    self.params.normalized(p + d[n_e * n_steps:]))

        start = (list(poses), self.params.initial.copy())
        (poses, p), _ = levenberg_marquardt(start, linearize(start, None), linearize, step, move,
                                            iterations=iterations, gain_tolerance=1e-7, stop_at_zero_jacobian=False,
                                            on_iteration=on_iteration)
        self.set_directions(p)
        return p, poses


def _travel(a: slice, b: slice, base: np.ndarray, radius2: float, n_x: int) -> dict:
    """|base + d[a] - d[b]|^2 <= radius2: the travel ball between two steps' centres (both move)."""
    def fun(d):
        v = base + d[a] - d[b]
        return radius2 - v @ v

    def jac(d):
        v = base + d[a] - d[b]
        out = np.zeros(n_x)
        out[a] -= 2 * v
        out[b] += 2 * v
        return out
    return {"type": "ineq", "fun": fun, "jac": jac}


def _turn(a: slice, b: slice, u: np.ndarray, v: np.ndarray, cos_limit: float, n_x: int) -> dict:
    """u(d[a]) . v(d[b]) >= cos_limit: the turn cone between two steps' moments (both turn), with
    u(d) = (u + T_u d)/sqrt(1 + |d|^2) (`epm.turned`)."""
    tu, tv = tangent_basis(u), tangent_basis(v)

    def parts(d):
        da, db = d[a], d[b]
        x, y = u + da @ tu, v + db @ tv
        na, nb = np.sqrt(1.0 + da @ da), np.sqrt(1.0 + db @ db)
        return da, db, x, y, na, nb

    def fun(d):
        _, _, x, y, na, nb = parts(d)
        return (x @ y) / (na * nb) - cos_limit

    def jac(d):
        da, db, x, y, na, nb = parts(d)
        c = x @ y
        out = np.zeros(n_x)
        out[a] = (tu @ y) / (na * nb) - c * da / (na ** 3 * nb)
        out[b] = (tv @ x) / (na * nb) - c * db / (na * nb ** 3)
        return out
    return {"type": "ineq", "fun": fun, "jac": jac}
