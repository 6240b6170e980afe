"""Small array helpers every layer uses: read-only arrays and overflow-safe unit vectors."""

from __future__ import annotations

import numpy as np

__all__ = ["readonly", "unit_vector"]


def readonly(a: np.ndarray) -> np.ndarray:
    """`a` itself, marked read-only (frozen dataclasses hold arrays nobody may change in place)."""
    a.setflags(write=False)
    return a


def unit_vector(v: np.ndarray) -> np.ndarray:
    """`v` scaled to unit length, dividing by its largest entry first so that 1e308 or 5e-324
    entries neither overflow nor underflow. A zero or non-finite `v` gives non-finite entries:
    callers that read user input check `np.isfinite` and raise their own `InputError`."""
    v = np.asarray(v, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = v / np.abs(v).max()
        return w / np.linalg.norm(w)
