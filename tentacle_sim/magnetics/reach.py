"""Where the point-dipole model of an external magnet breaks down: inside the tentacle's reach.

A point dipole's field grows as 1/r^3 and is singular at its centre; a real magnet that close
would touch the tentacle. So an external magnet may come no closer than the section radius to the
tentacle's centreline: in the rest body (checked when the scenario is read: an `InputError`, exit
2) and in the current body (checked every step: the run stops with a message, as on divergence).
The choice is to refuse, not to clamp: a clamped field would be a different, made-up field.
"""

from __future__ import annotations

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.geometry.rotations import quat_to_matrix

__all__ = ["PATH_SAMPLES", "segment_distance", "check_outside_rest_body", "too_close"]

PATH_SAMPLES = 16
"""Samples of an external magnet's path between two keyframes for the rest-body check."""


def segment_distance(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance [m] of `points` (n, 3) [m] from the segment start-end [m], shape (n,)."""
    axis = end - start
    length2 = float(axis @ axis)
    s = np.clip((points - start) @ axis / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(points))
    return np.linalg.norm(points - (start + s[:, None] * axis), axis=1)


def _path_times(times: np.ndarray) -> np.ndarray:
    if len(times) == 1:
        return times.copy()
    fractions = np.linspace(0.0, 1.0, PATH_SAMPLES, endpoint=False)
    inner = (times[:-1, None] + fractions[None, :] * np.diff(times)[:, None]).reshape(-1)
    return np.append(inner, times[-1])


def check_outside_rest_body(field_table, external, design, simulation, insertion) -> None:
    """Refuse an external magnet whose path comes within a section radius of the rest centreline.

    The rest centreline runs from the base along its z axis for the design's length (the exposed
    part at full insertion). Raises `InputError` naming ``field.dipole[i].keyframes``.
    """
    radius = max(s.diameter for s in design.segments) / 2.0
    base = np.asarray(simulation.base_position, dtype=float)
    tip = base + design.total_length * quat_to_matrix(np.asarray(simulation.base_quaternion, float))[:, 2]
    for i, magnet in enumerate(external.magnets):
        ts = _path_times(magnet.times)
        positions, _ = magnet.poses(ts)
        distance = segment_distance(positions, base, tip)
        k = int(np.argmin(distance))
        if distance[k] < radius:
            raise InputError(field_table.source, magnet.key or f"{field_table.key('dipole')}[{i}].keyframes",
                             f"a magnet path at least the section radius ({radius * 1e3:g} mm) from the "
                             "rest centreline (the point-dipole model breaks down inside the tentacle)",
                             f"<{distance[k] * 1e3:.3g} mm from it at t = {ts[k]:g} s, at "
                             f"{np.round(positions[k], 6).tolist()} m>")


def too_close(dipole_positions: np.ndarray, body_points: np.ndarray, radii: np.ndarray) -> tuple[int, int] | None:
    """(dipole, body point) of the first dipole closer than `radii` [m] to a body point, or None.

    Args:
        dipole_positions: External dipole centres [m], shape (k, 3).
        body_points: Centreline points [m], shape (n, 3).
        radii: Section radius at each point [m], shape (n,).
    """
    d = np.linalg.norm(dipole_positions[:, None, :] - body_points[None, :, :], axis=2)
    hit = np.argwhere(d < radii[None, :])
    return (int(hit[0, 0]), int(hit[0, 1])) if len(hit) else None
