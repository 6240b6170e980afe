"""One call from a design and a path to an EPM plan, its constant-pose baseline and its robustness.

    report = plan_epm_navigation(design, path, count=1, moment=cube_moment("N52", 0.05))

The default start pose (when none is given) puts EPM 1 beside the path's end, on the side the
path has turned to across its initial direction (EPM 2 on the other side), at the distance where its equatorial field is
`start_field`, turned so that its field at the path's end is along the path's end tangent (what
tip-tangent steering asks); a start closer than `min_distance` to the path, or outside the
workspace, is moved to the nearest allowed point of a grid over the workspace. With two EPMs the
continuation's local minima depend strongly on where they start (measured on the shipped paths:
the final FTL error changes by 2-3x with EPM 2's start distance), so by default the plan is made
from `SECOND_START_SCALES` (EPM 2 at those multiples of EPM 1's distance) and the best is kept.
With ``optimize_magnetization`` the kept plan is refined jointly with the magnetization directions
(`epm_codesign`) and evaluated on a chain built from the co-designed design.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.errors import InputError
from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.magnetics.dipoles import K_DIPOLE
from tentacle_sim.magnetics.external import MAX_DIPOLE_MOMENT
from tentacle_sim.planning.epm import EpmPoses
from tentacle_sim.planning.epm_codesign import EpmCoDesign
from tentacle_sim.planning.epm_planner import EpmPlan, EpmPlanner, EpmSettings, EpmStepResult, PoseError
from tentacle_sim.planning.magnetization import DirectionParameters, magnetization_groups
from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE
from tentacle_sim.planning.navigation import NavigationReport, deployment_inputs
from tentacle_sim.planning.steps import overall_error
from tentacle_sim.threads import single_threaded_blas

__all__ = ["MAX_EPM_COUNT", "DEFAULT_EPM_REACH", "DEFAULT_START_FIELD", "EpmReport", "plan_epm_navigation",
           "default_workspace", "default_start", "check_epm_setup", "EPM_BASELINES", "SECOND_START_SCALES",
           "start_scales"]

MAX_EPM_COUNT = 2
"""Most EPMs a plan moves (one or two robot arms)."""

DEFAULT_EPM_REACH = 0.3
"""Half-width of the default workspace box around the design's base [m] (a robot arm's useful reach)."""

DEFAULT_START_FIELD = 0.003
"""Field [T] the default start pose puts at the path's end."""

SECOND_START_SCALES = (1.0, 1.6, 2.0)
"""Start distances of EPM 2 relative to EPM 1's that a default two-EPM plan is made from."""

EPM_BASELINES = ("constant_pose",)
"""Names of the EPM plan's baselines, as in the JSON output."""


def default_workspace(design) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(design.base_position, float)
    return c - DEFAULT_EPM_REACH, c + DEFAULT_EPM_REACH


def _grid(lo, hi, n: int = 9) -> np.ndarray:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _allowed(centres: np.ndarray, points: np.ndarray, min_distance: float, lumen=None) -> np.ndarray:
    d = np.min(np.linalg.norm(centres[:, None, :] - points[None, :, :], axis=2), axis=1)
    ok = d >= min_distance
    if lumen is not None:
        ok &= -np.asarray(lumen.clearance(centres), float) >= min_distance
    return ok


def check_epm_setup(design, path: DesiredPath, length: float, settings: EpmSettings, source: str = "command line",
                    lumen=None, keys=("--epm-min-distance", "--epm-workspace")) -> None:
    """Refuse a minimum distance inside the tentacle, or a workspace with no allowed pose.

    Raises:
        InputError: naming `source` and the key."""
    radius = 0.5 * max(s.diameter for s in design.segments)
    if not settings.min_distance > radius:
        raise InputError(source, keys[0], f"a distance above the tentacle's radius {radius:g} m",
                         settings.min_distance)
    lo, hi = (np.asarray(v, float) for v in settings.workspace)
    if not np.all(hi > lo):
        raise InputError(source, keys[1], "a box X0 Y0 Z0 X1 Y1 Z1 with X1 > X0, Y1 > Y0, Z1 > Z0 [m]",
                         lo.tolist() + hi.tolist())
    points = path.sample(5e-4, up_to=length)
    if not np.any(_allowed(_grid(lo, hi), points, settings.min_distance, lumen)):
        raise InputError(source, keys[1], f"a box with a point at least {settings.min_distance:g} m from the "
                         "path" + (" and the lumen wall" if lumen is not None else ""), lo.tolist() + hi.tolist())


