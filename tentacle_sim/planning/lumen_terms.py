"""Contact-aware planning: the lumen wall as a one-sided penalty in the planner's least squares.

With a lumen (`tentacle_sim.anatomy.lumen.Lumen`), the planner adds to each step's follow-the-leader
residual one residual per body sample i (the same arc-length samples sigma_i the FTL error uses):

    c_i     = clearance(x_i, rho_i)          local lumen radius - distance to the centreline - rho_i
    r_i     = w max(0, c0 - c_i) / sqrt(n)    (n: number of samples, as the FTL residual's scale)
    dr_i/dx = -w [c_i < c0] grad c(x_i)^T dx_i/dx / sqrt(n)

with x_i the body centreline point (world) at sigma_i, rho_i the body's outer radius there (the
segment's, or an embedded magnet's where that is larger), c0 >= 0 the required clearance and w the
weight (dimensionless: a violation of 0.1 mm costs as much as a w x 0.1 mm FTL error). dx_i/dx is
the exact implicit-function-theorem sensitivity the FTL residual already uses (point Jacobian
times dq*/dx), grad c the lumen's exact clearance gradient, so the Jacobian block is exact wherever
the clearance is differentiable (not on a centreline, at a tie between two tubes or exactly at
c_i = c0, where the squared penalty is still continuously differentiable).

In a branched lumen the penalty's clearance is measured against the route's corridor (`corridor`:
the branches the desired path runs through, their ancestors and the last one's children), not the
whole tree: a sibling branch the path does not enter counts as wall. Against the whole tree a tip
that strayed into the sibling at a bifurcation sat in a basin of its own, walled off from the
route by the carina's penalty (measured on the shipped bronchial tree: the contact-aware plan to
B111 ended 8.0 mm off the target, in B112); against the corridor the penalty pulls it back across.
The reported clearances (`clearances`, `min_clearance`) stay those of the whole lumen: contact is
physical.

The penalty is zero while every sample keeps c0 from the wall, so a plan that fits is the
free-space plan. Where none does, it minimizes sum_i (c0 - c_i)^2 over the violating samples: for a
linear wall spring of stiffness k whose rest surface lies c0 inside the lumen, the contact force at
sample i is f_i = k max(0, c0 - c_i), so the penalty is sum_i f_i^2 / k^2 (and k / 2 times it the
spring's energy): the planner minimizes the contact. The plan stays a free-space equilibrium (the
wall's reaction is not in the model), so this is a proxy, exact only as contact vanishes.
A step reports `min_clearance` =
min_i c_i [m]; < 0 means the planned body cuts into the wall (contact).

Between the steps: a replay moves the insertion and the field linearly from one step to the next,
and the quasi-static shapes on the way can cut into the wall while both ends are clear (measured on
the shipped tree, the contact-aware plan to B111 with steps only: 0.25 mm clear at its tenth step,
0.36 mm at its eleventh, -0.49 mm a quarter of the way between them). With
`PlanSettings.wall_between_steps` the same penalty is put on the shapes at the planner's
increments between steps (`steps.continuation`'s, the path a replay follows), through
`wall_rows`: a shape a fraction a of the way from step k - 1 to step k feels the field
(1 - a) B_k-1 + a B_k, so its rows' Jacobian in the two fields is (1 - a) and a times that in the
field it feels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tentacle_sim.anatomy.lumen import Lumen
from tentacle_sim.errors import InputError

__all__ = [
    "DEFAULT_CLEARANCE",
    "DEFAULT_WALL_WEIGHT",
    "MAX_CLEARANCE",
    "WallPenalty",
    "body_radius_at",
    "check_lumen_for_plan",
    "corridor",
    "wall_rows",
]

DEFAULT_CLEARANCE = 2e-4
"""Required clearance c0 between the body surface and the wall [m] (0.2 mm)."""
MAX_CLEARANCE = 0.01
"""Largest accepted required clearance [m] (a larger one is in the wrong units: mm read as m)."""
DEFAULT_WALL_WEIGHT = 10.0
"""Weight w of the wall penalty relative to the FTL residual [-]."""


def body_radius_at(design, arcs) -> np.ndarray:
    """Outer body radius [m] at material arc lengths `arcs` from the clamp [m], shape (n,).

    The segment's radius, or an embedded magnet's where the magnet is thicker.
    """
    arcs = np.asarray(arcs, float).reshape(-1)
    out = np.array([design.segment_at(float(a)).diameter / 2.0 for a in arcs])
    for m in design.magnets:
        inside = (arcs >= m.start - 1e-12) & (arcs <= m.end + 1e-12)
        out[inside] = np.maximum(out[inside], m.diameter / 2.0)
    return out


@dataclass(frozen=True, eq=False)
class WallPenalty:
    """The one-sided wall penalty of a lumen for one design (see the module docstring).

    Attributes:
        lumen: The lumen (world frame).
        design: The tentacle design (for the body radius along it).
        clearance: Required clearance c0 [m] >= 0.
        weight: Weight w [-] > 0.
        file: The lumen file (for outputs), or None.
        corridor: The part of `lumen` the penalty measures against (`corridor`), or None (all of it).
    """

    lumen: Lumen
    design: object
    clearance: float = DEFAULT_CLEARANCE
    weight: float = DEFAULT_WALL_WEIGHT
    file: str | None = None
    corridor: Lumen | None = None

    def clearances(self, points: np.ndarray, arcs: np.ndarray) -> np.ndarray:
        """c_i [m] of body points (n, 3) at material arcs (n,)."""
        radius = body_radius_at(self.design, arcs)
        return np.asarray(self.lumen.clearance(points), float) - radius

    def residual(self, points: np.ndarray, arcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unscaled residuals w max(0, c0 - c_i) (n,) and their point gradients dr_i/dx_i (n, 3), with
        c_i measured against the corridor."""
        c, grad = (self.corridor or self.lumen).clearance_gradient(points)
        c = c - body_radius_at(self.design, arcs)
        short = self.clearance - c
        active = short > 0
        r = self.weight * np.where(active, short, 0.0)
        return r, -self.weight * active[:, None] * grad

    def min_clearance(self, points: np.ndarray, arcs: np.ndarray) -> float:
        """min_i c_i [m]."""
        return float(np.min(self.clearances(points, arcs)))


