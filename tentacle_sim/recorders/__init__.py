"""Recorders: write a run to MCAP (Foxglove) or Rerun (.rrd), and read recordings back.

``rerun`` is imported only when a `RerunRecorder` is opened or an .rrd is read.
"""

from .base import Frame, MagnetInfo, Obstacle, Recorder, RecordingInfo
from .mcap_recorder import McapRecorder
from .readback import McapContents, RrdContents, read_mcap, read_rrd
from .rerun_recorder import RerunRecorder

__all__ = [
    "Frame",
    "MagnetInfo",
    "Obstacle",
    "Recorder",
    "RecordingInfo",
    "McapRecorder",
    "RerunRecorder",
    "McapContents",
    "RrdContents",
    "read_mcap",
    "read_rrd",
]
