"""`tentacle-sim design-sweep`: the paper's Fig. 4 design-space sweeps."""

from __future__ import annotations

import json
import math
import os
import time

from tentacle_sim.commands.common import print_table
from tentacle_sim.paths import LOGS_DIR

def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design-sweep", help="paper Fig. 4: bend vs twist of reinforced designs",
        description="Homogenize a grid of reinforcement designs (in parallel, cached) and simulate the "
        "20 mm single-segment sample's pure-bend and pure-twist responses under 10 mT, normalized by "
        "the unreinforced sample. Writes a CSV and a PNG.")
    p.add_argument("--vary", choices=("angle", "helices", "modulus", "diameter"), default="angle")
    p.add_argument("--mesh", default="default",
                   help="homogenization mesh level (coarse, default, fine, finer, finest; default: "
                   "default, 10-50 s per design on one core)")
    p.add_argument("--processes", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--csv", metavar="PATH", help="CSV output (default logs/design_sweep_<vary>.csv)")
    p.add_argument("--plot", metavar="PATH", help="PNG output (default logs/design_sweep_<vary>.png)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle_sim.commands.sweep import write_csv

    from tentacle_sim.design_space import default_grid, evaluate_designs, sweep_findings
    from tentacle_sim.commands.common import check_outputs
    from tentacle_sim.errors import InputError

    if args.processes < 1:
        raise InputError("command line", "--processes", "at least 1", args.processes)
    LOGS_DIR.mkdir(exist_ok=True)
    csv_path = args.csv if args.csv is not None else str(LOGS_DIR / f"design_sweep_{args.vary}.csv")
    png_path = args.plot if args.plot is not None else str(LOGS_DIR / f"design_sweep_{args.vary}.png")
    check_outputs({"--csv": csv_path, "--plot": png_path}, {})  # before the (long) work
    grid = default_grid(args.vary)
    t0 = time.perf_counter()
    points = evaluate_designs(grid, mesh=args.mesh, processes=args.processes)
    elapsed = time.perf_counter() - t0
    rows = [p.as_row() for p in points]
    write_csv(csv_path, rows)
    plot(png_path, points, args.vary)
    findings = sweep_findings(points, args.vary)
    out = {"vary": args.vary, "seconds": elapsed, "designs": len(points), "findings": findings,
           "csv": csv_path, "plot": png_path, "points": rows}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"design sweep over {args.vary}: {len(points)} designs in {elapsed:.1f} s")
    print_table(["N", "angle [deg]", "E_f [Pa]", "d [m]", "E_f*A [N]", "EI/EI0", "GJ/GJ0", "bend ratio",
                 "twist ratio"],
                [[r["helices"], r["angle_deg"], r["fiber_modulus"], r["fiber_diameter"], r["fiber_EA"],
                  r["EI_ratio"], r["GJ_ratio"], r["bend_ratio"], r["twist_ratio"]] for r in rows])
    for k, v in findings.items():
        print(f"{k}: {v}")
    print(f"csv: {csv_path}\nplot: {png_path}")
    return 0


def plot(path: str, points, vary: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 5), constrained_layout=True)
    groups = {}
    for p in points:
        key = f"N = {p.design.helices}" if vary == "helices" else "N = 2"
        groups.setdefault(key, []).append(p)
    for key, pts in groups.items():
        rings = [p for p in pts if abs(p.design.angle - math.pi / 2) < 1e-9]
        helix = [p for p in pts if p not in rings]
        ax.plot([p.twist_ratio for p in helix], [p.bend_ratio for p in helix], marker="o", ms=4, label=key)
        for p in helix:
            label = {"angle": f"{math.degrees(p.design.angle):.0f}°", "helices": f"{math.degrees(p.design.angle):.0f}°",
                     "modulus": f"{p.design.fiber_modulus:.0e}", "diameter": f"{p.design.fiber_diameter * 1e6:.0f}µm"}[vary]
            ax.annotate(label, (p.twist_ratio, p.bend_ratio), fontsize=6, xytext=(3, 3), textcoords="offset points")
        if rings:
            ax.plot([p.twist_ratio for p in rings], [p.bend_ratio for p in rings], "r*", ms=10,
                    label="90° rings, 1 mm spacing")
    ax.plot([1], [1], "ks", label="unreinforced (N = 0)")
    ax.set_xlabel("twist / unreinforced twist [-] (B = 10 mT along +y)")
    ax.set_ylabel("bend / unreinforced bend [-] (B = 10 mT along -z)")
    ax.set_title(f"20 mm sample, tip magnet: design sweep over {vary}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=130)
    plt.close(fig)
