"""`tentacle-sim check FILE [--json]`: validate a scenario file and its design, or a design file,
without running anything.

A file whose top-level tables are a design's (``[tentacle]``, ``[elastomer]``, ``[[segment]]``,
``[[magnet]]``, no ``[scenario]``) is checked with the design loader; any other with the scenario
loader. Builds the MuJoCo model too (a file that MuJoCo refuses is not valid). Prints a short
summary (a scenario: name, design, duration, timestep, keyframes, field peak, insertion,
obstacles, expectations; a design: segments with their stiffness source, magnets) and exits 0; an
invalid file raises `InputError`, which the CLI turns into one line on stderr and exit code 2. The
text summary gives lengths in mm, fields in mT and angles in degrees; the JSON is in SI units.
"""

from __future__ import annotations

import argparse
import math

from tentacle_sim.commands.common import json_safe, plural

__all__ = ["register", "run", "summarize", "summarize_design", "is_design_table"]

DESIGN_TABLES = ("tentacle", "elastomer", "segment", "magnet")
"""Top-level keys of a design file (`tentacle_sim.design.model`)."""

_PEAK_SAMPLES = 20001
"""Uniform samples of B(t) over [0, duration] (plus every keyframe time) for the field peak."""


def register(subparsers) -> None:
    """Add the ``check`` subcommand."""
    parser = subparsers.add_parser(
        "check",
        help="validate a scenario file (and its design) or a design file without running it",
        description="Validate a scenario file and its design, or a design file, without running "
                    "it (the MuJoCo model is compiled too); print a summary. Exit 0 when valid, 2 "
                    "when not.",
    )
    parser.add_argument("scenario", metavar="FILE",
                        help="scenario file or design file (TOML); a design is recognized by its "
                             "[tentacle], [elastomer], [[segment]] or [[magnet]] tables")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)


def summarize(scenario) -> dict:
    """A JSON-ready summary of a `Scenario` (SI units unless a key says otherwise)."""
    import numpy as np

    from tentacle_sim.magnetics.sequences import sample_field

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
        "kind": "scenario",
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


def is_design_table(table: dict) -> bool:
    """Whether a parsed TOML file is a design: design tables at the top and no ``[scenario]``."""
    return "scenario" not in table and any(k in table for k in DESIGN_TABLES)


def summarize_design(design) -> dict:
    """A JSON-ready summary of a loaded `Design` (SI units unless a key says otherwise)."""
    segments = []
    for seg in design.segments:
        k = seg.stiffness
        segments.append({
            "index": seg.index, "start": seg.start, "length": seg.length, "diameter": seg.diameter,
            "elastomer": seg.elastomer.name,
            "stiffness_source": k.source, "EI": k.bending[0], "EI2": k.bending[1], "GJ": k.GJ,
            "reinforcement": None if seg.reinforcement is None else {
                "helices": seg.reinforcement.helices, "angle_deg": math.degrees(seg.reinforcement.angle),
                "fiber": seg.reinforcement.fiber, "fiber_diameter": seg.reinforcement.fiber_diameter,
                "fiber_modulus": seg.reinforcement.fiber_modulus},
            "magnetized": seg.magnetization is not None,
        })
    return {
        "kind": "design",
        "name": design.name,
        "file": str(design.source),
        "total_length": float(design.total_length),
        "link_length": design.link_length,
        "segments": segments,
        "magnets": [{"name": m.name, "position": m.position, "direction": m.direction.tolist(),
                     "diameter": m.diameter, "length": m.length, "remanence": m.remanence}
                    for m in design.magnets],
    }


def _design_text(s: dict) -> str:
    segs, mags = s["segments"], s["magnets"]
    lines = [f"design       {s['name']}  ({s['file']}), {s['total_length'] * 1e3:g} mm, "
             f"links of about {s['link_length'] * 1e3:g} mm",
             f"segments     {len(segs)}"]
    for g in segs:
        extra = ""
        if g["reinforcement"]:
            r = g["reinforcement"]
            extra = (f", {r['helices']} helices at {r['angle_deg']:.4g} deg, {r['fiber'] or 'fibre'} "
                     f"d = {r['fiber_diameter'] * 1e3:.4g} mm")
        if g["magnetized"]:
            extra += ", magnetized"
        bend = (f"EI {g['EI']:#.4g} N m^2" if g["EI2"] == g["EI"] else
                f"EI {g['EI']:#.4g} / {g['EI2']:#.4g} N m^2 (about d1 / d2)")
        lines.append(f"  - {g['index'] + 1}: {g['length'] * 1e3:g} mm x {g['diameter'] * 1e3:g} mm {g['elastomer']}, "
                     f"{bend}, GJ {g['GJ']:#.4g} N m^2 (stiffness from {g['stiffness_source']}){extra}")
    lines.append(f"magnets      {len(mags)}")
    lines.extend(f"  - {m['name']} at {m['position'] * 1e3:g} mm, direction "
                 f"({', '.join(f'{x:.4g}' for x in m['direction'])}), Br {m['remanence']:.4g} T"
                 for m in mags)
    lines.append("valid")
    return "\n".join(lines)


