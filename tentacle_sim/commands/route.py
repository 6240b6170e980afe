"""`tentacle-sim route`: the centreline route through a lumen, as a path file `plan` reads."""

from __future__ import annotations

import json
from pathlib import Path

from tentacle_sim.commands.common import (check_outputs, finite_vector, json_safe, print_table, report_written,
                                          write_text_atomically)
from tentacle_sim.shipped import DEFAULT_DESIGN, LOGS_DIR


def register(subparsers) -> None:
    p = subparsers.add_parser("route", help="route through a lumen from the introducer exit (a path file)",
                              description="Route from the design's introducer exit along a lumen's "
                              "centreline to the end of a branch (--to) or to the centreline point "
                              "nearest a target (--target), with smoothed joints, and write it as a "
                              "path file for `tentacle-sim plan`. Exit 2 for bad input (an exit outside "
                              "the lumen, a route shorter than the tentacle).")
    p.add_argument("lumen", help="lumen file (models/anatomy/*.toml)")
    dest = p.add_mutually_exclusive_group()
    dest.add_argument("--to", metavar="BRANCH", help="end of this branch")
    dest.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"),
                      help="the centreline point nearest this world point [m]")
    p.add_argument("--design", default=str(DEFAULT_DESIGN),
                   help=f"design whose base pose is the exit and whose length the route must reach "
                        f"(default: {DEFAULT_DESIGN.name})")
    p.add_argument("--corner-deviation", type=float, default=0.0, metavar="M",
                   help="how far the route may pass inside a sharp joint [m], for wider, followable fillets "
                        "(default 0: fillets of the lumen radius, the route on the centreline)")
    p.add_argument("--out", metavar="PATH.toml", help="path file to write (default: logs/<lumen>_<end>.toml)")
    p.add_argument("--plot", metavar="PNG", help="also draw the lumen's centrelines and the route")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from tentacle_sim.anatomy.reader import load_lumen
    from tentacle_sim.anatomy.route import route, route_path_toml
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.rotations import quat_to_matrix

    target = finite_vector(args.target, "--target") if args.target is not None else None
    end = args.to or ("target" if target is not None else "end")
    out = Path(args.out) if args.out else LOGS_DIR / f"{Path(args.lumen).stem}_{end}.toml"
    outputs = {"--out": out, **({"--plot": args.plot} if args.plot else {})}
    check_outputs(outputs, {args.lumen: "the lumen file", args.design: "the design file"})
    lumen = load_lumen(args.lumen)
    design = load_design(args.design)
    exit_direction = quat_to_matrix(design.base_quaternion)[:, 2]
    r = route(lumen, exit_position=np.asarray(design.base_position, float), exit_direction=exit_direction,
              to_branch=args.to, target=target, min_length=design.total_length,
              corner_deviation=args.corner_deviation)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out, route_path_toml(r, out.stem))
    summary = {"lumen": lumen.name, "length": r.length, "branches": list(r.branches), "min_radius": r.min_radius,
               "max_curvature": r.max_curvature, "path": str(out)}
    if args.plot:
        from tentacle_sim.anatomy.plot import plot_route

        plot_route(lumen, r, args.plot)
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(json_safe(summary), indent=2))
    else:
        print_table(["quantity", "value"], [["lumen", lumen.name], ["length [mm]", f"{r.length * 1e3:.2f}"],
                                            ["branches", " > ".join(r.branches)],
                                            ["min radius [mm]", f"{r.min_radius * 1e3:.3f}"],
                                            ["max curvature [1/m]", f"{r.max_curvature:.1f}"]])
    report_written("route", out, to_stderr=args.json)
    if args.plot:
        report_written("plot", args.plot, to_stderr=args.json)
    return 0
