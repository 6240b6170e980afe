"""The picture options of `tentacle-sim replay`: --video, --snapshot, --snapshot-time, --video-size.

Parsed and checked before the run (suffix, time, size, cost, PyAV); the recorders themselves are
`tentacle_sim.recorders.video_recorder`'s. Kept light: heavy imports happen in the functions.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

__all__ = ["add_picture_args", "picture_recorders", "video_size", "check_video_cost"]


def add_picture_args(parser) -> None:
    parser.add_argument("--video", metavar="PATH", help="also render the run offscreen to an MP4 video (.mp4), "
                        "one video frame per recorded frame, in real time (needs PyAV: pip install "
                        "\"tentacle_sim[video]\")")
    parser.add_argument("--snapshot", metavar="PATH", help="also render one frame to a PNG image (.png)")
    parser.add_argument("--snapshot-time", type=float, metavar="T",
                        help="simulation time of the snapshot [s]: the recorded frame nearest T (default: the end)")
    parser.add_argument("--video-size", metavar="WxH", default="640x480",
                        help="image size of --video and --snapshot [pixels], even numbers (default 640x480)")


_SUFFIXES = {"video": ".mp4", "snapshot": ".png"}


def video_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480), else `InputError` naming --video-size."""
    from tentacle_sim.errors import InputError

    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    size = tuple(int(v) for v in match.groups()) if match else None
    from tentacle_sim.recorders.offscreen import MAX_IMAGE_SIDE, MIN_IMAGE_SIDE, valid_image_size

    if size is None or not valid_image_size(*size):
        raise InputError("command line", "--video-size", f"WIDTHxHEIGHT in pixels, even numbers from {MIN_IMAGE_SIDE} to "
                         f"{MAX_IMAGE_SIDE} (for example 640x480)", str(text))
    return size


MAX_VIDEO_FRAMES = 20_000
"""Most recorded frames --video renders (about 15 minutes of CPU at 640x480 in software OpenGL)."""
CPU_PER_FRAME = 0.04
"""Rendering and encoding cost of a 640x480 frame in software OpenGL [s] (scripts/benchmarks/bench_video.py);
larger frames cost in proportion to their pixels. For the estimate in the refusal only."""


def check_video_cost(scenario, size: tuple[int, int]) -> None:
    """Refuse, with its estimated cost, a video of more than `MAX_VIDEO_FRAMES` frames or one whose
    frame rate (one over the recorded interval) exceeds what the encoder takes."""
    from tentacle_sim.errors import InputError
    from tentacle_sim.recorders.video_recorder import MAX_FPS
    from tentacle_sim.runs.replay import frame_schedule

    settings = scenario.simulation
    total, every = frame_schedule(settings)
    frames = total // every + 1 + (total % every > 0)
    interval = every * settings.timestep
    if 1.0 / interval > MAX_FPS:
        raise InputError(scenario.path, "simulation.record_interval", f"a record interval of at least "
                         f"{1 / MAX_FPS:g} s for --video (at most {MAX_FPS:g} frames per second)", interval)
    if frames > MAX_VIDEO_FRAMES:
        hours = frames * CPU_PER_FRAME * size[0] * size[1] / (640 * 480) / 3600
        raise InputError(scenario.path, "simulation.record_interval",
                         f"at most {MAX_VIDEO_FRAMES} recorded frames for --video (a longer record interval or a "
                         f"shorter run; this one would take about {hours:.1f} h to render)",
                         f"<{frames} frames, {interval:g} s apart>")


def picture_recorders(args, scenario, paths: dict) -> dict:
    """Makers of the --video and --snapshot recorders, by kind (``"video"``, ``"snapshot"``).

    Checks the options (suffix, --snapshot-time, --video-size, the video's cost, PyAV) before any
    work, and adds each picture's path to `paths` (option -> path) for `common.check_outputs`.

    Raises:
        InputError: An option is malformed or the video would be too long or too fast.
        NotAvailableError: --video without PyAV installed.
    """
    from tentacle_sim.errors import InputError

    if args.snapshot_time is not None and args.snapshot is None:
        raise InputError("command line", "--snapshot-time", "to be given with --snapshot", args.snapshot_time)
    wanted = {kind: getattr(args, kind) for kind in _SUFFIXES if getattr(args, kind) is not None}
    if not wanted:
        return {}
    for kind, path in wanted.items():
        if Path(path).suffix.lower() != _SUFFIXES[kind]:
            raise InputError("command line", f"--{kind}", f"a path ending in {_SUFFIXES[kind]}", str(path))
        paths[f"--{kind}"] = str(path)
    size = video_size(args.video_size)
    duration = scenario.simulation.duration
    at = args.snapshot_time
    if at is not None and not (math.isfinite(at) and 0.0 <= at <= duration):
        raise InputError("command line", "--snapshot-time", f"a time in [0, {duration:g}] s (the scenario's "
                         "duration)", at)
    from tentacle_sim.recorders.video_recorder import SnapshotRecorder, VideoRecorder, require_video

    makers = {}
    if "video" in wanted:
        check_video_cost(scenario, size)
        require_video()  # PyAV missing: one line saying how to install it, before the run
        makers["video"] = lambda: VideoRecorder(wanted["video"], size=size)
    if "snapshot" in wanted:
        makers["snapshot"] = lambda: SnapshotRecorder(wanted["snapshot"], time=at, size=size)
    return makers