def _text(s: dict) -> str:
    d, f = s["design"], s["field"]
    lines = [
        f"scenario     {s['name']}  ({s['file']})",
        f"design       {d['name']}  ({d['file'] or 'inline'}), {d['total_length'] * 1e3:g} mm, "
        f"magnets: {', '.join(d['magnets']) or 'none'}",
        f"duration     {s['duration']:g} s, timestep {s['timestep']:g} s ({plural(s['steps'], 'step')}), "
        f"record every {s['record_interval']:g} s, gravity {'on' if s['gravity'] else 'off'}",
    ]
    field_line = f"field        {plural(f['keyframes'], 'keyframe')}"
    if f["interpolation"]:
        field_line += f" ({f['interpolation']})"
    if f["rotating"]:
        r = f["rotating"]
        field_line += f" + rotating {r['magnitude'] * 1e3:g} mT at {r['rate_deg']:g} deg/s"
    field_line += f"; peak |B| {f['peak_magnitude'] * 1e3:.4g} mT at t={f['peak_time']:.4g} s"
    lines.append(field_line)
    e = f["error"]
    if not e["relative"] and not e["noise"]:
        lines.append("field error  none")
    else:
        noise = f"noise {e['noise']:g} every {e['noise_interval']:g} s" if e["noise"] else "no noise"
        lines.append(f"field error  relative {e['relative']:g}, {noise}, seed {e['seed']}")
    ins = s["insertion"]
    lines.append("insertion    none" if ins is None else
                 f"insertion    {plural(ins['keyframes'], 'keyframe')}, {ins['initial_length'] * 1e3:g} -> "
                 f"{ins['final_length'] * 1e3:g} mm (max {ins['max_length'] * 1e3:g} mm)")
    obs = s["obstacles"]
    lines.append(f"obstacles    {len(obs)}" + (": " + ", ".join(f"{o['name']} ({o['kind']})" for o in obs)
                                               if obs else ""))
    if s["desired_path_points"]:
        lines.append(f"path         {plural(s['desired_path_points'], 'point')}")
    lines.append(f"expectations {len(s['expectations'])}")
    lines.extend(f"  - {x}" for x in s["expectations"])
    lines.append("valid")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Validate ``args.scenario`` (a scenario or a design) and print its summary; 0 when valid
    (invalid raises `InputError`)."""
    import json

    from tentacle_sim.runs.replay import build_scenario_chain
    from tentacle_sim.scenario.reader import parse_scenario
    from tentacle_sim.tomlio import read_toml_file

    table, data = read_toml_file(args.scenario, "scenario or design file")
    if is_design_table(table):
        summary = summarize_design(_load_design(table, args.scenario))
        print(json.dumps(json_safe(summary), indent=2) if args.json else _design_text(summary))
        return 0
    scenario = parse_scenario(table, args.scenario, scenario_text=data)
    build_scenario_chain(scenario)  # the model must compile too (a refusal is an InputError)
    summary = summarize(scenario)
    print(json.dumps(json_safe(summary), indent=2) if args.json else _text(summary))
    return 0


def _load_design(table: dict, path):
    """The design in `table` (from file `path`), validated, its stiffness resolved and compiled."""
    from tentacle_sim.chain.builder import build_chain
    from tentacle_sim.design.reader import parse_design
    from tentacle_sim.errors import InputError
    from tentacle_sim.design.stiffness import resolve_stiffness

    design = resolve_stiffness(parse_design(table, str(path)))
    try:
        build_chain(design)
    except ValueError as exc:  # MuJoCo refused the model: the input is at fault
        raise InputError(path, "<model>", "a design MuJoCo can compile", f"<{exc}>") from None
    return design
