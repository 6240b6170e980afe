"""What a person reads off a tentacle: bend and twist per magnet, tip position, centreline."""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import CLAMP, Chain
from tentacle_sim.constants import MU0
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.geometry.path import DesiredPath, exposed_samples
from tentacle_sim.chain.energy import ChainState, hessian
from tentacle_sim.chain.native_hessian import definite_sign
from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.magnetics.sources import MAX_FIELD

if TYPE_CHECKING:
    from tentacle_sim.anatomy.lumen import Lumen
    from tentacle_sim.chain.insertion import Introducer

__all__ = ["swing_twist", "MagnetPose", "magnet_poses", "centreline", "centreline_at", "tip_position",
           "quat_of_matrix", "path_distance", "ftl_error", "contact_force", "FrameMetrics"]


def quat_of_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, shape (3, 3)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def swing_twist(q_rel: np.ndarray) -> tuple[float, float]:
    """Bend and twist [rad] of the rotation `q_rel` (w, x, y, z) from rest, about local z.

    Q = Q_swing * Q_twist, Q_twist about d3 by psi in (-pi, pi], Q_swing about an axis normal to
    d3 by theta >= 0 (the angle between the rest and current tangent).

    Returns:
        (theta, psi) [rad].
    """
    w, x, y, z = q_rel
    psi = 2.0 * np.arctan2(z, w)
    psi = (psi + np.pi) % (2 * np.pi) - np.pi
    if psi <= -np.pi:
        psi += 2 * np.pi
    # the tangent d3 is rotated only by the swing: cos(theta) = R[2, 2]
    r22 = 1.0 - 2.0 * (x * x + y * y)
    theta = float(np.arccos(np.clip(r22, -1.0, 1.0)))
    return theta, float(psi)


@dataclass(frozen=True)
class MagnetPose:
    """Per-magnet result.

    Attributes:
        name: Magnet name.
        bend: theta [rad].
        twist: psi [rad].
        position: Centre, world frame [m], shape (3,).
        moment: The magnet's own dipole moment (Br/mu0 V n), world frame [A m^2], shape (3,).
    """

    name: str
    bend: float
    twist: float
    position: np.ndarray
    moment: np.ndarray


def _rest_rotation(chain: Chain) -> np.ndarray:
    return quat_to_matrix(chain.design.base_quaternion)


class _Arcs:
    """Material arc length -> the body holding it, for one chain: arcs before the first joint lie on
    the clamp (or the insertion carriage, the root body), from arc 0."""

    def __init__(self, chain: Chain, starts: np.ndarray | None = None, root: int | None = None):
        self.starts = np.array([b.start for b in chain.layout.bodies]) if starts is None else starts
        root = chain.root_body_id if root is None else root
        self.ids = np.concatenate([[root], chain.body_ids]).astype(np.intp)  # by searchsorted(..., "right")
        self.origins = np.concatenate([[0.0], self.starts])

    def points(self, data: mujoco.MjData, arcs: np.ndarray) -> np.ndarray:
        """Centreline points (n, 3) [m] at material arcs (n,) [m] (`centreline_at`)."""
        k = np.searchsorted(self.starts, arcs, side="right")
        ids = self.ids[k]
        # take: a fraction of fancy indexing's cost on rows of these small arrays
        return data.xpos.take(ids, axis=0) + (arcs - self.origins[k])[:, None] * data.xmat.take(ids, axis=0)[:, 2::3]


