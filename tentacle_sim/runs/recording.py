"""What a replay hands to every recorder: the `Recorder` interface and its plain data.

A recorder is opened once with a `RecordingInfo` (what does not change during a run), receives one
`Frame` per recorded instant, and is closed in every exit path (normal end, Ctrl-C, SIGTERM,
divergence). The recorders themselves live in `tentacle_sim.recorders` (above this layer): a replay
only knows this interface, so the runs never import a recorder.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tentacle_sim.chain.obstacles import Obstacle

__all__ = ["MagnetInfo", "LumenMesh", "RecordingInfo", "Frame", "Recorder"]


@dataclass(frozen=True)
class MagnetInfo:
    """A rigid magnet embedded in the tentacle.

    Attributes:
        name: Label (``"magnet_1"`` is nearest the clamp).
        body_index: Index into `Frame.body_positions` of the body that carries it; -1 for a magnet
            carried by the clamp (orientation `RecordingInfo.base_quaternion`).
        diameter: Magnet diameter [m].
        length: Magnet length [m].
        offset: Centre of the magnet in its body frame [m], shape (3,).
    """

    name: str
    body_index: int
    diameter: float
    length: float
    offset: np.ndarray


@dataclass(frozen=True, eq=False)
class LumenMesh:
    """The closed cavity surface of a lumen's wall, world frame.

    Attributes:
        vertices: Vertex positions [m], shape (V, 3).
        faces: Triangles as vertex indices, counter-clockwise seen from outside the cavity
            (outward normals), shape (F, 3).
    """

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self):
        vertices = np.asarray(self.vertices, dtype=float)
        faces = np.asarray(self.faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"lumen mesh vertices must have shape (V, 3), found {vertices.shape}")
        inside = faces.size == 0 or (faces.min() >= 0 and faces.max() < len(vertices))
        if faces.ndim != 2 or faces.shape[1] != 3 or not inside:
            raise ValueError(f"lumen mesh faces must have shape (F, 3) and index the {len(vertices)} vertices")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)

    def vertex_normals(self) -> np.ndarray:
        """Unit outward normal at each vertex, the area-weighted mean of its faces', shape (V, 3)."""
        v, f = self.vertices, self.faces
        face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length: twice the area
        normals = np.zeros_like(v)
        for k in range(3):
            np.add.at(normals, f[:, k], face_n)
        norm = np.linalg.norm(normals, axis=1, keepdims=True)
        return np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)


@dataclass(frozen=True)
class RecordingInfo:
    """What stays fixed during a run.

    Attributes:
        name: Scenario name.
        body_names: Names of the tentacle's rigid bodies, clamp outwards.
        body_radii: Section radius of each body [m].
        body_lengths: Length of each body along its local z [m] (the body spans z in [0, length]).
        magnets: The magnets.
        obstacles: Static obstacles.
        desired_path: Optional path the tip should follow, shape (n, 3) [m], or None.
        metric_names: Names of the scalar metrics each `Frame.metrics` carries, in order.
        attachments: Files to embed (for example the scenario and design), name -> bytes.
        base_position: Clamp/introducer exit position [m], world frame.
        base_quaternion: Clamp orientation (w, x, y, z).
        external_magnets: Names of the external permanent magnets (field sources), in order.
        lumen_wall: The wall of the lumen the run is in (drawn translucent), or None in free space.
            Only a recording with a lumen draws `Frame`'s wall contacts.
    """

    name: str
    body_names: tuple[str, ...]
    body_radii: np.ndarray
    body_lengths: np.ndarray
    magnets: tuple[MagnetInfo, ...]
    obstacles: tuple[Obstacle, ...] = ()
    desired_path: np.ndarray | None = None
    metric_names: tuple[str, ...] = ()
    attachments: dict[str, bytes] = field(default_factory=dict)
    base_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0, 0.0]))
    external_magnets: tuple[str, ...] = ()
    lumen_wall: LumenMesh | None = None


def _no_points() -> np.ndarray:
    return np.zeros((0, 3))


def _no_values() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class Frame:
    """One recorded instant.

    Attributes:
        time: Simulation time [s].
        body_positions: Body frame origins, world frame [m], shape (nbody, 3).
        body_quaternions: Body orientations (w, x, y, z), shape (nbody, 4).
        centreline: Centreline polyline from clamp to tip [m], shape (npoint, 3).
        magnet_positions: Magnet centres [m], shape (nmagnet, 3).
        magnet_moments: Magnet dipole moments, world frame [A m^2], shape (nmagnet, 3).
        field: Applied field (with errors) [T], shape (3,).
        metrics: Values for `RecordingInfo.metric_names`, same order, shape (nmetric,).
        wall_time: Wall-clock seconds since the run started, or None. Only recorders that are not
            byte-reproducible anyway (Rerun) use it, for the real-time factor.
        external_positions: Centres of the external magnets [m], shape (nexternal, 3), or None.
        external_moments: Their moments, world frame [A m^2], shape (nexternal, 3), or None.
        contact_points: The frame's active contacts with the lumen wall [m], shape (k, 3) (none
            without a lumen).
        contact_normals: Their unit normals, from the wall into the lumen (the direction of the
            wall's push on the tentacle), shape (k, 3).
        contact_forces: Their normal forces [N], >= 0, shape (k,); the sum is the frame's
            ``lumen.contact_force`` metric.
    """

    time: float
    body_positions: np.ndarray
    body_quaternions: np.ndarray
    centreline: np.ndarray
    magnet_positions: np.ndarray
    magnet_moments: np.ndarray
    field: np.ndarray
    metrics: np.ndarray
    wall_time: float | None = None
    external_positions: np.ndarray | None = None
    external_moments: np.ndarray | None = None
    contact_points: np.ndarray = field(default_factory=_no_points)
    contact_normals: np.ndarray = field(default_factory=_no_points)
    contact_forces: np.ndarray = field(default_factory=_no_values)


class Recorder(abc.ABC):
    """Writes a run to some sink. `close` must be safe to call twice and after a failed `write`."""

    @abc.abstractmethod
    def open(self, info: RecordingInfo) -> None:
        """Start the recording."""

    @abc.abstractmethod
    def write(self, frame: Frame) -> None:
        """Record one frame."""

    @abc.abstractmethod
    def close(self) -> None:
        """Finish the recording so the file is valid."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
