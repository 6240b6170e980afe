"""External permanent magnets as field sources: point dipoles that move along keyframes.

An `ExternalMagnet` (a scenario's ``[[field.dipole]]``, or one coil of a ``[[field.coil]]`` array:
a fixed dipole whose moment is its calibration times its keyframed current) has its position and
moment keyframed in the world frame; each is interpolated per component like a `field_sequence.KeyframeField` (so a
moment turned by linear keyframes shrinks between them: give keyframes close enough, or "cubic").
`DipoleSet` is the set of magnets at one instant, with the analytic field, gradient and second
gradient at any points (`tentacle_sim.magnetics.dipoles`); `ExternalMagnets.at(t)` gives it. They add to the
homogeneous field of ``[field]``; the field-error model acts on the homogeneous part only (a
coil's out-of-plane error is a property of the coil system, not of a magnet moved by a robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle_sim.magnetics.dipoles import dipole_field, dipole_gradient, dipole_hessian
from tentacle_sim.magnetics.sequences import KeyframeField

__all__ = ["MAX_COIL_CURRENT", "MAX_DIPOLE_MOMENT", "ExternalMagnet", "DipoleSet", "ExternalMagnets", "NO_DIPOLES"]

MAX_COIL_CURRENT = 1e4
"""Largest coil current [A] accepted (an electromagnet of a navigation system carries tens of A)."""

MAX_DIPOLE_MOMENT = 1e4
"""Largest external magnet moment [A m^2]: a 10 cm N52 cube is about 1.2e3 A m^2."""


@dataclass(frozen=True, eq=False)
class ExternalMagnet:
    """One keyframed point dipole.

    Attributes:
        name: Label (drawn in the recordings).
        times: Keyframe times [s], strictly increasing, shape (n,).
        positions: Centre at each keyframe [m], world frame, shape (n, 3).
        moments: Dipole moment at each keyframe [A m^2], world frame, shape (n, 3).
        interpolation: ``"step"``, ``"linear"`` or ``"cubic"``, as `KeyframeField`.
        key: The input key its path came from, for messages (``field.dipole[0].keyframes``,
            ``field.coil[1].position``), or "" (the i-th dipole's keyframes).
    """

    name: str
    times: np.ndarray
    positions: np.ndarray
    moments: np.ndarray
    interpolation: str = "linear"
    key: str = ""

    def __post_init__(self):
        object.__setattr__(self, "_position", KeyframeField(self.times, self.positions, self.interpolation))
        object.__setattr__(self, "_moment", KeyframeField(self.times, self.moments, self.interpolation))

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(centre [m], moment [A m^2]) at time `t` [s], world frame."""
        return self._position.field(t), self._moment.field(t)

    def poses(self, ts) -> tuple[np.ndarray, np.ndarray]:
        """Centres [m] and moments [A m^2] at times `ts` [s], shape (n, 3) each."""
        return self._position.field_many(ts), self._moment.field_many(ts)


@dataclass(frozen=True, eq=False)
class DipoleSet:
    """Point dipoles at one instant (sources of B(p) and its derivatives).

    Attributes:
        positions: Dipole centres [m], world frame, shape (k, 3).
        moments: Dipole moments [A m^2], world frame, shape (k, 3).
    """

    positions: np.ndarray
    moments: np.ndarray

    def __len__(self) -> int:
        return len(self.positions)

    def _sum(self, kernel, points: np.ndarray, shape: tuple) -> np.ndarray:
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros((len(points),) + shape)
        for p, m in zip(self.positions, self.moments):
            out += kernel(points - p, m)
        return out

    def field_at(self, points: np.ndarray) -> np.ndarray:
        """B [T] at `points` [m], shape (n, 3)."""
        return self._sum(dipole_field, points, (3,))

    def gradient_at(self, points: np.ndarray) -> np.ndarray:
        """dB_i/dx_j [T/m] at `points` [m], shape (n, 3, 3)."""
        return self._sum(dipole_gradient, points, (3, 3))

    def hessian_at(self, points: np.ndarray) -> np.ndarray:
        """d2B_i/dx_j dx_k [T/m^2] at `points` [m], shape (n, 3, 3, 3)."""
        return self._sum(dipole_hessian, points, (3, 3, 3))


NO_DIPOLES = DipoleSet(np.zeros((0, 3)), np.zeros((0, 3)))
"""The empty set: no external magnet."""


@dataclass(frozen=True, eq=False)
class ExternalMagnets:
    """All external magnets of a scenario.

    Attributes:
        magnets: The keyframed dipoles.
    """

    magnets: tuple[ExternalMagnet, ...] = ()

    def __len__(self) -> int:
        return len(self.magnets)

    def at(self, t: float) -> DipoleSet:
        """The dipoles at time `t` [s]."""
        if not self.magnets:
            return NO_DIPOLES
        poses = [m.pose(t) for m in self.magnets]
        return DipoleSet(np.array([p for p, _ in poses]), np.array([m for _, m in poses]))
