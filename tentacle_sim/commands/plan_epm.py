"""`tentacle-sim plan --actuator epm`: plan the poses of robot-held permanent magnets instead of fields.

The options, their checks (every bad value: one `InputError`, exit 2), the run and its report. The
planner is `tentacle_sim.planning.epm_navigation`; the shared options (`--steps`, `--speed`,
`--lumen`, `--plot`, `--json`, ...) keep their meaning.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from tentacle_sim.commands.common import json_safe, print_table, write_text_atomically
from tentacle_sim.commands.plan_report import (plan_error_summary, plan_exit_code, plot_plan_if_asked,
                                               print_lumen_clearance, print_magnetization, print_plan_files,
                                               write_planned_design)
from tentacle_sim.errors import InputError

__all__ = ["register_epm_options", "refuse_epm_options", "run_epm", "DEFAULT_EPM_SPEED", "DEFAULT_EPM_TURN_RATE"]

DEFAULT_EPM_SPEED = 0.05
"""Default largest EPM travel speed between steps [m/s] (a robot arm near a patient)."""

DEFAULT_EPM_TURN_RATE = 1.0
"""Default largest turn rate of an EPM's moment between steps [rad/s]."""

_EPM_OPTIONS = ("epm_count", "epm_moment", "epm_grade", "epm_size", "epm_min_distance", "epm_workspace",
                "epm_speed", "epm_turn_rate", "epm_start", "epm_position_error", "epm_angle_error")


def register_epm_options(p) -> None:
    g = p.add_argument_group("robot-held permanent magnets (--actuator epm; see docs/epm.md)")
    g.add_argument("--actuator", choices=("field", "epm"), default="field",
                   help="what moves the tentacle: homogeneous fields (default) or external permanent magnets")
    g.add_argument("--epm-count", type=int, default=None, metavar="N", help="1 or 2 EPMs (default 1)")
    g.add_argument("--epm-moment", type=float, default=None, metavar="A*M^2",
                   help="each EPM's moment magnitude [A m^2] (default: a 50 mm N52 cube, 145 A m^2)")
    g.add_argument("--epm-grade", default=None, metavar="NAME", help="magnet grade of a cube EPM (with --epm-size)")
    g.add_argument("--epm-size", type=float, default=None, metavar="M", help="edge of a cube EPM [m] (with --epm-grade)")
    g.add_argument("--epm-min-distance", type=float, default=None, metavar="M",
                   help="least distance of each EPM's centre from every point of the tentacle, and from the "
                   "lumen wall with --lumen [m] (default 0.05)")
    g.add_argument("--epm-workspace", type=float, nargs=6, default=None, metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="box each EPM's centre stays in [m] (default: 0.3 m around the base)")
    g.add_argument("--epm-speed", type=float, default=None, metavar="M/S",
                   help=f"largest EPM travel speed between steps [m/s] (default {DEFAULT_EPM_SPEED:g})")
    g.add_argument("--epm-turn-rate", type=float, default=None, metavar="RAD/S",
                   help=f"largest turn rate of an EPM's moment [rad/s] (default {DEFAULT_EPM_TURN_RATE:g})")
    g.add_argument("--epm-start", type=float, nargs="+", default=None, metavar="X",
                   help="start pose: x y z ux uy uz per EPM [m, direction] (default: beside the path's end, "
                   "docs/epm.md)")
    g.add_argument("--epm-position-error", type=float, default=None, metavar="M",
                   help="EPM centre error of the --robust-seeds evaluation [m] (default 0.001)")
    g.add_argument("--epm-angle-error", type=float, default=None, metavar="RAD",
                   help="EPM moment direction error of the --robust-seeds evaluation [rad] (default 0.035)")


def refuse_epm_options(args) -> None:
    """EPM options without ``--actuator epm`` are a mistake, not something to ignore."""
    for name in _EPM_OPTIONS:
        if getattr(args, name) is not None:
            option = "--" + name.replace("_", "-")
            raise InputError("command line", option, "only together with --actuator epm", getattr(args, name))


def _finite(value, option: str, expected: str, ok) -> None:
    if value is not None and not (math.isfinite(value) and ok(value)):
        raise InputError("command line", option, expected, value)


