"""`tentacle-sim replay`: run a scenario headless and write MCAP and Rerun recordings (and video)."""

from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path

from tentacle_sim.commands.common import check_outputs, json_safe, print_table
from tentacle_sim.commands.pictures import add_picture_args, picture_recorders
from tentacle_sim.shipped import LOGS_DIR, SCENARIOS_DIR

DEFAULT_SCENARIO = SCENARIOS_DIR / "fig7_unreinforced.toml"


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="replay a scenario headless, record MCAP and Rerun files",
                              description="Replay a scenario's field sequence (and insertion), faster than "
                              "real time, writing logs/<scenario>.mcap (Foxglove) and logs/<scenario>.rrd "
                              "(Rerun). Exit 0 when every expectation holds, 1 when one fails, 2 for bad "
                              "input (and when --video or --snapshot cannot render here: no PyAV, no headless "
                              "OpenGL), 3 when the simulation diverged, 130 on Ctrl-C (SIGINT) and 143 on "
                              "SIGTERM (the recordings are closed and readable either way).")
    p.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO),
                   help=f"scenario file (default: {DEFAULT_SCENARIO.name})")
    p.add_argument("--mcap", metavar="PATH", help="MCAP output (default: logs/<scenario>.mcap)")
    p.add_argument("--rrd", metavar="PATH", help="Rerun output (default: logs/<scenario>.rrd)")
    p.add_argument("--no-mcap", action="store_true", help="do not write an MCAP file")
    p.add_argument("--no-rrd", action="store_true", help="do not write a Rerun file")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--native", action="store_true",
                        help="apply m x B in the native MuJoCo plugin and step between frames in MuJoCo's "
                             "own loop (the default; compiled on first use; the numpy path, with a notice, "
                             "where it cannot load or cannot model the scenario)")
    engine.add_argument("--numpy", action="store_true",
                        help="apply m x B in numpy, one Python call per step (a check of the native path: "
                             "the same metrics to rounding)")
    add_picture_args(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.add_argument("--no-interaction", action="store_true",
                   help="switch the magnet-magnet dipole interaction off (docs/magnetics.md)")
    p.set_defaults(func=run)


def summary(result, scenario, outputs: dict[str, str]) -> dict:
    import numpy as np

    from tentacle_sim.runs.replay import lumen_summary

    magnets = {}
    for m in scenario.design.magnets:
        twist = result.metrics[f"{m.name}.twist_deg"]
        bend = result.metrics[f"{m.name}.bend_deg"]
        magnets[m.name] = {
            "bend_deg": float(bend[-1]) if len(bend) else None,
            "twist_deg": float(twist[-1]) if len(twist) else None,
            "peak_abs_twist_deg": float(np.nanmax(np.abs(twist))) if len(twist) else None,
        }
    return {
        "scenario": scenario.name,
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
        "real_time_factor": result.real_time_factor,
        "engine": result.engine,
        "magnets": magnets,
        "expectations": [{"description": e.expectation.describe(), "passed": bool(e.passed),
                          "value": None if e.value is None or not np.isfinite(e.value) else float(e.value),
                          "time": e.time, "message": e.message} for e in result.expectations],
        "passed": result.passed,
        "lumen": lumen_summary(result),
        "target_error": (float(result.metrics["target.error"][-1]) if "target.error" in result.metrics
                         and len(result.times) else None),
        "diverged": result.diverged,
        "interrupted": result.interrupted,
        "outputs": outputs,
    }


def run(args) -> int:
    from tentacle_sim.commands.common import progress_bar
    import tentacle_sim.recorders as recorders_package  # each recorder's module loads only when enabled
    from tentacle_sim.runs.signals import signal_of
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import load_scenario


    scenario = load_scenario(args.scenario)
    if args.no_interaction:
        import dataclasses

        scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation,
                                                                                magnet_interaction=False))
    # default file names from the scenario name, kept inside logs/
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", scenario.name).strip(".") or Path(args.scenario).stem
    inputs = {args.scenario: "the scenario file"}
    if scenario.design_path is not None:
        inputs[str(scenario.design_path)] = "the design file"
    recorders, outputs, paths = [], {}, {}
    for enabled, given, ext, cls in ((not args.no_mcap, args.mcap, "mcap", "McapRecorder"),
                                     (not args.no_rrd, args.rrd, "rrd", "RerunRecorder")):
        if not enabled:
            continue
        cls = getattr(recorders_package, cls)
        option = f"--{ext}"
        path = Path(given) if given is not None else LOGS_DIR / f"{stem}.{ext}"
        if given is None:
            path.parent.mkdir(parents=True, exist_ok=True)
        paths[option] = given if given is not None else str(path)
        outputs[ext] = (cls, str(path))
    pictures = picture_recorders(args, scenario, paths)
    check_outputs(paths, inputs)  # before anything is opened: writable, never an input (hard links too)
    # pictures first: a missing OpenGL backend stops the run before any other file is replaced
    recorders = [make() for make in pictures.values()] + [cls(path) for cls, path in outputs.values()]
    outputs = {ext: path for ext, (_, path) in outputs.items()}
    outputs.update({kind: str(getattr(args, kind)) for kind in pictures})
    duration = scenario.simulation.duration
    bar = progress_bar(1000, f"replay {scenario.name}") if not args.quiet else None
    state = {"done": 0}

    def progress(t):
        if bar is not None:
            n = int(1000 * t / duration)
            bar.update(n - state["done"])
            state["done"] = n

    native = not args.numpy and _native_available(scenario)
    try:
        result = run_replay(scenario, recorders, progress=progress, stop_signals=(signal.SIGTERM,),
                            native=native)
    except KeyboardInterrupt as exc:  # while the chain was built: no recording was started
        print(f"tentacle-sim: interrupted ({signal.Signals(signal_of(exc)).name}) before recording",
              file=sys.stderr)
        return 128 + signal_of(exc)
    finally:
        if bar is not None:
            bar.close()
    out = summary(result, scenario, outputs)
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
    elif not args.quiet:
        print_summary(out)
    if result.interrupted:
        name = signal.Signals(result.stop_signal).name
        print(f"tentacle-sim: interrupted ({name}); recordings were closed and are readable", file=sys.stderr)
        return 128 + result.stop_signal
    if result.diverged:
        print(f"tentacle-sim: simulation diverged: {result.diverged} (recordings kept up to there)",
              file=sys.stderr)
        return 3
    return 0 if result.passed else 1


