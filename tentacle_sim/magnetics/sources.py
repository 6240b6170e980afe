"""Magnetic field sources: B(t) and its spatial gradient, in the world frame.

A field source is any object with ``field(t) -> (3,)`` [T] and ``gradient(t) -> (3, 3)`` [T/m]
(``gradient[i, j] = dB_i/dx_j``). The fields the paper uses are homogeneous, so their gradient is
zero; the hook is there for sources that have one (external permanent magnets).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["FieldSource", "ConstantField", "FieldError", "PerturbedField", "MAX_FIELD", "FIELD_LIMIT", "MAX_RELATIVE_ERROR",
           "RELATIVE_ERROR_LIMIT", "MIN_NOISE_INTERVAL", "NOISE_INTERVAL_LIMIT", "MAX_SEED", "NO_GRADIENT"]

MAX_FIELD = 10.0
"""Largest field magnitude accepted as input [T]: catheter actuation uses tens of mT, MRI
scanners a few T; anything above this is a unit mistake (mT typed as T, say)."""

FIELD_LIMIT = f"a field of at most {MAX_FIELD:g} T (values are in T, not mT)"
"""What every reader of a field says it expected when a value is beyond `MAX_FIELD`."""

MAX_RELATIVE_ERROR = 1.0
"""Largest field error relative to |B| [-] (`FieldError.relative`, `.noise`): 1 is a 45 degree tilt;
beyond it the "error" is larger than the field it perturbs."""

RELATIVE_ERROR_LIMIT = f"a relative error in [0, {MAX_RELATIVE_ERROR:g}]"

MIN_NOISE_INTERVAL = 1e-6
"""Shortest time between random field-error draws [s] (a coil amplifier's bandwidth is kHz at most;
a shorter interval only makes the draw index overflow)."""

NOISE_INTERVAL_LIMIT = f"a time between draws of at least {MIN_NOISE_INTERVAL:g} s, finite"

MAX_SEED = 2**63 - 1
"""Largest field-error seed."""


@runtime_checkable
class FieldSource(Protocol):
    """Anything that gives a homogeneous or slowly varying field at time t."""

    def field(self, t: float) -> np.ndarray:
        """Flux density B(t) in [T], world frame, shape (3,)."""
        ...

    def gradient(self, t: float) -> np.ndarray:
        """Spatial gradient dB_i/dx_j in [T/m], shape (3, 3)."""
        ...


@dataclass(frozen=True)
class ConstantField:
    """A homogeneous, constant field.

    Attributes:
        value: Flux density in [T], world frame, shape (3,).
    """

    value: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "value", np.asarray(self.value, dtype=float).reshape(3))

    def field(self, t: float) -> np.ndarray:
        return self.value

    def gradient(self, t: float) -> np.ndarray:
        return NO_GRADIENT


NO_GRADIENT = np.zeros((3, 3))
NO_GRADIENT.flags.writeable = False
"""The gradient of a homogeneous field [T/m]: one shared, read-only array (asked for every step)."""


def _unit_orthogonal(direction: np.ndarray, seed_vector: np.ndarray) -> np.ndarray:
    """Unit vector orthogonal to `direction`, as close to `seed_vector` as possible."""
    # plain float arithmetic: this runs every simulation step
    dx, dy, dz = float(direction[0]), float(direction[1]), float(direction[2])
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n == 0.0:
        return np.zeros(3)
    dx, dy, dz = dx / n, dy / n, dz / n
    sx, sy, sz = float(seed_vector[0]), float(seed_vector[1]), float(seed_vector[2])
    p = sx * dx + sy * dy + sz * dz
    wx, wy, wz = sx - p * dx, sy - p * dy, sz - p * dz
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn < 1e-9:  # seed parallel to the field: take any perpendicular
        w = np.cross([dx, dy, dz], [1.0, 0.0, 0.0] if abs(dx) < 0.9 else [0.0, 1.0, 0.0])
        return w / np.linalg.norm(w)
    return np.array([wx / wn, wy / wn, wz / wn])


@dataclass(frozen=True)
class FieldError:
    """Seeded out-of-plane field error, as real coils have.

    The applied field is ``B + |B| * (relative * u + noise * xi(t))`` where ``u`` is a fixed
    unit vector orthogonal to B (drawn once from the seed) and ``xi(t)`` is a seeded random vector
    orthogonal to B, redrawn every ``noise_interval`` seconds.

    Attributes:
        relative: Constant error magnitude relative to |B| [-] (0.02 is about a 1.1 degree tilt).
        seed: Seed of the random generator [-].
        noise: Random error magnitude relative to |B| [-].
        noise_interval: Time between random error draws [s].
    """

    relative: float = 0.0
    seed: int = 0
    noise: float = 0.0
    noise_interval: float = 0.01

    def __post_init__(self):
        for name in ("relative", "noise"):
            if not 0.0 <= getattr(self, name) <= MAX_RELATIVE_ERROR:
                raise ValueError(f"FieldError.{name}: expected {RELATIVE_ERROR_LIMIT}, found {getattr(self, name)!r}")
        if not MIN_NOISE_INTERVAL <= self.noise_interval < math.inf:
            raise ValueError(f"FieldError.noise_interval: expected {NOISE_INTERVAL_LIMIT}, found {self.noise_interval!r}")

    @functools.cached_property
    def _seed_vector(self) -> np.ndarray:
        # drawn once: creating a generator costs tens of microseconds, the step budget
        return np.random.default_rng(self.seed).standard_normal(3)

    def apply(self, b: np.ndarray, t: float = 0.0) -> np.ndarray:
        """The erroneous field for the nominal field `b` [T] at time `t` [s]."""
        b = np.asarray(b, dtype=float)
        if self.relative == 0.0 and self.noise == 0.0:
            return b
        magnitude = math.sqrt(float(b @ b))
        out = b + magnitude * self.relative * _unit_orthogonal(b, self._seed_vector)
        if self.noise:
            k = int(np.floor(t / self.noise_interval))
            rng = np.random.default_rng([self.seed, 1, max(k, 0)])
            xi = _unit_orthogonal(b, rng.standard_normal(3)) * rng.standard_normal()
            out = out + magnitude * self.noise * xi
        return out

    def jacobian(self, b: np.ndarray) -> np.ndarray:
        """d apply(b) / db of the constant error (the noise term is not included) [-], (3, 3).

        With b^ = b/|b|, P = I - b^ b^T, w = P s (s the seed vector), u = w/|w|:
        d(|b| u) = u b^T db + (I - u u^T) dw |b| / |w|, dw = -(b^ . s) P db / |b| - b^ s^T P db / |b|.
        """
        b = np.asarray(b, dtype=float)
        magnitude = math.sqrt(float(b @ b))
        if self.relative == 0.0 or magnitude == 0.0:
            return np.eye(3)
        s = self._seed_vector
        bh = b / magnitude
        proj = np.eye(3) - np.outer(bh, bh)
        w = proj @ s
        wn = float(np.linalg.norm(w))
        if wn < 1e-9 * float(np.linalg.norm(s)):  # seed parallel to B: the direction jumps; no derivative
            return np.eye(3)
        u = w / wn
        dw = -(float(bh @ s) * proj + np.outer(bh, s) @ proj) / magnitude
        return np.eye(3) + self.relative * (np.outer(u, bh) + magnitude * (np.eye(3) - np.outer(u, u)) @ dw / wn)


@dataclass(frozen=True)
class PerturbedField:
    """A field source with a `FieldError` applied on top.

    Attributes:
        nominal: The commanded field source.
        error: The field-error model.
    """

    nominal: FieldSource
    error: FieldError = field(default_factory=FieldError)

    def field(self, t: float) -> np.ndarray:
        return self.error.apply(self.nominal.field(t), t)

    def gradient(self, t: float) -> np.ndarray:
        return self.nominal.gradient(t)
