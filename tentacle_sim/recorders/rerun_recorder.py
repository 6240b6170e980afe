"""Rerun (.rrd) recorder, written headless, logged in batches as the run goes.

Frames are buffered as arrays and sent with ``send_columns`` every `batch_frames` frames or
`batch_seconds` of wall time, whichever comes first, and on `close` (1000 frames in about 0.1 s,
against about 2 s with one ``log`` per frame). Memory stays bounded by one batch, and a hard kill
leaves a file readable up to its last sent batch. Timeline: ``sim_time`` (a duration, simulation
time in [s]). Entities (world frame, metres, z up):

- ``world``: static view coordinates (right-handed, z up).
- ``world/tentacle/bodies`` (Capsules3D): one capsule per body, from its frame origin along its
  local z by its length, with its section radius.
- ``world/tentacle/centreline`` (LineStrips3D): the centreline polyline.
- ``world/magnets`` (Cylinders3D): the magnets; ``world/magnets/moments`` (Arrows3D): their
  moments, drawn with a fixed length.
- ``world/field`` (Arrows3D): the applied field, anchored beside the base, length ∝ |B|.
- ``world/obstacles/<name>`` (static Boxes3D; Capsules3D for a capsule; a thin box for a plane).
- ``world/desired_path`` (static LineStrips3D), when given.
- ``world/lumen`` (static Mesh3D), in a recording with a lumen: the wall's cavity surface (vertex
  normals for the shading), translucent (the alpha of its albedo factor).
- ``world/contacts`` (Points3D), in a recording with a lumen: the frame's wall contacts that carry a
  force (`base.loaded_contacts`), with their
  normal forces [N] as a float64 component ``normal_force_N`` (AnyValues); ``world/contacts/forces``
  (Arrows3D): along each one's normal, ending at it (the wall's push), length ∝ its normal force. A frame
  without contact logs empty lists (nothing drawn).
- ``metrics/<name>`` (Scalars): every `RecordingInfo.metric_names` entry (the name with characters
  other than letters, digits, ``_``, ``-`` and ``.`` replaced by ``_``).
- ``field/magnitude``, ``field/x``, ``field/y``, ``field/z`` (Scalars) [T].

Colours and sizes come from `style.STYLE`, shared with the MCAP recorder and the video.
The default blueprint puts a 3D view of ``world`` beside a column of time-series views (one per
metric, one for the field). ``rerun`` is imported only when a recorder is opened.
"""

from __future__ import annotations

import atexit
import os
import re
import time
from pathlib import Path

import numpy as np

from tentacle_sim.geometry.rotations import quat_rotate
from tentacle_sim.recorders.base import (Frame, Recorder, RecordingInfo, check_frame, check_obstacles, desired_path,
                                         loaded_contacts, partial_path)
from tentacle_sim.recorders.rerun_stream import end_released_streams, open_file_stream
from tentacle_sim.recorders.style import STYLE, rgba8, drawn_scales
from tentacle_sim.runs.signals import deferred

__all__ = ["RerunRecorder", "metric_entity_path"]

APPLICATION_ID = "tentacle_sim"
TIMELINE = "sim_time"
_MAX_METRIC_VIEWS = 8
_RTF_ENTITY = "perf/real_time_factor"
_RTF_WINDOW = 10  # frames the real-time factor is averaged over

_COLOR = STYLE.colours(rgba8)
"""`style.STYLE`'s colours in 8 bits, by item (sizes: `STYLE` itself; Rerun's radii are half its
widths and diameters)."""


def _entity_name(name: str) -> str:
    """`name` with characters other than letters, digits, ``_``, ``-`` and ``.`` replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name)


def metric_entity_path(name: str) -> str:
    """Entity path of a metric's time series, for example ``"metrics/bend_magnet_1"``."""
    return "metrics/" + (_entity_name(name) or "_")


