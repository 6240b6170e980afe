"""How a plan fares under field errors: the FTL error over seeded out-of-plane errors.

Each seed draws one constant out-of-plane error direction (`fields.FieldError`, as `replay` applies
it) of magnitude `relative` |B|; the plan's commanded fields are followed quasi-statically with
that error. The twist instability makes this decisive: a stable but marginal plan may land on
the other side of a bifurcation for some seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.planning.steps import overall_error

__all__ = ["Robustness", "evaluate_robustness"]


@dataclass(frozen=True)
class Robustness:
    """FTL error distribution over seeds.

    Attributes:
        relative: Error magnitude relative to |B| [-].
        seeds: The seeds, shape (N,).
        ftl_error_max: Per seed, the largest per-step max error [m], shape (N,).
        ftl_error_rms: Per seed, the RMS over steps [m], shape (N,).
        unstable: Per seed, whether any step's equilibrium was unstable, shape (N,).
        min_clearance: Per seed, the smallest clearance to the lumen wall over the steps [m],
            shape (N,), or None without a lumen.
    """

    relative: float
    seeds: np.ndarray
    ftl_error_max: np.ndarray
    ftl_error_rms: np.ndarray
    unstable: np.ndarray
    min_clearance: np.ndarray | None = None

    def as_dict(self) -> dict:
        out = {
            "field_error": self.relative,
            "seeds": int(self.seeds.size),
            "ftl_error_max_median": float(np.median(self.ftl_error_max)),
            "ftl_error_max_worst": float(np.max(self.ftl_error_max)),
            "ftl_error_rms_median": float(np.median(self.ftl_error_rms)),
            "ftl_error_rms_worst": float(np.max(self.ftl_error_rms)),
            "unstable_seeds": int(np.count_nonzero(self.unstable)),
            "per_seed_ftl_error_max": self.ftl_error_max.tolist(),
        }
        if self.min_clearance is not None:
            out["min_clearance_worst"] = float(np.min(self.min_clearance))
            out["contact_seeds"] = int(np.count_nonzero(self.min_clearance < 0))
        return out


def evaluate_robustness(planner, insertions, fields, *, relative: float = 0.02, seeds: int = 20,
                        first_seed: int = 1, progress=None) -> Robustness:
    """Follow the plan under `seeds` seeded field errors (seeds first_seed ... first_seed+N-1).

    Args:
        planner: A `Planner` (its deployment and path are used).
        insertions: Insertion steps [m], shape (K,).
        fields: Commanded fields [T], shape (K, 3).
        relative: Out-of-plane error relative to |B| [-].
        seeds: Number of seeds.
        first_seed: The first seed.
        progress: Called after each seed.
    """
    ids = np.arange(first_seed, first_seed + seeds)
    worst, rms, unstable, clearance = [], [], [], []
    for seed in ids:
        steps = planner.evaluate(insertions, fields, error=FieldError(relative=relative, seed=int(seed)))
        w, r = overall_error(steps)
        worst.append(w)
        rms.append(r)
        unstable.append(not all(s.stable for s in steps))
        values = [s.min_clearance for s in steps if s.min_clearance is not None]
        clearance.append(min(values) if values else np.nan)
        if progress is not None:
            progress()
    clearance = np.array(clearance) if getattr(planner, "wall", None) is not None else None
    return Robustness(relative, ids, np.array(worst), np.array(rms), np.array(unstable), clearance)
