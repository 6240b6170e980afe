"""Pictures of a run, rendered offscreen: an MP4 video (`VideoRecorder`) or one PNG (`SnapshotRecorder`).

Each frame is drawn by `frame_render.FrameRenderer` (fixed 3/4 camera, tentacle, magnets, field
and moment arrows, caption with time, |B| and twist) through a headless OpenGL backend (EGL, else
OSMesa; see `offscreen`). The video is H.264 (libx264; MPEG-4 part 2 where PyAV's FFmpeg lacks
it), yuv420p, one video frame per recorded frame at a constant rate, in a fragmented MP4 (a new
fragment at each key frame, one a second): a hard kill leaves a ``.partial`` file that plays up
to its last fragment. PyAV (``av``) and Pillow are imported when a recorder is opened.
"""

from __future__ import annotations

import atexit
import importlib.util
import math
import os
from fractions import Fraction
from pathlib import Path

import numpy as np

from tentacle_sim.errors import NotAvailableError
from tentacle_sim.recorders.offscreen import MAX_IMAGE_SIDE, MIN_IMAGE_SIDE, valid_image_size
from tentacle_sim.recorders.base import Frame, Recorder, RecordingInfo, check_frame, partial_path
from tentacle_sim.runs.signals import deferred

__all__ = ["VideoRecorder", "SnapshotRecorder", "require_video", "DEFAULT_SIZE", "DEFAULT_FPS", "VIDEO_CODECS"]

DEFAULT_SIZE = (640, 480)
"""Default image size (width, height) [pixels]."""
DEFAULT_FPS = 25.0
"""Frame rate of a video of a single frame [1/s]."""
MIN_FPS, MAX_FPS = 0.1, 1000.0
"""Frame rates the recorder accepts [1/s]."""
VIDEO_CODECS = ("libx264", "mpeg4")
"""Encoders tried in order."""
INSTALL_HINT = 'pip install "tentacle_sim[video]"'


def require_video():
    """The `av` module (PyAV), else `NotAvailableError` saying how to install it."""
    try:
        import av
    except ImportError:
        raise NotAvailableError(f"video output needs PyAV, which is not installed: {INSTALL_HINT}") from None
    return av


def _renderer(info: RecordingInfo, size: tuple[int, int], arrows: dict):
    from tentacle_sim.recorders.frame_render import FrameRenderer

    if importlib.util.find_spec("PIL") is None:  # the caption and the PNG
        raise NotAvailableError(f"video output needs Pillow, which is not installed: {INSTALL_HINT}")
    return FrameRenderer(info, size[0], size[1], **arrows)


def _frame_rate(fps: float) -> Fraction:
    """`fps` [1/s] as the exact fraction the encoder takes (25, 30000/1001, 100/3 ...)."""
    if not (math.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS):
        raise ValueError(f"the frame rate must be in [{MIN_FPS:g}, {MAX_FPS:g}] frames per second, found {fps!r}")
    return Fraction(fps).limit_denominator(1001)


def _check_size(size) -> tuple[int, int]:
    width, height = (int(v) for v in size)
    if (width, height) != tuple(size) or not valid_image_size(width, height):
        raise ValueError(f"size must be two even numbers of pixels in [{MIN_IMAGE_SIDE}, {MAX_IMAGE_SIDE}], found {size!r}")
    return width, height


