"""Baseline field sequences a planned navigation is compared with.

- tip-tangent steering: at each step B = b_max along the path tangent at the current tip,
  P'(s_k), the usual heuristic for tip-magnet catheters (the tip magnet aligns with the field and
  so points along the path);
- constant field: the plan's final field held during the whole insertion.

Both are evaluated by the same quasi-static follow-through as the plan.
"""

from __future__ import annotations

import numpy as np

from tentacle_sim.geometry.path import DesiredPath

__all__ = ["BASELINES", "tip_tangent_fields", "constant_fields", "baseline_fields"]

BASELINES = ("tip_tangent", "constant_field")
"""Names of the baselines, as in the planner's JSON output."""


def tip_tangent_fields(path: DesiredPath, insertions, b_max: float) -> np.ndarray:
    """b_max times the unit path tangent at each insertion [T], shape (K, 3)."""
    return b_max * path.tangents(np.asarray(insertions, float))


def constant_fields(final_field, n_steps: int) -> np.ndarray:
    """The final field repeated for every step [T], shape (K, 3)."""
    return np.tile(np.asarray(final_field, float).reshape(1, 3), (n_steps, 1))


def baseline_fields(path: DesiredPath, insertions, b_max: float, planned_fields) -> dict[str, np.ndarray]:
    """Every baseline's field sequence [T], keyed by name (see `BASELINES`)."""
    planned = np.asarray(planned_fields, float)
    return {"tip_tangent": tip_tangent_fields(path, insertions, b_max),
            "constant_field": constant_fields(planned[-1], len(planned))}