def _moment(args) -> float:
    from tentacle_sim.constants import MAGNET_GRADES
    from tentacle_sim.magnetics.external import MAX_DIPOLE_MOMENT
    from tentacle_sim.planning.epm import cube_moment

    limit = f"a moment in (0, {MAX_DIPOLE_MOMENT:g}] A m^2 (a 10 cm N52 cube is about 1.2e3)"
    if args.epm_moment is not None and (args.epm_grade is not None or args.epm_size is not None):
        raise InputError("command line", "--epm-moment", "either --epm-moment or --epm-grade with --epm-size",
                         args.epm_moment)
    if (args.epm_grade is None) != (args.epm_size is None):
        option = "--epm-size" if args.epm_size is None else "--epm-grade"
        raise InputError("command line", option, "--epm-grade and --epm-size together", "<missing>")
    if args.epm_grade is not None:
        if args.epm_grade not in MAGNET_GRADES:
            raise InputError("command line", "--epm-grade", "one of " + ", ".join(MAGNET_GRADES), args.epm_grade)
        _finite(args.epm_size, "--epm-size", "a cube edge > 0 [m]", lambda v: v > 0)
        moment = cube_moment(args.epm_grade, args.epm_size)
        _finite(moment, "--epm-size", f"a cube whose moment is {limit}", lambda v: 0 < v <= MAX_DIPOLE_MOMENT)
        return moment
    if args.epm_moment is None:
        return cube_moment("N52", 0.05)
    _finite(args.epm_moment, "--epm-moment", limit, lambda v: 0 < v <= MAX_DIPOLE_MOMENT)
    return args.epm_moment


def _settings(args, design):
    from tentacle_sim.design.limits import MAX_POSITION
    from tentacle_sim.planning.epm_navigation import default_workspace
    from tentacle_sim.planning.epm_planner import EpmSettings

    _finite(args.epm_min_distance, "--epm-min-distance", "a distance > 0 [m]", lambda v: v > 0)
    _finite(args.epm_speed, "--epm-speed", "a speed > 0 [m/s]", lambda v: v > 0)
    _finite(args.epm_turn_rate, "--epm-turn-rate", "a turn rate > 0 [rad/s]", lambda v: v > 0)
    _finite(args.epm_position_error, "--epm-position-error", "an error >= 0 [m]", lambda v: v >= 0)
    _finite(args.epm_angle_error, "--epm-angle-error", "an error in [0, 1.5] rad", lambda v: 0 <= v <= 1.5)
    if args.epm_workspace is not None:
        for v in args.epm_workspace:
            _finite(v, "--epm-workspace", f"six coordinates within {MAX_POSITION:g} m [m]",
                    lambda x: abs(x) <= MAX_POSITION)
        box = np.array(args.epm_workspace[:3]), np.array(args.epm_workspace[3:])
    else:
        box = default_workspace(design)
    return EpmSettings(moment=_moment(args), min_distance=0.05 if args.epm_min_distance is None else
                       args.epm_min_distance, workspace=box,
                       max_speed=DEFAULT_EPM_SPEED if args.epm_speed is None else args.epm_speed,
                       max_turn_rate=DEFAULT_EPM_TURN_RATE if args.epm_turn_rate is None else args.epm_turn_rate,
                       speed=args.speed)


def _start(args, count: int, settings, planner_points, lumen):
    from tentacle_sim.planning.epm import EpmPoses
    from tentacle_sim.planning.epm_planner import feasible

    if args.epm_start is None:
        return None
    values = np.array(args.epm_start, float)
    if values.size != 6 * count or not np.all(np.isfinite(values)):
        raise InputError("command line", "--epm-start", f"{6 * count} finite numbers (x y z ux uy uz per EPM)",
                         args.epm_start)
    rows = values.reshape(count, 6)
    if np.any(np.linalg.norm(rows[:, 3:], axis=1) == 0):
        raise InputError("command line", "--epm-start", "non-zero moment directions", args.epm_start)
    poses = EpmPoses(rows[:, :3], rows[:, 3:], settings.moment)
    if not feasible(settings, poses, planner_points, lumen):
        raise InputError("command line", "--epm-start", f"centres inside --epm-workspace and at least "
                         f"{settings.min_distance:g} m from the tentacle at rest" +
                         (" and from the lumen wall" if lumen is not None else ""), args.epm_start)
    return poses


