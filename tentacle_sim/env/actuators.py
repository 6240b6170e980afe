"""What the agent moves: the actuator part of `NavigationEnv`'s action, one class per actuator.

An actuator turns its slice of the action into the next keyframe of what it drives, gives the
field source the simulation feels between keyframes, its part of the observation, and the
``[field]`` table that records the episode in a scenario file (`tentacle_sim.scenario.reader`).
Keyframes are interpolated linearly, so the field felt at every simulation step of a control
interval is the one `tentacle-sim replay` computes from the written file, to the last bit.

The interface (`Actuator`) is small on purpose: the external permanent magnets moved by robots
(`tentacle_sim.env.epm_actuator.EpmActuator`, ``actuator="epm"``: ``[[field.dipole]]`` keyframes)
are one more class with the same methods, their action the pose change, their observation the
magnets' poses, their table the dipole keyframes.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.magnetics.external import ExternalMagnets
from tentacle_sim.magnetics.sequences import KeyframeField
from tentacle_sim.magnetics.sources import FIELD_LIMIT, MAX_FIELD, FieldError, PerturbedField

__all__ = ["Actuator", "FieldActuator", "ACTUATORS", "make_actuator", "window"]

ENV_SOURCE = "NavigationEnv"
"""The origin `InputError` names for a bad constructor argument."""


class Actuator(Protocol):
    """The actuator half of the environment (see the module docstring).

    Attributes:
        name: The name `NavigationEnv(actuator=...)` takes.
        action_low, action_high: Bounds of its slice of the action, SI units, shape (n,).
        action_labels: One label with its unit per action component.
        external: External magnets the simulation adds to the field (none for a homogeneous field);
            read at every reset and after every command (the same magnets all episode, their
            keyframes so far: the environment hands them to the m x B load).
    """

    name: str
    action_low: np.ndarray
    action_high: np.ndarray
    action_labels: tuple[str, ...]
    external: ExternalMagnets

    def reset(self, field_error: FieldError) -> None:
        """Start an episode at t = 0 (one keyframe) with this seeded field error."""

    def command(self, action: np.ndarray, t_next: float, tentacle=None) -> None:
        """Append the keyframe reached at `t_next` [s] under `action` (already clipped to the bounds);
        `tentacle()`, when given, returns the exposed centreline now, (n, 3) [m] (an actuator that
        must keep clear of the body calls it)."""

    def applied_field(self):
        """The field source the chain feels over the keyframes so far (errors included)."""

    def observation_space(self) -> dict:
        """Name -> (low, high, shape) of its part of the observation."""

    def observe(self) -> dict[str, np.ndarray]:
        """Its part of the observation now (fresh arrays)."""

    def field_table(self) -> dict:
        """The scenario's ``[field]`` table of the episode so far."""


class FieldActuator:
    """A homogeneous field B(t) [T] from a coil system, changed by at most `max_rate` [T/s].

    Action slice: the field change over one control interval, ``[dBx, dBy, dBz]`` [T], world
    frame, each component in ``[-max_rate * control_interval, +max_rate * control_interval]``. The
    field after the change is scaled back onto the ball ``|B| <= max_field`` when it would leave it.
    Observation: ``"field"``, the commanded B [T] (before any field error), shape (3,).

    Args:
        max_field: Largest |B| [T], in (0, `MAX_FIELD`].
        max_rate: Largest change of each component [T/s] > 0.
        control_interval: Time between actions [s] > 0.
    """

    name = "field"
    action_labels = ("dBx [T]", "dBy [T]", "dBz [T]")
    external = ExternalMagnets()

    def __init__(self, max_field: float, max_rate: float, control_interval: float):
        if isinstance(max_field, bool) or not (isinstance(max_field, (int, float)) and 0.0 < max_field <= MAX_FIELD):
            raise InputError(ENV_SOURCE, "max_field", FIELD_LIMIT.replace("a field", "a positive field"), max_field)
        if isinstance(max_rate, bool) or not (isinstance(max_rate, (int, float)) and 0.0 < max_rate < math.inf):
            raise InputError(ENV_SOURCE, "max_field_rate", "a positive, finite rate of field change [T/s]", max_rate)
        self.max_field = float(max_field)
        step = float(max_rate) * control_interval
        self.action_high = np.full(3, step)
        self.action_low = -self.action_high
        self.reset(FieldError())

    def reset(self, field_error: FieldError) -> None:
        self._times: list[float] = [0.0]
        self._values: list[np.ndarray] = [np.zeros(3)]
        self._error = field_error
        self._source = PerturbedField(KeyframeField([0.0], np.zeros((1, 3)), "linear"), field_error)

    def command(self, action: np.ndarray, t_next: float, tentacle=None) -> None:
        b = self._values[-1] + np.asarray(action, float)
        norm = float(np.linalg.norm(b))
        if norm > self.max_field:
            b = b * (self.max_field / norm)
        self._times.append(float(t_next))
        self._values.append(b)
        self._source = PerturbedField(KeyframeField(*window(self._times, self._values), "linear"), self._error)

    def applied_field(self) -> PerturbedField:
        return self._source

    def observation_space(self) -> dict:
        return {"field": (-self.max_field, self.max_field, (3,))}

    def observe(self) -> dict[str, np.ndarray]:
        return {"field": np.array(self._values[-1], dtype=np.float64)}

    def field_table(self) -> dict:
        table: dict = {"interpolation": "linear",
                       "keyframes": [[t, *map(float, b)] for t, b in zip(self._times, self._values)]}
        if self._error.relative or self._error.noise:
            table["error"] = {"relative": self._error.relative, "noise": self._error.noise,
                              "noise_interval": self._error.noise_interval, "seed": self._error.seed}
        return table


def window(times: list, values: list) -> tuple[list, list]:
    """The last three keyframes: what a linear interpolation between the last two needs, and the one
    before for the steps whose accumulated time falls a rounding error short of a keyframe. On
    [t_k-1, t_k+1] they give the same numbers as the whole file's keyframes (the same segment, the
    same arithmetic), at a cost that does not grow with the episode."""
    return times[-3:], values[-3:]


ACTUATORS = ("field", "epm")
"""Actuators `NavigationEnv(actuator=...)` accepts by name ("epm": `NavigationEnv` builds it with
`epm_actuator.make_epm_actuator`, from its design and path)."""


def make_actuator(actuator, *, max_field: float, max_rate: float, control_interval: float) -> Actuator:
    """The actuator named `actuator` (one of `ACTUATORS`), or `actuator` itself when it is an object
    with the `Actuator` methods; `InputError` otherwise."""
    if isinstance(actuator, str):
        if actuator == "field":
            return FieldActuator(max_field, max_rate, control_interval)
        raise InputError(ENV_SOURCE, "actuator", "one of " + ", ".join(f'"{a}"' for a in ACTUATORS)
                         + " (or an Actuator object)", actuator)
    missing = [m for m in ("reset", "command", "applied_field", "observation_space", "observe", "field_table")
               if not callable(getattr(actuator, m, None))]
    if missing:
        raise InputError(ENV_SOURCE, "actuator", "an actuator name or an object with the Actuator methods",
                         f"<{type(actuator).__name__} without {', '.join(missing)}>")
    return actuator
