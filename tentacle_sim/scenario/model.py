"""The scenario data model: a validated, frozen `Scenario` and its `SimulationSettings`. SI units.

Files are read by `tentacle_sim.scenario.reader` (its docstring has the whole schema).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.chain.insertion import InsertionSchedule
from tentacle_sim.design.model import Design
from tentacle_sim.magnetics.external import ExternalMagnets
from tentacle_sim.magnetics.sequences import KeyframeField, RotatingField
from tentacle_sim.magnetics.sources import FieldError, FieldSource, PerturbedField
from tentacle_sim.scenario.expectations import Expectation, metric_names

if TYPE_CHECKING:  # annotations only: a scenario without a lumen never imports the anatomy package
    from tentacle_sim.anatomy.lumen import Lumen
    from tentacle_sim.chain.obstacles import Obstacle

__all__ = ["SimulationSettings", "Scenario", "InsertionSchedule", "MAX_STEPS", "MAX_FRAMES", "NAME_PATTERN"]

NAME_PATTERN = re.compile(r"[^\x00-\x1f\x7f/\\]{1,100}")
"""A scenario's or a field source's name: 1 to 100 characters, no slashes or control characters
(names become file and entity names in the recordings)."""

MAX_STEPS = 10_000_000
"""Most simulation steps a scenario may ask for: at ~0.1-0.3 ms a step (the shipped chains) this is
15 to 50 minutes of replay; more is a unit mistake or a run nobody will wait for."""

MAX_FRAMES = 1_000_000
"""Most recorded frames (every frame's metrics are kept for the expectations)."""

@dataclass(frozen=True, eq=False)
class SimulationSettings:
    """How to run a scenario.

    Attributes:
        duration: Simulated time [s] > 0.
        timestep: Integration step [s], 0 < timestep <= duration.
        record_interval: Time between recorded frames [s] >= timestep.
        gravity: Whether gravity (-z world, `constants.STANDARD_GRAVITY`) acts.
        base_position: Clamp (introducer exit) position, world frame [m], shape (3,).
        base_quaternion: Clamp orientation (w, x, y, z), shape (4,).
        link_length: Target link length [m] overriding the design's (the run's resolution), or None.
        magnet_interaction: Whether the rigid magnets interact, or None: the design's choice.
        links_per_twist: One twist hinge per this many links (`builder.twist_hinges`), >= 1.
    """

    duration: float
    timestep: float = 1e-3
    record_interval: float = 0.01
    gravity: bool = True
    base_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0, 0.0]))
    link_length: float | None = None
    magnet_interaction: bool | None = None
    links_per_twist: int = 1


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario.

    Attributes:
        name: Label (default: the file stem).
        description: Free text.
        path: The scenario file.
        design: The tentacle design (`tentacle_sim.design.model.Design`).
        design_path: The design file, or None for an inline ``[design]``.
        design_text: Bytes of the design file (b"" for an inline design: it is in `scenario_text`).
        scenario_text: Bytes of the scenario file.
        simulation: Run settings.
        field: The nominal (commanded) field B(t) [T].
        field_error: The seeded field-error model; `applied_field` combines the two.
        keyframes: The keyframe part of `field`, or None.
        rotating: The rotating part of `field`, or None.
        insertion: Exposed length schedule, or None (the whole tentacle is out).
        obstacles: Static obstacles, world frame.
        desired_path: Desired tip path [m], shape (n, 3), or None.
        expectations: Bounds on recorded metrics.
        external: External permanent magnets (``[[field.dipole]]``), added to `field`.
        lumen: The anatomy the tentacle moves in (``[lumen] file``), or None (free space).
        lumen_path: The lumen file, or None.
    """

    name: str
    description: str
    path: Path
    design: Design
    design_path: Path | None
    design_text: bytes
    scenario_text: bytes
    simulation: SimulationSettings
    field: FieldSource
    field_error: FieldError
    keyframes: KeyframeField | None
    rotating: RotatingField | None
    insertion: InsertionSchedule | None
    obstacles: tuple[Obstacle, ...]
    desired_path: np.ndarray | None
    expectations: tuple[Expectation, ...]
    external: ExternalMagnets = ExternalMagnets()
    lumen: Lumen | None = None
    lumen_path: Path | None = None

    @property
    def deployed_length(self) -> float:
        """The longest exposed length of the run [m]: the insertion's largest, or the whole tentacle."""
        return self.insertion.max_length if self.insertion is not None else self.design.total_length

    @property
    def applied_field(self) -> PerturbedField:
        """The field the tentacle feels: `field` with `field_error` applied [T]."""
        return PerturbedField(self.field, self.field_error)

    @property
    def metric_names(self) -> tuple[str, ...]:
        """Metric names for this design (see `expectations.metric_names`)."""
        return metric_names((m.name for m in self.design.magnets), lumen=self.lumen is not None)

    @property
    def attachments(self) -> dict[str, bytes]:
        """Files to embed in recordings: ``scenario.toml`` and, for a design file, ``design.toml``."""
        out = {"scenario.toml": self.scenario_text}
        if self.design_path is not None:
            out["design.toml"] = self.design_text
        return out


