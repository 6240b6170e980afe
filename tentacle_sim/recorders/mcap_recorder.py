"""MCAP recorder that Foxglove opens without configuration.

Topics (log time = publish time = simulation time in [ns], epoch 0):

- ``/tf`` (protobuf ``foxglove.FrameTransforms``): ``world -> base`` (the clamp pose) and
  ``base -> <body name>`` for every tentacle body.
- ``/scene`` (protobuf ``foxglove.SceneUpdate``), all entities in frame ``world``:
  ``tentacle`` (centreline as a line strip, thickness = mean section diameter),
  ``<magnet name>`` (cylinder), ``<magnet name>/moment`` (arrow along m), ``field`` (arrow along B,
  anchored beside the base), ``external/<name>`` (sphere) and ``external/<name>/moment`` (arrow) for
  every external magnet of ``[[field.dipole]]``, ``obstacle/<name>`` (cube; cylinder and two spheres for a capsule;
  thin cube for a plane) and ``desired_path`` (line strip). Static entities are repeated in every
  message so that seeking in Foxglove never loses them (serialized once; zstd shrinks the repeats).
- ``/lumen`` (protobuf ``foxglove.SceneUpdate``), only in a recording with a lumen: one message,
  at the first frame's time, with the entity ``lumen``: the wall's cavity surface as one indexed
  triangle list (the mesh's vertices and faces, world frame), translucent. Foxglove shows the last
  message of a topic before the playback time, so the wall stays after a seek.
- ``/contacts`` (protobuf ``foxglove.SceneUpdate``), only in a recording with a lumen: one message a
  frame with the entity ``contacts``: a sphere at each of the frame's wall contacts that carries a
  force (`base.loaded_contacts`) and an arrow along the contact normal that ends at it (the wall's
  push on the tentacle, coming out of the wall: a tip at the contact stays outside the tentacle),
  its length the normal force times `style.Style.contact_force_scale`; metadata ``normal_forces_N`` (a JSON list of those forces [N],
  in the order of the spheres and arrows, to the last bit) and ``total_N`` (the sum of the frame's
  contact forces: its ``lumen.contact_force`` metric). A frame without contact has an empty entity
  (it clears the previous one).
- ``/metrics`` (JSON with a JSON schema): ``time`` [s], one number per
  `RecordingInfo.metric_names` entry and ``field`` with ``x``, ``y``, ``z``, ``magnitude`` [T].
  A metric that is undefined in a frame (not finite: ``path.error`` without a ``[path]``) is left
  out of that frame's message, never written as ``null``: the schema says number, and Foxglove's
  Plot panel skips a frame that lacks the field instead of plotting a value it cannot read.

Colours, line widths and arrow sizes come from `style.STYLE` (whose values are the ones this
recorder has always written). The file also carries one metadata record ``tentacle_sim``
(scenario name, tentacle_sim version) and every `RecordingInfo.attachments` entry as an
attachment (create and log time 0). Nothing in the file depends on the wall clock: the same
inputs give the same bytes.
"""

from __future__ import annotations

import atexit
import json
import os
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema

from tentacle_sim import __version__
from tentacle_sim.geometry.rotations import quat_conjugate, quat_from_x_to, quat_multiply, quat_to_matrix
from tentacle_sim.recorders.mcap_payload import media_type_for, metrics_message
from tentacle_sim.recorders.base import (Frame, Recorder, RecordingInfo, check_frame, check_obstacles, desired_path,
                                         loaded_contacts, partial_path)
from tentacle_sim.recorders.style import STYLE, ArrowStyle, Rgba, drawn_scales
from tentacle_sim.runs.signals import deferred

__all__ = ["McapRecorder"]

WORLD_FRAME = "world"
BASE_FRAME = "base"
TOPIC_TF = "/tf"
TOPIC_SCENE = "/scene"
TOPIC_METRICS = "/metrics"
TOPIC_LUMEN = "/lumen"
TOPIC_CONTACTS = "/contacts"
METADATA_NAME = "tentacle_sim"
_RESERVED_METRIC_KEYS = ("time", "field")



def _color(rgba: Rgba) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


_COLOR = STYLE.colours(_color)
"""`style.STYLE`'s colours as Foxglove messages, by item (sizes: `STYLE` itself)."""


def time_to_ns(time: float) -> int:
    """Simulation time [s] to an MCAP log time [ns] (epoch 0), rounded to the nearest ns."""
    return int(round(float(time) * 1e9))


def _pose(position, quaternion=(1.0, 0.0, 0.0, 0.0)) -> Pose:
    p = [float(c) for c in position]
    w, x, y, z = (float(c) for c in quaternion)
    return Pose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(x=x, y=y, z=z, w=w))