class _MagnetFrames:
    """What `magnet_poses` and the metrics need of a chain, computed once: body ids, offsets, moments,
    rest frame, the bodies' arcs."""

    def __init__(self, chain: Chain):
        self.names = tuple(m.name for m in chain.design.magnets)
        self.rest_t = _rest_rotation(chain).T
        self.body_ids = chain.magnet_body_ids
        self.offsets = chain.magnet_offsets()
        self.off_clamp = [i for i, b in enumerate(chain.layout.magnet_bodies) if b != CLAMP]
        self.identities = np.tile([1.0, 0.0, 0.0, 0.0], (len(self.names), 1))
        self.moments = np.array([m.remanence / MU0 * m.volume * np.asarray(m.direction, dtype=float)
                                 for m in chain.design.magnets]).reshape(-1, 3)
        self.carried = np.stack([self.offsets, self.moments], axis=1)  # (n, 2, 3): what turns with each body
        self.arcs = _Arcs(chain)

    def angles(self, data: mujoco.MjData) -> tuple[list[float], list[float]]:
        """Bend and twist [rad] of each magnet, one float each (`swing_twist`'s arithmetic)."""
        rel = np.matmul(self.rest_t, data.xmat.take(self.body_ids, axis=0).reshape(-1, 3, 3)).reshape(-1, 9)
        quats = self.identities.copy()  # a magnet on the clamp stays at rest: bend and twist 0
        for i in self.off_clamp:
            mujoco.mju_mat2Quat(quats[i], rel[i])
        w, x, y, z = quats.T
        # numpy's arctan2 and arccos, one call each, as `swing_twist` (math's round differently)
        r22 = [min(max(1.0 - 2.0 * (a * a + b * b), -1.0), 1.0) for a, b in zip(x.tolist(), y.tolist())]
        bend = np.arccos(r22).tolist()
        twist = []
        for half in np.arctan2(z, w).tolist():
            psi = (2.0 * half + math.pi) % (2 * math.pi) - math.pi
            twist.append(psi + 2 * math.pi if psi <= -math.pi else psi)
        return bend, twist

    def poses(self, data: mujoco.MjData) -> list[MagnetPose]:
        theta, psi = self.angles(data)
        rots = data.xmat.take(self.body_ids, axis=0).reshape(-1, 3, 3)
        turned = np.einsum("nij,nkj->nki", rots, self.carried)  # each magnet's offset and moment, in one call
        positions = data.xpos.take(self.body_ids, axis=0) + turned[:, 0]
        moments = turned[:, 1]
        return [MagnetPose(name, theta[i], psi[i], positions[i], moments[i]) for i, name in enumerate(self.names)]


_FRAMES: dict[int, tuple[weakref.ref, _MagnetFrames]] = {}


def _magnet_frames(chain: Chain) -> _MagnetFrames:
    """The chain's `_MagnetFrames`, kept while the chain lives (by identity: a Chain is not hashable)."""
    hit = _FRAMES.get(id(chain))
    if hit is not None and hit[0]() is chain:
        return hit[1]
    if len(_FRAMES) > 64:  # chains come and go (ensembles): drop the dead ones
        for key in [k for k, (ref, _) in _FRAMES.items() if ref() is None]:
            del _FRAMES[key]
    frames = _MagnetFrames(chain)
    _FRAMES[id(chain)] = (weakref.ref(chain), frames)
    return frames


def magnet_poses(chain: Chain, data: mujoco.MjData) -> list[MagnetPose]:
    """Bend, twist, position and moment of each magnet (kinematics must be current).

    A magnet flush with the clamp is part of it (see `tentacle_sim.chain.builder.CLAMP`): bend and twist
    0, position the clamp's (or the insertion carriage's) frame plus its offset along the axis.
    """
    return _magnet_frames(chain).poses(data)


