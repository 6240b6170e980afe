"""Deployment through a rigid, straight introducer at the base.

The carriage (a mocap body) sets how much of the tentacle is out: exposed length e(t) puts the
proximal end at z = e - L along the clamp axis. Joints still inside the introducer (z < 0) are
held straight by stiffening their springs (and dampers, so the relaxation time stays the same):
the wall keeps the section aligned, and a magnet inside cannot bend it. Links wholly inside the
introducer touch nothing (their contact bits are cleared): the introducer shields them from
obstacles and from a lumen's wall, which it passes through.

The carriage moves every step, the model changes only when a hinge or a link crosses the exit: a
native replay hands MuJoCo the carriage's poses as per-step inputs (`Introducer.carriage_poses`)
and calls `Introducer.follow` only at those crossings (`Introducer.crossings`; see
`tentacle_sim.runs.blocks`), the same numbers as `before_step` every step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.geometry.vectors import readonly as _readonly



if TYPE_CHECKING:  # the schedule is plain data a scenario holds; mujoco comes with the Introducer
    import mujoco

    from tentacle_sim.chain.builder import Chain

__all__ = ["InsertionSchedule", "Introducer", "hinge_arcs", "hinges_inside", "place_carriage"]


@dataclass(frozen=True, eq=False)
class InsertionSchedule:
    """Exposed length of the tentacle outside a rigid introducer at the base, s(t).

    Linear between keyframes, held before the first and after the last.

    Attributes:
        times: Keyframe times [s], strictly increasing, shape (n,), n >= 1.
        lengths: Exposed length at each keyframe [m] > 0, shape (n,).
    """

    times: np.ndarray
    lengths: np.ndarray

    def __post_init__(self):
        times = np.array(self.times, dtype=float).reshape(-1)
        lengths = np.array(self.lengths, dtype=float).reshape(-1)
        if len(times) == 0 or len(times) != len(lengths):
            raise ValueError(f"need n >= 1 times and n lengths, got {len(times)} and {len(lengths)}")
        if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
            raise ValueError("insertion times must be finite and strictly increasing")
        if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ValueError("insertion lengths must be finite and > 0")
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "lengths", _readonly(lengths))

    @property
    def max_length(self) -> float:
        """Largest exposed length [m]."""
        return float(self.lengths.max())

    def exposed_length(self, t: float) -> float:
        """Exposed length at time `t` [s], in [m]."""
        return float(np.interp(t, self.times, self.lengths))

    def rate(self, t: float) -> float:
        """ds/dt at time `t` [s], in [m/s]; negative while retracting.

        At a keyframe time the slope of the segment that starts there is returned; before the
        first and from the last keyframe on the rate is 0.
        """
        x = self.times
        if len(x) < 2 or t < x[0] or t >= x[-1]:
            return 0.0
        k = int(np.searchsorted(x, t, side="right")) - 1
        return float((self.lengths[k + 1] - self.lengths[k]) / (x[k + 1] - x[k]))


def hinge_arcs(chain: Chain) -> np.ndarray:
    """Material arc length of each hinge's joint from the proximal end [m], shape (n_hinges,)."""
    return np.array([chain.layout.bodies[b].start for b in chain.dof_body])


def hinges_inside(arcs: np.ndarray, exposed: float, length: float) -> np.ndarray:
    """Hinges whose joint is still inside the introducer at `exposed` length out [m] (held straight)."""
    return arcs + (exposed - length) < 0.0


def place_carriage(chain: Chain, data: mujoco.MjData, exposed: float) -> None:
    """Move the carriage so that `exposed` [m] of the tentacle is out of the introducer."""
    from tentacle_sim.geometry.rotations import quat_to_matrix

    design = chain.design
    axis = quat_to_matrix(design.base_quaternion)[:, 2]
    data.mocap_pos[chain.carriage_mocap] = design.base_position + (exposed - design.total_length) * axis
    data.mocap_quat[chain.carriage_mocap] = design.base_quaternion


