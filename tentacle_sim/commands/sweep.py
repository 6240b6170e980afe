"""`tentacle-sim sweep`: quasi-static continuation through a range of field magnitudes."""

from __future__ import annotations

import json
import math
import time

from tentacle_sim.commands.common import (add_field_error_args, check_outputs, field_error_from_args,
                                          finite_vector, json_safe, print_table, progress_bar, report_written,
                                          write_csv)
from tentacle_sim.errors import InputError
from tentacle_sim.shipped import DEFAULT_DESIGN


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="quasi-static sweep of the field magnitude",
                              description="Follow the equilibrium as B = b * direction steps from --from "
                              "to --to (quasi-static continuation); print bend and twist per magnet and "
                              "stability, optionally as CSV (SI units, angles in degrees) and PNG.")
    p.add_argument("design", nargs="?", default=str(DEFAULT_DESIGN),
                   help=f"design file (default: {DEFAULT_DESIGN.name})")
    p.add_argument("--direction", nargs=3, type=float, default=[1.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
                   help="field direction, world frame (default: 1 0 0)")
    p.add_argument("--from", dest="start", type=float, default=-0.02, help="first magnitude [T] (default -0.02)")
    p.add_argument("--to", dest="stop", type=float, default=0.02, help="last magnitude [T] (default 0.02)")
    p.add_argument("--step", type=float, default=0.001, help="magnitude step [T] (default 0.001)")
    add_field_error_args(p)
    p.add_argument("--no-gravity", action="store_true", help="switch gravity off")
    p.add_argument("--no-interaction", action="store_true",
                   help="switch the magnet-magnet dipole interaction off (docs/magnetics.md)")
    p.add_argument("--csv", metavar="PATH", help="write the points as CSV (default: none)")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of bend and twist against B (default: none)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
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
    # 12 significant digits: 0.007, not the 0.007000000000000001 that -0.02 + 13 * 0.001 gives
    return np.array([float(f"{v:.12g}") for v in values])


def run(args) -> int:
    import numpy as np

    from tentacle_sim.statics.field_response import field_sweep
    from tentacle_sim.chain.builder import build_static_chain
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.vectors import unit_vector

    direction = unit_vector(finite_vector(args.direction, "--direction", nonzero=True))  # no overflow at 1e308
    check_outputs({option: path for option, path in (("--csv", args.csv), ("--plot", args.plot)) if path is not None},
                  {args.design: "the design file"})
    mags = magnitudes(args.start, args.stop, args.step)
    error = field_error_from_args(args)
    design = load_design(args.design)
    if args.no_interaction:
        import dataclasses

        design = dataclasses.replace(design, magnet_interaction=False)
    t0 = time.perf_counter()
    chain = build_static_chain(design, gravity=not args.no_gravity)
    with progress_bar(len(mags), "sweep") as bar:
        results = field_sweep(chain, direction, mags, error=error, progress=lambda i: bar.update(1))
    elapsed = time.perf_counter() - t0
    names = [m.name for m in design.magnets]
    rows = []
    for b, r in zip(mags, results):
        row = {"B": float(b), "stable": bool(r.equilibrium.stable), "residual": float(r.equilibrium.residual),
               "converged": r.equilibrium.status.name != "MAX_ITERATIONS"}
        for m in r.magnets:
            row[f"{m.name}.bend_deg"] = float(np.degrees(m.bend))
            row[f"{m.name}.twist_deg"] = float(np.degrees(m.twist))
        rows.append(row)
    # files before the table: a pipe closed early (`| head`) must not lose them
    if args.csv:
        write_csv(args.csv, rows, csv_columns(names))
    if args.plot:
        title = design.name + (f", out-of-plane field error {error.relative:g} (seed {error.seed})"
                               if error.relative else "")
        plot_sweep(args.plot, rows, names, title, direction)
    if args.json:
        print(json.dumps(json_safe({"design": design.name, "direction": direction,
                                    "seconds": elapsed, "csv": args.csv, "plot": args.plot, "points": rows}),
                         indent=2))
    else:
        print(f"{design.name}: {len(mags)} equilibria in {elapsed:.3f} s, B along "
              f"{_vector_text(direction)}")
        headers = ["B [mT]", "stable"] + [f"{n} {q} [deg]" for n in names for q in ("bend", "twist")]
        table = [[r["B"] * 1e3, "yes" if r["stable"] else ("NO" if r["converged"] else "NOT CONVERGED")]
                 + [r[f"{n}.{q}_deg"] for n in names for q in ("bend", "twist")] for r in rows]
        print_table(headers, table)
    for what, path in (("CSV", args.csv), ("plot", args.plot)):
        if path:
            report_written(what, path, to_stderr=args.json)
    return 0


def csv_columns(names: list[str]) -> list[tuple[str, str]]:
    """(row key, CSV header with its unit) of a sweep's CSV, for magnets `names`."""
    return ([("B", "B [T]"), ("stable", "stable"), ("converged", "converged"), ("residual", "residual [N m]")]
            + [(f"{n}.{q}_deg", f"{n}.{q} [deg]") for n in names for q in ("bend", "twist")])


def _vector_text(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" if abs(x) > 1e-12 else "0" for x in v) + ")"


def plot_sweep(path: str, rows: list[dict], names: list[str], title: str, direction=None) -> None:
    """Bend and twist of every magnet against the field magnitude [mT], as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    b = np.array([r["B"] * 1e3 for r in rows])
    unstable = np.array([not r["stable"] for r in rows])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, quantity in ((ax1, "bend_deg"), (ax2, "twist_deg")):
        for n in names:
            ax.plot(b, [r[f"{n}.{quantity}"] for r in rows], marker=".", label=n)
        if unstable.any():  # a saddle the solver reports is not where the tentacle would stay
            for i, n in enumerate(names):
                y = np.array([r[f"{n}.{quantity}"] for r in rows])
                ax.plot(b[unstable], y[unstable], "rx", ms=6, label="unstable" if i == 0 else None)
    along = "" if direction is None else " " + _vector_text(np.asarray(direction) / np.linalg.norm(direction))
    for ax, what in ((ax1, "bend θ"), (ax2, "twist ψ")):
        ax.set_xlabel(f"field B along{along or ' the sweep direction'} [mT]")
        ax.set_ylabel(f"{what} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
