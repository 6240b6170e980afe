"""What an MCAP recording carries besides the scene: its ``/metrics`` messages and the media types of
its attachments (plain data, so readers and tests can use them without the recorder)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["metrics_message", "media_type_for"]

_MEDIA_TYPES = {
    ".toml": "application/toml",
    ".json": "application/json",
    ".xml": "application/xml",
    ".yaml": "application/yaml",
    ".yml": "application/yaml",
    ".txt": "text/plain",
    ".md": "text/markdown",
    ".csv": "text/csv",
    ".npz": "application/octet-stream",
}


def media_type_for(name: str) -> str:
    """Media type of an attachment from its file extension (a fixed table, not the OS's)."""
    return _MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")


def metrics_message(time: float, names, values, field) -> dict:
    """One ``/metrics`` message: ``time`` [s], each finite metric under its name, and ``field``
    (``x``, ``y``, ``z``, ``magnitude`` [T]); a non-finite value is left out (see the module doc)."""
    message = {"time": float(time)}
    message.update({name: float(v) for name, v in zip(names, np.asarray(values, dtype=float))
                    if np.isfinite(v)})
    b = np.asarray(field, dtype=float)
    components = {"x": b[0], "y": b[1], "z": b[2], "magnitude": np.linalg.norm(b)}
    message["field"] = {k: float(v) for k, v in components.items() if np.isfinite(v)}
    return message
