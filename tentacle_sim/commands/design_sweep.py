"""`tentacle-sim design-sweep`: the paper's Fig. 4 design-space sweeps.

Prints a table in readable units (E_f in GPa, d in µm), the findings in words, and writes a CSV
(SI units, angles in degrees, every header with its unit) and a PNG; ``--json`` prints the rows
and findings at full precision instead (SI, ``*_deg`` keys in degrees).
"""

from __future__ import annotations

import json
import math
import os
import time

from tentacle_sim.commands.common import json_safe, print_table, report_written
from tentacle_sim.shipped import LOGS_DIR

__all__ = ["register", "run", "CSV_COLUMNS", "plot"]

MESH_LEVELS = ("coarse", "default", "fine", "finer", "finest")

CSV_COLUMNS = [
    ("variable", "variable"), ("helices", "helices [-]"), ("angle_deg", "angle [deg]"),
    ("fiber_modulus", "fiber_modulus [Pa]"), ("fiber_diameter", "fiber_diameter [m]"),
    ("fiber_EA", "fiber_EA [N]"), ("EI", "EI [N m^2]"), ("GJ", "GJ [N m^2]"),
    ("EI_ratio", "EI_ratio [-]"), ("GJ_ratio", "GJ_ratio [-]"), ("bend_deg", "bend [deg]"),
    ("twist_deg", "twist [deg]"), ("bend_ratio", "bend_ratio [-]"), ("twist_ratio", "twist_ratio [-]"),
]
"""(row key, CSV header with its unit) of the design-sweep CSV."""

