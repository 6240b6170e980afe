"""`tentacle-sim plan`: the field sequence that makes a tentacle follow a path as it deploys."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from tentacle_sim.commands.common import check_outputs, json_safe, print_table, progress_bar, write_text_atomically
from tentacle_sim.commands.plan_report import (plan_error_summary, plan_exit_code, plot_plan_if_asked,
                                               print_lumen_clearance, print_magnetization, print_plan_files,
                                               write_planned_design)
from tentacle_sim.errors import InputError
from tentacle_sim.shipped import DEFAULT_DESIGN, LOGS_DIR, PATHS_DIR

DEFAULT_PATH = PATHS_DIR / "j_curve.toml"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan", help="plan the field sequence for a follow-the-leader deployment along a path",
        description="Find, for each insertion step, the field whose quasi-static equilibrium of the exposed "
        "tentacle lies on the path (follow-the-leader), check every planned equilibrium's stability, compare "
        "with two baselines (tip-tangent steering, constant field) and write the plan as a scenario that "
        "`tentacle-sim replay` runs. Exit 0 when planned within --tolerance and stable, 1 when not, 2 for "
        "bad input.")
    p.add_argument("design", nargs="?", default=str(DEFAULT_DESIGN),
                   help=f"design file (TOML; default: {DEFAULT_DESIGN.name})")
    p.add_argument("path", nargs="?", default=str(DEFAULT_PATH),
                   help=f"path file (TOML, see models/paths/; default: {DEFAULT_PATH.name})")
    p.add_argument("--steps", type=int, default=20, help="insertion steps, evenly spaced up to the full length "
                   "(default 20)")
    p.add_argument("--b-max", type=float, default=0.02, metavar="T", help="largest field magnitude [T] (default 0.02)")
    p.add_argument("--b-rate", type=float, default=None, metavar="T/s",
                   help="largest field change per second between steps [T/s] (default: no limit)")
    p.add_argument("--speed", type=float, default=0.0025, metavar="M/S",
                   help="insertion speed of the written scenario [m/s] (default 0.0025)")
    p.add_argument("--dwell", type=float, default=0.0, metavar="S",
                   help="pause of the written scenario at every step [s] (default 0), to let slow modes settle")
    p.add_argument("--optimize-magnetization", action="store_true",
                   help="also choose the magnetization directions (shared by all steps)")
    p.add_argument("--magnetization-plane", choices=("xz", "yz", "xy"), default=None,
                   help="keep optimized directions in this plane of the local rest frame")
    p.add_argument("--robust-seeds", type=int, default=0, metavar="N",
                   help="evaluate the plan under N seeded out-of-plane field errors of --field-error "
                   "(20 is a good choice; default 0: not evaluated)")
    p.add_argument("--robust-plan", type=int, default=0, metavar="N",
                   help="plan each step for the nominal field and N seeded field errors of --field-error "
                   "(mean squared FTL error; trades nominal accuracy for robustness; default 0)")
    p.add_argument("--field-error", type=float, default=0.02, metavar="REL",
                   help="relative out-of-plane field error of the robustness evaluation and of --robust-plan "
                   "(default 0.02)")
    p.add_argument("--scenario-field-error", type=float, default=0.0, metavar="REL",
                   help="field error (seed 1) the written scenario replays with (default 0: as planned)")
    p.add_argument("--tolerance", type=float, default=0.05, metavar="REL",
                   help="acceptable FTL error relative to the deployed length (default 0.05)")
    p.add_argument("--no-gravity", action="store_true", help="switch gravity off")
    p.add_argument("--lumen", metavar="LUMEN.toml", default=None,
                   help="lumen file (models/anatomy/) to plan inside: body points closer to the wall than "
                   "--clearance are penalized, every step reports its min clearance, and the written scenario "
                   "references the lumen (see docs/anatomy.md, 'Contact-aware planning')")
    p.add_argument("--clearance", type=float, default=None, metavar="M",
                   help="required clearance between the body surface and the lumen wall [m] (with --lumen; "
                   "default 0.0002)")
    p.add_argument("--target-weight", type=float, default=0.0, metavar="W",
                   help="weight of the tip's distance to the path's end at the last step, against the FTL error "
                   "(0, the default: none; 3: a 1 mm tip error weighs as a 3 mm RMS body error); for routes whose "
                   "last stretch the body cannot follow exactly (docs/anatomy.md)")
    p.add_argument("--out", metavar="SCENARIO.toml", help="scenario to write (default: logs/<path>_plan.toml)")
    p.add_argument("--out-design", metavar="DESIGN.toml",
                   help="write the design planned for (with optimized magnetization) here")
    p.add_argument("--plot", metavar="PNG", help="planned against desired shapes, and error against insertion")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    from tentacle_sim.commands.plan_epm import register_epm_options

    register_epm_options(p)
    p.set_defaults(func=run)


MAX_TARGET_WEIGHT = 100.0
"""Largest `--target-weight` [-]: beyond it the tip term alone decides the last step."""


def _check_number(value, option: str, expected: str, ok) -> None:
    if value is None:
        return
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok(value)):
        raise InputError("command line", option, expected, value)


def _check_args(args) -> None:
    from tentacle_sim.magnetics.sources import MAX_FIELD, MAX_RELATIVE_ERROR, RELATIVE_ERROR_LIMIT
    from tentacle_sim.planning.lumen_terms import MAX_CLEARANCE

    if args.steps < 1 or args.steps > 1000:
        raise InputError("command line", "--steps", "a number of steps in [1, 1000]", args.steps)
    _check_number(args.b_max, "--b-max", f"a field limit in (0, {MAX_FIELD:g}] T (values are in T, not mT)",
                  lambda v: 0 < v <= MAX_FIELD)
    _check_number(args.b_rate, "--b-rate", "a positive field rate [T/s]", lambda v: v > 0)
    _check_number(args.speed, "--speed", "an insertion speed in (0, 10] m/s", lambda v: 0 < v <= 10)
    _check_number(args.field_error, "--field-error", RELATIVE_ERROR_LIMIT, lambda v: 0 <= v <= MAX_RELATIVE_ERROR)
    _check_number(args.scenario_field_error, "--scenario-field-error", RELATIVE_ERROR_LIMIT,
                  lambda v: 0 <= v <= MAX_RELATIVE_ERROR)
    _check_number(args.dwell, "--dwell", "a pause in [0, 60] s", lambda v: 0 <= v <= 60)
    _check_number(args.tolerance, "--tolerance", "a positive relative tolerance", lambda v: v > 0)
    from tentacle_sim.planning.planner import MAX_PLANNING_SEEDS

    if args.robust_plan < 0 or args.robust_plan > MAX_PLANNING_SEEDS:
        raise InputError("command line", "--robust-plan", f"a number of planning seeds in [0, {MAX_PLANNING_SEEDS}]",
                         args.robust_plan)
    if args.robust_seeds < 0 or args.robust_seeds > 10000:
        raise InputError("command line", "--robust-seeds", "a number of seeds in [0, 10000]", args.robust_seeds)
    _check_number(args.clearance, "--clearance", f"a clearance in [0, {MAX_CLEARANCE:g}] m (values are in m, "
                  "not mm)", lambda v: 0 <= v <= MAX_CLEARANCE)
    if args.clearance is not None and args.lumen is None:
        raise InputError("command line", "--clearance", "only together with --lumen", args.clearance)
    _check_number(args.target_weight, "--target-weight", f"a weight in [0, {MAX_TARGET_WEIGHT:g}]",
                  lambda v: 0 <= v <= MAX_TARGET_WEIGHT)
    if args.magnetization_plane and not args.optimize_magnetization:
        raise InputError("command line", "--magnetization-plane", "only together with --optimize-magnetization",
                         args.magnetization_plane)


MAX_SCENARIO_DURATION = 3600.0
"""Longest scenario [s] plan writes: replay runs about 10-15x faster than real time here."""


def _check_duration(args, length: float) -> None:
    """Refuse a speed or dwell whose scenario could not be replayed in reasonable time."""
    duration = 1.0 + length / args.speed + args.dwell * args.steps
    if args.b_rate:
        duration += args.b_max / args.b_rate
    if duration > MAX_SCENARIO_DURATION:
        option = "--speed" if length / args.speed > args.dwell * args.steps else "--dwell"
        raise InputError("command line", option,
                         f"a deployment the written scenario replays in at most {MAX_SCENARIO_DURATION:g} s "
                         f"(with --speed {args.speed:g} m/s and --dwell {args.dwell:g} s)", f"<{duration:.4g} s>")


def _command(args) -> str:
    """The command line that reproduces this plan (for the scenario's header)."""
    parts = ["tentacle-sim plan", args.design, args.path, f"--steps {args.steps}", f"--b-max {args.b_max:g}",
             f"--speed {args.speed:g}"]
    for option, value in (("--b-rate", args.b_rate), ("--dwell", args.dwell or None),
                          ("--robust-plan", args.robust_plan or None),
                          ("--field-error", args.field_error if args.robust_plan else None),
                          ("--scenario-field-error", args.scenario_field_error or None),
                          ("--magnetization-plane", args.magnetization_plane), ("--lumen", args.lumen),
                          ("--clearance", args.clearance)):
        if value is not None:
            parts.append(f"{option} {value:g}" if isinstance(value, float) else f"{option} {value}")
    parts += [flag for flag, on in (("--optimize-magnetization", args.optimize_magnetization),
                                    ("--no-gravity", args.no_gravity)) if on]
    return " ".join(parts)


def _outputs(args, path_name: str) -> dict[str, Path]:
    """Output paths, checked before any work: writable, distinct, never an input."""
    outputs = {"--out": Path(args.out) if args.out is not None else LOGS_DIR / f"{path_name}_plan.toml"}
    if args.out is None:
        outputs["--out"].parent.mkdir(parents=True, exist_ok=True)
    if args.out_design is not None:
        outputs["--out-design"] = Path(args.out_design)
    if args.plot is not None:
        outputs["--plot"] = Path(args.plot)
    given = {option: str(p) for option, p in outputs.items()}
    for option in outputs:  # the text as given: Path("dir/") drops the slash that marks a folder
        text = getattr(args, option[2:].replace("-", "_"))
        given[option] = text if text is not None else given[option]
    inputs = {args.design: "the design file", args.path: "the path file"}
    if args.lumen is not None:
        inputs[args.lumen] = "the lumen file"
    check_outputs(given, inputs)
    return outputs


class _LazyBar:
    """A progress bar that appears with its first update (none at all when `quiet`)."""

    def __init__(self, total: int, desc: str, quiet: bool):
        self.total, self.desc, self.quiet = total, desc, quiet
        self.bar = None

    def update(self, postfix: str | None = None) -> None:
        if self.quiet:
            return
        if self.bar is None:
            self.bar = progress_bar(self.total, self.desc)
        self.bar.update(1)
        if postfix:
            self.bar.set_postfix_str(postfix)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def report_dict(report, args, outputs, wall: float) -> dict:
    plan = report.plan
    length = float(plan.insertions[-1])
    tolerance = args.tolerance * length
    reasons = []
    if plan.ftl_error_max > tolerance:
        reasons.append(f"FTL error {plan.ftl_error_max * 1e3:.3f} mm exceeds the tolerance "
                       f"{tolerance * 1e3:.3f} mm ({args.tolerance:g} of {length * 1e3:.1f} mm)")
    unstable = [k + 1 for k, s in enumerate(plan.steps) if not s.stable]
    if unstable:
        reasons.append(f"unstable planned equilibrium at step(s) {', '.join(map(str, unstable))}")
    penalty = plan.wall
    out = {
        "design": plan.design.name,
        "path": plan.path.name,
        "ftl_error_max": plan.ftl_error_max,
        "ftl_error_rms": plan.ftl_error_rms,
        "ftl_error_max_relative": plan.ftl_error_max / length,
        "tolerance": tolerance,
        "stable": plan.stable,
        "planned": not reasons,
        "reason": "; ".join(reasons) or None,
        "steps": [s.as_dict() for s in plan.steps],
        "baselines": report.baseline_errors(),
        "scenario": str(outputs["--out"]),
        "wall_seconds": wall,
        "planning_seconds": plan.wall_seconds,
        "equilibrium_solves": plan.solves,
        "seconds_per_step": plan.wall_seconds / len(plan.steps),
        "seconds_per_solve": plan.wall_seconds / max(plan.solves, 1),
    }
    if penalty is not None:
        out["lumen"] = penalty.file
        out["clearance"] = penalty.clearance
        out["min_clearance"] = plan.min_clearance
        if plan.transition_clearance is not None:
            out["transition_clearance"] = plan.transition_clearance
        out["contact_free"] = plan.contact_free
        out["contact"] = None if plan.contact_free else (
            f"no contact-free plan found: the planned body cuts {-plan.min_clearance * 1e3:.3f} mm into the wall of "
            f"{penalty.lumen.name} at step(s) "
            f"{', '.join(str(k + 1) for k, st in enumerate(plan.steps) if st.min_clearance < 0)}; the plan "
            "minimizes the wall penetration (the proxy for the contact force) instead")
    if plan.directions is not None:
        out["magnetization"] = {name: list(map(float, n)) for name, n in plan.directions.items()}
    if "--out-design" in outputs:
        out["design_file"] = str(outputs["--out-design"])
    if "--plot" in outputs:
        out["plot"] = str(outputs["--plot"])
    if report.robustness is not None:
        out["robust"] = report.robustness.as_dict()
    return out


def run(args) -> int:
    import time

    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.path import load_path
    from tentacle_sim.planning import PlanSettings, plan_navigation
    from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE

    start = time.perf_counter()
    _check_args(args)
    if args.actuator == "epm":
        from tentacle_sim.commands.plan_epm import run_epm

        return run_epm(args, start, outputs=_outputs, report=report_dict, bar=_LazyBar, check_duration=_check_duration)
    from tentacle_sim.commands.plan_epm import refuse_epm_options

    refuse_epm_options(args)
    design = load_design(args.design)
    path = load_path(args.path, base_position=design.base_position, base_quaternion=design.base_quaternion)
    if args.optimize_magnetization and not design.magnets and not any(s.magnetization for s in design.segments):
        raise InputError(args.design, "magnet", "at least one magnet or magnetized segment to optimize",
                         "<none>")
    _check_duration(args, design.total_length)
    lumen = None
    if args.lumen is not None:
        from tentacle_sim.anatomy.reader import load_lumen

        lumen = load_lumen(args.lumen)
    outputs = _outputs(args, Path(args.path).stem)
    settings = PlanSettings(b_max=args.b_max, b_rate=args.b_rate, speed=args.speed,
                            magnetization_plane=args.magnetization_plane, robust_seeds=args.robust_plan,
                            robust_error=args.field_error, target_weight=args.target_weight)
    quiet = args.quiet or args.json
    bars = {"steps": _LazyBar(args.steps, f"plan {path.name}", quiet),
            "magnetization": _LazyBar(settings.magnetization_iterations, "magnetization", quiet),
            "seeds": _LazyBar(args.robust_seeds, "field errors", quiet)}

    def on_step(k):
        bars["steps"].update()

    def on_iteration(it, rms):
        bars["magnetization"].update(f"rms {rms * 1e3:.3f} mm")

    def on_seed():
        bars["seeds"].update()

    try:
        report = plan_navigation(design, path, steps=args.steps, settings=settings, gravity=not args.no_gravity,
                                 optimize_magnetization=args.optimize_magnetization,
                                 robust_seeds=args.robust_seeds, field_error=args.field_error,
                                 lumen=lumen, lumen_file=args.lumen,
                                 clearance=DEFAULT_CLEARANCE if args.clearance is None else args.clearance,
                                 on_step=on_step, on_iteration=on_iteration, on_seed=on_seed)
    finally:
        for b in bars.values():
            b.close()
    _write_outputs(report, args, outputs, design)
    out = report_dict(report, args, outputs, time.perf_counter() - start)
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
    else:
        print_report(out, report)
    if out.get("contact_free") is False and args.json:
        print(f"tentacle-sim: {out['contact']}", file=sys.stderr)
    return plan_exit_code(out)


def _write_outputs(report, args, outputs, design) -> None:
    from tentacle_sim.magnetics.sources import FieldError
    from tentacle_sim.planning.scenario_writer import plan_scenario_toml

    plan = report.plan
    optimized = plan.directions is not None
    header = (f"Planned by `{_command(args)}`.\n"
              f"Follow-the-leader plan of {plan.design.name} along {plan.path.name}: {len(plan.steps)} steps, "
              f"planned (quasi-static) FTL error max {plan.ftl_error_max * 1e3:.3f} mm, "
              f"RMS {plan.ftl_error_rms * 1e3:.3f} mm; stable at every step: {plan.stable}.\n"
              "Field keyframes are the planned field per insertion step; each [[expect]] bounds the replayed\n"
              "FTL error at a step by the planned one plus 10 % or 0.3 mm.")
    design_path, inline = write_planned_design(
        plan, args.design, outputs, header=f"{plan.design.name}{' with magnetization optimized' if optimized else ''} "
        f"for the path {plan.path.name} by `tentacle-sim plan`.")
    text = plan_scenario_toml(plan, outputs["--out"], design_path=design_path, design_table=inline, header=header,
                              name=outputs["--out"].stem, speed=args.speed, dwell=args.dwell,
                              b_max=args.b_max, b_rate=args.b_rate,
                              field_error=FieldError(relative=args.scenario_field_error, seed=1),
                              lumen_path=None if args.lumen is None else Path(args.lumen),
                              description=f"follow-the-leader deployment of {plan.design.name} along "
                                          f"{plan.path.name}, planned by tentacle-sim plan")
    write_text_atomically(outputs["--out"], text)
    plot_plan_if_asked(report, outputs,
                       title=f"{plan.design.name} along {plan.path.name}: FTL max {plan.ftl_error_max * 1e3:.2f} mm")


def print_report(out: dict, report) -> None:
    plan = report.plan
    print(f"{out['design']} along {out['path']}: {len(plan.steps)} steps planned in {out['planning_seconds']:.2f} s "
          f"({out['equilibrium_solves']} equilibrium solves)")
    lumen = "min_clearance" in out
    rows = []
    for s in plan.steps:
        b = s.field
        rows.append([f"{s.insertion * 1e3:.2f}", f"{b[0] * 1e3:.2f}", f"{b[1] * 1e3:.2f}", f"{b[2] * 1e3:.2f}",
                     f"{float((b @ b) ** 0.5) * 1e3:.2f}", f"{s.ftl_error_max * 1e3:.3f}",
                     f"{s.ftl_error_rms * 1e3:.3f}", "yes" if s.stable else "NO", f"{s.stability_margin:.3f}"]
                    + ([f"{s.min_clearance * 1e3:.3f}", "-" if s.transition_clearance is None
                        else f"{s.transition_clearance * 1e3:.3f}"] if lumen else []))
    print_table(["s [mm]", "Bx [mT]", "By [mT]", "Bz [mT]", "|B| [mT]", "FTL max [mm]", "FTL rms [mm]", "stable",
                 "margin"] + (["clearance [mm]", "on the way [mm]"] if lumen else []), rows)
    print("\n" + plan_error_summary(out))
    if lumen:
        print_lumen_clearance(out)
    rows = [[name, f"{b['ftl_error_max'] * 1e3:.3f}", f"{b['ftl_error_rms'] * 1e3:.3f}",
             f"{b['max_ratio']:.2f}x", f"{b['rms_ratio']:.2f}x", "yes" if b["stable"] else "NO"]
            + ([f"{b['min_clearance'] * 1e3:.3f}"] if lumen else [])
            for name, b in out["baselines"].items()]
    print_table(["baseline", "FTL max [mm]", "FTL rms [mm]", "max / plan's", "rms / plan's", "stable"]
                + (["clearance [mm]"] if lumen else []), rows)
    if "robust" in out:
        r = out["robust"]
        print(f"\nunder {r['field_error'] * 100:g} % out-of-plane field errors ({r['seeds']} seeds): FTL error max "
              f"median {r['ftl_error_max_median'] * 1e3:.3f} mm, worst {r['ftl_error_max_worst'] * 1e3:.3f} mm; "
              f"{r['unstable_seeds']} seed(s) with an unstable step"
              + (f"; min clearance worst {r['min_clearance_worst'] * 1e3:.3f} mm, {r['contact_seeds']} seed(s) "
                 "with contact" if "min_clearance_worst" in r else ""))
    print_magnetization(out, "optimized magnetization")
    print_plan_files(out)
