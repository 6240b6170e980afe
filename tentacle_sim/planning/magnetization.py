"""Magnetization directions as optimization parameters.

The dipole moment of every body is linear in the directions of the magnetization groups (each
magnet, each magnetized segment): m_b = sum_g c_bg n_g in the body's local rest frame, with c_bg
[A m^2] the strength group g puts into body b. A direction is either free in 3D (n = v/|v|, three
parameters, renormalized after each step) or confined to a plane of the local rest frame
(n = cos(alpha) e1 + sin(alpha) e2, one parameter).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tentacle_sim.chain.builder import chain_layout
from tentacle_sim.design.model import Design, Magnetization

__all__ = ["PLANES", "MagnetizationGroup", "magnetization_groups", "DirectionParameters",
           "design_with_directions"]

PLANES = {"xz": (0, 2), "yz": (1, 2), "xy": (0, 1)}
"""Planes of the local rest frame (d1, d2, d3) = (x, y, z) a direction may be confined to."""


@dataclass(frozen=True)
class MagnetizationGroup:
    """Bodies magnetized along one shared direction.

    Attributes:
        name: The magnet's name, or ``segment[i]``.
        kind: ``"magnet"`` or ``"segment"``.
        index: Index into `Design.magnets` or `Design.segments`.
        direction: Current unit direction, local rest frame, shape (3,).
        strength: Moment magnitude it puts into each body [A m^2], shape (n_bodies,).
    """

    name: str
    kind: str
    index: int
    direction: np.ndarray
    strength: np.ndarray


def design_with_directions(design: Design, directions: dict[tuple[str, int], np.ndarray]) -> Design:
    """`design` with new magnetization directions, keyed by (kind, index)."""
    magnets = tuple(dataclasses.replace(m, direction=np.asarray(directions[("magnet", i)], float))
                    if ("magnet", i) in directions else m for i, m in enumerate(design.magnets))
    segments = tuple(dataclasses.replace(s, magnetization=Magnetization(
        s.magnetization.remanence, np.asarray(directions[("segment", i)], float)))
        if ("segment", i) in directions else s for i, s in enumerate(design.segments))
    return dataclasses.replace(design, magnets=magnets, segments=segments)


def magnetization_groups(design: Design) -> list[MagnetizationGroup]:
    """Every magnet and magnetized segment of `design`, with its per-body strength."""
    keys = [("magnet", i) for i in range(len(design.magnets))]
    keys += [("segment", s.index) for s in design.segments if s.magnetization is not None]
    ex, ez = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    groups = []
    for key in keys:
        # moments are linear in the directions: put this group along z and the others along x
        probe = design_with_directions(design, {k: (ez if k == key else ex) for k in keys})
        strength = np.array([b.moment[2] for b in chain_layout(probe).bodies])
        kind, i = key
        current = design.magnets[i].direction if kind == "magnet" else design.segments[i].magnetization.direction
        name = design.magnets[i].name if kind == "magnet" else f"segment[{i}]"
        if strength.any():  # a magnet held by the clamp moves nothing: its direction is no parameter
            groups.append(MagnetizationGroup(name, kind, i, np.asarray(current, float), strength))
    return groups


class DirectionParameters:
    """Maps a parameter vector p to the groups' directions and the bodies' local moments.

    Args:
        groups: The magnetization groups.
        plane: None (3D directions) or a key of `PLANES`; a direction off the plane starts at its
            projection onto the plane.
    """

    def __init__(self, groups: list[MagnetizationGroup], plane: str | None = None):
        self.groups = groups
        self.plane = plane
        self.per_group = 1 if plane else 3
        p = []
        for g in groups:
            if plane:
                i, j = PLANES[plane]
                p.append(np.arctan2(g.direction[j], g.direction[i]))
            else:
                p.extend(g.direction)
        self.initial = np.array(p, dtype=float)
        self.strength = np.array([g.strength for g in groups])  # (n_groups, n_bodies)

    @property
    def size(self) -> int:
        return self.initial.size

    def directions(self, p: np.ndarray) -> np.ndarray:
        """Unit directions, shape (n_groups, 3)."""
        if self.plane:
            i, j = PLANES[self.plane]
            out = np.zeros((len(self.groups), 3))
            out[:, i], out[:, j] = np.cos(p), np.sin(p)
            return out
        v = p.reshape(-1, 3)
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def direction_jacobian(self, p: np.ndarray) -> np.ndarray:
        """dn_g/dp, shape (n_groups, 3, size)."""
        ng = len(self.groups)
        out = np.zeros((ng, 3, self.size))
        if self.plane:
            i, j = PLANES[self.plane]
            out[np.arange(ng), i, np.arange(ng)] = -np.sin(p)
            out[np.arange(ng), j, np.arange(ng)] = np.cos(p)
            return out
        v = p.reshape(-1, 3)
        norm = np.linalg.norm(v, axis=1)
        for g in range(ng):
            n = v[g] / norm[g]
            out[g, :, 3 * g:3 * g + 3] = (np.eye(3) - np.outer(n, n)) / norm[g]
        return out

    def normalized(self, p: np.ndarray) -> np.ndarray:
        """The same directions with a canonical p (unit vectors; angles in (-pi, pi])."""
        if self.plane:
            return np.arctan2(np.sin(p), np.cos(p))
        return self.directions(p).reshape(-1)

    def moments_local(self, p: np.ndarray) -> np.ndarray:
        """Body moments in their local frames [A m^2], shape (n_bodies, 3)."""
        return np.einsum("gb,gi->bi", self.strength, self.directions(p))

    def moments_jacobian(self, p: np.ndarray) -> np.ndarray:
        """d m_b/dp in the local frames [A m^2], shape (n_bodies, 3, size)."""
        return np.einsum("gb,gip->bip", self.strength, self.direction_jacobian(p))

    def design(self, design: Design, p: np.ndarray) -> Design:
        """`design` with the directions of `p`."""
        return design_with_directions(design, {(g.kind, g.index): n for g, n in zip(self.groups, self.directions(p))})