def _native_available(scenario) -> bool:
    """Whether the native plugin loads and models `scenario`; a one-line notice on stderr when not."""
    from tentacle_sim.native.build import plugin_unavailable_reason
    from tentacle_sim.chain.native_wrench import unsupported_by_plugin

    reason = unsupported_by_plugin(scenario) or plugin_unavailable_reason()
    if reason:
        print(f"tentacle-sim: {reason}; using the numpy m x B path", file=sys.stderr)
    return reason is None


def print_summary(out: dict) -> None:
    print(f"{out['scenario']}: {out['sim_seconds']:.3f} s simulated in {out['wall_seconds']:.3f} s "
          f"= {out['real_time_factor']:.1f}x real time")
    rows = [[name, m["bend_deg"], m["twist_deg"], m["peak_abs_twist_deg"]] for name, m in out["magnets"].items()]
    print_table(["magnet", "bend at end [deg]", "twist at end [deg]", "peak |twist| [deg]"], rows)
    if out["expectations"]:
        print()
        print_table(["expectation", "result", "value"],
                    [[e["description"], "pass" if e["passed"] else "FAIL",
                      "-" if e["value"] is None else e["value"]] for e in out["expectations"]])
        n_pass = sum(e["passed"] for e in out["expectations"])
        print(f"{n_pass} of {len(out['expectations'])} expectations hold")
    if out.get("lumen"):
        w = out["lumen"]
        target = "" if out["target_error"] is None else f", target error {out['target_error'] * 1e3:.2f} mm"
        print(f"lumen: in contact in {w['contact_fraction']:.0%} of frames, contact force max {w['max_contact_force']:.3g} N, "
              f"mean {w['mean_contact_force']:.3g} N, min clearance {w['min_clearance'] * 1e3:.3f} mm{target}")
    for kind, path in out["outputs"].items():
        print(f"{kind}: {path}")
