"""`tentacle-sim sweep`: quasi-static continuation through a range of field magnitudes."""

from __future__ import annotations

import json
import math
import time

from tentacle_sim.commands.common import (add_field_error_args, check_outputs, field_error_from_args,
                                          finite_vector, json_safe, print_table, progress_bar)
from tentacle_sim.errors import InputError
from tentacle_sim.paths import DEFAULT_DESIGN


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="quasi-static sweep of the field magnitude",
                              description="Follow the equilibrium as B = b * direction steps from A to B.")
    p.add_argument("design", nargs="?", default=str(DEFAULT_DESIGN))
    p.add_argument("--direction", nargs=3, type=float, default=[1.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
                   help="field direction, world frame (default: 1 0 0)")
    p.add_argument("--from", dest="start", type=float, default=-0.02, help="first magnitude [T] (default -0.02)")
    p.add_argument("--to", dest="stop", type=float, default=0.02, help="last magnitude [T] (default 0.02)")
    p.add_argument("--step", type=float, default=0.001, help="magnitude step [T] (default 0.001)")
    add_field_error_args(p)
    p.add_argument("--no-gravity", action="store_true")
    p.add_argument("--no-interaction", action="store_true",
                   help="switch the magnet-magnet dipole interaction off (docs/magnetics.md)")
    p.add_argument("--csv", metavar="PATH", help="write the table as CSV")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of bend and twist against B")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def magnitudes(start: float, stop: float, step: float):
    import numpy as np

    for name, v in (("--from", start), ("--to", stop), ("--step", step)):
        if not math.isfinite(v):
            raise InputError("command line", name, "a finite number [T]", v)
    if step <= 0:
        raise InputError("command line", "--step", "a positive step [T]", step)
    span = abs(stop - start)
    if not math.isfinite(span) or span / step > 100000:
        raise InputError("command line", "--step", "at most 100000 points between --from and --to",
                         f"<{span:g} T / {step:g} T>")
    from tentacle_sim.commands.common import check_field_magnitude

    check_field_magnitude([start], "--from")
    check_field_magnitude([stop], "--to")
    n = int(math.floor(span / step + 1e-9)) + 1
    values = start + math.copysign(step, stop - start) * np.arange(n)
    if abs(values[-1] - stop) > 1e-9 * max(span, step):
        values = np.append(values, stop)  # the last step is shorter: --to is always included
    return values


def run(args) -> int:
    import numpy as np

    from tentacle_sim.analysis import field_sweep
    from tentacle_sim.builder import build_chain
    from tentacle_sim.design import load_design

    direction = finite_vector(args.direction, "--direction", nonzero=True)
    check_outputs({option: path for option, path in (("--csv", args.csv), ("--plot", args.plot)) if path is not None},
                  {args.design: "the design file"})
    mags = magnitudes(args.start, args.stop, args.step)
    error = field_error_from_args(args)
    design = load_design(args.design)
    if args.no_interaction:
        import dataclasses

        design = dataclasses.replace(design, magnet_interaction=False)
    t0 = time.perf_counter()
    chain = build_chain(design, gravity=not args.no_gravity)
    with progress_bar(len(mags), "sweep") as bar:
        results = field_sweep(chain, direction, mags, error=error, progress=lambda i: bar.update(1))
    elapsed = time.perf_counter() - t0
    names = [m.name for m in design.magnets]
    rows = []
    for b, r in zip(mags, results):
        row = {"B": float(b), "stable": bool(r.equilibrium.stable), "residual": r.equilibrium.residual,
               "converged": r.equilibrium.status.name != "MAX_ITERATIONS"}
        for m in r.magnets:
            row[f"{m.name}.bend_deg"] = float(np.degrees(m.bend))
            row[f"{m.name}.twist_deg"] = float(np.degrees(m.twist))
        rows.append(row)
    if args.json:
        print(json.dumps(json_safe({"design": design.name, "seconds": elapsed, "points": rows}), indent=2))
    else:
        print(f"{design.name}: {len(mags)} equilibria in {elapsed:.3f} s")
        headers = ["B [mT]", "stable"] + [f"{n} {q} [deg]" for n in names for q in ("bend", "twist")]
        table = [[r["B"] * 1e3, "yes" if r["stable"] else ("NO" if r["converged"] else "NOT CONVERGED")]
                 + [r[f"{n}.{q}_deg"] for n in names for q in ("bend", "twist")] for r in rows]
        print_table(headers, table)
    # files after the results are on screen: a failing write loses nothing computed
    if args.csv:
        write_csv(args.csv, rows)
    if args.plot:
        plot_sweep(args.plot, rows, names, design.name)
    return 0


def write_csv(path: str, rows: list[dict]) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def plot_sweep(path: str, rows: list[dict], names: list[str], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = [r["B"] * 1e3 for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for n in names:
        ax1.plot(b, [r[f"{n}.bend_deg"] for r in rows], marker=".", label=n)
        ax2.plot(b, [r[f"{n}.twist_deg"] for r in rows], marker=".", label=n)
    for ax, what in ((ax1, "bend θ"), (ax2, "twist ψ")):
        ax.set_xlabel("field magnitude along the sweep direction [mT]")
        ax.set_ylabel(f"{what} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
