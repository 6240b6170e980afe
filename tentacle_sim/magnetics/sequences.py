"""Time-varying homogeneous fields B(t): keyframes, a rotating field, and their sum. SI units.

Every class here is a `tentacle_sim.magnetics.sources.FieldSource` (``field(t) -> (3,)`` [T],
``gradient(t) -> (3, 3)`` [T/m], zero: the fields are homogeneous) and also offers the vectorized
``field_many(ts) -> (n, 3)``. `sample_field` evaluates any field source at many times.

Interpolation of keyframes (`KeyframeField`), with keyframe times t_0 < t_1 < ... < t_{n-1}:

- ``"step"``: B(t) = B_k for t_k <= t < t_{k+1} (right-continuous, zero-order hold).
- ``"linear"``: piecewise linear between keyframes.
- ``"cubic"``: ``scipy.interpolate.PchipInterpolator`` (piecewise cubic Hermite with
  Fritsch-Carlson slopes), per component. It passes through every keyframe, is
  C1 inside [t_0, t_{n-1}], never overshoots: each component stays between its neighbouring
  keyframe values, and a component that is equal at two keyframes stays flat between them.
  With two keyframes it is linear.

Outside [t_0, t_{n-1}] every interpolation holds the end value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tentacle_sim.geometry.vectors import readonly as _readonly

from tentacle_sim.magnetics.sources import NO_GRADIENT

__all__ = [
    "INTERPOLATIONS",
    "KeyframeField",
    "RotatingField",
    "SumField",
    "sample_field",
]

INTERPOLATIONS = ("step", "linear", "cubic")
"""Valid values of `KeyframeField.interpolation`."""




def sample_field(source, ts) -> np.ndarray:
    """Field of any `FieldSource` at many times.

    Args:
        source: A field source; its ``field_many`` is used when it has one.
        ts: Times [s], shape (n,).

    Returns:
        B at each time [T], shape (n, 3).
    """
    ts = np.asarray(ts, dtype=float).reshape(-1)
    many = getattr(source, "field_many", None)
    if many is not None:
        return np.asarray(many(ts), dtype=float).reshape(len(ts), 3)
    return np.array([np.asarray(source.field(float(t)), dtype=float).reshape(3) for t in ts]).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class KeyframeField:
    """A homogeneous field interpolated between keyframes (see the module docstring).

    Attributes:
        times: Keyframe times [s], strictly increasing, shape (n,), n >= 1.
        values: Field at each keyframe [T], world frame, shape (n, 3).
        interpolation: ``"step"``, ``"linear"`` or ``"cubic"`` (PCHIP).

    Raises:
        ValueError: shapes disagree, values are not finite, times do not increase, or the
            interpolation is unknown. (Scenario files are validated before this, with
            `InputError`s that name the key.)
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str = "linear"

    def __post_init__(self):
        times = np.array(self.times, dtype=float).reshape(-1)
        values = np.array(self.values, dtype=float).reshape(-1, 3)
        if len(times) == 0 or len(times) != len(values):
            raise ValueError(f"need n >= 1 times and (n, 3) values, got {len(times)} and {len(values)}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ValueError("keyframe times and values must be finite")
        if np.any(np.diff(times) <= 0):
            raise ValueError("keyframe times must be strictly increasing")
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "values", _readonly(values))
        pchip = None
        if self.interpolation == "cubic" and len(times) > 1:
            from scipy.interpolate import PchipInterpolator  # here: scipy costs ~0.5 s to import

            pchip = PchipInterpolator(times, values, axis=0, extrapolate=False)
        object.__setattr__(self, "_pchip", pchip)

    def field_many(self, ts) -> np.ndarray:
        """B at each of `ts` [s], shape (n,) -> (n, 3) [T]."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        x, y = self.times, self.values
        if len(x) == 1:
            return np.repeat(y, len(ts), axis=0)
        tc = np.clip(ts, x[0], x[-1])
        # Segment k with x[k] <= t < x[k+1]; the last segment is closed at x[-1].
        k = np.clip(np.searchsorted(x, tc, side="right") - 1, 0, len(x) - 2)
        if self.interpolation == "step":
            k_step = np.searchsorted(x, tc, side="right") - 1
            return y[k_step].copy()
        if self.interpolation == "cubic":
            return self._pchip(tc)
        s = ((tc - x[k]) / (x[k + 1] - x[k]))[:, None]
        return y[k] + s * (y[k + 1] - y[k])

    def field(self, t: float) -> np.ndarray:
        """B(t) [T], shape (3,)."""
        x, y = self.times, self.values
        if self.interpolation == "linear" and len(x) > 1:
            # scalar fast path: this runs every simulation step
            if t <= x[0]:
                return y[0].copy()
            if t >= x[-1]:
                return y[-1].copy()
            k = int(np.searchsorted(x, t, side="right")) - 1
            s = (t - x[k]) / (x[k + 1] - x[k])
            return y[k] + s * (y[k + 1] - y[k])
        return self.field_many([t])[0]

    def gradient(self, t: float) -> np.ndarray:
        """Zero [T/m], shape (3, 3): the field is homogeneous."""
        return NO_GRADIENT


@dataclass(frozen=True, eq=False)
class RotatingField:
    """A field of constant magnitude turning about a fixed axis at a constant rate.

    B(t) = magnitude * R(axis, rate * (clip(t, start, stop) - start)) * initial/|initial|.
    Before `start` the field points along `initial`; after `stop` it holds its last direction.
    An `initial` that is not perpendicular to `axis` sweeps a cone.

    Attributes:
        axis: Rotation axis, world frame, shape (3,), non-zero (normalized here) [-].
        rate: Angular rate about `axis`, right-handed [rad/s].
        magnitude: |B| [T], >= 0.
        initial: Direction of B at `start`, shape (3,), non-zero (normalized here) [-].
        start: Time the rotation starts [s].
        stop: Time the rotation stops [s], >= start, or ``math.inf`` (never).
    """

    axis: np.ndarray
    rate: float
    magnitude: float
    initial: np.ndarray
    start: float = 0.0
    stop: float = math.inf

    def __post_init__(self):
        axis = np.array(self.axis, dtype=float).reshape(3)
        initial = np.array(self.initial, dtype=float).reshape(3)
        for name, v in (("axis", axis), ("initial", initial)):
            if not np.all(np.isfinite(v)) or not np.any(v):
                raise ValueError(f"{name} must be a finite non-zero vector, got {v}")
        if not (math.isfinite(self.rate) and math.isfinite(self.magnitude) and self.magnitude >= 0):
            raise ValueError("rate must be finite and magnitude finite and >= 0")
        if not (math.isfinite(self.start) and self.stop >= self.start) or math.isnan(self.stop):
            raise ValueError("need a finite start and stop >= start")
        axis, initial = axis / np.abs(axis).max(), initial / np.abs(initial).max()  # no overflow at 1e308
        object.__setattr__(self, "axis", _readonly(axis / np.linalg.norm(axis)))
        object.__setattr__(self, "initial", _readonly(initial / np.linalg.norm(initial)))
        object.__setattr__(self, "rate", float(self.rate))
        object.__setattr__(self, "magnitude", float(self.magnitude))
        object.__setattr__(self, "start", float(self.start))
        object.__setattr__(self, "stop", float(self.stop))

    def angle(self, ts) -> np.ndarray:
        """Angle turned about `axis` by each of `ts` [s], shape (n,) -> (n,) [rad]."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        return self.rate * (np.clip(ts, self.start, self.stop) - self.start)

    def field_many(self, ts) -> np.ndarray:
        """B at each of `ts` [s], shape (n,) -> (n, 3) [T]."""
        from scipy.spatial.transform import Rotation  # here: scipy costs ~0.5 s to import

        rotations = Rotation.from_rotvec(np.outer(self.angle(ts), self.axis))
        return self.magnitude * rotations.apply(np.array(self.initial))  # (a writable copy: scipy wants one)

    def field(self, t: float) -> np.ndarray:
        """B(t) [T], shape (3,)."""
        return self.field_many([t])[0]

    def gradient(self, t: float) -> np.ndarray:
        """Zero [T/m], shape (3, 3): the field is homogeneous."""
        return NO_GRADIENT


@dataclass(frozen=True, eq=False)
class SumField:
    """The superposition of field sources: B(t) = sum of B_i(t), gradient likewise.

    Attributes:
        sources: The field sources (anything with ``field`` and ``gradient``).
    """

    sources: tuple

    def __post_init__(self):
        object.__setattr__(self, "sources", tuple(self.sources))

    def field_many(self, ts) -> np.ndarray:
        """B at each of `ts` [s], shape (n,) -> (n, 3) [T]."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        out = np.zeros((len(ts), 3))
        for source in self.sources:
            out += sample_field(source, ts)
        return out

    def field(self, t: float) -> np.ndarray:
        """B(t) [T], shape (3,)."""
        return self.field_many([t])[0]

    def gradient(self, t: float) -> np.ndarray:
        """Sum of the sources' gradients [T/m], shape (3, 3)."""
        out = np.zeros((3, 3))
        for source in self.sources:
            out += np.asarray(source.gradient(t), dtype=float)
        return out