def centreline(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Polyline proximal end -> joints -> tip, world frame [m], shape (nbody + 2, 3).

    The proximal end is the clamp, or the insertion carriage when the tentacle is deployed
    through an introducer (then part of the polyline lies inside the introducer).
    """
    root = chain.root_body_id
    tip = data.site("tip").xpos
    return np.vstack([data.xpos[root], data.xpos[chain.body_ids], tip])


def tip_position(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Tip of the tentacle, world frame [m], shape (3,)."""
    return data.site("tip").xpos.copy()


def centreline_at(chain: Chain, data: mujoco.MjData, arcs: np.ndarray) -> np.ndarray:
    """Centreline points at material arc lengths `arcs` from the proximal end [m], world frame.

    A point on body b lies on b's local z axis, ``arc - start_b`` from its joint; arcs before the
    first joint lie on the clamp (or the insertion carriage). Kinematics must be current.

    Args:
        chain: The chain.
        data: Its data, kinematics computed.
        arcs: Material arc lengths in [0, total length] [m], shape (n,).

    Returns:
        Points [m], shape (n, 3).
    """
    return _magnet_frames(chain).arcs.points(data, np.asarray(arcs, dtype=float).reshape(-1))


def _centreline_at(chain: Chain, data: mujoco.MjData, arcs: np.ndarray, starts: np.ndarray,
                   root: int | None = None) -> np.ndarray:
    """`centreline_at` with the bodies' start arcs [m] (and the root's body id) given by the caller."""
    return _Arcs(chain, starts, root).points(data, np.asarray(arcs, dtype=float).reshape(-1))


class _Polyline:
    """A fixed polyline (n, 3) [m], its segments precomputed for `distance`."""

    def __init__(self, path: np.ndarray):
        path = np.array(path, dtype=float)  # a copy: its segments stay the ones precomputed here
        self.start = path[:-1]
        self.step = path[1:] - path[:-1]
        self.squared = np.maximum(np.einsum("ij,ij->i", self.step, self.step), 1e-30)

    def distance(self, point: np.ndarray) -> float:
        """Distance [m] from `point` (3,) [m] to the polyline."""
        t = np.einsum("ij,ij->i", point - self.start, self.step) / self.squared
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # np.clip(t, 0, 1), without its overhead
        gap = self.start + t[:, None] * self.step - point
        return math.sqrt(_squared_norms(gap).min())  # the min of the norms, one root


def path_distance(point: np.ndarray, path: np.ndarray) -> float:
    """Distance from `point` to the polyline `path` [m], shape (n, 3)."""
    return _Polyline(path).distance(np.asarray(point, dtype=float))


def ftl_error(chain: Chain, data: mujoco.MjData, path: DesiredPath, exposed: float) -> float:
    """Follow-the-leader error [m]: max over the exposed body of |body(sigma) - P(sigma)|.

    sigma is the arc length from the introducer exit (body) and from the path's first point
    (path), sampled every half link length on [0, exposed]; body points beyond the path's end
    are compared with its end point. Kinematics must be current.
    """
    return _ftl_error(_magnet_frames(chain).arcs, data, path, exposed, chain.design.total_length,
                      0.5 * chain.design.link_length)


def _ftl_error(arcs: _Arcs, data: mujoco.MjData, path: DesiredPath, exposed: float, length: float,
               spacing: float) -> float:
    """`ftl_error` of a body `length` [m] long, sampled every `spacing` [m]."""
    sigma = exposed_samples(exposed, spacing)  # as the planner measures it
    gap = arcs.points(data, length - exposed + sigma) - path.points(np.minimum(sigma, path.length))
    return math.sqrt(_squared_norms(gap).max())  # the max of the norms, one root


def _squared_norms(rows: np.ndarray) -> np.ndarray:
    """|row|^2 of each row (n, 3): np.linalg.norm's sum, in its order, at half the cost of a reduction."""
    sq = rows * rows
    return sq[:, 0] + sq[:, 1] + sq[:, 2]


def contact_force(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Sum of the normal contact forces [N] (the tentacle only touches obstacles)."""
    total = 0.0
    wrench = np.zeros(6)
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, wrench)
        total += abs(wrench[0])
    return total


class FrameMetrics:
    """Computes the metric vector of one frame (names from `expectations.metric_names`)."""

    def __init__(self, names: Sequence[str], chain: Chain, introducer: Introducer | None, stability_interval: float,
                 *, path: np.ndarray | None = None, lumen: Lumen | None = None,
                 deployed_length: float | None = None):
        """
        Args:
            names: Metric names, in order (`scenario.expectations.metric_names`).
            chain: The chain whose data `compute` reads.
            introducer: The introducer, or None.
            stability_interval: Time between stability checks [s].
            path: Desired path points (n, 3) [m], world frame, or None.
            lumen: The lumen the run is in, or None.
            deployed_length: The longest exposed length [m] (the target is the path point this
                far from the exit, or the path's end); None: the path's end.
        """
        self.names = tuple(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.chain = chain
        self.path = path
        self.path_curve = DesiredPath.from_points(self.path) if self.path is not None else None
        # the target: where the deployment ends on the path, at the longest exposed length
        self.target = (None if self.path is None else
                       self.path_curve.points(np.array([min(deployed_length or np.inf, self.path_curve.length)]))[0])
        self.introducer = introducer
        self.axis = quat_to_matrix(chain.design.base_quaternion)[:, 2]  # the introducer's axis, fixed
        self.state = ChainState.create(chain)
        self.stability_interval = stability_interval
        self.last_check = -np.inf
        self.stable = 1.0
        self.lumen = lumen
        # what every frame reads, looked up once: the magnets' frames, the bodies' arcs, the row's slots
        self._magnets = _magnet_frames(chain)
        self._arcs = self._magnets.arcs
        slot = self.index.__getitem__
        magnets = self._magnets.names
        row = ([f"{n}.bend_deg" for n in magnets] + [f"{n}.twist_deg" for n in magnets]
               + [f"{n}.abs_twist_deg" for n in magnets] + [f"tip.{axis}" for axis in "xyz"]
               + ["field.magnitude", "contact.force"] + (["path.error", "ftl.error"] if path is not None else []))
        self._slots = np.array([slot(n) for n in row], dtype=np.intp)  # `values` fills them in this order
        self._blank = np.full(len(self.names), np.nan)
        self._tip_site = int(chain.model.site("tip").id)
        self._base = np.asarray(chain.design.base_position, dtype=float)
        self._length = float(chain.design.total_length)
        self._spacing = 0.5 * chain.design.link_length  # the FTL error's samples, as the planner's
        self._polyline = _Polyline(path) if path is not None else None  # as given (duplicate points too)
        if self.lumen is not None:
            from tentacle_sim.chain.lumen_wall import WALL_NAME, BodySamples

            self.samples = BodySamples(chain.design)
            names = [chain.model.geom(i).name for i in range(chain.model.ngeom)]
            self.wall_ids = np.array([i for i, n in enumerate(names) if n.startswith(WALL_NAME)], dtype=int)
            # the wall force the body can physically make is affine in |B| (lumen_wall.contact_force_bound)
            from tentacle_sim.chain.lumen_wall import contact_force_bound

            timeconst = lumen.wall.timeconst_at(chain.model.opt.timestep)
            self._force_bound = contact_force_bound(chain.design, 0.0, timeconst=timeconst)
            self._force_per_tesla = contact_force_bound(chain.design, 1.0, timeconst=timeconst) - self._force_bound

    def compute(self, data: mujoco.MjData, t: float, field: np.ndarray):
        """(magnet poses, metric row) of the frame at time `t` [s] under the homogeneous `field` [T];
        kinematics must be current."""
        poses = self._magnets.poses(data)
        values = self.values(data, t, field, poses)
        return poses, values

    def values(self, data: mujoco.MjData, t: float, field: np.ndarray, poses: list[MagnetPose] | None = None):
        """The metric row alone (`compute` without building the poses, unless given)."""
        if poses is None:
            bend, twist = self._magnets.angles(data)
        else:
            bend = [p.bend for p in poses]
            twist = [p.twist for p in poses]
        twist_deg = [math.degrees(x) for x in twist]
        field = np.asarray(field, dtype=float)
        tip = data.site_xpos[self._tip_site]
        row = [*map(math.degrees, bend), *twist_deg, *map(abs, twist_deg), *tip.tolist(),
               math.sqrt(field.dot(field)), contact_force(self.chain.model, data) if data.ncon else 0.0]
        if self.path is not None:
            row.append(self._polyline.distance(tip))
            row.append(_ftl_error(self._arcs, data, self.path_curve, self._exposed(data), self._length, self._spacing))
        values = self._blank.copy()
        values[self._slots] = row
        if self.lumen is not None:
            self._lumen_metrics(data, values, tip)
        if self.check_due(t):
            self.last_check = t
            self.stable = self._stable(data, field)
        values[self.index["stable"]] = self.stable
        return values

    def check_due(self, t: float) -> bool:
        """Whether the frame at time `t` [s] runs the stability check (one every `stability_interval`)."""
        return t - self.last_check >= self.stability_interval - 1e-12

    def _lumen_metrics(self, data: mujoco.MjData, values: np.ndarray, tip: np.ndarray) -> None:
        """`LUMEN_METRICS` of this frame into `values`."""
        from tentacle_sim.anatomy.wall import wall_contact_forces
        from tentacle_sim.chain.lumen_wall import IN_CONTACT_DISTANCE

        s = self.samples
        out = s.exposed(self._exposed(data), self.chain.design.total_length)
        clearance = float(np.min(self.lumen.clearance(self._arcs.points(data, s.arcs[out])) - s.radii[out]))
        _, _, forces = wall_contact_forces(self.chain.model, data, self.wall_ids)
        total = float(forces.sum())
        # an external magnet's field at the body is not |field|: bound it by the largest field accepted
        b = MAX_FIELD if len(self.state.external) else float(values[self.index["field.magnitude"]])
        bound = self._force_bound + self._force_per_tesla * b
        if total > bound:
            raise SimulationDiverged(
                f"the wall contact became unstable at t = {data.time:.6g} s: a total normal force of "
                f"{total:.4g} N, above the {bound:.4g} N this body can press on the wall "
                "(chain.lumen_wall.contact_force_bound; a smaller [simulation] timestep helps)")
        values[self.index["lumen.clearance"]] = clearance
        values[self.index["lumen.contact_force"]] = total
        values[self.index["lumen.in_contact"]] = float(clearance < IN_CONTACT_DISTANCE or forces.size > 0)
        if self.path is not None:
            values[self.index["target.error"]] = float(np.linalg.norm(tip - self.target))

    def _exposed(self, data: mujoco.MjData) -> float:
        """Length outside the introducer [m], from where the carriage is now."""
        c = self.chain
        if c.carriage_mocap < 0:
            return c.design.total_length
        offset = float((data.mocap_pos[c.carriage_mocap] - self._base) @ self.axis)
        return min(max(self._length + offset, 0.0), self._length)  # np.clip's, without its overhead

    def _stable(self, data: mujoco.MjData, field: np.ndarray) -> float:
        """1.0 when the energy is locally convex in the free hinges here (stable), else 0.0."""
        st = self.state
        st.data.qpos[:] = data.qpos
        st.data.mocap_pos[:] = data.mocap_pos
        st.data.mocap_quat[:] = data.mocap_quat
        q = data.qpos[self.chain.hinge_qpos]
        h = hessian(st, q, field, native=True)  # in C where it loads (native_hessian)
        free = self.introducer.free if self.introducer is not None else None
        # two Cholesky factorizations (in C where it loads), at a tenth of an eigenvalue solve's cost,
        # settle the sign of the smallest eigenvalue wherever it is clearly away from zero; in the band
        # between, the eigenvalue decides as before
        sign = definite_sign(h, free)
        if sign:
            return float(sign > 0)
        if free is not None:
            h = h[np.ix_(free, free)]
        return float(np.linalg.eigvalsh(h)[0] > 0)
