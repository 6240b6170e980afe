"""`tentacle-sim static`: one quasi-static equilibrium of a design under a homogeneous field."""

from __future__ import annotations

import json

from tentacle_sim.commands.common import (add_field_error_args, check_field_magnitude, check_outputs,
                                          field_error_from_args, finite_vector, json_safe, plural, print_table,
                                          report_written, write_text_atomically)
from tentacle_sim.errors import InputError
from tentacle_sim.shipped import DEFAULT_DESIGN


def register(subparsers) -> None:
    p = subparsers.add_parser("static", help="equilibrium of a design under a field (with stability)",
                              description="Ramp a homogeneous field up from zero and report the "
                              "equilibrium reached: bend and twist per magnet, stability, residual.")
    p.add_argument("design", nargs="?", default=str(DEFAULT_DESIGN),
                   help=f"design file (default: {DEFAULT_DESIGN.name})")
    p.add_argument("--field", nargs=3, type=float, default=[0.02, 0.0, 0.0], metavar=("BX", "BY", "BZ"),
                   help="field in the world frame [T] (default: 0.02 0 0)")
    add_field_error_args(p)
    p.add_argument("--no-gravity", action="store_true", help="switch gravity off")
    p.add_argument("--no-interaction", action="store_true",
                   help="switch the magnet-magnet dipole interaction off (docs/magnetics.md)")
    p.add_argument("--critical", action="store_true",
                   help="also find the field magnitude, along this direction and up to 2|B|, at which the "
                        "untwisted branch loses stability")
    p.add_argument("--mjcf", metavar="PATH", help="write the generated MJCF model to PATH")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from tentacle_sim.statics.field_response import critical_field, static_equilibrium
    from tentacle_sim.chain.builder import build_static_chain
    from tentacle_sim.design.reader import load_design

    field = finite_vector(args.field, "--field")
    check_field_magnitude(field, "--field")  # each entry first: the norm of 1e308 entries overflows
    check_field_magnitude([float(np.linalg.norm(field))], "--field")
    error = field_error_from_args(args)
    if args.mjcf is not None:
        check_outputs({"--mjcf": args.mjcf}, {args.design: "the design file"})
    design = load_design(args.design)
    if args.no_interaction:
        import dataclasses

        design = dataclasses.replace(design, magnet_interaction=False)
    chain = build_static_chain(design, gravity=not args.no_gravity)
    if args.mjcf:
        write_text_atomically(args.mjcf, _mjcf(chain, field))
    result = static_equilibrium(chain, field, error=error)
    out = result.as_dict()
    out["design"] = design.name
    if args.critical and np.any(field):
        from tentacle_sim.statics.field_response import OutOfPlaneField

        try:
            bc, _ = critical_field(chain, field, 2.0 * float(np.linalg.norm(field)))
        except OutOfPlaneField as exc:
            raise InputError("command line", "--field", str(exc), field.tolist()) from None
        out["critical_field"] = bc
    if args.mjcf:
        out["mjcf"] = args.mjcf
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
        if args.mjcf:
            report_written("MJCF model", args.mjcf, to_stderr=True)
        return 0 if result.equilibrium.stable else 1
    b = result.field
    print(f"{design.name}: B = [{b[0] * 1e3:.3f}, {b[1] * 1e3:.3f}, {b[2] * 1e3:.3f}] mT"
          f"{' (with field error)' if error.relative else ''}, gravity {'off' if args.no_gravity else 'on'}")
    rows = [[m.name, float(np.degrees(m.bend)), float(np.degrees(m.twist)),
             *[float(x * 1e3) for x in m.position]] for m in result.magnets]
    # positions to 1 um: their rounding noise (1e-15 mm) is not data
    print_table(["magnet", "bend [deg]", "twist [deg]", "x [mm]", "y [mm]", "z [mm]"], rows,
                formats=[None, ".2f", ".2f", ".3f", ".3f", ".3f"])
    e = result.equilibrium
    from tentacle_sim.statics.equilibrium import Status

    if e.status is Status.MAX_ITERATIONS:
        verdict = "DID NOT CONVERGE (the residual below is not small: no equilibrium was found)"
    else:
        verdict = "STABLE" if e.stable else "UNSTABLE (a saddle: the tentacle would not stay here)"
    print(f"equilibrium: {verdict}; residual {e.residual:.2e} N m; smallest stiffness eigenvalue "
          f"{e.min_eigenvalue:.3e} N m/rad; {plural(e.iterations, 'Newton iteration')}")
    if args.critical and not np.any(field):
        print("untwisted branch: not searched (--critical needs a non-zero --field for its direction)")
    if "critical_field" in out:
        bc = out["critical_field"]
        limit = 2e3 * float(np.linalg.norm(field))
        print("untwisted branch: " + (f"stable up to |B| = {limit:.4g} mT (2|B|, the search limit)" if bc is None
                                      else f"loses stability at |B| = {bc * 1e3:.3f} mT"))
    if args.mjcf:
        report_written("MJCF model", args.mjcf)
    return 0 if e.stable else 1


def _mjcf(chain, field) -> str:
    """The model for MuJoCo's viewer: with the native plugin and the field as sliders where it loads."""
    import sys

    from tentacle_sim.native.build import plugin_unavailable_reason

    reason = plugin_unavailable_reason()
    if reason:
        print(f"tentacle-sim: {reason}; --mjcf writes the chain without the m x B load", file=sys.stderr)
        return chain.to_xml()
    from tentacle_sim.chain.native_wrench import viewer_mjcf

    return viewer_mjcf(chain, field)
