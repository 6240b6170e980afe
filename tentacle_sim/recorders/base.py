"""The recorder interface (`tentacle_sim.runs.recording`) and the checks every recorder shares.

A recorder is opened once with a `RecordingInfo` (what does not change during a run), receives one
`Frame` per recorded instant, and is closed in every exit path (normal end, Ctrl-C, SIGTERM,
divergence). It writes to `partial_path` of its target and renames that onto the target when it
closes, so an earlier recording is replaced only by a finished one; after a hard kill (SIGKILL,
out of memory) the partial file stays, readable up to its last flushed chunk.
Recorders never import the physics; the physics never imports a recorder.
"""

from __future__ import annotations

from pathlib import Path
import numpy as np

from tentacle_sim.chain.obstacles import OBSTACLE_KINDS
from tentacle_sim.runs.recording import Frame, LumenMesh, MagnetInfo, Recorder, RecordingInfo

__all__ = ["MagnetInfo", "LumenMesh", "RecordingInfo", "Frame", "Recorder", "check_frame", "check_obstacles", "desired_path",
           "loaded_contacts",
           "partial_path", "PARTIAL_SUFFIX", "OBSTACLE_KINDS"]

PARTIAL_SUFFIX = ".partial"
"""Appended to a target's name while its recording is being written."""


def check_frame(info: RecordingInfo, frame: Frame) -> None:
    """Raise ValueError naming the first field of `frame` whose shape does not fit `info`."""
    expected = {
        "body_positions": (len(info.body_names), 3),
        "body_quaternions": (len(info.body_names), 4),
        "magnet_positions": (len(info.magnets), 3),
        "magnet_moments": (len(info.magnets), 3),
        "field": (3,),
        "metrics": (len(info.metric_names),),
    }
    for key, shape in expected.items():
        found = np.shape(getattr(frame, key))
        if found != shape:
            raise ValueError(f"frame.{key} must have shape {shape}, found {found}")
    cl = np.shape(frame.centreline)
    if len(cl) != 2 or cl[1] != 3:
        raise ValueError(f"frame.centreline must have shape (npoint, 3), found {cl}")
    k = np.shape(frame.contact_forces)
    if len(k) != 1:
        raise ValueError(f"frame.contact_forces must have shape (k,), found {k}")
    for key in ("contact_points", "contact_normals"):
        found = np.shape(getattr(frame, key))
        if found != (k[0], 3):
            raise ValueError(f"frame.{key} must have shape {(k[0], 3)}, found {found}")


def loaded_contacts(frame: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The wall contacts of `frame` that carry a normal force (> 0), the ones recorders draw:
    points (k, 3) [m], normals (k, 3), forces (k,) [N], float arrays in the frame's order.

    MuJoCo keeps a contact from the wall's margin + gap on, with no force outside the margin: such
    a contact is near the wall, not on it.
    """
    forces = np.asarray(frame.contact_forces, dtype=float).reshape(-1)
    loaded = forces > 0
    return (np.asarray(frame.contact_points, dtype=float).reshape(-1, 3)[loaded],
            np.asarray(frame.contact_normals, dtype=float).reshape(-1, 3)[loaded], forces[loaded])


def check_obstacles(info: RecordingInfo) -> None:
    """Raise ValueError naming the first obstacle of `info` whose kind no recorder draws."""
    for i, ob in enumerate(info.obstacles):
        if ob.kind not in OBSTACLE_KINDS:
            raise ValueError(f"obstacle {ob.name or i}: kind must be one of {tuple(OBSTACLE_KINDS)}, found {ob.kind!r}")


def desired_path(info: RecordingInfo) -> np.ndarray | None:
    """`info.desired_path` as a float array of shape (n, 3) [m], or None; ValueError for another shape."""
    if info.desired_path is None:
        return None
    path = np.asarray(info.desired_path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3:
        raise ValueError(f"desired_path must have shape (n, 3), found {path.shape}")
    return path


def partial_path(path: str | Path) -> Path:
    """Where a recording for `path` is written until it is closed: ``<name>.partial`` beside it."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)