def corridor(lumen: Lumen, path, spacing: float = 2.5e-4) -> Lumen:
    """The sub-tree of `lumen` a desired path runs through: the branch the path's end is deepest in,
    its ancestors and its children (so that a tip pushed past the path's end is not walled in), and
    the ancestors of any branch holding a path point (sampled every `spacing` [m]) that lies outside
    those; so the whole path lies in its corridor. An unbranched lumen is its own corridor.
    """
    if len(lumen.branches) == 1:
        return lumen
    points = path.sample(spacing)
    where = lumen.locate(points)
    last = lumen.branches[int(where.branch[-1])].name
    keep = set(lumen.path_to(last)) | {b.name for b in lumen.children(last)}

    def sub(names):
        return dataclasses.replace(lumen, branches=tuple(b for b in lumen.branches if b.name in names),
                                   mesh_file=None)

    outside = np.asarray(sub(keep).clearance(points)) < 0.0
    for i in dict.fromkeys(where.branch[outside].tolist()):
        keep |= set(lumen.path_to(lumen.branches[i].name))
    return sub(keep)


def check_lumen_for_plan(lumen: Lumen, lumen_file: str, design, design_file: str, path, path_file: str,
                         length: float) -> None:
    """Refuse (`InputError`) an exit outside the lumen or a desired path leaving it.

    Args:
        lumen: The lumen.
        lumen_file: Its file (for messages).
        design: The design; its `base_position` is the introducer exit.
        design_file: The design file (for messages).
        path: The desired path (world frame).
        path_file: The path file (for messages).
        length: The deployed length [m]: the path is checked up to it.
    """
    exit_position = np.asarray(design.base_position, float)
    if float(lumen.clearance(exit_position[None])[0]) < 0:
        raise InputError(lumen_file, "lumen", f"a lumen containing the introducer exit (the base_position of "
                         f"{design_file}, {np.round(exit_position, 9).tolist()} m)",
                         f"<exit {-float(lumen.clearance(exit_position[None])[0]) * 1e3:.4g} mm outside "
                         f"{lumen.name!r}>")
    points = path.sample(2.5e-4, up_to=length)
    c = np.asarray(lumen.clearance(points), float)
    bad = np.flatnonzero(c < 0)
    if bad.size:
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        i = int(bad[0])
        raise InputError(path_file, "path", f"a path inside the lumen {lumen.name!r} of {lumen_file}",
                         f"<it leaves the lumen {arc[i] * 1e3:.4g} mm from the exit, at "
                         f"{np.round(points[i], 6).tolist()}, by {-c[i] * 1e3:.4g} mm>")


def wall_rows(dep, wall: WallPenalty, q: np.ndarray, b: np.ndarray, extra_coupling=None, n_extra: int = 0
              ) -> tuple[np.ndarray, np.ndarray]:
    """The wall penalty's rows at the equilibrium `q` [rad] under the field `b` [T] it feels, at the
    deployment's current insertion, and their exact Jacobian.

    The rows are `WallPenalty.residual`'s over the FTL samples, scaled by 1/sqrt(n samples) as the
    planner's step rows are; the Jacobian's first 3 columns are d/dB, then `n_extra` columns of
    further parameters p (e.g. the magnetization's), whose coupling d2U/dq dp, shape (n_hinges,
    n_extra), `extra_coupling()` returns at the kinematics of `q`; all through the
    implicit-function-theorem sensitivity of the equilibrium. Where no sample is closer than the
    clearance the rows are zero and so is the Jacobian (nothing else is computed).

    Args:
        dep: The `planning.deployment.Deployment`, at the insertion of `q`.
        wall: The penalty.
        q: Equilibrium hinge angles [rad], shape (n_hinges,).
        b: The field the body feels [T], shape (3,).
        extra_coupling: A callable giving the further parameters' coupling, or None.
        n_extra: Its number of columns (0 without it).

    Returns:
        (rows (n,), Jacobian (n, 3 + n_extra)).
    """
    from tentacle_sim.chain.energy import hessian
    from tentacle_sim.planning.sensitivity import equilibrium_sensitivity, field_coupling, point_jacobian

    sigma, points, arcs = dep.exposed(q)
    scale = 1.0 / np.sqrt(sigma.size)
    r, grad = wall.residual(points, arcs)
    n_x = 3 + n_extra
    jac = np.zeros((r.size, n_x))
    free = dep.free()
    if not np.any(r) or not free.any():
        return r * scale, jac
    coupling = field_coupling(dep.state)  # the kinematics are q's (dep.points set them)
    if extra_coupling is not None:
        coupling = np.hstack([coupling, extra_coupling()])
    h = hessian(dep.state, q, b)[np.ix_(free, free)]
    jp = point_jacobian(dep.state, arcs, points)
    jp = jp.reshape(-1, jp.shape[-1])[:, free]
    dpoints = (jp @ equilibrium_sensitivity(h, coupling[free])).reshape(sigma.size, 3, n_x)
    return r * scale, np.einsum("ni,nix->nx", grad, dpoints) * scale