def default_start(path: DesiredPath, length: float, count: int, settings: EpmSettings,
                  start_field: float = DEFAULT_START_FIELD, lumen=None, second_scale: float = 1.0) -> EpmPoses:
    """The default start poses (module docstring); EPM 2 at `second_scale` times EPM 1's distance."""
    end = path.points(np.array([length]))[0]
    tangent = path.tangents(np.array([length]))[0]
    first = path.tangents(np.array([0.0]))[0]
    bend = end - path.points(np.array([0.0]))[0]
    side = bend - (bend @ first) * first  # where the path has gone, across its initial direction
    if np.linalg.norm(side) < 1e-9:
        side = np.cross(first, [0.0, 1.0, 0.0])
        if np.linalg.norm(side) < 1e-9:
            side = np.cross(first, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    distance = max((K_DIPOLE * settings.moment / start_field) ** (1 / 3), 1.2 * settings.min_distance)
    lo, hi = settings.workspace
    points = path.sample(5e-4, up_to=length)
    grid = _grid(lo, hi, 13)
    grid = grid[_allowed(grid, points, settings.min_distance, lumen)]
    positions, directions = [], []
    for e in range(count):
        n = side if e == 0 else -side
        p = end + distance * (1.0 if e == 0 else second_scale) * n
        if not (np.all(p >= lo) and np.all(p <= hi) and _allowed(p[None], points, settings.min_distance, lumen)[0]):
            p = grid[int(np.argmin(np.linalg.norm(grid - p, axis=1)))]
        r = (end - p) / np.linalg.norm(end - p)
        u = 1.5 * (r @ tangent) * r - tangent  # B(end) along the tangent: (3 r r^T - I) u ∝ tangent
        positions.append(p)
        directions.append(u / np.linalg.norm(u))
    return EpmPoses(positions, directions, settings.moment)


@dataclass(frozen=True)
class EpmRobustness:
    """FTL error distribution over seeded EPM pose errors (as `robustness.Robustness`)."""

    position: float
    angle: float
    seeds: np.ndarray
    ftl_error_max: np.ndarray
    ftl_error_rms: np.ndarray
    unstable: np.ndarray

    def as_dict(self) -> dict:
        return {"pose_error": {"position": self.position, "angle": self.angle},
                "seeds": int(self.seeds.size),
                "ftl_error_max_median": float(np.median(self.ftl_error_max)),
                "ftl_error_max_worst": float(np.max(self.ftl_error_max)),
                "ftl_error_rms_median": float(np.median(self.ftl_error_rms)),
                "ftl_error_rms_worst": float(np.max(self.ftl_error_rms)),
                "unstable_seeds": int(np.count_nonzero(self.unstable)),
                "per_seed_ftl_error_max": self.ftl_error_max.tolist()}


@dataclass(frozen=True)
class EpmReport(NavigationReport):
    """An EPM plan with its baselines and robustness (the `NavigationReport` of an EPM plan, whose
    `baseline_errors` it shares)."""

    plan: EpmPlan
    baselines: dict[str, list[EpmStepResult]]
    robustness: EpmRobustness | None


def _codesign(plan: EpmPlan, planner: EpmPlanner, design, insertions, gravity: bool, plane, iterations: int,
              on_iteration):
    """Refine `plan` jointly with the magnetization; returns (the co-designed plan, a planner on a
    chain of the co-designed design, which evaluated it as `replay` will run it)."""
    start = time.perf_counter()
    solves = planner.solves
    params = DirectionParameters(magnetization_groups(design), plane)
    p, poses = EpmCoDesign(planner, params).refine(insertions, list(plan.poses), iterations,
                                                   on_iteration=on_iteration)
    solves = planner.solves - solves
    codesigned = params.design(design, p)
    final = EpmPlanner(build_chain(codesigned, gravity=gravity, insertion=True), planner.path, planner.settings,
                       planner.wall)
    steps = final.evaluate(insertions, poses)
    worst, rms = overall_error(steps)
    directions = {g.name: n for g, n in zip(params.groups, params.directions(p))}
    return dataclasses.replace(plan, design=codesigned, fields=np.array([s.field for s in steps]), steps=tuple(steps),
                               ftl_error_max=worst, ftl_error_rms=rms, poses=tuple(poses), directions=directions,
                               solves=plan.solves + solves + final.solves,
                               wall_seconds=plan.wall_seconds + time.perf_counter() - start), final


def start_scales(count: int) -> tuple[float, ...]:
    """EPM 2's start-distance multiples a default plan of `count` EPMs tries (one start for one EPM)."""
    return SECOND_START_SCALES if count == 2 else (1.0,)


@single_threaded_blas
def plan_epm_navigation(design, path: DesiredPath, *, count: int = 1, settings: EpmSettings, steps: int = 20,
                        insertions=None, start: EpmPoses | None = None, gravity: bool = True,
                        robust_seeds: int = 0, position_error: float = 1e-3, angle_error: float = 0.035,
                        lumen=None, clearance: float = DEFAULT_CLEARANCE, lumen_file: str | None = None,
                        wall_weight: float = 10.0, optimize_magnetization: bool = False,
                        magnetization_plane: str | None = None, magnetization_iterations: int = 40,
                        on_step=None, on_seed=None, on_iteration=None) -> EpmReport:
    """Plan a follow-the-leader deployment of `design` along `path` with `count` EPMs.

    Args:
        design, path, steps, insertions, gravity, lumen, clearance, lumen_file: As `plan_navigation`.
        count: 1 or 2 EPMs.
        settings: EPM planner options.
        start: The EPMs' start poses, or None (the default starts, module docstring: the best plan of
            `start_scales(count)`; progress calls `on_step` once per step and start).
        robust_seeds: Seeds of the pose-error evaluation (0: none).
        position_error: Its centre error [m].
        angle_error: Its moment-direction error [rad].
        wall_weight: The lumen wall penalty's weight [-].
        optimize_magnetization: Also choose the magnetization directions, shared by all steps: the
            per-step plan is refined jointly with them (`epm_codesign`); the plan's design then
            carries them and every reported number comes from a chain built from it.
        magnetization_plane: None (3D directions) or a plane of the local rest frame
            (`magnetization.PLANES`).
        magnetization_iterations: Iterations of the joint refinement.
        on_step, on_seed, on_iteration: Progress callbacks (on_iteration(i, rms residual [m])).
    """
    if count not in range(1, MAX_EPM_COUNT + 1):
        raise InputError("command line", "--epm-count", f"1 or {MAX_EPM_COUNT}", count)
    if not (np.isfinite(settings.moment) and 0 < settings.moment <= MAX_DIPOLE_MOMENT):
        raise InputError("command line", "--epm-moment", f"a moment in (0, {MAX_DIPOLE_MOMENT:g}] A m^2",
                         settings.moment)
    insertions, wall = deployment_inputs(design, path, steps, insertions, lumen, clearance, wall_weight, lumen_file)
    check_epm_setup(design, path, float(insertions[-1]), settings, lumen=lumen)
    if optimize_magnetization and not magnetization_groups(design):  # every magnet held by the clamp
        raise InputError(design.source or "design", "magnet", "a magnet or magnetized segment outside the clamp "
                         "to optimize (--optimize-magnetization)", "<none>")
    if start is None:
        starts = [default_start(path, float(insertions[-1]), count, settings, lumen=lumen, second_scale=f)
                  for f in start_scales(count)]
    elif len(start) != count:
        raise InputError("command line", "--epm-start", f"{count} pose(s) of 6 numbers", len(start))
    else:
        starts = [start]
    chain = build_chain(design, gravity=gravity, insertion=True)
    planner = EpmPlanner(chain, path, settings, wall)
    plan, seconds, solves = None, 0.0, 0
    for s in starts:  # stable first, then the smallest FTL error
        trial = planner.plan(insertions, s, on_step=on_step)
        seconds, solves = seconds + trial.wall_seconds, solves + trial.solves
        if plan is None or (not trial.stable, trial.ftl_error_max) < (not plan.stable, plan.ftl_error_max):
            plan = trial
    plan = dataclasses.replace(plan, wall_seconds=seconds, solves=solves)
    if optimize_magnetization:
        plan, planner = _codesign(plan, planner, design, insertions, gravity, magnetization_plane,
                                  magnetization_iterations, on_iteration)
    baselines = {"constant_pose": planner.evaluate(insertions, [plan.poses[-1]] * len(insertions))}
    robustness = None
    if robust_seeds > 0:
        ids = np.arange(1, robust_seeds + 1)
        worst, rms, unstable = [], [], []
        for seed in ids:
            st = planner.evaluate(insertions, plan.poses,
                                  error=PoseError(position_error, angle_error, int(seed)))
            w, r = overall_error(st)
            worst.append(w)
            rms.append(r)
            unstable.append(not all(x.stable for x in st))
            if on_seed is not None:
                on_seed()
        robustness = EpmRobustness(position_error, angle_error, ids, np.array(worst), np.array(rms),
                                   np.array(unstable))
    return EpmReport(plan, baselines, robustness)
