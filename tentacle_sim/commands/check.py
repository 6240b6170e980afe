"""`tentacle-sim check SCENARIO [--json]`: validate a scenario file and its design without running it.

Builds the MuJoCo model too (a file that MuJoCo refuses is not valid). Prints a short summary (name,
design, duration, timestep, keyframes, field peak, insertion, obstacles, expectations) and exits 0; an invalid file raises `InputError`, which the CLI turns
into one line on stderr and exit code 2. Angles in the summary are in degrees, fields in mT.
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run", "summarize"]

_PEAK_SAMPLES = 20001
"""Uniform samples of B(t) over [0, duration] (plus every keyframe time) for the field peak."""


def register(subparsers) -> None:
    """Add the ``check`` subcommand."""
    parser = subparsers.add_parser(
        "check",
        help="validate a scenario file (and its design) without running it",
        description="Validate a scenario file and its design without running it; print a summary. "
                    "Exit 0 when valid, 2 when not.",
    )
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)


def summarize(scenario) -> dict:
    """A JSON-ready summary of a `Scenario` (SI units unless a key says otherwise)."""
    import numpy as np

    from tentacle_sim.field_sequence import sample_field

    sim = scenario.simulation
    ts = np.linspace(0.0, sim.duration, _PEAK_SAMPLES)
    if scenario.keyframes is not None:
        kt = scenario.keyframes.times
        ts = np.union1d(ts, kt[(kt >= 0) & (kt <= sim.duration)])
    magnitudes = np.linalg.norm(sample_field(scenario.field, ts), axis=1)
    # First sample at the peak (a constant |B| reports its earliest time, not rounding noise).
    k = int(np.argmax(magnitudes >= magnitudes.max() * (1.0 - 1e-9)))
    insertion = None
    if scenario.insertion is not None:
        ins = scenario.insertion
        insertion = {
            "keyframes": len(ins.times),
            "initial_length": float(ins.lengths[0]),
            "final_length": float(ins.lengths[-1]),
            "max_length": ins.max_length,
        }
    rotating = None
    if scenario.rotating is not None:
        r = scenario.rotating
        rotating = {
            "axis": r.axis.tolist(),
            "rate_deg": float(np.degrees(r.rate)),
            "magnitude": r.magnitude,
            "start": r.start,
            "stop": None if np.isinf(r.stop) else r.stop,
        }
    err = scenario.field_error
    return {
        "name": scenario.name,
        "file": str(scenario.path),
        "description": scenario.description,
        "design": {
            "name": scenario.design.name,
            "file": None if scenario.design_path is None else str(scenario.design_path),
            "total_length": float(scenario.design.total_length),
            "magnets": [m.name for m in scenario.design.magnets],
        },
        "duration": sim.duration,
        "timestep": sim.timestep,
        "steps": int(round(sim.duration / sim.timestep)),
        "record_interval": sim.record_interval,
        "gravity": sim.gravity,
        "field": {
            "keyframes": 0 if scenario.keyframes is None else len(scenario.keyframes.times),
            "interpolation": None if scenario.keyframes is None else scenario.keyframes.interpolation,
            "rotating": rotating,
            "peak_magnitude": float(magnitudes[k]),
            "peak_time": float(ts[k]),
            "error": {"relative": err.relative, "noise": err.noise,
                      "noise_interval": err.noise_interval, "seed": err.seed},
        },
        "insertion": insertion,
        "obstacles": [{"name": o.name, "kind": o.kind} for o in scenario.obstacles],
        "desired_path_points": 0 if scenario.desired_path is None else len(scenario.desired_path),
        "expectations": [e.describe() for e in scenario.expectations],
    }


def _text(s: dict) -> str:
    d, f = s["design"], s["field"]
    lines = [
        f"scenario     {s['name']}  ({s['file']})",
        f"design       {d['name']}  ({d['file'] or 'inline'}), {d['total_length'] * 1e3:g} mm, "
        f"magnets: {', '.join(d['magnets']) or 'none'}",
        f"duration     {s['duration']:g} s, timestep {s['timestep']:g} s ({s['steps']} steps), "
        f"record every {s['record_interval']:g} s, gravity {'on' if s['gravity'] else 'off'}",
    ]
    field_line = f"field        {f['keyframes']} keyframes"
    if f["interpolation"]:
        field_line += f" ({f['interpolation']})"
    if f["rotating"]:
        r = f["rotating"]
        field_line += f" + rotating {r['magnitude'] * 1e3:g} mT at {r['rate_deg']:g} deg/s"
    field_line += f"; peak |B| {f['peak_magnitude'] * 1e3:.4g} mT at t={f['peak_time']:.4g} s"
    lines.append(field_line)
    e = f["error"]
    lines.append(f"field error  relative {e['relative']:g}, noise {e['noise']:g} every {e['noise_interval']:g} s, "
                 f"seed {e['seed']}")
    ins = s["insertion"]
    lines.append("insertion    none" if ins is None else
                 f"insertion    {ins['keyframes']} keyframes, {ins['initial_length'] * 1e3:g} -> "
                 f"{ins['final_length'] * 1e3:g} mm (max {ins['max_length'] * 1e3:g} mm)")
    obs = s["obstacles"]
    lines.append(f"obstacles    {len(obs)}" + (": " + ", ".join(f"{o['name']} ({o['kind']})" for o in obs)
                                               if obs else ""))
    if s["desired_path_points"]:
        lines.append(f"path         {s['desired_path_points']} points")
    lines.append(f"expectations {len(s['expectations'])}")
    lines.extend(f"  - {x}" for x in s["expectations"])
    lines.append("valid")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Validate ``args.scenario`` and print its summary; 0 when valid (invalid raises `InputError`)."""
    import json

    from tentacle_sim.replay import build_scenario_chain
    from tentacle_sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    build_scenario_chain(scenario)  # the model must compile too (a refusal is an InputError)
    summary = summarize(scenario)
    print(json.dumps(summary, indent=2) if args.json else _text(summary))
    return 0
