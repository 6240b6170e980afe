"""What an EPM plan is made of: its settings and constraints, pose errors, and per-step results.

`feasible` is the exact constraint check every accepted pose passes (`epm_planner`): each centre in
the workspace box, at least the minimum distance from the sampled tentacle and (with a lumen)
outside its wall by as much, and, between steps dt apart, at most max_speed dt of travel and
max_turn_rate dt of turn, each within `FEASIBILITY_TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tentacle_sim.planning.epm import EpmPoses, angle_between, turned
from tentacle_sim.planning.planner import Plan
from tentacle_sim.planning.steps import StepResult

__all__ = ["EpmSettings", "EpmStepResult", "EpmPlan", "PoseError", "FEASIBILITY_TOLERANCE", "feasible",
           "lumen_distance", "distances"]

FEASIBILITY_TOLERANCE = 1e-9
"""Relative slack [-] within which a trial pose counts as meeting a distance, travel or turn limit."""


@dataclass(frozen=True)
class EpmSettings:
    """EPM planner options (SI units).

    Attributes:
        moment: Moment magnitude M of every EPM [A m^2] > 0.
        min_distance: Least distance of each EPM's centre from every point of the exposed tentacle's
            centreline, and from the lumen wall with a lumen [m].
        workspace: (lower corner, upper corner) of the box each centre stays in [m], world frame.
        max_speed: Largest EPM travel per second between steps [m/s], or None.
        max_turn_rate: Largest turn of an EPM's moment per second between steps [rad/s], or None.
        speed: Insertion speed [m/s] (sets the time between steps).
        substeps: Increments between steps in the quasi-static follow-through.
        max_iterations: Levenberg-Marquardt iterations per step.
        min_margin: Least stability margin [-] of a planned equilibrium (smallest free-hinge
            eigenvalue with the EPMs over the same without them, as `StepResult.stability_margin`):
            an EPM close by can stiffen or soften the tentacle far more than a uniform field, and a
            pose at the edge of an instability is one a small pose error tips over.
    """

    moment: float
    min_distance: float
    workspace: tuple[np.ndarray, np.ndarray]
    max_speed: float | None = None
    max_turn_rate: float | None = None
    speed: float = 0.0025
    substeps: int = 4
    max_iterations: int = 50
    min_margin: float = 0.05


@dataclass(frozen=True)
class PoseError:
    """A constant error of every commanded EPM pose (one seeded draw per EPM).

    Attributes:
        position: Centre offset [m] (its direction drawn at random per EPM).
        angle: Moment turn [rad] (about an axis drawn at random, normal to the moment).
        seed: Random seed; None: no error.
    """

    position: float = 0.0
    angle: float = 0.0
    seed: int | None = None

    def apply(self, poses: EpmPoses) -> EpmPoses:
        if self.seed is None or (self.position == 0 and self.angle == 0):
            return poses
        rng = np.random.default_rng(self.seed)
        offsets = rng.normal(size=(len(poses), 3))
        offsets *= self.position / np.linalg.norm(offsets, axis=1, keepdims=True)
        turns = rng.normal(size=(len(poses), 2))
        turns *= np.tan(self.angle) / np.linalg.norm(turns, axis=1, keepdims=True)
        # the turn basis of the nominal direction is fixed per step, so the error axis follows the moment
        return EpmPoses(poses.positions + offsets, [turned(u, t) for u, t in zip(poses.directions, turns)],
                        poses.moment)


@dataclass(frozen=True)
class EpmStepResult(StepResult):
    """A `StepResult` of an EPM plan; `field` and `applied_field` are the EPMs' field at the tip.

    Attributes:
        poses: The commanded EPM poses.
        applied_poses: The poses the tentacle felt (with pose errors).
        distances: Per EPM, its least distance to the sampled exposed centreline [m], shape (k,).
        peak_field: Largest |B| the EPMs apply over the sampled exposed centreline [T].
    """

    poses: EpmPoses | None = None
    applied_poses: EpmPoses | None = None
    distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peak_field: float = 0.0

    def as_dict(self) -> dict:
        out = super().as_dict()
        out["peak_field"] = self.peak_field
        out["epm"] = [{"position": p.tolist(), "direction": u.tolist(), "distance": float(d)}
                      for p, u, d in zip(self.poses.positions, self.poses.directions, self.distances)]
        return out


@dataclass(frozen=True)
class EpmPlan(Plan):
    """A planned EPM deployment: `Plan` plus the poses (`fields` is the field at the tip per step).

    Attributes:
        poses: Per step, the EPMs' commanded poses.
        names: The EPMs' names.
        start: The pose at which the EPMs started.
    """

    poses: tuple[EpmPoses, ...] = ()
    names: tuple[str, ...] = ()
    start: EpmPoses | None = None

    @property
    def moment(self) -> float:
        return self.poses[0].moment

    @property
    def min_distance(self) -> float:
        """Closest approach of any EPM to the tentacle over all steps [m]."""
        return float(min(np.min(s.distances) for s in self.steps))

    @property
    def peak_field(self) -> float:
        """Largest |B| on the tentacle over all steps [T]."""
        return float(max(s.peak_field for s in self.steps))

    def actuator(self, times) -> dict:
        """The JSON ``actuator`` block: kind, and per magnet its name, moment [A m^2], start pose and
        keyframes [t, x, y, z, mx, my, mz] at the steps' times `times` [s] (the written scenario's)."""
        magnets = []
        for e, name in enumerate(self.names):
            keys = [[float(t)] + p.positions[e].tolist() + p.moments[e].tolist() for t, p in zip(times, self.poses)]
            magnets.append({"name": name, "moment": self.moment, "keyframes": keys,
                            "start": self.start.positions[e].tolist() + self.start.moments[e].tolist()})
        return {"kind": "epm", "magnets": magnets}


def distances(poses: EpmPoses, points: np.ndarray) -> np.ndarray:
    """Per EPM, its least distance to `points` [m], shape (k,)."""
    return np.array([float(np.min(np.linalg.norm(points - c, axis=1))) for c in poses.positions])


def lumen_distance(lumen, centres: np.ndarray):
    """Distance of each centre outside the lumen wall [m] and its gradient, or None without a lumen."""
    if lumen is None:
        return None
    c, g = lumen.clearance_gradient(centres)
    return -np.asarray(c, float), -np.asarray(g, float)


def feasible(settings: EpmSettings, poses: EpmPoses, points: np.ndarray, lumen=None,
             previous: EpmPoses | None = None, dt: float = 0.0) -> bool:
    """Whether `poses` meet every constraint of `settings` against tentacle `points` [m], the wall of
    `lumen` (or None) and, between steps dt [s] apart, the `previous` poses (or None)."""
    s = settings
    tol = FEASIBILITY_TOLERANCE
    lo, hi = s.workspace
    span = float(np.max(np.asarray(hi) - np.asarray(lo)))
    if np.any(poses.positions < lo - tol * span) or np.any(poses.positions > hi + tol * span):
        return False
    if np.any(distances(poses, points) < s.min_distance * (1 - tol)):
        return False
    wall = lumen_distance(lumen, poses.positions)
    if wall is not None and np.any(wall[0] < s.min_distance * (1 - tol)):
        return False
    if previous is not None and s.max_speed is not None:
        travel = np.linalg.norm(poses.positions - previous.positions, axis=1)
        if np.any(travel > s.max_speed * dt * (1 + tol) + 1e-15):
            return False
    if previous is not None and s.max_turn_rate is not None:
        turns = [angle_between(u, v) for u, v in zip(poses.directions, previous.directions)]
        if np.any(np.array(turns) > s.max_turn_rate * dt * (1 + tol) + 1e-12):
            return False
    return True