class Introducer:
    """A simulator hook (``before_step``) that follows an insertion schedule.

    Args:
        chain: A chain built with ``insertion=True``.
        schedule: Object with ``exposed_length(t)`` [m].
        wall_stiffening: Factor on the joint stiffness inside the introducer [-].
    """

    def __init__(self, chain: Chain, schedule, wall_stiffening: float = 1e4):
        if chain.carriage_mocap < 0:
            raise ValueError("the chain was built without an introducer (insertion=False)")
        self.chain = chain
        self.schedule = schedule
        self.stiffening = wall_stiffening
        model = chain.model
        self.mocap = chain.carriage_mocap
        self.jids = model.dof_jntid[chain.hinge_dofs]
        self.arc = hinge_arcs(chain)
        self.k = model.jnt_stiffness[self.jids].copy()
        self.c = model.dof_damping[chain.hinge_dofs].copy()
        self.inside = np.zeros(self.arc.size, dtype=bool)
        # each link geom that can touch something, with the arc length of its body's distal end
        ends = {b: chain.layout.bodies[i].end for i, b in enumerate(chain.body_ids)}
        self.geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in ends
                               and (model.geom_contype[g] or model.geom_conaffinity[g])], dtype=int)
        self.geom_end = np.array([ends[model.geom_bodyid[g]] for g in self.geoms])
        self.geom_bits = (model.geom_contype[self.geoms].copy(), model.geom_conaffinity[self.geoms].copy())
        self.shielded = np.zeros(self.geoms.size, dtype=bool)

    @property
    def free(self) -> np.ndarray:
        """Hinges outside the introducer, shape (nv_hinge,)."""
        return ~self.inside

    def before_step(self, data: mujoco.MjData, t: float) -> None:
        exposed = self.schedule.exposed_length(t)
        place_carriage(self.chain, data, exposed)
        self.follow(exposed)

    def follow(self, exposed: float) -> None:
        """Stiffen the hinges and shield the links inside the introducer at `exposed` [m] out.

        Writes the model only when a hinge or a link crossed the exit since the last call, so a
        stepping loop that knows those instants (`crossings`) calls it only then.
        """
        inside = hinges_inside(self.arc, exposed, self.chain.design.total_length)
        if np.any(inside != self.inside):
            self.inside = inside
            scale = np.where(inside, self.stiffening, 1.0)
            model = self.chain.model
            model.jnt_stiffness[self.jids] = self.k * scale
            model.dof_damping[self.chain.hinge_dofs] = self.c * scale
        shielded = self.geom_end + (exposed - self.chain.design.total_length) <= 0.0
        if np.any(shielded != self.shielded):
            self.shielded = shielded
            model = self.chain.model
            model.geom_contype[self.geoms] = np.where(shielded, 0, self.geom_bits[0])
            model.geom_conaffinity[self.geoms] = np.where(shielded, 0, self.geom_bits[1])

    def exposed_lengths(self, times: np.ndarray) -> np.ndarray:
        """Exposed length [m] at each of `times` [s], shape (n,): ``schedule.exposed_length``, vectorized
        (the same interpolation, so the same numbers)."""
        s = self.schedule
        return np.interp(np.asarray(times, float), s.times, s.lengths)

    def carriage_poses(self, exposed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Carriage positions [m] (n, 3) and orientations (n, 4) for exposed lengths `exposed` [m], (n,):
        what `place_carriage` writes, vectorized (the same arithmetic, so the same numbers)."""
        from tentacle_sim.geometry.rotations import quat_to_matrix

        design = self.chain.design
        axis = quat_to_matrix(design.base_quaternion)[:, 2]
        exposed = np.asarray(exposed, float).reshape(-1)
        pos = np.asarray(design.base_position, float) + (exposed - design.total_length)[:, None] * axis
        quat = np.broadcast_to(np.asarray(design.base_quaternion, float), (exposed.size, 4))
        return pos, quat

    def crossings(self, exposed: np.ndarray) -> np.ndarray:
        """Indices k >= 1 of `exposed` [m], (n,), where a hinge or a link crossed the exit since
        index k - 1: the only instants `follow` changes the model."""
        exposed = np.asarray(exposed, float).reshape(-1)
        length = self.chain.design.total_length
        inside = self.arc[None, :] + (exposed[:, None] - length) < 0.0
        shielded = self.geom_end[None, :] + (exposed[:, None] - length) <= 0.0
        changed = np.any(inside[1:] != inside[:-1], axis=1) | np.any(shielded[1:] != shielded[:-1], axis=1)
        return np.flatnonzero(changed) + 1
