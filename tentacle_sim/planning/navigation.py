"""One call from a design and a path to a plan, its baselines and its robustness.

This is what `tentacle-sim plan` runs; in Python::

    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.path import load_path
    from tentacle_sim.planning import plan_navigation

    design = load_design("models/designs/two_segment_unreinforced.toml")
    path = load_path("models/paths/j_curve.toml", base_position=design.base_position,
                     base_quaternion=design.base_quaternion)
    report = plan_navigation(design, path, steps=20)
    print(report.plan.ftl_error_max, report.baselines["tip_tangent"])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.geometry.path import DesiredPath, check_path_for_insertion
from tentacle_sim.planning.baselines import baseline_fields
from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE, WallPenalty, check_lumen_for_plan, corridor
from tentacle_sim.planning.planner import Plan, Planner, PlanSettings, default_insertions
from tentacle_sim.planning.robustness import Robustness, evaluate_robustness
from tentacle_sim.planning.steps import StepResult, overall_error
from tentacle_sim.threads import single_threaded_blas

__all__ = ["NavigationReport", "deployment_inputs", "plan_navigation"]


@dataclass(frozen=True)
class NavigationReport:
    """A plan with what it is compared against.

    Attributes:
        plan: The plan (fields, shapes, errors, stability per step).
        baselines: Baseline name -> its quasi-static follow-through, per step.
        robustness: FTL error distribution under seeded field errors, or None.
    """

    plan: Plan
    baselines: dict[str, list[StepResult]]
    robustness: Robustness | None

    def baseline_errors(self) -> dict[str, dict[str, float]]:
        """Per baseline: ftl_error_max, ftl_error_rms [m], and the plan's advantage ratios."""
        out = {}
        for name, steps in self.baselines.items():
            worst, rms = overall_error(steps)
            out[name] = {"ftl_error_max": worst, "ftl_error_rms": rms,
                         "max_ratio": worst / self.plan.ftl_error_max if self.plan.ftl_error_max > 0 else np.inf,
                         "rms_ratio": rms / self.plan.ftl_error_rms if self.plan.ftl_error_rms > 0 else np.inf,
                         "stable": all(s.stable for s in steps)}
            clearances = [s.min_clearance for s in steps if s.min_clearance is not None]
            if clearances:
                out[name]["min_clearance"] = min(clearances)
                out[name]["contact_free"] = bool(min(clearances) >= 0.0)
        return out


def deployment_inputs(design, path: DesiredPath, steps: int, insertions, lumen, clearance: float,
                      wall_weight: float, lumen_file: str | None):
    """(insertions [m], wall penalty or None) of a plan, checked: the insertion steps (`steps` even
    ones when `insertions` is None) fit the path, and with a lumen the exit and path lie inside it; the
    penalty measures against the path's corridor (`lumen_terms.corridor`).

    Raises:
        InputError: the path is shorter than the deployment; the exit or path is outside the lumen.
    """
    if insertions is None:
        insertions = default_insertions(design.total_length, steps)
    insertions = np.asarray(insertions, float)
    check_path_for_insertion(path, float(insertions[-1]), path.source)
    wall = None
    if lumen is not None:
        lumen_file = lumen_file or lumen.source
        check_lumen_for_plan(lumen, lumen_file, design, design.source, path, path.source, float(insertions[-1]))
        wall = WallPenalty(lumen, design, float(clearance), wall_weight, lumen_file,
                           corridor(lumen, path))
    return insertions, wall


@single_threaded_blas
def plan_navigation(design, path: DesiredPath, *, steps: int = 20, insertions=None,
                    settings: PlanSettings = PlanSettings(), gravity: bool = True,
                    optimize_magnetization: bool = False, robust_seeds: int = 0, field_error: float = 0.02,
                    lumen=None, clearance: float = DEFAULT_CLEARANCE, lumen_file: str | None = None,
                    on_step=None, on_iteration=None, on_seed=None) -> NavigationReport:
    """Plan a follow-the-leader deployment of `design` along `path`.

    Args:
        design: The tentacle (`tentacle_sim.design.model.Design`).
        path: Desired centreline from the design's exit.
        steps: Number of evenly spaced insertion steps up to the full length (when `insertions`
            is None).
        insertions: Explicit steps s_1 < ... < s_K [m], or None.
        settings: Planner options.
        gravity: Whether gravity acts.
        optimize_magnetization: Also choose the magnetization directions.
        robust_seeds: Seeds of the field-error evaluation (0: none).
        field_error: Relative out-of-plane field error of that evaluation [-].
        lumen: A `tentacle_sim.anatomy.lumen.Lumen` (world frame) to keep the body inside, or None
            (free space): its wall is a one-sided penalty on clearances below `clearance`
            (`lumen_terms`), and every step (plan, baselines, robustness) reports `min_clearance`.
        clearance: Required clearance between body surface and wall [m] >= 0.
        lumen_file: The lumen's file, for outputs (default: the lumen's source).
        on_step, on_iteration, on_seed: Progress callbacks.

    Raises:
        InputError: the path is shorter than the deployment; with a lumen, the exit is outside it or
            the path leaves it.
    """
    insertions, wall = deployment_inputs(design, path, steps, insertions, lumen, clearance,
                                         settings.wall_weight, lumen_file)
    chain = build_chain(design, gravity=gravity, insertion=True)
    planner = Planner(chain, path, settings, wall)
    plan = planner.plan(insertions, optimize_magnetization=optimize_magnetization, on_step=on_step,
                        on_iteration=on_iteration)
    baselines = {name: planner.evaluate(insertions, fields)
                 for name, fields in baseline_fields(path, insertions, settings.b_max, plan.fields).items()}
    robustness = None
    if robust_seeds > 0:
        robustness = evaluate_robustness(planner, insertions, plan.fields, relative=field_error,
                                         seeds=robust_seeds, progress=on_seed)
    return NavigationReport(plan, baselines, robustness)
