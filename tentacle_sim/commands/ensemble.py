"""`tentacle-sim ensemble`: replay scenarios under many seeded field errors and tolerances."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tentacle_sim.commands.common import check_outputs, json_safe, print_table, write_text_atomically


def register(subparsers) -> None:
    from tentacle_sim.runs.ensemble import VARIABLES

    vary_help = "; ".join(f"{k}: {v}" for k, v in VARIABLES.items())
    p = subparsers.add_parser(
        "ensemble", help="replay a scenario under N seeded field errors (and tolerances): distributions",
        description="Replay each SCENARIO N times, sample k with its field error seeded by k (the "
        "scenario's [field.error], or --field-error) and optional relative design perturbations; print "
        "the distribution of every end-of-run metric (median, 5 and 95 %% percentiles, worst) and the "
        "probability that each expectation fails. Several scenarios share one histogram plot (e.g. the "
        "two Fig. 7 designs). Samples run on MuJoCo's own threads (mujoco.rollout with the native plugin) "
        "where the plugin runs the scenario, else on worker processes; results are identical at any "
        "--threads and any --workers. Exit 0 done, 2 bad input.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario file(s)")
    p.add_argument("--seeds", type=int, default=100, metavar="N", help="samples per scenario (default 100)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=REL",
                   help=f"relative perturbation, repeatable ({vary_help})")
    p.add_argument("--field-error", type=float, default=None, metavar="REL",
                   help="constant out-of-plane field error relative to |B| [-], replacing the scenario's")
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="replay sample by sample on W worker processes instead of MuJoCo's threads "
                        "(default where the native plugin cannot run the scenario: one per CPU core)")
    p.add_argument("--threads", type=int, default=None, metavar="T",
                   help="MuJoCo threads of the default engine (mujoco.rollout with the native m x B plugin; "
                        "default: one per CPU core); a scenario it cannot run uses worker processes, with a notice")
    p.add_argument("--numpy", action="store_true",
                   help="replay every sample on the numpy m x B path, on worker processes (a check of the "
                        "native engine: the same results to rounding)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="shard the replays over a Dask cluster: tcp://host:port of its scheduler, or local:N "
                        "for N worker processes on this machine (pip install \"tentacle_sim[cluster]\")")
    p.add_argument("--metric", action="append", default=[], metavar="NAME",
                   help="metric(s) to plot (default: every magnet's twist_deg)")
    p.add_argument("--csv", metavar="PATH", help="one row per sample: seed, drawn factors, end metrics, "
                   "expectations (1 passed, 0 failed)")
    p.add_argument("--plot", metavar="PATH", help="histogram PNG of the end values of --metric")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle_sim.runs.ensemble import parse_variation
    from tentacle_sim.errors import InputError
    from tentacle_sim.magnetics.sources import MAX_RELATIVE_ERROR, RELATIVE_ERROR_LIMIT, FieldError

    variations = [parse_variation(v) for v in args.vary]
    if len({v.variable for v in variations}) < len(variations):
        raise InputError("command line", "--vary", "each KEY at most once", args.vary)
    field_error = None
    if args.field_error is not None:
        if not (0.0 <= args.field_error <= MAX_RELATIVE_ERROR):
            raise InputError("command line", "--field-error", RELATIVE_ERROR_LIMIT, args.field_error)
        field_error = FieldError(relative=args.field_error)
    for option, value in (("--workers", args.workers), ("--threads", args.threads)):
        if value is not None and value < 1:
            raise InputError("command line", option, "at least 1", value)
    outputs = {o: Path(p) for o, p in (("--csv", args.csv), ("--plot", args.plot)) if p is not None}
    check_outputs(outputs, {s: "a scenario file" for s in args.scenarios})
    from tentacle_sim.scenario.reader import load_scenario

    for s in args.scenarios:  # every input checked before the first replay
        known = load_scenario(s).metric_names
        for name in args.metric:
            if name not in known:
                raise InputError("command line", "--metric", f"one of {sorted(known)}", name)

    if args.numpy and args.threads is not None:
        raise InputError("command line", "--numpy", "either --numpy or --threads", "both")
    client = None
    if args.scheduler:
        if args.threads is not None:
            raise InputError("command line", "--scheduler", "either --scheduler or --threads", args.scheduler)
        from tentacle_sim.runs.cluster import connect, disconnect

        client = connect(args.scheduler)
    try:
        results = _run_all(args, variations, field_error, client)
    finally:
        if client is not None:
            disconnect(client)
    return _report(args, results, outputs)


def _run_all(args, variations, field_error, client) -> list:
    from tentacle_sim.commands.common import progress_bar
    from tentacle_sim.runs.ensemble import run_ensemble

    results = []
    for path in args.scenarios:
        bar = progress_bar(args.seeds, f"{Path(path).stem}") if not args.quiet else None
        done = [0]

        def progress(k):
            if bar is not None:
                bar.update(k - done[0])
                done[0] = k

        try:
            if client is not None:
                from tentacle_sim.runs.cluster import ensemble_on_cluster

                results.append(ensemble_on_cluster(client, path, args.seeds, variations=variations,
                                                   field_error=field_error, progress=progress,
                                                   native=False if args.numpy else None))
            else:
                threads = None if args.numpy else _threads_for(path, args.threads, args.workers)
                results.append(run_ensemble(path, args.seeds, variations=variations, field_error=field_error,
                                            workers=args.workers, threads=threads, progress=progress,
                                            native=False if args.numpy else None))
        finally:
            if bar is not None:
                bar.close()
    return results


def _report(args, results, outputs) -> int:
    metrics = args.metric or None
    summaries = [r.summary() for r in results]
    if "--csv" in outputs:
        write_text_atomically(outputs["--csv"], samples_csv(results))
    if "--plot" in outputs:
        plot_histograms(outputs["--plot"], results, metrics)
    if args.json:
        out = summaries[0] if len(summaries) == 1 else {"ensembles": summaries}
        print(json.dumps(json_safe(out), indent=2))
    elif not args.quiet:
        for s in summaries:
            _print_summary(s)
        for option, path in outputs.items():
            print(f"wrote {path} ({option[2:]})")
    return 0


def _threads_for(path: str, threads: int | None, workers: int | None = None) -> int | None:
    """MuJoCo threads for the scenario at `path` (`threads`, default one per CPU core; None when
    only `workers` were asked for); None where it cannot run on mujoco.rollout, with a one-line
    notice."""
    if threads is None and workers is not None:
        return None
    import os

    from tentacle_sim.runs.ensemble import rollout_engine_unavailable
    from tentacle_sim.scenario.reader import load_scenario

    reason = rollout_engine_unavailable(load_scenario(path))
    if reason:
        print(f"tentacle-sim: {path}: {reason}; running on worker processes instead of MuJoCo threads",
              file=sys.stderr)
        return None
    return threads if threads is not None else (os.cpu_count() or 1)


def _print_summary(s: dict) -> None:
    vary = ", ".join(f"{k} ±{100 * v:g} %" if k != "direction" else f"direction ±{v:g} rad"
                     for k, v in s["variations"].items()) or "none"
    print(f"{s['scenario']}: {s['seeds']} samples, field error {100 * s['field_error_relative']:g} % of |B|, "
          f"perturbations: {vary}; {s['wall_seconds']:.1f} s on {s['workers']} "
          f"{_ENGINE_UNIT[s['engine']]}{'s' if s['workers'] != 1 else ''}" + (f"; {s['diverged']} diverged" if s["diverged"] else ""))
    rows = [[name, *(_fmt(m[k]) for k in ("median", "p05", "p95", "worst"))] for name, m in s["metrics"].items()
            if m["count"]]
    print_table(["end metric", "median", "p05", "p95", "worst"], rows)
    if s["expectations"]:
        print()
        print_table(["expectation", "P(fail)", "95 % interval"],
                    [[d, f"{e['fail_probability']:.3f}",
                      f"[{e['fail_probability_95'][0]:.3f}, {e['fail_probability_95'][1]:.3f}]"]
                     for d, e in s["expectations"].items()])
    print()


_ENGINE_UNIT = {"rollout": "MuJoCo thread", "processes": "worker process", "dask": "Dask worker"}


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def samples_csv(results) -> str:
    """CSV text, one row per sample of every ensemble (units in the metric names, SI otherwise)."""
    import csv
    import io

    buf = io.StringIO()
    rows = []
    for r in results:
        for s in r.samples:
            row = {"scenario": r.scenario, "seed": s.index, "diverged": int(s.diverged is not None)}
            row.update(s.drawn)
            row.update({f"end.{k}": v for k, v in s.end_metrics.items()})
            row.update({f"passed: {k}": int(v) for k, v in s.expectations.items()})
            rows.append(row)
    fields = list(dict.fromkeys(k for row in rows for k in row))
    writer = csv.DictWriter(buf, fieldnames=fields, restval="")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buf.getvalue()


def plot_histograms(path: Path, results, metrics=None) -> None:
    """One histogram panel per metric, one colour per ensemble; median and 5-95 % band marked."""
    import matplotlib

    from tentacle_sim.figures import save_figure_atomically

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    if metrics is None:
        metrics = sorted({k for r in results for k in r.samples[0].end_metrics if k.endswith(".twist_deg")})
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.8 * len(metrics), 3.8), squeeze=False,
                             constrained_layout=True)
    for ax, name in zip(axes[0], metrics):
        finite = [r.values(name)[np.isfinite(r.values(name))] for r in results]
        everything = np.concatenate(finite) if finite else np.array([])
        bins = np.histogram_bin_edges(everything, bins=30) if everything.size else 10
        for r, v, colour in zip(results, finite, plt.rcParams["axes.prop_cycle"].by_key()["color"]):
            if not v.size:
                continue
            ax.hist(v, bins=bins, alpha=0.55, color=colour, label=f"{r.scenario} (N = {v.size})")
            ax.axvline(np.median(v), color=colour, lw=1.5)
            for q in (5, 95):
                ax.axvline(np.percentile(v, q), color=colour, lw=0.8, ls="--")
        unit = " [deg]" if name.endswith("_deg") else (" [m]" if name.split(".")[-1] in ("x", "y", "z", "error")
                                                      else "")
        ax.set_xlabel(f"{name.removesuffix('_deg')} at the end{unit}")
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    fig.suptitle("end-of-run distribution over seeded field errors"
                 + (" and tolerances" if results[0].variations else "") + " (solid: median; dashed: 5 and 95 %)",
                 fontsize=10)
    save_figure_atomically(fig, path)