def _timestamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _line_strip(points: list, thickness: float, color) -> LinePrimitive:
    """A world-frame line strip through `points` (Point3) of `thickness` [m]."""
    return LinePrimitive(type=LinePrimitive.LINE_STRIP, pose=_pose((0, 0, 0)), thickness=thickness,
                         points=points, color=color)


class McapRecorder(Recorder):
    """Writes a run to an MCAP file for Foxglove (see the module docstring for the layout).

    Args:
        path: Output file; parent folders are created. The file is written as `partial_path`
            (``<name>.partial``) and renamed onto `path` by `close`; a hard kill leaves the
            partial file and whatever was at `path` before.
        chunk_size: Uncompressed chunk size [bytes]; a chunk is compressed and written to disk
            when full, so a hard kill loses at most one chunk.
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
        moment_arrow_length, field_arrow_scale, field_anchor: See `style.drawn_scales`.

    Raises:
        ValueError: ``compression`` is not one of the choices, or a frame's arrays do not match
            the `RecordingInfo` (the message names the field, the expected and the found shape).
        RuntimeError: `write` before `open` or after `close`, or `open` twice.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 1024 * 1024,
        compression: str = "zstd",
        moment_arrow_length: float | None = None,
        field_arrow_scale: float | None = None,
        field_anchor: np.ndarray | None = None,
    ):
        choices = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in choices:
            raise ValueError(f"compression must be one of {sorted(choices)}, found {compression!r}")
        self.path = Path(path)
        self._chunk_size = int(chunk_size)
        self._compression = choices[compression]
        self._moment_arrow_length = moment_arrow_length
        self._field_arrow_scale = field_arrow_scale
        self._field_anchor = None if field_anchor is None else np.asarray(field_anchor, dtype=float)
        self._info: RecordingInfo | None = None
        self._writer: McapWriter | None = None
        self._stream = None
        self._closed = False
        self._frame_count = 0
        self._tf_template: FrameTransforms | None = None
        self._line_template: SceneEntity | None = None
        self._schema_ids: dict = {}
        self._lumen_scene: bytes | None = None

    # -- Recorder interface ----------------------------------------------------------------------

    def open(self, info: RecordingInfo) -> None:
        """Create the file; write the header, metadata, attachments, schemas and channels."""
        if self._writer is not None or self._closed:
            raise RuntimeError(f"McapRecorder({str(self.path)!r}) can be opened only once")
        for key in _RESERVED_METRIC_KEYS:
            if key in info.metric_names:
                raise ValueError(
                    f"metric_names must not contain the reserved keys {_RESERVED_METRIC_KEYS}, "
                    f"found {key!r}"
                )
        self._info = info
        nbody = len(info.body_names)
        self._base_q = np.asarray(info.base_quaternion, dtype=float)
        self._base_p = np.asarray(info.base_position, dtype=float)
        self._base_R = quat_to_matrix(self._base_q)
        self._base_q_conj = quat_conjugate(self._base_q / np.linalg.norm(self._base_q))
        self._scales = drawn_scales(info, moment_arrow_length=self._moment_arrow_length,
                                    field_arrow_scale=self._field_arrow_scale, field_anchor=self._field_anchor)
        self._thickness = self._scales.thickness
        self._body_names = list(info.body_names)

        self._static_scene = self._static_entities(info).SerializeToString()  # checks, before any file
        if info.lumen_wall is not None:
            self._lumen_scene = self._lumen_entities(info).SerializeToString()
            self._contact_scale = STYLE.contact_force_scale.per_unit(self._scales.length)  # [m/N]

        self.path.parent.mkdir(parents=True, exist_ok=True)
        index_types = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA
        if info.attachments:
            index_types |= IndexType.ATTACHMENT
        with deferred():
            self._stream = open(partial_path(self.path), "wb")
            self._writer = McapWriter(
                self._stream,
                chunk_size=self._chunk_size,
                compression=self._compression,
                index_types=index_types,
            )
            self._writer.start(profile="", library=f"tentacle_sim/{__version__}")
            atexit.register(self.close)
            self._writer.add_metadata(
                METADATA_NAME,
                {
                    "scenario": str(info.name),
                    "tentacle_sim_version": __version__,
                    "body_count": str(nbody),
                    "magnet_count": str(len(info.magnets)),
                    "metric_names": json.dumps(list(info.metric_names)),
                },
            )
            for name, data in info.attachments.items():
                self._writer.add_attachment(
                    create_time=0, log_time=0, name=name, media_type=media_type_for(name), data=bytes(data)
                )
            self._channels = {
                TOPIC_TF: self._register_protobuf(TOPIC_TF, FrameTransforms),
                TOPIC_SCENE: self._register_protobuf(TOPIC_SCENE, SceneUpdate),
                TOPIC_METRICS: self._register_json_metrics(info.metric_names),
            }
            if self._lumen_scene is not None:  # nothing of these in a recording without a lumen
                self._channels[TOPIC_LUMEN] = self._register_protobuf(TOPIC_LUMEN, SceneUpdate)
                self._channels[TOPIC_CONTACTS] = self._register_protobuf(TOPIC_CONTACTS, SceneUpdate)

    def write(self, frame: Frame) -> None:
        """Write one frame: one message on each of ``/tf``, ``/scene`` and ``/metrics`` (and, with a
        lumen, ``/contacts``, and ``/lumen`` with the first frame)."""
        if self._writer is None or self._closed:
            raise RuntimeError(f"McapRecorder({str(self.path)!r}): write() needs an open recorder")
        info = self._info
        check_frame(info, frame)
        t_ns = time_to_ns(frame.time)
        if t_ns < 0:
            raise ValueError(f"frame.time must be >= 0 [s], found {frame.time!r}")
        # Serialize first (an interrupt here leaves the writer untouched), then hand over.
        tf = self._transforms(frame, t_ns).SerializeToString()
        scene = self._static_scene + self._dynamic_entities(frame, t_ns).SerializeToString()
        metrics = metrics_message(frame.time, info.metric_names, frame.metrics, frame.field)
        metrics_bytes = json.dumps(metrics, separators=(",", ":"), allow_nan=False).encode()
        messages = [(TOPIC_TF, tf), (TOPIC_SCENE, scene), (TOPIC_METRICS, metrics_bytes)]
        if self._lumen_scene is not None:
            if self._frame_count == 0:
                messages.insert(0, (TOPIC_LUMEN, self._lumen_scene))
            messages.append((TOPIC_CONTACTS, self._contact_entities(frame, t_ns).SerializeToString()))
        seq = self._frame_count
        with deferred():
            for topic, data in messages:
                self._writer.add_message(
                    channel_id=self._channels[topic], log_time=t_ns, data=data, publish_time=t_ns, sequence=seq
                )
            self._frame_count += 1

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, then rename the file onto `path`.

        Safe to call twice, also after errors. When finishing the file fails, the partial file is
        left and `path` is untouched.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        with deferred():
            try:
                if self._writer is not None:
                    self._writer.finish()
            finally:
                if self._stream is not None:
                    self._stream.close()
            if self._stream is not None:  # finished: the file may replace the target now
                os.replace(partial_path(self.path), self.path)

    @property
    def frame_count(self) -> int:
        """Frames written so far."""
        return self._frame_count

    # -- helpers ---------------------------------------------------------------------------------

    def _register_protobuf(self, topic: str, message_class) -> int:
        """A channel on `topic`; the message's schema is written once, for its first channel."""
        schema_id = self._schema_ids.get(message_class)
        if schema_id is None:
            schema_id = self._schema_ids[message_class] = register_schema(self._writer, message_class)
        return self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.Protobuf, schema_id=schema_id
        )

    def _register_json_metrics(self, metric_names) -> int:
        # Plain "number" (Foxglove's schema parser wants one type); none is required, because a
        # metric undefined in a frame is left out of it rather than written as null.
        number = {"type": "number", "description": "absent in frames where it is undefined"}
        schema = {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "tentacle_sim.Metrics",
            "type": "object",
            "properties": {
                "time": {"type": "number", "description": "simulation time [s]"},
                **{name: number for name in metric_names},
                "field": {
                    "type": "object",
                    "description": "applied field, world frame [T]",
                    "properties": {k: number for k in ("x", "y", "z", "magnitude")},
                },
            },
        }
        schema_id = self._writer.register_schema(
            name="tentacle_sim.Metrics",
            encoding=SchemaEncoding.JSONSchema,
            data=json.dumps(schema, separators=(",", ":")).encode(),
        )
        return self._writer.register_channel(
            topic=TOPIC_METRICS, message_encoding=MessageEncoding.JSON, schema_id=schema_id
        )

    def _transforms(self, frame: Frame, t_ns: int) -> FrameTransforms:
        # One message reused frame after frame: setting fields in place is ~4x faster than
        # building 40 nested messages, and serializes to the same bytes.
        if self._tf_template is None:
            p, q = self._base_p.tolist(), self._base_q.tolist()
            self._tf_template = FrameTransforms(
                transforms=[
                    FrameTransform(
                        parent_frame_id=WORLD_FRAME,
                        child_frame_id=BASE_FRAME,
                        translation=Vector3(x=p[0], y=p[1], z=p[2]),
                        rotation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]),
                    )
                ]
                + [FrameTransform(parent_frame_id=BASE_FRAME, child_frame_id=name) for name in self._body_names]
            )
            self._tf_list = list(self._tf_template.transforms)
        seconds, nanos = divmod(t_ns, 1_000_000_000)
        rel_p = (np.asarray(frame.body_positions, dtype=float) - self._base_p) @ self._base_R
        rel_q = quat_multiply(self._base_q_conj, np.asarray(frame.body_quaternions, dtype=float))
        transforms = self._tf_list
        stamp = transforms[0].timestamp
        stamp.seconds, stamp.nanos = seconds, nanos
        for t, p, q in zip(transforms[1:], rel_p.tolist(), rel_q.tolist()):
            stamp = t.timestamp
            stamp.seconds, stamp.nanos = seconds, nanos
            tr = t.translation
            tr.x, tr.y, tr.z = p
            rot = t.rotation
            rot.w, rot.x, rot.y, rot.z = q
        return self._tf_template

    def _static_entities(self, info: RecordingInfo) -> SceneUpdate:
        check_obstacles(info)
        path = desired_path(info)
        entities = []
        for i, ob in enumerate(info.obstacles):
            pose = _pose(ob.position, ob.quaternion)
            size = np.asarray(ob.size, dtype=float)
            kv = [KeyValuePair(key="kind", value=ob.kind)]
            entity = SceneEntity(
                frame_id=WORLD_FRAME, id=f"obstacle/{ob.name or i}", metadata=kv
            )
            if ob.kind == "box":
                entity.cubes.append(
                    CubePrimitive(pose=pose, size=Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2]), color=_COLOR["obstacle"])
                )
            elif ob.kind == "capsule":
                r, h = float(size[0]), float(size[1])
                entity.cylinders.append(
                    CylinderPrimitive(pose=pose, size=Vector3(x=2 * r, y=2 * r, z=2 * h), color=_COLOR["obstacle"])
                )
                axis = quat_to_matrix(ob.quaternion)[:, 2]
                for sign in (-1.0, 1.0):
                    entity.spheres.append(
                        SpherePrimitive(
                            pose=_pose(np.asarray(ob.position, dtype=float) + sign * h * axis, ob.quaternion),
                            size=Vector3(x=2 * r, y=2 * r, z=2 * r),
                            color=_COLOR["obstacle"],
                        )
                    )
            else:  # a plane: a thin slab
                entity.cubes.append(
                    CubePrimitive(pose=pose, size=Vector3(x=2 * size[0], y=2 * size[1], z=STYLE.plane_thickness),
                                  color=_COLOR["obstacle"])
                )
            entities.append(entity)
        if path is not None:
            entities.append(
                SceneEntity(
                    frame_id=WORLD_FRAME,
                    id="desired_path",
                    lines=[_line_strip([Point3(x=p[0], y=p[1], z=p[2]) for p in path.tolist()],
                                       STYLE.path.width * self._thickness, _COLOR["path"])],
                )
            )
        return SceneUpdate(entities=entities)

    @staticmethod
    def _lumen_entities(info: RecordingInfo) -> SceneUpdate:
        """The ``/lumen`` message: the wall's cavity surface as one indexed triangle list."""
        wall = info.lumen_wall
        triangles = TriangleListPrimitive(
            pose=_pose((0.0, 0.0, 0.0)),
            points=[Point3(x=p[0], y=p[1], z=p[2]) for p in wall.vertices.tolist()],
            color=_COLOR["lumen_wall"],
            indices=wall.faces.ravel().tolist(),
        )
        kv = [KeyValuePair(key="vertex_count", value=str(len(wall.vertices))),
              KeyValuePair(key="face_count", value=str(len(wall.faces)))]
        return SceneUpdate(entities=[SceneEntity(frame_id=WORLD_FRAME, id="lumen", triangles=[triangles],
                                                 metadata=kv)])

    def _contact_entities(self, frame: Frame, t_ns: int) -> SceneUpdate:
        """The ``/contacts`` message of `frame`: a sphere and a force arrow per loaded wall contact."""
        points, normals, forces = loaded_contacts(frame)
        quats = quat_from_x_to(normals)
        size = STYLE.contact.diameter * self._thickness
        entity = SceneEntity(
            timestamp=_timestamp(t_ns), frame_id=WORLD_FRAME, id="contacts",
            spheres=[SpherePrimitive(pose=_pose(p), size=Vector3(x=size, y=size, z=size), color=_COLOR["contact"])
                     for p in points.tolist()],
            arrows=[self._arrow(p - self._contact_scale * f * n, q, self._contact_scale * f, "contact_force")
                    for p, n, q, f in zip(points, normals, quats, forces.tolist())],
            metadata=[KeyValuePair(key="normal_forces_N", value=json.dumps(forces.tolist())),
                      KeyValuePair(key="total_N", value=repr(float(np.sum(frame.contact_forces))))],
        )
        return SceneUpdate(entities=[entity])

    def _dynamic_entities(self, frame: Frame, t_ns: int) -> SceneUpdate:
        info = self._info
        stamp = _timestamp(t_ns)
        entities = [self._tentacle_entity(frame, t_ns)]
        moments = np.asarray(frame.magnet_moments, dtype=float)
        b = np.asarray(frame.field, dtype=float)
        arrow_q = quat_from_x_to(np.vstack([moments.reshape(-1, 3), b]))  # moments..., field
        quats = np.asarray(frame.body_quaternions, dtype=float)
        for k, magnet in enumerate(info.magnets):
            pos = np.asarray(frame.magnet_positions[k], dtype=float)
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=magnet.name,
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(pos, quats[magnet.body_index] if magnet.body_index >= 0 else self._base_q),
                            size=Vector3(x=magnet.diameter, y=magnet.diameter, z=magnet.length),
                            color=_COLOR["magnet"],
                        )
                    ],
                )
            )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"{magnet.name}/moment",
                    arrows=[self._arrow(pos, arrow_q[k], self._scales.moment_length, "moment")],
                    metadata=[KeyValuePair(key="moment_A_m2", value=repr(float(np.linalg.norm(moments[k]))))],
                )
            )
        entities.extend(self._external_entities(frame, stamp))
        b_norm = float(np.linalg.norm(b))
        entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=WORLD_FRAME,
                id="field",
                arrows=[self._arrow(self._scales.field_anchor, arrow_q[-1], self._scales.field_scale * b_norm,
                                    "field")]
                if b_norm > 0
                else [],
                metadata=[KeyValuePair(key="field_T", value=repr(b_norm))],
            )
        )
        return SceneUpdate(entities=entities)

    def _external_entities(self, frame: Frame, stamp) -> list:
        """External magnets (field sources): ``external/<name>`` (a sphere) and ``.../moment`` (arrow)."""
        names = self._info.external_magnets
        if not names or frame.external_positions is None:
            return []
        positions = np.asarray(frame.external_positions, dtype=float).reshape(-1, 3)
        moments = np.asarray(frame.external_moments, dtype=float).reshape(-1, 3)
        quats = quat_from_x_to(moments)
        size = STYLE.external_magnet.diameter * self._thickness
        out = []
        for k, name in enumerate(names):
            out.append(SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=f"external/{name}",
                                   spheres=[SpherePrimitive(pose=_pose(positions[k]), size=Vector3(x=size, y=size, z=size),
                                                            color=_COLOR["external_magnet"])]))
            out.append(SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=f"external/{name}/moment",
                                   arrows=[self._arrow(positions[k], quats[k], self._scales.external_moment_length,
                                                       "external_moment")],
                                   metadata=[KeyValuePair(key="moment_A_m2",
                                                          value=repr(float(np.linalg.norm(moments[k]))))]))
        return out

    def _tentacle_entity(self, frame: Frame, t_ns: int) -> SceneEntity:
        points = np.asarray(frame.centreline, dtype=float).tolist()
        entity = self._line_template
        if entity is None or len(entity.lines[0].points) != len(points):
            entity = self._line_template = SceneEntity(
                frame_id=WORLD_FRAME,
                id="tentacle",
                lines=[_line_strip([Point3() for _ in points], STYLE.tentacle.width * self._thickness,
                                   _COLOR["tentacle"])],
            )
        entity.timestamp.seconds, entity.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        for point, p in zip(entity.lines[0].points, points):
            point.x, point.y, point.z = p
        return entity

    def _arrow(self, tail, q, length: float, item: str) -> ArrowPrimitive:
        """An arrow `length` [m] long drawn as `STYLE`'s `item` (``"moment"``, ``"field"`` ...)."""
        style: ArrowStyle = getattr(STYLE, item)
        head = style.head(length, self._thickness)
        return ArrowPrimitive(
            pose=_pose(tail, q),
            shaft_length=max(length - head, 0.0),
            shaft_diameter=style.shaft_diameter * self._thickness,
            head_length=head,
            head_diameter=style.head_diameter * self._thickness,
            color=_COLOR[item],
        )