def _external(values, count: int) -> np.ndarray:
    """A frame's external-magnet rows (positions or moments), shape (count, 3); zeros if absent."""
    return np.zeros((count, 3)) if values is None else np.asarray(values, dtype=float).reshape(count, 3)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> (x, y, z, w), shape (..., 4)."""
    return np.roll(np.asarray(q_wxyz, dtype=float), -1, axis=-1)


class RerunRecorder(Recorder):
    """Writes a run to a Rerun .rrd file (see the module docstring for the entities).

    Args:
        path: Output file; parent folders are created. The file is written as `partial_path`
            (``<name>.partial``) and renamed onto `path` by `close`; a hard kill leaves the
            partial file and whatever was at `path` before.
        recording_id: Rerun recording id; default a fresh random one (recordings sharing an id are
            merged by the viewer).
        moment_arrow_length, field_arrow_scale, field_anchor: See `style.drawn_scales`.
        batch_frames: Frames per ``send_columns`` batch [-].
        batch_seconds: Wall time since the last batch after which the next `write` sends the
            buffered frames, however few [s].

    Raises:
        ValueError: A frame's arrays do not match the `RecordingInfo`, or a batch limit is not
            positive.
        RuntimeError: `write` before `open` or after `close`, or `open` twice.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        recording_id: str | None = None,
        moment_arrow_length: float | None = None,
        field_arrow_scale: float | None = None,
        field_anchor: np.ndarray | None = None,
        batch_frames: int = 250,
        batch_seconds: float = 1.0,
    ):
        if not (int(batch_frames) >= 1 and float(batch_seconds) > 0):
            raise ValueError(f"batch_frames must be >= 1 and batch_seconds > 0 [s], found {batch_frames!r}, "
                             f"{batch_seconds!r}")
        self.path = Path(path)
        self._batch_frames = int(batch_frames)
        self._batch_seconds = float(batch_seconds)
        self._recording_id = recording_id
        self._moment_arrow_length = moment_arrow_length
        self._field_arrow_scale = field_arrow_scale
        self._field_anchor = None if field_anchor is None else np.asarray(field_anchor, dtype=float)
        self._info: RecordingInfo | None = None
        self._rec = None
        self._closed = False
        self._frames: list[tuple] = []
        self._batch_started = 0.0
        self._history = (np.zeros(0), np.zeros(0))  # (sim, wall) times [s] of the last sent frames
        self._sent = 0  # frames sent so far
        self._frame_count = 0

    # -- Recorder interface ----------------------------------------------------------------------

    def open(self, info: RecordingInfo) -> None:
        """Create the (partial) file, write the blueprint and the static entities."""
        import rerun as rr

        if self._rec is not None or self._closed:
            raise RuntimeError(f"RerunRecorder({str(self.path)!r}) can be opened only once")
        self._info = info
        self._scales = drawn_scales(info, moment_arrow_length=self._moment_arrow_length,
                                    field_arrow_scale=self._field_arrow_scale, field_anchor=self._field_anchor)
        self._thickness = self._scales.thickness
        self._metric_paths = [metric_entity_path(n) for n in info.metric_names]
        if len(set(self._metric_paths)) != len(self._metric_paths):
            raise ValueError(
                f"metric_names must map to distinct entity paths, found {list(info.metric_names)}"
            )

        # everything that can be refused is built before the file exists
        check_obstacles(info)
        path = desired_path(info)
        static = [("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)]
        static += [self._obstacle_entity(rr, ob, i) for i, ob in enumerate(info.obstacles)]
        if path is not None:
            static.append(("world/desired_path",
                           rr.LineStrips3D([path], radii=0.5 * STYLE.path.width * self._thickness,
                                           colors=[_COLOR["path"]])))
        if info.lumen_wall is not None:
            static.append(("world/lumen", self._lumen_entity(rr, info.lumen_wall)))
            self._contact_scale = STYLE.contact_force_scale.per_unit(self._scales.length)  # [m/N]
        blueprint = self._blueprint()

        self.path.parent.mkdir(parents=True, exist_ok=True)
        with deferred():
            rec = open_file_stream(partial_path(self.path), application_id=APPLICATION_ID,
                                   recording_id=self._recording_id, blueprint=blueprint)
            self._rec = rec
            atexit.register(self.close)
        rec.send_recording_name(str(info.name))
        for entity, archetype in static:
            rec.log(entity, archetype, static=True)
        rec.flush(timeout_sec=0.0)  # start writing the static part; do not wait
        self._batch_started = time.perf_counter()

    def write(self, frame: Frame) -> None:
        """Buffer one frame (copies its arrays); send the batch when it is full or old enough."""
        if self._rec is None or self._closed:
            raise RuntimeError(f"RerunRecorder({str(self.path)!r}): write() needs an open recorder")
        info = self._info
        check_frame(info, frame)
        # the drawn wall contacts, copies (points, normals, forces); none without a lumen
        contacts = loaded_contacts(frame) if info.lumen_wall is not None else (None, None, None)
        self._frames.append(
            (
                float(frame.time),
                np.array(frame.body_positions, dtype=np.float32),
                np.array(frame.body_quaternions, dtype=np.float32),
                np.array(frame.centreline, dtype=np.float32),
                np.array(frame.magnet_positions, dtype=np.float32),
                np.array(frame.magnet_moments, dtype=float),
                np.array(frame.field, dtype=float),
                np.array(frame.metrics, dtype=float),
                np.nan if frame.wall_time is None else float(frame.wall_time),
                _external(frame.external_positions, len(info.external_magnets)),
                _external(frame.external_moments, len(info.external_magnets)),
                *contacts,
            )
        )
        self._frame_count += 1
        # a first batch of one frame would have no real-time factor: wait for a second
        if len(self._frames) >= self._batch_frames or (
            self._frame_count > 1 and time.perf_counter() - self._batch_started >= self._batch_seconds
        ):
            self._send_batch()

    def close(self) -> None:
        """Send the buffered frames, write the footer, rename the file onto `path`, end the threads.

        Safe to call twice and after an exception (what was buffered is still written). When
        finishing the file fails, the partial file is left and `path` is untouched. Ending the
        stream's threads flushes every other live Rerun stream of the process (see
        `rerun_stream.end_released_streams`).
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        rec = self._rec
        if rec is None:
            return
        try:
            with deferred():
                try:
                    if self._frames:
                        self._send_batch()
                finally:
                    self._frames = []
                    rec.flush()
                    rec.disconnect()  # drops the file sink: the footer is written
                os.replace(partial_path(self.path), self.path)
        finally:
            self._rec = rec = None  # the last references: the stream can be swept
            end_released_streams()

    @property
    def frame_count(self) -> int:
        """Frames accepted by `write` so far."""
        return self._frame_count

    # -- helpers ---------------------------------------------------------------------------------

    def _blueprint(self):
        import rerun.blueprint as rrb

        info = self._info
        # one view per kind of quantity, so curves that share a unit share an axis:
        # every magnet's bend together, every twist together, the tip coordinates together, ...
        groups: dict[str, list[str]] = {}
        for path, name in zip(self._metric_paths, info.metric_names):
            head, _, tail = name.rpartition(".")
            key = tail if tail.endswith("_deg") else (head or tail)
            if key in ("abs_twist_deg", "field") or (key in ("path", "ftl") and info.desired_path is None):
                continue  # |twist| repeats twist; |B| has the field view; no path, no error
            groups.setdefault(key, []).append("/" + path)
        if len(groups) <= _MAX_METRIC_VIEWS:
            plots = [rrb.TimeSeriesView(origin="/metrics", contents=paths, name=key.replace("_deg", " [deg]"))
                     for key, paths in groups.items()]
        else:
            plots = [rrb.TimeSeriesView(origin="/metrics", name="metrics")]
        plots.append(rrb.TimeSeriesView(origin="/field", name="field [T]"))
        plots.append(rrb.TimeSeriesView(origin="/" + _RTF_ENTITY, name="real-time factor [-]"))
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/world", name=f"{info.name} 3D"),
                rrb.Vertical(*plots),
                column_shares=[3, 2],
            ),
            collapse_panels=True,
        )

    @staticmethod
    def _lumen_entity(rr, wall):
        """The lumen's wall as a translucent mesh (alpha from `STYLE.lumen_wall`)."""
        return rr.Mesh3D(vertex_positions=wall.vertices.astype(np.float32),
                         triangle_indices=wall.faces.astype(np.uint32),
                         vertex_normals=wall.vertex_normals().astype(np.float32),
                         albedo_factor=_COLOR["lumen_wall"])

    def _obstacle_entity(self, rr, ob, i: int) -> tuple:
        """(entity path, archetype) of one obstacle of a kind `check_obstacles` accepts."""
        entity = f"world/obstacles/{_entity_name(ob.name) if ob.name else i}"
        q = _xyzw(ob.quaternion)
        size = np.asarray(ob.size, dtype=float)
        if ob.kind == "box":
            archetype = rr.Boxes3D(
                centers=[ob.position], half_sizes=[size], quaternions=[q], colors=[_COLOR["obstacle"]], fill_mode="solid"
            )
        elif ob.kind == "capsule":
            r, h = float(size[0]), float(size[1])
            # Rerun's capsule runs from its origin along +z; shift by -h along the local axis.
            axis = quat_rotate(ob.quaternion, [0.0, 0.0, 1.0])
            archetype = rr.Capsules3D(
                lengths=[2 * h],
                radii=[r],
                translations=[np.asarray(ob.position, dtype=float) - h * axis],
                quaternions=[q],
                colors=[_COLOR["obstacle"]],
            )
        else:  # a plane: a thin slab
            archetype = rr.Boxes3D(
                centers=[ob.position],
                half_sizes=[[size[0], size[1], 0.5 * STYLE.plane_thickness]],
                quaternions=[q],
                colors=[_COLOR["obstacle"]],
                fill_mode="solid",
            )
        return entity, archetype

    def _send_batch(self) -> None:
        """Send the buffered frames as one batch of columns and start writing them (no wait).

        Stop signals are held back until the whole batch is sent, so the file never ends with
        some entities of a batch and not the others.
        """
        with deferred():
            frames, self._frames = self._frames, []
            self._batch_started = time.perf_counter()
            self._send_frames(self._rec, frames)
            self._rec.flush(timeout_sec=0.0)

    def _send_frames(self, rec, frames: list[tuple]) -> None:
        import rerun as rr

        info = self._info
        n = len(frames)
        nbody, nmag = len(info.body_names), len(info.magnets)
        times = np.array([f[0] for f in frames])
        index = [rr.TimeColumn(TIMELINE, duration=times)]

        half = 0.5 * self._thickness  # Rerun's radii: half the style's widths and diameters [m]
        if nbody:
            _send_items(rec, "world/tentacle/bodies", index, rr.Capsules3D, n, _COLOR["link"],
                        translations=np.concatenate([f[1] for f in frames]),
                        quaternions=_xyzw(np.concatenate([f[2] for f in frames])),
                        lengths=np.tile(np.asarray(info.body_lengths, dtype=np.float32), n),
                        radii=np.tile(np.asarray(info.body_radii, dtype=np.float32), n))
        _send_items(rec, "world/tentacle/centreline", index, rr.LineStrips3D, n, _COLOR["centreline"],
                    strips=[f[3] for f in frames], radii=np.full(n, STYLE.centreline.width * half, dtype=np.float32))
        if nmag:
            mpos = np.concatenate([f[4] for f in frames])
            body_idx = np.array([m.body_index for m in info.magnets])
            mquat = _xyzw(np.concatenate([f[2][body_idx] for f in frames]))
            # a magnet held by the clamp (body index -1) keeps the base's orientation
            mquat[np.tile(body_idx < 0, n)] = _xyzw(np.asarray(info.base_quaternion, float)[None])[0]
            _send_items(rec, "world/magnets", index, rr.Cylinders3D, n, _COLOR["magnet"],
                        centers=mpos, quaternions=mquat, lengths=np.tile([m.length for m in info.magnets], n),
                        radii=np.tile([0.5 * m.diameter for m in info.magnets], n))
            unit = _unit_rows(np.concatenate([f[5] for f in frames]))
            _send_items(rec, "world/magnets/moments", index, rr.Arrows3D, n, _COLOR["moment"],
                        origins=mpos, vectors=self._scales.moment_length * unit,
                        radii=np.full(n * nmag, STYLE.moment.shaft_diameter * half, dtype=np.float32))
        fields = np.stack([f[6] for f in frames])
        _send_items(rec, "world/field", index, rr.Arrows3D, n, _COLOR["field"],
                    origins=np.tile(self._scales.field_anchor, (n, 1)), vectors=self._scales.field_scale * fields,
                    radii=np.full(n, STYLE.field.shaft_diameter * half, dtype=np.float32))
        next_ = len(info.external_magnets)
        if next_:  # external magnets (field sources): a ball at each centre and its moment's direction
            epos = np.concatenate([f[9] for f in frames])
            eunit = _unit_rows(np.concatenate([f[10] for f in frames]))
            _send_items(rec, "world/external_magnets", index, rr.Points3D, n, _COLOR["external_magnet"],
                        positions=epos,
                        radii=np.full(n * next_, STYLE.external_magnet.diameter * half, dtype=np.float32))
            _send_items(rec, "world/external_magnets/moments", index, rr.Arrows3D, n, _COLOR["external_moment"],
                        origins=epos, vectors=self._scales.external_moment_length * eunit,
                        radii=np.full(n * next_, STYLE.external_moment.shaft_diameter * half, dtype=np.float32))
        if info.lumen_wall is not None:
            self._send_contacts(rec, index, frames, half)
        metrics = np.stack([f[7] for f in frames]) if info.metric_names else np.zeros((n, 0))
        for j, entity in enumerate(self._metric_paths):
            rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=metrics[:, j]))
        rtf = self._real_time_factor(times, np.array([f[8] for f in frames]))
        if rtf is not None:
            rec.send_columns(_RTF_ENTITY, indexes=index, columns=rr.Scalars.columns(scalars=rtf))
        magnitude = np.linalg.norm(fields, axis=1)
        for name, values in (("magnitude", magnitude), ("x", fields[:, 0]), ("y", fields[:, 1]), ("z", fields[:, 2])):
            rec.send_columns(f"field/{name}", indexes=index, columns=rr.Scalars.columns(scalars=values))

    def _send_contacts(self, rec, index, frames: list[tuple], half: float) -> None:
        """Each frame's wall contacts (any number, none included): points, forces, force arrows."""
        import pyarrow as pa
        import rerun as rr

        counts = np.array([len(f[13]) for f in frames])
        points = np.concatenate([f[11] for f in frames]).reshape(-1, 3).astype(np.float32)
        forces = np.concatenate([f[13] for f in frames])
        vectors = (self._contact_scale * forces[:, None] * np.concatenate([f[12] for f in frames]).reshape(-1, 3))
        total = len(forces)
        columns = rr.Points3D.columns(positions=points, colors=_colours(_COLOR["contact"], total),
                                      radii=np.full(total, STYLE.contact.diameter * half, dtype=np.float32))
        # float64, the forces to the last bit; typed, so that a batch without contact still logs its empty rows
        values = rr.AnyValues.columns(normal_force_N=pa.array(forces, type=pa.float64()))
        rec.send_columns("world/contacts", indexes=index,
                         columns=[*columns.partition(counts), *values.partition(counts)])
        arrows = rr.Arrows3D.columns(origins=points - vectors.astype(np.float32), vectors=vectors.astype(np.float32),
                                     colors=_colours(_COLOR["contact_force"], total),
                                     radii=np.full(total, STYLE.contact_force.shaft_diameter * half, dtype=np.float32))
        rec.send_columns("world/contacts/forces", indexes=index, columns=arrows.partition(counts))

    def _real_time_factor(self, times: np.ndarray, wall: np.ndarray) -> np.ndarray | None:
        """Simulated over wall seconds across a window of up to `_RTF_WINDOW` frames, one per frame.

        The window reaches back into earlier batches; the run's first frame takes the second's
        value. None when a wall time of the batch is missing or the run has a single frame.
        """
        past_t, past_w = self._history
        all_t, all_w = np.concatenate([past_t, times]), np.concatenate([past_w, wall])
        self._history = (all_t[-_RTF_WINDOW:], all_w[-_RTF_WINDOW:])
        n, first = len(times), self._sent  # run index of times[0]
        self._sent += n
        if first + n < 2 or not np.all(np.isfinite(wall)):
            return None
        here = np.arange(len(past_t), len(all_t))
        back = here - np.minimum(first + np.arange(n), _RTF_WINDOW)
        dt_wall = all_w[here] - all_w[back]
        rtf = np.divide(all_t[here] - all_t[back], dt_wall, out=np.full(n, np.nan), where=dt_wall > 0)
        if first == 0:
            rtf[0] = rtf[1]
        return rtf


def _send_items(rec, entity: str, index, archetype, n: int, colour, **components) -> None:
    """Send `n` frames of one Rerun `archetype` (``rr.Arrows3D`` ...), each frame the same number of
    items: every one of `components` holds that number times `n` rows, every item in `colour` (8 bits)."""
    count = len(next(iter(components.values())))
    columns = archetype.columns(colors=_colours(colour, count), **components)
    rec.send_columns(entity, indexes=index, columns=columns.partition(np.full(n, count // n)))


def _colours(rgba8_colour, count: int) -> np.ndarray:
    """`count` rows of one 8-bit colour, shape (count, channels), uint8."""
    return np.tile(np.array(rgba8_colour, dtype=np.uint8), (count, 1))


def _unit_rows(v: np.ndarray) -> np.ndarray:
    """Each row of `v` scaled to unit length; zero rows stay zero (a moment drawn with fixed length)."""
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)