def run_epm(args, start: float, *, outputs, report, bar, check_duration) -> int:
    """Plan with EPMs; `outputs`, `report`, `bar` and `check_duration` are `plan`'s own helpers (the
    output checks, the JSON report, the progress bar, the duration check), passed in so that this
    module does not import `plan`, which imports it."""
    _outputs, report_dict, _LazyBar, _check_duration = outputs, report, bar, check_duration
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.path import load_path
    from tentacle_sim.planning.epm_navigation import MAX_EPM_COUNT, check_epm_setup, plan_epm_navigation, start_scales
    from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE

    from tentacle_sim.planning.planner import PlanSettings

    iterations = PlanSettings().magnetization_iterations  # as for fields
    count = 1 if args.epm_count is None else args.epm_count
    if count not in range(1, MAX_EPM_COUNT + 1):
        raise InputError("command line", "--epm-count", f"1 or {MAX_EPM_COUNT}", count)
    for option, value in (("--robust-plan", args.robust_plan), ("--b-rate", args.b_rate),
                          ("--scenario-field-error", args.scenario_field_error),
                          ("--target-weight", getattr(args, "target_weight", 0.0))):
        if value:
            raise InputError("command line", option, "not with --actuator epm (see docs/epm.md)", value)
    design = load_design(args.design)
    if args.optimize_magnetization and not design.magnets and not any(s.magnetization for s in design.segments):
        raise InputError(args.design, "magnet", "at least one magnet or magnetized segment to optimize", "<none>")
    path = load_path(args.path, base_position=design.base_position, base_quaternion=design.base_quaternion)
    _check_duration(args, design.total_length)
    settings = _settings(args, design)
    lumen = None
    if args.lumen is not None:
        from tentacle_sim.anatomy.reader import load_lumen

        lumen = load_lumen(args.lumen)
    length = design.total_length
    check_epm_setup(design, path, length, settings, lumen=lumen)
    rest = path.sample(5e-4, up_to=length)  # the start is checked against the path it will follow
    start_poses = _start(args, count, settings, rest, lumen)
    paths = _outputs(args, Path(args.path).stem)
    quiet = args.quiet or args.json
    starts = 1 if start_poses is not None else len(start_scales(count))
    bars = {"steps": _LazyBar(args.steps * starts, f"plan {path.name} (EPM)", quiet),
            "seeds": _LazyBar(args.robust_seeds, "pose errors", quiet),
            "magnetization": _LazyBar(iterations if args.optimize_magnetization else 0,
                                      "magnetization", quiet)}
    try:
        result = plan_epm_navigation(
            design, path, count=count, settings=settings, steps=args.steps, start=start_poses,
            gravity=not args.no_gravity, robust_seeds=args.robust_seeds,
            position_error=1e-3 if args.epm_position_error is None else args.epm_position_error,
            angle_error=0.035 if args.epm_angle_error is None else args.epm_angle_error,
            lumen=lumen, lumen_file=args.lumen,
            clearance=DEFAULT_CLEARANCE if args.clearance is None else args.clearance,
            optimize_magnetization=args.optimize_magnetization, magnetization_plane=args.magnetization_plane,
            magnetization_iterations=iterations,
            on_step=lambda k: bars["steps"].update(), on_seed=lambda: bars["seeds"].update(),
            on_iteration=lambda it, rms: bars["magnetization"].update(f"rms {rms * 1e3:.3f} mm"))
    finally:
        for b in bars.values():
            b.close()
    times = _write(result, args, paths)
    out = report_dict(result, args, paths, time.perf_counter() - start)
    plan = result.plan
    out["actuator"] = plan.actuator(times)
    out["epm_min_distance"] = plan.min_distance
    out["epm_peak_field"] = plan.peak_field
    out["epm_limits"] = {"min_distance": settings.min_distance, "workspace": [list(map(float, v))
                         for v in settings.workspace], "speed": settings.max_speed, "turn_rate": settings.max_turn_rate}
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
    else:
        _print(out, result)
    return plan_exit_code(out)