class VideoRecorder(Recorder):
    """Writes a run to an MP4 video, one video frame per recorded frame.

    Args:
        path: Output file (.mp4); parent folders are created. Written as `partial_path`
            (``<name>.partial``) and renamed onto `path` by `close`.
        fps: Video frames per second [1/s]; None (default) plays the run in real time: one over
            the time between its first two frames (`DEFAULT_FPS` for a run of one frame).
        size: (width, height) [pixels], even numbers.
        crf: libx264 constant rate factor [-] (lower is better and larger; 18-28 is usual).
        moment_arrow_length, field_arrow_scale, field_anchor: See `frame_render.FrameRenderer`.

    Raises:
        ValueError: A bad `fps` or `size`, frames whose times do not increase, or a frame that
            does not fit the `RecordingInfo`.
        NotAvailableError: (`open`) PyAV or Pillow is missing, or no OpenGL backend works.
        RuntimeError: `write` before `open` or after `close`, or `open` twice.
    """

    def __init__(self, path: str | Path, *, fps: float | None = None, size: tuple[int, int] = DEFAULT_SIZE,
                 crf: int = 20, moment_arrow_length: float | None = None,
                 field_arrow_scale: float | None = None, field_anchor: np.ndarray | None = None):
        self.path = Path(path)
        self.fps = None if fps is None else _frame_rate(fps)
        self.size = _check_size(size)
        self._crf = int(crf)
        self._arrows = dict(moment_arrow_length=moment_arrow_length, field_arrow_scale=field_arrow_scale,
                            field_anchor=field_anchor)
        self._info: RecordingInfo | None = None
        self._renderer = None
        self._container = None
        self._codec: str | None = None
        self._stream = None
        self._first: tuple[float, np.ndarray] | None = None  # (time, image) until the rate is known
        self._opened = False
        self._closed = False
        self._frame_count = 0

    @property
    def frame_count(self) -> int:
        """Frames accepted by `write` so far."""
        return self._frame_count

    @property
    def codec(self) -> str | None:
        """The encoder in use, once opened."""
        return self._codec

    def open(self, info: RecordingInfo) -> None:
        """Start the renderer (a GL context), pick the encoder, create the partial file."""
        if self._opened or self._closed:
            raise RuntimeError(f"VideoRecorder({str(self.path)!r}) can be opened only once")
        self._opened = True
        av = require_video()
        self._info = info
        self._renderer = _renderer(info, self.size, self._arrows)  # refused before any file exists
        self._codec = next((c for c in VIDEO_CODECS if c in av.codecs_available), None)
        if self._codec is None:
            raise NotAvailableError(f"PyAV's FFmpeg has none of the video encoders {list(VIDEO_CODECS)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with deferred():
            self._container = av.open(str(partial_path(self.path)), mode="w", format="mp4",
                                      options={"movflags": "frag_keyframe+empty_moov+default_base_moof",
                                               "flush_packets": "1"})  # to disk, fragment by fragment
            atexit.register(self.close)

    def write(self, frame: Frame) -> None:
        """Render `frame` and encode it as the next video frame."""
        if self._container is None or self._closed:
            raise RuntimeError(f"VideoRecorder({str(self.path)!r}): write() needs an open recorder")
        check_frame(self._info, frame)
        image = self._renderer.render(frame)
        if self._stream is None:
            if self._first is None and self.fps is None:
                self._first = (float(frame.time), image)  # the rate comes with the next frame
                self._frame_count += 1
                return
            if self.fps is None:
                interval = float(frame.time) - self._first[0]
                if not interval > 0:
                    raise ValueError(f"frame times must increase, found {self._first[0]!r} then {frame.time!r} s")
                self.fps = _frame_rate(1.0 / interval)
            self._start_stream()
        self._encode(image)
        self._frame_count += 1

    def close(self) -> None:
        """Flush the encoder, finish the file and rename it onto `path`; free the renderer.

        Safe to call twice and after a failed `open` or `write`. When finishing fails, the
        partial file is left and `path` is untouched; a recording without frames writes nothing.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            if self._container is not None:
                with deferred():
                    try:
                        if self._stream is None and self._first is not None:  # a run of one frame
                            self.fps = self.fps or _frame_rate(DEFAULT_FPS)
                            self._start_stream()
                        if self._stream is not None:
                            for packet in self._stream.encode(None):
                                self._container.mux(packet)
                    finally:
                        self._container.close()
                    if self._stream is not None:
                        os.replace(partial_path(self.path), self.path)
                    else:  # no frame: an MP4 without a stream is no video; nothing replaces `path`
                        partial_path(self.path).unlink(missing_ok=True)
        finally:
            self._container = None
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

    def _start_stream(self) -> None:
        """Add the video stream at `fps`; encode the frame held back for the rate, if any."""
        codec = self._codec
        options = {"crf": str(self._crf), "preset": "veryfast"} if codec == "libx264" else {"qscale": "3"}
        stream = self._container.add_stream(codec, rate=self.fps, options=options)
        stream.width, stream.height = self.size
        stream.pix_fmt = "yuv420p"
        stream.codec_context.gop_size = max(1, round(float(self.fps)))  # a key frame, so a fragment, a second
        stream.codec_context.max_b_frames = 0  # frame k shows at k / fps (B-frames shift it in fragments)
        self._stream = stream
        self._pts = 0
        if self._first is not None:
            first, self._first = self._first[1], None
            self._encode(first)

    def _encode(self, image: np.ndarray) -> None:
        import av

        picture = av.VideoFrame.from_ndarray(image, format="rgb24").reformat(format="yuv420p")
        picture.pts = self._pts
        picture.time_base = 1 / self.fps
        self._pts += 1
        with deferred():  # a packet half-muxed would end the file early
            for packet in self._stream.encode(picture):
                self._container.mux(packet)


class SnapshotRecorder(Recorder):
    """Writes one frame of a run as a PNG: the frame nearest `time`, or the last one.

    The chosen frame is kept (a copy) while the run goes and rendered on `close`, so a run
    stopped early gives the nearest frame it reached.

    Args:
        path: Output file (.png); parent folders are created. Written as `partial_path` and
            renamed onto `path` by `close`.
        time: Simulation time of the wanted frame [s]; None for the run's last frame. Of two
            frames equally near, the earlier is kept.
        size: (width, height) [pixels], even numbers.
        moment_arrow_length, field_arrow_scale, field_anchor: See `frame_render.FrameRenderer`.

    Raises:
        ValueError: A bad `time` or `size`, or a frame that does not fit the `RecordingInfo`.
        NotAvailableError: (`open`) Pillow is missing, or no OpenGL backend works.
        RuntimeError: `write` before `open` or after `close`, or `open` twice.
    """

    def __init__(self, path: str | Path, *, time: float | None = None, size: tuple[int, int] = DEFAULT_SIZE,
                 moment_arrow_length: float | None = None, field_arrow_scale: float | None = None,
                 field_anchor: np.ndarray | None = None):
        if time is not None and not math.isfinite(time):
            raise ValueError(f"time must be a finite number of seconds or None, found {time!r}")
        self.path = Path(path)
        self.time = None if time is None else float(time)
        self.size = _check_size(size)
        self._arrows = dict(moment_arrow_length=moment_arrow_length, field_arrow_scale=field_arrow_scale,
                            field_anchor=field_anchor)
        self._info: RecordingInfo | None = None
        self._renderer = None
        self._frame: Frame | None = None
        self._opened = False
        self._closed = False

    @property
    def frame_time(self) -> float | None:
        """Time [s] of the frame kept so far, or None."""
        return None if self._frame is None else self._frame.time

    def open(self, info: RecordingInfo) -> None:
        """Start the renderer (a GL context), so a missing backend is reported before the run."""
        if self._opened or self._closed:
            raise RuntimeError(f"SnapshotRecorder({str(self.path)!r}) can be opened only once")
        self._opened = True
        self._info = info
        self._renderer = _renderer(info, self.size, self._arrows)

    def write(self, frame: Frame) -> None:
        """Keep `frame` when it is nearer the wanted time than the one kept."""
        if self._renderer is None or self._closed:
            raise RuntimeError(f"SnapshotRecorder({str(self.path)!r}): write() needs an open recorder")
        check_frame(self._info, frame)
        if self._frame is None or self.time is None or abs(frame.time - self.time) < abs(self._frame.time - self.time):
            self._frame = _copy(frame)

    def close(self) -> None:
        """Render the kept frame to the partial PNG and rename it onto `path`; nothing without a frame."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._renderer is not None and self._frame is not None:
                from PIL import Image

                image = Image.fromarray(self._renderer.render(self._frame))
                with deferred():
                    image.save(partial_path(self.path), format="PNG")
                    os.replace(partial_path(self.path), self.path)
        finally:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None


def _copy(frame: Frame) -> Frame:
    """`frame` with its own copies of the arrays (the caller may reuse its buffers)."""
    return Frame(**{k: (np.array(v) if isinstance(v, np.ndarray) else v) for k, v in vars(frame).items()})
