"""Where a chain's dipole moments sit: point dipoles fixed in the chain's bodies.

Two sets are used. `magnet_points`: every rigid magnet at its centre, with its own moment
(Br/mu0 V n), for the magnet-magnet interaction. `field_points`: every moment that a non-uniform
field acts on: each magnet at its centre, and the rest of each body's moment (a magnetized
elastomer's share) at the body's centre of mass. Magnets the clamp carries are fixed in the root
body; they act on the others but nothing moves them.

The interaction is between rigid magnets only: a magnetized elastomer segment is lumped per link,
and point dipoles one link length apart inside one continuous magnetized body would stand for
its self-field (demagnetization), which the lumped remanence already contains.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tentacle_sim.chain.builder import CLAMP, Chain
from tentacle_sim.constants import MU0

__all__ = ["MagneticPoints", "magnet_points", "field_points", "interaction_active"]


@dataclass(frozen=True, eq=False)
class MagneticPoints:
    """Point dipoles fixed in chain bodies.

    Attributes:
        body: Layout body index carrying each point, `builder.CLAMP` (-1) for the clamp, shape (n,).
        body_ids: MuJoCo body id of each carrier (the root for the clamp), shape (n,).
        offsets: Position in the carrier's frame [m], shape (n, 3).
        moments_local: Moment in the carrier's frame [A m^2], shape (n, 3).
        pairs: Index pairs (a, b), a < b, of points on different bodies, shape (npair, 2).
    """

    body: np.ndarray
    body_ids: np.ndarray
    offsets: np.ndarray
    moments_local: np.ndarray
    pairs: np.ndarray

    def __len__(self) -> int:
        return len(self.body)

    def world(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(positions [m], moments [A m^2]), world frame, shape (n, 3) each, at data's kinematics."""
        rot = data.xmat[self.body_ids].reshape(-1, 3, 3)
        positions = data.xpos[self.body_ids] + np.einsum("bij,bj->bi", rot, self.offsets)
        return positions, np.einsum("bij,bj->bi", rot, self.moments_local)


def _points(chain: Chain, body: list[int], offsets: list, moments: list) -> MagneticPoints:
    body_arr = np.array(body, dtype=int)
    root = chain.root_body_id
    ids = np.array([chain.body_ids[b] if b != CLAMP else root for b in body], dtype=int)
    a, b = np.triu_indices(len(body), 1)
    keep = body_arr[a] != body_arr[b]  # a rigid body's own magnets exert no net wrench on it
    return MagneticPoints(body_arr, ids, np.array(offsets, dtype=float).reshape(-1, 3),
                          np.array(moments, dtype=float).reshape(-1, 3),
                          np.stack([a[keep], b[keep]], axis=1).astype(int).reshape(-1, 2))


def _magnet_moment(m) -> np.ndarray:
    return m.remanence / MU0 * m.volume * np.asarray(m.direction, dtype=float)


def magnet_points(chain: Chain, design=None) -> MagneticPoints:
    """Every rigid magnet of `chain` at its centre (clamp-carried ones included).

    Args:
        chain: The chain (its layout places the magnets).
        design: A design with the same magnets but other directions (the planner's magnetization
            optimization rewrites them), or None for the chain's own.
    """
    offsets = chain.magnet_offsets()
    magnets = (design or chain.design).magnets
    return _points(chain, list(chain.layout.magnet_bodies), list(offsets), [_magnet_moment(m) for m in magnets])


def field_points(chain: Chain) -> MagneticPoints:
    """Every moving moment: magnets at their centres, the rest of each body's moment at its COM."""
    offsets = chain.magnet_offsets()
    body, at, moments = [], [], []
    residual = np.array(chain.moments_local, dtype=float)
    for i, m in enumerate(chain.design.magnets):
        b = chain.layout.magnet_bodies[i]
        if b == CLAMP:  # fixed: a field acting on it moves nothing
            continue
        body.append(b)
        at.append(offsets[i])
        moments.append(_magnet_moment(m))
        residual[b] -= moments[-1]
    scale = np.abs(chain.moments_local).max() if chain.moments_local.size else 0.0
    for b, layout in enumerate(chain.layout.bodies):
        if np.abs(residual[b]).max() > 1e-12 * scale:  # round-off of a magnet-only body is not a moment
            body.append(b)
            at.append([0.0, 0.0, layout.com])
            moments.append(residual[b])
    return _points(chain, body, at, moments)


def interaction_active(chain: Chain) -> bool:
    """Whether the chain's design asks for the magnet-magnet interaction."""
    return bool(getattr(chain.design, "magnet_interaction", True))