def _write(report, args, outputs):
    """Write the scenario (and the plot); returns the scenario's arrival time at each step [s]."""
    from tentacle_sim.planning.scenario_writer import epm_scenario_toml, schedule_times

    plan = report.plan
    optimized = plan.directions is not None
    times = schedule_times(plan.insertions, speed=args.speed, ramp_time=0.5, record_interval=0.02,
                           dwell=math.ceil(args.dwell / 0.02 - 1e-9) * 0.02 if args.dwell > 0 else 0.0)
    header = (f"Planned by `tentacle-sim plan {args.design} {args.path} --actuator epm --epm-count {len(plan.names)} "
              f"--steps {args.steps} --speed {args.speed:g}"
              f"{' --optimize-magnetization' if optimized else ''}"
              f"{f' --magnetization-plane {args.magnetization_plane}' if args.magnetization_plane else ''}`.\n"
              f"Follow-the-leader plan of {plan.design.name} along {plan.path.name} with {len(plan.names)} "
              f"external permanent magnet(s) of {plan.moment:.4g} A m^2: planned (quasi-static) FTL error max "
              f"{plan.ftl_error_max * 1e3:.3f} mm, RMS {plan.ftl_error_rms * 1e3:.3f} mm; stable at every step: "
              f"{plan.stable}; closest approach {plan.min_distance * 1e3:.1f} mm.\n"
              "[[field.dipole]] keyframes are the planned EPM poses; each [[expect]] bounds the replayed\n"
              "FTL error at a step by the planned one plus 10 % or 0.3 mm.")
    # the co-designed magnetization travels with the scenario, as for fields
    design_path, inline = write_planned_design(plan, args.design, outputs, header=(
        f"{plan.design.name}{' with magnetization optimized' if optimized else ''} for the path "
        f"{plan.path.name} with {len(plan.names)} EPM(s) by `tentacle-sim plan --actuator epm`."))
    text = epm_scenario_toml(plan, outputs["--out"], design_path=design_path, design_table=inline, header=header,
                             name=outputs["--out"].stem, speed=args.speed, dwell=args.dwell,
                             lumen_path=None if args.lumen is None else Path(args.lumen),
                             description=f"follow-the-leader deployment of {plan.design.name} along "
                                         f"{plan.path.name} by {len(plan.names)} EPM(s), planned by tentacle-sim plan")
    write_text_atomically(outputs["--out"], text)
    plot_plan_if_asked(report, outputs, title=f"{plan.design.name} along {plan.path.name} ({len(plan.names)} EPM): "
                       f"FTL max {plan.ftl_error_max * 1e3:.2f} mm", epm=[p.positions for p in plan.poses])
    return times


def _print(out: dict, report) -> None:
    plan = report.plan
    print(f"{out['design']} along {out['path']} with {len(plan.names)} EPM(s) of {plan.moment:.4g} A m^2: "
          f"{len(plan.steps)} steps planned in {out['planning_seconds']:.2f} s ({out['equilibrium_solves']} "
          "equilibrium solves)")
    lumen = "min_clearance" in out
    rows = []
    for s in plan.steps:
        row = [f"{s.insertion * 1e3:.2f}"]
        for p, u, d in zip(s.poses.positions, s.poses.directions, s.distances):
            row += [f"{p[0] * 1e3:.1f}, {p[1] * 1e3:.1f}, {p[2] * 1e3:.1f}", f"{u[0]:+.2f}, {u[1]:+.2f}, {u[2]:+.2f}",
                    f"{d * 1e3:.1f}"]
        row += [f"{s.peak_field * 1e3:.2f}", f"{s.ftl_error_max * 1e3:.3f}", "yes" if s.stable else "NO",
                f"{s.stability_margin:.3f}"] + ([f"{s.min_clearance * 1e3:.3f}"] if lumen else [])
        rows.append(row)
    heads = ["s [mm]"]
    for name in plan.names:
        heads += [f"{name} centre [mm]", "direction", "distance [mm]"]
    print_table(heads + ["peak |B| [mT]", "FTL max [mm]", "stable", "margin"] + (["clearance [mm]"] if lumen else []),
                rows)
    print("\n" + plan_error_summary(out) + f"; closest approach {out['epm_min_distance'] * 1e3:.1f} mm; peak field "
          f"on the tentacle {out['epm_peak_field'] * 1e3:.2f} mT")
    if lumen:
        print_lumen_clearance(out)
    rows = [[name, f"{b['ftl_error_max'] * 1e3:.3f}", f"{b['ftl_error_rms'] * 1e3:.3f}", f"{b['max_ratio']:.2f}x",
             "yes" if b["stable"] else "NO"] for name, b in out["baselines"].items()]
    print_table(["baseline", "FTL max [mm]", "FTL rms [mm]", "max / plan's", "stable"], rows)
    if "robust" in out:
        r = out["robust"]
        e = r["pose_error"]
        print(f"\nunder EPM pose errors of {e['position'] * 1e3:g} mm and {math.degrees(e['angle']):.3g} deg "
              f"({r['seeds']} seeds): FTL error max median {r['ftl_error_max_median'] * 1e3:.3f} mm, worst "
              f"{r['ftl_error_max_worst'] * 1e3:.3f} mm; {r['unstable_seeds']} seed(s) with an unstable step")
    print_magnetization(out, "co-designed magnetization")
    print_plan_files(out)
