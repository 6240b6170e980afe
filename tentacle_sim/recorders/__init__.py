"""Recorders: write a run to MCAP (Foxglove), Rerun (.rrd), MP4 video or a PNG, and read recordings back.

All of them draw with one palette and style table, `style.STYLE` (colours, widths, arrow scales).

The names below are imported on first use (module ``__getattr__``), so importing a module that
only needs `tentacle_sim.recorders.base` (a scenario, a replay) loads neither mcap, protobuf,
rerun nor PyAV. ``rerun`` itself is imported only when a `RerunRecorder` is opened or an .rrd is read.
"""

from __future__ import annotations

from tentacle_sim.lazy import lazy_exports


_SOURCES = {
    "Frame": "base",
    "LumenMesh": "base",
    "MagnetInfo": "base",
    "Recorder": "base",
    "RecordingInfo": "base",
    "partial_path": "base",
    "McapRecorder": "mcap_recorder",
    "RerunRecorder": "rerun_recorder",
    "VideoRecorder": "video_recorder",
    "SnapshotRecorder": "video_recorder",
    "McapContents": "readback",
    "RrdContents": "readback",
    "read_mcap": "readback",
    "mcap_log_times": "readback",
    "read_rrd": "readback",
    "read_rrd_entity": "readback",
    "STYLE": "style",
    "PALETTE": "style",
}

__all__ = list(_SOURCES)


__getattr__, __dir__ = lazy_exports(__name__, _SOURCES, globals())