# How each swept parameter is shown: (row key, axis label, factor from SI, log axis).
_SHOWN = {
    "angle": ("angle_deg", "fibre angle θ_H [deg]", 1.0, False),
    "helices": ("angle_deg", "fibre angle θ_H [deg]", 1.0, False),
    "modulus": ("fiber_modulus", "fibre modulus E_f [GPa]", 1e-9, True),
    "diameter": ("fiber_diameter", "fibre diameter d [µm]", 1e6, True),
}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design-sweep", help="paper Fig. 4: bend vs twist of reinforced designs",
        description="Homogenize a grid of reinforcement designs (in parallel, cached) and simulate the "
        "20 mm single-segment sample's pure-bend and pure-twist responses under 10 mT, normalized by "
        "the unreinforced sample. Prints a table and the findings; writes a CSV and a PNG.")
    p.add_argument("--vary", choices=("angle", "helices", "modulus", "diameter"), default="angle",
                   help="which Fig. 4 sweep: fibre angle (N = 2), number of helices (N = 2..8 at "
                        "50-85 deg), fibre modulus or fibre diameter (default: angle)")
    p.add_argument("--mesh", default="default", choices=MESH_LEVELS,
                   help="homogenization mesh level (default: default, 10-50 s per new design on one core)")
    p.add_argument("--processes", type=int, default=os.cpu_count() or 1,
                   help=f"worker processes for the homogenization (default: one per core, {os.cpu_count() or 1})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="solve on a Dask cluster instead of local processes: tcp://host:port of its scheduler, "
                        "or local:N (pip install \"tentacle_sim[cluster]\")")
    p.add_argument("--csv", metavar="PATH", help="CSV output (default logs/design_sweep_<vary>.csv)")
    p.add_argument("--plot", metavar="PATH", help="PNG output (default logs/design_sweep_<vary>.png)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle_sim.commands.common import check_outputs, write_csv
    from tentacle_sim.statics.design_sweep import default_grid, evaluate_designs, sweep_findings
    from tentacle_sim.errors import InputError

    if args.processes < 1:
        raise InputError("command line", "--processes", "at least 1", args.processes)
    LOGS_DIR.mkdir(exist_ok=True)
    csv_path = args.csv if args.csv is not None else str(LOGS_DIR / f"design_sweep_{args.vary}.csv")
    png_path = args.plot if args.plot is not None else str(LOGS_DIR / f"design_sweep_{args.vary}.png")
    check_outputs({"--csv": csv_path, "--plot": png_path}, {})  # before the (long) work
    grid = default_grid(args.vary)
    t0 = time.perf_counter()
    client = None
    if args.scheduler:
        from tentacle_sim.runs.cluster import connect, disconnect

        client = connect(args.scheduler)
    try:
        points = evaluate_designs(grid, mesh=args.mesh, processes=args.processes, client=client)
    finally:
        if client is not None:
            disconnect(client)
    elapsed = time.perf_counter() - t0
    rows = [json_safe(p.as_row()) for p in points]
    findings = json_safe(sweep_findings(points, args.vary))
    write_csv(csv_path, rows, CSV_COLUMNS)  # files first: a closed pipe must not lose them
    plot(png_path, points, args.vary)
    if args.json:
        out = {"vary": args.vary, "seconds": elapsed, "designs": len(points), "findings": findings,
               "csv": csv_path, "plot": png_path, "points": rows}
        print(json.dumps(out, indent=2))
    else:
        print(f"design sweep over {args.vary}: {len(points)} designs in {elapsed:.1f} s "
              f"(20 mm sample, tip magnet, 10 mT; ratios over the unreinforced sample)")
        print_table(["N", "angle [deg]", "E_f [GPa]", "d [µm]", "E_f*A [N]", "EI/EI0", "GJ/GJ0", "bend ratio",
                     "twist ratio"],
                    [[r["helices"], r["angle_deg"], r["fiber_modulus"] * 1e-9, r["fiber_diameter"] * 1e6,
                      r["fiber_EA"], r["EI_ratio"], r["GJ_ratio"], r["bend_ratio"], r["twist_ratio"]]
                     for r in rows],
                    formats=[None, ".4g", ".4g", ".4g", ".4g", ".4f", ".4f", ".4f", ".4f"])
        print()
        for line in findings_text(findings, args.vary):
            print(line)
    to_stderr = args.json
    report_written("CSV", csv_path, to_stderr=to_stderr)
    report_written("plot", png_path, to_stderr=to_stderr)
    return 0


def _shown(vary: str, value: float) -> str:
    """A swept parameter's value [SI] as the table shows it, with its unit."""
    _, label, factor, _ = _SHOWN[vary]
    return f"{value * factor:.4g} {label.rsplit('[', 1)[1].rstrip(']')}"


def findings_text(findings: dict, vary: str) -> list[str]:
    """The findings of `design_space.sweep_findings` as sentences and a small table."""
    lines = []
    best = findings["most_twist_suppression"]
    lines.append(f"most twist suppression: N = {best['helices']} at {best['angle_deg']:.4g} deg "
                 f"(E_f*A = {best['fiber_EA']:.4g} N): twist ratio {best['twist_ratio']:.4f}, "
                 f"bend ratio {best['bend_ratio']:.4f}")
    if "least_bend_cost_angle_deg" in findings:
        lines.append(f"least bend cost (highest bend ratio) at {findings['least_bend_cost_angle_deg']:.4g} deg")
    none = "none (the gradient does not cross 1 where the twist ratio falls)"
    if "unit_gradient_angle_deg" in findings:
        v = findings["unit_gradient_angle_deg"]
        lines.append(f"gradient d(bend ratio)/d(twist ratio) = 1 at: {none if v is None else f'{v:.4g} deg'}")
    if "unit_gradient_fiber_EA" in findings:
        ea = findings["unit_gradient_fiber_EA"]
        key = _SHOWN[vary][0]
        v = findings[f"unit_gradient_{key}"]
        lines.append("gradient d(bend ratio)/d(twist ratio) = 1 at: " +
                     (none if v is None else f"{_shown(vary, v)} (E_f*A = {ea:.4g} N)"))
    if "pareto_front_designs_per_N" in findings:
        front = findings["pareto_front_designs_per_N"]
        lines.append("Pareto front (lower twist and higher bend than any other design): " +
                     ", ".join(f"N = {n}: {c}" for n, c in front.items()))
        adv = findings["bend_advantage_of_N2_at_equal_twist"]
        lines.append("bend advantage of N = 2 at equal twist ratio: " + (
            ", ".join(f"N = {n}: {v:+.4f}" for n, v in adv.items()) if adv else
            "nothing to compare (no N > 2 design has a twist ratio within N = 2's range)"))
    if "gradient_by_segment" in findings:
        lines.append("")
        lines.append("trade-off gradient d(bend ratio)/d(twist ratio) per segment of the curve "
                     "(-: the twist ratio does not fall there)")
        _, label, factor, _ = _SHOWN[vary]
        head = label.split(" [")[0].split()[-1]  # θ_H, E_f, d
        unit = label.rsplit("[", 1)[1].rstrip("]")
        import io

        buf = io.StringIO()
        print_table([f"segment midpoint {head} [{unit}]", "gradient [-]"],
                    [[m * factor, g] for m, g in findings["gradient_by_segment"]],
                    file=buf, formats=[".4g", ".3f"])
        lines.extend(buf.getvalue().rstrip("\n").split("\n"))
    return lines


def plot(path: str, points, vary: str) -> None:
    """The trade-off curve (paper Fig. 4: bend ratio against twist ratio, labelled by the swept
    parameter) beside both ratios against the swept parameter, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key, label, factor, log = _SHOWN[vary]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5.2), layout="constrained")
    groups: dict = {}
    for p in points:
        groups.setdefault(p.design.helices if vary == "helices" else 2, []).append(p)
    labelled = []
    for n, pts in groups.items():
        rings = [p for p in pts if abs(p.design.angle - math.pi / 2) < 1e-9]
        helix = [p for p in pts if p not in rings]
        line, = ax.plot([p.twist_ratio for p in helix], [p.bend_ratio for p in helix], marker="o", ms=4,
                        label=f"N = {n}")
        labelled += [(p.twist_ratio, p.bend_ratio, _point_label(p, vary)) for p in helix]
        if rings:
            ax.plot([p.twist_ratio for p in rings], [p.bend_ratio for p in rings], "r*", ms=10,
                    label="90° rings, 1 mm spacing")
        x = [p.as_row()[key] * factor for p in helix]
        suffix = f", N = {n}" if vary == "helices" else ""
        ax2.plot(x, [p.twist_ratio for p in helix], marker="o", ms=4, color=line.get_color(),
                 label=f"twist ratio{suffix}")
        ax2.plot(x, [p.bend_ratio for p in helix], marker="s", ms=4, ls="--", color=line.get_color(),
                 label=f"bend ratio{suffix}")
    ax.plot([1], [1], "ks", label="unreinforced (N = 0)")
    ax.set_xlabel("twist / unreinforced twist [-]  (B = 10 mT along +y)")
    ax.set_ylabel("bend / unreinforced bend [-]  (B = 10 mT along −z)")
    ax.set_title("trade-off (paper Fig. 4)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)  # below: no data under it
    ax2.set_xlabel(label)
    ax2.set_ylabel("response / unreinforced response [-]")
    ax2.set_title("bend and twist ratio")
    if log:
        _plain_log_axis(ax2, [p.as_row()[key] * factor for p in points])
    ax2.grid(True, alpha=0.3, which="both")
    ax2.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=4 if vary == "helices" else 2)
    fig.suptitle(f"20 mm sample, tip magnet: design sweep over {_SWEPT[vary]}")
    _annotate_sparse(fig, ax, labelled)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _plain_log_axis(ax, values) -> None:
    """A log x axis labelled in plain numbers (0.01, 0.1, 1; 20, 50, 100), no crowded minor labels."""
    import math as _math

    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    decades = _math.log10(max(values) / min(values))
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0,) if decades > 3 else (1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


_SWEPT = {"angle": "the fibre angle", "helices": "the number of helices", "modulus": "the fibre modulus",
          "diameter": "the fibre diameter"}


def _point_label(p, vary: str) -> str:
    d = p.design
    if vary in ("angle", "helices"):
        return f"{math.degrees(d.angle):.0f}°"
    if vary == "modulus":
        return f"{d.fiber_modulus * 1e-9:.3g} GPa"
    return f"{d.fiber_diameter * 1e6:.3g} µm"


def _annotate_sparse(fig, ax, points) -> None:
    """Label the points (x, y, text) where a label fits: each label tries four places around its
    point and is left out where all four would overlap a marker or a label already placed (crowded labels
    overlap and read as none; the right panel shows those points on a readable axis)."""
    fig.canvas.draw()  # fixes the layout, so data -> pixel transforms are final
    from matplotlib.transforms import Bbox

    renderer = fig.canvas.get_renderer()
    markers = [ax.transData.transform((x, y)) for x, y, _ in points]
    placed: list = [Bbox.from_extents(px - 3, py - 3, px + 3, py + 3) for px, py in markers]  # keep markers clear
    for x, y, text in points:
        for dx, dy, ha, va in ((4, 4, "left", "bottom"), (4, -4, "left", "top"),
                               (-4, 4, "right", "bottom"), (-4, -4, "right", "top")):
            label = ax.annotate(text, (x, y), fontsize=7, xytext=(dx, dy), textcoords="offset points",
                                ha=ha, va=va)
            box = label.get_window_extent(renderer).expanded(1.1, 1.2)
            if not any(box.overlaps(other) for other in placed):
                placed.append(box)
                break
            label.remove()
